"""The buoy's claims (Figures 4-8, the learning time, the rho sweep and the conclusion), each
check with its record.

The data are each figure's ``per_seed.csv`` (one row per run), ``frequency_by_battery.csv``
(one row per run and battery bin) and ``daily_rho.csv``, the ``learning_time`` tables and the
``rho_sweep`` comparison; runs of the same seed see the same weather, so differences are paired.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from replicate import paper
from replicate.analysis.buoy import uninformative_definitions
from replicate.analysis.trade_off import dominance
from replicate.censored import single_run_odds
from replicate.claims.registry import (
    INCONCLUSIVE,
    NOT_REPLICATED,
    PARTLY,
    REPLICATED,
    Measured,
    beyond,
    ci_text,
    claim,
    graded,
    interval,
    odds_text,
    sided,
)
from replicate.stats import mean_ci

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd

BUOY_FIGURES = ("fig4", "fig5", "fig6", "fig7", "fig8")

#: R6 and R7 over the same battery and days: (R6's figure, R7's figure, battery).
PAIRS = (("fig4", "fig6", "5.2 Ah"), ("fig5", "fig7", "3.2 Ah"))


def _fraction_status(pattern) -> str:
    """Rule of the single-run claims: replicated if at least half the runs show the pattern
    (:data:`replicate.paper.MOST_RUNS`), partly if the Clopper-Pearson CI of the fraction is
    above 0 (some runs surely do), not replicated otherwise."""
    pattern = np.asarray(pattern, dtype=bool)
    if pattern.size == 0:
        return NOT_REPLICATED
    odds = single_run_odds(pattern)
    return graded(odds.value >= paper.MOST_RUNS, odds.low > 0)


def _paired(results, a: str, b: str, column: str):
    """mean_ci of results[a] - results[b] in ``column`` of per_seed, paired by run (same seed,
    same weather), over the runs where both are defined; and that count."""
    x, y = (results[name]["per_seed"].set_index("run")[column] for name in (a, b))
    d = (x - y).dropna()
    return mean_ci(d), len(d)


def _learnt_by(results, reward: str, figures, learnt: bool) -> Measured:
    """Rule: in each of ``figures``, the runs learnt (``learnt``) or not learnt by the paper's days
    for ``reward`` (:data:`replicate.paper.LEARNING_DAYS`), judged by :func:`_fraction_status`;
    the weaker status of the figures. A run is censored only at the window's end, after those
    days, so the fraction is the Kaplan-Meier one. Beside it, the restricted mean."""
    days, parts, statuses = paper.LEARNING_DAYS[reward], [], []
    for name in figures:
        per_seed = results[name]["per_seed"]  # a censored run's time is the window's length
        by = per_seed["learned"].to_numpy() & (per_seed["learning_time_days"].to_numpy() <= days)
        pattern = by if learnt else ~by
        statuses.append(_fraction_status(pattern))
        est, tau = mean_ci(per_seed["learning_time_days"]), per_seed["days"].max()
        parts.append(
            f"{name} {reward}: {'learnt' if learnt else 'not learnt'} by day {days:g} in {odds_text(pattern)}; "
            f"restricted mean (tau = {tau:g} d) {ci_text(est, 1)} days"
        )
    return Measured(min(statuses, key=(NOT_REPLICATED, PARTLY, REPLICATED).index), "; ".join(parts))


@claim(
    "buoy.frequency_follows_battery",
    experiments=BUOY_FIGURES,
    statement="With R6 and R7 the agent adjusts the measurement frequency to the battery level (Figs. 4-8).",
    expected=PARTLY,
    why="Each reward is judged against its own optimum. R6's optimum prescribes measuring less at low charge, and its "
    "agent's Fs and battery level are associated beyond a random policy's 0, but under the 0.2 threshold in one "
    "figure at least. R7's optimum measures the most in every bin (rho 0): R7 prescribes no adjustment, and the "
    "association its agent shows comes from low bins not yet learnt, where the greedy Fs is still that of untried ties.",
    revised="Rule revised 2026-12-14 (c0887ad) after the numbers were published (443068a): Spearman(B, Fs) judged against "
    "0.2 (TRACKING_RHO) and the random and optimal policies' (earlier verdict: replicated). Revised again "
    "2026-12-21 (issue 24, item 6) after the numbers were seen: R6 and R7 judged apart, each against its optimum; "
    "earlier rule (c0887ad) pooled the five figures; earlier verdict: partly.",
)
def check_frequency_rises(results):
    """Rule: a figure's agent follows the battery if the CI of its mean Spearman rho(B,
    executed Fs) is at or above :data:`replicate.paper.TRACKING_RHO` and its learnt Fs in the
    top bin exceeds its mean below 50 %; it shows an association if that CI is above a
    uniformly random policy's rho (0: its Fs does not depend on B). An association counts for
    a reward only where the reward prescribes one: its optimum's mean rho (value iteration's Fs
    in the bins each run visited) above 0. Per reward (R6: Figs. 4-5; R7: Figs. 6-8):
    replicated if every figure follows, partly if every figure shows a prescribed association,
    not replicated otherwise. The claim: replicated if both rewards are, not replicated if
    neither is even partly, partly otherwise."""
    parts, by_reward = [], {}
    for name in BUOY_FIGURES:
        per_seed, freq = results[name]["per_seed"], results[name]["frequency_by_battery"]
        est, optimum = mean_ci(per_seed["fs_battery_spearman"]), per_seed["optimal_fs_battery_spearman"].mean()
        by_bin = freq.groupby("bin")["final_greedy_fs"].mean()
        lower_half = freq.groupby("bin")["soc_high"].first() <= 0.5
        follows = est.low >= paper.TRACKING_RHO and by_bin.iloc[-1] > by_bin[lower_half].mean()
        by_reward.setdefault(per_seed["reward"].iloc[0], []).append((follows, est.low > 0 and optimum > 0))
        parts.append(f"{name} {ci_text(est, 2)} (optimum's {optimum:.2f})")
    status = {r: graded(all(f for f, _ in v), all(a for _, a in v)) for r, v in by_reward.items()}
    overall = graded(set(status.values()) == {REPLICATED}, set(status.values()) != {NOT_REPLICATED})
    per_reward = ", ".join(f"{r} {s}" for r, s in status.items())
    return Measured(
        overall,
        f"Spearman rho(B, Fs), threshold {paper.TRACKING_RHO:g}, random policy 0: {'; '.join(parts)}; per reward: "
        f"{per_reward}",
    )


@claim(
    "fig4.r6_rarely_critical",
    experiments=("fig4", "fig5"),
    statement="With 5.2 Ah and R6 'the agent never explores the environment when the battery level is critical' "
    "(< 25 %; Section 5, on Figure 4).",
    expected=PARTLY,
    why="Rarely, not never: the time below 25 % is about 1 % of the deployment, less than with 3.2 Ah, but one run in "
    "seven or so dips below 25 % at least once, more than the 5 % of runs 'never' allows.",
    revised="Rule revised 2026-12-21 (issue 24, item 6) after the numbers were seen: 'never' judged on the runs "
    "ever below 25 %; earlier rule (c0887ad) read 'never' as 'rarely' (time below 25 %); earlier verdict: replicated. "
    "Revised again 2026-12-21 after the load variations' numbers were seen: 'never' no longer also needs less time "
    "below 25 % than with 3.2 Ah, which fails where neither battery ever goes below 25 % (the 15 s measurement: "
    "not replicated by the earlier rule, replicated by this one); the default verdict is unchanged.",
)
def check_r6_rarely_critical(results):
    """Rule: "never" holds if at most 1 - :data:`replicate.paper.MOST_RUNS_STRICT` of the
    5.2-Ah runs ever go below 25 % (the 5 % allowance for the tail of a distribution over
    seeds that "all runs" gets elsewhere) and the time below 25 % is surely under
    :data:`replicate.paper.RARELY_FRACTION`: replicated. Partly ("rarely") if not, but that
    time is surely under it and less than with 3.2 Ah (the paper's reason for its second
    experiment); not replicated otherwise."""
    big, small = results["fig4"]["per_seed"], results["fig5"]["per_seed"]
    est = mean_ci(big["fraction_below_25"])
    short = est.high < paper.RARELY_FRACTION
    rarely = short and big["fraction_below_25"].mean() < small["fraction_below_25"].mean()
    never = big["reached_critical_band"].mean() <= 1 - paper.MOST_RUNS_STRICT
    return Measured(
        graded(never and short, rarely),
        f"runs ever below 25 %: 5.2 Ah {odds_text(big['reached_critical_band'])} ('never' allows "
        f"{1 - paper.MOST_RUNS_STRICT:.0%}), 3.2 Ah {small['reached_critical_band'].mean():.0%}; time below 25 %: "
        f"5.2 Ah {ci_text(est)} (rarely: under {paper.RARELY_FRACTION:g}), 3.2 Ah {small['fraction_below_25'].mean():.3f}",
    )


def fig4_pattern(daily_rho: pd.DataFrame) -> pd.Series:
    """Whether each run shows Figure 4's story on its daily rho_d (days from 0): rho_d > 0 on some
    day of :data:`replicate.paper.FIG4_LEARNT_DAYS`, rho_d <= 0 or undefined on some day of
    ``FIG4_LOST_DAYS``, and rho_d > 0 on every day from ``FIG4_RELEARNT_DAY`` to the end. Indexed by run."""
    import pandas as pd

    rho = daily_rho.pivot(index="run", columns="day", values="rho")
    days = rho.columns.to_numpy()
    positive = (rho > 0).to_numpy()  # NaN (constant B or Fs that day) is no tracking
    (l0, l1), (o0, o1), late = paper.FIG4_LEARNT_DAYS, paper.FIG4_LOST_DAYS, days >= paper.FIG4_RELEARNT_DAY
    learnt = positive[:, (days >= l0) & (days <= l1)].any(axis=1)
    lost = (~positive[:, (days >= o0) & (days <= o1)]).any(axis=1)
    relearnt = positive[:, late].all(axis=1) & late.any()  # no day from FIG4_RELEARNT_DAY on: not relearnt
    return pd.Series(learnt & lost & relearnt, index=rho.index)


@claim(
    "fig4.learns_loses_relearns",
    statement="Figure 4 (R6, 5.2 Ah): a tracking behaviour learnt by about day 6 is lost as the battery falls again, "
    "then relearnt around day 16.",
    experiments=("fig4", "fig5", "fig6", "fig7"),
    expected=INCONCLUSIVE,
    why="About one R6 run in four tells the paper's story, but R7, whose paper story has no loss, shows it as often "
    "on the same weathers (paired difference around 0, its CI straddling it, with either battery): the pattern is "
    "what the daily rho_d's swings with the weather give any reward, not a trace of R6's learning history.",
    robustness="fragile: inconclusive on six seed blocks of 100 runs (base seeds 0, 1000, ..., 5000), the paired R6 - "
    "R7 between -0.04 and +0.07, one CI's low end at 0",
    revised="Rule revised 2026-12-21 (issue 24, item 6) after the numbers were seen: judged against R7's runs on the "
    "same weathers; earlier rule (c0887ad) judged R6's fraction alone; earlier verdict: partly.",
)
def check_fig4_relearns(results):
    """Rule: per run, :func:`fig4_pattern` on the daily rho_d (``daily_rho.csv``); baseline:
    the same pattern in R7's runs of the same seeds and battery (Figure 6, same weathers),
    a reward for which the paper tells no loss. On the paired difference of the two
    indicators (R6 - R7, 5.2 Ah): if its CI is above 0, the claim is judged on R6's fraction by
    :func:`_fraction_status` (replicated at half the runs or more); not replicated if the CI is
    below 0; inconclusive if it straddles 0. The 3.2-Ah pair (Figures 5 and 7) is given beside."""
    (l0, l1), (o0, o1) = paper.FIG4_LEARNT_DAYS, paper.FIG4_LOST_DAYS
    text = (
        f"learnt (rho_d > 0 on some day {l0}-{l1}), lost (rho_d <= 0 on some day {o0}-{o1}) and relearnt (rho_d > 0 "
        f"every day from {paper.FIG4_RELEARNT_DAY})"
    )
    sides = []
    for r6, r7, cap in PAIRS:
        a, b = (fig4_pattern(results[name]["daily_rho"]) for name in (r6, r7))
        diff = mean_ci((a.astype(float) - b.astype(float)).dropna())
        sides.append((beyond(diff, 0), a))
        text += f"; {cap}: R6 in {odds_text(a)}, R7 in {odds_text(b)}, paired R6 - R7 {ci_text(diff, 2)}"
    side, pattern = sides[0]  # the claim is Figure 4's (5.2 Ah)
    status = {"above": _fraction_status(pattern), "below": NOT_REPLICATED}.get(side, INCONCLUSIVE)
    return Measured(status, text)


@claim(
    "fig5.small_battery_lowers_fs",
    experiments=("fig4", "fig5"),
    statement="Figure 5: with 3.2 Ah, R6 lowers Fs below 50 % charge more than with 5.2 Ah.",
    expected=INCONCLUSIVE,
    why="The mean Fs below 50 % is lower with 3.2 Ah (0.46 against 0.51), but paired by seed over the runs whose "
    "5.2-Ah battery also fell below 50 % (about half) the CI includes 0. Between 25 % and 50 % R6's optimum is the "
    "most measurements with either battery (rho_3 = 0.3 of Fs outweighs a step's effect on B); only below 25 % does "
    "it measure least, and there the 3.2-Ah runs spend 3 % of their time.",
)
def check_small_battery_lowers_fs(results):
    """Rule: per run, the mean executed Fs while B < 50 %
    (``mean_fs_below_50``) with 3.2 Ah (Figure 5) minus with 5.2 Ah (Figure 4), paired by seed
    (same weather); :func:`replicate.claims.registry.sided` with the claim that it is below 0."""
    est, n = _paired(results, "fig5", "fig4", "mean_fs_below_50")
    f4, f5 = results["fig4"]["per_seed"], results["fig5"]["per_seed"]
    return Measured(
        sided([(est, 0.0, "below")]),
        f"mean Fs while B < 50 %: 5.2 Ah {f4['mean_fs_below_50'].mean():.3f}, 3.2 Ah "
        f"{f5['mean_fs_below_50'].mean():.3f}; paired 3.2 - 5.2 Ah {ci_text(est)} over the {n} runs below 50 % "
        "with both",
    )


@claim(
    "fig6.r7_better_when_high",
    experiments=("fig4", "fig6"),
    statement="R7 improves performance (Fs) when the battery is high, compared with R6 (Section 'Continuous reward "
    "function').",
    expected=NOT_REPLICATED,
    why="Above 75 % both optima measure the most (R6's rho_1 = 1 rewards Fs alone, R7's Fs x B is nearly Fs), so "
    "there is no reason for a difference; the measured one, paired by seed, is under 1 % of Fs and against the claim "
    "(R7 slightly lower).",
)
def check_r7_better_when_high(results):
    """Rule: per run, the mean executed Fs while B >= 75 %
    (``mean_fs_above_75``) with R7 (Figure 6) minus with R6 (Figure 4), 5.2 Ah, paired by seed
    (same weather); :func:`replicate.claims.registry.sided` with the claim that it is above 0."""
    est, n = _paired(results, "fig6", "fig4", "mean_fs_above_75")
    return Measured(
        sided([(est, 0.0, "above")]), f"mean Fs while B >= 75 %: R7 - R6 {ci_text(est)} over {n} paired runs"
    )


def top_bin_highest(freq: pd.DataFrame) -> pd.Series:
    """Whether each run's final greedy Fs in the top battery bin is the highest (ties count)
    over the bins it visited; runs that never reached the top bin are left out. Indexed by run."""
    highest = freq.groupby("run")["final_greedy_fs"].max()
    at_top = freq[freq["bin"] == freq["bin"].max()].set_index("run")["final_greedy_fs"].sort_index()
    return at_top >= highest[at_top.index] - 1e-9


@claim(
    "fig6.fs_highest_at_full",
    statement="Figure 6: the measurement frequency is maximum when the battery is fully charged.",
    expected=REPLICATED,
    why="The top bin is the most visited and its optimum is the most measurements: it is learnt first.",
)
def check_fs_highest_at_full(results):
    """Rule: per run of Figure 6 (R7, 5.2 Ah), :func:`top_bin_highest`;
    the fraction of runs judged by :func:`_fraction_status`."""
    pattern = top_bin_highest(results["fig6"]["frequency_by_battery"])
    return Measured(_fraction_status(pattern), f"learnt Fs highest in the top bin in {odds_text(pattern)}")


@claim(
    "fig6.r7_learns_in_three_days",
    experiments=("fig6", "fig7"),
    statement="R7 adapts the frequency in less than three days.",
    expected=PARTLY,
    why="Some runs learn by day 3, surely more than none on either battery, but far from most (about one in twelve "
    "with 5.2 Ah, one in a hundred with 3.2 Ah): the greedy policy keeps meeting battery bins it has not learnt as the "
    "battery drifts down over the weeks.",
    robustness="fragile: by the earlier rule (the restricted mean), over other start months and mountings "
    "(learning_time_sensitivity) R7's mean time is under 3 days in 10 of 32 season x mounting x battery cases, where "
    "the battery stays high (R6's in 19)",
    revised="Rule revised 2026-12-21 (issue 24, item 4) after the numbers were seen: judged on the runs learnt by day "
    "3 (a Kaplan-Meier fraction) instead of the restricted mean of times capped at 21 days; earlier verdict: not "
    "replicated. Verdict moved 2026-12-21 (issue 24, item 1: judged on two seed blocks of 100 runs and pooled, 200 "
    "runs; the rule unchanged): with 3.2 Ah no run of the first 100 learnt by day 3, two of 200 did; earlier "
    "verdict (100 runs): not replicated.",
)
def check_r7_under_three_days(results):
    """Rule: :func:`_learnt_by` day 3 in Figures 6 and 7."""
    return _learnt_by(results, "R7", ("fig6", "fig7"), learnt=True)


@claim(
    "fig4.r6_needs_two_weeks",
    experiments=("fig4", "fig5"),
    statement="R6 needs more than two weeks to adapt.",
    expected=PARTLY,
    why="R6 learns about as fast as R7 (both optima measure the most above 25 %): most runs have learnt by day 14; "
    "the others, about a fifth at 5.2 Ah and a third at 3.2 Ah, have not, as the battery drifts into bins not yet "
    "learnt.",
    robustness="robust: by the earlier rule (the restricted mean), R6's mean time exceeds 14 days in 2 of 32 season x "
    "mounting x battery cases only",
    revised="Rule revised 2026-12-21 (issue 24, item 4) after the numbers were seen: judged on the runs not learnt by "
    "day 14 (a Kaplan-Meier fraction) instead of the restricted mean of times capped at 21 days; earlier verdict: not "
    "replicated.",
)
def check_r6_over_two_weeks(results):
    """Rule: :func:`_learnt_by` day 14 in Figures 4 and 5: the runs not learnt by then."""
    return _learnt_by(results, "R6", ("fig4", "fig5"), learnt=False)


def reduction_text(row) -> str:
    """A reduction R7 vs R6 with its CI (a row of ``definition_reductions`` or ``fidelity``), as
    ``+12% [+3%, +20%]``."""
    return interval(row.reduction, row.ci_low, row.ci_high, "+.0%")


def reduction_verdicts(lt: dict) -> tuple[pd.DataFrame, dict, list, list]:
    """``learning_time``'s reductions (``definition_reductions``) under the informative
    definitions, the uninformative ones with their reasons
    (:func:`replicate.analysis.buoy.uninformative_definitions`), and the definitions under which
    the reduction's CI reaches :data:`replicate.paper.REDUCTION` on every battery, and under which
    R7 is surely faster (CI above 0) on every battery."""
    left_out = uninformative_definitions(lt["definitions"])
    red = lt["definition_reductions"][~lt["definition_reductions"]["definition"].isin(left_out)]
    by_definition = red.groupby("definition", sort=False)
    holds = [name for name, g in by_definition if (g["ci_high"] >= paper.REDUCTION).all()]
    faster = [name for name, g in by_definition if (g["ci_low"] > 0).all()]
    return red, left_out, holds, faster


@claim(
    "learning_time.reduction_81",
    statement="R7 reduces the learning time by 81 % compared with R6.",
    expected=PARTLY,
    why="Far short of 81 % under every informative definition: R6 and R7 prescribe the same action wherever the "
    "battery usually is. Under the regret definition R7 is surely slower, at every tolerance we tried (0.05-0.3); "
    "only at the onset of tracking (rho_d >= 0.2, an event of the first days) is it surely faster on both batteries, "
    "by about a tenth, which the rule counts as partly.",
    robustness="robust: the reduction reaches 81 % in none of 32 season x mounting x battery cases; R7 is surely "
    "faster in 2 of 32, what chance alone gives at the 5 % level (1.6 expected)",
    revised="Rule revised 2026-12-21 (issue 24, item 5) after the numbers were seen: a definition met from the start "
    "in most runs (median under one day) is flagged uninformative and left out of 'any of N'; earlier verdict: not "
    "replicated (unchanged). Verdict moved 2026-12-21 (issue 24, item 1: judged on two seed blocks of 100 runs and "
    "pooled, 200 runs; the rule unchanged): on the pooled runs R7 is surely faster on both batteries under one "
    "definition (d_onset_rho_0.2), on neither block alone; earlier verdict (100 runs): not replicated.",
)
def check_reduction(results):
    """Judged over every informative definition of the learning time
    (replicate.learning.DEFINITIONS), giving the claim every fair reading: replicated if under at
    least one definition the reduction's CI reaches the paper's 81 % on both batteries; partly if
    under some definition R7 is surely faster (CI above 0) on both batteries, but short of 81 %;
    not replicated otherwise. A definition is uninformative, and left out of the count and of
    R7's largest advantage, if its criterion holds from the start in most runs
    (:func:`replicate.analysis.buoy.uninformative_definitions`: a median under one day for R6 or
    R7 on either battery): its reduction is a ratio of near-zero times (this rule was added in
    issue 24, after the numbers were seen; it can only move the verdict towards not replicated).
    The reduction of the censored medians, with its paired bootstrap CI (learning_time's
    median_reduction table), is given beside the verdict; it does not enter the rule."""
    lt, claimed = results["learning_time"], paper.REDUCTION
    red, left_out, holds, faster = reduction_verdicts(lt)
    implied = 1 - paper.LEARNING_DAYS["R7"] / paper.LEARNING_DAYS["R6"]
    best, regret = red.loc[red["reduction"].idxmax()], red[red["definition"] == "regret"]
    text = f"regret definition, restricted means (tau = {regret['window_days'].max():g} d): " + "; ".join(
        f"{r.capacity_ah:g} Ah {reduction_text(r)}" for r in regret.itertuples()
    )
    text += (
        f"; reaching 81 % under {len(holds)} of {red['definition'].nunique()} informative definitions, R7 surely "
        f"faster on both batteries under {len(faster)} ({', '.join(faster) or 'none'}); R7's largest advantage "
        f"{reduction_text(best)} ({best['definition']}, {best['capacity_ah']:g} Ah) (paper: a reduction of "
        f"{claimed:.0%}; its own 3 and 14 days imply {implied:.0%})"
    )
    text += "".join(f"; {name} left out ({reason})" for name, reason in left_out.items())
    text += "; reduction of the censored medians (Kaplan-Meier, paired bootstrap): " + "; ".join(
        f"{r.capacity_ah:g} Ah {r.text} (R6 {r.r6_median_days:.1f}, R7 {r.r7_median_days:.1f} days)"
        for r in lt["median_reduction"].itertuples()
    )
    return Measured(graded(bool(holds), bool(faster)), text)


@claim(
    "fig4.rho_best",
    experiments=("rho_sweep",),
    statement="rho = (1, 0.6, 0.3, 0) are 'the best values' for R6 (Section 'Design of a piecewise reward function').",
    expected=PARTLY,
    why="On the trade-off's frontier, not the best: no rho of the sweep is surely better on one measure and no worse "
    "on the other, on either battery, but the paper's rho dominates only the evenly spaced (0.8, 0.6, 0.4, 0.2); the "
    "flatter and shifted-up vectors measure more for more time below 25 %, the steeper (1, 0.4, 0.1, 0) measures less "
    "for less time below 25 % (trade-offs the paper gives no weights to rank).",
    robustness="fragile: in a 20-seed development run the flatter (1, 0.8, 0.5, 0.2) dominated it with 5.2 Ah, its "
    "extra time below 25 % not yet surely above 0",
    revised="Rule revised 2026-12-21 (issue 24, item 6) after the numbers were seen: 'best' now needs dominating "
    "every other rho, undominated alone is 'on the frontier' (partly); earlier rule (c0887ad) counted undominated "
    "as best; earlier verdict: replicated.",
)
def check_rho_best(results):
    """Rule: the paper names no measure, so its own trade-off is read as the measure:
    performance (mean executed Fs) against energy (time below 25 % of charge), one rho beating
    another if it dominates it (:func:`replicate.analysis.trade_off.dominance`: paired 95 % CI
    surely better on one measure and surely worse on neither). With no weights to rank the two
    measures, "the best values" is read as better than each alternative under any weighting,
    i.e. dominating every other rho of the sweep (rho_sweep: RHOS). Replicated if on both
    batteries the paper's rho dominates every other; partly ("on the frontier", not best) if
    on both no other rho dominates it; not replicated if one does on some battery. The
    evidence gives the stricter reading of "no worse on energy" (the CI of the difference in
    time below 25 % at or under 0) and R7 (rho = B) as a reference."""
    comparison, arms = results["rho_sweep"]["comparison"], results["rho_sweep"]["arms"]
    others = list(arms.loc[arms["family"] == "other rho", "reward"])
    below_25 = comparison[comparison["metric"] == "fraction_below_25"].set_index(["capacity_ah", "reward"])
    r7 = {"a": "R7 dominates it", "b": "it dominates R7", "neither": "neither it nor R7 dominates"}
    dominated_on, dominates_all, parts = [], [], []
    for cap in sorted(comparison["capacity_ah"].unique(), reverse=True):
        against = {a: dominance(comparison, cap, a, "R6") for a in others}
        beats, beaten = ([a for a in others if against[a] == side] for side in ("a", "b"))
        strict = [a for a in beats if below_25.loc[(cap, a), "minus_R6_ci_high"] <= 0]  # surely no more time
        dominated_on.append(bool(beats))
        dominates_all.append(len(beaten) == len(others))
        parts.append(
            f"{cap:g} Ah: dominated by {', '.join(beats) or 'no other rho'} "
            f"(under the stricter energy reading by {', '.join(strict) or 'none'}); it dominates "
            f"{len(beaten)} of {len(others)} ({', '.join(beaten) or 'none'}); "
            f"{r7[dominance(comparison, cap, 'R7', 'R6')]}"
        )
    return Measured(
        graded(all(dominates_all), not any(dominated_on)),
        f"rho = {paper.RHO} against {len(others)} other rho, {int(comparison['n_seeds'].iloc[0])} paired runs; "
        + "; ".join(parts),
    )


@claim(
    "buoy.suitable_for_both_batteries",
    experiments=BUOY_FIGURES,
    statement="R6 and R7 are both suitable whatever the battery capacity.",
    expected=PARTLY,
    why="With 5.2 Ah almost no run empties the battery; with 3.2 Ah R7, which never prescribes measuring less (its "
    "optimum is the most measurements in every bin), empties it in some runs, more over 24 days.",
)
def check_buoy_survives(results):
    """Rule: replicated if in every buoy figure at least :data:`replicate.paper.MOST_RUNS_STRICT`
    of runs never empty the battery, partly if in some figure they do, not replicated otherwise."""
    alive = {name: results[name]["per_seed"]["alive"].mean() for name in BUOY_FIGURES}
    most = paper.MOST_RUNS_STRICT
    return Measured(
        graded(min(alive.values()) >= most, max(alive.values()) >= most),
        "runs never empty: " + ", ".join(f"{k} {v:.0%}" for k, v in alive.items()),
    )


@claim(
    "fig8.converges_in_24_days",
    experiments=("fig7", "fig8"),
    statement="A 24-day run confirms that R7's Q-values converge.",
    expected=PARTLY,
    why="Most runs end within the regret tolerance, but not all: low bins are reached late.",
)
def check_24_days(results):
    """Rule: replicated if at least :data:`replicate.paper.MOST_RUNS_STRICT` of the 24-day runs
    have learnt by the end, partly if more than half have, not replicated otherwise."""
    f7, f8 = results["fig7"]["per_seed"], results["fig8"]["per_seed"]
    l7, l8 = f7["learned"].mean(), f8["learned"].mean()
    return Measured(
        graded(l8 >= paper.MOST_RUNS_STRICT, l8 >= paper.MOST_RUNS),
        f"runs learnt by the end: 21 days {l7:.0%}, 24 days {l8:.0%}; final regret 21 d "
        f"{ci_text(mean_ci(f7['final_regret']))}, 24 d {ci_text(mean_ci(f8['final_regret']))}",
    )


def policy_agreement(a: pd.DataFrame, b: pd.DataFrame) -> pd.Series:
    """Per run, the share of the bins visited in both runs where the final greedy Fs agree
    (``frequency_by_battery`` tables of two experiments over the same seeds). Indexed by run."""
    m = a.merge(b, on=["run", "bin"], suffixes=("_a", "_b"))
    same = (m["final_greedy_fs_a"] - m["final_greedy_fs_b"]).abs() < 1e-9
    return same.groupby(m["run"]).mean()


@claim(
    "fig8.same_policy",
    experiments=("fig7", "fig8"),
    statement="Figures 7 and 8: the 21- and 24-day runs converge to the same behaviour ('the agent's policy converges "
    "to the same behaviour').",
    expected=NOT_REPLICATED,
    why="The greedy policies of the same seed agree on most bins but not on nine in ten: they agree in every run on "
    "the top two bins (B >= 75 %) and rarely on the lowest, the least visited, which are still changing after three "
    "more days.",
)
def check_same_policy(results):
    """Rule: per seed, :func:`policy_agreement` of the 21-day
    (Figure 7) and the 24-day run (Figure 8); replicated if the mean's CI is at or above
    :data:`replicate.paper.POLICY_AGREEMENT`, not replicated if below, inconclusive if it
    straddles it. The agreement of each with value iteration's policy is given beside it."""
    f7, f8 = results["fig7"]["frequency_by_battery"], results["fig8"]["frequency_by_battery"]
    est = mean_ci(policy_agreement(f7, f8))
    optimal = [
        ((f["final_greedy_fs"] - f["optimal_fs"]).abs() < 1e-9).groupby(f["run"]).mean().mean() for f in (f7, f8)
    ]
    return Measured(
        sided([(est, paper.POLICY_AGREEMENT - 1e-12, "above")]),
        f"final greedy Fs agree on {ci_text(est)} of the bins both runs visited (threshold "
        f"{paper.POLICY_AGREEMENT:.0%}); agreement with the optimum: 21 d {optimal[0]:.0%}, "
        f"24 d {optimal[1]:.0%}",
    )


