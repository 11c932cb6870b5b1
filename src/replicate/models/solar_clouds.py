"""Cloudiness over the buoy: daily sunshine fractions, sampled, and their effect on the harvest.

A daily relative sunshine duration ``sigma_d`` (hours of bright sunshine over the astronomically
possible hours) is sampled from a Beta distribution whose mean is the month's climate normal
(:func:`mean_sunshine_fraction`, :func:`sunshine_from_normals`), with day-to-day persistence,
and turned into a daily factor on the clear-sky power with the Angström-Prescott relation
(:func:`clear_sky_factor`). :func:`harvest_power_w` applies it, with a derate, to the clear-sky
trace of :mod:`replicate.models.solar_trace`.

Simplification (documented, deliberate): a cloudy day scales the whole day's clear-sky power by
one factor, beam and diffuse together, with the clear-sky daily shape kept. This keeps the
daily energy right on average but ignores that a cloudy sky is more diffuse, which favours
horizontal panels over vertical ones compared with the clear-sky ratios.
"""

from __future__ import annotations

import calendar
import datetime as _dt
from functools import lru_cache

import numpy as np

from replicate.errors import ConfigError, check_in_range, check_int, check_positive

#: Normal monthly sunshine duration in hours, January..December, at Vannes-Séné (the nearest
#: Météo-France station with published sunshine normals to Lorient): Météo-France's climate
#: normals 1981-2010. Sum: 1889 h.
SUNSHINE_HOURS_PER_MONTH = (71, 97, 141, 185, 183, 239, 239, 220, 202, 122, 95, 95)

#: Angström–Prescott coefficients H/H0 = a + b*sigma: the FAO-56 default values (Allen et al.
#: 1998, FAO Irrigation and Drainage Paper 56, eq. 35), to be used when no local calibration
#: exists.
ANGSTROM_A, ANGSTROM_B = 0.25, 0.5

#: Solar elevation of sunrise/sunset: the geometric centre of the sun 0.833 deg below the
#: horizon (0.567 deg standard refraction + 0.267 deg semi-diameter), the convention of
#: almanac day lengths, which is what relative sunshine duration is referred to.
SUNRISE_ELEVATION_DEG = -0.833


@lru_cache(maxsize=256)
def mean_day_length_h(latitude_deg: float, longitude_deg: float, month: int, year: int = 2021) -> float:
    """Mean astronomical day length (hours) of ``month`` at the site: the time the sun's
    geometric centre is above :data:`SUNRISE_ELEVATION_DEG`, on a 1-minute grid over the month
    (UTC) of ``year`` (2021, the non-leap year of the default windows)."""
    import pandas as pd
    import pvlib

    n_days = calendar.monthrange(year, month)[1]
    # minute midpoints: each counts for the minute around it
    start = pd.Timestamp(year=year, month=month, day=1, tz="UTC") + pd.Timedelta(seconds=30)
    times = pd.date_range(start, periods=n_days * 1440, freq="1min")
    # nrel_numpy SPA; the geometric ("elevation") not the apparent elevation: the -0.833 deg
    # threshold already includes the standard refraction.
    elev = pvlib.solarposition.get_solarposition(times, latitude_deg, longitude_deg)["elevation"]
    minutes_up = int((elev.to_numpy() > SUNRISE_ELEVATION_DEG).sum())
    return minutes_up / 60.0 / n_days


def mean_sunshine_fraction(latitude_deg: float, longitude_deg: float, month: int) -> float:
    """Normal relative sunshine duration of ``month``: normal hours / astronomical hours.

    ``SUNSHINE_HOURS_PER_MONTH[month-1] / (days_in_month * mean_day_length_h)``, with the
    Vannes 1981-2010 normals and a non-leap year (2021).

    Args:
        latitude_deg, longitude_deg: site, deg.
        month: 1..12.

    Returns:
        The fraction, in (0, 1).
    """
    if check_int("sun.month", month, minimum=1) > 12:
        raise ConfigError("sun.month", month, "an integer in [1, 12]")
    n_days = calendar.monthrange(2021, month)[1]
    possible_h = n_days * mean_day_length_h(float(latitude_deg), float(longitude_deg), month)
    if possible_h <= 0:
        raise ConfigError("sun.latitude_deg", latitude_deg, "a site where the sun rises in this month")
    return min(SUNSHINE_HOURS_PER_MONTH[month - 1] / possible_h, 1.0)


