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

``--memory`` measures the preflight's memory estimate against the peak resident memory each
experiment's run adds after its check (in a fresh child process, one at a time, results in a
temporary folder), at the config's defaults or with the overrides of ``--set``, as a Markdown
table; tests/test_preflight.py runs the same probe (:func:`measure_memory`) on small runs.

    .venv/bin/python benchmarks/bench_experiments.py --memory fig3 table5 [--set n_seeds=2 ...]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path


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


#: In a fresh process, for each (name, available, overrides, out) of the JSON list argv[1], in a
#: child forked from it (``argv[2]`` at a time; the libraries a run loads are the child's): validate,
#: check and run the experiment as the command line does (its answer in the file ``out``); print
#: a list of [the estimate, the peak resident memory added since the check, the check's error or
#: None] for each.
PROBE = textwrap.dedent(
    """
    import json, os, resource, sys
    import psutil
    from replicate import preflight, run
    from replicate.compose import compose_experiment
    from replicate.errors import ConfigError
    from replicate.jobs import validate

    def measure(name, available, overrides):
        if available is not None:  # the memory the check sees
            psutil.virtual_memory = lambda: type("M", (), {"available": available})
        run.use_agg()
        job = validate(compose_experiment(name, overrides))
        need = preflight.estimate_bytes(job)
        try:
            run.check_before_running(job)
        except ConfigError as exc:
            return [need, 0, str(exc)]
        before = psutil.Process().memory_info().rss
        run.write(job, *run.execute(job), {})
        return [need, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before, None]

    runs, at_once = json.loads(sys.argv[1]), int(sys.argv[2])
    found, running = [None] * len(runs), {}
    for i, (name, available, overrides, out) in enumerate(runs + [[None] * 4] * at_once):
        if running and (len(running) == at_once or name is None):
            pid, status = os.wait()
            done, out_done = running.pop(pid)
            found[done] = json.loads(open(out_done).read()) if status == 0 else f"exit status {status}"
        if name is None:
            continue
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                result = measure(name, available, overrides)
                open(out, "w").write(json.dumps(result))
                code = 0
            finally:
                os._exit(code)
        running[pid] = (i, out)
    print(json.dumps(found))
    """
)


def measure_memory(folder: Path, runs, at_once: int = 1, timeout: float = 3600) -> list:
    """PROBE's answer for ``runs``, (name, available bytes or None, overrides) each, with their
    results, figures and cache in folders of ``folder``: [estimate, peak added, error] per run
    (a string where the child failed)."""
    args = []
    for i, (name, available, overrides) in enumerate(runs):
        where = Path(folder) / f"{i}"
        where.mkdir(parents=True)
        paths = [f"paths.results={where}/r", f"paths.figures={where}/f", f"paths.cache={where}/c"]
        args.append((name, available, [*overrides, *paths, "skip_completed=false"], str(where / "probe.json")))
    command = [sys.executable, "-c", PROBE, json.dumps(args), str(at_once)]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-3000:])
    return json.loads(proc.stdout.splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiments", nargs="*", default=["fig3", "table5"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--startup", action="store_true", help="time the command line's start-up instead")
    parser.add_argument("--memory", action="store_true", help="the memory estimate against the peak instead")
    parser.add_argument("--set", nargs="*", default=[], help="overrides of every run of --memory")
    args = parser.parse_args()
    if args.memory:
        with tempfile.TemporaryDirectory() as tmp:
            found = measure_memory(Path(tmp), [(exp, None, args.set) for exp in args.experiments])
        print(f"| experiment {' '.join(args.set)} | estimate MiB | peak added MiB | estimate / peak | error |")
        print("|---|---:|---:|---:|---|")
        for exp, answer in zip(args.experiments, found):
            need, peak, error = answer if isinstance(answer, list) else (0, 0, answer)
            print(f"| {exp} | {need / 2**20:.0f} | {peak / 2**20:.0f} | {need / max(peak, 1):.2f} | {error or ''}")
        return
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
