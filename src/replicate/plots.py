"""Figures. Each function takes ``ax=None``, draws, and returns the Axes; none saves."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from replicate import paper

ACTIVITY_COLOURS = {"relax": "#4c72b0", "walk": "#dd8452", "run": "#c44e52"}


def _axes(ax, figsize):
    if ax is None:
        _, ax = plt.subplots(figsize=figsize, constrained_layout=True)
    return ax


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
    consumption of the oracle policy (argmax of the expected reward); horizontal lines mark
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
    ax = _axes(ax, (9, 4.6))
    rewards = list(dict.fromkeys(summary["reward"]))
    activities = list(dict.fromkeys(summary["activity"]))
    width = 0.8 / len(activities)
    rng = np.random.default_rng(seed)  # which seeds are drawn as dots, and their jitter only
    for j, activity in enumerate(activities):
        rows = summary[summary["activity"] == activity].set_index("reward").loc[rewards]
        x = np.arange(len(rewards)) + (j - (len(activities) - 1) / 2) * width
        mean = rows["consumption_norm"].to_numpy()
        err = np.vstack([mean - rows["ci_low"], rows["ci_high"] - mean])
        ax.bar(x, mean, width * 0.92, color=ACTIVITY_COLOURS.get(activity), alpha=0.75, label=activity)
        for xi, reward in zip(x, rewards):
            vals = per_seed[(per_seed["reward"] == reward) & (per_seed["activity"] == activity)]["consumption_norm"]
            vals = vals.to_numpy()
            if len(vals) > max_dots:
                vals = vals[np.sort(rng.choice(len(vals), max_dots, replace=False))]
            ax.scatter(xi + rng.uniform(-width / 4, width / 4, len(vals)), vals, s=3, color="k", alpha=0.08, lw=0)
        # drawn over the dots, so the intervals show
        ax.errorbar(x, mean, yerr=err, fmt="none", ecolor="k", capsize=3, lw=1.2, zorder=3)
        ax.hlines(
            rows["oracle_consumption_norm"],
            x - width / 2.2,
            x + width / 2.2,
            color="k",
            lw=2,
            label="oracle policy" if j == 0 else None,
            zorder=3,
        )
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
    if axes is None:
        n = 2 if greedy_by_day is None else 3
        _, axes = plt.subplots(
            n,
            1,
            figsize=(10, 2.8 * n),
            sharex=True,
            constrained_layout=True,
            gridspec_kw={"height_ratios": (1, 1, 0.9)[:n]},
        )
    top, bottom = axes[0], axes[1]
    day = band["day"].to_numpy()
    for ax in axes[:2]:
        dark = rep["dark_fraction"].to_numpy() > 0.5
        ax.fill_between(day, 0, 1, where=dark, step="post", color="0.92", lw=0, transform=ax.get_xaxis_transform())
    for name, ax, line, colour in (("soc", top, rep["soc"], "#2a6f97"), ("fs_24h", bottom, rep["fs_24h"], "#c44e52")):
        ax.fill_between(
            day, band[f"{name}_q05"], band[f"{name}_q95"], color=colour, alpha=0.15, lw=0, label="5-95 % of seeds"
        )
        ax.fill_between(day, band[f"{name}_q25"], band[f"{name}_q75"], color=colour, alpha=0.3, lw=0, label="25-75 %")
        ax.plot(day, line, color=colour, lw=1.8, label=f"seed {int(rep['run'].iloc[0])} (representative)")
    bottom.step(day, rep["fs"], where="post", color="#c44e52", lw=0.4, alpha=0.6, label="its executed Fs")
    k = int(rep["run"].iloc[0])
    seed_row = per_seed.loc[per_seed["run"] == k].iloc[0]
    lt = seed_row["learning_time_days"]
    if "learned" in seed_row and not bool(seed_row["learned"]):
        # censored: its recorded time is the window's end, not a learning time
        window = seed_row["days"] if "days" in seed_row else day[-1]
        bottom.text(
            0.99,
            1.02,
            f"seed {k}: not learnt within {window:g} days",
            fontsize=8,
            va="bottom",
            ha="right",
            transform=bottom.transAxes,
        )
    else:
        for ax in axes:
            ax.axvline(lt, color="k", lw=1, ls="--")
        bottom.text(lt, 1.02, f" seed {k} learnt at day {lt:.1f}", fontsize=8, va="bottom")
    style_battery_frequency_axes(
        top,
        bottom,
        "measurement frequency Fs\n(24-h mean; steps: executed)",
        "" if greedy_by_day is not None else "day of deployment (grey: night, beacon on)",
        title,
    )
    top.legend(fontsize=7, loc="lower left", ncol=3)
    bottom.legend(fontsize=7, loc="upper left", ncol=4)
    if greedy_by_day is not None:
        plot_greedy_by_day(greedy_by_day, ax=axes[2])
    return top


def plot_greedy_by_day(table, ax=None):
    """Heatmap of the learnt greedy Fs per battery bin (rows) at the end of each day (columns),
    mean over the runs that had visited the bin by then; blank where none had.

    Args:
        table: :func:`replicate.experiments.buoy.greedy_by_day_table`.
    """
    ax = _axes(ax, (10, 2.6))
    days = np.sort(table["day"].unique())
    bins = np.sort(table["bin"].unique())
    grid = table.pivot(index="bin", columns="day", values="greedy_fs").reindex(index=bins, columns=days).to_numpy()
    visited = table.pivot(index="bin", columns="day", values="visited_fraction").reindex(index=bins, columns=days)
    grid = np.where(visited.to_numpy() > 0, grid, np.nan)
    lows = table.groupby("bin")["soc_low"].first().reindex(bins).to_numpy()
    highs = table.groupby("bin")["soc_high"].first().reindex(bins).to_numpy()
    # day j's column spans (j - 1, j]: the policy at the end of day j
    mesh = ax.pcolormesh(
        np.concatenate([[days[0] - 1], days]),
        np.concatenate([lows[:1], highs]),
        grid,
        cmap="viridis",
        vmin=0,
        vmax=1,
        shading="flat",
    )
    ax.figure.colorbar(mesh, ax=ax, label="greedy Fs (mean over\nruns that visited the bin)", pad=0.01)
    ax.set_ylabel("battery bin B")
    ax.set_ylim(0, 1)
    ax.set_xlabel("day of deployment (policy at the end of each day; blank: bin not yet visited)")
    return ax


def style_battery_frequency_axes(top, bottom, fs_label: str, xlabel: str, title: str) -> None:
    """Labels and limits shared by the buoy's two-panel figures (battery over Fs)."""
    for level in paper.R6_BANDS:
        top.axhline(level, color="0.5", lw=0.6, ls=":")
    top.set_ylabel("battery level B")
    top.set_ylim(0, 1.02)
    bottom.set_ylabel(fs_label)
    bottom.set_ylim(0, 1.1)
    bottom.set_xlabel(xlabel)
    top.set_title(title)


