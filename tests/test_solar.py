"""Tests of the buoy's solar model: the clear-sky trace, its cache and the clouds (replicate.models.solar_*)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pvlib
import pytest

from replicate.errors import ConfigError
from replicate.models import solar_cache, solar_clouds, solar_trace

LORIENT = dict(latitude_deg=47.75, longitude_deg=-3.37)  # paper: deployment near Lorient


def _daily_wh(trace, step_min=30):
    """Energy per day (Wh), shape (days,)."""
    return np.bincount(trace["day_index"], weights=trace["power_w"] * step_min / 60.0)


# ------------------------------------------------------------------ clear-sky trace


def test_trace_shapes_and_types():
    t = solar_trace.clear_sky_trace(**LORIENT, start_date="2021-10-01", days=2, mounting="horizontal")
    n = 2 * 48
    assert set(t) == {"power_w", "dark_fraction", "day_index", "times"}
    assert all(v.shape == (n,) for v in t.values())
    assert t["day_index"].dtype == np.int64 and t["times"].dtype == np.int64
    np.testing.assert_array_equal(t["day_index"], np.repeat([0, 1], 48))
    # The window starts at local midnight and steps by 30 min.
    start = pd.to_datetime(t["times"][0], utc=True).tz_convert("Europe/Paris")
    assert (start.hour, start.minute, str(start.date())) == (0, 0, "2021-10-01")
    assert set(np.diff(t["times"])) == {30 * 60 * 10**9}
    assert np.all((t["dark_fraction"] >= 0) & (t["dark_fraction"] <= 1))


@pytest.mark.parametrize("mounting", list(solar_trace.MOUNTINGS))
def test_no_harvest_at_night(mounting):
    t = solar_trace.clear_sky_trace(**LORIENT, start_date="2021-04-01", days=2, mounting=mounting)
    night = t["dark_fraction"] == 1.0
    assert night.sum() > 30  # about 10 h of night per day in April
    assert np.all(t["power_w"][night] == 0.0)
    local = pd.to_datetime(t["times"], utc=True).tz_convert("Europe/Paris")
    near_midnight = (local.hour <= 2) | (local.hour >= 23)
    assert np.all(t["power_w"][near_midnight] == 0.0)
    assert np.all(t["dark_fraction"][near_midnight] == 1.0)
    assert np.all(t["power_w"] >= 0.0) and t["power_w"].max() > 0.0


@pytest.mark.parametrize("mounting", ["horizontal", "vertical_south", "vertical_opposed"])
def test_daily_energy_matches_fine_integral(mounting):
    """One day's energy equals a 1-minute integral of the same pvlib model within 2 %."""
    trace = solar_trace.clear_sky_trace(**LORIENT, start_date="2021-10-05", days=1, mounting=mounting)
    trace_wh = _daily_wh(trace)[0]
    # Independent integral: pvlib at 1-minute midpoints over the same local day.
    start = pd.Timestamp("2021-10-05", tz="Europe/Paris")
    times = pd.date_range(start + pd.Timedelta(seconds=30), periods=1440, freq="1min")
    site = pvlib.location.Location(47.75, -3.37, tz="Europe/Paris", altitude=0.0)
    sp = site.get_solarposition(times)
    cs = site.get_clearsky(times, model="ineichen", solar_position=sp)
    poa = sum(
        pvlib.irradiance.get_total_irradiance(
            tilt,
            az,
            sp["apparent_zenith"],
            sp["azimuth"],
            cs["dni"],
            cs["ghi"],
            cs["dhi"],
            albedo=solar_trace.SEA_ALBEDO,
            model="isotropic",
        )["poa_global"]
        .fillna(0.0)
        .clip(lower=0.0)
        for tilt, az in solar_trace.MOUNTINGS[mounting]
    )
    fine_wh = float((poa / 1000.0 * 10.0).sum() / 60.0)
    assert fine_wh > 10.0
    assert trace_wh == pytest.approx(fine_wh, rel=0.02)


@pytest.mark.parametrize(
    "mounting, expected_wh",
    # Facts sheet B: clear-sky daily energy of 2 x 10 Wp, no derate, 21 October days.
    [("horizontal", 72.0), ("tilted_south", 108.0), ("vertical_south", 98.0)],
)
def test_october_energy_plausible(mounting, expected_wh):
    t = solar_trace.clear_sky_trace(**LORIENT, start_date="2021-10-01", days=21, mounting=mounting)
    assert _daily_wh(t).mean() == pytest.approx(expected_wh, rel=0.10)


def test_april_energy_plausible():
    t = solar_trace.clear_sky_trace(**LORIENT, start_date="2021-04-01", days=21, mounting="horizontal")
    assert _daily_wh(t).mean() == pytest.approx(119.0, rel=0.10)  # facts sheet B


