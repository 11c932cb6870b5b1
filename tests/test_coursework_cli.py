"""Issue 22's five cases as a student meets them: ``python -m replicate`` in a process of its own
(:func:`conftest.python_m`), from a temporary folder holding the student's own reward file and the
helper module it imports, with every path pointing into a shallow clone of the repository. Each case gives its exit code and,
for a mistake, one line; and no committed file of the clone changes (``git status``: a run of
another configuration writes a new, labelled folder, never over the replication's results)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from conftest import python_m

from replicate.notebook import PATHS

#: One clone for the module's tests, in one pytest-xdist worker.
pytestmark = pytest.mark.xdist_group("coursework_cli")

REWARDS = """import numpy as np

from helpers import weight


def batch_mean(perf, battery_after):  # (1) one number for the batch
    return float(np.mean(perf * battery_after))


def normalised(perf, battery_after):  # (1) the batch's maximum
    x = perf * battery_after
    return x / x.max()


def own_beta(perf, battery_after, beta=0.9):  # (2) R2 with a default of its own
    return beta * perf + (1 - beta) * battery_after


def own_rho(perf, battery_after, rho=0.5):  # (2) the paper's rho is a list of four
    return rho * perf + (1 - rho) * battery_after


def helped(perf, battery_after):  # (3) a helper module beside the file
    return (1 - weight()) * perf * battery_after + weight() * (1 - perf)


def nan_when_empty(battery_after):  # (5) NaN at an empty battery
    return np.where(battery_after > 0, battery_after, np.nan)
"""
SMALL = ["n_seeds=2", "node.days=1"]
LABEL = "n_seeds=2__node.days=1.0"  # the folder label of SMALL


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    """A shallow clone of the repository's HEAD (its committed results and report)."""
    where = tmp_path_factory.mktemp("clone") / "repo"
    here = Path(__file__).resolve().parents[1]
    subprocess.run(["git", "clone", "-q", "--depth", "1", f"file://{here}", str(where)], check=True, timeout=120)
    return where


@pytest.fixture
def student(tmp_path, clone):
    (tmp_path / "my_rewards.py").write_text(REWARDS)
    (tmp_path / "helpers.py").write_text("def weight():\n    return 0.0\n")
    yield tmp_path
    assert committed_changes(clone) == ""


def committed_changes(clone: Path) -> str:
    """``git status`` of the clone's committed files (a new labelled folder is not one)."""
    return subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"], cwd=clone, capture_output=True, text=True, check=True
    ).stdout


def replicate(student: Path, clone: Path, *args, module="replicate"):
    """``python -m replicate ARGS`` from the student's folder, writing into the clone."""
    paths = [f"paths.{key}={clone}/{where}" for key, where in PATHS.items()] if module == "replicate" else []
    return python_m(module, *args, *paths, cwd=student)


def one_line(proc) -> str:
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.mark.parametrize(
    "reward, says",
    [
        ("batch_mean", "reward batch_mean returned one number for a batch"),
        ("normalised", "reward normalised is not elementwise"),
    ],
)
def test_case_1_a_reward_that_is_not_elementwise_is_one_line_and_exit_2(student, clone, reward, says):
    assert says in one_line(replicate(student, clone, "+exp=fig3", *SMALL, f"rewards=[R1,my_rewards.py:{reward}]"))
    assert not list((clone / "data/results").glob("fig3-*"))


def test_case_2_a_rewards_own_default_is_kept(student, clone):
    ran = replicate(student, clone, "+exp=fig3", *SMALL, "rewards=[R2,my_rewards.py:own_beta,my_rewards.py:own_rho]")
    assert ran.returncode == 0, ran.stderr
    summary = pd.read_csv(clone / f"data/results/fig3-R2-own_beta-own_rho__{LABEL}/summary.csv")
    by_reward = summary.drop(columns="reward").groupby(summary["reward"]).mean(numeric_only=True)
    assert not by_reward.loc["own_beta"].equals(by_reward.loc["R2"]), "own_beta ran with R2's beta = 0.3"
    # what each reward receives: printed once before the run, recorded with its results
    said = "the rewards receive R2(beta=0.3); own_beta(beta=0.9); own_rho(rho=0.5)"
    assert ran.stdout.count(said) == 1, ran.stdout
    metadata = json.loads((clone / f"data/results/fig3-R2-own_beta-own_rho__{LABEL}/metadata.json").read_text())
    assert metadata["reward_params_received"] == {
        "R2": {"beta": 0.3},
        "own_beta": {"beta": 0.9},
        "own_rho": {"rho": 0.5},
    }


def test_case_3_an_edited_helper_module_reruns_the_job(student, clone):
    args = ["+exp=fig3", *SMALL, "rewards=[my_rewards.py:helped]", "skip_completed=true"]
    folder = clone / f"data/results/fig3-helped__{LABEL}"
    assert replicate(student, clone, *args).returncode == 0
    before = (folder / "summary.csv").read_bytes()
    assert "already complete" in replicate(student, clone, *args).stdout
    (student / "helpers.py").write_text("def weight():\n    return 1.0\n")
    again = replicate(student, clone, *args)
    assert again.returncode == 0 and "already complete" not in again.stdout, again.stdout
    assert (folder / "summary.csv").read_bytes() != before


def test_case_4_another_configuration_writes_a_labelled_folder_and_the_report_refuses_it(student, clone):
    canonical = [clone / "data/results/fig3/summary.csv", clone / "paper/figures/fig3.png"]
    before = [path.read_bytes() for path in canonical]
    ran = replicate(student, clone, "+exp=fig3", "n_seeds=3", "node.days=1", "node.voltage_v=3.0")  # the issue's
    folder = "data/results/fig3-n_seeds=3__node.days=1.0__node.voltage_v=3.0"
    assert ran.returncode == 0 and f"{folder}/" in ran.stdout and "fig3/ untouched" in ran.stdout, ran.stdout
    assert (clone / folder / "fig3.png").is_file()  # its figure beside its tables
    assert [path.read_bytes() for path in canonical] == before
    # (that the report reads the committed canonical folders: test_cli's committed-report test)
    # a folder of another configuration where the canonical one belongs is refused
    elsewhere = student / "results"
    shutil.copytree(clone / folder, elsewhere / "fig3")
    line = one_line(replicate(clone, clone, "paper/README.md", str(elsewhere), module="replicate.report"))
    assert line == (
        f"error: {elsewhere}/fig3/: not fig3's own configuration (it differs in n_seeds, node.days, node.voltage_v): "
        "the report reads only those; rerun python -m replicate +exp=fig3"
    )


def test_case_5_the_gymnasium_envs_check_rewards_and_their_parameters(student, clone):
    code = (
        "import gymnasium as gym\nimport replicate.envs\n"
        "for kwargs in ({'reward': 'my_rewards.py:nan_when_empty'}, {'reward': 'R1', 'reward_params': {'bta': 0.9}}):\n"
        "    try:\n        gym.make('replicate/BodyNode-v0', **kwargs)\n"
        "    except ValueError as exc:\n        print(exc)\n"
    )
    ran = subprocess.run([sys.executable, "-c", code], cwd=student, capture_output=True, text=True, timeout=120)
    lines = ran.stdout.splitlines()
    assert ran.returncode == 0 and len(lines) == 2, ran.stderr
    assert lines[0].startswith("reward nan_when_empty returned NaN at battery_after=0.0")
    assert lines[1].startswith("reward_params.bta: no reward of this run takes it (did you mean beta?)")
