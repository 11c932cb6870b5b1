"""The buoy's claims that compare two rewards, two batteries or two spans of days (Sections 5
and 6), each check with its record; added in issue 24, item 7.

Runs of the same seed see the same weather in every figure and arm, so differences are paired
by run. A difference of mean Fs counts only beyond :data:`FS_STEP`, the smallest change of
behaviour the buoy's actions can express (as :data:`replicate.claims.body.BODY_MARGIN` does for
the body node).
"""

from __future__ import annotations

import numpy as np

from replicate import paper
from replicate.claims.buoy import PAIRS, _paired
from replicate.claims.registry import (
    NOT_REPLICATED,
    REPLICATED,
    Measured,
    beyond,
    ci_text,
    claim,
    equivalent,
    graded,
    sided,
)
from replicate.models.buoy import Buoy
from replicate.stats import mean_ci

#: The smallest gap between two actions' Fs (normalised frequencies f / max f of the buoy's
#: default action set): a mean Fs difference under it is smaller than moving every decision by
#: one action.
FS_STEP = float(np.diff(np.sort(Buoy().fs(np.arange(Buoy().n_actions)))).min())

ADDED = "Claim added 2026-12-21 (issue 24, item 7); its rule was written after the issue had published the numbers"


def _optimum(results, name) -> str:
    return f"{results[name]['per_seed']['optimal_fs_battery_spearman'].mean():.2f}"


@claim(
    "fig5.adaptation_not_as_good",
    experiments=("fig4", "fig5"),
    statement="Section 5, on Figure 5 (R6, 3.2 Ah): 'the agent's behaviour does not show an adaptation as good as "
    "previously' (Figure 4, 5.2 Ah).",
    expected=NOT_REPLICATED,
    why="With 3.2 Ah the executed Fs follows the battery more closely, not less: the battery spends more time low, "
    "where R6's optimum measures less, so there is more to follow (the optimum's own rho is higher too).",
    revised=f"{ADDED} (rho 0.21 against 0.10).",
)
def check_adaptation_not_as_good(results):
    """Rule: adaptation is Spearman rho(B, executed Fs) per run, as in
    buoy.frequency_follows_battery; paired by seed, Figure 5 - Figure 4: replicated if its CI is
    below 0 (a worse adaptation with 3.2 Ah), not replicated if above 0, inconclusive if it
    straddles 0. Baselines beside it: a random policy's 0 and each battery's optimum's rho."""
    d, n = _paired(results, "fig5", "fig4", "fs_battery_spearman")
    rho = {name: mean_ci(results[name]["per_seed"]["fs_battery_spearman"]) for name in ("fig4", "fig5")}
    return Measured(
        sided([(d, 0, "below")]),
        f"rho(B, Fs): 5.2 Ah {ci_text(rho['fig4'], 2)} (optimum's {_optimum(results, 'fig4')}), 3.2 Ah "
        f"{ci_text(rho['fig5'], 2)} (optimum's {_optimum(results, 'fig5')}); paired 3.2 - 5.2 Ah {ci_text(d)} over "
        f"{n} runs; random policy 0",
    )


@claim(
    "fig6.r7_similar_to_r6",
    experiments=("fig4", "fig5", "fig6", "fig7"),
    statement="End of Section 5: with R7 'the performance of the new reward function still remains similar to that of "
    "the previous one' (R6).",
    expected=REPLICATED,
    why="R6's and R7's optima both measure the most wherever the battery usually is, so their mean Fs differ by a "
    "small fraction of one action step on either battery. On energy they part with 3.2 Ah: R7 spends more time below "
    "25 % (see buoy.suitable_for_both_batteries).",
    revised=f"{ADDED}.",
)
def check_r7_similar_to_r6(results):
    """Rule: performance is the paper's, the mean executed Fs; paired by seed R7 - R6 on each
    battery (Figures 6 - 4, 7 - 5). Similar if the CI lies within +-:data:`FS_STEP`, judged
    by :func:`replicate.claims.registry.equivalent` over both batteries. Baseline: a uniformly random policy's mean Fs (the mean of the
    actions' Fs); the paired time below 25 % is given beside (energy, not performance)."""
    parts, diffs = [], []
    for r6, r7, cap in PAIRS:
        d, n = _paired(results, r7, r6, "mean_fs")
        e, _ = _paired(results, r7, r6, "fraction_below_25")
        diffs.append(d)
        parts.append(f"{cap}: mean Fs R7 - R6 {ci_text(d)} over {n} runs, time below 25 % {ci_text(e)}")
    random_fs = Buoy().fs(np.arange(Buoy().n_actions)).mean()
    return Measured(
        equivalent(diffs, FS_STEP),
        "; ".join(parts) + f" (similar: within +-{FS_STEP:.3f}, one action step; random policy's Fs {random_fs:.2f})",
    )


