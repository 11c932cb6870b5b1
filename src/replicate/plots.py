"""Figures. Each function takes ``ax=None``, draws, and returns the Axes; none saves."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ACTIVITY_COLOURS = {"relax": "#4c72b0", "walk": "#dd8452", "run": "#c44e52"}


def _axes(ax, figsize):
    if ax is None:
        _, ax = plt.subplots(figsize=figsize, constrained_layout=True)
    return ax


def plot_consumption_by_activity(per_seed, summary, ax=None):
    """The paper's Figure 3 in form: normalised consumption per reward and activity.

    Bars are means over seeds with 95 % bootstrap intervals; dots are the seeds; a black
    tick marks the consumption of the oracle policy (argmax of the expected reward).

    Args:
        per_seed: table from :func:`replicate.experiments.body.consumption_by_activity`.
        summary: table from :func:`replicate.experiments.body.summarise`.
    """
    ax = _axes(ax, (9, 4.2))
    rewards = list(dict.fromkeys(summary["reward"]))
    activities = list(dict.fromkeys(summary["activity"]))
    width = 0.8 / len(activities)
    rng = np.random.default_rng(0)  # jitter of the dots only
    for j, activity in enumerate(activities):
        rows = summary[summary["activity"] == activity].set_index("reward").loc[rewards]
        x = np.arange(len(rewards)) + (j - (len(activities) - 1) / 2) * width
        mean = rows["consumption_norm"].to_numpy()
        err = np.vstack([mean - rows["ci_low"], rows["ci_high"] - mean])
        ax.bar(x, mean, width * 0.92, color=ACTIVITY_COLOURS.get(activity), alpha=0.75, label=activity,
               yerr=err, capsize=3, error_kw={"lw": 1})
        for xi, reward in zip(x, rewards):
            vals = per_seed[(per_seed["reward"] == reward) & (per_seed["activity"] == activity)]["consumption_norm"]
            ax.scatter(xi + rng.uniform(-width / 4, width / 4, len(vals)), vals, s=4, color="k", alpha=0.25, lw=0)
        ax.hlines(rows["oracle_consumption_norm"], x - width / 2.2, x + width / 2.2, color="k", lw=2,
                  label="oracle policy" if j == 0 else None)
    ax.set_xticks(np.arange(len(rewards)), rewards)
    ax.set_ylabel("normalised average consumption\n(current / action 1's 0.6278 mA)")
    ax.set_ylim(0, 1.05)
    n = int(summary["n_seeds"].max())
    ax.set_title(f"Average consumption per activity of the wearer ({n} seeds, 95 % bootstrap CI)")
    ax.legend(ncol=4, fontsize=8, loc="upper left")
    return ax
