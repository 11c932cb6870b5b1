"""An example node, a sensor whose battery a sinusoidal harvest charges: the walk-through of
``docs/new_node.md``. It touches no file of the package; ``conf/node/sine.yaml`` beside it
makes it ``node=sine`` on the command line.

Every ``decision_period_min`` the node picks a duty level, the power its sensing draws
(``action_power_mw``). The harvest is a sine of period ``period_h`` clipped at zero (it
harvests during the first half of each period, nothing during the second), its crest in each
period ``peak_harvest_mw`` times a factor drawn uniformly in [``amplitude_min``, 1] from the
run's environment stream. The state is the battery's state of charge in ``n_battery_bins``
equal bins, and whether the harvest is off (the "dark" half): ``2 x n_battery_bins`` states,
the first ones with the harvest on. Charge is in mWh. Two rewards for it close the file.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from replicate import seeding
from replicate.errors import ConfigError, check_in_range, check_int, check_positive
from replicate.models.battery import Battery
from replicate.models.node import NodeDefaults
from replicate.models.quantities import Quantity, StepQuantities
from replicate.params import param

#: What :meth:`SineNode.step` gives a reward, per decision.
STEP_QUANTITIES = StepQuantities(
    "sine node",
    (
        Quantity("perf", "", "the action's power over the largest, times the fraction of its load supplied, in [0, 1]"),
        Quantity("battery_before", "", "state of charge before the decision, in [0, 1]"),
        Quantity("battery_after", "", "state of charge after the decision, in [0, 1]"),
        Quantity("consumed_mwh", "mWh", "the energy the node drew during the decision"),
        Quantity("harvested_mwh", "mWh", "the energy the harvest delivered during the decision"),
    ),
)

_EXAMPLE = "assumption: an example's round number"


@dataclass(frozen=True)
class SineEnvironment:
    """One row per run; steps are decisions, one extra at the end (the engine reads T + 1)."""

    harvest_mwh: np.ndarray  #: harvested energy per step, shape (R, T + 1)
    dark_fraction: np.ndarray  #: fraction of each step without harvest, shape (T + 1,)


@dataclass(frozen=True)
class SineNode(NodeDefaults):
    """A battery charged by a sinusoidal harvest (a :class:`~replicate.models.node.Node`)."""

    capacity_mwh: float = param(20.0, unit="mWh", doc="battery capacity", source=_EXAMPLE)
    initial_soc: float = param(1.0, unit="1", doc="state of charge at deployment", source=_EXAMPLE)
    action_power_mw: tuple[float, ...] = param(
        (0.25, 0.5, 1.0, 2.0), unit="mW", doc="power drawn by each action", source=_EXAMPLE
    )
    peak_harvest_mw: float = param(4.0, unit="mW", doc="harvested power at the crest", source=_EXAMPLE)
    period_h: float = param(24.0, unit="h", doc="period of the harvest's sine", source=_EXAMPLE)
    amplitude_min: float = param(0.3, unit="1", doc="lowest crest, as a fraction of the peak", source=_EXAMPLE)
    decision_period_min: int = param(60, unit="min", doc="the agent acts every decision_period_min", source=_EXAMPLE)
    days: int = param(7, unit="d", doc="deployment length", source=_EXAMPLE)
    n_battery_bins: int = param(4, doc="state-of-charge bins of the state", source=_EXAMPLE)

    name = "sine"
    default_log = ("unmet_mwh",)
    #: An action moves the battery, hence the state: value iteration on the bin-level MDP
    #: (replicate.planning), which reads bin_of, state_of and the environment's dark_fraction.
    optimum = "value_iteration"
    action_label = "power (mW)"

    def __post_init__(self):
        self.battery  # noqa: B018 (a cached property: building it) checks capacity_mwh and initial_soc
        p = self.action_power_mw
        if not isinstance(p, (list, tuple)) or len(p) < 2 or not all(isinstance(x, (int, float)) and x > 0 for x in p):
            raise ConfigError("node.action_power_mw", p, "at least two powers > 0, in mW")
        check_positive("node.peak_harvest_mw", self.peak_harvest_mw, strict=False)
        check_positive("node.period_h", self.period_h)
        check_in_range("node.amplitude_min", self.amplitude_min, 0.0, 1.0)
        check_int("node.decision_period_min", self.decision_period_min, minimum=1)
        check_int("node.days", self.days, minimum=1)
        check_int("node.n_battery_bins", self.n_battery_bins, minimum=1)

    @functools.cached_property
    def battery(self) -> Battery:
        return Battery(self.capacity_mwh, self.initial_soc, "node.capacity_mwh")

    # --- sizes and names -------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return 2 * self.n_battery_bins

    @property
    def n_actions(self) -> int:
        return len(self.action_power_mw)

    @property
    def n_steps(self) -> int:
        return self.days * 1440 // self.decision_period_min

    @property
    def step_h(self) -> float:
        return self.decision_period_min / 60

    @property
    def capacity(self) -> float:
        return self.capacity_mwh

    @property
    def step_quantities(self) -> StepQuantities:
        return STEP_QUANTITIES

    def state_labels(self) -> list[str]:
        n = self.n_battery_bins
        bins = [f"{100 * b / n:g}-{100 * (b + 1) / n:g} %" for b in range(n)]
        return [f"{b}, harvesting" for b in bins] + [f"{b}, dark" for b in bins]

    def describe_actions(self) -> dict:
        return {"power_mw": np.asarray(self.action_power_mw)}

    def bin_of(self, soc) -> np.ndarray:
        """Battery bin of a state of charge in [0, 1]: equal bins, the last one closed."""
        return np.minimum((np.asarray(soc) * self.n_battery_bins).astype(np.int64), self.n_battery_bins - 1)

    def state_of(self, soc, dark_fraction) -> np.ndarray:
        """State of a state of charge at a step dark for ``dark_fraction`` of its length."""
        return self.bin_of(soc) + self.n_battery_bins * (np.asarray(dark_fraction) > 0.5)

    # --- environment and dynamics ------------------------------------------------------------
    def sample_environment(self, seed: int, runs) -> SineEnvironment:
        """Each run's crest factors from its own environment stream; the sine itself is shared."""
        T, sub = self.n_steps, 12  # the sine averaged over 12 points of each step
        t_h = (np.arange((T + 1) * sub) + 0.5) * self.step_h / sub
        wave = np.sin(2 * np.pi * t_h / self.period_h).reshape(T + 1, sub)
        period = (np.arange(T + 1) * self.step_h // self.period_h).astype(np.int64)
        crest = np.stack(
            [
                seeding.stream(seed, int(run), seeding.ENVIRONMENT).uniform(self.amplitude_min, 1.0, period[-1] + 1)
                for run in runs
            ]
        )
        harvest = self.peak_harvest_mw * crest[:, period] * np.maximum(wave, 0).mean(axis=1) * self.step_h
        return SineEnvironment(harvest_mwh=harvest, dark_fraction=(wave <= 0).mean(axis=1))

    def observe(self, env: SineEnvironment, t, charge, rows) -> np.ndarray:
        return self.state_of(np.asarray(charge) / self.capacity_mwh, env.dark_fraction[t])

    def step(self, env: SineEnvironment, t, action, charge, rows):
        """Apply ``action`` during decision ``t``; everything broadcasts.

        Returns:
            (charge after in mWh, the step quantities, logs ``delivered_mwh`` and ``unmet_mwh``).
        """
        power = np.asarray(self.action_power_mw)[action]
        harvest = env.harvest_mwh[rows, t]
        before = np.asarray(charge, dtype=float)
        out = self.battery.step(before, harvest, power * self.step_h)
        quantities = STEP_QUANTITIES.of(
            perf=power / max(self.action_power_mw) * out.delivered / (power * self.step_h),
            battery_before=before / self.capacity_mwh,
            battery_after=out.charge / self.capacity_mwh,
            consumed_mwh=out.delivered,
            harvested_mwh=harvest,
        )
        return out.charge, quantities, {"delivered_mwh": out.delivered, "unmet_mwh": out.unmet}


# --- two rewards for it (rewards=[sine_node.py:eager,sine_node.py:careful]) ---------------------
def eager(perf):
    """Measure as much as possible, whatever the battery."""
    return perf


def careful(perf, battery_after):
    """Measure in proportion to the charge left: perf times the state of charge after the step."""
    return perf * battery_after
