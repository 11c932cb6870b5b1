"""The schemas of the command line's configs, and the config reference generated from them.

The command line (:mod:`replicate.cli`) registers these dataclasses in Hydra's ConfigStore and
composes every run against them, so a wrong type or an unknown key is rejected by the schema.
The node and agent schemas are the library's own parameter classes (each field's default,
unit and source written once, in its metadata, see :mod:`replicate.params`), and so are the
experiments' options classes (:mod:`replicate.experiments.spec`). This module knows nothing of Hydra:
``python -m replicate.schema docs/config.md`` writes the config reference.

Reward parameters stay open (a student's reward may take its own); what the run's rewards do
not take is refused after composing: a key of ``reward_params`` that is new, or whose value
differs from the default here, must be an argument of at least one reward of the run (a value
that no reward reads cannot change a number, so it is always a mistake). The defaults
themselves are the paper's values and are never refused.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

from omegaconf import MISSING

from replicate import paper
from replicate.agent import QLearning
from replicate.experiments import EXPERIMENTS, spec
from replicate.experiments.spec import DQNSettings, NoOptions, listed
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.params import format_value, param, parameters


# --- nodes and agent: the library's classes, with the class a config builds ---------------------
@dataclass(frozen=True)
class BodyNodeConfig(BodyNode):
    """``node=body``: :class:`~replicate.models.body_node.BodyNode`'s fields and its class."""

    _target_: str = "replicate.models.body_node.BodyNode"


@dataclass(frozen=True)
class BuoyConfig(Buoy):
    """``node=buoy``: :class:`~replicate.models.buoy.Buoy`'s fields and its class; the solar
    trace is cached under ``paths.cache``."""

    cache_dir: Optional[str] = param(
        "${paths.cache}/solar",
        doc="where the clear-sky trace is cached (null: not cached); the trace is computed once per scenario",
    )
    _target_: str = "replicate.models.buoy.Buoy"


#: The package's node schemas (config group ``node``, typed when composed). Another node is a
#: ``conf/node/<name>.yaml`` naming its class with ``_target_`` (docs/new_node.md).
NODES = {"body": BodyNodeConfig, "buoy": BuoyConfig}
#: Agent schemas (config group ``agent``).
AGENTS = {"qlearning": QLearning}


# --- reward parameters ------------------------------------------------------------------------
@dataclass
class RewardParams:
    """The paper's reward parameters, the default ``reward_params`` of every run (the same as
    the paper's reward functions' keyword defaults, :mod:`replicate.rewards`). More keys may be added
    (``+reward_params.my_weight=0.4``) for rewards that take them."""

    beta: float = param(
        paper.BETA,
        unit="1",
        doc="balancing parameter of R1 and R2, in [0, 1]",
        source="paper: beta = 0.3 for Figure 3 and Table 5",
    )
    delta_b_reading: str = param(
        "max_step_drain",
        doc="scaling of B_r(t) - B_r(t-1) in R1, R3 (and R5's literal reading): max_step_drain or capacity_fraction",
        source="assumption: the paper's scale is ambiguous; max_step_drain makes the "
        "term span about [-1, 0], like the performance term it is balanced against",
    )
    r5_reading: str = param(
        "consumption",
        doc="E in R5: consumption, net_consumption or battery_difference",
        source='paper, text of R5: "difference between the normalized Fm and the energy '
        "consumption\"; the equation's literal reading is battery_difference",
    )
    rho: Tuple[float, ...] = param(
        paper.RHO,
        unit="1",
        doc="R6's rho1..rho4 over the battery bands 75/50/25 %",
        source="paper, Eq. R6: rho = (1, 0.6, 0.3, 0)",
    )


def default_reward_params() -> dict:
    return {name: listed(v) for name, v in dataclasses.asdict(RewardParams()).items()}


# --- experiments' options: the experiments' own classes (replicate.experiments.spec) ----------
#: Each experiment's options schema (config group ``options``, chosen by conf/exp/<name>.yaml).
OPTIONS = {name: getattr(spec, e.options) for name, e in EXPERIMENTS.items()}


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
    head = "| part | key | value | unit |" if part_column else "| key | default | unit | meaning |"
    rows = [head + " source or assumption |", "|---|---|---|---|---|"]
    for part, cls, skip in parts:
        for p in (p for p in parameters(cls) if p.name not in skip):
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
        out += [f"## {title}", "", intro, "", parameter_table(((title, cls, ("_target_",)),), part_column=False), ""]
    unset = [f"`{f.name}`" for f in dataclasses.fields(Config) if f.default is MISSING]
    out += [
        f"{', '.join(unset)} at the top level are chosen by config groups (`node=body|buoy`, "
        "`agent=qlearning`; each experiment chooses its own options).",
        "",
    ]
    return "\n".join(out)


def main(argv=None) -> int:
    path = Path(next(iter(sys.argv[1:] if argv is None else argv), "docs/config.md"))
    path.write_text(config_reference())
    print(f"config reference: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
