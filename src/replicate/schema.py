"""The schemas of the command line's configs, and the config reference generated from them.

The command line (:mod:`replicate.cli`) registers these dataclasses in Hydra's ConfigStore and
composes every run against them, so a wrong type or an unknown key is rejected by the schema.
The node and agent schemas are the library's own parameter classes (each field's default,
unit and source written once, in its metadata, see :mod:`replicate.params`); the experiments'
options take their defaults from the experiment functions' keyword defaults, and the reward
parameters theirs from the paper's reward functions. This module knows nothing of Hydra:
``python -m replicate.schema docs/config.md`` writes the config reference.

Reward parameters stay open (a student's reward may take its own); what the run's rewards do
not take is refused after composing: a key of ``reward_params`` that is new, or whose value
differs from the default here, must be an argument of at least one reward of the run (a value
that no reward reads cannot change a number, so it is always a mistake). The defaults
themselves are the paper's values and are never refused.
"""

from __future__ import annotations

import dataclasses
import inspect
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from omegaconf import MISSING

from replicate.agent import QLearning
from replicate.experiments import EXPERIMENTS, body, buoy, coursework, dqn, rho_sweep
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.params import format_value, param, parameters
from replicate.rewards import get_reward


def _default(fn, name: str):
    """The default of keyword ``name`` of experiment function ``fn``: one source for it."""
    return inspect.signature(fn).parameters[name].default


def _listed(value):
    """A tuple default (nested too) as lists, the form OmegaConf stores."""
    return [_listed(v) for v in value] if isinstance(value, (list, tuple)) else value


# --- nodes and agent: the library's classes, with the node's kind -----------------------------
@dataclass(frozen=True)
class BodyNodeConfig(BodyNode):
    """``node=body``: :class:`~replicate.models.body_node.BodyNode`'s fields and its kind."""

    kind: str = "body"


@dataclass(frozen=True)
class BuoyConfig(Buoy):
    """``node=buoy``: :class:`~replicate.models.buoy.Buoy`'s fields and its kind; the solar trace
    is cached under ``paths.cache``."""

    cache_dir: Optional[str] = param(
        "${paths.cache}/solar",
        doc="where the clear-sky trace is cached (null: not cached); the trace is computed once per scenario",
    )
    kind: str = "buoy"


#: Node schema (config group ``node``) -> (its kind, the library class built from it).
NODES = {"body": (BodyNodeConfig, BodyNode), "buoy": (BuoyConfig, Buoy)}
#: Agent schemas (config group ``agent``).
AGENTS = {"qlearning": QLearning}


# --- reward parameters ------------------------------------------------------------------------
def _reward_default(reward: str, name: str):
    return _default(get_reward(reward).fn, name)


@dataclass
class RewardParams:
    """The paper's reward parameters, the default ``reward_params`` of every run (defaults:
    the paper's reward functions' own, :mod:`replicate.rewards`). More keys may be added
    (``+reward_params.my_weight=0.4``) for rewards that take them."""

    beta: float = param(
        _reward_default("R1", "beta"),
        unit="1",
        doc="balancing parameter of R1 and R2, in [0, 1]",
        source="paper: beta = 0.3 for Figure 3 and Table 5",
    )
    delta_b_reading: str = param(
        _reward_default("R1", "delta_b_reading"),
        doc="scaling of B_r(t) - B_r(t-1) in R1, R3 (and R5's literal reading): max_step_drain or capacity_fraction",
        source="assumption: the paper's scale is ambiguous; max_step_drain makes the "
        "term span about [-1, 0], like the performance term it is balanced against",
    )
    r5_reading: str = param(
        _reward_default("R5", "r5_reading"),
        doc="E in R5: consumption, net_consumption or battery_difference",
        source='paper, text of R5: "difference between the normalized Fm and the energy '
        "consumption\"; the equation's literal reading is battery_difference",
    )
    rho: Tuple[float, ...] = param(
        _reward_default("R6", "rho"),
        unit="1",
        doc="R6's rho1..rho4 over the battery bands 75/50/25 %",
        source="paper, Eq. R6: rho = (1, 0.6, 0.3, 0)",
    )


def default_reward_params() -> dict:
    return {k: _listed(v) for k, v in dataclasses.asdict(RewardParams()).items()}


# --- experiments' options ---------------------------------------------------------------------
_TOLERANCE = dict(
    unit="1",
    doc="regret tolerance of the learning-time definition (replicate.learning): "
    "learned once the normalised regret stays at or below it",
    source="assumption: the paper's learning time is read from its figures; 10 % of the worst "
    "policy's regret, with other tolerances in tolerance_sweep",
)


@dataclass
class NoOptions:
    """An experiment without options (``fig3``)."""


