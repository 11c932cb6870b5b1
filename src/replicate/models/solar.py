"""Solar harvest of the marine buoy: clear-sky power from pvlib, scaled by sampled cloudiness.

The buoy of the paper (Rioual et al. 2021, 21-day deployment near Lorient, about 47.75 N,
3.37 W) carries two 10 Wp panels. The paper gives neither irradiance data nor the panel
geometry, so the harvest is modelled in two layers (facts sheet, section B):

1. :func:`clear_sky_trace`: the clear-sky DC power of the panels at every 30-min step of the
   window, from pvlib (solar position, Ineichen clear sky with pvlib's bundled Linke
   turbidity table, isotropic transposition to each panel's plane). It is deterministic and
   is cached on disk by :func:`cached_clear_sky_trace`.
2. Cloudiness: a daily relative sunshine duration ``sigma_d`` is sampled from a Beta
   distribution whose mean is calibrated to the Météo-France sunshine normals
   (:func:`mean_sunshine_fraction`, :func:`sample_sunshine_fraction`), and turned into a
   daily factor on the clear-sky power with the Angström–Prescott relation
   (:func:`clear_sky_factor`). :func:`harvest_power_w` combines both with a derate.

Simplification (documented, deliberate): a cloudy day scales the whole day's clear-sky power by
one factor, beam and diffuse together, with the clear-sky daily shape kept. This keeps the
daily energy right on average but ignores that a cloudy sky is more diffuse, which favours
horizontal panels over vertical ones compared with the clear-sky ratios.
"""

from __future__ import annotations

import calendar
import datetime as _dt
import hashlib
import inspect
import json
import os
import tempfile
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
import pvlib
from scipy import stats

from replicate.errors import ConfigError, check_choice, check_in_range, check_int, check_positive

#: Panel geometry per mounting: one (tilt_deg, azimuth_deg) per 10 Wp panel; azimuth in
#: pvlib's convention (degrees clockwise from north, 180 = south). The paper does not give the
#: geometry (facts sheet B: "the panel geometry ... [is] the project's own choice").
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

#: Normal monthly sunshine duration in hours, January..December, at Vannes-Séné (the nearest
#: Météo-France station with published sunshine normals to Lorient), normals 1981-2010
#: (facts sheet, section B). Sum: 1889 h.
SUNSHINE_HOURS_PER_MONTH = (71, 97, 141, 185, 183, 239, 239, 220, 202, 122, 95, 95)

#: Angström–Prescott coefficients H/H0 = a + b*sigma: the FAO-56 default values (Allen et al.
#: 1998, eq. 35) when no local calibration exists, as used in facts sheet B.
ANGSTROM_A, ANGSTROM_B = 0.25, 0.5

#: Solar elevation of sunrise/sunset: the geometric centre of the sun 0.833 deg below the
#: horizon (0.567 deg standard refraction + 0.267 deg semi-diameter), the convention of
#: almanac day lengths, which is what relative sunshine duration is referred to.
SUNRISE_ELEVATION_DEG = -0.833

_TRACE_KEYS = ("power_w", "dark_fraction", "day_index", "times")
#: Bump when the content of a cached trace changes for the same kwargs.
_CACHE_FORMAT = 1


# --------------------------------------------------------------------------------------------
# Clear-sky trace
# --------------------------------------------------------------------------------------------


def _validate_trace_args(
    latitude_deg,
    longitude_deg,
    start_date,
    days,
    mounting,
    panel_peak_w,
    step_min,
    substep_min,
    altitude_m,
    beacon_elevation_deg,
    albedo,
) -> dict:
    """Check the arguments of :func:`clear_sky_trace`; return them normalised (floats as float).

    Normalising makes ``latitude_deg=47`` and ``47.0`` the same cache key.
    """
    out = {
        "latitude_deg": check_in_range("sun.latitude_deg", latitude_deg, -90.0, 90.0),
        "longitude_deg": check_in_range("sun.longitude_deg", longitude_deg, -180.0, 180.0),
    }
    if not isinstance(start_date, str):
        raise ConfigError("sun.start_date", start_date, "an ISO date string such as '2021-10-01'")
    try:
        _dt.date.fromisoformat(start_date)
    except ValueError:
        raise ConfigError("sun.start_date", start_date, "an ISO date string such as '2021-10-01'") from None
    if len(start_date) != 10:
        # fromisoformat also accepts '20211001'; keep one spelling so the cache key is unique.
        raise ConfigError("sun.start_date", start_date, "an ISO date string YYYY-MM-DD")
    out["start_date"] = start_date
    # At most one year: the window is a deployment, not a climatology, and a longer one would
    # repeat seasons (and make a cached trace needlessly large).
    out["days"] = check_int("sun.days", days, minimum=1)
    if out["days"] > 365:
        raise ConfigError("sun.days", days, "an integer in [1, 365]")
    out["mounting"] = check_choice("sun.mounting", mounting, tuple(MOUNTINGS))
    out["panel_peak_w"] = check_positive("sun.panel_peak_w", panel_peak_w)
    sub = check_int("sun.substep_min", substep_min, minimum=1)
    step = check_int("sun.step_min", step_min, minimum=1)
    if 1440 % step != 0 or step % sub != 0:
        raise ConfigError(
            "sun.step_min", step_min, f"a divisor of 1440 that is a multiple of sun.substep_min={sub}"
        )
    out["step_min"], out["substep_min"] = step, sub
    out["altitude_m"] = check_in_range("sun.altitude_m", altitude_m, -500.0, 9000.0)
    out["beacon_elevation_deg"] = check_in_range("sun.beacon_elevation_deg", beacon_elevation_deg, -90.0, 90.0)
    out["albedo"] = check_in_range("sun.albedo", albedo, 0.0, 1.0)
    return out


