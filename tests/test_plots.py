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
from replicate.models.body_node import BodyNode  # noqa: E402


def test_figure3_names_the_nodes_largest_current():
    node = BodyNode(action_current_ma=(0.5, 0.4, 0.3, 0.2, 0.1))
    result = run_fig3(node, QLearning(), ["R3"], {}, seed=0, n_seeds=2)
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
    summary = pd.DataFrame({"method": [*METHODS, "dqn - tabular"], "learning_time_days": [1.0, 2.0, -1.0],
                            "ci_low": [0.5, 1.5, -1.5], "ci_high": [1.5, 2.5, -0.5],
                            "learned_fraction": [1.0, 0.5, np.nan]})
    top = plots.plot_dqn_comparison(band, summary, title="t")
    labels = top.get_legend_handles_labels()[1]
    assert [label.split()[0] for label in labels] == list(METHODS)
    # R6's band edges are drawn on the battery panel
    levels = sorted({line.get_ydata()[0] for line in top.get_lines() if line.get_linestyle() == ":"})
    assert levels == pytest.approx(paper.R6_BANDS)
