"""Coursework: any reward diagnosed before learning, compared on the buoy in one table and one
figure, learning-time curves, and censored runs never shown as learnt."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from replicate.agent import QLearning
from replicate.diagnosis import diagnose, diagnosis_markdown, diagnosis_table, learned_agreement
from replicate.engine import Arm, simulate
from replicate.experiments.body import run_fig3, run_table5
from replicate.experiments.spec import RunSpec, Table5Options
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy

ROOT = Path(__file__).resolve().parents[1]
STUDENT_REWARDS = '''import numpy as np


def r8(perf, battery_after, fm_norm):
    """Body node: measure as often as the wearer moves, scaled by the battery level."""
    return battery_after * (1 - np.abs(perf - fm_norm))


def r8b(perf, battery_after):
    """Buoy: R7 with the weight B replaced by B**2."""
    weight = battery_after**2
    return perf * weight + battery_after * (1 - weight)
'''


# --- diagnosis -----------------------------------------------------------------------------------
@pytest.mark.parametrize("reward", ["R1", "R2", "R3", "R4"])
def test_r1_to_r4_cannot_adapt_on_the_body_node(reward):
    """The report's argument: the same action is best whatever the wearer does."""
    d = diagnose(BodyNode(), Arm.make(reward, {"beta": 0.3}), seed=0, n_runs=20)
    assert not d.adapts
    assert len(set(d.policy.tolist())) == 1
    assert (d.gap > 0).all()  # a strict optimum, not a tie


def test_r5_can_adapt_on_the_body_node():
    d = diagnose(BodyNode(), Arm.make("R5", {}), seed=0, n_runs=20)
    assert d.adapts
    assert d.policy[0] != d.policy[2]  # relax and run call for different actions


def test_r6s_optimum_depends_on_the_battery_bin_and_r7s_does_not(solar_cache):
    buoy = Buoy(cache_dir=solar_cache)
    r6 = diagnose(buoy, Arm.make("R6", {"rho": [1.0, 0.6, 0.3, 0.0]}), seed=0, gamma=0.8)
    r7 = diagnose(buoy, Arm.make("R7", {}), seed=0, gamma=0.8)
    assert r6.adapts and len(set(r6.policy.tolist())) > 1
    assert not r7.adapts and len(set(r7.policy.tolist())) == 1


def test_a_reward_with_the_same_value_for_every_action_is_a_tie_and_cannot_adapt():
    d = diagnose(BodyNode(days=1), Arm.make(lambda battery_before: battery_before * 0 + 0.5, {}), seed=0, n_runs=3)
    assert d.optimal_sets.all() and (d.gap == 0).all() and not d.adapts


def test_the_learned_policy_is_put_beside_the_optimal_one():
    node = BodyNode(days=1)
    arms = [Arm.make("R3", {}), Arm.make("R5", {})]
    sim = simulate(node, arms, QLearning(), seed=0, n_seeds=6)
    for i, arm in enumerate(arms):
        table = learned_agreement(diagnose(node, arm, n_runs=5), sim, i)
        assert len(table) == node.n_states
        assert table["learned_agreement"].between(0, 1).all()
        assert table["learned_action"].between(1, node.n_actions).all()


def test_a_state_no_run_visited_reads_not_visited_rather_than_a_chance_agreement():
    node, arm = BodyNode(days=1), Arm.make("R5", {})
    sim = simulate(node, [arm], QLearning(), seed=0, n_seeds=4)
    sim.state = np.where(sim.state == 2, 1, sim.state)  # as if no run had seen the wearer run
    d = diagnose(node, arm, n_runs=5)
    learned = learned_agreement(d, sim, 0)
    assert learned["visited_fraction"].tolist() == [1.0, 1.0, 0.0]
    assert learned.loc[2, ["learned_agreement", "learned_action"]].isna().all()
    assert learned.loc[:1, "learned_action"].between(1, node.n_actions).all()
    run = markdown_rows(diagnosis_markdown(node, diagnosis_table(node, [d], [learned]), [d]))[2]
    assert run["state"] == "run" and run["learned action"] == "not visited" and run["visited"] == "0%"
    assert run["learned agreement"] == ""


def markdown_rows(text: str, table: int = 0) -> list[dict]:
    """The rows of the ``table``-th Markdown table of ``text``, as dicts by column header."""
    tables, lines = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            lines.append([cell.strip() for cell in line.strip().strip("|").split("|")])
        elif lines:
            tables.append([dict(zip(lines[0], cells)) for cells in lines[2:]])
            lines = []
    return tables[table]