def daily_mean_sunshine_fraction(latitude_deg: float, longitude_deg: float, start_date: str, days: int) -> np.ndarray:
    """:func:`mean_sunshine_fraction` of each day's month (a window may span two), shape (days,);
    the site and window as :class:`~replicate.models.buoy.Buoy` has checked them."""
    first = _dt.date.fromisoformat(start_date)
    months = [(first + _dt.timedelta(days=d)).month for d in range(days)]
    by_month = {m: mean_sunshine_fraction(latitude_deg, longitude_deg, m) for m in set(months)}
    return np.array([by_month[m] for m in months])


def check_clouds(concentration: float, ar1: float) -> tuple[float, float]:
    """The cloud model's kappa (> 0) and ar1 (in (-1, 1)), as floats (:func:`sunshine_from_normals`)."""
    kappa = check_positive("sun.cloud_concentration", concentration)
    if abs(check_in_range("sun.cloud_ar1", ar1, -1.0, 1.0)) == 1.0:
        raise ConfigError("sun.cloud_ar1", ar1, "a number in (-1, 1)")
    return kappa, float(ar1)


def sunshine_from_normals(e, mean_fraction, concentration: float, ar1: float):
    """Daily relative sunshine durations sigma_d with day-to-day persistence, from standard
    normals ``e`` (shape (..., days); elementwise in the runs, so many runs' normals, each drawn
    from its own stream, go through in one call).

    Marginal: Beta(alpha = m*kappa, beta = (1-m)*kappa), mean m = ``mean_fraction`` (scalar or
    shape (days,): a window may span two months), variance m(1-m)/(kappa+1); kappa =
    ``concentration`` = 2 is an assumption (a broad spread: at 48 N both fully overcast and
    fully sunny days are common). Persistence: a Gaussian copula with latent AR(1)
    ``z_d = ar1*z_{d-1} + sqrt(1-ar1^2)*e_d``, ``z_0 = e_0`` (so z is stationary N(0,1)),
    ``sigma_d = BetaPPF(Phi(z_d))``. ``ar1`` = 0.4 is an assumption too: cloudy and sunny
    spells persist for a few days at a coast under passing weather systems, so a moderate
    positive lag-1 correlation, not a measured one.

    Returns:
        (sigma in [0, 1], z), both of the shape of ``e``.

    Raises:
        ConfigError: kappa or ar1 out of range (:func:`check_clouds`), m not in (0, 1).
    """
    from scipy import stats

    concentration, ar1 = check_clouds(concentration, ar1)
    e = np.asarray(e, dtype=float)
    m = np.asarray(mean_fraction, dtype=float)
    if not np.all((m > 0) & (m < 1)):
        raise ConfigError("sun.sunshine_mean", mean_fraction, "numbers in (0, 1)")
    z = np.empty_like(e)
    innov = np.sqrt(1.0 - ar1**2)
    z[..., 0] = e[..., 0]
    for d in range(1, e.shape[-1]):  # days is small (a window); the loop is vectorised over runs
        z[..., d] = ar1 * z[..., d - 1] + innov * e[..., d]
    sigma = stats.beta.ppf(stats.norm.cdf(z), m * concentration, (1.0 - m) * concentration)
    return np.clip(sigma, 0.0, 1.0), z


def clear_sky_factor(sunshine_fraction) -> np.ndarray:
    """Daily irradiation relative to a clear day, from Angström–Prescott.

    H/H0 = a + b*sigma, relative to a clear day (sigma = 1): ``(a + b*sigma) / (a + b)``; with
    the FAO-56 coefficients a = 0.25, b = 0.5 (:data:`ANGSTROM_A`, :data:`ANGSTROM_B`) it lies
    in [1/3, 1]. The clear-sky model stands in for the sigma = 1 day.

    Args:
        sunshine_fraction: sigma in [0, 1], any shape.

    Returns:
        Array of the same shape as ``sunshine_fraction``.
    """
    a, b = ANGSTROM_A, ANGSTROM_B
    return (a + b * np.asarray(sunshine_fraction, dtype=float)) / (a + b)


def harvest_power_w(trace: dict, factor_per_day, derate: float = 0.75) -> np.ndarray:
    """Harvested power per step: clear-sky power x derate x the day's cloudiness factor.

    Args:
        trace: a dict from :func:`replicate.models.solar_trace.clear_sky_trace` (``power_w``,
            ``day_index``, shape (n,)).
        factor_per_day: shape (days,) or (R, days), values >= 0 (from :func:`clear_sky_factor`).
        derate: system derate in (0, 1] (0.75, an assumption: the losses of a small off-grid
            panel system in the charge controller, to temperature, soiling and mismatch
            together, a quarter of the STC rating; ``node.derate``, checked by the buoy).

    Returns:
        Power in W, shape (n,) or (R, n).
    """
    power = np.asarray(trace["power_w"], dtype=float)
    return power * derate * np.asarray(factor_per_day, dtype=float)[..., trace["day_index"]]