def test_peak_power_scales_and_beacon_threshold():
    kw = dict(**LORIENT, start_date="2021-10-01", days=1, mounting="horizontal")
    base = solar_trace.clear_sky_trace(**kw)
    double = solar_trace.clear_sky_trace(**kw, panel_peak_w=20.0)
    np.testing.assert_allclose(double["power_w"], 2 * base["power_w"])
    # Civil twilight: the beacon is on for less time than with a 0-deg threshold.
    twilight = solar_trace.clear_sky_trace(**kw, beacon_elevation_deg=-6.0)
    assert twilight["dark_fraction"].sum() < base["dark_fraction"].sum()


# ------------------------------------------------------------------ cache


def _kw(**over):
    return {**LORIENT, "start_date": "2021-10-01", "days": 2, "mounting": "horizontal", **over}


def _count_calls(monkeypatch):
    calls = []
    real = solar_trace.clear_sky_trace

    def counting(**kw):
        calls.append(kw)
        return real(**kw)

    monkeypatch.setattr(solar_trace, "clear_sky_trace", counting)
    return calls


def test_cache_reused_when_kwargs_match(tmp_path, monkeypatch):
    calls = _count_calls(monkeypatch)
    a = solar_cache.cached_clear_sky_trace(tmp_path, **_kw())
    # Same scenario spelled differently (int latitude, an explicit default): same entry.
    b = solar_cache.cached_clear_sky_trace(tmp_path, **_kw(latitude_deg=47.75, step_min=30))
    assert len(calls) == 1
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    key = solar_cache.cache_key(**_kw())
    assert len(key) == 16
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{key}.json", f"{key}.npz"]
    side = json.loads((tmp_path / f"{key}.json").read_text())
    assert side["kwargs"]["mounting"] == "horizontal"
    assert side["pvlib_version"] == pvlib.__version__


def test_cache_recomputed_when_kwargs_differ(tmp_path, monkeypatch):
    calls = _count_calls(monkeypatch)
    a = solar_cache.cached_clear_sky_trace(tmp_path, **_kw())
    b = solar_cache.cached_clear_sky_trace(tmp_path, **_kw(mounting="vertical_south"))
    assert len(calls) == 2
    assert not np.array_equal(a["power_w"], b["power_w"])
    assert len(list(tmp_path.glob("*.npz"))) == 2


def test_cache_recomputed_when_sidecar_mismatch_or_corrupt(tmp_path, monkeypatch):
    calls = _count_calls(monkeypatch)
    kw = _kw()
    ref = solar_cache.cached_clear_sky_trace(tmp_path, **kw)
    key = solar_cache.cache_key(**kw)
    side, npz = tmp_path / f"{key}.json", tmp_path / f"{key}.npz"

    # A sidecar from another pvlib version: recompute.
    meta = json.loads(side.read_text())
    side.write_text(json.dumps({**meta, "pvlib_version": "0.0.0"}))
    solar_cache.cached_clear_sky_trace(tmp_path, **kw)
    assert len(calls) == 2

    # A sidecar whose kwargs differ (e.g. a hash collision or a hand edit): recompute.
    side.write_text(json.dumps({**meta, "kwargs": {**meta["kwargs"], "days": 3}}))
    solar_cache.cached_clear_sky_trace(tmp_path, **kw)
    assert len(calls) == 3

    # A corrupted sidecar, then a truncated npz: recompute, and the result is still right.
    side.write_text("{not json")
    solar_cache.cached_clear_sky_trace(tmp_path, **kw)
    assert len(calls) == 4
    npz.write_bytes(npz.read_bytes()[:100])
    again = solar_cache.cached_clear_sky_trace(tmp_path, **kw)
    assert len(calls) == 5
    np.testing.assert_array_equal(again["power_w"], ref["power_w"])

    # Healthy again: reused, and no temp files are left behind.
    solar_cache.cached_clear_sky_trace(tmp_path, **kw)
    assert len(calls) == 5
    assert not list(tmp_path.glob("*.tmp"))


def test_cache_rejects_bad_input_before_writing(tmp_path):
    with pytest.raises(ConfigError, match="sun.mounting"):
        solar_cache.cached_clear_sky_trace(tmp_path, **_kw(mounting="roof"))
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------ cloudiness


def test_sunshine_hours_constant():
    assert len(solar_clouds.SUNSHINE_HOURS_PER_MONTH) == 12
    assert sum(solar_clouds.SUNSHINE_HOURS_PER_MONTH) == 1889


def test_mean_sunshine_fraction_lorient():
    april = solar_clouds.mean_sunshine_fraction(47.75, -3.37, 4)
    october = solar_clouds.mean_sunshine_fraction(47.75, -3.37, 10)
    # Day length near 48 N: about 13.7 h in April, 10.8 h in October.
    assert 13.3 < solar_clouds.mean_day_length_h(47.75, -3.37, 4) < 14.0
    assert 10.5 < solar_clouds.mean_day_length_h(47.75, -3.37, 10) < 11.2
    assert april == pytest.approx(185 / (30 * solar_clouds.mean_day_length_h(47.75, -3.37, 4)))
    assert 0.40 < april < 0.50 and 0.32 < october < 0.40


