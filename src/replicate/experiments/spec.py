"""What an experiment receives: one run specification and the experiment's own options.

Every experiment is ``run_<name>(spec, options)``: :class:`RunSpec` holds what all of them
share (node, agent, rewards, seeds), and each experiment's options dataclass below holds the
rest, with each default, unit and source written once, in its field (:func:`replicate.params.param`).
The command line composes ``options.<key>=...`` against these same classes
(:mod:`replicate.schema`) and ``docs/config.md`` is generated from them.
"""

# ruff: noqa: UP006, UP035, UP045  (OmegaConf 2.3 reads typing.List / Optional in structured configs)
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, List, Optional

from replicate import paper
from replicate.diagnosis import TIE_TOLERANCE
from replicate.dqn_agent import DQN_DEFAULTS
from replicate.params import param


def listed(value):
    """A tuple default (nested too) as lists, the form OmegaConf stores."""
    return [listed(v) for v in value] if isinstance(value, (list, tuple)) else value


@dataclass(frozen=True)
class RunSpec:
    """The runs every experiment makes: which node, agent and rewards, how many runs, which seed.

    Attributes:
        node: the sensor node's parameters (:class:`~replicate.models.body_node.BodyNode` or
            :class:`~replicate.models.buoy.Buoy`).
        agent: the Q-learning agent's hyper-parameters (:class:`~replicate.agent.QLearning`).
        rewards: the rewards compared: registry names (R1..R7), ``path/to/file.py:function``,
            ``module:function`` or callables.
        reward_params: parameters passed to every reward that takes them (beta, rho, ...).
        seed: one integer seed; run i draws from ``SeedSequence(seed, spawn_key=(i, stream))``.
        n_seeds: independent runs per reward.
        fix_environment: every run sees run 0's environment; only exploration varies.
    """

    node: Any
    agent: Any
    rewards: Any
    reward_params: dict
    seed: int
    n_seeds: int
    fix_environment: bool = False

    def arms(self) -> list:
        """The rewards with their parameters, one :class:`~replicate.engine.Arm` each."""
        from replicate.analysis.arms import make_arms

        return make_arms(self.rewards, self.reward_params)

    def simulate(self, arms, **kwargs):
        """:func:`replicate.engine.simulate` of ``arms`` on this spec's node, agent and seeds."""
        from replicate.engine import simulate

        return simulate(
            self.node, arms, self.agent, self.seed, self.n_seeds, fix_environment=self.fix_environment, **kwargs
        )

    def replace(self, **changes) -> RunSpec:
        """This spec with some fields changed (another node, agent, reward parameters)."""
        return dataclasses.replace(self, **changes)


# --- defaults with their reasons -------------------------------------------------------------
#: body_sensitivity's one-at-a-time variations around the defaults: (config section, key, values).
SENSITIVITY = (
    ("reward_params", "beta", (0.1, 0.5, 0.7)),
    ("reward_params", "delta_b_reading", ("capacity_fraction",)),
    ("reward_params", "r5_reading", ("net_consumption", "battery_difference")),
    ("agent", "epsilon_min", (0.02, 0.2)),
    ("agent", "epsilon_max", (0.2, 1.0)),
    ("agent", "k", (0.1, 1.0)),
    ("agent", "zeta", (0.5,)),
    ("agent", "gamma", (0.0, 0.5, 0.95)),
    # 1.0 V: the one live coupling between action and harvest is a full battery that wastes
    # harvest, which needs a harvest above consumption: at about 1.0 V the running harvest
    # exceeds action 1's current, so R3 ends near full charge (against the paper's "not
    # sufficient to fully recharge"); this shows where the separability argument for R1 and
    # R2 ends.
    ("node", "voltage_v", (3.0, 4.2, 1.0)),
    # The activity mix is not given by the paper (uniform by assumption): mostly resting and
    # mostly running change how often each state is met and the week's energy balance.
    ("node", "activity_probabilities", ((0.6, 0.3, 0.1), (0.1, 0.3, 0.6))),
    # R5 rewards N(Fm), so its adaptation depends on the Fm distributions, which the paper
    # does not give: a slower walk with more spread, and a faster run.
    ("node", "fm_walk_hz", ((1.6, 0.2),)),
    ("node", "fm_run_hz", ((2.8, 0.2),)),
    # The paper's Table 4 currents, which the package uses, cannot come from its component table;
    # these are that table's currents with a 10-s measurement per period and the radio left out
    # (the report's deviation table derives them).
    ("node", "action_current_ma", ((1.57, 0.52, 0.20, 0.14, 0.126),)),
)
#: learning_time_sensitivity's one-at-a-time changes of the buoy's load assumptions, which set
#: the highest daily load against the harvest: (node field, value), each one physically
#: reasonable alternative to the default, its source or reason beside it, chosen before any run.
LOADS = (
    # 5 s barometer start-up and a 10 s sample, the one measuring time the paper gives (its body
    # node's heart rate, "measured for 10 seconds"), in place of the assumed 60 s average
    ("measurement_s", 15.0),
    # 90 mA at 3.3 V, the upper end of the STM32F4-class datasheet's 40-90 mA running
    ("mcu_w", 0.297),
    # the HS model's power is not published: twice the standard WindMaster's 0.66 W, for a
    # high-speed model that fires its transducers faster than the standard's 20 or 32 Hz
    ("anemometer_w", 1.32),
    # a 0.85 W lantern, half the assumed 1.7 W (a 2-NM all-round light needs only 4.3 cd,
    # COLREGs Annex I), at the paper's 12.5 % duty
    ("beacon_w", 0.10625),
    # 14 % system losses, PVWatts' default (Dobos 2014, NREL/TP-6A20-62641), in place of 25 %
    ("derate", 0.86),
)
#: rho_sweep's other rho vectors, each 1 >= rho1 > rho2 > rho3 > rho4 >= 0, chosen before any
#: run: (rho, why).
RHOS = (
    ((1.0, 0.8, 0.5, 0.2), "flatter: more weight on Fs in every band below 75 %, some Fs even when critical"),
    ((1.0, 0.4, 0.1, 0.0), "steeper: the battery's weight rises sooner as the charge falls"),
    ((0.8, 0.6, 0.4, 0.2), "evenly spaced and never all-Fs nor all-battery: a compromise at both ends"),
    ((1.0, 0.9, 0.6, 0.3), "shifted up: Fs dominant down to 25 %, a third of Fs even below 25 %"),
)
#: Balances of rho_sweep's constant-rho arms (R2 on the buoy): the body node's beta (0.3), an
#: even balance and a performance-heavy one.
BETAS = (0.3, 0.5, 0.7)


