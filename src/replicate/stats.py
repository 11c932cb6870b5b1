"""Confidence intervals over seeds, from :func:`scipy.stats.bootstrap`.

Every interval is a BCa bootstrap with ``N_RESAMPLES`` resamples drawn by a fresh
``numpy.random.Generator`` seeded from the experiment's seed (:func:`bootstrap_rng`; the global
``np.random`` state is never used), so the same values and seed give the same interval in any
process. Resamples are drawn ``BATCH`` at a time: :func:`mean_cis` bootstraps many samples of one
length in one vectorised call, and every sample sees the draws it would see alone.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Resamples per interval; 5 000 keeps the Monte Carlo error of a 95 % bound small.
N_RESAMPLES = 5000
#: Resamples drawn and reduced at a time: a batch of samples x BATCH x seeds stays in the caches.
BATCH = 100
#: The most values (samples x BATCH x seeds) one vectorised call gathers at a time.
_MAX_GATHER = 2**24
#: Samples of one length from which one vectorised call is faster than one call each (numpy's
#: gather over a 2-D sample is slower per value; the shared draws pay from about this many).
_VECTORISE_MIN = 8


class Estimate(NamedTuple):
    """A mean over seeds and its bootstrap confidence interval."""

    mean: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        return f"{self.mean:.4g} [{self.low:.4g}, {self.high:.4g}]"


def bootstrap_rng(seed: int) -> np.random.Generator:
    """The generator one bootstrap call draws its resamples from: ``default_rng(SeedSequence(seed))``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed)))


def mean_ci(values, seed: int = 0, confidence: float = 0.95) -> Estimate:
    """Mean of per-seed ``values`` (1-D) with a BCa bootstrap interval.

    The bootstrap's resampling is seeded (:func:`bootstrap_rng`) so the interval is
    reproducible. When every value is the same the interval is that value (BCa is undefined
    there); an empty sample is NaN.
    """
    return mean_cis([values], seed, confidence)[0]


def mean_cis(samples, seed: int = 0, confidence: float = 0.95) -> list[Estimate]:
    """:func:`mean_ci` of each sample of ``samples`` (1-D arrays): the samples of one length in
    one vectorised :func:`scipy.stats.bootstrap` call, the numbers of separate calls up to the
    last bits (the same resample indices)."""
    from scipy import stats

    xs = [np.asarray(v, dtype=float).ravel() for v in samples]
    out: list = [None] * len(xs)
    by_size: dict = {}
    for i, x in enumerate(xs):
        m = float(x.mean()) if x.size else np.nan
        if x.size <= 1 or np.ptp(x) <= 1e-12 * max(1.0, abs(m)):  # empty: NaN, n = 0
            out[i] = Estimate(m, m, m, x.size)
        else:
            by_size.setdefault(x.size, []).append(i)
    for n, positions in by_size.items():
        step = max(1, _MAX_GATHER // (BATCH * n)) if len(positions) >= _VECTORISE_MIN else 1
        for start in range(0, len(positions), step):
            chunk = positions[start : start + step]
            res = stats.bootstrap(
                (np.stack([xs[i] for i in chunk]) if len(chunk) > 1 else xs[chunk[0]],),
                np.mean,
                confidence_level=confidence,
                n_resamples=N_RESAMPLES,
                batch=BATCH,
                method="BCa",
                axis=-1,
                rng=bootstrap_rng(seed),
            )
            lows, highs = np.atleast_1d(res.confidence_interval.low, res.confidence_interval.high)
            for i, low, high in zip(chunk, lows, highs):
                out[i] = Estimate(float(xs[i].mean()), float(low), float(high), n)
    return out
