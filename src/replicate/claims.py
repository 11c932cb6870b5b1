"""The paper's claims, each with a check over our results and the status we expect.

A claim's check reads the tables an experiment writes (``data/results/<experiment>/*.csv``,
or the same tables in memory) and returns the status it measures with the numbers behind it.
``tests/test_claims.py`` asserts that every measured status equals the recorded one, so a change
that flips a claim fails until the record (and the report) is updated with its explanation.
``python -m replicate.report`` writes the claims table of the report from the results.

Every check states its rule in its docstring before any number is read; the thresholds are
named constants of :mod:`replicate.paper`, each with its reason. A status is one of
:data:`STATUSES`: replicated, partly, not replicated, inconclusive (a CI straddles the rule's
threshold: the claim's ``why`` says which argument carries the verdict), untestable, or not
tested here; each claim's ``robustness`` says how far its verdict can be leaned on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from replicate import paper
from replicate.analysis.body import adaptation, flat_margin, policy_consumption
from replicate.analysis.trade_off import dominance
from replicate.censored import single_run_odds
from replicate.models.body_node import BodyNode
from replicate.stats import mean_ci

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd

REPLICATED, PARTLY, NOT_REPLICATED = "replicated", "partly", "not replicated"
#: A CI that straddles the rule's threshold: the data alone do not decide; the claim's ``why``
#: says which argument (if any) carries the verdict.
INCONCLUSIVE = "inconclusive"
#: A claim no experiment of this model can test (its ``why`` says why).
UNTESTABLE = "untestable"
#: A claim that could be tested but is not by this package (its ``why`` says where it could be).
NOT_TESTED = "not tested here"
STATUSES = (REPLICATED, PARTLY, NOT_REPLICATED, INCONCLUSIVE, UNTESTABLE, NOT_TESTED)

#: The smallest change of behaviour the body node's actions can express (0.019), for the
#: paper's action currents (the claims are about the paper's node).
BODY_MARGIN = flat_margin(BodyNode())

#: Normalised consumption of the reference policies on the paper's node: a uniformly random
#: policy (0.555), always action 1 (1.0), always action 5 (0.307).
BODY_BASELINES = policy_consumption(BodyNode())


@dataclass(frozen=True)
class Measured:
    status: str
    evidence: str


@dataclass(frozen=True)
class Claim:
    """One claim of the paper.

    Attributes:
        id: ``<experiment>.<name>``.
        experiments: the experiments whose results the check reads.
        statement: the paper's claim, in our words, with where it is made.
        check: function of ``{experiment: {table: DataFrame}}`` returning a Measured.
        expected: the status we record.
        why: the explanation of the recorded status.
        robustness: how far the verdict can be leaned on: ``robust`` (it holds under the
            sensitivity runs, or is far from its threshold), ``fragile: <why>`` (it flips under
            a plausible change or sits at its threshold) or ``definitional: <why>`` (the rule
            nearly decides the answer by construction); ``not assessed`` where no variation
            was run.
    """

    id: str
    experiments: tuple[str, ...]
    statement: str
    check: Callable[[dict], Measured]
    expected: str
    why: str
    robustness: str = "not assessed"


def _ci(est, digits=3) -> str:
    return f"{est.mean:.{digits}f} [{est.low:.{digits}f}, {est.high:.{digits}f}]"


def _odds(pattern) -> str:
    """ "k of n single runs (fraction [Clopper-Pearson 95 % CI])"."""
    pattern = np.asarray(pattern, dtype=bool)
    if pattern.size == 0:
        return "no runs"
    odds = single_run_odds(pattern)
    return f"{int(pattern.sum())} of {pattern.size} single runs ({odds.value:.0%} [{odds.low:.0%}, {odds.high:.0%}])"


def _beyond(est, threshold) -> str:
    """Where a CI lies against a threshold: ``above`` (low > threshold), ``below`` (high <
    threshold) or ``straddles``."""
    return "above" if est.low > threshold else ("below" if est.high < threshold else "straddles")


# --- body node ------------------------------------------------------------------------------------
def _by_activity(results, reward):
    table = results["fig3"]["consumption"]
    return table[table["reward"] == reward].pivot(index="run", columns="activity", values="consumption_norm")


def _diff(results, reward, hi, lo):
    act = _by_activity(results, reward)
    return mean_ci(act[hi] - act[lo])


def _n(results) -> int:
    return int(results["fig3"]["consumption"]["run"].nunique())


def check_r3_flat(results):
    """Rule: flat (replicated) if every paired activity difference's CI lies within +/- the
    margin; not replicated if one lies surely beyond it; inconclusive otherwise."""
    _, diffs = adaptation(_by_activity(results, "R3"), BODY_MARGIN)
    inside = all(-BODY_MARGIN < d.low and d.high < BODY_MARGIN for d in diffs.values())
    beyond = any(d.low > BODY_MARGIN or d.high < -BODY_MARGIN for d in diffs.values())
    status = REPLICATED if inside else (NOT_REPLICATED if beyond else INCONCLUSIVE)
    text = "; ".join(f"{k} {_ci(v)}" for k, v in diffs.items())
    return Measured(status, f"R3, {_n(results)} seeds: {text} (margin {BODY_MARGIN:.3f})")


def check_r3_battery(results):
    """Rule: replicated if the mean final charge's CI is above 75 %, partly if only the mean
    is, not replicated otherwise."""
    table = results["fig3"]["consumption"]
    soc = table[(table["reward"] == "R3") & (table["activity"] == "relax")]["final_soc"]
    est = mean_ci(soc)
    above = paper.R3_FINAL_SOC
    status = REPLICATED if est.low > above else (PARTLY if est.mean > above else NOT_REPLICATED)
    return Measured(
        status, f"final state of charge {_ci(est)}; {np.mean(soc > above):.0%} of runs end above {above * 100:g} %"
    )


def check_all_alive(results):
    """Rule: replicated if every run of every reward is alive all week."""
    table = results["fig3"]["consumption"]
    alive = table.groupby("reward")["alive"].mean()
    status = REPLICATED if alive.min() == 1.0 else NOT_REPLICATED
    lowest = table.groupby("reward")["min_soc"].min()
    return Measured(
        status,
        "runs alive all week: "
        + ", ".join(f"{r} {a:.0%}" for r, a in alive.items())
        + "; lowest charge "
        + ", ".join(f"{r} {v:.2f}" for r, v in lowest.items()),
    )


def _adaptation_status(diffs) -> str:
    """Replicated if the relax-run rise's CI is above the margin and no step surely falls by
    more than the margin (:func:`replicate.analysis.body.adaptation`); inconclusive if the rise's
    CI straddles the margin (and no step surely falls); not replicated otherwise."""
    rise = diffs["run-relax"]
    falls = diffs["walk-relax"].high < -BODY_MARGIN or diffs["run-walk"].high < -BODY_MARGIN
    where = _beyond(rise, BODY_MARGIN)
    if falls or where == "below":
        return NOT_REPLICATED
    return REPLICATED if where == "above" else INCONCLUSIVE


def _adapt_check(reward):
    def check(results):
        """Rule: :func:`_adaptation_status` of the paired activity differences."""
        _, diffs = adaptation(_by_activity(results, reward), BODY_MARGIN)
        text = ", ".join(f"{k} {_ci(v)}" for k, v in diffs.items()) + f" (margin {BODY_MARGIN:.3f})"
        return Measured(_adaptation_status(diffs), f"{reward}: {text}")

    return check


def _oracle_consumption(results, reward) -> dict:
    """Normalised consumption of the oracle's action per activity (NaN where not computed)."""
    table = results["fig3"]["consumption"]
    action = table[table["reward"] == reward].groupby("activity")["oracle_action"].first()
    currents = np.asarray(BodyNode().action_current_ma)
    return {
        a: (np.nan if not np.isfinite(v) else float(currents[int(v) - 1] / currents.max())) for a, v in action.items()
    }


