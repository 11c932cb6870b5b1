"""Sweeps: a parallel Hydra multirun (joblib, submitit) gives exactly the serial numbers; finished
runs are kept and skipped when a sweep is run again; job folders have portable names and keep
their overrides, and the sweep's index lists every job with its status."""

import importlib.util
import json
import re
from pathlib import Path

import pandas as pd
import pytest

SWEEP = ["-m", "+exp=fig3", "n_seeds=3", "node.days=1", "reward_params.beta=0.1,0.7", "seed=0,1"]


def job_files(root: Path) -> dict:
    """The tables of every job by job folder and name (the sweeps' own index.csv aside)."""
    return {
        p.relative_to(p.parents[1]).as_posix(): p.read_bytes()
        for p in sorted((root / "data/sweeps").rglob("*.csv"))
        if p.name != "index.csv"
    }


@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory):
    """The tables of :data:`SWEEP` run by Hydra's basic launcher, in this process: what the
    parallel launchers must give, job by job."""
    from conftest import in_process_runner

    folder = tmp_path_factory.mktemp("serial")
    with pytest.MonkeyPatch.context() as mp:
        ran = in_process_runner(mp)(*SWEEP, cwd=folder)
    assert ran.returncode == 0, ran.stderr
    files = job_files(folder)
    assert len(files) == 4 * 3  # 4 jobs x (consumption, summary, oracle)
    return files


#: The two parallel launchers' tests share one worker of pytest -n, so :func:`serial_sweep` runs once.
PARALLEL = pytest.mark.xdist_group("parallel_sweeps")


