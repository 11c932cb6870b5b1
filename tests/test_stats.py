"""The bootstrap intervals: one seeded scipy call each, reproducible, and of their stated coverage;
the consumption per label summed as its definition."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy import stats as scipy_stats

from replicate import stats
from replicate.analysis.body import masked_row_sums
from replicate.stats import BATCH, N_RESAMPLES, mean_ci, mean_cis


def test_an_interval_is_a_seeded_scipy_bootstrap_and_many_are_each_as_alone():
    x = np.random.default_rng(3).exponential(size=60)
    res = scipy_stats.bootstrap(
        (x,),
        np.mean,
        n_resamples=N_RESAMPLES,
        batch=BATCH,
        method="BCa",
        rng=np.random.default_rng(7),
        confidence_level=0.9,
    )
    est = mean_ci(x, seed=7, confidence=0.9)
    # the same resamples as scipy's own call; only the order of the resample means' sums differs
    np.testing.assert_allclose((est.low, est.high), res.confidence_interval, rtol=1e-12, atol=1e-15)
    assert est.mean == x.mean() and est.n == 60
    rng = np.random.default_rng(4)
    # the samples of one length share a call; each sees the resamples it would see alone
    xs = [rng.normal(size=n) for n in (5, 1000, *[60] * 8)] + [np.zeros(3), [], [2.0], x]
    together = mean_cis(xs, seed=7)
    stats._DONE.clear()  # computed again, not recalled
    alone = [mean_ci(v, seed=7) for v in xs]
    for t, a in zip(together, alone):
        np.testing.assert_allclose(tuple(t), tuple(a), rtol=1e-12, atol=1e-12)


def test_a_sample_met_again_gets_its_interval_without_a_new_bootstrap(monkeypatch):
    x = np.random.default_rng(5).normal(size=300)
    first = mean_ci(x, seed=2)
    monkeypatch.setattr(scipy_stats, "bootstrap", lambda *a, **k: pytest.fail("bootstrapped again"))
    assert mean_cis([x.copy(), x], seed=2) == [first, first]
    with pytest.raises(pytest.fail.Exception):  # another seed, another sample: bootstrapped
        mean_ci(x, seed=3)


def test_an_interval_contains_its_estimate_and_degenerate_samples_are_points():
    for n in (2, 3, 20, 1000):
        est = mean_ci(np.random.default_rng(n).normal(size=n) * 50.0, seed=n)
        assert est.low <= est.mean <= est.high and est.low < est.high
    assert tuple(mean_ci(np.full(9, 0.25))) == (0.25, 0.25, 0.25, 9)
    assert tuple(mean_ci([3.5])) == (3.5, 3.5, 3.5, 1)
    empty = mean_ci([])
    assert np.isnan(empty.mean) and np.isnan(empty.low) and empty.n == 0


def test_the_same_seed_gives_the_same_interval_in_one_process_and_across_processes():
    x = np.random.default_rng(1).normal(size=50)
    assert mean_ci(x, seed=3) == mean_ci(x.copy(), seed=3)
    assert mean_ci(x, seed=4) != mean_ci(x, seed=3), "another seed is another interval"
    code = (
        "import numpy as np; from replicate.stats import mean_ci;"
        "print(repr(tuple(mean_ci(np.random.default_rng(1).normal(size=50), seed=3))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == repr(tuple(mean_ci(x, seed=3)))


@pytest.mark.filterwarnings("ignore")
def test_a_95_percent_interval_covers_the_true_mean_about_95_percent_of_the_time():
    """200 samples of 40 from a skewed law (mean 1): BCa's coverage is near 95 %; the bounds
    leave about four binomial standard deviations (1.5 %) either side."""
    rng = np.random.default_rng(2021)
    hits = 0
    for i in range(200):
        est = mean_ci(rng.exponential(size=40), seed=i)
        hits += est.low <= 1.0 <= est.high
    assert 0.87 <= hits / 200 <= 0.99


def test_masked_row_sums_are_the_masked_sums_they_define():
    rng = np.random.default_rng(5)
    values = rng.normal(size=(40, 301)) * 10.0 ** rng.uniform(-3, 3, size=(40, 301))
    labels = rng.integers(0, 4, size=(40, 301)).astype(np.int8)  # labels 0-3 of 5: label 4 never occurs
    sums, counts = masked_row_sums(values, labels, 5)
    for k in range(5):
        np.testing.assert_allclose(sums[:, k], (values * (labels == k)).sum(axis=1), rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(counts[:, k], (labels == k).sum(axis=1))
    with pytest.raises(ValueError, match="must match"):
        masked_row_sums(values, labels[:, :3], 5)
    with pytest.raises(ValueError, match="not in"):
        masked_row_sums(values, labels - 1, 5)
