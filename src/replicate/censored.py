"""Statistics of censored learning times.

A run that has not learnt by the end of its window has a learning time that is only known to
exceed the window: it is right-censored at the window's length tau. Averaging tau in as if it
were a time understates the time of the slow reward, so these statistics keep the censoring:

* :func:`learned_by_day`: the fraction of runs that have learnt by day d (one minus the
  Kaplan-Meier survival function, from :func:`scipy.stats.ecdf` on
  :class:`scipy.stats.CensoredData`), with its pointwise confidence band;
* :func:`median_days`: the median learning time and its confidence interval, read where the
  survival function and its band cross one half (Brookmeyer and Crowley's construction);
  "not reached" (inf) when fewer than half the runs learn within the window;
* :func:`restricted_mean`: the restricted mean learning time up to tau, E[min(L, tau)]; with
  every run censored at the same tau it is the plain mean of the recorded times, which is
  what the mean of a censored table means;
* :func:`single_run_odds`: how often one pair of runs (same weather, two rewards) shows a
  pattern, with a Clopper-Pearson interval (:func:`scipy.stats.binomtest`).
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np


class Interval(NamedTuple):
    value: float
    low: float
    high: float


def _survival(days, learned, confidence: float, at=None):
    """The Kaplan-Meier survival function of learning times (right-censored where not learned)
    and its pointwise confidence band, at ``at`` (by default its own times): (at, sf, low, high),
    the band NaN where undefined (survival 0 or 1) mapped to 0 (low) and 1 (high)."""
    from scipy import stats

    days, learned = np.asarray(days, dtype=float), np.asarray(learned, dtype=bool)
    sf = stats.ecdf(stats.CensoredData(uncensored=days[learned], right=days[~learned])).sf
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.filterwarnings("ignore", "The confidence interval is undefined", RuntimeWarning)
        ci = sf.confidence_interval(confidence)
        if at is None:
            at, values = sf.quantiles, sf.probabilities
        else:
            values = sf.evaluate(at)
        low, high = ci.low.evaluate(at), ci.high.evaluate(at)
    return at, values, np.nan_to_num(low, nan=0.0), np.nan_to_num(high, nan=1.0)


def learned_by_day(days, learned, grid, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fraction of runs learnt by each day of ``grid``, with a pointwise confidence band.

    Args:
        days: learning time of each run in days, shape (n,); censored runs carry tau.
        learned: whether each run learnt within its window, shape (n,).
        grid: days at which to evaluate, shape (G,).

    Returns:
        (fraction, low, high), each of shape (G,). With no run learnt the fraction is 0.
    """
    grid = np.asarray(grid, dtype=float)
    learned = np.asarray(learned, dtype=bool)
    if not learned.any():
        zero = np.zeros_like(grid)
        return zero, zero, zero
    if learned.all() and np.ptp(np.asarray(days, dtype=float)) == 0:
        step = (grid >= np.asarray(days, dtype=float)[0]).astype(float)
        return step, step, step
    _, sf, low, high = _survival(days, learned, confidence, grid)
    return 1.0 - sf, 1.0 - high, 1.0 - low


def _first_at_or_below_half(times, sf) -> float:
    below = np.flatnonzero(np.asarray(sf) <= 0.5)
    return float(times[below[0]]) if below.size else np.inf


def median_days(days, learned, confidence: float = 0.95) -> Interval:
    """Median learning time with its confidence interval; inf where it is not reached.

    The median is the first time the Kaplan-Meier survival function is at or below 1/2; the
    interval's ends are the first times its lower and upper confidence bands are.
    """
    days, learned = np.asarray(days, dtype=float), np.asarray(learned, dtype=bool)
    if not learned.any():
        return Interval(np.inf, np.inf, np.inf)
    if np.ptp(days[learned]) == 0 and learned.all():
        return Interval(float(days[0]), float(days[0]), float(days[0]))
    times, sf, low, high = _survival(days, learned, confidence)
    return Interval(*(_first_at_or_below_half(times, x) for x in (sf, low, high)))