@claim(
    "fig8.q_values_converge",
    experiments=("fig7", "fig8"),
    statement="Figure 8 'confirms the convergence of the Q-values' (not only of the policy).",
    expected=PARTLY,
    why="The greedy policy is near-optimal long before the Q-values are: Q_T is still about a third of Q*'s range "
    "from value iteration's Q* (the learning rate zeta / visits keeps the early, exploratory returns in the average, "
    "and the bin-level model behind Q* is itself an approximation), but slightly closer after 24 days than after 21.",
)
def check_q_values_converge(results):
    """Rule: ``q_error`` per run (mean |Q_T - Q*| over the visited
    (bin, action) pairs over Q*'s range, :func:`replicate.experiments.buoy.q_error`): replicated
    if the 24-day mean's CI is below :data:`replicate.paper.Q_TOLERANCE`; partly if not,
    but the error at 24 days is surely smaller than at 21 days (paired by seed: converging, not
    converged); not replicated otherwise."""
    e7, e8 = mean_ci(results["fig7"]["per_seed"]["q_error"]), mean_ci(results["fig8"]["per_seed"]["q_error"])
    d, _ = _paired(results, "fig8", "fig7", "q_error")
    return Measured(
        graded(e8.high < paper.Q_TOLERANCE, d.high < 0),
        f"|Q_T - Q*| / range of Q*: 21 d {ci_text(e7)}, 24 d {ci_text(e8)}, paired 24 - 21 d {ci_text(d)} "
        f"(tolerance {paper.Q_TOLERANCE:g})",
    )


