"""Validate a composed config into a :class:`Job`: its node, agent, rewards and options built and
checked, where it writes, and the key that recognises a completed run of it."""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import re
import sys
from importlib import resources
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from replicate import schema, validation
from replicate.agent import QLearning
from replicate.compose import CONFIG_MODULE, check_keys, explain, unknown_key
from replicate.errors import ConfigError, check_int
from replicate.experiments import EXPERIMENTS, Experiment
from replicate.models.node import check_node, node_class
from replicate.rewards import get_reward

#: Keys that do not change an experiment's numbers, ignored when recognising a completed run.
VOLATILE_KEYS = ("progress", "skip_completed", "paths")


@dataclasses.dataclass
class Job:
    """Everything a run needs, validated: what :func:`validate` builds from a config.

    ``sweep`` is the job's overrides in a Hydra multirun, else None; ``comparable`` is the
    resolved config without :data:`VOLATILE_KEYS`, with the SHA-256 of any user reward's code.
    """

    name: str
    experiment: Experiment
    node: object
    agent: object
    rewards: list
    reward_params: dict
    options: object
    seed: int
    n_seeds: int
    fix_environment: bool
    show_progress: bool
    results_dir: Path
    figures_dir: Path
    sweep: list | None
    skip_completed: bool
    resolved: dict
    comparable: dict
    clip_rewards: bool = False


def validate(cfg: DictConfig) -> Job:
    """Build the node, agent, rewards and options of ``cfg``; raise ConfigError on bad input
    (a missing value or a broken interpolation too, which OmegaConf finds only when read)."""
    try:
        check_keys(cfg)
        name = cfg.get("experiment")
        if name not in EXPERIMENTS:
            raise ConfigError("experiment", name, "one of " + ", ".join(EXPERIMENTS) + " (choose with +exp=NAME)")
        seed = check_int("seed", cfg.seed, minimum=0)
        n_seeds = check_int("n_seeds", cfg.n_seeds, minimum=1)
        node, agent, rewards = build_node(cfg), build(QLearning, cfg.agent, "agent"), _rewards(cfg)
        validation.check_rewards_fit_node(rewards, node)
        reward_params = _container(cfg.get("reward_params"), {})
        validation.check_reward_params(rewards, reward_params)
        options_type = OmegaConf.get_type(cfg, "options") if "options" in cfg else None
        if options_type is not schema.OPTIONS[name] and not (options_type in (dict, None) and not cfg.get("options")):
            how = f"the options of {name} (conf/exp/{name}.yaml chooses them: override /options: {name})"
            raise ConfigError("options", _container(cfg.get("options"), {}), how)
        options = OmegaConf.to_object(cfg.options) if cfg.get("options") else schema.OPTIONS[name]()
        results_dir, figures_dir, sweep = output_dirs(cfg, name)
        resolved = OmegaConf.to_container(cfg, resolve=True)
        comparable = {k: v for k, v in resolved.items() if k not in VOLATILE_KEYS}
        if code := reward_code(rewards):  # a student's reward file edited since the last run makes the run differ
            comparable["reward_code_sha256"] = code
        return Job(
            name=name,
            experiment=EXPERIMENTS[name],
            node=node,
            agent=agent,
            rewards=rewards,
            reward_params=reward_params,
            options=options,
            seed=seed,
            n_seeds=n_seeds,
            fix_environment=_flag(cfg, "fix_environment", False),
            show_progress=_flag(cfg, "progress", sys.stderr.isatty()),
            results_dir=results_dir,
            figures_dir=figures_dir,
            sweep=sweep,
            skip_completed=_flag(cfg, "skip_completed", sweep is not None),
            resolved=resolved,
            comparable=comparable,
            clip_rewards=_flag(cfg, "clip_rewards", False),
        )
    except OmegaConfBaseException as exc:
        raise explain(exc, []) from None


def _container(value, default):
    """A config value as plain Python (lists and dicts), ``default`` for null."""
    if value is None:
        return default
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def _rewards(cfg) -> list:
    """The run's rewards, a list (``rewards=R1`` is ``[R1]``)."""
    rewards = _container(cfg.get("rewards"), [])
    return rewards if isinstance(rewards, list) else [rewards]


def _flag(cfg, key: str, default: bool) -> bool:
    value = cfg.get(key)
    if value is None:
        return default
    if not isinstance(value, bool):
        raise ConfigError(key, value, "true, false or null (automatic)")
    return value


