"""Figures draw from the tables alone, and label what the tables measure (no typed numbers)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from replicate import paper, plots  # noqa: E402
from replicate.agent import QLearning  # noqa: E402
from replicate.experiments.body import run_fig3  # noqa: E402
from replicate.experiments.dqn import METHODS, method_band  # noqa: E402
from replicate.experiments.spec import RunSpec  # noqa: E402
from replicate.models.body_node import BodyNode  # noqa: E402


def test_figure3_names_the_nodes_largest_current():
    node = BodyNode(action_current_ma=(0.5, 0.4, 0.3, 0.2, 0.1))
    result = run_fig3(RunSpec(node, QLearning(), ["R3"], {}, seed=0, n_seeds=2))
    label = result.figures["fig3"].axes[0].get_ylabel()
    assert "0.5 mA" in label and "0.6278" not in label
    # without the node, the current is read back from the tables
    ax = plots.plot_consumption_by_activity(result.tables["consumption"], result.tables["summary"])
    assert "0.5 mA" in ax.get_ylabel()


class _Node:
    step_h = 0.5


def test_dqn_figure_draws_each_method_of_its_table_without_stable_baselines3():
    rng = np.random.default_rng(0)
    soc, fs = rng.uniform(size=(4, 97)), rng.uniform(size=(4, 96))
    band = pd.concat([method_band(_Node(), m, soc, fs) for m in METHODS], ignore_index=True)
    summary = pd.DataFrame(
        {
            "method": [*METHODS, "dqn - tabular"],
            "learning_time_days": [1.0, 2.0, -1.0],
            "ci_low": [0.5, 1.5, -1.5],
            "ci_high": [1.5, 2.5, -0.5],
            "learned_fraction": [1.0, 0.5, np.nan],
        }
    )
    top = plots.plot_dqn_comparison(band, summary, title="t")
    assert "dqn: restricted mean (tau = 2 d) 1.0 d" in top.figure.axes[1].texts[0].get_text()  # censored at 2 days
    labels = top.get_legend_handles_labels()[1]
    assert [label.split()[0] for label in labels] == list(METHODS)
    # R6's band edges are drawn on the battery panel
    levels = sorted({line.get_ydata()[0] for line in top.get_lines() if line.get_linestyle() == ":"})
    assert levels == pytest.approx(paper.R6_BANDS)


def test_figure3_draws_the_reference_policies_and_at_most_max_dots_per_bar():
    from replicate.analysis.body import policy_consumption

    node = BodyNode()
    result = run_fig3(RunSpec(node, QLearning(), ["R3"], {}, seed=0, n_seeds=5))
    ax = plots.plot_consumption_by_activity(
        result.tables["consumption"], result.tables["summary"], baselines=policy_consumption(node), max_dots=3
    )
    labels = ax.get_legend_handles_labels()[1]
    assert any(label.startswith("random (0.555)") for label in labels)
    assert any(label.startswith("always action 1") for label in labels)
    assert any(label.startswith("always action 5") for label in labels)
    assert all(len(c.get_offsets()) <= 3 for c in ax.collections if c.get_offsets().size and c.get_alpha() == 0.08)


def test_greedy_by_day_heatmap_leaves_unvisited_bins_blank():
    table = pd.DataFrame(
        {
            "day": [1, 1, 2, 2],
            "bin": [0, 1, 0, 1],
            "soc_low": [0, 0.5, 0, 0.5],
            "soc_high": [0.5, 1, 0.5, 1],
            "greedy_fs": [0.2, 1.0, 0.3, 1.0],
            "visited_fraction": [0.0, 1.0, 0.5, 1.0],
        }
    )
    ax = plots.plot_greedy_by_day(table)
    grid = np.ma.filled(np.ma.masked_invalid(ax.collections[0].get_array()), np.nan).reshape(2, 2)  # (bin, day)
    assert np.isnan(grid[0, 0])  # bin 0 on day 1: no run had been there
    assert grid[0, 1] == pytest.approx(0.3) and grid[1, 0] == pytest.approx(1.0)


def test_sensitivity_figure_is_in_percent_with_month_names_and_the_default_marked():
    rows = []
    for start in ("2021-01-01", "2021-10-01"):
        for reward, value in (("R6", 10.0), ("R7", 9.0), ("reduction R7 vs R6", 0.1)):
            rows.append(
                {
                    "start_date": start,
                    "mounting": "vertical_opposed",
                    "capacity_ah": 5.2,
                    "reward": reward,
                    "value": value,
                    "ci_low": value - 0.05,
                    "ci_high": value + 0.05,
                    "learned_fraction": 0.8,
                }
            )
    ax = plots.plot_sensitivity(pd.DataFrame(rows))
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks[0].startswith("Jan, vertical opposed") and "learnt 80%" in ticks[0]
    assert ax.get_xticklabels()[1].get_fontweight() == "bold"  # October, vertical opposed: the default
    assert "%" in ax.yaxis.get_major_formatter()(10.0, 0)


def test_figure3s_oracle_marks_every_tied_best_action(tmp_path):
    """A reward of the measurements alone ties actions 1 and 2 (both measure every minute): the
    oracle table marks both, the summary names both, and the figure ticks both currents."""
    (tmp_path / "measure.py").write_text("def measure(perf):\n    return perf\n")
    node = BodyNode(days=1)
    result = run_fig3(RunSpec(node, QLearning(), ["R5", f"{tmp_path}/measure.py:measure"], {}, seed=0, n_seeds=2))
    oracle = result.tables["oracle"]
    best = oracle[oracle["oracle"]].groupby(["reward", "state"])["action"].agg(list)
    assert best.loc["measure"].tolist() == [[1, 2]] * 3 and all(len(a) == 1 for a in best.loc["R5"])
    summary = result.tables["summary"].set_index("reward").loc["measure"]
    assert set(summary["oracle_actions"]) == {"1 2"}
    currents = np.asarray(node.action_current_ma) / max(node.action_current_ma)
    assert set(summary["oracle_consumption_low"]) == {currents[1]} and set(summary["oracle_consumption_high"]) == {1.0}
    ax = result.figures["fig3"].axes[0]
    ticks = {  # the horizontal segments over the second reward's bars (x > 0.5)
        round(float(seg[0, 1]), 6)
        for c in ax.collections
        if hasattr(c, "get_segments")
        for seg in c.get_segments()
        if len(seg) == 2 and seg[0, 1] == seg[1, 1] and seg[0, 0] > 0.5
    }
    assert ticks == {round(currents[1], 6), 1.0}
    assert any("tied best actions" in label for label in ax.get_legend_handles_labels()[1])


def _trajectory_tables(learned: bool):
    day = np.arange(0, 4.01, 0.5)
    rng = np.random.default_rng(0)
    band = pd.DataFrame({"day": day})
    for name in ("soc", "fs_24h"):
        for q, v in (("q05", 0.1), ("q25", 0.3), ("q75", 0.7), ("q95", 0.9)):
            band[f"{name}_{q}"] = v
    rep = pd.DataFrame({"day": day, "dark_fraction": (day % 1 > 0.5) * 1.0, "run": 3})
    rep["soc"], rep["fs_24h"], rep["fs"] = rng.uniform(size=(3, len(day)))
    rep.loc[::2, "fs"] = 1.0  # the executed Fs reaches its maximum
    per_seed = pd.DataFrame({"run": [3], "learning_time_days": [1.5 if learned else 4.0], "learned": [learned]})
    per_seed["days"] = 4
    greedy = pd.DataFrame(
        {"day": [1, 1, 2, 2], "bin": [0, 1, 0, 1], "soc_low": [0, 0.5, 0, 0.5], "soc_high": [0.5, 1, 0.5, 1]}
        | {"greedy_fs": [0.2, 1.0, 0.3, 1.0], "visited_fraction": [1.0, 1.0, 1.0, 1.0]}
    )
    return band, rep, per_seed, greedy


@pytest.mark.parametrize("learned", [True, False])
def test_trajectory_figure_keeps_its_annotations_in_the_axes_and_legends_off_the_data(learned):
    """Issue 24, item 9: the learning time sat under the legend and outside the axes, which
    pushed the heatmap's colorbar away; now a legend entry, and every legend sits above the data."""
    band, rep, per_seed, greedy = _trajectory_tables(learned)
    fig = plots.plot_buoy_trajectory(band, rep, per_seed, title="t", greedy_by_day=greedy).figure
    fig.canvas.draw()
    top, bottom, heat, bar = fig.axes
    note = "learnt at day 1.5" if learned else "not learnt within 4 days"
    assert any(note in t.get_text() for t in bottom.get_legend().get_texts())
    for ax in fig.axes:
        box = ax.get_window_extent()
        assert all(
            box.contains(*t.get_window_extent().p0) and box.contains(*t.get_window_extent().p1) for t in ax.texts
        )
        legend = ax.get_legend()
        if legend is None or ax is top:  # the top legend sits in the battery's empty lower-left
            continue
        extent = legend.get_window_extent()
        for line in ax.get_lines():
            xy = line.get_transform().transform(line.get_xydata())
            assert not any(extent.contains(x, y) for x, y in xy), line.get_label()
    assert bar.get_window_extent().x0 - heat.get_window_extent().x1 < 0.03 * fig.bbox.width  # colorbar attached


def test_learning_time_figure_names_its_restricted_means_and_plots_the_reduction_with_its_sign():
    """Issue 24: the black markers are restricted means (tau from the table), in the legend; the
    paper's reduction reads +81 %, as every reduction of the report."""
    per_seed = pd.DataFrame(
        {"capacity_ah": 5.2, "reward": ["R6", "R6", "R7", "R7"], "learning_time_days": [3.0, 7.0, 2.0, 7.0]}
        | {"learned": [True, False, True, False], "days": 7}
    )
    rows = [("R6", 5.0, 14), ("R7", 4.5, 3), ("reduction R7 vs R6", 0.1, np.nan)]
    cols = ("reward", "learning_time_days", "ci_low", "ci_high", "paper_days")
    summary = pd.DataFrame([dict(zip(cols, (r, v, v, v, d))) for r, v, d in rows]).assign(capacity_ah=5.2)
    labels = plots.plot_learning_times(per_seed, summary, 0.1).get_legend_handles_labels()[1]
    assert "restricted mean (tau = 7 d), 95 % CI" in labels
    assert any("R7 < 3 days (reduction +81 %)" in label for label in labels)
