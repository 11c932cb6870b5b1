"""The reward zoo's leaderboard: run scores normalised per scenario, aggregated over a node's
scenarios with rliable's measures, ranked, profiled, and the Pareto front of two measures.

A run's score on its scenario (the body node; the buoy with one battery) is normalised between
two anchors of that scenario: ``(x - random) / (optimum - random)``, 0 for the uniformly random
policy and 1 for the optimum. Aggregates over a node's scenarios are rliable's (Agarwal et al.,
NeurIPS 2021, ``rliable.metrics``): the interquartile mean (IQM), the mean, the median of the
scenarios' means, the optimality gap (below 1) and the probability of improvement.

Deviation from rliable: ``rliable.library`` (its bootstrap and profiles) cannot be imported with
the pinned pandas (rliable 1.2.0 needs arch < 8, whose import fails on pandas 3), so the
intervals come from ``scipy.stats.bootstrap`` given one sample per scenario, each scenario's
runs resampled on their own (rliable's stratified bootstrap) with the same run indices for every
reward (run k of every reward sees one environment), percentile intervals seeded from the
experiment's seed (:func:`replicate.stats.bootstrap_rng`); the performance profile, the
fraction of run scores above tau (rliable's definition), is computed with numpy.
"""

from __future__ import annotations

import numpy as np

from replicate._lazy import pd
from replicate.stats import N_RESAMPLES, bootstrap_rng

#: The aggregates of :func:`aggregates`, in the order of its statistic.
AGGREGATES = ("iqm", "mean", "median", "optimality_gap", "rank")


def normalise(values, random: float, optimum: float) -> np.ndarray:
    """``values`` on the scale 0 = ``random``, 1 = ``optimum`` (NaN where the two coincide)."""
    span = optimum - random
    return (np.asarray(values, dtype=float) - random) / span if span else np.full(np.shape(values), np.nan)


def _statistic(*scenarios, axis=-1):
    """IQM, mean, median, optimality gap and rank of every reward, stacked (5, R, ...), from each
    scenario's scores (R, ..., n) (the rank: 1 + the rewards with a higher IQM)."""
    x = np.stack(scenarios, axis=-1)  # (R, ..., n, m): rliable's runs x tasks per reward
    from scipy.stats import trim_mean

    iqm = trim_mean(x.reshape(*x.shape[:-2], -1), 0.25, axis=-1)
    per_task = x.mean(axis=-2)
    rank = 1.0 + (iqm[np.newaxis] > iqm[:, np.newaxis]).sum(axis=1)
    gap = 1.0 - np.minimum(x, 1.0).mean(axis=(-2, -1))
    return np.stack([iqm, per_task.mean(axis=-1), np.median(per_task, axis=-1), gap, rank])


def aggregates(scores: dict, seed: int) -> pd.DataFrame:
    """One row per reward: each of :data:`AGGREGATES` with its 95 % interval (stratified bootstrap).

    Args:
        scores: reward -> normalised scores (n runs, m scenarios), run k of every reward on the
            same environment; every reward with the same shape.
    """
    from rliable import metrics
    from scipy.stats import bootstrap

    labels = list(scores)
    x = np.stack([np.asarray(scores[label], dtype=float) for label in labels])  # (R, n, m)
    samples = tuple(x[:, :, j] for j in range(x.shape[2]))
    point = _statistic(*samples)
    # the point estimates are rliable's own functions (the statistic computes the same numbers)
    rl = [metrics.aggregate_iqm, metrics.aggregate_mean, metrics.aggregate_median, metrics.aggregate_optimality_gap]
    point[:4] = [[f(x[r]) for r in range(len(labels))] for f in rl]
    if x.shape[1] > 1:
        res = bootstrap(
            samples,
            _statistic,
            n_resamples=N_RESAMPLES,
            method="percentile",
            vectorized=True,
            batch=500,
            axis=-1,
            rng=bootstrap_rng(seed),
        )
        low, high = res.confidence_interval
    else:
        low = high = np.full_like(point, np.nan)
    table = pd.DataFrame({"reward": labels})
    for k, name in enumerate(AGGREGATES):
        table[name], table[f"{name}_ci_low"], table[f"{name}_ci_high"] = point[k], low[k], high[k]
    return table


def improvement(scores: dict) -> pd.DataFrame:
    """rliable's probability of improvement P(X > Y) (averaged over the scenarios) of every
    reward X over every other Y; columns reward, over, probability."""
    from rliable import metrics

    rows = [
        (x, y, metrics.probability_of_improvement(np.asarray(scores[x]), np.asarray(scores[y])))
        for x in scores
        for y in scores
        if x != y
    ]
    return pd.DataFrame(rows, columns=["reward", "over", "probability"])


def profiles(scores: dict, taus) -> pd.DataFrame:
    """Performance profiles: the fraction of every reward's run scores (over runs and scenarios)
    above each tau; columns reward, tau, fraction."""
    taus = np.asarray(taus, dtype=float)
    frames = [
        pd.DataFrame({"reward": r, "tau": taus, "fraction": (np.ravel(s)[:, None] > taus).mean(axis=0)})
        for r, s in scores.items()
    ]
    return pd.concat(frames, ignore_index=True)


def pareto_front(higher, lower) -> np.ndarray:
    """Whether each point is on the Pareto front of ``higher`` (more is better) against ``lower``
    (less is better): no other point is as good in both and better in one. Shape (k,) bool."""
    h, lo = np.asarray(higher, dtype=float), np.asarray(lower, dtype=float)
    as_good = (h[None, :] >= h[:, None]) & (lo[None, :] <= lo[:, None])
    better = (h[None, :] > h[:, None]) | (lo[None, :] < lo[:, None])
    return ~(as_good & better).any(axis=1)