@claim(
    "conclusion.r6_r7_better_than_r1_r2",
    experiments=("rho_sweep",),
    statement="Conclusion: the buoy's rewards R6 and R7 do better than the body node's R1 and R2.",
    expected=PARTLY,
    why="As stated, the claim compares two case studies with no measure in common (different nodes, states, actions "
    "and objectives). Its fairest reading on one node: R2's idea, one balance beta between performance and battery, "
    "is R2 itself on the buoy, R6 with a constant rho = beta. There R6 and R7 win some comparisons and lose none; the "
    "others are trade-offs (the constant balance surely better on one measure, surely worse on the other) or show no "
    "sure difference; the evidence names each. R1 does not transfer (its battery difference has no scale on the buoy).",
    robustness="fragile: the win count moves with the seed block (6, 5, 8, 9, 7, 7 of 12, none lost, on base seeds 0, "
    "1000, ..., 5000 of 100 runs), the status (partly) does not; the betas are a grid the paper never proposes for "
    "the buoy",
    revised="Rule revised 2026-12-21 (issue 24, item 6) after the numbers were seen: every beta of the grid counts, "
    "each comparison named win, loss, trade-off or no sure difference, a loss making it not replicated; earlier rule "
    "(c0887ad) counted wins only; earlier verdict: partly.",
)
def check_cross_case_conclusion(results):
    """Rule: the claim compares two case studies, and no measure is common to both; its
    fairest reading on one node is R2's idea (one balance beta between performance and battery)
    on the buoy, where R2 = beta Fs + (1 - beta) B is R6 with a constant rho = beta (every beta
    of rho_sweep's constant arms, BETAS, counts; R1 does not transfer, its battery difference
    needs a scale the paper gives for the body node only). Per battery, constant arm C and P in
    {R6, R7}, on the trade-off (mean Fs against time below 25 %,
    :func:`replicate.analysis.trade_off.dominance`): a win if P dominates C, a loss if C
    dominates P, a trade-off if each is surely better on one measure, no sure difference
    otherwise. Replicated if every comparison is a win, not replicated if none is or any is a
    loss, partly otherwise."""
    comparison, arms = results["rho_sweep"]["comparison"], results["rho_sweep"]["arms"]
    constants = list(arms.loc[arms["family"] == "constant rho (R2)", "reward"])
    trade_off, kinds, parts = comparison[comparison["metric"].isin(["mean_fs", "fraction_below_25"])], [], []
    capacities = sorted(comparison["capacity_ah"].unique(), reverse=True)
    for cap, p, c in itertools.product(capacities, ("R6", "R7"), constants):
        rows = trade_off[(trade_off["capacity_ah"] == cap) & (trade_off["reward"] == c)]
        sure = bool(((rows[f"minus_{p}_ci_low"] > 0) | (rows[f"minus_{p}_ci_high"] < 0)).any())
        kind = {"b": "win", "a": "loss"}.get(
            dominance(comparison, cap, c, p), "trade-off" if sure else "no sure difference"
        )
        kinds.append(kind)
        parts.append(f"{cap:g} Ah {p} vs {c.split(' ', 1)[1]}: {kind}")
    won, lost = kinds.count("win"), kinds.count("loss")
    return Measured(
        graded(won == len(kinds), won > 0 and not lost),
        f"on the buoy, R6 or R7 against R2 (constant rho = beta): {won} of {len(kinds)} comparisons won, {lost} lost, "
        f"{kinds.count('trade-off')} trade-offs; " + "; ".join(parts),
    )
