"""The reward zoo's leaderboard (``+exp=reward_zoo``) on small runs: its shape, ranks, Pareto front,
normalisation anchors, the word ``zoo``, and a student's reward in a labelled folder.

Two zoo-like rewards are registered here for the tests (one per node, beside the zoo's own, which
apply to both), and removed after."""

from __future__ import annotations

import numpy as np
import pytest

from replicate.agent import QLearning
from replicate.analysis.arms import expand_zoo
from replicate.analysis.leaderboard import aggregates, normalise, pareto_front
from replicate.experiments.reward_zoo import RANDOM, run_reward_zoo
from replicate.experiments.spec import BuoyRewardsOptions, RunSpec
from replicate.models.buoy import Buoy
from replicate.report import reward_zoo_block
from replicate.rewards import REWARDS
from replicate.schema import default_reward_params
from replicate.zoo import ZOO, ZooEntry, zoo_reward

STUDENT = "def r8(perf, battery_after):\n    return 0.5 * perf + 0.5 * battery_after\n"


@pytest.fixture
def zoo():
    """Two small zoo-like rewards: ``zb`` for the body node, ``zy`` for the buoy."""

    def entry(name, node):
        return ZooEntry(name, "test", "none", "tests/test_reward_zoo.py", (node,), "a test reward")

    zoo_reward(entry("zb", "body"))(lambda perf, battery_after: perf * battery_after)
    zoo_reward(entry("zy", "buoy"))(lambda perf, battery_before: perf * battery_before)
    yield ["zb", "zy"]
    for name in ("zb", "zy"):
        ZOO.pop(name, None)
        REWARDS.pop(name, None)


def published(node: str) -> list[str]:
    """The zoo's rewards for ``node``, in ZOO's order (the fixture's last)."""
    return [name for name, entry in ZOO.items() if node in entry.nodes]


def test_the_word_zoo_is_every_published_reward_for_the_node(zoo):
    assert expand_zoo(["zoo", "my.py:r8"], "buoy") == ["R6", "R7", *published("buoy"), "my.py:r8"]
    assert expand_zoo(["R2", "zoo"], "body") == ["R2", "R1", "R3", "R4", "R5", *published("body")]
    assert "zy" in published("buoy") and "zy" not in published("body")


def test_pareto_front_and_normalisation_anchors():
    assert pareto_front([1, 2, 3, 2], [1, 2, 3, 3]).tolist() == [True, True, True, False]
    assert normalise([0.3, 0.9], 0.3, 0.9).tolist() == [0.0, 1.0]


def test_aggregates_are_rliables_with_ranks_and_intervals():
    """The points are rliable's; the bootstrap's vectorised statistic must compute the same
    numbers, or the intervals would be of another statistic."""
    from rliable import metrics

    from replicate.analysis.leaderboard import _statistic

    rng = np.random.default_rng(0)
    scores = {"a": rng.random((20, 2)), "b": rng.random((20, 2)) * 1.5 - 0.2}
    x = np.stack(list(scores.values()))
    vectorised = _statistic(*(x[:, :, j] for j in range(x.shape[2])))
    rl = [metrics.aggregate_iqm, metrics.aggregate_mean, metrics.aggregate_median, metrics.aggregate_optimality_gap]
    for k, f in enumerate(rl):
        assert vectorised[k] == pytest.approx([f(s) for s in scores.values()]), f.__name__
    scores["b"] = scores["b"] + 1
    table = aggregates(scores, seed=0).set_index("reward")
    assert table.loc["a", "iqm"] == pytest.approx(metrics.aggregate_iqm(scores["a"]))
    assert table.loc[["b", "a"], "rank"].tolist() == [1, 2]
    assert (table["iqm_ci_low"] <= table["iqm"]).all() and (table["iqm"] <= table["iqm_ci_high"]).all()


def test_the_leaderboard_ranks_every_reward_on_its_node(zoo, solar_cache):
    node = Buoy(days=2, cache_dir=str(solar_cache))
    spec = RunSpec(node, QLearning(), ["zoo"], default_reward_params(), 0, 4)
    result = run_reward_zoo(spec, BuoyRewardsOptions(n_runs=2))
    board = result.tables["leaderboard"]
    assert sorted(board[board["node"] == "body"]["reward"]) == sorted(
        ["R1", "R2", "R3", "R4", "R5", *published("body")]
    )
    assert sorted(board[board["node"] == "buoy"]["reward"]) == sorted(["R6", "R7", *published("buoy")])
    for _, g in board.groupby("node"):
        assert g["rank"].min() == 1 and (g["rank_ci_low"] <= g["rank"]).all() and (g["rank"] <= g["rank_ci_high"]).all()
    assert set(board["source"]) == {"paper", "zoo"}
    per_seed = result.tables["per_seed"]
    assert set(per_seed["scenario"]) == {"body", "buoy 5.2 Ah", "buoy 3.2 Ah"}
    # the random policy's runs are the 0 anchor: their mean score is 0 on every scenario
    random = per_seed[per_seed["reward"] == RANDOM].groupby("scenario")["score"].mean()
    assert np.allclose(random, 0)
    measures = result.tables["measures"]
    assert measures.groupby("scenario")["pareto"].any().all()  # every scenario has a front
    assert not measures[measures["reward"] == RANDOM]["pareto"].any()
    assert "learned_fraction" not in set(measures[measures["node"] == "body"]["metric"])
    text = result.texts["leaderboard.md"]
    assert text.index("**QoS**") < text.index("## Ranking") and "Pareto front" in text
    section = reward_zoo_block({"reward_zoo": result.tables})  # the report's section, from the tables
    assert "**body node**: first by the IQM" in section and "R6 rank" in section and "R7 rank" in section


def test_a_students_reward_joins_in_a_labelled_folder(zoo, tmp_path, main_in_process):
    (tmp_path / "my_reward.py").write_text(STUDENT)
    proc = main_in_process(
        "+exp=reward_zoo", "rewards=[zoo,my_reward.py:r8]", "n_seeds=3", "node.days=1", "options.n_runs=2", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert not (tmp_path / "data/results/reward_zoo").exists()  # never the committed folder
    (folder,) = (tmp_path / "data/results").glob("reward_zoo-zoo-r8*")
    import pandas as pd

    board = pd.read_csv(folder / "leaderboard.csv")
    assert set(board[board["reward"] == "r8"]["node"]) == {"body", "buoy"}  # names no node: on both
    assert set(board[board["reward"] == "r8"]["source"]) == {"yours"}
    assert (folder / "reward_zoo.png").exists()


def test_the_word_zoo_reaches_every_experiment(zoo):
    from replicate.compose import compose_experiment
    from replicate.jobs import validate

    body = ["R1", "R2", "R3", "R4", "R5", *published("body")]
    assert validate(compose_experiment("diagnose", ["rewards=[zoo]"])).spec.rewards == body
    assert validate(compose_experiment("buoy_rewards", ["rewards=[zoo]"])).spec.rewards == [
        "R6",
        "R7",
        *published("buoy"),
    ]


def test_a_students_reward_that_fits_one_node_only_is_one_line_before_any_run(tmp_path, main_in_process):
    (tmp_path / "my_reward.py").write_text("def r9(perf, frequency_per_h):\n    return perf\n")
    proc = main_in_process("+exp=reward_zoo", "rewards=[zoo,my_reward.py:r9]", "n_seeds=2", "node.days=1", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "on the body node" in proc.stderr and "node=" in proc.stderr
    assert not (tmp_path / "data/results").exists() or not any((tmp_path / "data/results").iterdir())