@dataclass
class Table5Options:
    beta_sweep: List[float] = param(
        default_factory=lambda: _listed(_default(body.run_table5, "beta_sweep")),
        unit="1",
        doc='values of beta that measure the "configurable" column',
        source="assumption: beta across [0.1, 0.9]",
    )


@dataclass
class BodySensitivityOptions:
    variations: List[Any] = param(
        default_factory=lambda: _listed(_default(body.run_body_sensitivity, "variations")),
        doc="one-at-a-time changes: [section, key, [values]] with section one of reward_params, agent, node",
    )
    beta_sweep: List[float] = param(
        default_factory=lambda: _listed(_default(body.run_body_sensitivity, "beta_sweep")),
        unit="1",
        doc="as table5's options.beta_sweep",
    )


@dataclass
class BuoyFigureOptions:
    tolerance: float = param(_default(buoy.run_buoy_figure, "tolerance"), **_TOLERANCE)


@dataclass
class LearningTimeOptions:
    capacities_ah: List[float] = param(
        default_factory=lambda: _listed(_default(buoy.run_learning_time, "capacities_ah")),
        unit="Ah",
        doc="battery capacities compared",
        source="paper: 5.2 Ah and 3.2 Ah",
    )
    tolerance: float = param(_default(buoy.run_learning_time, "tolerance"), **_TOLERANCE)
    tolerance_sweep: List[float] = param(
        default_factory=lambda: _listed(_default(buoy.run_learning_time, "tolerance_sweep")),
        unit="1",
        doc="other tolerances, reported in tolerance_sweep.csv",
    )


@dataclass
class LearningTimeSensitivityOptions:
    start_dates: List[str] = param(
        default_factory=lambda: _listed(_default(buoy.run_sensitivity, "start_dates")),
        doc="first days of the windows compared",
        source="assumption: one window per season",
    )
    mountings: List[str] = param(
        default_factory=lambda: _listed(_default(buoy.run_sensitivity, "mountings")),
        doc="panel mountings compared (keys of replicate.models.solar_trace.MOUNTINGS)",
        source="assumption: flat, tilted and vertical panels, the mast's options",
    )
    capacities_ah: List[float] = param(
        default_factory=lambda: _listed(_default(buoy.run_sensitivity, "capacities_ah")),
        unit="Ah",
        doc="battery capacities compared",
        source="paper: 5.2 Ah and 3.2 Ah",
    )
    tolerance: float = param(_default(buoy.run_sensitivity, "tolerance"), **_TOLERANCE)
    state_spaces: List[Any] = param(
        default_factory=lambda: _listed(_default(buoy.run_sensitivity, "state_spaces")),
        doc="fidelity.csv: other buoy states, each [n_battery_bins, day_night_state], "
        "at the node's season and mounting on every battery ([]: none)",
        source="assumption: the paper never defines the state; 4 bins on R6's bands, 8 bins with day/night, 16 bins",
    )
    gammas: List[float] = param(
        default_factory=lambda: _listed(_default(buoy.run_sensitivity, "gammas")),
        unit="1",
        doc="fidelity.csv: other discount factors of the agent and of value iteration ([]: none)",
        source="assumption: gamma = 0.8's horizon of about 5 decisions is why R6 = R7; longer horizons test it",
    )
    small_capacities_ah: List[float] = param(
        default_factory=lambda: _listed(_default(buoy.run_sensitivity, "small_capacities_ah")),
        unit="Ah",
        doc="fidelity.csv: smaller batteries ([]: none)",
        source="assumption: half of 3.2 Ah, so that one decision moves the charge twice as much",
    )


def _dqn(name: str):
    return dqn.DQN_DEFAULTS[name]


@dataclass
class DQNSettings:
    """stable-baselines3 DQN hyper-parameters; gamma is agent.gamma (0.8, the paper's)."""

    learning_rate: float = param(
        _dqn("learning_rate"),
        doc="Adam step size",
        source="assumption: SB3's default 1e-4 learns too little in 1008 steps",
    )
    net_arch: List[int] = param(
        default_factory=lambda: list(_dqn("net_arch")),
        doc="hidden layers of the MLP on the one-hot battery bin",
        source="assumption: small, for 8 states and 5 actions",
    )
    batch_size: int = param(_dqn("batch_size"), doc="transitions per gradient step", source="SB3 default")
    buffer_size: Optional[int] = param(
        _dqn("buffer_size"), doc="replay capacity (null: the whole deployment, nothing forgotten)"
    )
    learning_starts: int = param(
        _dqn("learning_starts"),
        doc="uniform random actions before the first update",
        source="assumption: one day (48 decisions)",
    )
    train_freq: int = param(_dqn("train_freq"), doc="decisions between training calls")
    gradient_steps: int = param(_dqn("gradient_steps"), doc="gradient steps per training call")
    target_update_interval: int = param(
        _dqn("target_update_interval"), doc="decisions between hard target-network copies", source="assumption: one day"
    )
    exploration_fraction: float = param(
        _dqn("exploration_fraction"),
        unit="1",
        doc="part of the deployment over which epsilon falls",
        source="assumption: about 3 days of 21",
    )
    exploration_initial_eps: float = param(
        _dqn("exploration_initial_eps"), unit="1", doc="epsilon at the start", source="the tabular agent's epsilon_max"
    )
    exploration_final_eps: float = param(
        _dqn("exploration_final_eps"), unit="1", doc="epsilon after the fall", source="the tabular agent's epsilon_min"
    )


