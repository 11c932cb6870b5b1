"""The body node's verdict rules: the flatness margin, adaptation and Table 5's ratings.

Every difference is of normalised consumption (average current over the largest action
current), paired over runs, with a 95 % bootstrap CI (:func:`replicate.stats.mean_cis`); the
consumption per activity of the wearer is summed by :func:`masked_row_sums`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from replicate import paper
from replicate.models.body_node import BodyNode
from replicate.stats import mean_cis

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


def masked_row_sums(values: np.ndarray, labels: np.ndarray, n_labels: int) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the sum of ``values`` and the count of entries whose label is k, for k = 0 ..
    n_labels - 1: two (rows, n_labels) arrays, for ``values`` and integer ``labels`` in
    [0, n_labels) of one shape (rows, m). One :func:`numpy.bincount` over row * n_labels + label,
    instead of a masked product per label."""
    values, labels = np.asarray(values, dtype=np.float64), np.asarray(labels)
    if values.ndim != 2 or labels.shape != values.shape or labels.dtype.kind not in "iu":
        raise ValueError(
            f"masked_row_sums: values {values.shape} and integer labels {labels.shape} ({labels.dtype}) must match"
        )
    if labels.size and (labels.min() < 0 or labels.max() >= n_labels):
        raise ValueError(f"masked_row_sums: labels in [{labels.min()}, {labels.max()}], not in [0, {n_labels})")
    rows = values.shape[0]
    bins = (labels + (np.arange(rows) * n_labels)[:, None]).ravel()
    sums = np.bincount(bins, weights=values.ravel(), minlength=rows * n_labels).reshape(rows, n_labels)
    return sums, np.bincount(bins, minlength=rows * n_labels).reshape(rows, n_labels)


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


#: The paired differences of adaptation: step name -> (activity, activity it is taken from).
STEPS = {"run-relax": ("run", "relax"), "walk-relax": ("walk", "relax"), "run-walk": ("run", "walk")}


def activity_steps(per_seed: pd.DataFrame, seed: int = 0) -> dict:
    """The paired differences :func:`adapts` judges, with their CIs, of every reward of
    ``per_seed`` (one row per reward, run and activity, column ``consumption_norm``):
    ``{reward: {step: Estimate}}`` for the steps of :data:`STEPS`, bootstrapped in one call."""
    by_activity = per_seed.pivot_table(index=["reward", "run"], columns="activity", values="consumption_norm")
    rewards = per_seed["reward"].unique()
    samples = {(r, k): by_activity.loc[r][a] - by_activity.loc[r][b] for r in rewards for k, (a, b) in STEPS.items()}
    ci = dict(zip(samples, mean_cis(list(samples.values()), seed)))
    return {r: {k: ci[r, k] for k in STEPS} for r in rewards}


def adapts(steps: dict, margin: float) -> bool:
    """Whether consumption rises with the harvest (Table 5's compliance), from one reward's
    :func:`activity_steps`: the rise from relax to run surely exceeds ``margin``
    (:func:`flat_margin`) and neither step (relax -> walk -> run) surely falls by more."""
    return steps["run-relax"].low > margin and steps["walk-relax"].high >= -margin and steps["run-walk"].high >= -margin


def weekly_consumption(per_seed: pd.DataFrame) -> pd.DataFrame:
    """Time-weighted mean normalised consumption per reward and run."""
    w = per_seed.assign(weighted=per_seed["consumption_norm"].fillna(0) * per_seed["time_fraction"])
    return w.groupby(["reward", "run"], sort=False)["weighted"].sum().unstack("run")


def rate_rewards(
    per_seed: pd.DataFrame, sweep: pd.DataFrame, balancing: dict, seed: int, margin: float
) -> tuple[pd.DataFrame, dict]:
    """Table 5's three ratings from measurements, and the :func:`activity_steps` of ``per_seed``
    its compliance is judged on (the claims read them too).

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

    weekly, steps = weekly_consumption(per_seed), activity_steps(per_seed, seed)
    means = weekly.mean(axis=1)
    lowest, highest = means.idxmin(), means.idxmax()
    samples = {}  # (reward, name) -> paired differences, one per run: all bootstrapped together
    for reward in weekly.index:
        samples[reward, "low"] = weekly.loc[reward] - weekly.loc[lowest]
        samples[reward, "high"] = weekly.loc[highest] - weekly.loc[reward]
        if balancing.get(reward):
            ends = sweep[sweep["reward"] == reward].sort_values("value")
            samples[reward, "effect"] = np.asarray(ends.iloc[-1]["weekly"]) - np.asarray(ends.iloc[0]["weekly"])
    ci = dict(zip(samples, mean_cis(list(samples.values()), seed)))
    rows = []
    for reward in weekly.index:
        if ci[reward, "low"].low <= margin or reward == lowest:
            energy = "***"
        elif ci[reward, "high"].low <= margin or reward == highest:
            energy = "*"
        else:
            energy = "**"
        rise, step1, step2 = (steps[reward][k] for k in STEPS)
        effect = ci.get((reward, "effect"))
        configurable = "--" if effect is None else "***" if effect.low > margin or effect.high < -margin else "*"
        stars = paper.TABLE5.get(reward, ("", "", ""))
        rows.append(
            {"reward": reward, "configurable": configurable, "paper_configurable": stars[0]}
            | {"energy_consumption": energy, "paper_energy_consumption": stars[1]}
            | {"compliance": "***" if adapts(steps[reward], margin) else "--", "paper_compliance": stars[2]}
            | {"weekly_consumption_norm": means[reward], "run_minus_relax": rise.mean}
            | {"run_minus_relax_ci_low": rise.low, "run_minus_relax_ci_high": rise.high}
            | {"walk_minus_relax": step1.mean, "run_minus_walk": step2.mean}
            | dict(zip(("sweep_effect", "sweep_effect_ci_low", "sweep_effect_ci_high"), effect or (None,) * 3))
        )
    return pd.DataFrame(rows), steps
