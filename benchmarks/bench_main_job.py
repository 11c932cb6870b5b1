"""Wall time of the main job and of the test suite, as a fresh clone runs them.

    .venv/bin/python benchmarks/bench_main_job.py                 # the main job, --jobs 1 and the default
    .venv/bin/python benchmarks/bench_main_job.py --jobs 2        # the main job with 2 workers only
    .venv/bin/python benchmarks/bench_main_job.py --tests         # and the test suite (README's command)

**Main job.** ``python -m replicate.all [--jobs N]`` in a temporary folder holding a copy of
``paper/README.md`` and of the committed ``data/results/*/metadata.json`` (their compute times
order the workers' queue, as in the repository), with an empty ``data/cache/``: every
experiment, every figure and the report, the solar traces computed from scratch, as on a
fresh clone. Experiments that need an extra which is not installed (``dqn`` without ``[rl]``)
are skipped by the main job itself and named in its output.

**Test suite.** The README's test command's pytest part, ``python -m pytest -n auto --dist
loadgroup -q -p no:cacheprovider``, from the repository root.

Prints ``main_job_wall_s[jobs=N]: X`` per setting and ``test_suite_wall_s: X``, one per line,
plus the CPU seconds (the machine's on Linux, see :func:`machine_cpu_s`). On a machine shared
with other work, both are upper bounds.

**Side by side.** ``--against OTHER --repeat K`` runs the main job K times here and K times in
the checkout OTHER (with its own ``.venv``), in turn, and prints both medians: on a machine
whose speed drifts by 20 % within minutes, only runs interleaved like this compare two commits.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def machine_cpu_s() -> float:
    """CPU seconds so far: on Linux the machine's (user + nice + system of ``/proc/stat``), since
    the main job's workers are forked by a fork server that is nobody's waited-for child (on a
    machine doing other work, theirs counts too); elsewhere this process's children's."""
    with contextlib.suppress(OSError, ValueError):
        return sum(map(int, Path("/proc/stat").read_text().split()[1:4])) / os.sysconf("SC_CLK_TCK")
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(args: list[str], cwd: Path, python: str = sys.executable) -> tuple[float, float, str]:
    """Wall and CPU seconds of ``python ARGS`` in ``cwd``, and its output's last lines."""
    cpu, start = machine_cpu_s(), time.perf_counter()
    proc = subprocess.run([python, *args], cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"python {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return wall, machine_cpu_s() - cpu, "\n".join(proc.stdout.splitlines()[-3:])


def main_job(jobs: int | None, root: Path = ROOT) -> tuple[float, float, str]:
    """The main job of the checkout ``root``, run by its own ``.venv`` (this interpreter for this one)."""
    with tempfile.TemporaryDirectory(prefix="bench-main-job-") as tmp:
        tmp = Path(tmp)
        (tmp / "paper").mkdir()
        shutil.copy(root / "paper/README.md", tmp / "paper/README.md")
        for metadata in (root / "data/results").glob("*/metadata.json"):
            (tmp / "data/results" / metadata.parent.name).mkdir(parents=True)
            shutil.copy(metadata, tmp / "data/results" / metadata.parent.name / "metadata.json")
        args = ["-m", "replicate.all", *(["--jobs", str(jobs)] if jobs else []), "skip_completed=false"]
        python = sys.executable if root == ROOT else str(root / ".venv/bin/python")
        return timed(args, tmp, python)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--jobs", type=int, action="append", help="worker processes (repeatable; default: 1 and all cores)"
    )
    parser.add_argument("--tests", action="store_true", help="also time the test suite")
    parser.add_argument("--against", type=Path, help="another checkout, with its .venv: runs in turn with it")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each setting (default 1)")
    args = parser.parse_args()
    print(
        f"python {sys.version.split()[0]}, dqn {'included' if importlib.util.find_spec('stable_baselines3') else 'skipped (no [rl])'}"
    )
    if args.against:
        jobs, walls = (args.jobs or [None])[0], {ROOT: [], args.against.resolve(): []}
        for _ in range(args.repeat):
            for root, runs in walls.items():
                wall, cpu, _ = main_job(jobs, root)
                runs.append(wall)
                print(f"{root}: main_job_wall_s[jobs={jobs or 'default'}]: {wall:.1f}  (CPU {cpu:.1f} s)")
        for root, runs in walls.items():
            print(f"{root}: median {statistics.median(runs):.1f} s of {', '.join(f'{w:.1f}' for w in runs)}")
        return
    for jobs in args.jobs or [1, None]:
        for _ in range(args.repeat):
            wall, cpu, tail = main_job(jobs)
            print(tail)
            print(f"main_job_wall_s[jobs={jobs or 'default'}]: {wall:.1f}  (CPU {cpu:.1f} s)")
    if args.tests:
        wall, cpu, tail = timed(
            ["-m", "pytest", "-n", "auto", "--dist", "loadgroup", "-q", "-p", "no:cacheprovider"], ROOT
        )
        print(tail)
        print(f"test_suite_wall_s: {wall:.1f}  (CPU {cpu:.1f} s)")


if __name__ == "__main__":
    main()
