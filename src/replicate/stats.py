"""Confidence intervals over seeds, from :func:`scipy.stats.bootstrap`.

Every interval is a BCa bootstrap with ``N_RESAMPLES`` resamples drawn by a fresh
``numpy.random.Generator`` seeded from the experiment's seed (:func:`bootstrap_rng`; the global
``np.random`` state is never used), so the same values and seed give the same interval in any
process. The resamples are the indices scipy's own call would draw from that generator; for a
mean, the bootstrap distribution is one matrix product of how often each resample draws each
value with the values (:func:`resample_counts`), and scipy computes the BCa interval from it
(``bootstrap_result=``), which spares gathering ``N_RESAMPLES`` copies of every sample.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

#: Resamples per interval; 5 000 keeps the Monte Carlo error of a 95 % bound small.
N_RESAMPLES = 5000
#: Leave-one-out samples scipy's BCa reduces at a time (its jackknife).
BATCH = 100
#: Samples of one length whose intervals scipy computes in one call.
_CHUNK = 64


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


#: The intervals computed so far in this process (up to 100,000), by seed, confidence and the
#: sample's digest: a sensitivity study's cases repeat the samples of the rewards a variation
#: leaves unchanged.
_DONE: dict = {}


def mean_cis(samples, seed: int = 0, confidence: float = 0.95) -> list[Estimate]:
    """:func:`mean_ci` of each sample of ``samples`` (1-D arrays): every sample sees the resamples
    it would see alone, the samples of one length share one call, and a sample met before in this
    process gets its interval again."""
    import hashlib
    from types import SimpleNamespace

    from scipy import stats

    xs = [np.asarray(v, dtype=float).ravel() for v in samples]
    keys = [(seed, confidence, hashlib.blake2b(x.tobytes(), digest_size=16).digest()) for x in xs]
    out: list = [_DONE.get(key) for key in keys]
    by_size: dict = {}
    if len(_DONE) > 100_000:  # a long session's: kept small
        _DONE.clear()
    for i, x in enumerate(xs):
        if out[i] is not None:
            continue
        m = float(x.mean()) if x.size else np.nan
        if x.size <= 1 or np.ptp(x) <= 1e-12 * max(1.0, abs(m)):  # empty: NaN, n = 0
            out[i] = Estimate(m, m, m, x.size)
        else:
            by_size.setdefault(x.size, []).append(i)
    for n, positions in by_size.items():
        for start in range(0, len(positions), _CHUNK):
            chunk = positions[start : start + _CHUNK]
            values = np.stack([xs[i] for i in chunk])  # (samples, n)
            means = values @ resample_counts(seed, n).T / n  # (samples, N_RESAMPLES)
            res = stats.bootstrap(
                (values,),
                np.mean,
                confidence_level=confidence,
                n_resamples=0,
                bootstrap_result=SimpleNamespace(bootstrap_distribution=means),
                batch=BATCH,
                method="BCa",
                axis=-1,
            )
            for i, low, high in zip(chunk, res.confidence_interval.low, res.confidence_interval.high):
                out[i] = _DONE[keys[i]] = Estimate(float(xs[i].mean()), float(low), float(high), n)
    return out


@functools.lru_cache(maxsize=2)
def resample_counts(seed: int, n: int) -> np.ndarray:
    """(N_RESAMPLES, n): how many times resample r draws value i, for the resample indices
    ``scipy.stats.bootstrap`` draws for a sample of size ``n`` from :func:`bootstrap_rng`
    (``integers(0, n, (N_RESAMPLES, n))``). Read-only; kept for the latest two sizes."""
    indices = bootstrap_rng(seed).integers(0, n, (N_RESAMPLES, n))
    counts = np.stack([np.bincount(row, minlength=n) for row in indices]).astype(float)
    counts.setflags(write=False)
    return counts
