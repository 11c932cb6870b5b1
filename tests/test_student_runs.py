"""A student's reward never turns into a silent wrong number: each mistake of the coursework
path is one line and exit code 2 before anything runs; an edited reward reruns; a student's
run never overwrites the replication's results. Through the command line, from a temporary
folder with the student's own reward file."""

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from replicate import cli
from replicate.experiments import EXPERIMENTS

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"

REWARDS = """import math

import numpy as np


def good(perf, battery_after, fm_norm):
    return np.cos(perf - fm_norm) * battery_after


def too_big(perf):
    return 0.1 + 2.8 * perf


def scalar_cos(perf):
    return math.cos(perf)


def scalar_if(battery_after):
    return 1.0 if battery_after < 0.5 else 0.0


def divides(perf, capacity_mah):
    return perf * (1 / (capacity_mah - capacity_mah))  # capacity_mah is a Python float


def words(perf):
    return "high"


def log_of_empty(battery_after):
    return np.log(battery_after) / 10
"""
SMALL = ["n_seeds=2", "node.days=1"]
LABEL = "n_seeds=2__node.days=1.0"  # the folder label of SMALL (jobs.own_label)


@pytest.fixture
def student(tmp_path, monkeypatch):
    (tmp_path / "my_rewards.py").write_text(REWARDS)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run_main(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    out, err = capsys.readouterr()
    return exit_.value.code, out, err.splitlines()


def written(root: Path) -> list:
    return sorted(
        p.relative_to(root).as_posix()
        for p in root.rglob("*")
        if p.is_file() and p.name != "my_rewards.py" and "__pycache__" not in p.parts and "cache" not in p.parts
    )


@pytest.mark.parametrize(
    "reward, says",
    [
        ("too_big", "reward too_big returned values in [0.1, 2.9]"),  # (2) out of range
        ("scalar_cos", "hint: use numpy functions (np.cos"),  # (3) math on arrays
        ("scalar_if", "hint: use np.where(condition, a, b) instead of if/else"),  # (3) if on arrays
        ("divides", "reward divides raised ZeroDivisionError"),  # (3) it raises
        ("words", "reward words returned str, not numbers"),  # (3) not a number
        ("log_of_empty", "reward log_of_empty returned -inf at battery_after=0.0"),  # (4) NaN/inf when empty
    ],
)
def test_each_students_mistake_is_one_line_and_exit_2_before_anything_runs(student, capsys, reward, says):
    code, out, err = run_main(["+exp=fig3", *SMALL, f"rewards=[R1,my_rewards.py:{reward}]"], capsys)
    assert code == 2 and len(err) == 1 and says in err[0], err
    assert written(student) == []


def test_out_of_range_runs_clipped_only_when_asked(student, capsys):
    cli.main(["+exp=fig3", *SMALL, "rewards=[my_rewards.py:too_big]", "clip_rewards=true"])
    assert (student / f"data/results/fig3-too_big__clip_rewards=true__{LABEL}/summary.csv").exists()


def test_a_run_of_another_configuration_writes_a_labelled_folder_never_the_replications(student, capsys):
    """Only the experiment's own configuration writes data/results/fig3/ and paper/figures/:
    other seeds, node keys, rewards or reward parameters each write a folder of their own,
    labelled by what differs (tests/test_coursework_cli.py runs it against a clone)."""
    cli.main(["+exp=fig3", *SMALL])
    own = (student / f"data/results/fig3-{LABEL}/summary.csv").read_bytes()
    cli.main(["+exp=fig3", *SMALL, "rewards=[R1,R5,my_rewards.py:good]"])
    out = capsys.readouterr().out
    assert (student / f"data/results/fig3-{LABEL}/summary.csv").read_bytes() == own
    table = pd.read_csv(student / f"data/results/fig3-R1-R5-good__{LABEL}/summary.csv")
    assert set(table["reward"]) == {"R1", "R5", "good"}
    assert (student / f"data/results/fig3-R1-R5-good__{LABEL}/fig3.png").exists()  # the figure beside its tables
    assert f"data/results/fig3-R1-R5-good__{LABEL}/" in out and "data/results/fig3/ untouched" in out
    cli.main(["+exp=fig3", *SMALL, "reward_params.beta=0.7"])  # the paper's rewards, another beta
    assert (student / f"data/results/fig3-{LABEL}__reward_params.beta=0.7/summary.csv").exists()
    assert not (student / "data/results/fig3").exists() and not (student / "paper").exists()


def test_the_label_is_short_and_names_what_differs():
    from replicate.compose import compose_experiment
    from replicate.jobs import comparable_config, own_label

    def label(name, *overrides):
        return own_label(name, comparable_config(compose_experiment(name, list(overrides))))

    assert label("fig3", "paths.results=elsewhere", "progress=true", "skip_completed=true") is None
    assert label("fig4", "paths.cache=elsewhere") is None  # the buoy's cache_dir follows paths.cache
    assert label("fig3", "n_seeds=50") == "n_seeds=50"
    assert label("fig3", "seed=1", "fix_environment=true") == "fix_environment=true__seed=1"
    assert label("fig3", "rewards=[R1,R5]", "agent.gamma=0.5") == "R1-R5__agent.gamma=0.5"
    many = label("diagnose", "node=buoy", "rewards=[R6]")  # a section of many keys: named, and a hash
    assert many.startswith("R6__node-h") and len(many) < 30 and many == label("diagnose", "rewards=[R6]", "node=buoy")


@pytest.mark.schedule_first(10)
def test_an_edited_reward_reruns_in_a_resumed_sweep(student, main_in_process):
    """(1) The completeness key holds the reward file's content: edit it, rerun, it reruns, with
    the edited reward even in the same process (a notebook's kernel: the file is loaded again)."""
    args = ["-m", "+exp=fig3", *SMALL, "rewards=[R5,my_rewards.py:good]", "seed=0,1"]
    first = main_in_process(*args, cwd=student)
    assert first.returncode == 0, first.stderr
    again = main_in_process(*args, cwd=student)
    assert again.stdout.count("already complete") == 2, again.stdout

    def summaries():
        return {p.parent.name: p.read_bytes() for p in (student / "data/sweeps/fig3").glob("*/*/oracle.csv")}

    before = summaries()
    (student / "my_rewards.py").write_text(REWARDS.replace("np.cos(perf - fm_norm)", "np.cos(perf - fm_norm) ** 2"))
    edited = main_in_process(*args, cwd=student)
    assert edited.returncode == 0, edited.stderr
    assert "already complete" not in edited.stdout, edited.stdout
    after = summaries()
    assert len(before) == 2 and after.keys() == before.keys()
    assert all(after[k] != before[k] for k in before), "the edited reward ran, not the one imported before"


@pytest.mark.parametrize("name", [n for n in EXPERIMENTS if (NOTEBOOKS / f"{n}.ipynb").exists()])
def test_a_notebook_run_with_its_default_seeds_writes_the_replications_own_folders(name):
    """A notebook's default n_seeds is the experiment's own, and run_experiment's paths change no
    number: run as committed, it writes data/results/<name>/ (python -m replicate.all composes
    each experiment without overrides: its own configuration by definition)."""
    from replicate.compose import compose_experiment
    from replicate.jobs import comparable_config, own_label
    from replicate.notebook import PATHS

    cells = json.loads((NOTEBOOKS / f"{name}.ipynb").read_text())["cells"]
    parameters = "".join(next(c for c in cells if c["cell_type"] == "code")["source"])
    n_seeds = re.search(r'"REPLICATE_N_SEEDS", (\d+)', parameters)[1]
    paths = [f"paths.{key}=/elsewhere/{where}" for key, where in PATHS.items()]
    assert (
        own_label(name, comparable_config(compose_experiment(name, [f"n_seeds={n_seeds}", "seed=0", *paths]))) is None
    )