def _window_start_ns(start_date: str) -> int:
    """UTC nanoseconds of local midnight (Europe/Paris) of ``start_date``.

    Local midnight always exists in Europe/Paris (the DST changes happen at 02:00/03:00).
    ``as_unit("ns")`` because pandas 3 infers a coarser resolution from a date string.
    """
    ts = pd.Timestamp(start_date).tz_localize(TIMEZONE).tz_convert("UTC").as_unit("ns")
    return int(ts.value)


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
    or other derate: the derate is applied in :func:`harvest_power_w`).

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
    a = _validate_trace_args(
        latitude_deg, longitude_deg, start_date, days, mounting, panel_peak_w, step_min,
        substep_min, altitude_m, beacon_elevation_deg, albedo,
    )
    steps_per_day = 1440 // a["step_min"]
    n_steps = a["days"] * steps_per_day
    n_sub = a["step_min"] // a["substep_min"]
    minute_ns = 60 * 10**9
    start_ns = _window_start_ns(a["start_date"])
    step_starts = start_ns + np.arange(n_steps, dtype=np.int64) * (a["step_min"] * minute_ns)
    # Sub-step midpoints, shape (n_steps, n_sub) flattened row-major: step k's sub-steps are
    # contiguous, so a reshape back gives the per-step mean.
    offsets = ((np.arange(n_sub) + 0.5) * a["substep_min"] * minute_ns).astype(np.int64)
    mid_ns = (step_starts[:, None] + offsets[None, :]).ravel()
    times = pd.DatetimeIndex(pd.to_datetime(mid_ns, utc=True)).tz_convert(TIMEZONE)

    poa_sum, apparent_elevation = _poa_global_sum(
        times, a["latitude_deg"], a["longitude_deg"], a["altitude_m"], MOUNTINGS[a["mounting"]], a["albedo"]
    )
    power = poa_sum / 1000.0 * a["panel_peak_w"]
    dark = (apparent_elevation < a["beacon_elevation_deg"]).astype(float)
    return {
        "power_w": power.reshape(n_steps, n_sub).mean(axis=1),
        "dark_fraction": dark.reshape(n_steps, n_sub).mean(axis=1),
        "day_index": np.arange(n_steps, dtype=np.int64) // steps_per_day,
        "times": step_starts,
    }


#: Signature taken once, so the cache's defaults are those of the real function.
_TRACE_SIGNATURE = inspect.signature(clear_sky_trace)


def _poa_global_sum(times, latitude_deg, longitude_deg, altitude_m, panels, albedo):
    """Sum over ``panels`` of the plane-of-array global irradiance (W/m2) at ``times``.

    Also returns the apparent solar elevation (deg). Both are numpy arrays of len(times).
    Shared by :func:`clear_sky_trace` and the tests' independent fine-grid integral.
    """
    site = pvlib.location.Location(latitude_deg, longitude_deg, tz=TIMEZONE, altitude=altitude_m)
    solpos = site.get_solarposition(times)
    # The Linke turbidity comes from pvlib's bundled monthly climatology (lookup_linke_turbidity,
    # interpolated to the day of year); no measured data are used.
    clear = site.get_clearsky(times, model="ineichen", solar_position=solpos)
    total = np.zeros(len(times))
    for tilt_deg, azimuth_deg in panels:
        poa = pvlib.irradiance.get_total_irradiance(
            surface_tilt=tilt_deg,
            surface_azimuth=azimuth_deg,
            solar_zenith=solpos["apparent_zenith"],
            solar_azimuth=solpos["azimuth"],
            dni=clear["dni"],
            ghi=clear["ghi"],
            dhi=clear["dhi"],
            albedo=albedo,
            model="isotropic",
        )
        # Night and sun-behind-panel give 0 (pvlib clips the beam); NaN guard for safety.
        total += np.nan_to_num(poa["poa_global"].to_numpy(dtype=float), nan=0.0).clip(min=0.0)
    return total, solpos["apparent_elevation"].to_numpy(dtype=float)


