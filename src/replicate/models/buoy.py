"""The solar marine buoy of the paper's Sections "Design of a piecewise reward function" and
"Continuous reward function" (R6, R7): a 21-day deployment near Lorient, France.

Every ``decision_period_min`` (30 min, paper) the agent picks a measurement frequency. Each
measurement powers the anemometer, the barometric sensor and the MCU for ``measurement_s``
and the radio for ``radio_tx_s``; between measurements the node sleeps. The beacon flashes
(500 ms every 4 s, paper) while the sun is down. Two 10 Wp panels (paper) harvest the
clear-sky power of :mod:`replicate.models.solar` scaled by a sampled daily cloudiness.

Energy is in Wh; the battery's capacity is ``capacity_ah`` at ``voltage_v`` (3S Li-ion,
11.1 V, an assumption). The state is the battery's state of charge in ``n_battery_bins``
equal bins (the paper implies the battery level is the state but gives no discretisation);
the default 8 bins put bin edges on R6's bands at 25, 50 and 75 %.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from replicate import seeding
from replicate.errors import ConfigError, check_in_range, check_int, check_positive
from replicate.models import solar
from replicate.models.battery import Battery


@dataclass(frozen=True)
class Buoy:
    """Parameters of the buoy; each has its source in the report's parameter table.

    Args:
        capacity_ah: battery capacity (paper: 5.2 Ah; 3.2 Ah in the second experiment).
        voltage_v: nominal battery voltage (assumption: 3S Li-ion, 11.1 V).
        initial_soc: state of charge at deployment (assumption: full).
        frequencies_per_h: measurement frequency of each action, per hour (assumption: 2 to 55
            in roughly geometric steps; 55/h at 65 s each keeps the sensors on 99 % of the time).
        measurement_s: sensors and MCU on per measurement (assumption: 5 s barometer start-up,
            61302V manual, plus a 60 s averaging window).
        anemometer_w: Gill WindMaster, 55 mA at 12 V (manual 1561-PS-0001; HS: assumption).
        barometer_w: R.M. Young 61302L, 7 mA at 12 V (manual).
        mcu_w: Cortex-M4 running, 40 mA at 3.3 V (STM32F4-class datasheet, lower end).
        radio_w: CC1000 transmitting, 26.7 mA at 3 V, +10 dBm (datasheet).
        radio_tx_s: radio on per measurement (assumption: 1 s to wake, send and acknowledge).
        sleep_w: everything asleep: MCU standby and radio sleep, a few uA (datasheets).
        beacon_w: beacon power while dark: 1.7 W at 12.5 % duty (500 ms per 4 s, paper).
        decision_period_min: an action every 30 min (paper).
        days: deployment length (paper: 21 days; 24 for Figure 8).
        n_battery_bins: state-of-charge bins of the state (assumption).
        latitude_deg, longitude_deg: Lorient (paper: "near Lorient").
        start_date: first day of the window (assumption: autumn, 1 October; see the report).
        mounting: panel mounting, a key of :data:`replicate.models.solar.MOUNTINGS`
            (assumption: ``vertical_opposed``, two vertical panels back-to-back on the mast).
        panel_peak_w: each panel's peak power (paper: 2 x 10 W).
        derate: harvest derate (facts sheet: 0.75).
        albedo: sea albedo (Payne 1972: about 0.08).
        cloud_concentration: kappa of the daily sunshine-fraction Beta law (assumption: 2).
        cloud_ar1: day-to-day persistence of cloudiness (facts sheet: about 0.4).
        beacon_elevation_deg: the beacon is on while the sun is below this elevation (0).
        cache_dir: where the clear-sky trace is cached (None: not cached).
    """

    capacity_ah: float = 5.2
    voltage_v: float = 11.1
    initial_soc: float = 1.0
    frequencies_per_h: tuple = (2.0, 5.0, 10.0, 24.0, 55.0)
    measurement_s: float = 65.0
    anemometer_w: float = 0.66
    barometer_w: float = 0.084
    mcu_w: float = 0.132
    radio_w: float = 0.080
    radio_tx_s: float = 1.0
    sleep_w: float = 2.0e-5
    beacon_w: float = 0.2125
    decision_period_min: int = 30
    days: int = 21
    n_battery_bins: int = 8
    latitude_deg: float = 47.75
    longitude_deg: float = -3.37
    start_date: str = "2021-10-01"
    mounting: str = "vertical_opposed"
    panel_peak_w: float = 10.0
    derate: float = 0.75
    albedo: float = 0.08
    cloud_concentration: float = 2.0
    cloud_ar1: float = 0.4
    beacon_elevation_deg: float = 0.0
    cache_dir: str | None = None
    battery: Battery = field(init=False, repr=False, compare=False)
    #: The logs :func:`replicate.engine.simulate` records unless asked for others: the ones the
    #: experiments read.
    default_log = ("unmet_wh", "harvest_wh")

    def __post_init__(self):
        check_positive("node.capacity_ah", self.capacity_ah)
        check_positive("node.voltage_v", self.voltage_v)
        object.__setattr__(self, "battery", Battery(self.capacity_wh, self.initial_soc, "node.capacity_ah"))
        f = self.frequencies_per_h
        if (not isinstance(f, (list, tuple)) or not 2 <= len(f) <= 12
                or any(not isinstance(x, (int, float)) or isinstance(x, bool) or x <= 0 for x in f)
                or list(f) != sorted(set(f))):
            raise ConfigError("node.frequencies_per_h", f, "2 to 12 increasing frequencies > 0 per hour")
        for key in ("measurement_s", "anemometer_w", "barometer_w", "mcu_w", "radio_w", "radio_tx_s", "sleep_w",
                    "beacon_w"):
            check_positive(f"node.{key}", getattr(self, key), strict=False)
        if max(f) * self.measurement_s > 3600:  # the radio sends while the next sample runs
            raise ConfigError("node.frequencies_per_h", list(f), "frequencies whose measurements fit in an hour")
        check_int("node.decision_period_min", self.decision_period_min, minimum=1)
        if 1440 % self.decision_period_min:
            raise ConfigError("node.decision_period_min", self.decision_period_min, "a divisor of 1440")
        check_int("node.days", self.days, minimum=1)
        if self.days > 365:
            raise ConfigError("node.days", self.days, "an integer in [1, 365]")
        check_int("node.n_battery_bins", self.n_battery_bins, minimum=1)
        check_in_range("node.derate", self.derate, 1e-9, 1.0)
        # Validate the sun's keys now (a bad date or mounting fails before anything runs),
        # naming them as the buoy's config does.
        try:
            solar._validate_trace_args(self.latitude_deg, self.longitude_deg, self.start_date, self.days,
                                       self.mounting, self.panel_peak_w, self.decision_period_min, 5, 0.0,
                                       self.beacon_elevation_deg, self.albedo)
        except ConfigError as exc:
            name = exc.key.split(".", 1)[-1].replace("step_min", "decision_period_min")
            raise ConfigError(f"node.{name}", exc.value, exc.allowed) from None

    # --- sizes -------------------------------------------------------------------------------
    @property
    def capacity_wh(self) -> float:
        return self.capacity_ah * self.voltage_v

    @property
    def capacity(self) -> float:
        return self.capacity_wh

    @property
    def n_states(self) -> int:
        return self.n_battery_bins

    @property
    def n_actions(self) -> int:
        return len(self.frequencies_per_h)

    @property
    def n_steps(self) -> int:
        return self.days * 1440 // self.decision_period_min

    @property
    def step_h(self) -> float:
        return self.decision_period_min / 60

    @property
    def measurement_wh(self) -> float:
        """Energy of one measurement: sensors and MCU for measurement_s, radio for radio_tx_s."""
        active = (self.anemometer_w + self.barometer_w + self.mcu_w) * self.measurement_s + self.radio_w * self.radio_tx_s
        asleep = self.sleep_w * (self.measurement_s + self.radio_tx_s)
        return (active - asleep) / 3600

    def load_wh(self, action, dark_fraction):
        """Energy drawn over one decision by ``action`` with the beacon on ``dark_fraction``."""
        f = np.asarray(self.frequencies_per_h)[action]
        return f * self.step_h * self.measurement_wh + self.sleep_w * self.step_h + self.beacon_w * self.step_h * dark_fraction

    def fs(self, action):
        """Fs, the normalised measurement frequency of ``action``: f / max f, in (0, 1]."""
        return np.asarray(self.frequencies_per_h)[action] / max(self.frequencies_per_h)

    def bin_of(self, soc) -> np.ndarray:
        """State index of a state of charge in [0, 1]: equal bins, the last one closed."""
        return np.minimum((np.asarray(soc) * self.n_battery_bins).astype(np.int64), self.n_battery_bins - 1)

    # --- environment -------------------------------------------------------------------------
    def trace_kwargs(self) -> dict:
        return dict(latitude_deg=self.latitude_deg, longitude_deg=self.longitude_deg, start_date=self.start_date,
                    days=self.days, mounting=self.mounting, panel_peak_w=self.panel_peak_w,
                    step_min=self.decision_period_min, beacon_elevation_deg=self.beacon_elevation_deg,
                    albedo=self.albedo)

    def clear_sky(self) -> dict:
        """The clear-sky trace of the window, from the cache if one is configured."""
        if self.cache_dir is None:
            return solar.clear_sky_trace(**self.trace_kwargs())
        return solar.cached_clear_sky_trace(self.cache_dir, **self.trace_kwargs())

    def sample_environment(self, seed: int, runs) -> "BuoyEnvironment":
        """Sample each run's daily cloudiness from its environment stream.

        The clear-sky trace is the same for every run; one more step is appended (a copy of the
        first) so that every array has the batched engine's T + 1 columns.
        """
        trace = self.clear_sky()
        mean = solar.daily_mean_sunshine_fraction(self.latitude_deg, self.longitude_deg, self.start_date, self.days)
        # Each run's normals from its own stream; the Beta transform once for all runs.
        normals = np.stack([seeding.stream(seed, int(run), seeding.ENVIRONMENT).standard_normal(self.days)
                            for run in runs])
        sunshine, _ = solar.sunshine_from_normals(normals, mean, self.cloud_concentration, self.cloud_ar1)
        factor = solar.clear_sky_factor(sunshine)
        power = solar.harvest_power_w(trace, factor, self.derate)
        harvest = np.concatenate([power, power[:, :1]], axis=1) * self.step_h
        dark = np.append(trace["dark_fraction"], trace["dark_fraction"][0])
        return BuoyEnvironment(harvest_wh=harvest, dark_fraction=dark, sunshine_fraction=sunshine,
                               clear_sky_power_w=np.asarray(trace["power_w"]), times=np.asarray(trace["times"]))

    # --- dynamics ----------------------------------------------------------------------------
    def observe(self, env, t, charge, rows):
        """State at decision ``t``: the bin of the state of charge."""
        return self.bin_of(np.asarray(charge) / self.capacity_wh)

    def step(self, env: "BuoyEnvironment", t, action, charge, rows):
        """Apply measurement frequency ``action`` during decision ``t``; everything broadcasts.

        Returns:
            (charge after in Wh, reward quantities, log with ``delivered_wh``, ``wasted_wh``,
            ``unmet_wh`` and ``harvest_wh``).
        """
        harvest = env.harvest_wh[rows, t]
        load = self.load_wh(action, env.dark_fraction[t])
        before = np.asarray(charge, dtype=float)
        out = self.battery.step(before, harvest, load)
        log = {"delivered_wh": out.delivered, "wasted_wh": out.wasted, "unmet_wh": out.unmet, "harvest_wh": harvest}
        return out.charge, self._quantities(action, load, harvest, before, out.charge, out.delivered), log

    def prepare_compiled(self, env: "BuoyEnvironment") -> SimpleNamespace:
        """What :meth:`step_compiled` reads: the environment with a time-major copy of the harvest."""
        return SimpleNamespace(env=env, harvest_wh_by_time=np.ascontiguousarray(env.harvest_wh.T))

    def step_compiled(self, env: SimpleNamespace, t: int, action, charge, rows):
        """:meth:`step` for one decision ``t`` of a batch (action, charge, rows of shape (B,)),
        the battery step compiled (:func:`replicate.compiled.battery_substeps`); same numbers.
        ``env`` is :meth:`prepare_compiled`'s."""
        from replicate import compiled

        B = len(action)
        load_by_action = self.load_wh(np.arange(self.n_actions), env.env.dark_fraction[t])
        before = np.asarray(charge, dtype=float)
        c, consumed, harvested = np.empty(B), np.empty(B), np.empty(B)
        delivered, wasted, unmet = np.empty((B, 1)), np.empty((B, 1)), np.empty((B, 1))
        compiled.battery_substeps(env.harvest_wh_by_time, rows, t, load_by_action, action, before, self.capacity_wh, c,
                                  delivered, wasted, unmet, consumed, harvested)
        harvest = env.harvest_wh_by_time[t][rows]
        log = {"delivered_wh": delivered[:, 0], "wasted_wh": wasted[:, 0], "unmet_wh": unmet[:, 0],
               "harvest_wh": harvest}
        return c, self._quantities(action, load_by_action[action], harvest, before, c, delivered[:, 0]), log

    def _quantities(self, action, load, harvest, before, after, delivered) -> dict:
        cap = self.capacity_wh
        # Only the measurements the battery could power count: an empty buoy measures nothing.
        powered = np.where(load > 0, delivered / np.where(load > 0, load, 1.0), 1.0)
        return {
            "perf": self.fs(action) * powered,
            "frequency_per_h": np.asarray(self.frequencies_per_h)[action],
            "battery_before": before / cap,
            "battery_after": after / cap,
            "consumed_wh": delivered,
            "harvested_wh": harvest,
            "capacity_wh": cap,
        }


@dataclass(frozen=True)
class BuoyEnvironment:
    """Sampled weather, one row per run; steps are decisions (one extra at the end)."""

    harvest_wh: np.ndarray  #: harvested energy per step, shape (R, T + 1)
    dark_fraction: np.ndarray  #: beacon-on fraction per step, shape (T + 1,)
    sunshine_fraction: np.ndarray  #: sampled daily relative sunshine duration, shape (R, days)
    clear_sky_power_w: np.ndarray  #: clear-sky panel power per step, shape (T,)
    times: np.ndarray  #: UTC start of each step, int64 ns, shape (T,)