def _listed_field(value, **meta):
    return param(default_factory=lambda: listed(value), **meta)


# --- the experiments' options ----------------------------------------------------------------
@dataclass
class NoOptions:
    """An experiment without options (``fig3``)."""


@dataclass
class Table5Options:
    beta_sweep: List[float] = _listed_field(
        paper.BETA_SWEEP,
        unit="1",
        doc='values of beta that measure the "configurable" column',
        source="assumption: beta across [0.1, 0.9]",
    )


@dataclass
class BodySensitivityOptions(Table5Options):
    variations: List[Any] = _listed_field(
        SENSITIVITY,
        doc="one-at-a-time changes: [section, key, [values]] with section one of reward_params, agent, node",
    )


@dataclass
class ToleranceOptions:
    """What every buoy experiment's options share: the learning time's regret tolerance."""

    tolerance: float = param(
        paper.LEARNING_TOLERANCE,
        unit="1",
        doc="regret tolerance of the learning-time definition (replicate.learning): "
        "learned once the normalised regret stays at or below it",
        source="assumption: the paper's learning time is read from its figures; 10 % of the worst "
        "policy's regret, with other tolerances in tolerance_sweep",
    )


#: Figures 4-8 take the tolerance alone.
BuoyFigureOptions = ToleranceOptions


@dataclass
class BatteriesOptions(ToleranceOptions):
    """The options of the experiments that compare batteries."""

    capacities_ah: List[float] = _listed_field(
        paper.CAPACITIES_AH, unit="Ah", doc="battery capacities compared", source="paper: 5.2 Ah and 3.2 Ah"
    )


@dataclass
class LearningTimeOptions(BatteriesOptions):
    tolerance_sweep: List[float] = _listed_field(
        (0.05, 0.1, 0.2, 0.3), unit="1", doc="other tolerances, reported in tolerance_sweep.csv"
    )


@dataclass
class LearningTimeSensitivityOptions(BatteriesOptions):
    start_dates: List[str] = _listed_field(
        ("2021-01-01", "2021-04-01", "2021-07-01", "2021-10-01"),
        doc="first days of the windows compared",
        source="assumption: one window per season",
    )
    mountings: List[str] = _listed_field(
        ("horizontal", "tilted_south", "vertical_south", "vertical_opposed"),
        doc="panel mountings compared (keys of replicate.models.solar_trace.MOUNTINGS)",
        source="assumption: flat, tilted and vertical panels, the mast's options",
    )
    # The paper never defines the state: 4 bins put the edges on R6's rho bands only (25 / 50 /
    # 75 % need 4 equal bins), 8 bins with day/night let the agent see the coming night, 16 bins
    # resolve the 1 % moves of one decision better.
    state_spaces: List[Any] = _listed_field(
        ((4, False), (8, True), (16, False)),
        doc="fidelity.csv: other buoy states, each [n_battery_bins, day_night_state], "
        "at the node's season and mounting on every battery ([]: none)",
        source="assumption: the paper never defines the state; 4 bins on R6's bands, 8 bins with day/night, 16 bins",
    )
    # The report explains R6 = R7 by gamma = 0.8's short horizon (about 5 decisions, while one
    # decision moves the battery by about 1 %): longer horizons test that explanation.
    gammas: List[float] = _listed_field(
        (0.9, 0.95, 0.99),
        unit="1",
        doc="fidelity.csv: other discount factors of the agent and of value iteration ([]: none)",
        source="assumption: gamma = 0.8's horizon of about 5 decisions is why R6 = R7; longer horizons test it",
    )
    # Half of the paper's smaller battery: a decision then moves the charge twice as much, the
    # other half of the capacity-to-load ratio the explanation rests on.
    small_capacities_ah: List[float] = _listed_field(
        (1.6,),
        unit="Ah",
        doc="fidelity.csv: smaller batteries ([]: none)",
        source="assumption: half of 3.2 Ah, so that one decision moves the charge twice as much",
    )
    loads: List[Any] = _listed_field(
        LOADS,
        doc="fidelity.csv and claims.csv: one-at-a-time changes of the buoy's load assumptions, each "
        "[node key, value], at the node's season and mounting on every battery ([]: none)",
        source="assumption: one physically reasonable alternative per load assumption (spec.LOADS gives each reason)",
    )


