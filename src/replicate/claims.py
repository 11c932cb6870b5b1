"""The paper's claims, each with a check over our results and the status we expect.

A claim's check reads the tables an experiment writes (``data/results/<experiment>/*.csv``,
or the same tables in memory) and returns the status it measures with the numbers behind it.
``tests/test_claims.py`` asserts that every measured status equals the recorded one, so a change
that flips a claim fails until the record (and the report) is updated with its explanation.
``python -m replicate.report`` writes the claims table of the report from the results.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from replicate import paper
from replicate.analysis.body import adaptation, flat_margin
from replicate.models.body_node import BodyNode
from replicate.stats import mean_ci

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd

REPLICATED, PARTLY, NOT_REPLICATED = "replicated", "partly", "not replicated"

#: The smallest change of behaviour the body node's actions can express (0.019), for the
#: paper's action currents (the claims are about the paper's node).
BODY_MARGIN = flat_margin(BodyNode())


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
    """

    id: str
    experiments: tuple[str, ...]
    statement: str
    check: Callable[[dict], Measured]
    expected: str
    why: str


def _ci(est, digits=3) -> str:
    return f"{est.mean:.{digits}f} [{est.low:.{digits}f}, {est.high:.{digits}f}]"


# --- body node ------------------------------------------------------------------------------------
def _by_activity(results, reward):
    table = results["fig3"]["consumption"]
    return table[table["reward"] == reward].pivot(index="run", columns="activity", values="consumption_norm")


def _diff(results, reward, hi, lo):
    act = _by_activity(results, reward)
    return mean_ci(act[hi] - act[lo])


def _flat(results, reward) -> tuple[bool, str]:
    _, diffs = adaptation(_by_activity(results, reward), BODY_MARGIN)
    flat = all(-BODY_MARGIN < d.low and d.high < BODY_MARGIN for d in diffs.values())
    return flat, "; ".join(f"{k} {_ci(v)}" for k, v in diffs.items())


def _adapts(results, reward) -> tuple[bool, str]:
    ok, diffs = adaptation(_by_activity(results, reward), BODY_MARGIN)
    return ok, ", ".join(f"{k} {_ci(v)}" for k, v in diffs.items()) + f" (margin {BODY_MARGIN:.3f})"


def _n(results) -> int:
    return int(results["fig3"]["consumption"]["run"].nunique())


def check_r3_flat(results):
    flat, text = _flat(results, "R3")
    return Measured(REPLICATED if flat else NOT_REPLICATED, f"R3, {_n(results)} seeds: {text}")


def check_r3_battery(results):
    table = results["fig3"]["consumption"]
    soc = table[(table["reward"] == "R3") & (table["activity"] == "relax")]["final_soc"]
    est = mean_ci(soc)
    above = paper.R3_FINAL_SOC
    status = REPLICATED if est.low > above else (PARTLY if est.mean > above else NOT_REPLICATED)
    return Measured(status, f"final state of charge {_ci(est)}; {np.mean(soc > above):.0%} of runs end above {above * 100:g} %")


def check_all_alive(results):
    table = results["fig3"]["consumption"]
    alive = table.groupby("reward")["alive"].mean()
    status = REPLICATED if alive.min() == 1.0 else NOT_REPLICATED
    lowest = table.groupby("reward")["min_soc"].min()
    return Measured(status, "runs alive all week: " + ", ".join(f"{r} {a:.0%}" for r, a in alive.items())
                    + "; lowest charge " + ", ".join(f"{r} {v:.2f}" for r, v in lowest.items()))


def _adapt_check(reward):
    def check(results):
        ok, text = _adapts(results, reward)
        return Measured(REPLICATED if ok else NOT_REPLICATED, f"{reward}: {text}")
    return check


def check_r2_below_r1(results):
    parts, below = [], []
    for activity in ("walk", "run"):
        d = mean_ci(_by_activity(results, "R2")[activity] - _by_activity(results, "R1")[activity])
        parts.append(f"{activity}: R2-R1 {_ci(d)}")
        below.append(d.high < -BODY_MARGIN)
    return Measured(REPLICATED if all(below) else NOT_REPLICATED, "; ".join(parts))


