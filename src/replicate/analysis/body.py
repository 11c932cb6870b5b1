"""The body node's verdict rules: the flatness margin, adaptation and Table 5's ratings.

Every difference is of normalised consumption (average current over the largest action
current), paired over runs, with a 95 % bootstrap CI (:func:`replicate.stats.mean_ci`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from replicate import paper
from replicate.models.body_node import BodyNode
from replicate.stats import mean_ci

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd


def flat_margin(node: BodyNode) -> float:
    """The smallest change of behaviour the action set can express, normalised: the smallest
    gap between two actions' currents over the largest current (0.0118 / 0.6278 = 0.019).

    Differences of normalised consumption smaller than this are "flat"; a rise counts as
    adaptation only if it is surely larger.
    """
    currents = np.sort(np.asarray(node.action_current_ma))
    return float(np.diff(currents).min() / currents.max())


def policy_consumption(node: BodyNode) -> dict[str, float]:
    """Normalised consumption (current over the largest action current) of three reference
    policies, the baselines of Figure 3: ``random`` (each action equally often: the mean action
    current, 0.555 for the paper's node), ``always action 1`` (1.0) and ``always action 5``."""
    currents = np.asarray(node.action_current_ma, dtype=float)
    top = currents.max()
    return {
        "random": float(currents.mean() / top),
        "always action 1": float(currents[0] / top),
        f"always action {currents.size}": float(currents[-1] / top),
    }


def adaptation(by_activity: pd.DataFrame, margin: float, seed: int = 0) -> tuple[bool, dict]:
    """Whether consumption rises with the harvest, the rule of Table 5's compliance column.

    Args:
        by_activity: normalised consumption, one row per run, columns relax, walk, run.
        margin: :func:`flat_margin`.

    Returns:
        (adapts, the three paired differences with their CIs): adapts when the rise from relax
        to run surely exceeds the margin and neither step (relax -> walk -> run) surely falls
        by more than the margin.
    """
    diffs = {
        "run-relax": mean_ci(by_activity["run"] - by_activity["relax"], seed=seed),
        "walk-relax": mean_ci(by_activity["walk"] - by_activity["relax"], seed=seed),
        "run-walk": mean_ci(by_activity["run"] - by_activity["walk"], seed=seed),
    }
    ok = diffs["run-relax"].low > margin and diffs["walk-relax"].high >= -margin and diffs["run-walk"].high >= -margin
    return ok, diffs


def weekly_consumption(per_seed: pd.DataFrame) -> pd.DataFrame:
    """Time-weighted mean normalised consumption per reward and run."""
    w = per_seed.assign(weighted=per_seed["consumption_norm"].fillna(0) * per_seed["time_fraction"])
    return w.groupby(["reward", "run"], sort=False)["weighted"].sum().unstack("run")


def rate_rewards(
    per_seed: pd.DataFrame, sweep: pd.DataFrame, balancing: dict, seed: int, margin: float
) -> pd.DataFrame:
    """Table 5's three ratings from measurements.

    Differences are of normalised consumption, paired over runs, with 95 % bootstrap CIs;
    ``margin`` is :func:`flat_margin`, the smallest change the action set can express, so that
    the ratings do not flip with the number of seeds on effects too small to be behaviour.

    * configurable: ``--`` if the reward has no balancing parameter; ``***`` if moving it
      across the sweep surely changes the weekly consumption by more than the margin (CI of
      the difference between the sweep's ends beyond +/- margin); ``*`` otherwise.
    * energy consumption (weekly mean): ``***`` if not surely above the lowest reward's by
      more than the margin, ``*`` if not surely below the highest's by more than the margin,
      ``**`` otherwise.
    * compliance with the objective ("consume more when more is harvested"): ``***`` if the
      consumption surely rises from relax to run by more than the margin and never surely falls
      by more than the margin from one activity to the next (relax -> walk -> run); ``--``
      otherwise.
    """
    import pandas as pd

    weekly = weekly_consumption(per_seed)
    means = weekly.mean(axis=1)
    lowest, highest = means.idxmin(), means.idxmax()
    by_activity = per_seed.pivot_table(index=["reward", "run"], columns="activity", values="consumption_norm")
    rows = []
    for reward in weekly.index:
        d_low = mean_ci(weekly.loc[reward] - weekly.loc[lowest], seed=seed)
        d_high = mean_ci(weekly.loc[highest] - weekly.loc[reward], seed=seed)
        if d_low.low <= margin or reward == lowest:
            energy = "***"
        elif d_high.low <= margin or reward == highest:
            energy = "*"
        else:
            energy = "**"
        compliant, diffs = adaptation(by_activity.loc[reward], margin, seed)
        rise, step1, step2 = diffs["run-relax"], diffs["walk-relax"], diffs["run-walk"]
        param = balancing.get(reward)
        if not param:
            configurable, effect = "--", None
        else:
            ends = sweep[sweep["reward"] == reward].sort_values("value")
            lo_vals, hi_vals = ends.iloc[0]["weekly"], ends.iloc[-1]["weekly"]
            effect = mean_ci(np.asarray(hi_vals) - np.asarray(lo_vals), seed=seed)
            configurable = "***" if (effect.low > margin or effect.high < -margin) else "*"
        stars = paper.TABLE5.get(reward, ("", "", ""))
        rows.append(
            {
                "reward": reward,
                "configurable": configurable,
                "paper_configurable": stars[0],
                "energy_consumption": energy,
                "paper_energy_consumption": stars[1],
                "compliance": "***" if compliant else "--",
                "paper_compliance": stars[2],
                "weekly_consumption_norm": means[reward],
                "run_minus_relax": rise.mean,
                "run_minus_relax_ci_low": rise.low,
                "run_minus_relax_ci_high": rise.high,
                "walk_minus_relax": step1.mean,
                "run_minus_walk": step2.mean,
                "sweep_effect": None if effect is None else effect.mean,
                "sweep_effect_ci_low": None if effect is None else effect.low,
                "sweep_effect_ci_high": None if effect is None else effect.high,
            }
        )
    return pd.DataFrame(rows)