def check_r5_adapts(results):
    """Rule, stated before the numbers: R5 adapts (replicated) if (1) the relax-run rise's CI
    is above the margin with no step surely falling (:func:`_adaptation_status`) and (2) in
    every activity the learnt consumption is surely more than the margin away from a uniformly
    random policy's (0.555), on the oracle's side (the consumption of the oracle's action; where
    the oracle was not computed, on either side). Partly if (1) holds but not (2): the agent
    moves with the activity, but in some activity it has learnt no more than a random policy;
    otherwise :func:`_adaptation_status` (not replicated or inconclusive)."""
    by_act = _by_activity(results, "R5")
    _, diffs = adaptation(by_act, BODY_MARGIN)
    status = _adaptation_status(diffs)
    random = BODY_BASELINES["random"]
    oracle = _oracle_consumption(results, "R5")
    parts, away = [], []
    for activity in ("relax", "walk", "run"):
        values = by_act[activity]
        side = np.sign(oracle.get(activity, np.nan) - random)
        if not np.isfinite(side) or side == 0:
            side = np.sign(values.mean() - random) or 1.0
        est = mean_ci(side * (values - random))
        away.append(est.low > BODY_MARGIN)
        o = oracle.get(activity, np.nan)
        parts.append(
            f"{activity} {values.mean():.3f} (oracle {'not computed' if np.isnan(o) else f'{o:.3f}'}; "
            f"beyond random towards it {_ci(est)})"
        )
    if status == REPLICATED and not all(away):
        status = PARTLY
    gap = oracle.get("run", np.nan) - oracle.get("relax", np.nan)
    gap_text = "" if np.isnan(gap) else f"; the oracle's run-relax {gap:+.3f}"
    text = (
        ", ".join(f"{k} {_ci(v)}" for k, v in diffs.items()) + f" (margin {BODY_MARGIN:.3f}{gap_text}); "
        f"against a random policy's {random:.3f}: " + "; ".join(parts)
    )
    return Measured(status, f"R5: {text}")


def check_r2_below_r1(results):
    """Rule: replicated if, in walk and run, R2 - R1's CI is below minus the margin; not
    replicated if in either it is surely above; inconclusive otherwise. Beside it, the
    fraction of single runs (same seed, both rewards) in which R2 < R1 in both activities,
    the pattern one run of the paper shows."""
    parts, where, single = [], [], []
    r1, r2 = _by_activity(results, "R1"), _by_activity(results, "R2")
    for activity in ("walk", "run"):
        d = mean_ci(r2[activity] - r1[activity])
        parts.append(f"{activity}: R2-R1 {_ci(d)}")
        where.append(_beyond(d, -BODY_MARGIN))
        single.append((r2[activity] < r1[activity]).to_numpy())
    status = REPLICATED if all(w == "below" for w in where) else NOT_REPLICATED if "above" in where else INCONCLUSIVE
    return Measured(status, "; ".join(parts) + f"; R2 < R1 in walk and run in {_odds(single[0] & single[1])}")


def check_r4_pattern(results):
    """Rule: replicated if the walk-relax dip's CI is below minus the margin and the run-walk
    rise's above the margin; not replicated if either is surely within or against it;
    inconclusive otherwise. Beside it, the fraction of single runs showing high-low-high
    (walk < relax and run > walk)."""
    dip, rise = _diff(results, "R4", "walk", "relax"), _diff(results, "R4", "run", "walk")
    w_dip, w_rise = _beyond(dip, -BODY_MARGIN), _beyond(rise, BODY_MARGIN)
    status = (
        REPLICATED
        if (w_dip, w_rise) == ("below", "above")
        else NOT_REPLICATED
        if w_dip == "above" or w_rise == "below"
        else INCONCLUSIVE
    )
    act = _by_activity(results, "R4")
    single = ((act["walk"] < act["relax"]) & (act["run"] > act["walk"])).to_numpy()
    return Measured(
        status,
        f"R4 walk-relax {_ci(dip)}, run-walk {_ci(rise)} (a pattern needs both beyond "
        f"{BODY_MARGIN:.3f}); high-low-high in {_odds(single)}",
    )


