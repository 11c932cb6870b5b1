"""Wall time of each experiment from the command line, start-up included.

    .venv/bin/python benchmarks/bench_experiments.py [--repeat 3] [EXP ...]

Runs ``python -m replicate +exp=EXP`` (the config's default seeds) in one temporary directory,
so the solar trace is computed by the first buoy figure and cached for the others, and prints
the best of ``--repeat`` wall times; then the in-process time of the batched simulation alone
for the body node (all rewards, 100 and 1000 seeds).
"""

from __future__ import annotations

import argparse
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
    args = parser.parse_args()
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