# --------------------------------------------------------------------------------------------
# Cache
# --------------------------------------------------------------------------------------------


def _canonical_kwargs(kwargs: dict) -> dict:
    """All arguments of :func:`clear_sky_trace`, defaults filled in, validated and normalised."""
    try:
        bound = _TRACE_SIGNATURE.bind(**kwargs)
    except TypeError as exc:
        raise ConfigError("sun", sorted(kwargs), f"the arguments of clear_sky_trace ({exc})") from None
    bound.apply_defaults()
    return _validate_trace_args(**bound.arguments)


def _cache_meta(canonical: dict) -> dict:
    return {"kwargs": canonical, "pvlib_version": pvlib.__version__, "format": _CACHE_FORMAT}


def cache_key(**kwargs) -> str:
    """First 16 hex digits of the SHA-256 of the canonical JSON of the (normalised) kwargs."""
    return _key_of(_canonical_kwargs(kwargs))


def _key_of(canonical: dict) -> str:
    text = json.dumps(canonical, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _atomic_write(path: Path, write) -> None:
    """Write ``path`` through a temp file in the same directory and ``os.replace``.

    ``os.replace`` is atomic on one file system, so readers see the old file or the new one,
    never a half-written one; an interrupted write leaves only a ``*.tmp`` file behind.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        mask = os.umask(0)  # mkstemp gives 0600; the cache follows the umask like any file
        os.umask(mask)
        os.fchmod(fd, 0o666 & ~mask)
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _load_cached(npz_path: Path, json_path: Path, meta: dict, canonical: dict):
    """The cached trace if both files exist, agree with ``meta`` and are well formed, else None."""
    try:
        with open(json_path, encoding="utf-8") as fh:
            if json.load(fh) != meta:
                return None
        with np.load(npz_path, allow_pickle=False) as data:
            # The npz carries its own copy of the metadata: it must match too, so an npz from
            # another pvlib version paired with a fresh sidecar is not taken.
            if json.loads(str(data["meta_json"])) != meta:
                return None
            trace = {k: np.array(data[k]) for k in _TRACE_KEYS}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None  # missing, truncated or corrupted: recompute
    n = canonical["days"] * 1440 // canonical["step_min"]
    if any(v.shape != (n,) for v in trace.values()):
        return None
    return trace


def cached_clear_sky_trace(cache_dir, **kwargs) -> dict[str, np.ndarray]:
    """:func:`clear_sky_trace` computed once per scenario and stored under ``cache_dir``.

    Files: ``<key>.npz`` (the arrays plus a copy of the metadata) and ``<key>.json`` (the
    sidecar: the full, normalised kwargs, the pvlib version and a format number), where
    ``key`` is :func:`cache_key`. A cached trace is reused only if the sidecar and the npz's
    metadata both equal the request and the arrays have the right shape; otherwise it is
    recomputed and rewritten atomically.

    Args:
        cache_dir: directory, created if missing (e.g. ``data/cache/solar``).
        **kwargs: the arguments of :func:`clear_sky_trace`.

    Returns:
        The trace dict, as :func:`clear_sky_trace`.
    """
    canonical = _canonical_kwargs(kwargs)
    meta = _cache_meta(canonical)
    key = _key_of(canonical)
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    npz_path, json_path = cache_dir / f"{key}.npz", cache_dir / f"{key}.json"

    trace = _load_cached(npz_path, json_path, meta, canonical)
    if trace is not None:
        return trace
    trace = clear_sky_trace(**canonical)
    meta_json = json.dumps(meta, sort_keys=True)
    # The npz first, then the sidecar: a crash in between leaves a sidecar that does not
    # match the npz's own metadata (or none), which the next call treats as a miss.
    _atomic_write(npz_path, lambda fh: np.savez(fh, meta_json=np.array(meta_json), **trace))
    _atomic_write(json_path, lambda fh: fh.write(meta_json.encode("utf-8")))
    return trace


# --------------------------------------------------------------------------------------------
# Cloudiness
# --------------------------------------------------------------------------------------------


@lru_cache(maxsize=256)
def mean_day_length_h(latitude_deg: float, longitude_deg: float, month: int, year: int = 2021) -> float:
    """Mean astronomical day length (hours) of ``month`` at the site.

    Counted on a 1-minute grid over the month (UTC) as the time the sun's geometric centre is
    above :data:`SUNRISE_ELEVATION_DEG`. ``year`` defaults to 2021 (the non-leap year of the
    default windows); the year changes the result by seconds.
    """
    start = pd.Timestamp(year=year, month=month, day=1, tz="UTC")
    n_days = calendar.monthrange(year, month)[1]
    times = pd.date_range(start, periods=n_days * 1440, freq="1min")
    # Grid points are minute *midpoints*: each counts for the minute around it.
    times = times + pd.Timedelta(seconds=30)
    # nrel_numpy SPA; the geometric ("elevation") not the apparent elevation: the -0.833 deg
    # threshold already includes the standard refraction.
    elev = pvlib.solarposition.get_solarposition(times, latitude_deg, longitude_deg)["elevation"]
    minutes_up = int((elev.to_numpy() > SUNRISE_ELEVATION_DEG).sum())
    return minutes_up / 60.0 / n_days


def mean_sunshine_fraction(latitude_deg: float, longitude_deg: float, month: int) -> float:
    """Normal relative sunshine duration of ``month``: normal hours / astronomical hours.

    ``SUNSHINE_HOURS_PER_MONTH[month-1] / (days_in_month * mean_day_length_h)``, with the
    Vannes 1981-2010 normals and a non-leap year (2021). Lorient: about 0.46 in April, 0.36 in
    October.

    Args:
        latitude_deg, longitude_deg: site, deg.
        month: 1..12.

    Returns:
        The fraction, in (0, 1).
    """
    lat = check_in_range("sun.latitude_deg", latitude_deg, -90.0, 90.0)
    lon = check_in_range("sun.longitude_deg", longitude_deg, -180.0, 180.0)
    month = check_int("sun.month", month, minimum=1)
    if month > 12:
        raise ConfigError("sun.month", month, "an integer in [1, 12]")
    n_days = calendar.monthrange(2021, month)[1]
    possible_h = n_days * mean_day_length_h(lat, lon, month)
    if possible_h <= 0:
        raise ConfigError("sun.latitude_deg", latitude_deg, "a site where the sun rises in this month")
    return min(SUNSHINE_HOURS_PER_MONTH[month - 1] / possible_h, 1.0)


def daily_mean_sunshine_fraction(latitude_deg: float, longitude_deg: float, start_date: str, days: int) -> np.ndarray:
    """Per-day calibration target: :func:`mean_sunshine_fraction` of each day's month.

    For a window spanning two months. Returns shape (days,).
    """
    start = _validate_trace_args(
        latitude_deg, longitude_deg, start_date, days, "horizontal", 10.0, 30, 5, 0.0, 0.0, SEA_ALBEDO
    )
    first = _dt.date.fromisoformat(start["start_date"])
    months = [(first + _dt.timedelta(days=d)).month for d in range(start["days"])]
    by_month = {m: mean_sunshine_fraction(latitude_deg, longitude_deg, m) for m in set(months)}
    return np.array([by_month[m] for m in months])


def sample_sunshine_fraction(
    rng: np.random.Generator,
    mean_fraction,
    days: int,
    concentration: float = 2.0,
    ar1: float = 0.4,
    runs: int | None = None,
    return_latent: bool = False,
):
    """Sample daily relative sunshine durations sigma_d with day-to-day persistence.

    Marginal: Beta(alpha = m*kappa, beta = (1-m)*kappa), mean m = ``mean_fraction``,
    variance m(1-m)/(kappa+1). kappa = 2 is an assumption (a broad spread: at 48 N both fully
    overcast and fully sunny days are common). Persistence: a Gaussian copula with latent AR(1)
    ``z_d = ar1*z_{d-1} + sqrt(1-ar1^2)*e_d``, ``z_0 ~ N(0,1)`` (so z is stationary N(0,1)),
    ``sigma_d = BetaPPF(Phi(z_d))``; facts sheet B: AR(1) near 0.4 is "a fair assumption".

    Args:
        rng: the generator all randomness comes from.
        mean_fraction: m in (0, 1), scalar or shape (days,) (a window spanning two months).
        days: number of days, >= 1.
        concentration: kappa > 0.
        ar1: lag-1 correlation of the latent normals, in (-1, 1).
        runs: None for one series of shape (days,), or R for a batch of shape (R, days).
        return_latent: also return the latent normals z (same shape).

    Returns:
        sigma of shape (days,) or (R, days), in [0, 1]; with ``return_latent``, (sigma, z).
    """
    days = check_int("sun.days", days, minimum=1)
    kappa = check_positive("sun.cloud_concentration", concentration)
    ar1 = check_in_range("sun.cloud_ar1", ar1, -1.0, 1.0)
    if abs(ar1) == 1.0:
        raise ConfigError("sun.cloud_ar1", ar1, "a number in (-1, 1)")
    m = np.broadcast_to(np.asarray(mean_fraction, dtype=float), (days,))
    if not np.all((m > 0) & (m < 1)):
        raise ConfigError("sun.sunshine_mean", mean_fraction, "numbers in (0, 1)")
    shape = (days,) if runs is None else (check_int("sun.runs", runs, minimum=1), days)
    sigma, z = sunshine_from_normals(rng.standard_normal(shape), m, kappa, ar1)
    return (sigma, z) if return_latent else sigma


def sunshine_from_normals(e, mean_fraction, concentration: float, ar1: float):
    """The transform behind :func:`sample_sunshine_fraction`, from its standard normals ``e``
    (shape (..., days)): latent AR(1) ``z``, then ``sigma = BetaPPF(Phi(z))``. Elementwise in
    the runs, so many runs' normals, each drawn from its own stream, go through in one call.

    Returns:
        (sigma, z), both of the shape of ``e``.
    """
    e = np.asarray(e, dtype=float)
    m = np.asarray(mean_fraction, dtype=float)
    z = np.empty_like(e)
    innov = np.sqrt(1.0 - ar1**2)
    z[..., 0] = e[..., 0]
    for d in range(1, e.shape[-1]):  # days is small (a window); the loop is vectorised over runs
        z[..., d] = ar1 * z[..., d - 1] + innov * e[..., d]
    sigma = stats.beta.ppf(stats.norm.cdf(z), m * concentration, (1.0 - m) * concentration)
    return np.clip(sigma, 0.0, 1.0), z


def clear_sky_factor(sunshine_fraction, a: float = ANGSTROM_A, b: float = ANGSTROM_B) -> np.ndarray:
    """Daily irradiation relative to a clear day, from Angström–Prescott.

    H/H0 = a + b*sigma, relative to a clear day (sigma = 1): ``(a + b*sigma) / (a + b)``; with
    a = 0.25, b = 0.5 it lies in [1/3, 1]. The clear-sky model stands in for the sigma = 1 day.

    Args:
        sunshine_fraction: sigma in [0, 1], any shape.
        a, b: Angström–Prescott coefficients (FAO-56 defaults), a >= 0, b > 0.

    Returns:
        Array of the same shape as ``sunshine_fraction``.
    """
    a = check_positive("sun.angstrom_a", a, strict=False)
    b = check_positive("sun.angstrom_b", b)
    s = np.asarray(sunshine_fraction, dtype=float)
    if not np.all((s >= 0) & (s <= 1)):
        raise ConfigError("sun.sunshine_fraction", "array", "numbers in [0, 1]")
    return (a + b * s) / (a + b)


def harvest_power_w(trace: dict, factor_per_day, derate: float = 0.75) -> np.ndarray:
    """Harvested power per step: clear-sky power x derate x the day's cloudiness factor.

    Args:
        trace: a dict from :func:`clear_sky_trace` (``power_w``, ``day_index``, shape (n,)).
        factor_per_day: shape (days,) or (R, days), values >= 0 (from :func:`clear_sky_factor`).
        derate: system derate in (0, 1] (0.75: facts sheet B's figure, for the charge
            controller, temperature, soiling and mismatch together).

    Returns:
        Power in W, shape (n,) or (R, n).
    """
    derate = check_positive("sun.derate", derate)
    if derate > 1.0:
        raise ConfigError("sun.derate", derate, "a number in (0, 1]")
    power = np.asarray(trace["power_w"], dtype=float)
    day_index = np.asarray(trace["day_index"])
    factor = np.asarray(factor_per_day, dtype=float)
    n_days = int(day_index.max()) + 1 if day_index.size else 0
    if factor.ndim not in (1, 2) or factor.shape[-1] != n_days:
        raise ConfigError("sun.factor_per_day", factor.shape, f"shape (days,) or (R, days) with days={n_days}")
    if np.any(factor < 0) or not np.all(np.isfinite(factor)):
        raise ConfigError("sun.factor_per_day", "array", "finite numbers >= 0")
    return power * derate * factor[..., day_index]