def _table5_column(column, rewards=("R1", "R2", "R3", "R4", "R5")):
    def check(results):
        """Rule: replicated if every reward's measured rating equals the paper's, partly if
        some do, not replicated if none does (the ratings' rules: :func:`replicate.analysis.body.rate_rewards`)."""
        table = results["table5"]["table5"].set_index("reward").loc[list(rewards)]
        agree = table[column] == table[f"paper_{column}"]
        status = REPLICATED if agree.all() else (PARTLY if agree.any() else NOT_REPLICATED)
        return Measured(
            status, ", ".join(f"{r} {row[column]} (paper {row[f'paper_{column}']})" for r, row in table.iterrows())
        )

    return check


# --- buoy -------------------------------------------------------------------------------------------
BUOY_FIGURES = ("fig4", "fig5", "fig6", "fig7", "fig8")


def check_frequency_rises(results):
    """Rule, stated before the numbers: a figure's agent follows the battery if the CI of its
    mean Spearman rho(B, executed Fs) is at or above :data:`replicate.paper.TRACKING_RHO` (0.2)
    and its learnt Fs in the top bin exceeds its mean below 50 %; it shows an association if
    that CI is above a uniformly random policy's rho (0: its Fs does not depend on B).
    Replicated if every figure follows, partly if every figure shows an association, not
    replicated otherwise. The optimal policy's rho (value iteration's Fs in the bins each run
    visited; 0 for R7, whose optimum is one action in every bin) is given beside it: a learnt
    rho above the optimum's is not what the reward prescribes."""
    parts, follows, associated = [], [], []
    for name in BUOY_FIGURES:
        per_seed = results[name]["per_seed"]
        est = mean_ci(per_seed["fs_battery_spearman"])
        freq = results[name]["frequency_by_battery"]
        by_bin = freq.groupby("bin")["final_greedy_fs"].mean()
        lower_half = freq.groupby("bin")["soc_high"].first() <= 0.5
        top_higher = by_bin.iloc[-1] > by_bin[lower_half].mean()
        follows.append(est.low >= paper.TRACKING_RHO and top_higher)
        associated.append(est.low > 0)
        optimum = (
            f"{per_seed['optimal_fs_battery_spearman'].mean():.2f}"
            if "optimal_fs_battery_spearman" in per_seed
            else "n/a"
        )
        parts.append(f"{name} {_ci(est, 2)} (optimum's {optimum})")
    status = REPLICATED if all(follows) else (PARTLY if all(associated) else NOT_REPLICATED)
    return Measured(
        status, f"Spearman rho(B, Fs), threshold {paper.TRACKING_RHO:g}, random policy 0: " + "; ".join(parts)
    )


def check_r6_rarely_critical(results):
    """Rule: replicated if the time below 25 % with 5.2 Ah is surely under 5 %
    (:data:`replicate.paper.RARELY_FRACTION`) and less than with 3.2 Ah."""
    big, small = results["fig4"]["per_seed"], results["fig5"]["per_seed"]
    est = mean_ci(big["fraction_below_25"])
    ok = est.high < paper.RARELY_FRACTION and big["fraction_below_25"].mean() < small["fraction_below_25"].mean()
    return Measured(
        REPLICATED if ok else NOT_REPLICATED,
        f"time below 25 %: 5.2 Ah {_ci(est)}, 3.2 Ah {small['fraction_below_25'].mean():.3f}; "
        f"runs ever below 25 %: 5.2 Ah {big['reached_critical_band'].mean():.0%}, "
        f"3.2 Ah {small['reached_critical_band'].mean():.0%}",
    )


def check_r7_under_three_days(results):
    """Rule: replicated if the mean learning time's CI is below 3 days in Figures 6 and 7."""
    parts, ok = [], []
    for name in ("fig6", "fig7"):
        est = mean_ci(results[name]["per_seed"]["learning_time_days"])
        ok.append(est.high < paper.LEARNING_DAYS["R7"])
        parts.append(f"{name} R7 learning time {_ci(est, 1)} days")
    return Measured(REPLICATED if all(ok) else NOT_REPLICATED, "; ".join(parts))


def check_r6_over_two_weeks(results):
    """Rule: replicated if the mean learning time's CI is above 14 days in Figures 4 and 5."""
    parts, ok = [], []
    for name in ("fig4", "fig5"):
        est = mean_ci(results[name]["per_seed"]["learning_time_days"])
        ok.append(est.low > paper.LEARNING_DAYS["R6"])
        parts.append(f"{name} R6 learning time {_ci(est, 1)} days")
    return Measured(REPLICATED if all(ok) else NOT_REPLICATED, "; ".join(parts))


def check_reduction(results):
    """Judged over every definition of the learning time (replicate.learning.DEFINITIONS),
    giving the claim every fair reading: replicated if under at least one definition the
    reduction's CI reaches the paper's 81 % on both batteries; partly if under some definition
    R7 is surely faster (CI above 0) on both batteries, but short of 81 %; not replicated
    otherwise. Without the definitions table (older results) the regret definition alone. The
    reduction of the censored medians, with its paired bootstrap CI (learning_time's
    median_reduction table), is given beside the verdict; it does not enter the rule."""
    claimed = paper.REDUCTION
    implied = 1 - paper.LEARNING_DAYS["R7"] / paper.LEARNING_DAYS["R6"]
    lt = results["learning_time"]
    if "definition_reductions" in lt:
        red = lt["definition_reductions"].rename(columns={"reduction": "value"})
    else:
        red = lt["summary"][lt["summary"]["reward"] == "reduction R7 vs R6"].assign(
            definition="regret", value=lambda d: d["learning_time_days"]
        )
    by_def = {name: g for name, g in red.groupby("definition", sort=False)}
    holds = [
        name
        for name, g in by_def.items()
        if ((g["ci_low"] <= claimed) & (g["ci_high"] >= claimed) | (g["ci_low"] > claimed)).all()
    ]
    faster = [name for name, g in by_def.items() if (g["ci_low"] > 0).all()]
    status = REPLICATED if holds else (PARTLY if faster else NOT_REPLICATED)
    best = red.loc[red["value"].idxmax()]
    regret = by_def.get("regret", red.iloc[:0])
    text = "regret definition: " + "; ".join(
        f"{r.capacity_ah:g} Ah {r.value:+.0%} [{r.ci_low:+.0%}, {r.ci_high:+.0%}]" for r in regret.itertuples()
    )
    text += (
        f"; reaching 81 % under {len(holds)} of {len(by_def)} definitions, R7 surely faster on both batteries "
        f"under {len(faster)} ({', '.join(faster) or 'none'}); R7's largest advantage {best['value']:+.0%} "
        f"[{best['ci_low']:+.0%}, {best['ci_high']:+.0%}] ({best['definition']}, {best['capacity_ah']:g} Ah)"
        f" (paper: a reduction of {claimed:.0%}; its own 3 and 14 days imply {implied:.0%})"
    )
    if "median_reduction" in lt:  # reported beside the rule, which reads the definitions above
        text += "; reduction of the censored medians (Kaplan-Meier, paired bootstrap): " + "; ".join(
            f"{r.capacity_ah:g} Ah {r.text} (R6 {r.r6_median_days:.1f}, R7 {r.r7_median_days:.1f} days)"
            for r in lt["median_reduction"].itertuples()
        )
    return Measured(status, text)


