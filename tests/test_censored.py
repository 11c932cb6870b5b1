"""Censored learning times: survival curves, medians, restricted means and single-run odds,
on cases computed by hand."""

import numpy as np
import pytest

from replicate.censored import learned_by_day, median_days, median_reduction, restricted_mean, single_run_odds

# 8 runs, window 21 days: 5 learnt at days 1..5, 3 not within the window
DAYS = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 21.0, 21.0, 21.0])
LEARNED = np.array([True] * 5 + [False] * 3)


def test_learned_by_day_is_the_fraction_learnt_so_far():
    frac, low, high = learned_by_day(DAYS, LEARNED, [0.5, 2.5, 10.0, 21.0])
    np.testing.assert_allclose(frac, [0.0, 2 / 8, 5 / 8, 5 / 8])  # censored runs never count as learnt
    assert (low <= frac + 1e-12).all() and (frac <= high + 1e-12).all()


def test_median_is_where_half_have_learnt_and_inf_when_not_reached():
    med = median_days(DAYS, LEARNED)
    assert med.value == 4.0  # 4 of 8 learnt by day 4
    assert med.low <= 4.0 <= med.high
    assert median_days(np.full(4, 21.0), np.zeros(4, bool)).value == np.inf
    few = median_days(np.array([1.0, 21, 21, 21]), np.array([True, False, False, False]))
    assert few.value == np.inf  # only a quarter learn within the window: the median is not reached


def test_restricted_mean_caps_at_the_window():
    assert restricted_mean(DAYS, 21.0) == pytest.approx((1 + 2 + 3 + 4 + 5 + 63) / 8)
    assert restricted_mean(DAYS, 3.0) == pytest.approx((1 + 2 + 3 * 6) / 8)


def test_single_run_odds_has_an_exact_interval():
    est = single_run_odds([True, False, False, False])
    assert est.value == 0.25 and 0.0 < est.low < 0.25 < est.high < 1.0
    none = single_run_odds(np.zeros(100, bool))
    assert none.value == 0.0 and none.low == 0.0 and 0.02 < none.high < 0.05  # "rule of three": about 3/n


def test_the_median_reduction_is_one_minus_the_ratio_of_the_censored_medians_with_a_paired_ci():
    """R6's median 4 days (DAYS), R7's 2 days (the same runs twice as fast): a reduction of 50 %."""
    faster = np.where(LEARNED, DAYS / 2, 21.0)
    red = median_reduction(DAYS, LEARNED, faster, LEARNED, seed=0)
    assert (red.median_a, red.median_b) == (4.0, 2.0) and red.value == pytest.approx(0.5)
    assert red.not_reached_fraction > 0  # with 5 of 8 learnt, some resamples have fewer than half
    assert np.isnan(red.low) and np.isnan(red.high)  # ... so no interval is invented
    rng = np.random.default_rng(0)
    days6 = rng.uniform(1, 15, 100)
    days7 = days6 * rng.uniform(0.2, 0.4, 100)  # paired: R7 learns each weather 2.5-5 times faster
    learnt = np.ones(100, bool)
    red = median_reduction(days6, learnt, days7, learnt, seed=0)
    assert red.median_a == median_days(days6, learnt).value and red.median_b == median_days(days7, learnt).value
    assert red.not_reached_fraction == 0 and 0.6 < red.low < red.value < red.high < 0.8
    assert median_reduction(days6, learnt, days7, learnt, seed=0) == red  # seeded: the same numbers


def test_a_median_reduction_without_a_median_is_no_number():
    red = median_reduction(DAYS, np.zeros(8, bool), DAYS, LEARNED, seed=0)
    assert np.isnan(red.value) and red.median_a == np.inf and red.not_reached_fraction == 1.0