@claim(
    "fig6.r7_adapts_more_efficiently",
    experiments=("fig4", "fig5", "fig6", "fig7"),
    statement="Section 6, against Figures 4 and 5: R7 'adapts more efficiently the measurements' frequency to the "
    "battery charge level' than R6.",
    expected=NOT_REPLICATED,
    why="R7's executed Fs follows the battery less than R6's on both batteries, as its optimum prescribes: R7's "
    "optimum measures the most in every bin (rho 0), R6's measures less at low charge. (R7 is not faster either: "
    "learning_time.reduction_81.)",
    revised=f"{ADDED}.",
)
def check_r7_adapts_more_efficiently(results):
    """Rule: adaptation is Spearman rho(B, executed Fs) per run; paired by seed R7 - R6 on each
    battery (Figures 6 - 4, 7 - 5), judged by :func:`replicate.claims.registry.sided`:
    replicated if both CIs are above 0, not replicated if one is below, inconclusive otherwise.
    Baselines beside it: each reward's optimum's rho and a random policy's 0."""
    parts, claimed = [], []
    for r6, r7, cap in PAIRS:
        d, n = _paired(results, r7, r6, "fs_battery_spearman")
        claimed.append((d, 0, "above"))
        parts.append(
            f"{cap}: rho(B, Fs) R7 - R6 {ci_text(d)} over {n} runs (optima's rho: R6 {_optimum(results, r6)}, "
            f"R7 {_optimum(results, r7)})"
        )
    return Measured(sided(claimed), "; ".join(parts) + "; random policy 0")


@claim(
    "fig8.complies_with_daily_variation",
    experiments=("fig7", "fig8"),
    statement="Section 6, on Figure 8 (R7, 3.2 Ah, 24 days): 'the agent ends up complying with the daily variation'.",
    expected=REPLICATED,
    why="Over the three days Figure 8 adds, the executed Fs rises and falls with the battery within the day, on "
    "average beyond the tracking threshold, as over Figure 7's last three days. It is not R7's optimum that does so (one Fs in every bin, no daily "
    "variation): the greedy Fs still differs between bins the agent has not finished learning.",
    revised=f"{ADDED}.",
)
def check_complies_with_daily_variation(results):
    """Rule: per run, the mean daily rho_d (Spearman rho of B and executed Fs within day d,
    ``daily_rho.csv``; undefined, a constant B or Fs that day, counted as 0: no tracking) over
    the days Figure 8 adds beyond Figure 7's window ("ends up"). Replicated if the CI of its
    mean is at or above :data:`replicate.paper.TRACKING_RHO`, partly if above a random policy's
    0, not replicated otherwise. Beside it: Figure 7's last days of the same length, and R7's
    optimum (one Fs in every bin: rho_d undefined, 0)."""
    window = int(results["fig7"]["per_seed"]["days"].max())
    rho = results["fig8"]["daily_rho"].fillna({"rho": 0.0})
    added = rho[rho["day"] >= window]
    est = mean_ci(added.groupby("run")["rho"].mean())
    last7 = results["fig7"]["daily_rho"].fillna({"rho": 0.0})
    last7 = last7[last7["day"] >= window - added["day"].nunique()]
    return Measured(
        graded(est.low >= paper.TRACKING_RHO, est.low > 0),
        f"mean daily rho_d over days {window}-{int(added['day'].max())} {ci_text(est, 2)} (threshold "
        f"{paper.TRACKING_RHO:g}; random policy and R7's optimum 0); Figure 7's last {added['day'].nunique()} days "
        f"{ci_text(mean_ci(last7.groupby('run')['rho'].mean()), 2)}",
    )


@claim(
    "rho_sweep.r6_faster_than_r2",
    statement="Opening of Section 6: R6 'is efficient and increases the learning speed as compared to' the earlier "
    "reward functions (read on the buoy: R2, one constant balance beta).",
    expected=REPLICATED,
    why="Against every constant balance of the grid and on both batteries, R6 has learnt its own optimum by day 14 "
    "in surely more runs, and the restricted means beside agree. Each arm learns its own optimum: this is "
    "the speed of learning, not of learning the same policy; the body node's R1 and R2 are not compared (no "
    "common measure).",
    revised=f"{ADDED}; the learnt fractions by day 21 and the restricted means had been seen, the by-day-14 "
    "fractions had not.",
)
def check_r6_faster_than_r2(results):
    """Rule: R2 on the buoy is R6 with a constant rho = beta (every beta of rho_sweep's constant
    arms); learning speed is the fraction of runs that have learnt their own optimum by day 14
    (the paper's "two weeks"; the window is 21 days, so no run is censored before day 14 and
    this is the Kaplan-Meier fraction). Per battery and beta, the paired difference R6 - R2 of
    that indicator: replicated if every CI is above 0, not replicated if none is or one is below
    0, partly otherwise. The restricted means (tau = the window) are given beside."""
    per_seed = results["rho_sweep"]["per_seed"]
    by_14 = per_seed.assign(by_14=per_seed["learned"] & (per_seed["learning_time_days"] <= 14.0))
    table = by_14.pivot_table(index=["capacity_ah", "run"], columns="reward", values="by_14").astype(float)
    means = per_seed.groupby(["capacity_ah", "reward"])["restricted_learning_days"].mean()
    tau = f"restricted mean (tau = {per_seed['days'].max():g} d)"
    parts, sides = [], []
    for cap in sorted(per_seed["capacity_ah"].unique(), reverse=True):
        for c in (r for r in table.columns if r.startswith("R2 ")):
            d = mean_ci((table.loc[cap, "R6"] - table.loc[cap, c]).dropna())
            sides.append(beyond(d, 0))
            parts.append(
                f"{cap:g} Ah R6 - {c.split(' ', 1)[1]} {ci_text(d, 2)} (R6 {means[(cap, 'R6')]:.1f}, "
                f"{c.split(' ', 1)[1]} {means[(cap, c)]:.1f} days)"
            )
    status = graded(set(sides) == {"above"}, "above" in sides and "below" not in sides)
    return Measured(status, f"learnt by day 14, paired, {tau} beside: " + "; ".join(parts))