def check_24_days(results):
    """Rule: replicated if at least 95 % of the 24-day runs have learnt by the end, partly if
    more than half have, not replicated otherwise."""
    f7, f8 = results["fig7"]["per_seed"], results["fig8"]["per_seed"]
    l7, l8 = f7["learned"].mean(), f8["learned"].mean()
    r7, r8 = mean_ci(f7["final_regret"]), mean_ci(f8["final_regret"])
    status = REPLICATED if l8 >= paper.MOST_RUNS_STRICT else (PARTLY if l8 >= paper.MOST_RUNS else NOT_REPLICATED)
    return Measured(
        status,
        f"runs learnt by the end: 21 days {l7:.0%}, 24 days {l8:.0%}; final regret 21 d {_ci(r7)}, 24 d {_ci(r8)}",
    )


def check_buoy_survives(results):
    """Rule: replicated if in every buoy figure at least 95 % of runs never empty the battery,
    partly if in some figure they do, not replicated otherwise."""
    alive = {name: results[name]["per_seed"]["alive"].mean() for name in BUOY_FIGURES}
    most = paper.MOST_RUNS_STRICT
    status = REPLICATED if min(alive.values()) >= most else (PARTLY if max(alive.values()) >= most else NOT_REPLICATED)
    return Measured(status, "runs never empty: " + ", ".join(f"{k} {v:.0%}" for k, v in alive.items()))


def _fraction_status(pattern) -> str:
    """Rule of the single-run claims: replicated if at least half the runs show the pattern
    (:data:`replicate.paper.MOST_RUNS`), partly if the Clopper-Pearson CI of the fraction is
    above 0 (some runs surely do), not replicated otherwise."""
    pattern = np.asarray(pattern, dtype=bool)
    if pattern.size == 0:
        return NOT_REPLICATED
    odds = single_run_odds(pattern)
    return REPLICATED if odds.value >= paper.MOST_RUNS else (PARTLY if odds.low > 0 else NOT_REPLICATED)


def fig4_pattern(daily_rho: pd.DataFrame) -> pd.Series:
    """Whether each run shows Figure 4's story on its daily rho_d (:data:`replicate.paper.FIG4_LEARNT_DAYS`
    and the two after it): rho_d > 0 on some day of days 4-7, rho_d <= 0 or undefined on some
    day of days 8-14, rho_d > 0 on every day from day 16 to the end. Indexed by run."""
    import pandas as pd

    rho = daily_rho.pivot(index="run", columns="day", values="rho")
    days = rho.columns.to_numpy()
    positive = (rho > 0).to_numpy()  # NaN (constant B or Fs that day) is no tracking

    def window(lo, hi):
        return (days >= lo) & (days <= hi)

    learnt = positive[:, window(*paper.FIG4_LEARNT_DAYS)].any(axis=1)
    lost = (~positive[:, window(*paper.FIG4_LOST_DAYS)]).any(axis=1)
    late = days >= paper.FIG4_RELEARNT_DAY
    relearnt = positive[:, late].all(axis=1) if late.any() else np.zeros(len(rho), dtype=bool)
    return pd.Series(learnt & lost & relearnt, index=rho.index)


def check_fig4_relearns(results):
    """Rule, stated before the numbers: per run, :func:`fig4_pattern` on the daily rho_d
    (``fig4/daily_rho.csv``); the claim is judged on the fraction of runs showing it by
    :func:`_fraction_status` (replicated at half the runs or more)."""
    pattern = fig4_pattern(results["fig4"]["daily_rho"])
    return Measured(
        _fraction_status(pattern),
        f"learnt (rho_d > 0 on some day {paper.FIG4_LEARNT_DAYS[0]}-{paper.FIG4_LEARNT_DAYS[1]}), lost "
        f"(rho_d <= 0 on some day {paper.FIG4_LOST_DAYS[0]}-{paper.FIG4_LOST_DAYS[1]}) and relearnt "
        f"(rho_d > 0 every day from {paper.FIG4_RELEARNT_DAY}) in {_odds(pattern)}",
    )


def _paired(results, a: str, b: str, column: str):
    """mean_ci of results[a] - results[b] in ``column`` of per_seed, paired by run (same seed,
    same weather), over the runs where both are defined; and that count."""
    x = results[a]["per_seed"].set_index("run")[column]
    y = results[b]["per_seed"].set_index("run")[column]
    d = (x - y).dropna()
    return mean_ci(d), len(d)


def _sign_status(est, positive_claim: bool) -> str:
    """Rule of the paired-difference claims: replicated if the CI lies on the claimed side of 0,
    not replicated if it lies surely on the other, inconclusive if it straddles 0."""
    where = _beyond(est, 0.0)
    if where == "straddles":
        return INCONCLUSIVE
    return REPLICATED if (where == "above") == positive_claim else NOT_REPLICATED


