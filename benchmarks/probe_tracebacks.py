"""Count tracebacks over a list of bad inputs: each must end in one line and exit code 2.

    .venv/bin/python benchmarks/probe_tracebacks.py

Every case runs ``python -m replicate ...`` in a fresh temporary folder holding the student's
files it needs (a reward that exits, a reward file that raises SystemExit at import, a file
where a folder should be, a symbolic-link loop). Prints one line per case (exit code, lines on
standard error, whether a traceback was printed) and the totals; exits 1 if any case printed a
traceback or did not exit with 2. ``tests/test_bad_input.py`` checks the same cases in-process.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

RUN = ["+exp=fig3", "n_seeds=2", "node.days=1"]

#: (what, extra environment, arguments of python -m replicate, what the one line must say)
CASES = [
    ("symlink loop", {}, [*RUN, "paths.results=loop1/x"], "is a symbolic link to nowhere"),
    ("sweep dir is a file", {}, ["-m", *RUN, "seed=0,1", "hydra.sweep.dir=afile"], "hydra.sweep.dir="),
    ("lock timeout", {"REPLICATE_LOCK_TIMEOUT_S": "abc"}, RUN, "REPLICATE_LOCK_TIMEOUT_S='abc'"),
    ("built-in", {}, [*RUN, "rewards=[os:system]"], "a Python function (def)"),
    ("built-in eval", {}, [*RUN, "rewards=[builtins:eval]"], "a Python function (def)"),
    ("built-in exit", {}, [*RUN, "rewards=[builtins:exit]"], "a Python function (def)"),
    ("ufunc", {}, [*RUN, "rewards=[numpy:add]"], "a Python function (def)"),
    ("side effects", {}, [*RUN, "rewards=[tempfile:mkdtemp]"], "takes none of the step quantities"),
    ("debugger", {}, [*RUN, "rewards=[pdb:set_trace]"], "set_trace"),  # under pytest, its method
    ("sys.exit in a reward", {}, [*RUN, "rewards=[student.py:quits]"], "raised SystemExit"),
    ("SystemExit at import", {}, [*RUN, "rewards=[boom.py:r]"], "importing it failed: SystemExit: 3"),
    ("epsilon_min", {}, [*RUN, "agent.epsilon_min=0.6"], "agent.epsilon_min=0.6 is invalid"),
    ("action currents", {}, [*RUN, "node.action_current_ma=[1,2]"], "node.action_current_ma=[1.0, 2.0] is invalid"),
    ("decision period", {}, [*RUN, "node.decision_period_min=7"], "node.decision_period_min=7 is invalid"),
    ("interpolation", {}, [*RUN, "seed=${oops}"], "seed='${oops}' is invalid"),
    ("progress=2", {}, [*RUN, "progress=2"], "progress='2' is invalid: allowed true or false"),
    ("fix_environment=2", {}, [*RUN, "fix_environment=2"], "fix_environment='2' is invalid"),
    ("clip_rewards=5", {}, [*RUN, "clip_rewards=5"], "clip_rewards='5' is invalid"),
    (
        "unknown node key in a variation",
        {},
        ["+exp=body_sensitivity", "n_seeds=2", "options.variations=[[node,foo,[1]]]"],
        "options.variations='[node, foo, ...]' is invalid: allowed a key of node",
    ),
]


def make_inputs(folder: Path) -> None:
    """The student's files and the traps the cases name, in ``folder``."""
    (folder / "student.py").write_text("import sys\n\n\ndef quits(perf, battery_after):\n    sys.exit(0)\n")
    (folder / "boom.py").write_text("raise SystemExit(3)\n")
    (folder / "afile").write_text("")
    os.symlink("loop2", folder / "loop1")
    os.symlink("loop1", folder / "loop2")


def main() -> int:
    bad = 0
    for what, env, args, says in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            make_inputs(Path(tmp))
            proc = subprocess.run(
                [sys.executable, "-m", "replicate", *args],
                cwd=tmp,
                env={**os.environ, **env},
                capture_output=True,
                text=True,
            )
        traceback = "Traceback" in proc.stderr
        ok = proc.returncode == 2 and proc.stderr.count("\n") == 1 and says in proc.stderr and not traceback
        bad += not ok
        print(
            f"{'ok ' if ok else 'BAD'} {what:24} exit {proc.returncode}, {proc.stderr.count(chr(10))} line(s){', traceback' if traceback else ''}"
        )
    print(f"{len(CASES)} bad inputs, {bad} not one line with exit 2")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
