"""The body node's claims (Figure 3 and Table 5), each check with its record.

A difference of normalised consumption counts only beyond :data:`BODY_MARGIN`, the smallest
change of behaviour the node's actions can express; the data are ``fig3/consumption.csv``
(one row per reward, activity and run) and ``table5/table5.csv``.
"""

from __future__ import annotations

import numpy as np

from replicate import paper
from replicate.analysis.body import activity_steps, flat_margin, policy_consumption
from replicate.claims.registry import (
    INCONCLUSIVE,
    NOT_REPLICATED,
    PARTLY,
    REPLICATED,
    Measured,
    ci_text,
    claim,
    equivalent,
    graded,
    odds_text,
    sided,
)
from replicate.models.body_node import BodyNode
from replicate.stats import mean_ci

#: The margin of the verdicts, for the paper's action currents (the claims are about the
#: paper's node): :func:`replicate.analysis.body.flat_margin`.
BODY_MARGIN = flat_margin(BodyNode())

#: Normalised consumption of the reference policies on the paper's node (uniformly random,
#: always action 1, always action 5): :func:`replicate.analysis.body.policy_consumption`.
BODY_BASELINES = policy_consumption(BodyNode())


def _by_activity(results, reward):
    """``reward``'s normalised consumption: one row per run, one column per activity."""
    table = results["fig3"]["consumption"]
    return table[table["reward"] == reward].pivot(index="run", columns="activity", values="consumption_norm")


def _steps(results, reward) -> dict:
    """``reward``'s paired activity differences with their CIs (:func:`activity_steps`): those the
    experiment passed with its tables (:func:`replicate.experiments.body.body_results`), else
    bootstrapped from Figure 3's consumption table (an interval met before is recalled,
    :func:`replicate.stats.mean_cis`)."""
    table = results["fig3"]["consumption"]
    steps = results["fig3"].get("activity_steps") or activity_steps(table[table["reward"] == reward])
    return steps[reward]


def _cis(diffs: dict, sep=", ") -> str:
    return sep.join(f"{k} {ci_text(v)}" for k, v in diffs.items())


@claim(
    "fig3.r3_flat",
    statement="R3 makes no difference between the activities (Section on the body node, Fig. 3).",
    expected=REPLICATED,
    why="R3 rewards the battery change alone; the least-consuming action wins in every activity.",
)
def check_r3_flat(results):
    """Rule: flat (replicated) if every paired activity difference's CI lies within +/- the
    margin; not replicated if one lies surely beyond it; inconclusive otherwise."""
    diffs, m, n = _steps(results, "R3"), BODY_MARGIN, results["fig3"]["consumption"]["run"].nunique()
    status = sided([(d, m, "below") for d in diffs.values()] + [(d, -m, "above") for d in diffs.values()])
    return Measured(status, f"R3, {n} seeds: {_cis(diffs, '; ')} (margin {m:.3f})")


@claim(
    "fig3.r3_battery_above_75",
    statement="With R3 the battery still holds more than 75 % after the week.",
    expected=REPLICATED,
    why="Action 5 most of the time plus 10 % exploration: about 76 % left on average.",
)
def check_r3_battery(results):
    """Rule: replicated if the mean final charge's CI is above :data:`replicate.paper.R3_FINAL_SOC`,
    partly if only the mean is, not replicated otherwise."""
    table = results["fig3"]["consumption"]
    soc = table[(table["reward"] == "R3") & (table["activity"] == "relax")]["final_soc"]
    est, above = mean_ci(soc), paper.R3_FINAL_SOC
    return Measured(
        graded(est.low > above, est.mean > above),
        f"final state of charge {ci_text(est)}; {np.mean(soc > above):.0%} of runs end above {above * 100:g} %",
    )


