"""Rewards compared: learning-time curves, the comparison's bars, the rho sweep, the diagnosis."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from replicate.plots.common import CAPACITY_STYLES, axes_or_new, ci_err, reward_colours


def plot_learned_by_day(table, window_days: float | None = None, ax=None):
    """Learning-time curves: the fraction of runs that have learnt by day d, per reward (colour)
    and battery (line style), with the 95 % pointwise band; the dotted line ends the window,
    past which a run counts as "not learnt within N days".

    Args:
        table: columns reward, capacity_ah, day, fraction, low, high
            (:func:`replicate.experiments.buoy.learned_by_day_table`).
        window_days: the deployment's length (default: the last day of the table).
    """
    ax = axes_or_new(ax, (7, 4.2))
    rewards = list(dict.fromkeys(table["reward"]))
    caps = sorted(table["capacity_ah"].unique(), reverse=True)
    colours = reward_colours(rewards)
    for reward in rewards:
        for j, cap in enumerate(caps):
            g = table[(table["reward"] == reward) & (table["capacity_ah"] == cap)]
            if g.empty:
                continue
            style, label = CAPACITY_STYLES[j % len(CAPACITY_STYLES)], f"{reward}, {cap:g} Ah"
            ax.step(g["day"], g["fraction"], where="post", color=colours[reward], ls=style, lw=1.6, label=label)
            ax.fill_between(g["day"], g["low"], g["high"], step="post", color=colours[reward], alpha=0.08, lw=0)
    window = float(table["day"].max()) if window_days is None else float(window_days)
    ax.axvline(window, color="k", ls=":", lw=1)
    note = f'end of the {window:g}-day window: later runs are\n"not learnt within {window:g} days" '
    ax.text(window, 0.02, note, ha="right", va="bottom", fontsize=7)
    ax.set_xlim(0, window * 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("day of deployment d")
    ax.set_ylabel("fraction of runs learnt by day d")
    ax.set_title("Learning-time curves (Kaplan-Meier, 95 % band)")
    ax.legend(fontsize=7, loc="upper left")
    return ax


#: The bars of :func:`plot_reward_comparison`: their outline and error bars.
BAR_STYLE = {"capsize": 2, "error_kw": {"lw": 0.8}, "edgecolor": "k", "lw": 0.4}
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
    colours = reward_colours(list(dict.fromkeys([*curves["reward"], *rewards])))
    width, colour = 0.8 / len(caps), [colours[r] for r in rewards]
    for ax, (metric, label) in zip(bars, COMPARISON_BARS.items()):
        for j, cap in enumerate(caps):
            g = comparison[(comparison["metric"] == metric) & (comparison["capacity_ah"] == cap)].set_index("reward")
            g = g.reindex(rewards)
            x = np.arange(len(rewards)) + (j - (len(caps) - 1) / 2) * width
            err = ci_err(g["value"], g["ci_low"], g["ci_high"]).clip(min=0)
            shade = {"alpha": 1.0, "hatch": None} if j == 0 else {"alpha": 0.55, "hatch": "//"}  # the first solid
            ax.bar(x, g["value"], width * 0.9, yerr=err, color=colour, label=f"{cap:g} Ah", **shade, **BAR_STYLE)
        ax.set_xticks(np.arange(len(rewards)), rewards, fontsize=7, rotation=30)
        ax.set_title(label, fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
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
    axes = np.ravel(axes_or_new(axes, (6.4 * len(caps), 6.4), 1, len(caps), squeeze=False))
    family = dict(zip(arms["reward"], arms["family"]))
    colours = reward_colours(arms["reward"], plt.get_cmap("tab10").colors)  # ten: the sweep has nine arms by default
    for ax, cap in zip(axes, caps):
        by_cap = comparison[comparison["capacity_ah"] == cap]
        for reward in arms["reward"]:
            g = by_cap[by_cap["reward"] == reward].set_index("metric")
            if g.empty:
                continue
            fs, below, learnt = g.loc["mean_fs"], g.loc["fraction_below_25"], g.loc["learned_fraction"]
            x, y = below["value"] * 100, fs["value"]
            xerr = ci_err(x, below["ci_low"] * 100, below["ci_high"] * 100)
            yerr = ci_err(y, fs["ci_low"], fs["ci_high"])
            fmt, ms = RHO_SWEEP_MARKERS.get(family.get(reward), "o"), 14 if family.get(reward) == "paper's rho" else 7
            label = f"{reward} (learnt {learnt['value']:.0%})"
            ax.errorbar(
                x, y, xerr=xerr, yerr=yerr, fmt=fmt, ms=ms, color=colours[reward], capsize=2, lw=0.8, label=label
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
    axes = np.ravel(axes_or_new(axes, (3.2 * len(rewards) + 0.8, 3.4), 1, len(rewards), squeeze=False))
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