def check_small_battery_lowers_fs(results):
    """Rule, stated before the numbers: per run, the mean executed Fs while B < 50 %
    (``mean_fs_below_50``) with 3.2 Ah (Figure 5) minus with 5.2 Ah (Figure 4), paired by seed
    (same weather); :func:`_sign_status` with the claim that it is negative."""
    est, n = _paired(results, "fig5", "fig4", "mean_fs_below_50")
    f4, f5 = results["fig4"]["per_seed"], results["fig5"]["per_seed"]
    return Measured(
        _sign_status(est, positive_claim=False),
        f"mean Fs while B < 50 %: 5.2 Ah {f4['mean_fs_below_50'].mean():.3f}, 3.2 Ah "
        f"{f5['mean_fs_below_50'].mean():.3f}; paired 3.2 - 5.2 Ah {_ci(est)} over the {n} runs below 50 % "
        "with both",
    )


def check_r7_better_when_high(results):
    """Rule, stated before the numbers: per run, the mean executed Fs while B >= 75 %
    (``mean_fs_above_75``) with R7 (Figure 6) minus with R6 (Figure 4), 5.2 Ah, paired by seed
    (same weather); :func:`_sign_status` with the claim that it is positive."""
    est, n = _paired(results, "fig6", "fig4", "mean_fs_above_75")
    return Measured(
        _sign_status(est, positive_claim=True), f"mean Fs while B >= 75 %: R7 - R6 {_ci(est)} over {n} paired runs"
    )


def top_bin_highest(freq: pd.DataFrame) -> pd.Series:
    """Whether each run's final greedy Fs in the top battery bin is the highest (ties count)
    over the bins it visited; runs that never reached the top bin are left out. Indexed by run."""
    import pandas as pd

    top = freq["bin"].max()
    out = {}
    for run, g in freq.groupby("run"):
        g = g.set_index("bin")["final_greedy_fs"]
        if top in g.index:
            out[run] = bool(g[top] >= g.max() - 1e-9)
    return pd.Series(out, dtype=bool)


def check_fs_highest_at_full(results):
    """Rule, stated before the numbers: per run of Figure 6 (R7, 5.2 Ah), :func:`top_bin_highest`;
    the fraction of runs judged by :func:`_fraction_status`."""
    pattern = top_bin_highest(results["fig6"]["frequency_by_battery"])
    return Measured(_fraction_status(pattern), f"learnt Fs highest in the top bin in {_odds(pattern)}")


def policy_agreement(a: pd.DataFrame, b: pd.DataFrame) -> pd.Series:
    """Per run, the share of the bins visited in both runs where the final greedy Fs agree
    (``frequency_by_battery`` tables of two experiments over the same seeds). Indexed by run."""
    m = a.merge(b, on=["run", "bin"], suffixes=("_a", "_b"))
    same = (m["final_greedy_fs_a"] - m["final_greedy_fs_b"]).abs() < 1e-9
    return same.groupby(m["run"]).mean()


def check_same_policy(results):
    """Rule, stated before the numbers: per seed, :func:`policy_agreement` of the 21-day
    (Figure 7) and the 24-day run (Figure 8); replicated if the mean's CI is at or above
    :data:`replicate.paper.POLICY_AGREEMENT` (0.9), not replicated if below, inconclusive if it
    straddles it. The agreement of each with value iteration's policy is given beside it."""
    f7, f8 = results["fig7"]["frequency_by_battery"], results["fig8"]["frequency_by_battery"]
    agree = policy_agreement(f7, f8)
    est = mean_ci(agree)
    where = _beyond(est, paper.POLICY_AGREEMENT - 1e-12)
    status = REPLICATED if where == "above" else (NOT_REPLICATED if where == "below" else INCONCLUSIVE)
    optimal = [
        ((f["final_greedy_fs"] - f["optimal_fs"]).abs() < 1e-9).groupby(f["run"]).mean().mean() for f in (f7, f8)
    ]
    return Measured(
        status,
        f"final greedy Fs agree on {_ci(est)} of the bins both runs visited (threshold "
        f"{paper.POLICY_AGREEMENT:.0%}); agreement with the optimum: 21 d {optimal[0]:.0%}, "
        f"24 d {optimal[1]:.0%}",
    )


def check_q_values_converge(results):
    """Rule, stated before the numbers: ``q_error`` per run (mean |Q_T - Q*| over the visited
    (bin, action) pairs over Q*'s range, :func:`replicate.experiments.buoy.q_error`): replicated
    if the 24-day mean's CI is below :data:`replicate.paper.Q_TOLERANCE` (0.1); partly if not,
    but the error at 24 days is surely smaller than at 21 days (paired by seed: converging, not
    converged); not replicated otherwise."""
    f7, f8 = results["fig7"]["per_seed"], results["fig8"]["per_seed"]
    e7, e8 = mean_ci(f7["q_error"]), mean_ci(f8["q_error"])
    d, _ = _paired(results, "fig8", "fig7", "q_error")
    status = REPLICATED if e8.high < paper.Q_TOLERANCE else (PARTLY if d.high < 0 else NOT_REPLICATED)
    return Measured(
        status,
        f"|Q_T - Q*| / range of Q*: 21 d {_ci(e7)}, 24 d {_ci(e8)}, paired 24 - 21 d {_ci(d)} "
        f"(tolerance {paper.Q_TOLERANCE:g})",
    )


def _sweep(results):
    """(comparison table, arms table) of the rho_sweep experiment."""
    sweep = results["rho_sweep"]
    return sweep["comparison"], sweep["arms"]


def _surely_no_more_below_25(comparison, cap, arm) -> bool:
    """The stricter reading of 'no worse on energy': the CI of arm - R6's time below 25 % is at or
    under 0 (not merely not above 0)."""
    row = comparison[
        (comparison["capacity_ah"] == cap)
        & (comparison["reward"] == arm)
        & (comparison["metric"] == "fraction_below_25")
    ].iloc[0]
    return row["minus_R6_ci_high"] <= 0