def restricted_mean(days, tau: float) -> float:
    """E[min(L, tau)], the restricted mean learning time up to ``tau`` days."""
    return float(np.minimum(np.asarray(days, dtype=float), tau).mean())


def single_run_odds(pattern, confidence: float = 0.95) -> Interval:
    """Fraction of paired runs showing ``pattern`` (bool, shape (n,)), Clopper-Pearson CI."""
    from scipy import stats

    pattern = np.asarray(pattern, dtype=bool)
    k, n = int(pattern.sum()), int(pattern.size)
    ci = stats.binomtest(k, n).proportion_ci(confidence, method="exact")
    return Interval(k / n, float(ci.low), float(ci.high))


class MedianReduction(NamedTuple):
    """1 - median(L7) / median(L6) with its bootstrap CI; see :func:`median_reduction`."""

    value: float
    low: float
    high: float
    median_a: float
    median_b: float
    not_reached_fraction: float


def _km_median_window(days, learned, axis=-1):
    """Kaplan-Meier median of runs all censored at the same window, along ``axis``: the
    ceil(n/2)-th smallest learnt time (inf where fewer than half learnt). With every censoring
    at the window's end the survival function is the empirical one before it, so this is
    :func:`median_days`'s value (up to its rounding at a survival of exactly 1/2), vectorised
    for the bootstrap."""
    times = np.sort(np.where(learned, days, np.inf), axis=axis)
    n = times.shape[axis]
    return np.take(times, -(-n // 2) - 1, axis=axis)


def median_reduction(days_a, learned_a, days_b, learned_b, seed: int = 0, confidence: float = 0.95) -> MedianReduction:
    """Reduction of the median learning time from reward a to reward b, 1 - median(L_b) /
    median(L_a) (the paper's 81 % is R7's against R6's: a = R6, b = R7), with a BCa bootstrap
    CI paired by run (:func:`scipy.stats.bootstrap`, seeded: :func:`replicate.stats.bootstrap_rng`).

    Each median is the Kaplan-Meier median with the censoring kept (runs not learnt by the
    window's end are censored there, all at the same window). Where a median is not reached
    (fewer than half the runs learnt) there is no number: the point is NaN if it is not reached
    in the data, and the CI is NaN if it is not reached in any resample; ``not_reached_fraction``
    says in how many resamples one of the two medians was not reached.

    Args:
        days_a, learned_a, days_b, learned_b: per run, shape (n,), paired (run k of a and of b
            see the same weather); censored runs carry the window's length.
    """
    from scipy import stats

    from replicate.stats import N_RESAMPLES, bootstrap_rng

    arrays = [np.asarray(x, dtype=float) for x in (days_a, learned_a, days_b, learned_b)]

    def ratio(da, la, db, lb, axis=-1):
        ma, mb = _km_median_window(da, la > 0.5, axis), _km_median_window(db, lb > 0.5, axis)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(np.isfinite(ma) & np.isfinite(mb), 1 - mb / ma, np.nan)

    # the same (exact) median in the data as in the resamples; median_days's product-limit
    # estimate can miss a survival of exactly 1/2 by rounding (n = 24, say)
    ma = float(_km_median_window(arrays[0], arrays[1] > 0.5))
    mb = float(_km_median_window(arrays[2], arrays[3] > 0.5))
    point = float(ratio(*arrays))
    if not np.isfinite(point):
        return MedianReduction(np.nan, np.nan, np.nan, ma, mb, 1.0)
    with warnings.catch_warnings():
        # BCa's NaN warnings where resamples have no median, or the distribution is degenerate
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.filterwarnings("ignore", category=getattr(stats, "DegenerateDataWarning", RuntimeWarning))
        res = stats.bootstrap(
            arrays,
            ratio,
            paired=True,
            vectorized=True,
            n_resamples=N_RESAMPLES,
            confidence_level=confidence,
            method="BCa",
            rng=bootstrap_rng(seed),
        )
    missing = float(np.mean(~np.isfinite(res.bootstrap_distribution)))
    low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if missing > 0 or not (np.isfinite(low) and np.isfinite(high)):
        low = high = np.nan
    return MedianReduction(point, low, high, ma, mb, missing)
