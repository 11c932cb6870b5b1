"""Confidence intervals over seeds, from :func:`scipy.stats.bootstrap`."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import stats

#: Resamples per interval; 5 000 keeps the Monte Carlo error of a 95 % bound small.
N_RESAMPLES = 5000


class Estimate(NamedTuple):
    """A mean over seeds and its bootstrap confidence interval."""

    mean: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        return f"{self.mean:.4g} [{self.low:.4g}, {self.high:.4g}]"


def mean_ci(values, seed: int = 0, confidence: float = 0.95) -> Estimate:
    """Mean of per-seed ``values`` (1-D) with a BCa bootstrap interval.

    The bootstrap's resampling is seeded so the interval is reproducible. When every value is
    the same the interval is that value (BCa is undefined there).
    """
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0:
        return Estimate(np.nan, np.nan, np.nan, 0)
    m = float(x.mean())
    if x.size == 1 or np.ptp(x) <= 1e-12 * max(1.0, abs(m)):
        return Estimate(m, m, m, x.size)
    res = stats.bootstrap(
        (x,), np.mean, confidence_level=confidence, n_resamples=N_RESAMPLES, method="BCa",
        rng=np.random.default_rng(seed),
    )
    low, high = res.confidence_interval
    return Estimate(m, float(low), float(high), x.size)