def check_rho_best(results):
    """Rule, stated before the numbers: the paper names no measure, so its own trade-off is read
    as the measure: performance (mean executed Fs) against energy (time below 25 % of charge).
    Another rho of the sweep (rho_sweep: RHOS) beats the paper's if it dominates it
    (:func:`replicate.analysis.trade_off.dominance`: paired 95 % CI surely better on one of
    the two measures and surely worse on neither). "The paper's rho is best" is read in the weak
    sense, not dominated (no rho of the grid is surely better), since the paper gives no weights
    to rank the measures. Replicated if on both batteries no other rho dominates the paper's,
    partly if on one battery only, not replicated if on both. The evidence gives the stricter
    reading of "no worse on energy" beside it (the CI of the difference in time below 25 % at or
    under 0, not merely not above 0), which rho the paper's dominates (the strong sense of
    "best") and R7 (rho = B) as a reference."""
    comparison, arms = _sweep(results)
    others = list(arms.loc[arms["family"] == "other rho", "reward"])
    dominated_on, parts = [], []
    for cap in sorted(comparison["capacity_ah"].unique(), reverse=True):
        beats = [a for a in others if dominance(comparison, cap, a, "R6") == "a"]
        strict = [a for a in beats if _surely_no_more_below_25(comparison, cap, a)]
        beaten = [a for a in others if dominance(comparison, cap, a, "R6") == "b"]
        r7 = {"a": "R7 dominates it", "b": "it dominates R7", "neither": "neither it nor R7 dominates"}[
            dominance(comparison, cap, "R7", "R6")
        ]
        dominated_on.append(bool(beats))
        parts.append(
            f"{cap:g} Ah: dominated by {', '.join(beats) or 'no other rho'} "
            f"(under the stricter energy reading by {', '.join(strict) or 'none'}); it dominates "
            f"{len(beaten)} of {len(others)} ({', '.join(beaten) or 'none'}); {r7}"
        )
    n = sum(dominated_on)
    status = NOT_REPLICATED if n == len(dominated_on) else (PARTLY if n else REPLICATED)
    n_seeds = int(comparison["n_seeds"].iloc[0])
    return Measured(
        status, f"rho = {paper.RHO} against {len(others)} other rho, {n_seeds} paired runs; " + "; ".join(parts)
    )


def check_cross_case_conclusion(results):
    """Rule, stated before the numbers: the claim compares two case studies, and no measure is
    common to both; its fairest reading on one node is R2's idea (one balance beta between
    performance and battery) on the buoy, where R2 = beta Fs + (1 - beta) B is R6 with a
    constant rho = beta (rho_sweep: BETAS 0.3, 0.5, 0.7; R1 does not transfer, its battery
    difference needs a scale the paper gives for the body node only). Per battery, constant
    arm C and P in {R6, R7}, P does better than C if P dominates C on the trade-off (mean Fs
    against time below 25 %, :func:`replicate.analysis.trade_off.dominance`). Replicated if
    P dominates C in every comparison, not replicated if in none, partly otherwise."""
    comparison, arms = _sweep(results)
    constants = list(arms.loc[arms["family"] == "constant rho (R2)", "reward"])
    wins, losses, parts = [], [], []
    for cap in sorted(comparison["capacity_ah"].unique(), reverse=True):
        for p in ("R6", "R7"):
            verdicts = {c: dominance(comparison, cap, c, p) for c in constants}
            won = [c for c, v in verdicts.items() if v == "b"]
            lost = [c for c, v in verdicts.items() if v == "a"]
            wins += [len(won)]
            losses += [len(lost)]
            parts.append(
                f"{cap:g} Ah {p} dominates {', '.join(c.split(' ', 1)[1] for c in won) or 'none'}"
                + (f", dominated by {', '.join(c.split(' ', 1)[1] for c in lost)}" if lost else "")
            )
    total = len(constants) * len(wins)
    status = REPLICATED if sum(wins) == total else (NOT_REPLICATED if sum(wins) == 0 else PARTLY)
    return Measured(
        status,
        f"on the buoy, R6 or R7 against R2 (constant rho = beta): {sum(wins)} of {total} comparisons won, "
        f"{sum(losses)} lost; " + "; ".join(parts),
    )


