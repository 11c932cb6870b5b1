"""The bootstrap intervals: reusing resample indices and results, and summing the resample means
in numpy's order instead of gathering them (tests/test_pairwise.py), changes no bit of them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as scipy_stats

from replicate import stats
from replicate.stats import N_RESAMPLES, mean_ci, mean_cis


def one_scipy_call(values, seed=0, confidence=0.95):
    """The interval as one plain scipy.stats.bootstrap call gives it (the definition)."""
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0:
        return (np.nan, np.nan, np.nan, 0)
    m = float(x.mean())
    if x.size == 1 or np.ptp(x) <= 1e-12 * max(1.0, abs(m)):
        return (m, m, m, x.size)
    res = scipy_stats.bootstrap(
        (x,),
        np.mean,
        confidence_level=confidence,
        n_resamples=N_RESAMPLES,
        method="BCa",
        rng=np.random.default_rng(seed),
    )
    return (m, float(res.confidence_interval.low), float(res.confidence_interval.high), x.size)


def samples():
    rng = np.random.default_rng(12)
    out = [
        rng.normal(size=n) * scale
        for n in (2, 3, 7, 8, 9, 20, 20, 100, 128, 129, 257, 1000, 1001)
        for scale in (1e-3, 1.0, 50.0)
    ]
    out += [
        np.full(9, 0.25),
        np.zeros(4),
        np.array([3.5]),
        np.array([]),
        rng.integers(0, 3, 30).astype(float),
        np.r_[np.zeros(29), 1.0],
        out[4].copy(),
    ]
    return out


def same(a, b):
    return all((np.isnan(u) and np.isnan(v)) or u == v for u, v in zip(a, b))


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("compiled", [True, False], ids=["summed", "scipy-gathers"])
@pytest.mark.parametrize("seed, confidence", [(0, 0.95), (7, 0.9)])
def test_intervals_are_bit_identical_to_one_scipy_call_each(seed, confidence, compiled, monkeypatch):
    from replicate import compile_cost
    from replicate import compiled as kernels

    if compiled:  # as once a kernel has run in the process: the means summed compiled
        monkeypatch.setattr(compile_cost, "_warm", True)
    else:  # as without numba: scipy draws and gathers the resamples itself
        monkeypatch.setattr(kernels, "AVAILABLE", False)
    stats._RESULTS.clear()
    xs = samples()
    expected = [one_scipy_call(x, seed, confidence) for x in xs]
    together = mean_cis(xs, seed, confidence)
    assert all(same(e, tuple(t)) for e, t in zip(expected, together))
    stats._RESULTS.clear()
    alone = [mean_ci(x, seed, confidence) for x in xs]
    assert all(same(e, tuple(a)) for e, a in zip(expected, alone))
    again = [mean_ci(x, seed, confidence) for x in xs]  # from the cache of results
    assert all(same(e, tuple(a)) for e, a in zip(expected, again))


def test_a_repeated_sample_is_bootstrapped_once():
    stats._RESULTS.clear()
    x = np.random.default_rng(1).normal(size=50)
    mean_cis([x, x.copy(), x], seed=3)
    assert len(stats._RESULTS) == 1
    assert mean_ci(x, seed=4) != mean_ci(x, seed=3), "another seed is another interval"
