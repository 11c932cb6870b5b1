"""The reward zoo's leaderboard: each node's ranking and its Pareto fronts."""

from __future__ import annotations

import numpy as np

from replicate.plots.common import CAPACITY_STYLES, axes_or_new, ci_err, reward_colours


def plot_leaderboard(board, measures, axes=None):
    """Per node (rows): the IQM of the normalised score with its 95 % interval per reward, best at
    the top (left); mean QoS against mean time below 25 % per reward and scenario, the Pareto
    front joined (right).

    Args:
        board: the leaderboard (columns node, reward, rank, iqm, iqm_ci_low, iqm_ci_high).
        measures: the measures table (columns node, scenario, reward, metric, value, pareto).
    """
    nodes = list(dict.fromkeys(board["node"]))
    axes = axes_or_new(axes, (11, 3.2 * len(nodes)), len(nodes), 2, squeeze=False)
    colours = reward_colours(list(dict.fromkeys(measures["reward"])))
    for (left, right), node in zip(axes, nodes):
        g = board[board["node"] == node].sort_values("rank", ascending=False)
        y = np.arange(len(g))
        err = ci_err(g["iqm"], g["iqm_ci_low"], g["iqm_ci_high"])
        left.errorbar(g["iqm"], y, xerr=err, fmt="o", color="k", ms=4, capsize=2)
        left.set_yticks(y, g["reward"])
        left.axvline(0, color="grey", ls=":", lw=1)
        left.axvline(1, color="grey", ls="--", lw=1)
        left.set_xlabel("IQM of the score (0 random policy, 1 QoS optimum)")
        left.set_title(f"{node} node: ranking")
        on_node = measures[measures["node"] == node]
        for j, (scenario, s) in enumerate(on_node.groupby("scenario", sort=False)):
            wide = s.pivot_table(index="reward", columns="metric", values="value", sort=False)
            front = s.groupby("reward", sort=False)["pareto"].first()
            for reward, row in wide.iterrows():
                right.scatter(row["time_below_critical"], row["qos"], color=colours[reward], marker="os^"[j % 3], s=22)
                right.annotate(
                    reward,
                    (row["time_below_critical"], row["qos"]),
                    fontsize=6,
                    xytext=(2, 2),
                    textcoords="offset points",
                )
            edge = wide[front.reindex(wide.index).fillna(False).to_numpy(bool)].sort_values("time_below_critical")
            style = CAPACITY_STYLES[j % len(CAPACITY_STYLES)]
            right.plot(
                edge["time_below_critical"], edge["qos"], color="k", ls=style, lw=1, label=f"{scenario}: Pareto front"
            )
        right.set_xlabel("time below 25 % (fraction of decisions)")
        right.set_ylabel("QoS (delivered measurement rate)")
        right.legend(fontsize=7)
    return axes