def check_r4_pattern(results):
    dip, rise = _diff(results, "R4", "walk", "relax"), _diff(results, "R4", "run", "walk")
    ok = dip.high < -BODY_MARGIN and rise.low > BODY_MARGIN
    return Measured(REPLICATED if ok else NOT_REPLICATED,
                    f"R4 walk-relax {_ci(dip)}, run-walk {_ci(rise)} (a pattern needs both beyond {BODY_MARGIN:.3f})")


def _table5_column(column, rewards=("R1", "R2", "R3", "R4", "R5")):
    def check(results):
        table = results["table5"]["table5"].set_index("reward").loc[list(rewards)]
        agree = table[column] == table[f"paper_{column}"]
        status = REPLICATED if agree.all() else (PARTLY if agree.any() else NOT_REPLICATED)
        return Measured(status, ", ".join(f"{r} {row[column]} (paper {row[f'paper_{column}']})" for r, row in table.iterrows()))
    return check


# --- buoy -------------------------------------------------------------------------------------------
BUOY_FIGURES = ("fig4", "fig5", "fig6", "fig7", "fig8")


def check_frequency_rises(results):
    parts, ok = [], []
    for name in BUOY_FIGURES:
        est = mean_ci(results[name]["per_seed"]["fs_battery_spearman"])
        freq = results[name]["frequency_by_battery"]
        by_bin = freq.groupby("bin")["final_greedy_fs"].mean()
        lower_half = freq.groupby("bin")["soc_high"].first() <= 0.5
        rises = est.low > 0 and by_bin.iloc[-1] > by_bin[lower_half].mean()
        ok.append(rises)
        parts.append(f"{name} Spearman(B, Fs) {_ci(est, 2)}")
    return Measured(REPLICATED if all(ok) else (PARTLY if any(ok) else NOT_REPLICATED), "; ".join(parts))


def check_r6_rarely_critical(results):
    big, small = results["fig4"]["per_seed"], results["fig5"]["per_seed"]
    est = mean_ci(big["fraction_below_25"])
    ok = est.high < paper.RARELY_FRACTION and big["fraction_below_25"].mean() < small["fraction_below_25"].mean()
    return Measured(REPLICATED if ok else NOT_REPLICATED,
                    f"time below 25 %: 5.2 Ah {_ci(est)}, 3.2 Ah {small['fraction_below_25'].mean():.3f}; "
                    f"runs ever below 25 %: 5.2 Ah {big['reached_critical_band'].mean():.0%}, "
                    f"3.2 Ah {small['reached_critical_band'].mean():.0%}")


def check_r7_under_three_days(results):
    parts, ok = [], []
    for name in ("fig6", "fig7"):
        est = mean_ci(results[name]["per_seed"]["learning_time_days"])
        ok.append(est.high < paper.LEARNING_DAYS["R7"])
        parts.append(f"{name} R7 learning time {_ci(est, 1)} days")
    return Measured(REPLICATED if all(ok) else NOT_REPLICATED, "; ".join(parts))


