"""Sweeps: a parallel Hydra multirun gives exactly the serial numbers; finished runs are kept
and skipped when a sweep is run again."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

SWEEP = ["-m", "+exp=fig3", "n_seeds=6", "node.days=2", "reward_params.beta=0.1,0.7", "seed=0,1"]


def run_cli(*args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    return subprocess.run([sys.executable, "-m", "replicate", *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=300)


def job_files(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted((root / "data/sweeps").rglob("*.csv"))}


@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") is None,
                    reason="the [sweeps] extra (hydra-joblib-launcher) is not installed")
def test_joblib_multirun_gives_exactly_the_serial_numbers(tmp_path):
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    serial.mkdir(), parallel.mkdir()
    a = run_cli(*SWEEP, cwd=serial)
    b = run_cli(*SWEEP, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", cwd=parallel)
    assert a.returncode == 0, a.stderr
    assert b.returncode == 0, b.stderr
    files_a, files_b = job_files(serial), job_files(parallel)
    assert len(files_a) == 4 * 3  # 4 jobs x (consumption, summary, oracle)
    assert files_a == files_b


def test_a_finished_sweep_is_skipped_and_an_interrupted_one_keeps_its_finished_runs(tmp_path):
    # The second job fails (beta outside [0, 1]): the first job's results stay.
    failed = run_cli("-m", "+exp=fig3", "n_seeds=4", "node.days=1", "reward_params.beta=0.3,1.5", cwd=tmp_path)
    assert failed.returncode != 0 and "reward_params.beta" in failed.stderr
    done = tmp_path / "data/sweeps/fig3/n_seeds=4,node.days=1,reward_params.beta=0.3"
    assert (done / "metadata.json").exists()
    stamp = (done / "metadata.json").stat().st_mtime_ns
    again = run_cli("-m", "+exp=fig3", "n_seeds=4", "node.days=1", "reward_params.beta=0.3,0.6", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "already complete" in again.stdout
    assert (done / "metadata.json").stat().st_mtime_ns == stamp
    assert (tmp_path / "data/sweeps/fig3/n_seeds=4,node.days=1,reward_params.beta=0.6/metadata.json").exists()


def test_a_single_run_is_recomputed_unless_asked_to_skip(tmp_path):
    first = run_cli("+exp=fig3", "n_seeds=3", "node.days=1", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    again = run_cli("+exp=fig3", "n_seeds=3", "node.days=1", cwd=tmp_path)
    assert "already complete" not in again.stdout
    skipped = run_cli("+exp=fig3", "n_seeds=3", "node.days=1", "skip_completed=true", cwd=tmp_path)
    assert "already complete" in skipped.stdout
    changed = run_cli("+exp=fig3", "n_seeds=3", "node.days=1", "seed=5", "skip_completed=true", cwd=tmp_path)
    assert "already complete" not in changed.stdout
