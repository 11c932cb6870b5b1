"""Configs compose, the command line runs, and bad input gets a clear error with nothing written."""

import os
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pandas as pd
import pytest
from hydra import compose, initialize_config_module

from replicate import cli
from replicate.errors import ConfigError, RewardError

EXPERIMENTS = sorted(p.name[:-5] for p in resources.files("replicate.conf").joinpath("exp").iterdir()
                     if p.name.endswith(".yaml"))


def compose_exp(name, *overrides):
    with initialize_config_module("replicate.conf", version_base="1.3"):
        return compose("config", overrides=[f"+exp={name}", *overrides])


def run_cli(*args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    return subprocess.run([sys.executable, "-m", "replicate", *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=300)


def test_every_experiment_is_in_the_run_order():
    assert set(EXPERIMENTS) == set(cli.ORDER)


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_config_composes(name):
    cfg = compose_exp(name)
    assert cfg.experiment == name
    assert isinstance(cfg.seed, int) and cfg.n_seeds >= (30 if name == "dqn" else 100)
    cli.build_node(cfg)


def test_cli_runs_fig3_in_a_temporary_directory(tmp_path):
    proc = run_cli("+exp=fig3", "n_seeds=4", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_csv(tmp_path / "data/results/fig3/consumption.csv")
    assert len(table) == 4 * 5 * 3  # seeds x rewards x activities
    assert (tmp_path / "paper/figures/fig3.png").stat().st_size > 10_000
    assert (tmp_path / "data/results/fig3/metadata.json").exists()


def test_a_students_reward_file_runs_from_the_command_line(tmp_path):
    (tmp_path / "my_reward.py").write_text(
        "import numpy as np\n\ndef r8(perf, battery_after, fm_norm):\n    return np.cos(perf - fm_norm) * battery_after\n")
    proc = run_cli("+exp=fig3", "n_seeds=3", "rewards=[R1,my_reward.py:r8]", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_csv(tmp_path / "data/results/fig3/summary.csv")
    assert set(table["reward"]) == {"R1", "r8"}


@pytest.mark.parametrize("args, key", [
    (["+exp=fig3", "seed=abc"], "seed"),
    (["+exp=fig3", "n_seeds=-3"], "n_seeds"),
    (["+exp=fig3", "rewards=[R1,nofile.py:r8]"], "rewards"),
])
def test_bad_input_on_the_command_line_exits_cleanly(tmp_path, args, key):
    proc = run_cli(*args, cwd=tmp_path)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert key in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_unknown_experiment_lists_the_known_ones(tmp_path):
    proc = run_cli("+exp=fig99", cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "fig3" in proc.stderr and "table5" in proc.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("exp, overrides, key", [
    ("fig3", ["n_seeds=0"], "n_seeds"),
    ("fig3", ["seed=1.5"], "seed"),
    ("fig3", ["node.capacity_mah=-100"], "node.capacity_mah"),
    ("fig3", ["reward_params.beta=1.5"], "reward_params.beta"),
    ("fig3", ["reward_params.delta_b_reading=bogus"], "reward_params.delta_b_reading"),
    ("fig3", ["rewards=[R1,R9]"], "rewards"),
    ("fig3", ["agent.gamma=2"], "agent.gamma"),
    ("fig3", ["+options.nonsense=1"], "options"),
    ("fig3", ["fix_environment=maybe"], "fix_environment"),
    ("fig4", ["node.capacity_ah=0"], "node.capacity_ah"),
    ("fig4", ["node.days=400"], "node.days"),
    ("fig4", ["node.start_date=2021-02-30"], "node.start_date"),
    ("fig4", ["node.mounting=on_a_stick"], "node.mounting"),
    ("fig4", ["node.latitude_deg=95"], "node.latitude_deg"),
    ("fig4", ["reward_params.rho=[1,0.3,0.6,0]"], "reward_params.rho"),
    ("fig4", ["rewards=[R6,R7]"], "rewards"),
])
def test_bad_config_values_name_the_key_and_write_nothing(tmp_path, monkeypatch, exp, overrides, key):
    monkeypatch.chdir(tmp_path)
    cfg = compose_exp(exp, *overrides)
    with pytest.raises(ConfigError) as err:
        cli.run(cfg)
    assert str(err.value).startswith(key)
    assert list(Path(tmp_path).iterdir()) == []


def test_cli_runs_a_buoy_figure(tmp_path):
    proc = run_cli("+exp=fig7", "n_seeds=3", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "paper/figures/fig7.png").exists()
    per_seed = pd.read_csv(tmp_path / "data/results/fig7/per_seed.csv")
    assert len(per_seed) == 3 and set(per_seed["reward"]) == {"R7"}
    assert list((tmp_path / "data/cache/solar").glob("*.npz"))


def test_a_reward_returning_nan_stops_the_run_before_writing(tmp_path, monkeypatch):
    (tmp_path / "bad.py").write_text("def nan_reward(perf):\n    return perf * float('nan')\n")
    monkeypatch.chdir(tmp_path)
    cfg = compose_exp("fig3", "n_seeds=2", "rewards=[bad.py:nan_reward]")
    with pytest.raises(RewardError, match="non-finite"):
        cli.run(cfg)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["__pycache__", "bad.py"] or \
        sorted(p.name for p in tmp_path.iterdir()) == ["bad.py"]


def test_a_reward_of_the_wrong_shape_stops_the_run(tmp_path, monkeypatch):
    (tmp_path / "bad.py").write_text("def short(perf):\n    return perf[:1]\n")
    monkeypatch.chdir(tmp_path)
    cfg = compose_exp("fig3", "n_seeds=2", "rewards=[bad.py:short]")
    with pytest.raises(RewardError, match="shape"):
        cli.run(cfg)
    assert not (tmp_path / "data").exists()


def test_body_sensitivity_records_a_status_for_every_claim_and_variation():
    from replicate.agent import QLearning
    from replicate.claims import CLAIMS
    from replicate.experiments.body import run_body_sensitivity
    from replicate.models.body_node import BodyNode

    result = run_body_sensitivity(BodyNode(days=1), QLearning(), ["R1", "R2", "R3", "R4", "R5"], {"beta": 0.3},
                                  seed=0, n_seeds=10, variations=(("agent", "gamma", (0.5,)), ("node", "voltage_v", (3.0,))))
    table = result.tables["sensitivity"]
    body_claims = {c.id for c in CLAIMS if set(c.experiments) <= {"fig3", "table5"}}
    assert set(table["claim"]) == body_claims
    assert set(table["variation"]) == {"default", "gamma=0.5", "voltage_v=3.0"}
    assert table["status"].isin(["replicated", "partly", "not replicated"]).all()


def test_the_committed_report_matches_the_committed_results():
    """The report's generated blocks cannot drift from data/results: regenerating them from the
    committed results must change nothing (rerun python -m replicate.all after a model change)."""
    from replicate import report
    from replicate.claims import load_results

    root = Path(__file__).resolve().parents[1]
    text = (root / "paper/README.md").read_text()
    results = load_results(root / "data/results")
    blocks = {"claims": report.claims_block(results), "parameters": report.parameters_block(),
              "table5": report.table5_block(root / "data/results")}
    assert report.fill(text, blocks) == text


def test_report_without_results_exits_cleanly(tmp_path):
    from replicate import report

    assert report.main([str(tmp_path / "README.md"), str(tmp_path / "results")]) == 2


def test_cli_runs_from_a_folder_that_holds_the_report(tmp_path):
    """From the repository root (where paper/README.md exists) a single run works."""
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper/README.md").write_text("report\n")
    proc = run_cli("+exp=fig3", "n_seeds=2", "node.days=1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("args, key", [
    (["+exp=fig3", "node.fm_walk_hz=[1.9]"], "node.fm_walk_hz"),
    (["+exp=fig3", "node.fm_thresholds_hz=[1,2,3]"], "node.fm_thresholds_hz"),
    (["+exp=fig3", "rewards=R1"], None),
    (["+exp=fig3", "reward_params=null"], None),
    (["+exp=table5", "options.beta_sweep=0.5"], "options.beta_sweep"),
    (["+exp=table5", "options.beta_sweep=[0.5,0.5]"], "options.beta_sweep"),
    (["+exp=learning_time", "options.capacities_ah=5.2"], "options.capacities_ah"),
    (["+exp=learning_time", "rewards=[R7]"], "rewards"),
    (["+exp=fig3", "rewards=[R6]"], "rewards"),
    (["+exp=fig4", "node.frequencies_per_h=[1,2,3,4,5,6,7,8,9,10,11,12,13]"], "node.frequencies_per_h"),
    (["+exp=fig3", "node.harvest_power_uw=[a,b,c]"], "node.harvest_power_uw"),
])
def test_more_bad_input_gives_one_line_and_no_traceback(tmp_path, args, key):
    proc = run_cli(*args, "n_seeds=2", "node.days=1", cwd=tmp_path)
    assert "Traceback" not in proc.stderr, proc.stderr
    if key is None:  # accepted: a lone reward name, or no reward parameters
        assert proc.returncode == 0, proc.stderr
    else:
        assert proc.returncode == 2 and key in proc.stderr, proc.stderr
        assert not (tmp_path / "data/results").exists()