@claim(
    "fig3.all_survive_a_week",
    statement="Every reward keeps the node alive for the week.",
    expected=REPLICATED,
    why="Even action 1 throughout leaves about 7 % of the 100 mAh after a week.",
)
def check_all_alive(results):
    """Rule: replicated if every run of every reward is alive all week."""
    by_reward = results["fig3"]["consumption"].groupby("reward")
    alive, lowest = by_reward["alive"].mean(), by_reward["min_soc"].min()
    text = ", ".join(f"{r} {a:.0%}" for r, a in alive.items())
    low = ", ".join(f"{r} {v:.2f}" for r, v in lowest.items())
    return Measured(graded(alive.min() == 1.0, False), f"runs alive all week: {text}; lowest charge {low}")


def _adaptation_status(diffs) -> str:
    """Replicated if the relax-run rise's CI is above the margin and no step surely falls by
    more than the margin (:func:`replicate.analysis.body.adapts`); inconclusive if the rise's
    CI straddles the margin (and no step surely falls); not replicated otherwise."""
    falls = diffs["walk-relax"].high < -BODY_MARGIN or diffs["run-walk"].high < -BODY_MARGIN
    return NOT_REPLICATED if falls else sided([(diffs["run-relax"], BODY_MARGIN, "above")])


def _adapts(results, reward) -> Measured:
    """:func:`_adaptation_status` of ``reward``'s paired activity differences."""
    diffs = _steps(results, reward)
    return Measured(_adaptation_status(diffs), f"{reward}: {_cis(diffs)} (margin {BODY_MARGIN:.3f})")


@claim(
    "fig3.r1_adapts",
    statement="R1 raises consumption when more energy is harvested.",
    expected=NOT_REPLICATED,
    why="R1 is a sum of a term in the action and a term in the harvest: the harvest cannot change which action is "
    "best, so its optimum (action 3) is the same in every activity.",
)
def check_r1_adapts(results):
    """Rule: :func:`_adaptation_status` of R1's paired activity differences."""
    return _adapts(results, "R1")


@claim(
    "fig3.r2_adapts",
    statement="R2 raises consumption when more energy is harvested, like R1.",
    expected=INCONCLUSIVE,
    why="The data alone do not decide: the relax-run rise's CI straddles the margin (the smallest step of behaviour). "
    "The separability argument does: R2, like R1, is a term in the action plus a term in the harvest, so its optimum "
    "(actions 1-2) is the same in every activity and it cannot adapt; the small rise is a residue of learning as the "
    "battery drifts. Read with that argument, not replicated.",
    revised="Rule revised 2026-12-14 (c0887ad) after the numbers were published (443068a): the random-policy baseline and the "
    "inconclusive status added (a rise within the margin no longer counts against the claim); earlier verdict: "
    "not replicated.",
)
def check_r2_adapts(results):
    """Rule: :func:`_adaptation_status` of R2's paired activity differences."""
    return _adapts(results, "R2")


@claim(
    "fig3.r2_below_r1",
    statement="R2 consumes less than R1 when walking and running.",
    expected=NOT_REPLICATED,
    why="Reversed: R1's battery-difference term (scaled by the largest step drain) is of order 1 and pulls it to "
    "action 3, while R2's term is nearly constant across actions.",
)
def check_r2_below_r1(results):
    """Rule: replicated if, in walk and run, R2 - R1's CI is below minus the margin; not
    replicated if in either it is surely above; inconclusive otherwise. Beside it, the
    fraction of single runs (same seed, both rewards) in which R2 < R1 in both activities,
    the pattern one run of the paper shows."""
    r1, r2 = _by_activity(results, "R1"), _by_activity(results, "R2")
    diffs = {a: mean_ci(r2[a] - r1[a]) for a in ("walk", "run")}
    single = ((r2["walk"] < r1["walk"]) & (r2["run"] < r1["run"])).to_numpy()
    return Measured(
        sided([(d, -BODY_MARGIN, "below") for d in diffs.values()]),
        "; ".join(f"{a}: R2-R1 {ci_text(d)}" for a, d in diffs.items())
        + f"; R2 < R1 in walk and run in {odds_text(single)}",
    )


