"""Bad input ends in one line and exit code 2, before any computation, and user code is never
called to find out that it is not a reward (issue 23's list: ``benchmarks/probe_tracebacks.py``,
which runs the same cases through a real command line)."""

from __future__ import annotations

import importlib.util
import tempfile
from pathlib import Path

import pytest

from replicate import cli

_spec = importlib.util.spec_from_file_location("probe", Path(__file__).parents[1] / "benchmarks/probe_tracebacks.py")
probe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(probe)


@pytest.mark.parametrize("what, env, args, says", probe.CASES, ids=[case[0] for case in probe.CASES])
def test_a_bad_input_is_one_line_and_exit_2_before_anything_runs(tmp_path, monkeypatch, capsys, what, env, args, says):
    probe.make_inputs(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    monkeypatch.chdir(tmp_path)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    with pytest.raises(SystemExit) as exit_:
        cli.main(args)
    err = capsys.readouterr().err.splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and says in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == before, "nothing written"


def test_a_function_that_takes_no_step_quantity_is_refused_without_being_called(tmp_path, monkeypatch, capsys):
    calls = []

    def spy(suffix=None, prefix=None, dir=None):
        calls.append(1)
        return str(tmp_path)

    monkeypatch.setattr(tempfile, "mkdtemp", spy)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        cli.main([*probe.RUN, "rewards=[tempfile:mkdtemp]"])
    assert exit_.value.code == 2 and calls == []
