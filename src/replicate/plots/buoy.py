"""The buoy's figures: Figures 4-8 (trajectories), the learning times, where the learning-time
claim holds (season, mounting, model fidelity) and the DQN baseline."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from replicate import paper
from replicate.plots.common import axes_or_new, ci_err, quantile_bands, style_battery_frequency_axes


def plot_buoy_trajectory(band, rep, per_seed, title: str = "", axes=None, greedy_by_day=None):
    """Figures 4-8 in form: battery level (top), measurement frequency (middle) over days and,
    given ``greedy_by_day``, the learnt greedy Fs per battery bin at the end of each day (bottom).

    Shaded bands are the 5-95 % and 25-75 % ranges over all seeds, the thick line the
    representative seed (closest to the median battery trajectory), the grey background the
    night. The middle panel shows that seed's executed Fs (thin steps) and its trailing 24-h mean,
    over the band of the 24-h mean of all seeds; the dotted line is that seed's learning time, or,
    for a seed that has not learnt by the end (censored), no line and "not learnt within N days".
    The bottom heatmap (bins x days, mean over the runs that had visited the bin; blank where
    none had) shows the daily tracking the 24-h mean hides: whether it measures less in low bins.

    Args:
        greedy_by_day: :func:`replicate.experiments.buoy.greedy_by_day_table`, or None for
            the two upper panels only.

    Returns:
        The Axes of the top panel (its ``.figure`` holds all).
    """
    n = 2 if greedy_by_day is None else 3
    axes = axes_or_new(axes, (10, 2.8 * n), n, 1, sharex=True, gridspec_kw={"height_ratios": (1, 1, 0.9)[:n]})
    top, bottom = axes[0], axes[1]
    day = band["day"].to_numpy()
    for ax in axes[:2]:
        dark = rep["dark_fraction"].to_numpy() > 0.5
        ax.fill_between(day, 0, 1, where=dark, step="post", color="0.92", lw=0, transform=ax.get_xaxis_transform())
    for name, ax, line, colour in (("soc", top, rep["soc"], "#2a6f97"), ("fs_24h", bottom, rep["fs_24h"], "#c44e52")):
        quantile_bands(ax, day, band, name, colour, labels=("5-95 % of seeds", "25-75 %"))
        ax.plot(day, line, color=colour, lw=1.8, label=f"seed {int(rep['run'].iloc[0])} (representative)")
    bottom.step(day, rep["fs"], where="post", color="#c44e52", lw=0.4, alpha=0.6, label="its executed Fs")
    k = int(rep["run"].iloc[0])
    seed_row = per_seed.loc[per_seed["run"] == k].iloc[0]
    lt = seed_row["learning_time_days"]
    # the learning time is a legend entry, not a text at the line: that would leave the axes
    if not bool(seed_row["learned"]):  # censored: its recorded time is the window's end, not a learning time
        bottom.plot([], [], " ", label=f"seed {k}: not learnt within {seed_row['days']:g} days")
    else:
        for ax in axes:
            ax.axvline(lt, color="k", lw=1, ls="--", label=f"seed {k} learnt at day {lt:.1f}" if ax is bottom else None)
    xlabel = "" if greedy_by_day is not None else "day of deployment (grey: night, beacon on)"
    style_battery_frequency_axes(top, bottom, "measurement frequency Fs\n(24-h mean; steps: executed)", xlabel, title)
    bottom.set_ylim(0, 1.3)  # head-room above Fs = 1 for the legend
    bottom.set_yticks(np.linspace(0, 1, 6))
    top.legend(fontsize=7, loc="lower left", ncol=3)
    bottom.legend(fontsize=7, loc="upper left", ncol=5)
    if greedy_by_day is not None:
        plot_greedy_by_day(greedy_by_day, ax=axes[2])
    return top


def plot_greedy_by_day(table, ax=None):
    """Heatmap of the learnt greedy Fs per battery bin (rows) at the end of each day (columns),
    mean over the runs that had visited the bin by then; blank where none had.

    Args:
        table: :func:`replicate.experiments.buoy.greedy_by_day_table`.
    """
    ax = axes_or_new(ax, (10, 2.6))
    fs, visited = (table.pivot(index="bin", columns="day", values=v) for v in ("greedy_fs", "visited_fraction"))
    days = fs.columns.to_numpy()  # pivot sorts the days and the bins
    grid = np.where(visited.to_numpy() > 0, fs.to_numpy(), np.nan)
    lows, highs = (table.groupby("bin")[v].first().to_numpy() for v in ("soc_low", "soc_high"))
    # day j's column spans (j - 1, j]: the policy at the end of day j
    edges = np.concatenate([[days[0] - 1], days]), np.concatenate([lows[:1], highs])
    mesh = ax.pcolormesh(*edges, grid, cmap="viridis", vmin=0, vmax=1, shading="flat")
    ax.figure.colorbar(mesh, ax=ax, label="greedy Fs (mean over\nruns that visited the bin)", pad=0.01)
    ax.set_ylabel("battery bin B")
    ax.set_ylim(0, 1)
    ax.set_xlabel("day of deployment (policy at the end of each day; blank: bin not yet visited)")
    return ax


def plot_learning_times(per_seed, summary, tolerance: float, ax=None, medians=None):
    """Learning time per seed for R6 and R7 on each battery, with the paper's values
    (``summary["paper_days"]``); above each battery the mean-based reduction and, given
    ``medians`` (:func:`replicate.experiments.buoy.median_reduction_table`), the reduction of the
    censored medians. The legend sits under the axes, off the data."""
    ax = axes_or_new(ax, (7.5, 4))
    caps = sorted(per_seed["capacity_ah"].unique(), reverse=True)
    colours = {"R6": "#4c72b0", "R7": "#dd8452"}
    rng = np.random.default_rng(0)  # jitter only
    ticks, labels = [], []
    for i, cap in enumerate(caps):
        for j, reward in enumerate(("R6", "R7")):
            x = i * 3 + j
            runs = per_seed[(per_seed["capacity_ah"] == cap) & (per_seed["reward"] == reward)]
            vals = runs["learning_time_days"]
            row = summary[(summary["capacity_ah"] == cap) & (summary["reward"] == reward)].iloc[0]
            jitter = x + rng.uniform(-0.25, 0.25, len(vals))
            learnt = runs["learned"].to_numpy(dtype=bool)
            ax.scatter(jitter[learnt], vals[learnt], s=6, color=colours[reward], alpha=0.4, lw=0)
            # censored runs sit at the window's end: drawn apart, they are "not learnt", not a time
            label = "not learnt within the window" if (i, j) == (0, 0) else None
            hollow = {"marker": "^", "facecolor": "none", "edgecolor": colours[reward], "alpha": 0.6, "lw": 0.6}
            ax.scatter(jitter[~learnt], vals[~learnt], s=10, label=label, **hollow)
            mean = row.learning_time_days
            label = f"restricted mean (tau = {runs['days'].max():g} d), 95 % CI" if (i, j) == (0, 0) else None
            ax.errorbar(x, mean, yerr=ci_err(mean, row.ci_low, row.ci_high), fmt="o", color="k", capsize=4, label=label)
            ticks.append(x)
            labels.append(f"{reward}\n{cap:g} Ah")
        red = summary[(summary["capacity_ah"] == cap) & (summary["reward"] == "reduction R7 vs R6")].iloc[0]
        text = f"reduction of restricted means {red.learning_time_days:+.0%} [{red.ci_low:+.0%}, {red.ci_high:+.0%}]"
        if medians is not None:
            med = medians[medians["capacity_ah"] == cap]
            if len(med):
                text += f"\nof medians {med['text'].iloc[0]}"
        ax.text(i * 3 + 0.5, 0.98, text, transform=ax.get_xaxis_transform(), ha="center", va="top", fontsize=8)
    days = summary.groupby("reward")["paper_days"].first()
    for reward, text in (
        ("R6", f"> {days['R6']:g} days"),
        ("R7", f"< {days['R7']:g} days (reduction +{paper.REDUCTION * 100:g} %)"),
    ):
        ax.axhline(days[reward], color=colours[reward], ls="--", lw=1, label=f"paper: {reward} {text}")
    ax.set_xticks(ticks, labels)
    ax.set_ylabel("learning time (days)")
    # head-room above the censored runs (at the window's end) for the reductions' text
    ax.set_ylim(0, float(per_seed["learning_time_days"].max()) * 1.3)
    ax.set_title(f"Learning time: greedy policy within {tolerance:.0%} regret of value iteration, for good")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
    return ax


def _scenario_label(start_date: str, mounting: str) -> str:
    import calendar

    return f"{calendar.month_abbr[int(start_date[5:7])]}, {mounting.replace('_', ' ')}"


def plot_sensitivity(table, ax=None, default=("2021-10-01", "vertical_opposed")):
    """R7-vs-R6 learning-time reduction (%) across season (start month), mounting and battery,
    with 95 % CIs; the default scenario of the figures is shaded and its label bold.

    Each point's size is the share of runs of the scenario that learnt within the window
    (``learned_fraction`` of its R6 and R7 rows, the smaller of the two: a reduction computed
    over many unlearnt runs says less), written under the axis.

    Args:
        table: :func:`replicate.experiments.buoy.run_sensitivity`'s ``sensitivity`` table.
        default: (start date, mounting) of the default scenario, marked.
    """
    from matplotlib.ticker import PercentFormatter

    red = table[table["reward"] == "reduction R7 vs R6"].reset_index(drop=True)
    ax = axes_or_new(ax, (10, 4.8))
    order = list(dict.fromkeys((r.start_date, r.mounting) for r in red.itertuples()))
    caps = sorted(red["capacity_ah"].unique(), reverse=True)
    rows = table[table["reward"].isin(["R6", "R7"])]
    learned = rows.groupby(["start_date", "mounting", "capacity_ah"])["learned_fraction"].min()
    for j, cap in enumerate(caps):
        sub = red[red["capacity_ah"] == cap]
        x = np.array([order.index((r.start_date, r.mounting)) for r in sub.itertuples()]) + (j - 0.5) * 0.3
        value = sub["value"].to_numpy() * 100
        err = ci_err(value, sub["ci_low"].to_numpy() * 100, sub["ci_high"].to_numpy() * 100)
        colour = f"C{j}"
        ax.errorbar(x, value, yerr=err, fmt="none", capsize=2, lw=1, ecolor=colour)
        frac = np.array([learned.get((r.start_date, r.mounting, r.capacity_ah), np.nan) for r in sub.itertuples()])
        ax.scatter(x, value, s=6 + 40 * np.nan_to_num(frac), color=colour, zorder=3, label=f"{cap:g} Ah")
    if default in order:
        i = order.index(default)
        ax.axvspan(i - 0.45, i + 0.45, color="0.9", zorder=0, label="default scenario (the figures')")
    ax.axhline(paper.REDUCTION * 100, color="k", ls="--", lw=1, label=f"paper: {paper.REDUCTION * 100:g} %")
    ax.axhline(0, color="0.5", lw=0.8)
    labels = [
        f"{_scenario_label(*o)}\nlearnt {' / '.join(f'{learned.get((*o, c), np.nan):.0%}' for c in caps)}"
        for o in order
    ]
    # anchored at its end, each rotated label ends under its own tick
    ax.set_xticks(np.arange(len(order)), labels, rotation=60, ha="right", rotation_mode="anchor", fontsize=7)
    if default in order:
        ax.get_xticklabels()[order.index(default)].set_fontweight("bold")
    ax.yaxis.set_major_formatter(PercentFormatter())
    ax.set_ylabel("learning-time reduction, R7 vs R6")
    ax.set_title(
        "Where the learning-time claim holds (start month, mounting); point size: runs learnt (smaller of R6, R7)"
    )
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1))
    return ax


def plot_fidelity(table, ax=None):
    """R7-vs-R6 learning-time reduction under each fidelity variation of the buoy model (state
    space, gamma, a smaller battery), per battery: the regret definition with its paired 95 %
    CI, the other definitions as small grey marks; a ring marks a case whose optimal policies
    of R6 and R7 differ in some state.

    Args:
        table: ``fidelity.csv`` of :func:`replicate.experiments.buoy.run_sensitivity`.
    """
    ax = axes_or_new(ax, (10, 4.5))
    cases = list(dict.fromkeys(zip(table["variation"], table["capacity_ah"])))
    for i, (variation, cap) in enumerate(cases):
        sub = table[(table["variation"] == variation) & (table["capacity_ah"] == cap)]
        other = sub[sub["definition"] != "regret"]["reduction"].to_numpy()
        label = "other definitions (below -100 %: at the axis)" if i == 0 else None
        ax.plot(np.full(len(other), i + 0.15), np.clip(other, -1.0, 1.0), "_", color="0.55", ms=8, label=label)
        reg = sub[sub["definition"] == "regret"]
        for r in reg.itertuples():
            label = "regret definition (95 % CI)" if i == 0 else None
            yerr = ci_err(r.reduction, r.ci_low, r.ci_high)
            ax.errorbar(i, r.reduction, yerr=yerr, fmt="o", color="C0", capsize=2, label=label)
            if r.optimal_policies_differ:
                first = "differ" not in " ".join(ax.get_legend_handles_labels()[1])
                label = "optimal policies of R6 and R7 differ" if first else None
                ax.plot(i, r.reduction, "o", ms=11, mfc="none", color="C3", label=label)
    ax.axhline(paper.REDUCTION, color="k", ls="--", lw=1, label=f"paper: {paper.REDUCTION * 100:g} %")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_ylim(-1.05, 1.05)  # a reduction is at most 100 %; R7 twice as slow is -100 %
    ax.set_xticks(np.arange(len(cases)), [f"{v}, {c:g} Ah" for v, c in cases], rotation=60, ha="right", fontsize=7)
    ax.yaxis.set_major_formatter(plt.FuncFormatter(lambda y, _: f"{y:.0%}"))
    ax.set_ylabel("learning-time reduction, R7 vs R6")
    ax.set_title("The learning-time claim under other state spaces, discounts, load assumptions and batteries")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return ax


#: Colour of each method in :func:`plot_dqn_comparison`.
METHOD_COLOURS = {"dqn": "#8c564b", "tabular": "#2a6f97"}


def plot_dqn_comparison(band, summary, title: str = "", axes=None):
    """Battery level (top) and 24-h mean Fs (bottom) over days, 25-75 % and 5-95 % bands and
    median per method, with the mean learning times (95 % CI) marked and written in a box.

    Args:
        band: :func:`replicate.experiments.dqn.method_band` of each method, concatenated; the
            methods are drawn in their order there.
        summary: :func:`replicate.experiments.dqn.summarise`.

    Returns:
        The Axes of the top panel (its ``.figure`` holds both).
    """
    top, bottom = axes = axes_or_new(axes, (10, 5.6), 2, 1, sharex=True)
    by = summary.set_index("method")
    methods = list(dict.fromkeys(band["method"]))
    for method in methods:
        b = band[band["method"] == method]
        day, colour = b["day"].to_numpy(), METHOD_COLOURS[method]
        for name, ax in (("soc", top), ("fs_24h", bottom)):
            quantile_bands(ax, day, b, name, colour, alphas=(0.12, 0.28))
            ax.plot(day, b[f"{name}_q50"], color=colour, lw=1.6, label=f"{method} (median, 25-75 %, 5-95 %)")
        for ax in axes:
            ax.axvline(by.loc[method, "learning_time_days"], color=colour, lw=1, ls="--")
    days = np.unique(band["day"])  # each decision's start: the window ends one step after the last
    tau = round(days[-1] + days[1] - days[0], 2)
    lines = [
        f"{m}: restricted mean (tau = {tau:g} d) {r.learning_time_days:.1f} d [{r.ci_low:.1f}, {r.ci_high:.1f}],"
        f" {r.learned_fraction:.0%} learned"
        for m, r in by.loc[methods].iterrows()
    ]
    r = by.loc["dqn - tabular"]
    lines.append(f"DQN - tabular: {r.learning_time_days:+.1f} d [{r.ci_low:+.1f}, {r.ci_high:+.1f}]")
    box = {"facecolor": "white", "alpha": 0.85, "lw": 0.5}
    bottom.text(
        0.99, 0.03, "\n".join(lines), transform=bottom.transAxes, ha="right", va="bottom", fontsize=7.5, bbox=box
    )
    style_battery_frequency_axes(
        top,
        bottom,
        "measurement frequency Fs\n(24-h mean)",
        "day of deployment (dashed: restricted mean learning time)",
        title,
    )
    top.legend(fontsize=7, loc="lower left")
    return top