@PARALLEL
@pytest.mark.skipif(
    importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") is None,
    reason="the [sweeps] extra (hydra-joblib-launcher) is not installed",
)
def test_joblib_multirun_gives_exactly_the_serial_numbers(tmp_path, main_in_process, serial_sweep):
    from joblib.externals.loky import get_reusable_executor

    # the jobs run in loky's worker processes; the sweep's parent is this process
    try:
        b = main_in_process(*SWEEP, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", cwd=tmp_path)
    finally:
        get_reusable_executor(reuse=True).shutdown(wait=True)  # its workers end with the test, not idle for minutes
    assert b.returncode == 0, b.stderr
    assert job_files(tmp_path) == serial_sweep


def test_a_sweep_run_again_skips_its_finished_jobs_and_another_sweep_has_its_own_folder(tmp_path, main_in_process):
    # The second job fails (beta outside [0, 1]): the first job's results stay.
    sweep = ["-m", "+exp=fig3", "n_seeds=4", "node.days=1", "reward_params.beta=0.3,1.5"]
    failed = main_in_process(*sweep, cwd=tmp_path)
    assert failed.returncode == 2 and "reward_params.beta" in failed.stderr
    folder = tmp_path / "data/sweeps/fig3/n_seeds=4__node.days=1__reward_params.beta=0.3,1.5"
    done = folder / "n_seeds=4__node.days=1__reward_params.beta=0.3"
    stamp = (done / "metadata.json").stat().st_mtime_ns
    again = main_in_process(*sweep, cwd=tmp_path)
    assert again.returncode == 2 and "already complete" in again.stdout
    assert (done / "metadata.json").stat().st_mtime_ns == stamp
    other = main_in_process(*sweep[:-1], "reward_params.beta=0.3,0.6", cwd=tmp_path)
    assert other.returncode == 0, other.stderr
    own = tmp_path / "data/sweeps/fig3/n_seeds=4__node.days=1__reward_params.beta=0.3,0.6"
    assert sorted(pd.read_csv(own / "index.csv")["status"]) == ["complete", "complete"]  # its own jobs only
    assert len(pd.read_csv(folder / "index.csv")) == 2


def test_a_single_run_is_recomputed_unless_asked_to_skip(tmp_path, main_in_process):
    first = main_in_process("+exp=fig3", "n_seeds=3", "node.days=1", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    again = main_in_process("+exp=fig3", "n_seeds=3", "node.days=1", cwd=tmp_path)
    assert "already complete" not in again.stdout
    skipped = main_in_process("+exp=fig3", "n_seeds=3", "node.days=1", "skip_completed=true", cwd=tmp_path)
    assert "already complete" in skipped.stdout
    changed = main_in_process("+exp=fig3", "n_seeds=3", "node.days=1", "seed=5", "skip_completed=true", cwd=tmp_path)
    assert "already complete" not in changed.stdout


def test_job_folder_names_are_portable_and_unique():
    from replicate.sweeps import job_folder_name

    name = job_folder_name(
        ["+reward_params.steep=1", "n_seeds=300", r"rewards=[R5,my_rewards.py\:r_harvest]", "+exp=fig3"],
        exclude=["exp"],
    )
    assert name.startswith("n_seeds=300__reward_params.steep=1__rewards=R5_my_rewards.py_r_harvest-h")
    assert re.fullmatch(r"[A-Za-z0-9._=-]+", name) and len(name) <= 120
    assert job_folder_name(["rewards=[R1,R2]"]) != job_folder_name(["rewards=[R1_R2]"])  # the hash keeps them apart
    assert job_folder_name(["seed=0", "n_seeds=3"]) == "n_seeds=3__seed=0"  # sorted by key, readable
    long = job_folder_name([f"options.k{i}=" + "x" * 30 for i in range(10)])
    assert len(long) <= 120 and re.fullmatch(r"[A-Za-z0-9._=-]+", long)


def test_a_sweep_job_keeps_its_overrides_and_the_sweep_an_index_and_one_tidy_table(tmp_path, main_in_process):
    from replicate import load_sweep

    proc = main_in_process("-m", "+exp=fig3", "n_seeds=2", "node.days=1", "rewards=[R1,R2]", "seed=0,1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    [sweep] = (tmp_path / "data/sweeps/fig3").iterdir()  # the sweep's own folder, named by its overrides
    assert re.fullmatch(r"n_seeds=2__node.days=1__rewards=R1,R2-h[0-9a-f]{8}__seed=0,1", sweep.name)
    jobs = sorted(p for p in sweep.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert len(jobs) == 2 and all(re.fullmatch(r"[A-Za-z0-9._=-]+", p.name) for p in jobs)
    overrides = json.loads((jobs[0] / "overrides.json").read_text())
    assert "rewards=[R1,R2]" in overrides and "seed=0" in overrides
    index = pd.read_csv(sweep / "index.csv")
    assert sorted(index["folder"]) == [p.name for p in jobs] and set(index["status"]) == {"complete"}
    assert all("rewards=[R1,R2]" in o for o in index["overrides"])
    table = load_sweep(sweep, "summary")  # every job's rows, its overrides as columns in front
    assert len(table) == 2 * 2 * 3 and table.columns.is_unique  # jobs x rewards x activities
    assert list(table.columns[:4]) == ["exp", "node.days", "rewards", "seed"]  # n_seeds: the table's own
    assert sorted(set(table["seed"])) == [0, 1] and set(table["rewards"]) == {"[R1,R2]"}
    one = table[table["seed"] == 1].drop(columns=table.columns[:4]).reset_index(drop=True)
    pd.testing.assert_frame_equal(one, pd.read_csv(jobs[1] / "summary.csv"))


@PARALLEL
@pytest.mark.skipif(
    importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None,
    reason="the [sweeps] extra (hydra-submitit-launcher) is not installed",
)
def test_the_submitit_launcher_gives_the_serial_numbers_resumes_and_reports_a_failed_job(
    tmp_path, main_in_process, serial_sweep
):
    """submitit_local runs the code path of submitit_slurm (pickled jobs in their own processes,
    the sweep's parent here); one of :data:`SWEEP`'s jobs, which must give the serial tables (each
    job is a process of its own: a second one would check nothing more), and a bad point."""
    small = ["-m", "+exp=fig3", "n_seeds=3", "node.days=1", "reward_params.beta=0.1", "seed=1,-1"]
    b = main_in_process(*small, "hydra/launcher=submitit_local", cwd=tmp_path)
    assert b.returncode == 2  # a bad point is reported by its overrides
    assert "seed=-1" in b.stderr and "Traceback" not in b.stderr
    expected = {k: v for k, v in serial_sweep.items() if "reward_params.beta=0.1__seed=1/" in k}
    assert len(expected) == 3 and job_files(tmp_path) == expected
    # resumes: the finished jobs are skipped
    again = main_in_process(*small, "hydra/launcher=submitit_local", cwd=tmp_path)
    assert again.returncode == 2
    index = pd.read_csv(
        tmp_path / "data/sweeps/fig3/n_seeds=3__node.days=1__reward_params.beta=0.1__seed=1,-1/index.csv"
    )
    index = index.set_index("folder")
    job = "n_seeds=3__node.days=1__reward_params.beta=0.1__seed="
    assert index.loc[job + "-1", "status"] == "failed"
    assert "seed=-1" in index.loc[job + "-1", "overrides"]
    assert index.loc[job + "1", "status"] == "skipped"
    assert job_files(tmp_path) == expected