@dataclass
class BuoyRewardsOptions(BatteriesOptions):
    n_runs: int = param(
        20,
        unit="1",
        doc="weathers of the estimated MDP behind each reward's optimum (as learning_time)",
    )


@dataclass
class RhoSweepOptions(BuoyRewardsOptions):
    rhos: List[List[float]] = _listed_field(
        tuple(r for r, _ in RHOS),
        unit="1",
        doc="R6's other rho vectors, each 1 >= rho1 > rho2 > rho3 > rho4 >= 0 (reward_params.rho is R6's own)",
        source="assumption: flatter, steeper, evenly spaced and shifted-up neighbours of the paper's (1, 0.6, 0.3, 0)",
    )
    betas: List[float] = _listed_field(
        BETAS,
        unit="1",
        doc="balances of the constant-rho arms: R2 on the buoy, R6 with every rho_i = beta",
        source="assumption: the body node's beta (0.3), an even balance and a performance-heavy one",
    )


def _dqn(name: str, **meta):
    """A field of :class:`DQNSettings` whose default is :data:`replicate.dqn_agent.DQN_DEFAULTS`'."""
    value = DQN_DEFAULTS[name]
    return _listed_field(value, **meta) if isinstance(value, list) else param(value, **meta)


@dataclass
class DQNSettings:
    """stable-baselines3 DQN hyper-parameters; gamma is agent.gamma (0.8, the paper's)."""

    learning_rate: float = _dqn(
        "learning_rate", doc="Adam step size", source="assumption: SB3's default 1e-4 learns too little in 1008 steps"
    )
    net_arch: List[int] = _dqn(
        "net_arch",
        doc="hidden layers of the MLP on the one-hot battery bin",
        source="assumption: small, for 8 states and 5 actions",
    )
    batch_size: int = _dqn("batch_size", doc="transitions per gradient step", source="SB3 default")
    buffer_size: Optional[int] = _dqn(
        "buffer_size", doc="replay capacity (null: the whole deployment, nothing forgotten)"
    )
    learning_starts: int = _dqn(
        "learning_starts",
        doc="uniform random actions before the first update",
        source="assumption: one day (48 decisions)",
    )
    train_freq: int = _dqn("train_freq", doc="decisions between training calls")
    gradient_steps: int = _dqn("gradient_steps", doc="gradient steps per training call")
    target_update_interval: int = _dqn(
        "target_update_interval", doc="decisions between hard target-network copies", source="assumption: one day"
    )
    exploration_fraction: float = _dqn(
        "exploration_fraction",
        unit="1",
        doc="part of the deployment over which epsilon falls",
        source="assumption: about 3 days of 21",
    )
    exploration_initial_eps: float = _dqn(
        "exploration_initial_eps", unit="1", doc="epsilon at the start", source="the tabular agent's epsilon_max"
    )
    exploration_final_eps: float = _dqn(
        "exploration_final_eps", unit="1", doc="epsilon after the fall", source="the tabular agent's epsilon_min"
    )


@dataclass
class DQNOptions(ToleranceOptions):
    total_days: Optional[int] = param(None, unit="d", doc="deployment length (null: node.days)")
    dqn: DQNSettings = field(default_factory=DQNSettings)


@dataclass
class DiagnoseOptions:
    n_runs: Optional[int] = param(
        None,
        unit="1",
        doc="sampled environments: random-policy deployments on the body node (null: "
        "100), weathers of the bin-level model on the buoy (null: 20, as "
        "learning_time)",
    )
    tie_tolerance: float = param(
        TIE_TOLERANCE,
        unit="1",
        doc="actions within this fraction of max(1, |value|) of the best are tied",
        source="assumption: floating-point rounding, not a behavioural difference",
    )
    learned_policy: bool = param(
        True, doc="also run n_seeds Q-learning runs and put their final greedy policy beside the optimum"
    )
