"""Confidence intervals over seeds, from :func:`scipy.stats.bootstrap`.

The numbers are those of one ``scipy.stats.bootstrap`` call per input, BCa, ``N_RESAMPLES``
resamples, resampling seeded with ``numpy.random.default_rng(seed)``; four things make many
intervals cheap without changing a bit of them:

* the resample indices that a fresh ``default_rng(seed)`` draws for a sample of size n are
  drawn once and reused (:class:`_ReplayGenerator`, and :func:`_resample_indices` for means);
* the bootstrap distribution of a mean is summed by :func:`replicate.pairwise.resample_means`
  in numpy's own order instead of gathered, and handed to scipy (``bootstrap_result=``,
  ``n_resamples=0``), which computes the BCa interval from it as from its own draws;
* the samples of one :func:`mean_cis` call are sorted by size, so consecutive calls reuse
  the same indices (a vectorised call over stacked rows would change the last bits of
  scipy's BCa: its reductions then run over another memory layout);
* an interval already computed for the same values, seed and confidence is reused.
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from typing import NamedTuple

import numpy as np

#: Resamples per interval; 5 000 keeps the Monte Carlo error of a 95 % bound small.
N_RESAMPLES = 5000
#: Shapes of resample indices kept drawn (5000 x 1000 int64 indices are 40 MB).
_KEEP_SHAPES = 2


class Estimate(NamedTuple):
    """A mean over seeds and its bootstrap confidence interval."""

    mean: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        return f"{self.mean:.4g} [{self.low:.4g}, {self.high:.4g}]"


class _ReplayGenerator(np.random.Generator):
    """``default_rng(seed)`` whose first ``integers`` draws of each shape come from a cache.

    scipy's bootstrap draws its resample indices with one ``integers(0, n, (n_resamples, n))``
    call on a fresh generator; replaying the array a fresh ``default_rng(seed)`` gives is the
    same as drawing it again.
    """

    def __init__(self, seed: int):
        super().__init__(np.random.PCG64(np.random.SeedSequence(seed)))
        self._seed, self._fresh = seed, True

    def integers(self, low, high=None, size=None, dtype=np.int64, endpoint=False):
        if not self._fresh:
            return super().integers(low, high, size=size, dtype=dtype, endpoint=endpoint)
        self._fresh = False
        shape = tuple(np.atleast_1d(size)) if size is not None else None
        return _first_integers(self._seed, low, high, shape, np.dtype(dtype).str, endpoint)


@functools.lru_cache(maxsize=_KEEP_SHAPES)
def _first_integers(seed, low, high, size, dtype, endpoint) -> np.ndarray:
    """The first ``integers(low, high, size, dtype, endpoint)`` of a fresh ``default_rng(seed)``,
    read-only; the few latest shapes are kept."""
    drawn = np.random.default_rng(seed).integers(low, high, size=size, dtype=dtype, endpoint=endpoint)
    drawn.setflags(write=False)
    return drawn


_RESULTS: OrderedDict = OrderedDict()  # (digest of the values, seed, confidence) -> (low, high)
_RESULTS_KEEP = 100_000


def digest(x: np.ndarray) -> tuple:
    """A key for the values of ``x``: its size and a 128-bit hash of its bytes (the cache stays
    small whatever the samples' sizes)."""
    import hashlib

    return x.size, x.dtype.str, hashlib.blake2b(x.tobytes(), digest_size=16).digest()


def mean_ci(values, seed: int = 0, confidence: float = 0.95) -> Estimate:
    """Mean of per-seed ``values`` (1-D) with a BCa bootstrap interval.

    The bootstrap's resampling is seeded so the interval is reproducible. When every value is
    the same the interval is that value (BCa is undefined there).
    """
    return mean_cis([values], seed, confidence)[0]


def mean_cis(samples, seed: int = 0, confidence: float = 0.95) -> list[Estimate]:
    """:func:`mean_ci` of every sample in ``samples`` (a list of 1-D arrays), the same numbers,
    computed together: one bootstrap call per size of sample, repeated samples once."""
    xs = [np.asarray(v, dtype=float).ravel() for v in samples]
    out: list = [None] * len(xs)
    todo: dict = {}  # size -> {key: [positions]}
    for i, x in enumerate(xs):
        if x.size == 0:
            out[i] = Estimate(np.nan, np.nan, np.nan, 0)
            continue
        m = float(x.mean())
        if x.size == 1 or np.ptp(x) <= 1e-12 * max(1.0, abs(m)):
            out[i] = Estimate(m, m, m, x.size)
            continue
        key = (digest(x), int(seed), float(confidence))
        if key in _RESULTS:
            _RESULTS.move_to_end(key)
            out[i] = Estimate(m, *_RESULTS[key], x.size)
        else:
            todo.setdefault(x.size, {}).setdefault(key, []).append(i)
    for n in sorted(todo):
        for key, positions in todo[n].items():
            low, high = _bootstrap(xs[positions[0]], seed, confidence)
            _RESULTS[key] = (low, high)
            for i in positions:
                out[i] = Estimate(float(xs[i].mean()), low, high, n)
    while len(_RESULTS) > _RESULTS_KEEP:
        _RESULTS.popitem(last=False)
    return out


#: Resampled values (n x N_RESAMPLES) whose compiled sum saves numba's load (the rule of
#: :func:`replicate.compile_cost.pays`): scipy gathers 5000 x 1000 values in about 30 ms more than
#: the kernel sums them, so about fifty intervals of the body node's 1000 seeds.
COMPILED_MIN_VALUES = 250_000_000


def _bootstrap(x: np.ndarray, seed: int, confidence: float) -> tuple[float, float]:
    from types import SimpleNamespace

    from scipy import stats

    from replicate import compile_cost, pairwise

    if compile_cost.pays(x.size * N_RESAMPLES, COMPILED_MIN_VALUES):  # scipy's BCa, from its own resamples
        distribution = pairwise.resample_means(x, _resample_indices(seed, x.size))
        draws = dict(n_resamples=0, bootstrap_result=SimpleNamespace(bootstrap_distribution=distribution))
    else:
        draws = dict(n_resamples=N_RESAMPLES, rng=_ReplayGenerator(seed))
    res = stats.bootstrap((x,), np.mean, confidence_level=confidence, method="BCa", **draws)
    low, high = res.confidence_interval
    return float(low), float(high)


def _resample_indices(seed: int, n: int) -> np.ndarray:
    """The indices scipy's bootstrap draws for a sample of size n from a fresh
    ``default_rng(seed)`` (one ``integers(0, n, (N_RESAMPLES, n))``), kept as uint32: the
    values are below n, half the memory to stream, and unsigned indices spare the compiled
    sum numba's negative-index check (a third faster)."""
    return _uint32_indices(int(seed), int(n), N_RESAMPLES)


@functools.lru_cache(maxsize=_KEEP_SHAPES)
def _uint32_indices(seed: int, n: int, n_resamples: int) -> np.ndarray:
    drawn = np.random.default_rng(seed).integers(0, n, (n_resamples, n)).astype(np.uint32)
    drawn.setflags(write=False)
    return drawn


def replay_rng(seed: int) -> np.random.Generator:
    """A generator for a ``scipy.stats.bootstrap`` call that gives the numbers of
    ``numpy.random.default_rng(seed)``, its resample indices drawn once per shape."""
    return _ReplayGenerator(seed)


def memoised(key, compute):
    """``compute()``, or its value for the same ``key`` (hashable) computed before."""
    key = ("memo", key)
    if key not in _RESULTS:
        _RESULTS[key] = compute()
        while len(_RESULTS) > _RESULTS_KEEP:
            _RESULTS.popitem(last=False)
    return _RESULTS[key]