def test_diagnose_from_the_command_line_with_a_students_reward(tmp_path, main_in_process):
    (tmp_path / "my_rewards.py").write_text(STUDENT_REWARDS)
    proc = main_in_process(
        "+exp=diagnose",
        "rewards=[R1,R5,my_rewards.py:r8]",
        "n_seeds=3",
        "node.days=1",
        "options.n_runs=5",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "data/results/diagnose-R1-R5-r8__n_seeds=3__node.days=1.0__options.n_runs=5"  # labelled
    table = pd.read_csv(out / "diagnosis.csv")
    assert set(table["reward"]) == {"R1", "R5", "r8"} and len(table) == 3 * 3
    verdicts = table.groupby("reward")["adapts"].first()
    assert not verdicts["R1"] and verdicts["R5"]
    for column in (
        "optimal_action",
        "optimal_current_ma",
        "gap",
        "learned_agreement",
        *(f"expected_reward_a{a}" for a in range(1, 6)),
    ):
        assert table[column].notna().all(), column
    text = (out / "diagnosis.md").read_text()
    assert "R1 cannot adapt" in text and "R5 can adapt" in text
    assert [row["reward"] for row in markdown_rows(text)] == ["R1"] * 3 + ["R5"] * 3 + ["r8"] * 3
    assert (out / "diagnose.png").stat().st_size > 10_000


# --- buoy_rewards --------------------------------------------------------------------------------
def test_buoy_rewards_compares_a_students_reward_with_r6_and_r7(tmp_path, main_in_process):
    (tmp_path / "my_rewards.py").write_text(STUDENT_REWARDS)
    proc = main_in_process(
        "+exp=buoy_rewards",
        "rewards=[R6,my_rewards.py:r8b]",
        "n_seeds=5",
        "node.days=3",
        "options.capacities_ah=[3.2]",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    (out,) = (tmp_path / "data/results").glob("buoy_rewards-R6-r8b__n_seeds=5__node.days=3__options*")  # labelled
    table = pd.read_csv(out / "comparison.csv")
    assert set(table["reward"]) == {"R6", "r8b", "R7"}
    # R7 was not asked for: it is there as a reference arm, and marked so
    assert table.groupby("reward")["reference"].first().to_dict() == {"R6": False, "R7": True, "r8b": False}
    metrics = {
        "learned_fraction",
        "median_learning_days",
        "restricted_mean_learning_days",
        "fraction_below_25",
        "emptied_fraction",
        "mean_fs",
        "energy_wh_per_day",
    }
    assert set(table["metric"]) == metrics
    student = table[(table["reward"] == "r8b") & (table["metric"] != "median_learning_days")]
    for ref in ("R6", "R7"):
        for column in (f"minus_{ref}", f"minus_{ref}_ci_low", f"minus_{ref}_ci_high"):
            assert student[column].notna().all(), column
        assert (student[f"minus_{ref}_ci_low"] <= student[f"minus_{ref}"] + 1e-12).all()
        assert (student[f"minus_{ref}"] <= student[f"minus_{ref}_ci_high"] + 1e-12).all()
    # a reward against itself differs by nothing
    own = table[(table["reward"] == "R6") & (table["metric"] != "median_learning_days")]
    assert (own["minus_R6"] == 0).all()
    assert "r8b" in (out / "comparison.md").read_text()
    per_seed = pd.read_csv(out / "per_seed.csv")
    assert len(per_seed) == 3 * 5
    censored = per_seed[~per_seed["learned"]]
    assert censored["learning_time_days"].isna().all()
    assert (censored["learning_status"] == "not learnt within 3 days").all()
    curves = pd.read_csv(out / "learned_by_day.csv")
    assert set(curves["reward"]) == {"R6", "r8b", "R7"}
    assert set(pd.read_csv(out / "diagnosis.csv")["reward"]) == {"R6", "r8b", "R7"}
    assert (out / "buoy_rewards.png").stat().st_size > 10_000


def test_a_body_run_with_a_students_reward_writes_a_hand_in_comparison(tmp_path, main_in_process):
    """Either node: fig3 with a student's reward writes comparison.csv and comparison.md beside its
    tables, with CIs and paired differences against the paper's rewards of the run (same wearers)."""
    (tmp_path / "my_rewards.py").write_text(STUDENT_REWARDS)
    proc = main_in_process("+exp=fig3", "rewards=[R1,R5,my_rewards.py:r8]", "n_seeds=4", "node.days=1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (out,) = (tmp_path / "data/results").glob("fig3-R1-R5-r8*")  # labelled: not fig3's own configuration
    table = pd.read_csv(out / "comparison.csv").set_index(["reward", "metric"])
    assert table["reference"].groupby("reward").first().to_dict() == {"R1": True, "R5": True, "r8": False}
    assert (table["ci_low"] <= table["value"] + 1e-12).all() and (table["value"] <= table["ci_high"] + 1e-12).all()
    assert (table.loc["R1", "minus_R1"] == 0).all() and table.loc["r8", ["minus_R1", "minus_R5"]].notna().all().all()
    per_run = pd.read_csv(out / "consumption.csv").query("activity == 'run'").set_index(["reward", "run"])
    rise = per_run["consumption_norm"]["r8"] - per_run["consumption_norm"]["R5"]  # paired: run k against run k
    assert table.loc[("r8", "consumption_run"), "minus_R5"] == pytest.approx(rise.mean(), rel=1e-4)  # CSV digits
    text = (out / "comparison.md").read_text()
    assert [r["reward"] for r in markdown_rows(text)] == ["R1", "R5", "r8"]
    assert [r["reward"] for r in markdown_rows(text, 2)] == ["R1", "r8"] and "minus R5 (same wearer)" in text
    # the paper's rewards alone: no comparison; Table 5 with a student's reward: the same one
    node = BodyNode(days=1)
    assert "comparison.md" not in run_fig3(RunSpec(node, QLearning(), ["R1", "R5"], {}, seed=0, n_seeds=2)).texts
    spec = RunSpec(node, QLearning(), ["R1", f"{tmp_path}/my_rewards.py:r8"], {}, seed=0, n_seeds=2)
    assert "comparison.md" in run_table5(spec, Table5Options(beta_sweep=[0.1, 0.9])).texts


def test_a_median_not_reached_is_said_so_not_given_a_day_count():
    from replicate.experiments.coursework import compare_rewards

    n = 4
    per_seed = pd.DataFrame(
        {
            "capacity_ah": 3.2,
            "days": 21,
            "run": np.tile(np.arange(n), 2),
            "reward": ["R6"] * n + ["R7"] * n,
            "learned": [False] * n + [True, True, True, False],
            "learning_time_days": [np.nan] * n + [2.0, 3.0, 4.0, np.nan],
            "restricted_learning_days": [21.0] * n + [2.0, 3.0, 4.0, 21.0],
            "fraction_below_25": 0.0,
            "emptied_battery": False,
            "mean_fs": 0.5,
            "energy_wh_per_day": 10.0,
        }
    )
    table = compare_rewards(per_seed, set(), seed=0).set_index(["reward", "metric"])
    assert np.isnan(table.loc[("R6", "median_learning_days"), "value"])
    assert "not reached" in table.loc[("R6", "median_learning_days"), "text"]
    assert table.loc[("R7", "median_learning_days"), "value"] == 3.0
    assert table.loc[("R6", "learned_fraction"), "value"] == 0.0
    assert table.loc[("R7", "restricted_mean_learning_days"), "minus_R6"] == pytest.approx(np.mean([2, 3, 4, 21]) - 21)


# --- learning-time curves and censored runs ------------------------------------------------------
def test_learning_time_writes_the_fraction_learnt_by_day(solar_cache):
    from replicate.experiments.buoy import run_learning_time
    from replicate.experiments.spec import LearningTimeOptions, RunSpec

    result = run_learning_time(
        RunSpec(Buoy(days=3, cache_dir=solar_cache), QLearning(), ["R6", "R7"], {}, seed=0, n_seeds=5),
        LearningTimeOptions(capacities_ah=[5.2, 3.2], tolerance_sweep=[0.1]),
    )
    curves = result.tables["learned_by_day"]
    assert list(curves.columns) == ["reward", "capacity_ah", "day", "fraction", "low", "high"]
    per_seed = result.tables["per_seed"]
    for (reward, cap), g in curves.groupby(["reward", "capacity_ah"]):
        assert (np.diff(g["fraction"]) >= 0).all()
        assert ((g["low"] <= g["fraction"] + 1e-12) & (g["fraction"] <= g["high"] + 1e-12)).all()
        assert g["day"].iloc[0] == 0 and g["day"].iloc[-1] == 3
        runs = per_seed[(per_seed["reward"] == reward) & (per_seed["capacity_ah"] == cap)]
        # every run is censored at the same window, so by its end the curve is the learned fraction
        assert g["fraction"].iloc[-1] == pytest.approx(runs["learned"].mean())


def _texts(fig):
    """Every text of the figure's axes, their legends' included."""
    legends = [t for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    return [t.get_text() for ax in fig.axes for t in ax.texts] + [t.get_text() for t in legends]


def test_a_censored_seed_says_not_learnt_in_the_buoy_figure():
    from replicate.plots import plot_buoy_trajectory

    days = np.arange(48 * 21) / 48
    band = pd.DataFrame({"day": days, **{f"{n}_q{q:02d}": 0.5 for n in ("soc", "fs_24h") for q in (5, 25, 50, 75, 95)}})
    rep = pd.DataFrame({"day": days, "run": 0, "soc": 0.5, "fs": 0.5, "fs_24h": 0.5, "dark_fraction": 0.0})
    censored = pd.DataFrame({"run": [0], "learning_time_days": [21.0], "learned": [False], "days": [21]})
    fig = plot_buoy_trajectory(band, rep, censored).figure
    texts = _texts(fig)
    assert any("not learnt within 21 days" in t for t in texts), texts
    assert not any("learnt at day" in t for t in texts)
    learnt = censored.assign(learning_time_days=[4.5], learned=[True])
    assert any("learnt at day 4.5" in t for t in _texts(plot_buoy_trajectory(band, rep, learnt).figure))


def test_the_buoy_figures_metadata_gives_the_censored_median(solar_cache):
    from replicate.experiments.buoy import run_buoy_figure
    from replicate.experiments.spec import RunSpec

    result = run_buoy_figure(RunSpec(Buoy(days=2, cache_dir=solar_cache), QLearning(), ["R7"], {}, seed=0, n_seeds=4))
    median = result.summary["median_learning_days"]
    assert len(median) == 3 and "learned_fraction" in result.summary
    if result.summary["learned_fraction"] < 0.5:
        assert median[0] is None  # not reached: no day count


# --- the tutorial through the README's command ---------------------------------------------------
@pytest.mark.schedule_first(20)
@pytest.mark.skipif(
    importlib.util.find_spec("nbconvert") is None,
    reason="nbconvert is not installed: pip install -c constraints.txt -e '.[notebooks]'",
)
def test_the_tutorial_runs_through_the_readmes_nbconvert_command(tmp_path):
    jupyter = Path(sys.executable).parent / "jupyter"
    from test_notebooks import SHORT

    env = {**os.environ, "REPLICATE_N_SEEDS": "2", "REPLICATE_ROOT": str(tmp_path), **SHORT}
    proc = subprocess.run(
        [
            str(jupyter),
            "nbconvert",
            "--to",
            "notebook",
            "--execute",
            "--output-dir",
            str(tmp_path),
            "--output",
            "new_reward.executed.ipynb",
            "notebooks/new_reward.ipynb",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "new_reward.executed.ipynb").is_file()
    assert not (ROOT / "notebooks/new_reward.executed.ipynb").exists()
    # what tests/test_notebooks.py checks of the other notebooks (it leaves this one to this test)
    import nbformat
    from test_notebooks import EXPECTED, stray_outputs

    for folder in EXPECTED["new_reward"][1]:
        (metadata,) = (tmp_path / "data/results").glob(f"{folder}[-_]*/metadata.json")
        assert json.loads(metadata.read_text())["seeds"]["n_seeds"] == 2, folder
    assert not (tmp_path / "paper").exists()  # the replication's figures: untouched
    executed = nbformat.read(tmp_path / "new_reward.executed.ipynb", as_version=4)
    assert not stray_outputs(executed), stray_outputs(executed)


@pytest.mark.parametrize(
    "args, key",
    [
        (["+exp=diagnose", "options.tie_tolerance=2"], "options.tie_tolerance"),
        (["+exp=diagnose", "options.n_runs=0"], "options.n_runs"),
        (["+exp=diagnose", "options.learned_policy=maybe"], "options.learned_policy"),
        (["+exp=buoy_rewards", "options.capacities_ah=5.2"], "options.capacities_ah"),
        (["+exp=buoy_rewards", "options.tolerance=1.5"], "options.tolerance"),
    ],
)
def test_bad_options_of_the_coursework_experiments_give_one_line_and_write_nothing(
    tmp_path, main_in_process, args, key
):
    proc = main_in_process(*args, "n_seeds=2", "node.days=1", cwd=tmp_path)
    assert proc.returncode == 2 and key in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "data/results").exists()