def plot_learning_times(per_seed, summary, tolerance: float, ax=None, medians=None):
    """Learning time per seed for R6 and R7 on each battery, with the paper's values
    (``summary["paper_days"]``); above each battery the mean-based reduction and, given
    ``medians`` (:func:`replicate.experiments.buoy.median_reduction_table`), the reduction of the
    censored medians. The legend sits under the axes, off the data."""
    ax = _axes(ax, (7.5, 4))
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
            learnt = runs["learned"].to_numpy(dtype=bool) if "learned" in runs else np.ones(len(vals), dtype=bool)
            ax.scatter(jitter[learnt], vals[learnt], s=6, color=colours[reward], alpha=0.4, lw=0)
            # censored runs sit at the window's end: drawn apart, they are "not learnt", not a time
            ax.scatter(
                jitter[~learnt],
                vals[~learnt],
                s=10,
                marker="^",
                facecolor="none",
                edgecolor=colours[reward],
                alpha=0.6,
                lw=0.6,
                label="not learnt within the window" if (i, j) == (0, 0) else None,
            )
            ax.errorbar(
                x,
                row.learning_time_days,
                yerr=[[row.learning_time_days - row.ci_low], [row.ci_high - row.learning_time_days]],
                fmt="o",
                color="k",
                capsize=4,
            )
            ticks.append(x)
            labels.append(f"{reward}\n{cap:g} Ah")
        red = summary[(summary["capacity_ah"] == cap) & (summary["reward"] == "reduction R7 vs R6")].iloc[0]
        text = f"reduction of means {red.learning_time_days:+.0%} [{red.ci_low:+.0%}, {red.ci_high:+.0%}]"
        if medians is not None:
            med = medians[medians["capacity_ah"] == cap]
            if len(med):
                text += f"\nof medians {med['text'].iloc[0]}"
        ax.text(
            i * 3 + 0.5,
            0.98,
            text,
            transform=ax.get_xaxis_transform(),
            ha="center",
            va="top",
            fontsize=8,
        )
    days = summary.groupby("reward")["paper_days"].first()
    ax.axhline(days["R6"], color=colours["R6"], ls="--", lw=1, label=f"paper: R6 > {days['R6']:g} days")
    ax.axhline(
        days["R7"],
        color=colours["R7"],
        ls="--",
        lw=1,
        label=f"paper: R7 < {days['R7']:g} days (-{paper.REDUCTION * 100:g} %)",
    )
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

    Where the table has a ``learned_fraction`` column (on its R6 and R7 rows), each point's size
    is the share of runs of the scenario that learnt within the window (the smaller of R6's and
    R7's: a reduction computed over many unlearnt runs says less), written under the axis.

    Args:
        table: :func:`replicate.experiments.buoy.run_sensitivity`'s ``sensitivity`` table.
        default: (start date, mounting) of the default scenario, marked.
    """
    from matplotlib.ticker import PercentFormatter

    red = table[table["reward"] == "reduction R7 vs R6"].reset_index(drop=True)
    ax = _axes(ax, (10, 4.8))
    order = list(dict.fromkeys((r.start_date, r.mounting) for r in red.itertuples()))
    caps = sorted(red["capacity_ah"].unique(), reverse=True)
    learned = None
    if "learned_fraction" in table:
        rows = table[table["reward"].isin(["R6", "R7"])]
        learned = rows.groupby(["start_date", "mounting", "capacity_ah"])["learned_fraction"].min()
    for j, cap in enumerate(caps):
        sub = red[red["capacity_ah"] == cap]
        x = np.array([order.index((r.start_date, r.mounting)) for r in sub.itertuples()]) + (j - 0.5) * 0.3
        value = sub["value"].to_numpy() * 100
        err = [value - sub["ci_low"].to_numpy() * 100, sub["ci_high"].to_numpy() * 100 - value]
        colour = f"C{j}"
        ax.errorbar(x, value, yerr=err, fmt="none", capsize=2, lw=1, ecolor=colour)
        sizes = 18.0
        if learned is not None:
            frac = np.array([learned.get((r.start_date, r.mounting, r.capacity_ah), np.nan) for r in sub.itertuples()])
            sizes = 6 + 40 * np.nan_to_num(frac)
        ax.scatter(x, value, s=sizes, color=colour, zorder=3, label=f"{cap:g} Ah")
    if default in order:
        i = order.index(default)
        ax.axvspan(i - 0.45, i + 0.45, color="0.9", zorder=0, label="default scenario (the figures')")
    ax.axhline(paper.REDUCTION * 100, color="k", ls="--", lw=1, label=f"paper: {paper.REDUCTION * 100:g} %")
    ax.axhline(0, color="0.5", lw=0.8)
    labels = [_scenario_label(*o) for o in order]
    if learned is not None:
        labels = [
            f"{lab}\nlearnt {' / '.join(f'{learned.get((*o, c), np.nan):.0%}' for c in caps)}"
            for lab, o in zip(labels, order)
        ]
    # anchored at its end, each rotated label ends under its own tick
    ax.set_xticks(np.arange(len(order)), labels, rotation=60, ha="right", rotation_mode="anchor", fontsize=7)
    if default in order:
        ax.get_xticklabels()[order.index(default)].set_fontweight("bold")
    ax.yaxis.set_major_formatter(PercentFormatter())
    ax.set_ylabel("learning-time reduction, R7 vs R6")
    caption = "; point size: runs learnt (smaller of R6, R7)" if learned is not None else ""
    ax.set_title(f"Where the learning-time claim holds (start month, mounting){caption}")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1))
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
    ax = _axes(ax, (0.45 * len(variations) + 3.5, 0.38 * len(claims) + 2))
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
    if axes is None:
        _, axes = plt.subplots(2, 1, figsize=(10, 5.6), sharex=True, constrained_layout=True)
    top, bottom = axes
    by = summary.set_index("method")
    methods = list(dict.fromkeys(band["method"]))
    for method in methods:
        b = band[band["method"] == method]
        if b.empty:
            continue
        day, colour = b["day"].to_numpy(), METHOD_COLOURS[method]
        for name, ax in (("soc", top), ("fs_24h", bottom)):
            ax.fill_between(day, b[f"{name}_q05"], b[f"{name}_q95"], color=colour, alpha=0.12, lw=0)
            ax.fill_between(day, b[f"{name}_q25"], b[f"{name}_q75"], color=colour, alpha=0.28, lw=0)
            ax.plot(day, b[f"{name}_q50"], color=colour, lw=1.6, label=f"{method} (median, 25-75 %, 5-95 %)")
        if method in by.index:
            for ax in axes:
                ax.axvline(by.loc[method, "learning_time_days"], color=colour, lw=1, ls="--")
    lines = [
        f"{m}: learnt in {by.loc[m, 'learning_time_days']:.1f} d [{by.loc[m, 'ci_low']:.1f}, {by.loc[m, 'ci_high']:.1f}],"
        f" {by.loc[m, 'learned_fraction']:.0%} learned"
        for m in methods
        if m in by.index
    ]
    if "dqn - tabular" in by.index:
        r = by.loc["dqn - tabular"]
        lines.append(f"DQN - tabular: {r.learning_time_days:+.1f} d [{r.ci_low:+.1f}, {r.ci_high:+.1f}]")
    bottom.text(
        0.99,
        0.03,
        "\n".join(lines),
        transform=bottom.transAxes,
        ha="right",
        va="bottom",
        fontsize=7.5,
        bbox={"facecolor": "white", "alpha": 0.85, "lw": 0.5},
    )
    style_battery_frequency_axes(
        top, bottom, "measurement frequency Fs\n(24-h mean)", "day of deployment (dashed: mean learning time)", title
    )
    top.legend(fontsize=7, loc="lower left")
    return top


REWARD_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c")
CAPACITY_STYLES = ("-", "--", ":", "-.")


def _reward_colours(rewards) -> dict:
    return {r: REWARD_COLOURS[i % len(REWARD_COLOURS)] for i, r in enumerate(rewards)}


def plot_learned_by_day(table, window_days: float | None = None, ax=None):
    """Learning-time curves: the fraction of runs that have learnt by day d, per reward (colour)
    and battery (line style), with the 95 % pointwise band; the dotted line ends the window,
    past which a run counts as "not learnt within N days".

    Args:
        table: columns reward, capacity_ah, day, fraction, low, high
            (:func:`replicate.experiments.buoy.learned_by_day_table`).
        window_days: the deployment's length (default: the last day of the table).
    """
    ax = _axes(ax, (7, 4.2))
    rewards = list(dict.fromkeys(table["reward"]))
    caps = sorted(table["capacity_ah"].unique(), reverse=True)
    colours = _reward_colours(rewards)
    for reward in rewards:
        for j, cap in enumerate(caps):
            g = table[(table["reward"] == reward) & (table["capacity_ah"] == cap)]
            if g.empty:
                continue
            ax.step(
                g["day"],
                g["fraction"],
                where="post",
                color=colours[reward],
                ls=CAPACITY_STYLES[j % len(CAPACITY_STYLES)],
                lw=1.6,
                label=f"{reward}, {cap:g} Ah",
            )
            ax.fill_between(g["day"], g["low"], g["high"], step="post", color=colours[reward], alpha=0.08, lw=0)
    window = float(table["day"].max()) if window_days is None else float(window_days)
    ax.axvline(window, color="k", ls=":", lw=1)
    ax.text(
        window,
        0.02,
        f'end of the {window:g}-day window: later runs are\n"not learnt within {window:g} days" ',
        ha="right",
        va="bottom",
        fontsize=7,
    )
    ax.set_xlim(0, window * 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("day of deployment d")
    ax.set_ylabel("fraction of runs learnt by day d")
    ax.set_title("Learning-time curves (Kaplan-Meier, 95 % band)")
    ax.legend(fontsize=7, loc="upper left")
    return ax


#: The bar panels of :func:`plot_reward_comparison`: metric -> axis label.
COMPARISON_BARS = {
    "learned_fraction": "runs learnt",
    "restricted_mean_learning_days": "restricted mean\nlearning time (days)",
    "fraction_below_25": "time below 25 %",
    "emptied_fraction": "runs emptying\nthe battery",
    "mean_fs": "mean Fs",
    "energy_wh_per_day": "energy used\n(Wh/day)",
}


def plot_reward_comparison(curves, comparison, window_days: float | None = None, axes=None):
    """Rewards compared on the buoy: learning-time curves (left, :func:`plot_learned_by_day`)
    beside bars of the other metrics per reward and battery with their 95 % CIs (right).

    Args:
        curves: the learned-by-day table.
        comparison: the comparison table (:func:`replicate.experiments.coursework.compare_rewards`).
        axes: (curve Axes, list of six bar Axes), or None for a new figure.

    Returns:
        The curves' Axes (its ``.figure`` holds all panels).
    """
    if axes is None:
        fig = plt.figure(figsize=(15, 5.2), constrained_layout=True)
        grid = fig.add_gridspec(2, 5, width_ratios=(2.6, 0.05, 1, 1, 1))
        left = fig.add_subplot(grid[:, 0])
        bars = [fig.add_subplot(grid[i, 2 + j]) for i in range(2) for j in range(3)]
    else:
        left, bars = axes
    plot_learned_by_day(curves, window_days, ax=left)
    rewards = list(dict.fromkeys(comparison["reward"]))
    caps = sorted(comparison["capacity_ah"].unique(), reverse=True)
    colours = _reward_colours(list(dict.fromkeys([*curves["reward"], *rewards])))
    width = 0.8 / len(caps)
    for ax, (metric, label) in zip(bars, COMPARISON_BARS.items()):
        for j, cap in enumerate(caps):
            g = comparison[(comparison["metric"] == metric) & (comparison["capacity_ah"] == cap)].set_index("reward")
            g = g.reindex(rewards)
            x = np.arange(len(rewards)) + (j - (len(caps) - 1) / 2) * width
            err = np.vstack([g["value"] - g["ci_low"], g["ci_high"] - g["value"]]).clip(min=0)
            ax.bar(
                x,
                g["value"],
                width * 0.9,
                yerr=err,
                capsize=2,
                error_kw={"lw": 0.8},
                color=[colours[r] for r in rewards],
                alpha=1.0 if j == 0 else 0.55,
                hatch=None if j == 0 else "//",
                edgecolor="k",
                lw=0.4,
                label=f"{cap:g} Ah",
            )
        ax.set_xticks(np.arange(len(rewards)), rewards, fontsize=7, rotation=30)
        ax.set_title(label, fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
    if bars:
        bars[0].legend(fontsize=6, loc="upper right")
    return left


#: Marker of each arm family of :func:`plot_rho_sweep` (:func:`replicate.experiments.rho_sweep.sweep_arms`).
RHO_SWEEP_MARKERS = {"paper's rho": "*", "other rho": "o", "R7 (rho = B)": "D", "constant rho (R2)": "s"}


def plot_rho_sweep(comparison, arms, axes=None):
    """The rho sweep on the paper's trade-off: mean executed Fs (y) against the time below 25 %
    (x), one point per arm with both 95 % CIs, one panel per battery. The paper's rho is the
    star, R7 the diamond, the constant-rho arms (R2 on the buoy) squares; up and to the left is
    better on both measures. Each panel's legend gives the share of the arm's runs that learnt
    within the window.

    Args:
        comparison: the comparison table (:func:`replicate.experiments.coursework.compare_rewards`).
        arms: the arms table (:func:`replicate.experiments.rho_sweep.sweep_arms`).
        axes: one Axes per battery, or None for a new figure.

    Returns:
        The first Axes (its ``.figure`` holds all panels).
    """
    from matplotlib.ticker import PercentFormatter

    caps = sorted(comparison["capacity_ah"].unique(), reverse=True)
    if axes is None:
        _, axes = plt.subplots(1, len(caps), figsize=(6.4 * len(caps), 6.4), constrained_layout=True, squeeze=False)
        axes = axes[0]
    family = dict(zip(arms["reward"], arms["family"]))
    cycle = plt.get_cmap("tab10").colors  # ten distinct colours: the sweep has nine arms by default
    colours = {r: cycle[i % len(cycle)] for i, r in enumerate(arms["reward"])}
    for ax, cap in zip(axes, caps):
        by_cap = comparison[comparison["capacity_ah"] == cap]
        for reward in arms["reward"]:
            g = by_cap[by_cap["reward"] == reward].set_index("metric")
            if g.empty:
                continue
            fs, below, learnt = g.loc["mean_fs"], g.loc["fraction_below_25"], g.loc["learned_fraction"]
            x, y = below["value"] * 100, fs["value"]
            ax.errorbar(
                x,
                y,
                xerr=[[x - below["ci_low"] * 100], [below["ci_high"] * 100 - x]],
                yerr=[[y - fs["ci_low"]], [fs["ci_high"] - y]],
                fmt=RHO_SWEEP_MARKERS.get(family.get(reward), "o"),
                ms=14 if family.get(reward) == "paper's rho" else 7,
                color=colours[reward],
                capsize=2,
                lw=0.8,
                label=f"{reward} (learnt {learnt['value']:.0%})",
            )
        ax.xaxis.set_major_formatter(PercentFormatter(decimals=0))
        ax.set_xlabel("time below 25 % of charge (lower is better)")
        ax.set_ylabel("mean executed Fs (higher is better)")
        ax.set_title(
            f"{cap:g} Ah: performance against energy (95 % CIs; the verdicts pair runs by weather)", fontsize=10
        )
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, frameon=False)
    return axes[0]


def plot_diagnosis(table, axes=None):
    """Reward diagnosis: the value the optimum maximises (E[r | s, a] on the body node; on the
    buoy Q* less each state's best, so the gaps show) per action (x) and state (one line each),
    one panel per reward; a star marks each state's optimal action, and the title says whether
    the reward can adapt.

    Args:
        table: :func:`replicate.diagnosis.diagnosis_table`.

    Returns:
        The first panel's Axes (its ``.figure`` holds all).
    """
    rewards = list(dict.fromkeys(table["reward"]))
    if axes is None:
        n = len(rewards)
        _, axes = plt.subplots(1, n, figsize=(3.2 * n + 0.8, 3.4), squeeze=False, constrained_layout=True)
        axes = axes[0]
    prefix = "q_star_a" if any(c.startswith("q_star_a") for c in table.columns) else "expected_reward_a"
    columns = [c for c in table.columns if c.startswith(prefix)]
    actions = np.arange(1, len(columns) + 1)
    for ax, reward in zip(axes, rewards):
        g = table[table["reward"] == reward]
        colours = plt.cm.viridis(np.linspace(0, 0.9, len(g)))
        for colour, r in zip(colours, g.itertuples()):
            values = np.array([getattr(r, c) for c in columns], dtype=float)
            if prefix == "q_star_a":  # Q* grows with the charge: show each state's loss against its best
                values = values - np.nanmax(values)
            ax.plot(actions, values, "o-", ms=3, lw=1, color=colour, label=r.state_label)
            if np.isfinite(r.optimal_action):
                ax.plot(r.optimal_action, values[int(r.optimal_action) - 1], "*", ms=11, color=colour, mec="k", mew=0.5)
        adapts = bool(g["adapts"].iloc[0])
        ax.set_title(f"{reward}: {'adapts' if adapts else 'cannot adapt'}", fontsize=9)
        ax.set_xticks(actions)
        ax.set_xlabel("action")
    axes[0].set_ylabel(
        "Q*(s, a) - max_a Q*(s, a)\n(value iteration)" if prefix == "q_star_a" else "E[r | s, a], expected reward"
    )
    axes[-1].legend(fontsize=6, title="state", title_fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1))
    return axes[0]


def plot_fidelity(table, ax=None):
    """R7-vs-R6 learning-time reduction under each fidelity variation of the buoy model (state
    space, gamma, a smaller battery), per battery: the regret definition with its paired 95 %
    CI, the other definitions as small grey marks; a ring marks a case whose optimal policies
    of R6 and R7 differ in some state.

    Args:
        table: ``fidelity.csv`` of :func:`replicate.experiments.buoy.run_sensitivity`.
    """
    ax = _axes(ax, (10, 4.5))
    cases = list(dict.fromkeys(zip(table["variation"], table["capacity_ah"])))
    for i, (variation, cap) in enumerate(cases):
        sub = table[(table["variation"] == variation) & (table["capacity_ah"] == cap)]
        other = sub[sub["definition"] != "regret"]["reduction"].to_numpy()
        ax.plot(
            np.full(len(other), i + 0.15),
            np.clip(other, -1.0, 1.0),
            "_",
            color="0.55",
            ms=8,
            label="other definitions (below -100 %: at the axis)" if i == 0 else None,
        )
        reg = sub[sub["definition"] == "regret"]
        for r in reg.itertuples():
            ax.errorbar(
                i,
                r.reduction,
                yerr=[[r.reduction - r.ci_low], [r.ci_high - r.reduction]],
                fmt="o",
                color="C0",
                capsize=2,
                label="regret definition (95 % CI)" if i == 0 else None,
            )
            if r.optimal_policies_differ:
                ax.plot(
                    i,
                    r.reduction,
                    "o",
                    ms=11,
                    mfc="none",
                    color="C3",
                    label="optimal policies of R6 and R7 differ"
                    if "differ" not in " ".join(ax.get_legend_handles_labels()[1])
                    else None,
                )
    ax.axhline(paper.REDUCTION, color="k", ls="--", lw=1, label=f"paper: {paper.REDUCTION * 100:g} %")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_ylim(-1.05, 1.05)  # a reduction is at most 100 %; R7 twice as slow is -100 %
    ax.set_xticks(np.arange(len(cases)), [f"{v}, {c:g} Ah" for v, c in cases], rotation=60, ha="right", fontsize=7)
    ax.yaxis.set_major_formatter(plt.FuncFormatter(lambda y, _: f"{y:.0%}"))
    ax.set_ylabel("learning-time reduction, R7 vs R6")
    ax.set_title("The learning-time claim under other state spaces, discounts and batteries")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return ax