@claim(
    "fig3.r4_high_low_high",
    statement="R4 consumes more when relaxing, less when walking, more when running.",
    expected=NOT_REPLICATED,
    why="R4 = perf x B is dominated by perf: actions 1-2 in every activity; any dip is below the smallest step.",
)
def check_r4_pattern(results):
    """Rule: replicated if the walk-relax dip's CI is below minus the margin and the run-walk
    rise's above the margin; not replicated if either is surely within or against it;
    inconclusive otherwise. Beside it, the fraction of single runs showing high-low-high
    (walk < relax and run > walk)."""
    act, steps = _by_activity(results, "R4"), _steps(results, "R4")
    dip, rise = steps["walk-relax"], steps["run-walk"]
    single = ((act["walk"] < act["relax"]) & (act["run"] > act["walk"])).to_numpy()
    return Measured(
        sided([(dip, -BODY_MARGIN, "below"), (rise, BODY_MARGIN, "above")]),
        f"R4 walk-relax {ci_text(dip)}, run-walk {ci_text(rise)} (a pattern needs both beyond "
        f"{BODY_MARGIN:.3f}); high-low-high in {odds_text(single)}",
    )


@claim(
    "fig3.r5_adapts",
    statement="R5 adapts consumption to the activity (it meets the objectives).",
    expected=PARTLY,
    why="R5 couples the action to Fm, and its oracle adapts strongly (action 5 relaxing, action 2 otherwise: a "
    "relax-run gap of 0.47). The learnt agent moves the right way, by about twice the margin, but walking and running "
    "it consumes what a uniformly random policy does: in a week it has not learnt those states.",
    revised="Rule revised 2026-12-14 (c0887ad) after the numbers were published (443068a): judged against a random policy "
    "and the oracle (adapting as a random policy does is partly); earlier verdict: replicated.",
)
def check_r5_adapts(results):
    """Rule: R5 adapts (replicated) if (1) the relax-run rise's CI
    is above the margin with no step surely falling (:func:`_adaptation_status`) and (2) in
    every activity the learnt consumption is surely more than the margin away from a uniformly
    random policy's (:data:`BODY_BASELINES`), on the oracle's side (the consumption of the
    oracle's action; where the oracle was not computed, on either side). Partly if (1) holds but
    not (2): the agent moves with the activity, but in some activity it has learnt no more than
    a random policy; otherwise :func:`_adaptation_status` (not replicated or inconclusive)."""
    by_act, diffs, table = _by_activity(results, "R5"), _steps(results, "R5"), results["fig3"]["consumption"]
    status, random = _adaptation_status(diffs), BODY_BASELINES["random"]
    actions = table[table["reward"] == "R5"].groupby("activity")["oracle_action"].first()
    currents = np.asarray(BodyNode().action_current_ma)
    oracle = {a: currents[int(v) - 1] / currents.max() if np.isfinite(v) else np.nan for a, v in actions.items()}
    parts, away = [], []
    for activity in ("relax", "walk", "run"):
        values, o = by_act[activity], oracle.get(activity, np.nan)
        side = np.sign(o - random)
        if not np.isfinite(side) or side == 0:
            side = np.sign(values.mean() - random) or 1.0
        est = mean_ci(side * (values - random))
        away.append(est.low > BODY_MARGIN)
        parts.append(
            f"{activity} {values.mean():.3f} (oracle {'not computed' if np.isnan(o) else f'{o:.3f}'}; "
            f"beyond random towards it {ci_text(est)})"
        )
    status = PARTLY if status == REPLICATED and not all(away) else status
    gap = oracle.get("run", np.nan) - oracle.get("relax", np.nan)
    gap_text = "" if np.isnan(gap) else f"; the oracle's run-relax {gap:+.3f}"
    return Measured(
        status,
        f"R5: {_cis(diffs)} (margin {BODY_MARGIN:.3f}{gap_text}); against a random policy's {random:.3f}: "
        + "; ".join(parts),
    )