def check_r6_over_two_weeks(results):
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
    otherwise. Without the definitions table (older results) the regret definition alone."""
    claimed = paper.REDUCTION
    implied = 1 - paper.LEARNING_DAYS["R7"] / paper.LEARNING_DAYS["R6"]
    lt = results["learning_time"]
    if "definition_reductions" in lt:
        red = lt["definition_reductions"].rename(columns={"reduction": "value"})
    else:
        red = lt["summary"][lt["summary"]["reward"] == "reduction R7 vs R6"].assign(
            definition="regret", value=lambda d: d["learning_time_days"])
    by_def = {name: g for name, g in red.groupby("definition", sort=False)}
    holds = [name for name, g in by_def.items() if ((g["ci_low"] <= claimed) & (g["ci_high"] >= claimed)
                                                    | (g["ci_low"] > claimed)).all()]
    faster = [name for name, g in by_def.items() if (g["ci_low"] > 0).all()]
    status = REPLICATED if holds else (PARTLY if faster else NOT_REPLICATED)
    best = red.loc[red["value"].idxmax()]
    regret = by_def.get("regret", red.iloc[:0])
    text = ("regret definition: " + "; ".join(f"{r.capacity_ah:g} Ah {r.value:+.0%} [{r.ci_low:+.0%}, {r.ci_high:+.0%}]"
                                              for r in regret.itertuples()))
    text += (f"; reaching 81 % under {len(holds)} of {len(by_def)} definitions, R7 surely faster on both batteries "
             f"under {len(faster)} ({', '.join(faster) or 'none'}); R7's largest advantage {best['value']:+.0%} "
             f"[{best['ci_low']:+.0%}, {best['ci_high']:+.0%}] ({best['definition']}, {best['capacity_ah']:g} Ah)"
             f" (paper: a reduction of {claimed:.0%}; its own 3 and 14 days imply {implied:.0%})")
    return Measured(status, text)


def check_24_days(results):
    f7, f8 = results["fig7"]["per_seed"], results["fig8"]["per_seed"]
    l7, l8 = f7["learned"].mean(), f8["learned"].mean()
    r7, r8 = mean_ci(f7["final_regret"]), mean_ci(f8["final_regret"])
    status = REPLICATED if l8 >= paper.MOST_RUNS_STRICT else (PARTLY if l8 >= paper.MOST_RUNS else NOT_REPLICATED)
    return Measured(status, f"runs learnt by the end: 21 days {l7:.0%}, 24 days {l8:.0%}; final regret 21 d {_ci(r7)}, 24 d {_ci(r8)}")


def check_buoy_survives(results):
    alive = {name: results[name]["per_seed"]["alive"].mean() for name in BUOY_FIGURES}
    most = paper.MOST_RUNS_STRICT
    status = REPLICATED if min(alive.values()) >= most else (PARTLY if max(alive.values()) >= most else NOT_REPLICATED)
    return Measured(status, "runs never empty: " + ", ".join(f"{k} {v:.0%}" for k, v in alive.items()))


CLAIMS: tuple[Claim, ...] = (
    Claim("fig3.r3_flat", ("fig3",), "R3 makes no difference between the activities (Section on the body node, Fig. 3).",
          check_r3_flat, REPLICATED, "R3 rewards the battery change alone; the least-consuming action wins in every activity."),
    Claim("fig3.r3_battery_above_75", ("fig3",), "With R3 the battery still holds more than 75 % after the week.",
          check_r3_battery, REPLICATED, "Action 5 most of the time plus 10 % exploration: about 76 % left on average."),
    Claim("fig3.all_survive_a_week", ("fig3",), "Every reward keeps the node alive for the week.",
          check_all_alive, REPLICATED, "Even action 1 throughout leaves about 7 % of the 100 mAh after a week."),
    Claim("fig3.r1_adapts", ("fig3",), "R1 raises consumption when more energy is harvested.",
          _adapt_check("R1"), NOT_REPLICATED,
          "R1 is a sum of a term in the action and a term in the harvest: the harvest cannot change which action "
          "is best, so its optimum (action 3) is the same in every activity."),
    Claim("fig3.r2_adapts", ("fig3",), "R2 raises consumption when more energy is harvested, like R1.",
          _adapt_check("R2"), NOT_REPLICATED,
          "Same separability as R1; R2's level term barely depends on the action, so min(Ps)/Ps decides (actions 1-2)."),
    Claim("fig3.r2_below_r1", ("fig3",), "R2 consumes less than R1 when walking and running.",
          check_r2_below_r1, NOT_REPLICATED,
          "Reversed: R1's battery-difference term (scaled by the largest step drain) is of order 1 and pulls it to "
          "action 3, while R2's term is nearly constant across actions."),
    Claim("fig3.r4_high_low_high", ("fig3",), "R4 consumes more when relaxing, less when walking, more when running.",
          check_r4_pattern, NOT_REPLICATED,
          "R4 = perf x B is dominated by perf: actions 1-2 in every activity; any dip is below the smallest step."),
    Claim("fig3.r5_adapts", ("fig3",), "R5 adapts consumption to the activity (it meets the objectives).",
          _adapt_check("R5"), REPLICATED,
          "R5 couples the action to Fm: the best action's consumption is nearest N(Fm), lower when relaxing."),
    Claim("table5.configurable", ("table5",), "Table 5: R1 and R2 are configurable through beta; R3-R5 are not.",
          _table5_column("configurable"), REPLICATED, "Moving beta from 0.1 to 0.9 changes R1's and R2's consumption."),
    Claim("table5.energy_consumption", ("table5",), "Table 5: R3 consumes least, R4 most, R1, R2, R5 in between.",
          _table5_column("energy_consumption"), REPLICATED, "Ranking of measured weekly consumption."),
    Claim("table5.compliance", ("table5",), "Table 5: R1, R2 and R5 comply with the objective; R3 and R4 do not.",
          _table5_column("compliance"), PARTLY, "R5, R3 and R4 agree; R1 and R2 do not adapt (see fig3.r1_adapts)."),
    Claim("buoy.frequency_follows_battery", BUOY_FIGURES,
          "With R6 and R7 the agent adjusts the measurement frequency to the battery level (Figs. 4-8).",
          check_frequency_rises, REPLICATED,
          "In behaviour, yes. For R7 it is not what the optimum prescribes (the most measurements in every bin): "
          "the advantage of measuring, Fs x B, shrinks with B, so low bins are learnt least."),
    Claim("fig4.r6_rarely_critical", ("fig4", "fig5"),
          "With 5.2 Ah and R6 the battery does not fall far enough to explore the critical band (< 25 %).",
          check_r6_rarely_critical, REPLICATED, "Read as 'rarely': about 1 % of the time below 25 %."),
    Claim("fig6.r7_learns_in_three_days", ("fig6", "fig7"), "R7 adapts the frequency in less than three days.",
          check_r7_under_three_days, NOT_REPLICATED,
          "The greedy policy keeps meeting battery bins it has not learnt as the battery drifts down over the weeks."),
    Claim("fig4.r6_needs_two_weeks", ("fig4", "fig5"), "R6 needs more than two weeks to adapt.",
          check_r6_over_two_weeks, NOT_REPLICATED, "R6 learns about as fast as R7: both optima measure the most above 25 %."),
    Claim("learning_time.reduction_81", ("learning_time",), "R7 reduces the learning time by 81 % compared with R6.",
          check_reduction, NOT_REPLICATED,
          "R6 and R7 prescribe the same action wherever the battery usually is: R7 is not faster, if anything "
          "slightly slower, at every regret tolerance we tried (0.05-0.3)."),
    Claim("buoy.suitable_for_both_batteries", BUOY_FIGURES,
          "R6 and R7 are both suitable whatever the battery capacity.",
          check_buoy_survives, PARTLY,
          "With 5.2 Ah almost no run empties the battery; with 3.2 Ah R7, which never prescribes measuring less "
          "(its optimum is the most measurements in every bin), empties it in some runs, more over 24 days."),
    Claim("fig8.converges_in_24_days", ("fig7", "fig8"), "A 24-day run confirms that R7's Q-values converge.",
          check_24_days, PARTLY, "Most runs end within the regret tolerance, but not all: low bins are reached late."),
)


def load_results(root: Path, experiments=None) -> dict:
    """Read ``root/<experiment>/*.csv`` into ``{experiment: {table: DataFrame}}``.

    An interrupted write is first finished or undone (:func:`replicate.outputs.recover_quietly`).
    """
    import pandas as pd

    from replicate import outputs

    for journal in Path(root).glob(".*.journal.json"):
        outputs.recover_quietly(Path(root) / journal.name[1:-len(".journal.json")])
    out = {}
    for folder in sorted(Path(root).iterdir()):
        if folder.is_dir() and not folder.name.startswith(".") and (experiments is None or folder.name in experiments):
            out[folder.name] = {p.stem: pd.read_csv(p) for p in folder.glob("*.csv")}
    return out


def evaluate(results: dict) -> list[tuple[Claim, Measured | None]]:
    """Every claim whose experiments are all in ``results``, with its measurement."""
    return [(c, c.check(results) if all(e in results for e in c.experiments) else None) for c in CLAIMS]