@dataclass
class DQNOptions:
    total_days: Optional[int] = param(
        _default(dqn.run_dqn, "total_days"), unit="d", doc="deployment length (null: node.days)"
    )
    tolerance: float = param(_default(dqn.run_dqn, "tolerance"), **_TOLERANCE)
    dqn: DQNSettings = field(default_factory=DQNSettings)


#: Each experiment's options schema (config group ``options``, chosen by conf/exp/<name>.yaml).
@dataclass
class DiagnoseOptions:
    n_runs: Optional[int] = param(
        _default(coursework.run_diagnose, "n_runs"),
        unit="1",
        doc="sampled environments: random-policy deployments on the body node (null: "
        "100), weathers of the bin-level model on the buoy (null: 20, as "
        "learning_time)",
    )
    tie_tolerance: float = param(
        _default(coursework.run_diagnose, "tie_tolerance"),
        unit="1",
        doc="actions within this fraction of max(1, |value|) of the best are tied",
        source="assumption: floating-point rounding, not a behavioural difference",
    )
    learned_policy: bool = param(
        _default(coursework.run_diagnose, "learned_policy"),
        doc="also run n_seeds Q-learning runs and put their final greedy policy beside the optimum",
    )


@dataclass
class BuoyRewardsOptions:
    capacities_ah: List[float] = param(
        default_factory=lambda: _listed(_default(coursework.run_buoy_rewards, "capacities_ah")),
        unit="Ah",
        doc="battery capacities compared",
        source="paper: 5.2 Ah and 3.2 Ah",
    )
    tolerance: float = param(_default(coursework.run_buoy_rewards, "tolerance"), **_TOLERANCE)
    n_runs: int = param(
        _default(coursework.run_buoy_rewards, "n_runs"),
        unit="1",
        doc="weathers of the estimated MDP behind each reward's optimum (as learning_time)",
    )


@dataclass
class RhoSweepOptions:
    rhos: List[List[float]] = param(
        default_factory=lambda: _listed(_default(rho_sweep.run_rho_sweep, "rhos")),
        unit="1",
        doc="R6's other rho vectors, each 1 >= rho1 > rho2 > rho3 > rho4 >= 0 (reward_params.rho is R6's own)",
        source="assumption: flatter, steeper, evenly spaced and shifted-up neighbours of the paper's (1, 0.6, 0.3, 0)",
    )
    betas: List[float] = param(
        default_factory=lambda: _listed(_default(rho_sweep.run_rho_sweep, "betas")),
        unit="1",
        doc="balances of the constant-rho arms: R2 on the buoy, R6 with every rho_i = beta",
        source="assumption: the body node's beta (0.3), an even balance and a performance-heavy one",
    )
    capacities_ah: List[float] = param(
        default_factory=lambda: _listed(_default(rho_sweep.run_rho_sweep, "capacities_ah")),
        unit="Ah",
        doc="battery capacities compared",
        source="paper: 5.2 Ah and 3.2 Ah",
    )
    tolerance: float = param(_default(rho_sweep.run_rho_sweep, "tolerance"), **_TOLERANCE)
    n_runs: int = param(
        _default(rho_sweep.run_rho_sweep, "n_runs"),
        unit="1",
        doc="weathers of the estimated MDP behind each arm's optimum (as learning_time)",
    )


#: experiment -> its options class, as the registry (:data:`replicate.experiments.EXPERIMENTS`) names it.
OPTIONS = {name: globals()[experiment.options] for name, experiment in EXPERIMENTS.items()}


# --- the top level ----------------------------------------------------------------------------
@dataclass
class Paths:
    results: str = param("data/results", doc="data/results/<experiment>/ (relative to the working directory)")
    figures: str = param("paper/figures", doc="paper/figures/<experiment>.png")
    cache: str = param("data/cache", doc="computed inputs such as solar traces")


