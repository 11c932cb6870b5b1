"""The body sensor node of the paper's Section "Energy management of a body sensor node".

A chest-worn heart-rate node with a kinetic harvester. Every ``activity_period_min`` (30 min)
the wearer starts a new activity (relax, walk, run) drawn independently; each activity has a
dominant motion frequency Fm (Hz), and the node classifies its state from Fm with the paper's
thresholds (relax if Fm <= 1 Hz, walk if 1 < Fm <= 2 Hz, run if Fm > 2 Hz). Every
``decision_period_min`` (20 min) the agent picks one of five actions (processor clock Fp,
measurement period Ps, average current, the paper's Table "Set of actions").

Time runs in sub-steps of gcd(30, 20) = 10 min so that activity changes inside a decision
are accounted for exactly. Charge is in mAh; harvested power (uW) becomes current through
the battery voltage ``voltage_v``, an assumption (the paper gives none): at 3.7 V the running
harvest (0.183 mA) is below every action's current, so the battery can never recharge.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from replicate import seeding
from replicate.errors import ConfigError, changed_key, check_in_range, check_int, check_positive
from replicate.models.battery import Battery
from replicate.models.node import NodeDefaults, numbers
from replicate.models.quantities import Quantity, StepQuantities
from replicate.params import param

ACTIVITIES = ("relax", "walk", "run")
#: The longest deployment in days (ten years; the paper's is a week): the checks before a run sample
#: one run's environment (an activity and Fm per sub-step), which must stay small, as the buoy's one year.
MAX_DAYS = 3650
_LISTS = ("action_current_ma", "action_period_min", "action_clock_mhz", "harvest_power_uw")

#: What :meth:`BodyNode.step` gives a reward, per decision.
STEP_QUANTITIES = StepQuantities(
    "body node",
    (
        Quantity(
            "perf",
            "",
            "min(Ps)/Ps of the action (1 for a measurement every minute), times the fraction of "
            "the decision's load the battery supplied, in [0, 1]",
        ),
        Quantity("period_min", "min", "Ps, the action's measurement period"),
        Quantity("battery_before", "", "B_r(t-1)/B_max, the state of charge before the decision, in [0, 1]"),
        Quantity("battery_after", "", "B_r(t)/B_max, the state of charge after the decision, in [0, 1]"),
        Quantity("consumed_mah", "mAh", "the charge the node drew during the decision"),
        Quantity("harvested_mah", "mAh", "the charge the kinetic harvester delivered during the decision"),
        Quantity("capacity_mah", "mAh", "B_max, the battery's capacity"),
        Quantity("max_step_drain_mah", "mAh", "the charge the most consuming action draws in one decision"),
        Quantity("fm_hz", "Hz", "Fm, the wearer's dominant motion frequency at the start of the decision"),
        Quantity("fm_norm", "", "N(Fm) = min(Fm / fm_max_hz, 1), in [0, 1]"),
    ),
)


@dataclass(frozen=True)
class BodyNode(NodeDefaults):
    """Parameters of the body sensor node (a :class:`~replicate.models.node.Node`).

    Each field's meaning, unit and source (the paper, a primary source or an assumption and
    its reason) is in its metadata, written once; ``docs/config.md`` and the report's
    parameter table are generated from it (:func:`replicate.params.parameters`).
    """

    capacity_mah: float = param(
        100.0,
        unit="mAh",
        doc="battery capacity B_max",
        source='paper, Section "Energy management of a body sensor node" (100 mAh)',
    )
    voltage_v: float = param(
        3.7,
        unit="V",
        doc="battery voltage converting harvested power to current",
        source="assumption: a 100 mAh cell of this kind is a 3.7 V LiPo (the paper gives "
        "none); at 3.7 V the running harvest (0.183 mA) is below every action's "
        "current, so the battery never recharges",
    )
    initial_soc: float = param(1.0, unit="1", doc="state of charge at deployment", source="assumption: deployed full")
    action_current_ma: Tuple[float, ...] = param(
        (0.6278, 0.4873, 0.2292, 0.2044, 0.1926),
        unit="mA",
        doc="average current of actions 1-5",
        source='paper, Table "Set of actions"',
    )
    action_period_min: Tuple[float, ...] = param(
        (1.0, 1.0, 5.0, 20.0, 60.0),
        unit="min",
        doc="measurement period Ps of actions 1-5",
        source='paper, Table "Set of actions"',
    )
    action_clock_mhz: Tuple[float, ...] = param(
        (32.0, 4.0, 4.0, 4.0, 1.0),
        unit="MHz",
        doc="processor clock Fp of actions 1-5 (informative only)",
        source='paper, Table "Set of actions"',
    )
    harvest_power_uw: Tuple[float, ...] = param(
        (2.4, 180.3, 678.3),
        unit="uW",
        doc="harvested power while relaxing, walking, running",
        source='paper, after Gorlatova et al. 2014 ("Movers and Shakers")',
    )
    activity_probabilities: Tuple[float, ...] = param(
        (1 / 3, 1 / 3, 1 / 3),
        unit="1",
        doc="probability of relax, walk, run for each new activity",
        source="assumption: uniform (the paper gives no schedule)",
    )
    activity_period_min: int = param(
        30, unit="min", doc="a new activity every activity_period_min", source="paper: a new activity every 30 min"
    )
    decision_period_min: int = param(
        20, unit="min", doc="the agent acts every decision_period_min", source="paper: an action every 20 min"
    )
    days: float = param(7.0, unit="d", doc="deployment length", source="paper: a week-long deployment")
    fm_thresholds_hz: Tuple[float, ...] = param(
        (1.0, 2.0),
        unit="Hz",
        doc="Fm thresholds relax/walk and walk/run",
        source="paper: relax if Fm <= 1 Hz, walk if 1 < Fm <= 2 Hz, run if Fm > 2 Hz",
    )
    fm_relax_range_hz: Tuple[float, ...] = param(
        (0.1, 1.0),
        unit="Hz",
        doc="Fm while relaxing, drawn uniformly in this range",
        source="assumption: uniform below the paper's 1 Hz threshold (no source gives a distribution)",
    )
    fm_walk_hz: Tuple[float, ...] = param(
        (1.9, 0.1),
        unit="Hz",
        doc="mean and std of walking Fm",
        source="MacDougall & Moore 2005, J Appl Physiol: 1.9 +/- 0.1 Hz at 1.4 m/s",
    )
    fm_run_hz: Tuple[float, ...] = param(
        (2.5, 0.15),
        unit="Hz",
        doc="mean and std of running Fm",
        source="assumption: running cadence close to 2.5 Hz, above the "
        "walking range of MacDougall & Moore 2005; the std "
        "(0.15 Hz) likewise",
    )
    fm_max_hz: float = param(
        3.0,
        unit="Hz",
        doc="Fm that normalises to 1 in N(Fm) = min(Fm / fm_max_hz, 1)",
        source="assumption: the top of human step frequency",
    )

    @functools.cached_property
    def battery(self) -> Battery:
        """The battery model (capacity in mAh); not a field, so configs can be built on this class."""
        return Battery(self.capacity_mah, self.initial_soc, "node.capacity_mah")

    name = "body"
    n_states = 3  #: relax, walk, run
    step_quantities = STEP_QUANTITIES  #: what :meth:`step` gives a reward
    #: The logs :func:`replicate.engine.simulate` records unless asked for others: the ones the
    #: experiments read.
    default_log = ("delivered_mah", "unmet_mah")
    #: The activity evolves whatever the node does: the optimum is argmax_a E[r | s, a].
    optimum = "immediate"
    action_label = "current (mA)"

    def __post_init__(self):
        for key in ("fm_thresholds_hz", "fm_relax_range_hz", "fm_walk_hz", "fm_run_hz", *_LISTS):
            value, pair = getattr(self, key), key not in _LISTS
            if not numbers(value, 2 if pair else None):
                raise ConfigError(f"node.{key}", value, "a pair of numbers [a, b]" if pair else "a list of numbers")
        self.battery  # noqa: B018 (a cached property: building it) validates the capacity and initial state of charge
        for key in ("voltage_v", "days", "fm_max_hz"):
            check_positive(f"node.{key}", getattr(self, key))
        if self.days > MAX_DAYS:
            raise ConfigError("node.days", self.days, f"a number in (0, {MAX_DAYS}] (ten years at most)")
        for key in ("activity_period_min", "decision_period_min"):
            check_int(f"node.{key}", getattr(self, key), minimum=1)
        if len(self.action_current_ma) < 2 or not all(v > 0 for v in self.action_current_ma):
            raise ConfigError("node.action_current_ma", list(self.action_current_ma), "at least two currents > 0")
        for key in ("action_period_min", "action_clock_mhz"):
            values = getattr(self, key)
            if not all(v > 0 for v in values):
                raise ConfigError(f"node.{key}", list(values), "positive numbers, one per action")
            if len(values) != len(self.action_current_ma):  # blame the list the user set
                given = changed_key(self, "action_current_ma", key)
                other = key if given == "action_current_ma" else "action_current_ma"
                n = len(getattr(self, other))
                how = f"{n} numbers, one per action, as node.{other} (or set node.{other} to {len(getattr(self, given))} too)"
                raise ConfigError(f"node.{given}", list(getattr(self, given)), how)
        if len(self.harvest_power_uw) != 3 or any(p < 0 for p in self.harvest_power_uw):
            raise ConfigError("node.harvest_power_uw", list(self.harvest_power_uw), "3 numbers >= 0 (relax, walk, run)")
        p = np.asarray(self.activity_probabilities, dtype=float)
        if p.shape != (3,) or (p < 0).any() or not math.isclose(p.sum(), 1.0, abs_tol=1e-9):
            raise ConfigError(
                "node.activity_probabilities", list(self.activity_probabilities), "3 numbers >= 0 summing to 1"
            )
        lo, hi = self.fm_thresholds_hz
        if not 0 < lo < hi:
            raise ConfigError("node.fm_thresholds_hz", list(self.fm_thresholds_hz), "two increasing numbers > 0")
        for key in ("fm_walk_hz", "fm_run_hz"):
            check_positive(f"node.{key}[1]", getattr(self, key)[1])
        check_in_range("node.fm_relax_range_hz[0]", self.fm_relax_range_hz[0], 0.0, self.fm_relax_range_hz[1])
        if self.days * 24 * 60 % self.decision_period_min:
            if changed_key(self, "decision_period_min", "days") == "decision_period_min":
                how = f"a divisor of node.days={self.days} x 1440 min"
                raise ConfigError("node.decision_period_min", self.decision_period_min, how)
            raise ConfigError("node.days", self.days, f"a whole number of {self.decision_period_min}-min decisions")

    # --- sizes -----------------------------------------------------------------------------
    @property
    def n_actions(self) -> int:
        return len(self.action_current_ma)

    @property
    def substep_min(self) -> int:
        return math.gcd(self.activity_period_min, self.decision_period_min)

    @property
    def substeps_per_decision(self) -> int:
        return self.decision_period_min // self.substep_min

    @property
    def n_steps(self) -> int:
        """Number of decisions over the deployment (504 for a week of 20-min decisions)."""
        return int(round(self.days * 24 * 60 / self.decision_period_min))

    @property
    def capacity(self) -> float:
        return self.capacity_mah

    @property
    def max_step_drain_mah(self) -> float:
        """Charge drawn in one decision by the most consuming action (action 1: 0.209 mAh)."""
        return max(self.action_current_ma) * self.decision_period_min / 60

    def state_labels(self) -> list[str]:
        return list(ACTIVITIES)

    def describe_actions(self) -> dict:
        return {"current_ma": np.asarray(self.action_current_ma)}

    def harvest_current_ma(self) -> np.ndarray:
        """Harvested current for relax, walk, run in mA: P / V (0.00065, 0.0487, 0.183 at 3.7 V)."""
        return np.asarray(self.harvest_power_uw) / 1000.0 / self.voltage_v

    def classify(self, fm_hz) -> np.ndarray:
        """State index from Fm: 0 relax (Fm <= 1 Hz), 1 walk (1 < Fm <= 2 Hz), 2 run (Fm > 2 Hz)."""
        # np.digitize(fm, thresholds, right=True) for Fm that is never NaN, in two comparisons
        # (digitize's search costs several times more per decision)
        lo, hi = self.fm_thresholds_hz
        fm_hz = np.asarray(fm_hz)
        return (fm_hz > lo).astype(np.int64) + (fm_hz > hi)

    # --- environment -----------------------------------------------------------------------
    def sample_environment(self, seed: int, runs) -> BodyEnvironment:
        """Draw the activity schedule and Fm of each run from its environment stream.

        Args:
            seed: the experiment's seed.
            runs: run indices, shape (R,); run ``i`` uses stream (seed, i, ENVIRONMENT).
        """
        n_sub = (self.n_steps + 1) * self.substeps_per_decision
        per_period = self.activity_period_min // self.substep_min
        n_periods = -(-n_sub // per_period)
        activity = np.empty((len(runs), n_periods), dtype=np.int8)
        fm = np.empty((len(runs), n_periods))
        lo, hi = self.fm_relax_range_hz
        mean = np.array([0.0, self.fm_walk_hz[0], self.fm_run_hz[0]])
        std = np.array([0.0, self.fm_walk_hz[1], self.fm_run_hz[1]])
        for row, run in enumerate(runs):
            rng = seeding.stream(seed, int(run), seeding.ENVIRONMENT)
            act = rng.choice(3, size=n_periods, p=self.activity_probabilities)
            u, z = rng.random(n_periods), rng.standard_normal(n_periods)
            activity[row] = act
            fm[row] = np.where(act == 0, lo + (hi - lo) * u, np.maximum(mean[act] + std[act] * z, 0.0))
        activity = np.repeat(activity, per_period, axis=1)[:, :n_sub]
        fm = np.repeat(fm, per_period, axis=1)[:, :n_sub]
        harvest = self.harvest_current_ma()[activity] * self.substep_min / 60
        return BodyEnvironment(activity=activity, fm_hz=fm, harvest_mah=harvest)

    # --- dynamics --------------------------------------------------------------------------
    def observe(self, env: BodyEnvironment, t, charge, rows):
        """State at decision ``t``: the class of Fm at its start. ``charge`` is unused."""
        return self.classify(env.fm_hz[rows, t * self.substeps_per_decision])

    def step(self, env: BodyEnvironment, t, action, charge, rows):
        """Apply ``action`` during decision ``t``; everything broadcasts.

        Args:
            env: the sampled environment.
            t: decision index (int or int array).
            action: action index 0-4, broadcastable with ``charge``.
            charge: charge in mAh before the decision.
            rows: environment row of each batch element.

        Returns:
            (charge after, reward quantities, log) where log holds per-sub-step arrays with a
            trailing sub-step axis: ``delivered_mah`` and ``wasted_mah``, ``unmet_mah``.
        """
        k = self.substeps_per_decision
        current = np.asarray(self.action_current_ma)[action]
        load = current * (self.substep_min / 60)
        before = np.asarray(charge, dtype=float)
        c, harvested, steps = before, 0.0, []
        for j in range(k):
            h = env.harvest_mah[rows, t * k + j]
            steps.append(self.battery.step(c, h, load))
            c, harvested = steps[-1].charge, harvested + h
        consumed = sum(out.delivered for out in steps)
        log = {
            f"{name}_mah": np.stack(np.broadcast_arrays(*(getattr(out, name) for out in steps)), axis=-1)
            for name in ("delivered", "wasted", "unmet")
        }
        period = np.asarray(self.action_period_min)[action]
        fm = env.fm_hz[rows, t * k]
        cap = self.capacity_mah
        quantities = STEP_QUANTITIES.of(
            # only the measurements the battery could power count
            perf=min(self.action_period_min) / period * (consumed / (load * k)),
            period_min=period,
            battery_before=before / cap,
            battery_after=c / cap,
            consumed_mah=consumed,
            harvested_mah=harvested,
            capacity_mah=cap,
            max_step_drain_mah=self.max_step_drain_mah,
            fm_hz=fm,
            fm_norm=np.minimum(fm / self.fm_max_hz, 1.0),
        )
        return c, quantities, log

    def sparse_logs(self) -> dict:
        """Each sub-step log's value per action unless the battery runs short (delivered = the
        action's load, unmet = 0), shape (A,): the engine stores only the sub-steps that differ."""
        load = np.asarray(self.action_current_ma) * (self.substep_min / 60)
        return {"delivered_mah": load, "unmet_mah": np.zeros_like(load)}

    def prepare_runs(self, env: BodyEnvironment) -> tuple:
        """(:func:`replicate.compiled.body_runs`, its node arguments): the environment (run-major,
        as a run reads it), the sub-step load and Ps per action, Fm's scale and thresholds, the
        capacity and the largest drain."""
        from replicate import compiled

        load = np.asarray(self.action_current_ma) * (self.substep_min / 60)  # current * dt_h, as step
        period = np.asarray(self.action_period_min).astype(float)
        node = (env.harvest_mah, env.fm_hz, self.n_steps, self.substeps_per_decision, load, period)
        node += (float(min(self.action_period_min)), float(self.fm_max_hz), *(float(x) for x in self.fm_thresholds_hz))
        return compiled.body_runs, node + (float(self.capacity_mah), float(self.max_step_drain_mah))


@dataclass(frozen=True)
class BodyEnvironment:
    """One sampled environment per row: arrays of shape (R, n_substeps), 10-min sub-steps."""

    activity: np.ndarray  #: true activity index (0 relax, 1 walk, 2 run)
    fm_hz: np.ndarray  #: dominant motion frequency Fm of the current activity period
    harvest_mah: np.ndarray  #: harvested charge over the sub-step
