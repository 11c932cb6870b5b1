"""Wall time of each experiment from the command line, start-up included.

    .venv/bin/python benchmarks/bench_experiments.py [--repeat 3] [EXP ...]
    .venv/bin/python benchmarks/bench_experiments.py --startup [--repeat 5]

Runs ``python -m replicate +exp=EXP`` (the config's default seeds) in one temporary directory,
so the solar trace is computed by the first buoy figure and cached for the others, and prints
the best of ``--repeat`` wall times; then the in-process time of the batched simulation alone
for the body node (all rewards, 100 and 1000 seeds).

``--startup`` measures the command line's start-up instead: a mistake (``+exp=fig3 n_seed=5``,
answered before any experiment runs), a small run (``+exp=fig3 n_seeds=2 node.days=1``) and
the imports alone, as wall and CPU seconds (user + system of the child; CPU time stays
comparable on a machine shared with other jobs, wall time does not), best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time


def cli_seconds(exp: str, repeat: int, cwd: str) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "replicate", f"+exp={exp}"], cwd=cwd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - start)
    return best


STARTUP = {
    "a mistake, python -m replicate +exp=fig3 n_seed=5": ["-m", "replicate", "+exp=fig3", "n_seed=5"],
    "a small run, python -m replicate +exp=fig3 n_seeds=2 node.days=1": [
        "-m",
        "replicate",
        "+exp=fig3",
        "n_seeds=2",
        "node.days=1",
    ],
    "imports, python -c 'import replicate.cli, replicate.schema'": ["-c", "import replicate.cli, replicate.schema"],
}


def child_seconds(args: list[str], repeat: int, cwd: str) -> tuple[float, float]:
    """Best wall and best CPU (user + system) seconds of ``python ARGS``."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True)
        wall = min(wall, time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = min(cpu, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return wall, cpu


def engine_seconds(n_seeds: int, repeat: int) -> float:
    from replicate.agent import QLearning
    from replicate.engine import simulate
    from replicate.models.body_node import BodyNode

    node, best = BodyNode(), float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        simulate(node, ["R1", "R2", "R3", "R4", "R5"], QLearning(), seed=0, n_seeds=n_seeds)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiments", nargs="*", default=["fig3", "table5"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--startup", action="store_true", help="time the command line's start-up instead")
    args = parser.parse_args()
    if args.startup:
        with tempfile.TemporaryDirectory() as tmp:
            child_seconds(
                ["-m", "replicate", "+exp=fig3", "n_seeds=2", "node.days=1"], 1, tmp
            )  # numba cache, file cache
            for what, argv in STARTUP.items():
                wall, cpu = child_seconds(argv, args.repeat, tmp)
                print(f"{what}: {wall:.2f} s wall, {cpu:.2f} s CPU")
        return
    with tempfile.TemporaryDirectory() as tmp:
        total = 0.0
        for exp in args.experiments:
            seconds = cli_seconds(exp, args.repeat, tmp)
            total += seconds
            print(f"{exp}: {seconds:.2f} s wall (python -m replicate +exp={exp})")
        print(f"together: {total:.2f} s")
    for n in (100, 1000):
        print(f"engine, body node, 5 rewards x {n} seeds: {engine_seconds(n, args.repeat):.2f} s")


if __name__ == "__main__":
    main()