@dataclass
class Config:
    """The top level of every run (``conf/config.yaml`` adds Hydra's own settings)."""

    node: Any = MISSING
    agent: Any = MISSING
    experiment: Optional[str] = param(None, doc="which experiment runs (set by +exp=NAME)")
    seed: int = param(0, doc="one integer seed; run i's stream k is SeedSequence(seed, spawn_key=(i, k))")
    n_seeds: int = param(100, doc="independent runs per reward", source="paper's experiments: 100")
    fix_environment: bool = param(
        False, doc="every run sees run 0's environment (activities, weather); only exploration varies"
    )
    rewards: Any = param(
        default_factory=lambda: ["R1", "R2", "R3", "R4", "R5"],
        doc="rewards to compare: registry names (R1..R7), path/to/file.py:function or module:function",
    )
    reward_params: Optional[Dict[str, Any]] = param(
        default_factory=default_reward_params,
        doc="parameters passed to every reward that takes them (see Reward parameters)",
    )
    options: Any = MISSING
    clip_rewards: bool = param(
        False,
        doc="clip rewards to [-1, 1] instead of stopping a run whose reward leaves that range",
        source='paper: rewards "are limited to [-1, 1]" to avoid divergence in the '
        "Q-values; here out of range is an error by default, so a reward that does "
        "not mean what its author thinks never runs silently clipped",
    )
    progress: Optional[bool] = param(None, doc="progress bars on standard error (null: when it is a terminal)")
    skip_completed: Optional[bool] = param(
        None,
        doc="skip a run whose folder holds the same config's results by the same code (null: in multirun sweeps only)",
    )
    paths: Paths = field(default_factory=Paths)


# --- generated documentation ------------------------------------------------------------------
#: The parts of the report's parameter table: (part, class, fields left out).
REPORT_PARTS = (
    ("body node", BodyNode, ()),
    ("buoy", Buoy, ("cache_dir",)),
    ("agent", QLearning, ()),
    ("rewards", RewardParams, ()),
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def parameter_table(parts=REPORT_PARTS, part_column: bool = True) -> str:
    """The report's table: every model parameter and hyper-parameter, value, unit, source."""
    rows = (
        ["| part | key | value | unit | source or assumption |", "|---|---|---|---|---|"]
        if part_column
        else ["| key | default | unit | meaning | source or assumption |", "|---|---|---|---|---|"]
    )
    for part, cls, skip in parts:
        for p in parameters(cls):
            if p.name in skip:
                continue
            value = f"`{format_value(p.default)}`"
            if part_column:
                rows.append(f"| {part} | `{p.name}` | {value} | {p.unit} | {_cell(p.source)} |")
            else:
                rows.append(f"| `{p.name}` | {value} | {p.unit} | {_cell(p.doc)} | {_cell(p.source)} |")
    return "\n".join(rows)


def config_reference() -> str:
    """``docs/config.md``: every key of every config, its default, unit, meaning and source."""
    sections = [
        ("Top level", "Keys of every run: `python -m replicate +exp=fig3 seed=1 n_seeds=50`.", Config),
        ("paths", "`paths.results=...`", Paths),
        ("node=body", "The body sensor node (`replicate.models.body_node.BodyNode`), `node.<key>=...`.", BodyNode),
        ("node=buoy", "The solar marine buoy (`replicate.models.buoy.Buoy`), `node.<key>=...`.", BuoyConfig),
        ("agent=qlearning", "Tabular Q-learning (`replicate.agent.QLearning`), `agent.<key>=...`.", QLearning),
        (
            "Reward parameters",
            "`reward_params.<key>=...`; add your own reward's with `+reward_params.<key>=...`. "
            "A key that is new or differs from its default must be taken by a reward of the run.",
            RewardParams,
        ),
    ]
    for name, cls in OPTIONS.items():
        if cls is not NoOptions and cls not in [s[2] for s in sections]:
            users = ", ".join(f"`{n}`" for n, c in OPTIONS.items() if c is cls)
            sections.append((f"Options of {users}", f"`options.<key>=...` with `+exp={name}`.", cls))
    sections.append(("options.dqn", "`options.dqn.<key>=...` with `+exp=dqn`.", DQNSettings))
    out = [
        "# Config reference",
        "",
        "Generated from the schemas' field metadata by `python -m replicate.schema docs/config.md`;",
        "do not edit by hand. Each default is written once, in the dataclass that declares it",
        "(`replicate/models/`, `replicate/agent.py`, `replicate/schema.py`). A wrong type or an",
        "unknown key is refused when the config is composed.",
        "",
    ]
    for title, intro, cls in sections:
        out += [f"## {title}", "", intro, "", parameter_table(((title, cls, ("kind",)),), part_column=False), ""]
    unset = [f"`{f.name}`" for f in dataclasses.fields(Config) if f.default is MISSING]
    out += [
        f"{', '.join(unset)} at the top level are chosen by config groups (`node=body|buoy`, "
        "`agent=qlearning`; each experiment chooses its own options).",
        "",
    ]
    return "\n".join(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0] if argv else "docs/config.md")
    path.write_text(config_reference())
    print(f"config reference: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
