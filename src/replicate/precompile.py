"""Fill numba's on-disk cache with the package's kernels once, before parallel work.

The whole-run kernels of :mod:`replicate.compiled` and the paper's rewards
(:func:`replicate.fused.compiled_reward`) are compiled the first time a process calls them with
new argument types, then kept on disk, so that later processes load them in milliseconds. On
a fresh clone, processes started together (the test suite's workers) would compile the same
ones at the same time; ``python -m replicate.precompile`` compiles them once, in two processes
at once (:data:`PARTS`); the test suite does it itself when the cache is cold
(``tests/conftest.py``). The kernels are compiled by running the package's own compiled path
on tiny inputs, so they get exactly the argument types the experiments give them.

A stamp file in ``__pycache__`` beside ``compiled.py`` records that a part was compiled for this
``compiled.py`` (its size and modification time, which numba's own index checks), this numba,
this Python and this ``NUMBA_CACHE_DIR``, so that :func:`done` answers without importing numba.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def _part_body() -> None:
    """The body node's kernel for many runs and for one (its environment is then a contiguous
    row: another argument type), with R1-R5, and the statistics' kernels of Figure 3 and Table 5."""
    from replicate.agent import QLearning
    from replicate.engine import simulate
    from replicate.experiments.body import body_results
    from replicate.experiments.spec import RunSpec, Table5Options
    from replicate.models.body_node import BodyNode

    node, agent = BodyNode(days=1), QLearning()
    body_results(
        RunSpec(node, agent, ["R1", "R2", "R3", "R4", "R5"], {}, seed=0, n_seeds=4),
        Table5Options(beta_sweep=[0.1, 0.9]),
    )
    simulate(node, ["R1"], agent, seed=0, n_seeds=1, record_policy=True)


def _part_buoy() -> None:
    """The buoy's kernels with R6 and R7, and the planner's."""
    from replicate.agent import QLearning
    from replicate.engine import simulate
    from replicate.experiments.buoy_runs import run_buoy
    from replicate.experiments.spec import RunSpec, ToleranceOptions
    from replicate.models.buoy import Buoy

    node, agent = Buoy(days=1), QLearning()
    run_buoy(RunSpec(node, agent, ["R6", "R7"], {}, seed=0, n_seeds=2), ["R6", "R7"], ToleranceOptions().tolerance)
    simulate(node, ["R7"], agent, seed=0, n_seeds=2, record_policy=True)


#: The parts by name, compiled in one process each, at once. A kernel that two parts call is compiled by both.
PARTS = {"body": _part_body, "buoy": _part_buoy}


def _source() -> Path:
    return Path(__file__).with_name("compiled.py")


def stamp(part: str) -> Path | None:
    """The stamp file of ``part`` for the kernels as they are now, or None where there is none to
    keep (numba not installed, or no writable ``__pycache__`` beside ``compiled.py``)."""
    from importlib.metadata import PackageNotFoundError, version

    source = _source()
    try:
        numba_version = version("numba")
    except PackageNotFoundError:  # numba not installed
        return None
    st = source.stat()
    key = f"{st.st_size} {st.st_mtime_ns} {numba_version} {sys.version} {os.environ.get('NUMBA_CACHE_DIR', '')}"
    folder = source.parent / "__pycache__"
    if not os.access(folder if folder.exists() else source.parent, os.W_OK):
        return None
    return folder / f"replicate-precompiled-{part}-{hashlib.sha256(key.encode()).hexdigest()[:16]}"


def done(parts=PARTS) -> bool:
    """Whether every part in ``parts`` has been compiled for the kernels as they are now (False
    where nothing can be recorded: then the kernels compile where they are first called)."""
    stamps = [stamp(part) for part in parts]
    return all(s is not None and s.exists() for s in stamps)


def compile_part(part: str) -> None:
    """Compile (or load) the kernels of ``part`` (one of :data:`PARTS`) in this process and record it."""
    from replicate import compile_cost

    if compile_cost.available():  # else (numba broken) there is nothing to compile: recorded too
        compile_cost.warm_up()  # the compiled paths, however small the work
        PARTS[part]()
    path = stamp(part)
    if path is not None:
        path.parent.mkdir(exist_ok=True)
        for old in path.parent.glob(f"replicate-precompiled-{part}-*"):
            old.unlink(missing_ok=True)  # of the kernels as they were
        path.touch()


def main(argv=None) -> int:
    """``python -m replicate.precompile [PART ...]``: compile the parts given (default: all, each
    in its own process, at once). A part that does not exist: one line, exit code 2; Ctrl-C: one
    line, exit code 130 (numba replaces each cache file whole: what was compiled is kept)."""
    import subprocess

    parts = list(sys.argv[1:] if argv is None else argv) or list(PARTS)
    wrong = [p for p in parts if p not in PARTS]
    if wrong:
        print(f"error: part {wrong[0]!r}: allowed {', '.join(PARTS)} (none: all)", file=sys.stderr)
        return 2
    children = []
    try:
        if len(parts) == 1:
            compile_part(parts[0])
            return 0
        # each part in its own process group: a terminal's Ctrl-C reaches this process only
        command = [sys.executable, "-m", "replicate.precompile"]
        children = [subprocess.Popen([*command, part], start_new_session=True) for part in parts]
        return max(child.wait() for child in children)
    except KeyboardInterrupt:
        for child in children:
            child.terminate()
            child.wait()
        print("interrupted: the kernels compiled so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
