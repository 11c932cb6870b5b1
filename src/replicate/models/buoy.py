"""The solar marine buoy of the paper's Sections "Design of a piecewise reward function" and
"Continuous reward function" (R6, R7): a 21-day deployment near Lorient, France.

Every ``decision_period_min`` (30 min, paper) the agent picks a measurement frequency. Each
measurement powers the anemometer, the barometric sensor and the MCU for ``measurement_s``
and the radio for ``radio_tx_s``; between measurements the node sleeps. The beacon flashes
(500 ms every 4 s, paper) while the sun is down. Two 10 Wp panels (paper) harvest the
clear-sky power of :mod:`replicate.models.solar_trace` scaled by a sampled daily cloudiness
(:mod:`replicate.models.solar_clouds`).

Energy is in Wh; the battery's capacity is ``capacity_ah`` at ``voltage_v`` (3S Li-ion,
11.1 V, an assumption). The state is the battery's state of charge in ``n_battery_bins``
equal bins (the paper implies the battery level is the state but gives no discretisation);
the default 8 bins put bin edges on R6's bands at 25, 50 and 75 %. With ``day_night_state``
the state also says whether the sun is down at the decision (:meth:`Buoy.state_of`): the
first ``n_battery_bins`` states are the bins with the sun up, the next ones with it down.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from replicate import seeding
from replicate.errors import ConfigError, check_in_range, check_int, check_positive
from replicate.models import solar_cache, solar_clouds, solar_trace
from replicate.models.battery import Battery
from replicate.models.node import NodeDefaults, numbers
from replicate.models.quantities import Quantity, StepQuantities
from replicate.params import param

#: What :meth:`Buoy.step` gives a reward, per decision.
STEP_QUANTITIES = StepQuantities(
    "buoy",
    (
        Quantity(
            "perf",
            "",
            "Fs = f / max f, the action's normalised measurement frequency, times the fraction of "
            "the decision's load the battery supplied, in [0, 1]",
        ),
        Quantity("frequency_per_h", "1/h", "f, the action's measurements per hour"),
        Quantity("battery_before", "", "B before the decision: the state of charge, in [0, 1]"),
        Quantity("battery_after", "", "B after the decision (the B of R6 and R7), in [0, 1]"),
        Quantity("consumed_wh", "Wh", "the energy the buoy drew during the decision (sensors, MCU, radio, beacon)"),
        Quantity("harvested_wh", "Wh", "the energy the panels delivered during the decision"),
        Quantity("capacity_wh", "Wh", "the battery's capacity"),
    ),
)


@dataclass(frozen=True)
class Buoy(NodeDefaults):
    """Parameters of the buoy (a :class:`~replicate.models.node.Node`).

    Each field's meaning, unit and source (the paper, a datasheet, climate normals or an
    assumption and its reason) is in its metadata, written once; ``docs/config.md`` and the
    report's parameter table are generated from it (:func:`replicate.params.parameters`).
    """

    capacity_ah: float = param(
        5.2,
        unit="Ah",
        doc="battery capacity",
        source='paper: "5200 mA/h" in its component table, read as mAh; 3.2 Ah in the second experiment',
    )
    voltage_v: float = param(
        11.1,
        unit="V",
        doc="nominal battery voltage",
        source="assumption: 3S Li-ion (2 x 2600 mAh or 1 x 3200 mAh cells in series give the paper's two capacities)",
    )
    initial_soc: float = param(1.0, unit="1", doc="state of charge at deployment", source="assumption: deployed full")
    frequencies_per_h: Tuple[float, ...] = param(
        (2.0, 5.0, 10.0, 24.0, 55.0),
        unit="1/h",
        doc="measurement frequency of each action",
        source="assumption: 2 to 55 per hour in roughly geometric "
        "steps (the paper gives none); 55/h at 65 s each keeps "
        "the sensors on 99 % of the time",
    )
    measurement_s: float = param(
        65.0,
        unit="s",
        doc="sensors and MCU on per measurement",
        source="assumption: 5 s barometer start-up (R.M. Young 61302V manual, same "
        "family as the 61302L) plus a 60 s averaging window",
    )
    anemometer_w: float = param(
        0.66,
        unit="W",
        doc="anemometer power while measuring",
        source="Gill WindMaster manual 1561-PS-0001: 55 mA at 12 V; the HS model's "
        "power is not published (assumption: the same)",
    )
    barometer_w: float = param(
        0.084, unit="W", doc="barometric sensor power while measuring", source="R.M. Young 61302L manual: 7 mA at 12 V"
    )
    mcu_w: float = param(
        0.132,
        unit="W",
        doc="MCU power while measuring",
        source="STM32F4-class Cortex-M4 datasheet: about 40 mA running at 3.3 V (lower end)",
    )
    radio_w: float = param(
        0.080, unit="W", doc="radio power while transmitting", source="CC1000 datasheet: TX 26.7 mA at 3 V, +10 dBm"
    )
    radio_tx_s: float = param(
        1.0, unit="s", doc="radio on per measurement", source="assumption: 1 s to wake, send and acknowledge"
    )
    sleep_w: float = param(
        2.0e-5,
        unit="W",
        doc="power with everything asleep",
        source="STM32F4 and CC1000 datasheets: MCU standby and radio sleep, a few uA",
    )
    beacon_w: float = param(
        0.2125,
        unit="W",
        doc="mean beacon power while dark",
        source="paper: flashes 500 ms every 4 s (12.5 % duty); assumption: 1.7 W while "
        "lit, the power of a typical small marine LED beacon at 12 V (the paper "
        "names no model)",
    )
    decision_period_min: int = param(
        30, unit="min", doc="the agent acts every decision_period_min", source="paper: a new action every 30 min"
    )
    days: int = param(21, unit="d", doc="deployment length", source="paper: 21 days (24 for Figure 8)")
    n_battery_bins: int = param(
        8,
        unit="",
        doc="state-of-charge bins of the state",
        source="assumption: 12.5 % bins put edges on R6's bands (25/50/75 %); the paper gives no discretisation",
    )
    day_night_state: bool = param(
        False,
        unit="",
        doc="the state is the battery bin and whether the sun is down "
        "at the decision (dark for more than half of the decision's step): "
        "2 x n_battery_bins states",
        source="assumption: the paper never defines the buoy's state; the battery "
        "bin alone is the default, this tests a state that sees the "
        "coming night (issue 10, item 2)",
    )
    latitude_deg: float = param(47.75, unit="deg", doc="latitude", source='paper: "near Lorient"')
    longitude_deg: float = param(-3.37, unit="deg", doc="longitude", source='paper: "near Lorient"')
    start_date: str = param(
        "2021-10-01",
        doc="first day of the window (UTC)",
        source="assumption: autumn, when the highest load exceeds the harvest (the paper gives no date)",
    )
    mounting: str = param(
        "vertical_opposed",
        doc="panel mounting, a key of replicate.models.solar_trace.MOUNTINGS",
        source="assumption: two vertical panels back-to-back (east/west) on the mast",
    )
    panel_peak_w: float = param(10.0, unit="W", doc="peak power of each of the two panels", source="paper: 2 x 10 W")
    derate: float = param(
        0.75,
        unit="1",
        doc="harvest derate: charge controller, temperature, soiling, mismatch",
        source="assumption: a typical small-PV system derate",
    )
    albedo: float = param(0.08, unit="1", doc="sea-surface albedo", source="Payne 1972 (J Atmos Sci): about 0.08")
    cloud_concentration: float = param(
        2.0,
        unit="",
        doc="kappa of the daily sunshine-fraction Beta law",
        source="assumption: a broad spread of daily sunshine fractions",
    )
    cloud_ar1: float = param(
        0.4,
        unit="",
        doc="day-to-day AR(1) persistence of cloudiness",
        source="assumption: persistence of cloudiness from day to day is real; "
        "an AR(1) coefficient near 0.4 is a fair guess",
    )
    beacon_elevation_deg: float = param(
        0.0,
        unit="deg",
        doc="the beacon is on while the sun is below this",
        source="paper: the beacon flashes when brightness is low; assumption: below the horizon",
    )
    cache_dir: Optional[str] = param(None, doc="where the clear-sky trace is cached (null: not cached)")

    @functools.cached_property
    def battery(self) -> Battery:
        """The battery model (capacity in Wh); not a field, so configs can be built on this class."""
        return Battery(self.capacity_wh, self.initial_soc, "node.capacity_ah")

    name = "buoy"
    step_quantities = STEP_QUANTITIES  #: what :meth:`step` gives a reward
    #: The logs :func:`replicate.engine.simulate` records unless asked for others: the ones the
    #: experiments read.
    default_log = ("unmet_wh", "harvest_wh", "delivered_wh")
    #: An action moves the battery, hence the state: value iteration on the bin-level MDP.
    optimum = "value_iteration"
    action_label = "measurements/h"

    def __post_init__(self):
        check_positive("node.capacity_ah", self.capacity_ah)
        check_positive("node.voltage_v", self.voltage_v)
        self.battery  # noqa: B018 (a cached property: building it) validates the capacity and initial state of charge
        f = self.frequencies_per_h
        if not (numbers(f) and 2 <= len(f) <= 12 and all(x > 0 for x in f) and list(f) == sorted(set(f))):
            raise ConfigError("node.frequencies_per_h", f, "2 to 12 increasing frequencies > 0 per hour")
        for key in (
            "measurement_s",
            "anemometer_w",
            "barometer_w",
            "mcu_w",
            "radio_w",
            "radio_tx_s",
            "sleep_w",
            "beacon_w",
        ):
            check_positive(f"node.{key}", getattr(self, key), strict=False)
        if max(f) * self.measurement_s > 3600:  # the radio sends while the next sample runs
            raise ConfigError("node.frequencies_per_h", list(f), "frequencies whose measurements fit in an hour")
        check_int("node.decision_period_min", self.decision_period_min, minimum=1)
        if 1440 % self.decision_period_min:
            raise ConfigError("node.decision_period_min", self.decision_period_min, "a divisor of 1440")
        check_int("node.n_battery_bins", self.n_battery_bins, minimum=1)
        if not isinstance(self.day_night_state, bool):
            raise ConfigError("node.day_night_state", self.day_night_state, "true or false")
        check_in_range("node.derate", self.derate, 1e-9, 1.0)
        # Validate the sun's and the clouds' keys now (a bad date, days or ar1 fails before anything runs),
        # naming them as the buoy's config does.
        try:
            solar_trace.validate_trace_args(**self.trace_kwargs())
            solar_clouds.check_clouds(self.cloud_concentration, self.cloud_ar1)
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
        return self.n_battery_bins * (2 if self.day_night_state else 1)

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
        sensors = (self.anemometer_w + self.barometer_w + self.mcu_w) * self.measurement_s
        active = sensors + self.radio_w * self.radio_tx_s
        asleep = self.sleep_w * (self.measurement_s + self.radio_tx_s)
        return (active - asleep) / 3600

    def load_wh(self, action, dark_fraction):
        """Energy drawn over one decision by ``action`` with the beacon on ``dark_fraction``."""
        f, h = np.asarray(self.frequencies_per_h)[action], self.step_h
        return f * h * self.measurement_wh + self.sleep_w * h + self.beacon_w * h * dark_fraction

    def fs(self, action):
        """Fs, the normalised measurement frequency of ``action``: f / max f, in (0, 1]."""
        return np.asarray(self.frequencies_per_h)[action] / max(self.frequencies_per_h)

    def bin_of(self, soc) -> np.ndarray:
        """State index of a state of charge in [0, 1]: equal bins, the last one closed."""
        return np.minimum((np.asarray(soc) * self.n_battery_bins).astype(np.int64), self.n_battery_bins - 1)

    def state_of(self, soc, dark_fraction) -> np.ndarray:
        """State index of a state of charge in [0, 1] at a decision whose step is dark for
        ``dark_fraction`` of its length (both broadcast): the battery bin, plus
        ``n_battery_bins`` when ``day_night_state`` and the sun is down (dark_fraction > 0.5).
        :meth:`observe` and the planner's next state (:mod:`replicate.planning`) both use it."""
        bins = self.bin_of(soc)
        return bins + self.n_battery_bins * (np.asarray(dark_fraction) > 0.5) if self.day_night_state else bins

    def state_labels(self) -> list[str]:
        S = self.n_states
        return [f"{100 * s / S:g}-{100 * (s + 1) / S:g} %" for s in range(S)]

    def describe_actions(self) -> dict:
        actions = np.arange(self.n_actions)
        return {"frequency_per_h": np.asarray(self.frequencies_per_h), "fs": self.fs(actions).astype(float)}

    @property
    def state_groups(self) -> int:
        """Blocks of consecutive states each ordered by battery bin: 2 with day/night, else 1."""
        return self.n_states // self.n_battery_bins

    # --- environment -------------------------------------------------------------------------
    def trace_kwargs(self) -> dict:
        keys = ("latitude_deg", "longitude_deg", "start_date", "days", "mounting", "panel_peak_w")
        keys += ("decision_period_min", "beacon_elevation_deg", "albedo")  # the trace's step_min is the decision
        return {k.replace("decision_period_min", "step_min"): getattr(self, k) for k in keys}

    def clear_sky(self) -> dict:
        """The clear-sky trace of the window, from the cache if one is configured."""
        if self.cache_dir is None:
            return solar_trace.clear_sky_trace(**self.trace_kwargs())
        return solar_cache.cached_clear_sky_trace(self.cache_dir, **self.trace_kwargs())

    def sample_environment(self, seed: int, runs) -> BuoyEnvironment:
        """Sample each run's daily cloudiness from its environment stream.

        The clear-sky trace is the same for every run; one more step is appended (a copy of the
        first) so that every array has the batched engine's T + 1 columns.
        """
        trace = self.clear_sky()
        mean = solar_clouds.daily_mean_sunshine_fraction(
            self.latitude_deg, self.longitude_deg, self.start_date, self.days
        )
        # Each run's normals from its own stream; the Beta transform once for all runs.
        normals = np.stack(
            [seeding.stream(seed, int(run), seeding.ENVIRONMENT).standard_normal(self.days) for run in runs]
        )
        sunshine, _ = solar_clouds.sunshine_from_normals(normals, mean, self.cloud_concentration, self.cloud_ar1)
        factor = solar_clouds.clear_sky_factor(sunshine)
        power = solar_clouds.harvest_power_w(trace, factor, self.derate)
        harvest = np.concatenate([power, power[:, :1]], axis=1) * self.step_h
        dark = np.append(trace["dark_fraction"], trace["dark_fraction"][0])
        return BuoyEnvironment(harvest_wh=harvest, dark_fraction=dark)

    # --- dynamics ----------------------------------------------------------------------------
    def observe(self, env, t, charge, rows):
        """State at decision ``t``: the bin of the state of charge (and, with
        ``day_night_state``, whether the sun is down): :meth:`state_of`."""
        return self.state_of(np.asarray(charge) / self.capacity_wh, env.dark_fraction[t])

    def step(self, env: BuoyEnvironment, t, action, charge, rows):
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
        cap = self.capacity_wh
        # Only the measurements the battery could power count: an empty buoy measures nothing.
        powered = np.where(load > 0, out.delivered / np.where(load > 0, load, 1.0), 1.0)
        quantities = STEP_QUANTITIES.of(
            perf=self.fs(action) * powered,
            frequency_per_h=np.asarray(self.frequencies_per_h)[action],
            battery_before=before / cap,
            battery_after=out.charge / cap,
            consumed_wh=out.delivered,
            harvested_wh=harvest,
            capacity_wh=cap,
        )
        return out.charge, quantities, log

    def prepare_runs(self, env: BuoyEnvironment) -> tuple:
        """(:func:`replicate.compiled.buoy_runs`, its node arguments): the environment, each
        decision's load per action (:meth:`load_wh`, elementwise as :meth:`step`), Fs and f per
        action, the sizes and the capacity."""
        from replicate import compiled

        actions = np.arange(self.n_actions)
        dark = np.asarray(env.dark_fraction, dtype=float)
        load = self.load_wh(actions[None, :], dark[: self.n_steps, None])  # (T, A)
        fs, frequency = np.asarray(self.fs(actions), dtype=float), np.asarray(self.frequencies_per_h, dtype=float)
        sizes = (self.n_battery_bins, self.day_night_state, self.n_steps, float(self.capacity_wh))
        return compiled.buoy_runs, (env.harvest_wh, dark, load, fs, frequency, *sizes)

    def model_compiled(self, env: BuoyEnvironment, soc, reward, slots, counts, sums, checks) -> None:
        """The planner's counts and one reward's sums on its grid of states of charge ``soc``
        (bins, C), compiled (:func:`replicate.compiled.buoy_model`); the numbers of :meth:`step`
        on the grid (:func:`replicate.planning.estimate_models`)."""
        from replicate import compiled

        compiled.buoy_model(self.prepare_runs(env)[1], soc, reward, slots, counts, sums, checks)


@dataclass(frozen=True)
class BuoyEnvironment:
    """Sampled weather, one row per run; steps are decisions (one extra at the end)."""

    harvest_wh: np.ndarray  #: harvested energy per step, shape (R, T + 1)
    dark_fraction: np.ndarray  #: beacon-on fraction per step, shape (T + 1,)