def build(cls, section, key: str):
    """``cls(**section)``: the section's keys and types were checked against the schema when
    composing; the class checks the values (ranges, lengths) itself."""
    values = OmegaConf.to_container(section, resolve=True) if OmegaConf.is_config(section) else dict(section)
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})
    except ConfigError:
        raise
    except (TypeError, ValueError, IndexError) as exc:  # a check the class lacks: still one line
        raise ConfigError(key, "...", f"valid {cls.__name__} arguments: {type(exc).__name__}: {exc}") from None


def build_node(cfg):
    """The node of ``cfg.node``: the class its ``_target_`` names (``node=body``, ``node=buoy``,
    or a ``conf/node/<name>.yaml`` of the user's, whose keys are checked here against the
    class's fields), built from the section's other keys."""
    section = OmegaConf.to_container(cfg.node, resolve=True)
    cls = node_class(section.pop("_target_", None))
    if OmegaConf.get_type(cfg.node) is dict and dataclasses.is_dataclass(cls):
        names = [f.name for f in dataclasses.fields(cls) if f.init]
        for key in section:
            if key not in names:
                raise unknown_key(f"node.{key}", section[key], names)
    node = build(cls, section, "node")
    check_node(node)
    return node


def reward_code(rewards) -> dict:
    """SHA-256 of the code of every user reward of a run (the paper's are in the package's own
    fingerprint): the whole file of ``file.py:function``, the module's source of
    ``module:function``. Part of the completeness key, so an edited reward reruns."""
    out = {}
    for spec in (spec for spec in rewards if isinstance(spec, str) and ":" in spec):
        where = spec.rpartition(":")[0]
        if where.endswith(".py"):
            text = Path(where).expanduser().resolve().read_bytes()
        else:
            text = inspect.getsource(inspect.getmodule(get_reward(spec).fn)).encode()
        out[spec] = hashlib.sha256(text).hexdigest()
    return out


def hydra_job():
    """(sweep folder, job folder name, overrides) of the running Hydra multirun job, else None."""
    hc = HydraConfig.get() if HydraConfig.initialized() else None
    if hc is None or hc.mode != RunMode.MULTIRUN:
        return None
    return Path(hc.sweep.dir), str(hc.sweep.subdir), list(hc.overrides.task)


def output_dirs(cfg, name: str) -> tuple[Path, Path, list | None]:
    """(results folder, figures folder, the sweep job's overrides or None).

    ``data/results/<name>/`` and ``paper/figures/`` for the replication's own run; a run with
    other rewards or reward parameters writes both into ``data/results/<name>-<label>/``
    (:func:`own_label`); in a Hydra multirun every job writes both into its own sweep folder
    (``data/sweeps/<name>/<the sweep's overrides>/<the job's>/``), so parallel jobs never share a file.
    """
    if job := hydra_job():
        sweep_dir, folder, overrides = job
        return sweep_dir / folder, sweep_dir / folder, overrides
    if label := own_label(cfg, name):
        own = Path(cfg.paths.results) / f"{name}-{label}"
        return own, own, None
    return Path(cfg.paths.results) / name, Path(cfg.paths.figures), None


def own_label(cfg, name: str) -> str | None:
    """A folder label for a run whose rewards or reward parameters differ from the
    experiment's own (a student's run), so that it never overwrites the replication's
    results; None for the experiment's own rewards. The label names the rewards, with a short
    hash of the reward parameters where they differ. (Other keys, such as a node's voltage,
    are the replication's own sensitivity questions and write the experiment's folder; set
    ``paths.results`` to keep such a run apart.)"""
    path = resources.files(CONFIG_MODULE).joinpath("exp", f"{name}.yaml")  # read without composing
    exp = OmegaConf.to_container(OmegaConf.load(str(path)), resolve=False) if path.is_file() else {}
    own_params = {**schema.default_reward_params(), **exp.get("reward_params", {})}
    rewards = _rewards(cfg)
    params = json.loads(json.dumps(_container(cfg.get("reward_params"), {}), sort_keys=True, default=str))
    same_params = params == json.loads(json.dumps(own_params, default=str))
    own_rewards = exp.get("rewards", list(schema.Config().rewards))
    if same_params and [str(r).upper() for r in rewards] == [str(r).upper() for r in own_rewards]:
        return None
    label = "-".join(re.sub(r"[^A-Za-z0-9._]+", "_", str(r).rpartition(":")[2] or str(r)) for r in rewards)[:60]
    if not same_params:
        label += "-" + hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:6]
    return label