CLAIMS: tuple[Claim, ...] = (
    Claim(
        "fig3.r3_flat",
        ("fig3",),
        "R3 makes no difference between the activities (Section on the body node, Fig. 3).",
        check_r3_flat,
        REPLICATED,
        "R3 rewards the battery change alone; the least-consuming action wins in every activity.",
        "robust",
    ),
    Claim(
        "fig3.r3_battery_above_75",
        ("fig3",),
        "With R3 the battery still holds more than 75 % after the week.",
        check_r3_battery,
        REPLICATED,
        "Action 5 most of the time plus 10 % exploration: about 76 % left on average.",
        "fragile: the mean (0.762) is 0.012 above the threshold; with epsilon_min = 0.2 (more exploration) or a "
        "4.2 V battery it ends below 75 %",
    ),
    Claim(
        "fig3.all_survive_a_week",
        ("fig3",),
        "Every reward keeps the node alive for the week.",
        check_all_alive,
        REPLICATED,
        "Even action 1 throughout leaves about 7 % of the 100 mAh after a week.",
        "robust",
    ),
    Claim(
        "fig3.r1_adapts",
        ("fig3",),
        "R1 raises consumption when more energy is harvested.",
        _adapt_check("R1"),
        NOT_REPLICATED,
        "R1 is a sum of a term in the action and a term in the harvest: the harvest cannot change which action "
        "is best, so its optimum (action 3) is the same in every activity.",
        "robust",
    ),
    Claim(
        "fig3.r2_adapts",
        ("fig3",),
        "R2 raises consumption when more energy is harvested, like R1.",
        _adapt_check("R2"),
        INCONCLUSIVE,
        "The data alone do not decide: the relax-run rise's CI straddles the margin (the smallest step of "
        "behaviour). The separability argument does: R2, like R1, is a term in the action plus a term in the "
        "harvest, so its optimum (actions 1-2) is the same in every activity and it cannot adapt; the small rise "
        "is a residue of learning as the battery drifts. Read with that argument, not replicated.",
        "robust",
    ),
    Claim(
        "fig3.r2_below_r1",
        ("fig3",),
        "R2 consumes less than R1 when walking and running.",
        check_r2_below_r1,
        NOT_REPLICATED,
        "Reversed: R1's battery-difference term (scaled by the largest step drain) is of order 1 and pulls it to "
        "action 3, while R2's term is nearly constant across actions.",
        "fragile: with B_r read as a fraction of the capacity (delta_b_reading = capacity_fraction) R2 is below R1",
    ),
    Claim(
        "fig3.r4_high_low_high",
        ("fig3",),
        "R4 consumes more when relaxing, less when walking, more when running.",
        check_r4_pattern,
        NOT_REPLICATED,
        "R4 = perf x B is dominated by perf: actions 1-2 in every activity; any dip is below the smallest step.",
        "robust",
    ),
    Claim(
        "fig3.r5_adapts",
        ("fig3",),
        "R5 adapts consumption to the activity (it meets the objectives).",
        check_r5_adapts,
        PARTLY,
        "R5 couples the action to Fm, and its oracle adapts strongly (action 5 relaxing, action 2 otherwise: a "
        "relax-run gap of 0.47). The learnt agent moves the right way, by about twice the margin, but walking "
        "and running it consumes what a uniformly random policy does: in a week it has not learnt those states.",
        "fragile: the relax-run rise vanishes under 4 of 18 one-at-a-time changes (r5_reading = "
        "battery_difference, epsilon_min = 0.02, zeta = 0.5, gamma = 0.95)",
    ),
    Claim(
        "table5.configurable",
        ("table5",),
        "Table 5: R1 and R2 are configurable through beta; R3-R5 are not.",
        _table5_column("configurable"),
        REPLICATED,
        "Moving beta from 0.1 to 0.9 changes R1's and R2's consumption.",
        "definitional: R3-R5 have no balancing parameter, so their '--' holds by construction; only R1's and "
        "R2's '***' is measured",
    ),
    Claim(
        "table5.energy_consumption",
        ("table5",),
        "Table 5: R3 consumes least, R4 most, R1, R2, R5 in between.",
        _table5_column("energy_consumption"),
        REPLICATED,
        "Ranking of measured weekly consumption.",
        "definitional: the least and the most consuming reward get '***' and '*' by the rule's construction; "
        "the middle ratings flip with beta, the B_r reading or gamma (5 of 18 changes)",
    ),
    Claim(
        "table5.compliance",
        ("table5",),
        "Table 5: R1, R2 and R5 comply with the objective; R3 and R4 do not.",
        _table5_column("compliance"),
        PARTLY,
        "R5, R3 and R4 agree; R1 and R2 do not adapt (see fig3.r1_adapts).",
        "robust",
    ),
    Claim(
        "buoy.frequency_follows_battery",
        BUOY_FIGURES,
        "With R6 and R7 the agent adjusts the measurement frequency to the battery level (Figs. 4-8).",
        check_frequency_rises,
        PARTLY,
        "Executed Fs and battery level are associated (rho above a random policy's 0) but under the 0.2 stated "
        "in advance. For R7 the association is not the reward's mechanism: its optimum measures the most in "
        "every bin (rho 0); the positive rho comes from low bins not yet learnt, where the greedy Fs is still "
        "that of untried ties.",
    ),
    Claim(
        "fig4.r6_rarely_critical",
        ("fig4", "fig5"),
        "With 5.2 Ah and R6 the battery does not fall far enough to explore the critical band (< 25 %).",
        check_r6_rarely_critical,
        REPLICATED,
        "Read as 'rarely': about 1 % of the time below 25 %.",
    ),
    Claim(
        "fig4.learns_loses_relearns",
        ("fig4",),
        "Figure 4 (R6, 5.2 Ah): a tracking behaviour learnt by about day 6 is lost as the battery falls again, "
        "then relearnt around day 16.",
        check_fig4_relearns,
        PARTLY,
        "Some runs tell the paper's story, but fewer than half: the daily rho_d of one run swings with the "
        "weather, so an unbroken run of positive days from day 16 on is uncommon: a run like the paper's is about "
        "one in four.",
    ),
    Claim(
        "fig5.small_battery_lowers_fs",
        ("fig4", "fig5"),
        "Figure 5: with 3.2 Ah, R6 lowers Fs below 50 % charge more than with 5.2 Ah.",
        check_small_battery_lowers_fs,
        INCONCLUSIVE,
        "The mean Fs below 50 % is lower with 3.2 Ah (0.45 against 0.51), but paired by seed over the runs "
        "whose 5.2-Ah battery also fell below 50 % (about half) the CI includes 0. Between 25 % and 50 % R6's "
        "optimum is the most measurements with either battery (rho_3 = 0.3 of Fs outweighs a step's effect on "
        "B); only below 25 % does it measure least, and there the 3.2-Ah runs spend 3 % of their time.",
    ),
    Claim(
        "fig6.r7_better_when_high",
        ("fig4", "fig6"),
        "R7 improves performance (Fs) when the battery is high, compared with R6 (Section 'Continuous reward "
        "function').",
        check_r7_better_when_high,
        NOT_REPLICATED,
        "Above 75 % both optima measure the most (R6's rho_1 = 1 rewards Fs alone, R7's Fs x B is nearly Fs), so "
        "there is no reason for a difference; the measured one, paired by seed, is under 1 % of Fs and against "
        "the claim (R7 slightly lower).",
    ),
    Claim(
        "fig6.fs_highest_at_full",
        ("fig6",),
        "Figure 6: the measurement frequency is maximum when the battery is fully charged.",
        check_fs_highest_at_full,
        REPLICATED,
        "The top bin is the most visited and its optimum is the most measurements: it is learnt first.",
    ),
    Claim(
        "fig6.r7_learns_in_three_days",
        ("fig6", "fig7"),
        "R7 adapts the frequency in less than three days.",
        check_r7_under_three_days,
        NOT_REPLICATED,
        "The greedy policy keeps meeting battery bins it has not learnt as the battery drifts down over the weeks.",
        "fragile: over other start months and mountings (learning_time_sensitivity) R7's mean time is under 3 days "
        "in 10 of 32 season x mounting x battery cases, where the battery stays high (R6's in 19)",
    ),
    Claim(
        "fig4.r6_needs_two_weeks",
        ("fig4", "fig5"),
        "R6 needs more than two weeks to adapt.",
        check_r6_over_two_weeks,
        NOT_REPLICATED,
        "R6 learns about as fast as R7: both optima measure the most above 25 %.",
        "robust: R6's mean time exceeds 14 days in 2 of 32 season x mounting x battery cases only",
    ),
    Claim(
        "learning_time.reduction_81",
        ("learning_time",),
        "R7 reduces the learning time by 81 % compared with R6.",
        check_reduction,
        NOT_REPLICATED,
        "R6 and R7 prescribe the same action wherever the battery usually is: R7 is not faster at any regret "
        "tolerance we tried (0.05-0.3); it is surely slower at 0.1-0.3, and at 0.05 the CI includes 0.",
        "robust: the reduction reaches 81 % in none of 32 season x mounting x battery cases; R7 is surely faster "
        "in 2 of 32, what chance alone gives at the 5 % level (1.6 expected)",
    ),
    Claim(
        "fig4.rho_best",
        ("rho_sweep",),
        "rho = (1, 0.6, 0.3, 0) are 'the best values' for R6 (Section 'Design of a piecewise reward function').",
        check_rho_best,
        REPLICATED,
        "Read in the weak sense (the paper names no measure; its own trade-off, mean Fs against time below 25 %, "
        "has no weights to rank them): no rho of the sweep is surely better on one measure and no worse on the "
        "other, on either battery. It is not the best in the strong sense: it dominates only the evenly spaced "
        "(0.8, 0.6, 0.4, 0.2); the flatter and shifted-up vectors measure 2-8 % more for 3-4 times the time below "
        "25 % (and a third of the 3.2-Ah runs emptying the battery), the steeper (1, 0.4, 0.1, 0) measures 1-3 % "
        "less for less time below 25 % and learns its own optimum faster (median 7-8 days against 11-12). The "
        "paper's rho sits on the trade-off's frontier, not above it.",
        "fragile: the weak reading only (on the frontier among five vectors); in a 20-seed development run the "
        "flatter (1, 0.8, 0.5, 0.2) dominated it with 5.2 Ah, its extra time below 25 % not yet surely above 0",
    ),
    Claim(
        "buoy.suitable_for_both_batteries",
        BUOY_FIGURES,
        "R6 and R7 are both suitable whatever the battery capacity.",
        check_buoy_survives,
        PARTLY,
        "With 5.2 Ah almost no run empties the battery; with 3.2 Ah R7, which never prescribes measuring less "
        "(its optimum is the most measurements in every bin), empties it in some runs, more over 24 days.",
    ),
    Claim(
        "fig8.converges_in_24_days",
        ("fig7", "fig8"),
        "A 24-day run confirms that R7's Q-values converge.",
        check_24_days,
        PARTLY,
        "Most runs end within the regret tolerance, but not all: low bins are reached late.",
    ),
    Claim(
        "fig8.same_policy",
        ("fig7", "fig8"),
        "Figures 7 and 8: the 21- and 24-day runs converge to the same behaviour ('the agent's policy converges "
        "to the same behaviour').",
        check_same_policy,
        NOT_REPLICATED,
        "The greedy policies of the same seed agree on most bins but not on nine in ten: they agree in every run "
        "on the top two bins (B >= 75 %) and rarely on the lowest, the least visited, which are still changing "
        "after three more days.",
    ),
    Claim(
        "fig8.q_values_converge",
        ("fig7", "fig8"),
        "Figure 8 'confirms the convergence of the Q-values' (not only of the policy).",
        check_q_values_converge,
        PARTLY,
        "The greedy policy is near-optimal long before the Q-values are: Q_T is still about a third of Q*'s "
        "range from value iteration's Q* (the learning rate zeta / visits keeps the early, exploratory returns "
        "in the average, and the bin-level model behind Q* is itself an approximation), but slightly closer "
        "after 24 days than after 21.",
    ),
    Claim(
        "conclusion.r6_r7_better_than_r1_r2",
        ("rho_sweep",),
        "Conclusion: the buoy's rewards R6 and R7 do better than the body node's R1 and R2.",
        check_cross_case_conclusion,
        PARTLY,
        "As stated, the claim compares two case studies with no measure in common (different nodes, states, "
        "actions and objectives). Its fairest reading on one node: R2's idea, one balance beta between "
        "performance and battery, is R2 itself on the buoy, R6 with a constant rho = beta. There R6 and R7 "
        "dominate the constant balance at beta = 0.5 on both batteries (surely more Fs) and at beta = 0.7 with "
        "5.2 Ah (surely less time below 25 %), with no sure loss on the other measure, and are never dominated; beta = 0.3 measures far less (mean Fs 0.59 "
        "against 0.71) but spends less time below 25 %, and beta = 0.7 with 3.2 Ah more Fs for more time below "
        "25 %: trade-offs, not losses. The piecewise rewards also learn their optimum faster (R2's constant "
        "balances learn in 47-99 % of runs). R1 does not transfer (its battery difference has no scale on the "
        "buoy).",
        "fragile: 6 of 12 comparisons won; the verdict holds for a balance beta the paper never proposes for the "
        "buoy, and says nothing of the body node",
    ),
)


def load_results(root: Path, experiments=None) -> dict:
    """Read ``root/<experiment>/*.csv`` into ``{experiment: {table: DataFrame}}``, each folder
    as one whole write (:func:`replicate.outputs.read_results`)."""
    import io

    import pandas as pd

    from replicate import outputs

    return {
        name: {Path(f).stem: pd.read_csv(io.BytesIO(data)) for f, data in files.items() if f.endswith(".csv")}
        for name, files in outputs.read_results(root, experiments).items()
    }


def _measure(claim: Claim, results: dict) -> Measured | None:
    if not all(e in results for e in claim.experiments):
        return None
    try:
        return claim.check(results)
    except KeyError:  # results written before the table or column the check reads existed
        return None


def evaluate(results: dict) -> list[tuple[Claim, Measured | None]]:
    """Every claim with its measurement; None (not run) where its experiments are not all in
    ``results``, or their tables lack what its check reads (results older than the check:
    rerun the experiment)."""
    return [(c, _measure(c, results)) for c in CLAIMS]
