"""The learning-time claim under every definition of :data:`replicate.learning.DEFINITIONS`.

For R6 and R7 on each battery: the learning time of each run under each definition; per
definition the restricted mean (censored runs at the window's length), the median with its
CI (``inf``: fewer than half the runs learn within the window), the learned fraction, the
reduction of R7 against R6 with a paired CI, and the single-run odds: how often one pair of
runs on the same weather shows the paper's pattern (R6 over 14 days and R7 under 3, or a
reduction of 81 % or more), which says whether the paper's single pair of figures could be
a lucky draw.
"""

from __future__ import annotations

import numpy as np

from replicate import paper
from replicate._lazy import pd
from replicate.analysis.buoy import reduction_ci
from replicate.censored import median_days, restricted_mean, single_run_odds
from replicate.learning import DEFINITIONS, History, learning_times


def history(run) -> History:
    """The :class:`replicate.learning.History` of one reward's runs (a ``BuoyRun``)."""
    node = run.node
    return History(
        soc=run.soc[:, :-1],
        fs=run.fs,
        states=run.sim.state[run.sl],
        policy_bits=run.sim.policy[run.sl],
        regret=run.regret,
        steps_per_day=int(round(24 / node.step_h)),
        fs_of_action=node.fs(np.arange(node.n_actions)),
        state_groups=node.state_groups,
    )


def _interval_columns(name: str, interval) -> dict:
    return {name: interval.value, f"{name}_low": interval.low, f"{name}_high": interval.high}


def definition_tables(
    runs_by_cap: dict, seed: int, tolerance: float
) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Every definition on ``{capacity: [BuoyRun R6, BuoyRun R7]}``: the time of every run under
    every definition, and :func:`definition_summaries` of it."""
    per_seed, windows = [], {}
    for cap, runs in runs_by_cap.items():
        windows[cap] = float(runs[0].node.days)
        by_reward = {r.arm.label: learning_times(history(r), tolerance) for r in runs}
        for name, (label, times) in ((d.name, item) for d in DEFINITIONS for item in by_reward.items()):
            days, learned = times[name]
            by_run = {"run": np.arange(len(days)), "learning_time_days": days, "learned": learned}
            per_seed.append(pd.DataFrame({"capacity_ah": cap, "definition": name, "reward": label} | by_run))
    per_seed = pd.concat(per_seed, ignore_index=True)
    return per_seed, *definition_summaries(per_seed, windows, seed)


def definition_summaries(per_seed: pd.DataFrame, windows: dict, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per battery, definition and reward of ``per_seed`` (:func:`definition_tables`' first
    table; ``windows``: battery -> days), beside the paper's times
    (:data:`replicate.paper.LEARNING_DAYS`) and reduction (:data:`replicate.paper.REDUCTION`).

    Returns:
        (by_reward, reductions): per battery, definition and reward the restricted mean, the
        median with its CI and the learned fraction; per battery and definition the paired
        reduction of the restricted mean with its CI, the reduction of the medians and the
        single-run odds with their Clopper-Pearson CIs.
    """
    rows, reductions, kinds = [], [], {d.name: d for d in DEFINITIONS}
    for (cap, name), g in per_seed.groupby(["capacity_ah", "definition"], sort=False):
        definition, window = kinds[name], windows[cap]
        by_reward = {
            label: tuple(r.sort_values("run")[c].to_numpy() for c in ("learning_time_days", "learned"))
            for label, r in g.groupby("reward", sort=False)
        }
        medians = {}
        for label, (days, learned) in by_reward.items():
            medians[label] = med = median_days(days, learned)
            rows.append(
                {"capacity_ah": cap, "definition": name, "kind": definition.kind, "reward": label}
                | {"restricted_mean_days": restricted_mean(days, window), "median_days": med.value}
                | {"median_ci_low": med.low, "median_ci_high": med.high}
                | {"learned_fraction": float(np.mean(learned))}
                | {"window_days": window, "n_seeds": len(days)}
            )
        (l6, k6), (l7, k7) = by_reward["R6"], by_reward["R7"]  # the learning-time experiments run both
        with np.errstate(invalid="ignore", divide="ignore"):  # a resample of R6's times can be all 0 days
            point, low, high = reduction_ci(l6, l7, seed)
        # the paper's pattern in one pair of runs on the same weather: R6 over two weeks
        # (or not within the window), R7 learnt in under three days
        pattern = ((l6 > paper.LEARNING_DAYS["R6"]) | ~k6) & k7 & (l7 < paper.LEARNING_DAYS["R7"])
        pair_reduction = np.where(l6 > 0, 1 - l7 / np.where(l6 > 0, l6, 1.0), 0.0)
        times_odds = single_run_odds(pattern)
        red_odds = single_run_odds(pair_reduction >= paper.REDUCTION)
        m6, m7 = medians["R6"].value, medians["R7"].value
        median_reduction = (1 - m7 / m6) if np.isfinite(m6) and np.isfinite(m7) and m6 > 0 else np.nan
        reductions.append(
            {"capacity_ah": cap, "definition": name, "kind": definition.kind, "text": definition.text}
            | {"reduction": point, "ci_low": low, "ci_high": high, "median_reduction": median_reduction}
            | _interval_columns("odds_paper_times", times_odds)
            | _interval_columns("odds_reduction_81", red_odds)
            | {"window_days": window, "n_seeds": len(l6)}
        )
    return pd.DataFrame(rows), pd.DataFrame(reductions)