def _table5(results, column) -> Measured:
    """Replicated if every reward's measured rating in ``column`` equals the paper's, partly if
    some do, not replicated if none does (the ratings' rules:
    :func:`replicate.analysis.body.rate_rewards`)."""
    table = results["table5"]["table5"].set_index("reward").loc[["R1", "R2", "R3", "R4", "R5"]]
    agree = table[column] == table[f"paper_{column}"]
    return Measured(
        graded(agree.all(), agree.any()),
        ", ".join(f"{r} {row[column]} (paper {row[f'paper_{column}']})" for r, row in table.iterrows()),
    )


@claim(
    "table5.configurable",
    statement="Table 5: R1 and R2 are configurable through beta; R3-R5 are not.",
    expected=REPLICATED,
    why="Moving beta from 0.1 to 0.9 changes R1's and R2's consumption. Definitional in part: R3-R5 have no "
    "balancing parameter, so their '--' holds by construction; only R1's and R2's '***' is measured.",
)
def check_configurable(results):
    """Rule: :func:`_table5` of the configurable column."""
    return _table5(results, "configurable")


@claim(
    "table5.energy_consumption",
    statement="Table 5: R3 consumes least, R4 most, R1, R2, R5 in between.",
    expected=REPLICATED,
    why="Ranking of measured weekly consumption. Definitional in part: the least and the most consuming reward "
    "get '***' and '*' by the rule's construction; only the middle ratings are measured.",
)
def check_energy_consumption(results):
    """Rule: :func:`_table5` of the energy consumption column."""
    return _table5(results, "energy_consumption")


@claim(
    "table5.compliance",
    statement="Table 5: R1, R2 and R5 comply with the objective; R3 and R4 do not.",
    expected=PARTLY,
    why="R5, R3 and R4 agree; R1 and R2 do not adapt (see fig3.r1_adapts).",
)
def check_compliance(results):
    """Rule: :func:`_table5` of the compliance column."""
    return _table5(results, "compliance")


@claim(
    "conclusion.generic_as_good_as_specific",
    experiments=("fig3",),
    statement="Conclusion: 'these generic reward functions can achieve the same performance as a specific reward "
    "function' (the generic ones with a balancing parameter, R1 and R2; the specific, R5, built on the application's "
    "dominant frequency of motion).",
    expected=NOT_REPLICATED,
    why="The body node's objective is to consume more when the activity harvests more; R5 does so by more than a "
    "behavioural step, R1 and R2 do not (fig3.r1_adapts, fig3.r2_adapts): the specific reward adapts surely more.",
    revised="Claim added 2026-12-21 (issue 24, item 7); its rule was written after the rises of R1, R2 and R5 had "
    "been published (fig3.*_adapts).",
)
def check_generic_as_good_as_specific(results):
    """Rule: performance on the body node is its objective, adapting consumption to the
    activity: per run the rise of normalised consumption from relaxing to running. Per generic
    reward G in (R1, R2), the paired difference R5 - G (same seeds, same activities): the same
    performance if its CI lies within +-:data:`BODY_MARGIN` (the smallest change of behaviour),
    judged by :func:`replicate.claims.registry.equivalent` over R1 and R2. Baseline beside it: a random policy's rise (0)."""
    rise = {r: (lambda t: t["run"] - t["relax"])(_by_activity(results, r)) for r in ("R1", "R2", "R5")}
    diffs = {g: mean_ci((rise["R5"] - rise[g]).dropna()) for g in ("R1", "R2")}
    rises = ", ".join(f"{r} {v.mean():+.3f}" for r, v in rise.items())
    return Measured(
        equivalent(diffs.values(), BODY_MARGIN),
        f"rise run - relax, paired R5 - generic: {_cis({f'R5 - {g}': d for g, d in diffs.items()})} (same performance: "
        f"within +-{BODY_MARGIN:.3f}); rises: {rises}; a random policy's rise 0 (the oracles': fig3.r5_adapts)",
    )
