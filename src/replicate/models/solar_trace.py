"""The clear-sky trace of the buoy's panels: pvlib's solar position and clear sky, on each panel.

The buoy of the paper (Rioual et al. 2021, 21-day deployment near Lorient, about 47.75 N,
3.37 W) carries two 10 Wp panels. The paper gives neither irradiance data nor the panel
geometry. :func:`clear_sky_trace` gives the clear-sky DC power of the panels at every step of
the window from pvlib (solar position by NREL's SPA, Ineichen clear sky with pvlib's bundled
Linke turbidity table, isotropic transposition to each panel's plane): deterministic, so
computed once per scenario (:mod:`replicate.models.solar_cache`). The day-to-day cloudiness
that scales it is :mod:`replicate.models.solar_clouds`.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import inspect
from functools import lru_cache

import numpy as np

from replicate.errors import ConfigError, check_choice, check_in_range, check_int, check_positive

#: Panel geometry per mounting: one (tilt_deg, azimuth_deg) per 10 Wp panel; azimuth in
#: pvlib's convention (degrees clockwise from north, 180 = south). The paper does not give the
#: geometry, so the mountings are this replication's own choices (an assumption; the
#: learning-time sensitivity experiment runs all four).
#: ``vertical_opposed`` is two vertical panels back-to-back on the mast, facing east and west:
#: a buoy's mast panels do not all face south, and a buoy swings on its mooring.
MOUNTINGS: dict[str, tuple[tuple[float, float], ...]] = {
    "horizontal": ((0.0, 180.0), (0.0, 180.0)),
    "tilted_south": ((30.0, 180.0), (30.0, 180.0)),
    "vertical_south": ((90.0, 180.0), (90.0, 180.0)),
    "vertical_opposed": ((90.0, 90.0), (90.0, 270.0)),
}

#: Local time zone of the deployment (Lorient, France); the window starts at local midnight.
TIMEZONE = "Europe/Paris"

#: Albedo of the sea surface under the panels. pvlib's default 0.25 is for land (grass,
#: soil); open water reflects much less: about 0.06 with a high sun, rising towards 0.1 and
#: more at the low sun elevations of spring and autumn at 48 N (Payne 1972, J. Atmos. Sci. 29,
#: 959). 0.08 sits in the middle of that range. Only tilted and vertical panels see the ground,
#: and for a vertical panel the reflected part is albedo/2 of GHI, so the choice moves the
#: vertical mountings' energy by a few percent (0.25 would add about 8 % of GHI).
SEA_ALBEDO = 0.08

#: The arrays of a trace (see :func:`clear_sky_trace`).
TRACE_KEYS = ("power_w", "dark_fraction", "day_index", "times")


def _check_start_date(start_date) -> str:
    # fromisoformat also reads '20211001': one spelling keeps the cache key unique
    with contextlib.suppress(ValueError):
        if isinstance(start_date, str) and len(start_date) == 10 and _dt.date.fromisoformat(start_date):
            return start_date
    raise ConfigError("sun.start_date", start_date, "an ISO date 'YYYY-MM-DD' such as '2021-10-01'")


def _check_days(days) -> int:
    # a deployment, not a climatology: a longer window would repeat seasons
    if check_int("sun.days", days, minimum=1) > 365:
        raise ConfigError("sun.days", days, "an integer in [1, 365]")
    return days


#: One check per argument of :func:`clear_sky_trace`, in the order they are checked.
_CHECKS = {
    "latitude_deg": lambda v: check_in_range("sun.latitude_deg", v, -90.0, 90.0),
    "longitude_deg": lambda v: check_in_range("sun.longitude_deg", v, -180.0, 180.0),
    "start_date": _check_start_date,
    "days": _check_days,
    "mounting": lambda v: check_choice("sun.mounting", v, tuple(MOUNTINGS)),
    "panel_peak_w": lambda v: check_positive("sun.panel_peak_w", v),
    "substep_min": lambda v: check_int("sun.substep_min", v, minimum=1),
    "step_min": lambda v: check_int("sun.step_min", v, minimum=1),
    "altitude_m": lambda v: check_in_range("sun.altitude_m", v, -500.0, 9000.0),
    "beacon_elevation_deg": lambda v: check_in_range("sun.beacon_elevation_deg", v, -90.0, 90.0),
    "albedo": lambda v: check_in_range("sun.albedo", v, 0.0, 1.0),
}


def validate_trace_args(**kwargs) -> dict:
    """Every argument of :func:`clear_sky_trace`, given by keyword with its defaults filled in,
    checked and normalised: floats as float, so that ``latitude_deg=47`` and ``47.0`` are the
    same cache key.

    Raises:
        ConfigError: on the first invalid argument (keys ``sun.latitude_deg``, ...), or a
            keyword missing or not an argument of :func:`clear_sky_trace` (key ``sun``).
    """
    defaults = {k: p.default for k, p in TRACE_SIGNATURE.parameters.items() if p.default is not p.empty}
    given = {**defaults, **kwargs}
    if given.keys() != _CHECKS.keys():
        raise ConfigError(
            "sun", sorted(given.keys() ^ _CHECKS.keys()), "the arguments of clear_sky_trace: " + ", ".join(_CHECKS)
        )
    out = {name: check(given[name]) for name, check in _CHECKS.items()}
    if 1440 % out["step_min"] or out["step_min"] % out["substep_min"]:
        raise ConfigError(
            "sun.step_min",
            given["step_min"],
            f"a divisor of 1440 that is a multiple of sun.substep_min={out['substep_min']}",
        )
    return out


def clear_sky_trace(
    latitude_deg: float,
    longitude_deg: float,
    start_date: str,
    days: int,
    mounting: str,
    panel_peak_w: float = 10.0,
    step_min: int = 30,
    substep_min: int = 5,
    altitude_m: float = 0.0,
    beacon_elevation_deg: float = 0.0,
    albedo: float = SEA_ALBEDO,
) -> dict[str, np.ndarray]:
    """Clear-sky DC power of the buoy's panels over a window of ``days`` days.

    The window starts at local midnight (Europe/Paris) of ``start_date`` and is cut into
    ``n = days * 1440 / step_min`` steps of fixed length. Steps are fixed absolute intervals, so
    after a daylight-saving change inside the window the wall-clock time of a step shifts by an
    hour; ``day_index`` counts 24-h blocks from the start. Power is averaged over each step with
    the midpoint rule on ``substep_min`` sub-steps (sun position at the sub-step midpoints).

    Model: pvlib solar position (NREL SPA, 12 degC refraction), Ineichen clear sky with the
    Linke turbidity of pvlib's bundled monthly table, isotropic sky transposition onto each
    panel's plane (tilt, azimuth from :data:`MOUNTINGS`) with ground albedo ``albedo``, then
    ``P = POA / 1000 W/m2 * panel_peak_w`` summed over the panels (STC rating, no temperature
    or other derate: :func:`replicate.models.solar_clouds.harvest_power_w` applies it).

    Args:
        latitude_deg: site latitude in [-90, 90] deg (Lorient: 47.75).
        longitude_deg: site longitude in [-180, 180] deg, east positive (Lorient: -3.37).
        start_date: ISO date 'YYYY-MM-DD' of the first day.
        days: window length in days, integer in [1, 365].
        mounting: a key of :data:`MOUNTINGS`.
        panel_peak_w: peak power of each panel in Wp (paper: 2 x 10 W).
        step_min: step length in minutes, a divisor of 1440 (paper: a new action every 30 min).
        substep_min: integration sub-step in minutes; ``step_min`` must be a multiple of it.
        altitude_m: site altitude (sea level: 0), used by the clear-sky model.
        beacon_elevation_deg: the beacon flashes while the apparent solar elevation is below
            this (0: between sunset and sunrise; e.g. -6 for civil twilight).
        albedo: ground (sea) albedo, in [0, 1]; see :data:`SEA_ALBEDO`.

    Returns:
        dict of numpy arrays, each of shape (n,):
        ``power_w`` (float, W, mean over the step of the summed panel power, >= 0),
        ``dark_fraction`` (float in [0, 1], fraction of the step with the sun below
        ``beacon_elevation_deg``), ``day_index`` (int64, 0..days-1), ``times`` (int64, UTC
        nanoseconds of each step's start; ``pd.to_datetime(times, utc=True)`` restores them).

    Raises:
        ConfigError: on any invalid argument (keys ``sun.latitude_deg``, ``sun.mounting``, ...).
    """
    a = validate_trace_args(**locals())  # every argument, by keyword
    return {name: values.copy() for name, values in _compute_trace(tuple(sorted(a.items()))).items()}


@lru_cache(maxsize=64)  # a pure function of its arguments: computed once per process (a few kB each)
def _compute_trace(key: tuple) -> dict[str, np.ndarray]:
    """:func:`clear_sky_trace` of its normalised arguments, as sorted (name, value) pairs."""
    import pandas as pd
    import pvlib

    a = dict(key)
    steps_per_day = 1440 // a["step_min"]
    n_steps = a["days"] * steps_per_day
    n_sub = a["step_min"] // a["substep_min"]
    minute_ns = 60 * 10**9
    # local midnight (it always exists in Europe/Paris); as_unit: pandas 3 infers a coarser unit
    start_ns = pd.Timestamp(a["start_date"]).tz_localize(TIMEZONE).tz_convert("UTC").as_unit("ns").value
    step_starts = start_ns + np.arange(n_steps, dtype=np.int64) * (a["step_min"] * minute_ns)
    # sub-step midpoints, (n_steps, n_sub) flattened row-major: a reshape back gives the step means
    offsets = ((np.arange(n_sub) + 0.5) * a["substep_min"] * minute_ns).astype(np.int64)
    mid_ns = (step_starts[:, None] + offsets[None, :]).ravel()
    times = pd.DatetimeIndex(pd.to_datetime(mid_ns, utc=True)).tz_convert(TIMEZONE)

    site = pvlib.location.Location(a["latitude_deg"], a["longitude_deg"], tz=TIMEZONE, altitude=a["altitude_m"])
    solpos = site.get_solarposition(times)
    # Linke turbidity from pvlib's bundled monthly climatology: no measured data
    clear = site.get_clearsky(times, model="ineichen", solar_position=solpos)
    sun = (solpos["apparent_zenith"], solpos["azimuth"], clear["dni"], clear["ghi"], clear["dhi"])
    poa_sum = np.zeros(len(times))
    for tilt_deg, azimuth_deg in MOUNTINGS[a["mounting"]]:
        poa = pvlib.irradiance.get_total_irradiance(tilt_deg, azimuth_deg, *sun, albedo=a["albedo"], model="isotropic")
        # night and sun behind the panel give 0 (pvlib clips the beam)
        poa_sum += np.nan_to_num(poa["poa_global"].to_numpy(dtype=float), nan=0.0).clip(min=0.0)
    power = poa_sum / 1000.0 * a["panel_peak_w"]
    dark = (solpos["apparent_elevation"].to_numpy(dtype=float) < a["beacon_elevation_deg"]).astype(float)
    return {
        "power_w": power.reshape(n_steps, n_sub).mean(axis=1),
        "dark_fraction": dark.reshape(n_steps, n_sub).mean(axis=1),
        "day_index": np.arange(n_steps, dtype=np.int64) // steps_per_day,
        "times": step_starts,
    }


#: The signature of :func:`clear_sky_trace`, whose defaults the cache fills in.
TRACE_SIGNATURE = inspect.signature(clear_sky_trace)