def test_daily_mean_sunshine_fraction_spans_months():
    m = solar_clouds.daily_mean_sunshine_fraction(47.75, -3.37, "2021-09-25", 10)
    assert m.shape == (10,)
    assert np.all(m[:6] == solar_clouds.mean_sunshine_fraction(47.75, -3.37, 9))
    assert np.all(m[6:] == solar_clouds.mean_sunshine_fraction(47.75, -3.37, 10))


@pytest.mark.parametrize("mean, ar1", [(0.36, 0.4), (0.45, 0.4), (0.2, 0.0)])
def test_sunshine_statistics_match_calibration(mean, ar1):
    n, kappa = 20_000, 2.0
    rng = np.random.default_rng(12345)
    sigma, z = solar_clouds.sunshine_from_normals(rng.standard_normal(n), mean, kappa, ar1)
    assert sigma.shape == z.shape == (n,)
    assert np.all((sigma >= 0) & (sigma <= 1))
    # Mean within 4 standard errors, with the effective n of an AR(1) series; |ar1| bounds
    # the lag-1 correlation of the transformed series, so this is conservative.
    var = mean * (1 - mean) / (kappa + 1)
    n_eff = n * (1 - ar1) / (1 + ar1)
    assert abs(sigma.mean() - mean) < 4 * np.sqrt(var / n_eff)
    assert sigma.var() == pytest.approx(var, rel=0.1)
    # The latent normals: standard normal with lag-1 autocorrelation ar1.
    r1 = np.corrcoef(z[:-1], z[1:])[0, 1]
    assert abs(r1 - ar1) < 4 * np.sqrt((1 - ar1**2) / n)
    assert abs(z.mean()) < 4 * np.sqrt(1 / n_eff) and z.std() == pytest.approx(1.0, abs=0.05)


def test_sunshine_batch_per_day_mean_and_reproducible():
    mean = np.r_[np.full(5, 0.45), np.full(5, 0.2)]
    a, _ = solar_clouds.sunshine_from_normals(np.random.default_rng(7).standard_normal((4000, 10)), mean, 2.0, 0.4)
    b, _ = solar_clouds.sunshine_from_normals(np.random.default_rng(7).standard_normal((4000, 10)), mean, 2.0, 0.4)
    assert a.shape == (4000, 10)
    np.testing.assert_array_equal(a, b)
    se = np.sqrt(0.45 * 0.55 / 3 / 4000)
    assert np.all(np.abs(a[:, :5].mean(axis=0) - 0.45) < 4 * se)
    assert np.all(np.abs(a[:, 5:].mean(axis=0) - 0.2) < 4 * se)


def test_clear_sky_factor_range():
    f = solar_clouds.clear_sky_factor(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(f, [1 / 3, 2 / 3, 1.0])


def test_harvest_power_batch():
    trace = solar_trace.clear_sky_trace(**LORIENT, start_date="2021-04-01", days=3, mounting="tilted_south")
    factor = np.array([[1.0, 0.5, 1 / 3], [0.4, 0.4, 0.4]])
    p = solar_clouds.harvest_power_w(trace, factor, derate=0.75)
    assert p.shape == (2, 3 * 48)
    np.testing.assert_allclose(p[0, :48], 0.75 * trace["power_w"][:48])
    np.testing.assert_allclose(p[0, 48:96], 0.375 * trace["power_w"][48:96])
    np.testing.assert_allclose(p[1], 0.3 * trace["power_w"])
    assert solar_clouds.harvest_power_w(trace, factor[0]).shape == (3 * 48,)


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "over, key",
    [
        ({"latitude_deg": 95}, "sun.latitude_deg"),
        ({"longitude_deg": -181.0}, "sun.longitude_deg"),
        ({"mounting": "roof"}, "sun.mounting"),
        ({"days": 0}, "sun.days"),
        ({"days": 400}, "sun.days"),
        ({"days": 2.5}, "sun.days"),
        ({"start_date": "2021-13-01"}, "sun.start_date"),
        ({"start_date": "yesterday"}, "sun.start_date"),
        ({"start_date": 20211001}, "sun.start_date"),
        ({"step_min": 7}, "sun.step_min"),
        ({"step_min": 30, "substep_min": 4}, "sun.step_min"),
        ({"substep_min": 0}, "sun.substep_min"),
        ({"panel_peak_w": -1.0}, "sun.panel_peak_w"),
    ],
)
def test_bad_input_raises_config_error(over, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as info:
        solar_trace.clear_sky_trace(**{**_kw(), **over})
    assert info.value.key == key


def test_bad_cloudiness_input():
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="sun.sunshine_mean"):
        solar_clouds.sunshine_from_normals(rng.standard_normal(5), 1.0, 2.0, 0.4)
    with pytest.raises(ConfigError, match="sun.cloud_ar1"):
        solar_clouds.sunshine_from_normals(rng.standard_normal(5), 0.4, 2.0, 1.0)
    with pytest.raises(ConfigError, match="sun.month"):
        solar_clouds.mean_sunshine_fraction(47.75, -3.37, 13)
