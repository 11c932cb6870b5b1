"""The body node's figures: Figure 3 (consumption per activity) and the sensitivity's claim grid."""

from __future__ import annotations

import numpy as np

from replicate.plots.common import axes_or_new, ci_err

ACTIVITY_COLOURS = {"relax": "#4c72b0", "walk": "#dd8452", "run": "#c44e52"}

#: Line style of each reference policy drawn across Figure 3 (:func:`replicate.analysis.body.policy_consumption`).
BASELINE_STYLES = {"random": ("0.3", "--"), "always action 1": ("0.55", ":"), "always action 5": ("0.55", "-.")}


def plot_consumption_by_activity(
    per_seed,
    summary,
    ax=None,
    max_current_ma: float | None = None,
    baselines: dict | None = None,
    max_dots: int = 200,
    seed: int = 0,
):
    """The paper's Figure 3 in form: normalised consumption per reward and activity.

    Bars are means over seeds with 95 % bootstrap intervals; faint dots are up to ``max_dots``
    seeds per bar (a fixed subsample, so the intervals stay visible); a black tick marks the
    consumption of the oracle policy (argmax of the expected reward), two ticks and a hatched
    span between them where its best actions tie; horizontal lines mark
    the reference policies of ``baselines``.

    Args:
        per_seed: table from :func:`replicate.experiments.body.consumption_by_activity`.
        summary: table from :func:`replicate.experiments.body.summarise`.
        max_current_ma: the current consumption is normalised by (the node's largest action
            current, mA), named in the axis label; None: read from ``per_seed``.
        baselines: name -> normalised consumption of a reference policy (a uniformly random
            policy, always action 1, always action 5:
            :func:`replicate.analysis.body.policy_consumption`); None: none drawn.
        max_dots: the most seeds drawn as dots per bar.
        seed: seed of the generator that picks the dots and their jitter.
    """
    if max_current_ma is None:
        max_current_ma = float((per_seed["avg_current_ma"] / per_seed["consumption_norm"]).dropna().median())
    ax = axes_or_new(ax, (9, 4.6))
    rewards = list(dict.fromkeys(summary["reward"]))
    activities = list(dict.fromkeys(summary["activity"]))
    width = 0.8 / len(activities)
    rng = np.random.default_rng(seed)  # which seeds are drawn as dots, and their jitter only
    ties = "oracle_actions" in summary and summary["oracle_actions"].astype(str).str.contains(" ").any()
    for j, activity in enumerate(activities):
        rows = summary[summary["activity"] == activity].set_index("reward").loc[rewards]
        x = np.arange(len(rewards)) + (j - (len(activities) - 1) / 2) * width
        mean = rows["consumption_norm"].to_numpy()
        ax.bar(x, mean, width * 0.92, color=ACTIVITY_COLOURS.get(activity), alpha=0.75, label=activity)
        for xi, reward in zip(x, rewards):
            vals = per_seed[(per_seed["reward"] == reward) & (per_seed["activity"] == activity)]["consumption_norm"]
            vals = vals.to_numpy()
            if len(vals) > max_dots:
                vals = vals[np.sort(rng.choice(len(vals), max_dots, replace=False))]
            ax.scatter(xi + rng.uniform(-width / 4, width / 4, len(vals)), vals, s=3, color="k", alpha=0.08, lw=0)
        err = ci_err(mean, rows["ci_low"], rows["ci_high"])
        ax.errorbar(x, mean, yerr=err, fmt="none", ecolor="k", capsize=3, lw=1.2, zorder=3)  # over the dots
        label = ("oracle policy" + (" (a span: tied best actions)" if ties else "")) if j == 0 else None
        low, high = (rows.get(f"oracle_consumption_{end}", rows["oracle_consumption_norm"]) for end in ("low", "high"))
        for level in (low, high):  # one tick, or two joined where the oracle's best actions tie
            ax.hlines(level, x - width / 2.2, x + width / 2.2, color="k", lw=2, label=label, zorder=3)
            label = None
        ax.bar(x, high - low, width / 1.1, bottom=low, fill=False, hatch="///", lw=0, zorder=2)  # the span
    for name, value in (baselines or {}).items():
        colour, style = BASELINE_STYLES.get(name, ("0.4", "--"))
        ax.axhline(value, color=colour, ls=style, lw=1, zorder=1, label=f"{name} ({value:.3f})")
    ax.set_xticks(np.arange(len(rewards)), rewards)
    ax.set_ylabel(f"normalised average consumption\n(current / action 1's {max_current_ma:.4g} mA)")
    ax.set_ylim(0, 1.18)
    n = int(summary["n_seeds"].max())
    shown = f"; dots: {max_dots} per bar" if n > max_dots else ""
    ax.set_title(f"Consumption per activity of the wearer ({n} seeds, 95 % bootstrap CI{shown})")
    ax.legend(ncol=4, fontsize=7, loc="upper left")
    return ax


#: Colour of each claim status (:data:`replicate.claims.STATUSES`).
STATUS_COLOURS = {
    "replicated": "#55a868",
    "partly": "#ccb974",
    "not replicated": "#c44e52",
    "inconclusive": "#8c8c8c",
    "untestable": "#d9d9d9",
    "not tested here": "#f0f0f0",
}


def plot_claim_statuses(table, ax=None):
    """Claims (rows) x variations (columns), coloured by measured status; a dot marks a status
    that differs from the one recorded at the defaults."""
    from matplotlib.colors import ListedColormap

    claims = list(dict.fromkeys(table["claim"]))
    variations = list(dict.fromkeys(table["variation"]))
    ax = axes_or_new(ax, (0.45 * len(variations) + 3.5, 0.38 * len(claims) + 2))
    order = list(STATUS_COLOURS)
    grid = np.full((len(claims), len(variations)), np.nan)
    for r in table.itertuples():
        i, j = claims.index(r.claim), variations.index(r.variation)
        grid[i, j] = order.index(r.status)
        if r.status != r.recorded:
            ax.plot(j, i, "k.", ms=5)
    ax.imshow(
        grid, cmap=ListedColormap([STATUS_COLOURS[s] for s in order]), vmin=-0.5, vmax=len(order) - 0.5, aspect="auto"
    )
    ax.set_xticks(np.arange(len(variations)), variations, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(np.arange(len(claims)), claims, fontsize=7)
    shown = set(table["status"])
    for status, colour in STATUS_COLOURS.items():
        if status in shown:
            ax.plot([], [], "s", color=colour, label=status)
    ax.plot([], [], "k.", label="differs from the recorded status")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1))
    ax.set_title("Body-node claims under one-at-a-time changes")
    return ax
