"""Validate a composed config into a :class:`Job`: its node, agent, rewards and options built and
checked, where it writes, and the key that recognises a completed run of it."""

from __future__ import annotations

import ast
import collections
import copy
import dataclasses
import hashlib
import importlib.util
import inspect
import json
import re
import sys
import sysconfig
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from replicate import schema, validation
from replicate.agent import QLearning
from replicate.compose import check_keys, explain, unknown_key
from replicate.errors import ConfigError, check_int
from replicate.experiments import EXPERIMENTS, Experiment
from replicate.experiments.spec import RunSpec
from replicate.models.node import check_node, node_class
from replicate.rewards import get_reward

#: Keys that do not change an experiment's numbers, ignored when recognising a completed run.
VOLATILE_KEYS = ("progress", "skip_completed", "paths")
#: Folders of installed packages, whose modules are not a student's code (:func:`user_sources`).
SITE = {"site-packages", "dist-packages"}


@dataclasses.dataclass
class Job:
    """Everything a run needs, validated: what :func:`validate` builds from a config.

    ``spec`` is what the experiment is run with (node, agent, rewards, seeds); ``sweep`` is the
    job's overrides in a Hydra multirun, else None; ``comparable`` is :func:`comparable_config`,
    with the SHA-256 of any user reward's code (:func:`reward_code`).
    """

    name: str
    experiment: Experiment
    spec: RunSpec
    options: object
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
        seed, n_seeds = check_int("seed", cfg.seed, minimum=0), check_int("n_seeds", cfg.n_seeds, minimum=1)
        rewards = _listed(_container(cfg.get("rewards"), []))  # rewards=R1 is [R1]
        node, agent = build_node(cfg), build(QLearning, cfg.agent, "agent")
        if any(str(spec).lower() == "zoo" for spec in rewards):
            from replicate.analysis.arms import expand_zoo

            rewards = expand_zoo(rewards, node.name)
        validation.check_rewards_fit_node(rewards, node)
        reward_params = _container(cfg.get("reward_params"), {})
        validation.check_reward_params(rewards, reward_params)
        options_type = OmegaConf.get_type(cfg, "options") if "options" in cfg else None
        if options_type is not schema.OPTIONS[name] and not (options_type in (dict, None) and not cfg.get("options")):
            how = f"the options of {name} (conf/exp/{name}.yaml chooses them: override /options: {name})"
            raise ConfigError("options", _container(cfg.get("options"), {}), how)
        options = OmegaConf.to_object(cfg.options) if cfg.get("options") else schema.OPTIONS[name]()
        resolved, comparable = OmegaConf.to_container(cfg, resolve=True), comparable_config(cfg)
        if code := reward_code(rewards):  # a student's code edited since the last run makes the run differ
            comparable["reward_code_sha256"] = code
        results_dir, figures_dir, sweep = output_dirs(cfg, name, comparable)
        return Job(
            name=name,
            experiment=EXPERIMENTS[name],
            spec=RunSpec(node, agent, rewards, reward_params, seed, n_seeds, _flag(cfg, "fix_environment", False)),
            options=options,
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


def _listed(value) -> list:
    return value if isinstance(value, list) else [value]


def _flag(cfg, key: str, default: bool) -> bool:
    """A boolean key (the schema types it: :func:`~replicate.compose.compose_overrides` refuses
    anything but true, false or null), ``default`` for null."""
    value = cfg.get(key)
    return default if value is None else value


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
    fingerprint): its file (``file.py:function``, or the module of ``module:function``) and every
    module that file imports from outside the installed packages (:func:`user_sources`). Part
    of the completeness key, so an edit to any of them reruns."""
    out = {}
    for spec in (spec for spec in rewards if isinstance(spec, str) and ":" in spec):
        where = spec.rpartition(":")[0]
        path = where if where.endswith(".py") else inspect.getsourcefile(inspect.getmodule(get_reward(spec).fn))
        sources = user_sources(Path(path).expanduser())
        out[spec] = hashlib.sha256(b"".join(source.read_bytes() for source in sources)).hexdigest()
    return out


def user_sources(path: Path) -> list[Path]:
    """``path`` and every module it imports, transitively, that is neither in the standard library,
    an installed package (site-packages) nor this package: a helper module beside a reward file."""
    installed = [Path(sysconfig.get_paths()[k]).resolve() for k in ("stdlib", "platstdlib", "purelib", "platlib")]
    installed.append(Path(__file__).resolve().parent)
    found, todo = [], [(Path(path).resolve(), None)]
    while todo:
        file, module = todo.pop()
        if file in found:
            continue
        found.append(file)
        try:
            tree = ast.parse(file.read_bytes())
        except (SyntaxError, ValueError):  # hashed, its imports not followed: running it will say what is wrong
            continue
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom):  # the module, and each name as a submodule (from . import x)
                base = "." * node.level + (node.module or "")
                names = [base, *(f"{base}.{a.name}".replace("..", ".") for a in node.names)]
            package = module if file.name == "__init__.py" else (module or "").rpartition(".")[0]
            for name in names:
                try:  # a relative import without a package, a function's name, a module without a spec
                    spec = importlib.util.find_spec(name, package or None)
                except (ImportError, ValueError, AttributeError):
                    continue
                origin = Path(spec.origin).resolve() if spec and spec.origin and spec.origin.endswith(".py") else None
                if origin and not any(origin.is_relative_to(p) for p in installed) and not SITE & set(origin.parts):
                    todo.append((origin, spec.name))
    return found


def hydra_job():
    """(sweep folder, job folder name, overrides) of the running Hydra multirun job, else None."""
    hc = HydraConfig.get() if HydraConfig.initialized() else None
    if hc is None or hc.mode != RunMode.MULTIRUN:
        return None
    return Path(hc.sweep.dir), str(hc.sweep.subdir), list(hc.overrides.task)


def output_dirs(cfg, name: str, comparable: dict) -> tuple[Path, Path, list | None]:
    """(results folder, figures folder, the sweep job's overrides or None).

    ``data/results/<name>/`` and ``paper/figures/`` for the experiment's own configuration; a run
    of another (``comparable`` differs from :func:`own_config` in a key that changes numbers)
    writes both into ``data/results/<name>-<label>/`` (:func:`own_label`); in a Hydra multirun
    every job writes both into its own sweep folder (``data/sweeps/<name>/<the sweep's overrides>/<the job's>/``), so
    parallel jobs never share a file.
    """
    if job := hydra_job():
        sweep_dir, folder, overrides = job
        return sweep_dir / folder, sweep_dir / folder, overrides
    if label := own_label(name, comparable):
        own = Path(cfg.paths.results) / f"{name}-{label}"
        return own, own, None
    return Path(cfg.paths.results) / name, Path(cfg.paths.figures), None


def comparable_config(cfg) -> dict:
    """``cfg`` resolved, without :data:`VOLATILE_KEYS`, as JSON would give it back: what a run's
    numbers depend on. Interpolations of ``paths`` are read with their defaults, so that where
    a trace is cached (``node.cache_dir``, ``${paths.cache}/solar``) changes no key."""
    cfg = copy.deepcopy(cfg)
    cfg.paths = schema.Paths()
    resolved = OmegaConf.to_container(cfg, resolve=True)
    return json.loads(json.dumps({k: v for k, v in resolved.items() if k not in VOLATILE_KEYS}, default=str))


#: Each experiment's own configuration, once known (:func:`own_config`).
_OWN: dict[str, dict] = {}


def own_config(name: str, known: dict | None = None) -> dict:
    """The experiment's own configuration: :func:`comparable_config` of ``+exp=<name>`` composed
    without overrides (the one configuration that writes ``data/results/<name>/``); ``known``:
    it, where the caller has it (the main job's, which composes each experiment once)."""
    from replicate.compose import compose_experiment

    if known is not None:
        _OWN.setdefault(name, known)
    if name not in _OWN:
        _OWN[name] = comparable_config(compose_experiment(name))
    return _OWN[name]


def _leaves(tree, prefix: str = "") -> dict:
    """A nested dict's leaves by dotted key (``{"node": {"days": 7}}`` -> ``{"node.days": 7}``)."""
    if not isinstance(tree, dict) or not tree:
        return {prefix: tree}
    return {k: v for key, sub in tree.items() for k, v in _leaves(sub, f"{prefix}.{key}" if prefix else key).items()}


def differing_keys(name: str, comparable: dict | None) -> dict:
    """The keys in which ``comparable`` (a run's :func:`comparable_config`) differs from the
    experiment's own, with their values in it: ``{"n_seeds": 50}``. A section in which more
    than two keys differ (``node=buoy``) is one key, its value those keys' values."""
    own = own_config(name)  # of the config's keys only: not those a Job adds (reward_code_sha256)
    this = {k: v for k, v in (comparable or {}).items() if k in own}
    own, this = _leaves(own), _leaves(this) if this else {}
    keys = sorted(k for k in own.keys() | this.keys() if own.get(k) != this.get(k))
    sections = collections.Counter(k.partition(".")[0] for k in keys)
    out = {}
    for key in keys:
        if sections[section := key.partition(".")[0]] > 2:
            out.setdefault(section, {})[key] = this.get(key)
        else:
            out[key] = this.get(key)
    return out


def own_label(name: str, comparable: dict) -> str | None:
    """A short folder label for a run whose configuration is not the experiment's own
    (:func:`differing_keys`), so that it never overwrites the replication's results; None for
    the experiment's own. Deterministic: the rewards' names where they differ, then
    ``key=value`` per differing key (``n_seeds=50__node.voltage_v=3.0``), with a short hash of
    the differences where a value is too long to name (``node-h1a2b3c4d``)."""
    differs = differing_keys(name, comparable)
    if not differs:
        return None
    parts, named = [], True
    for key, value in differs.items():
        text = value if isinstance(value, str) else json.dumps(value)
        if key == "rewards":  # their function names
            parts.insert(
                0, "-".join(re.sub(r"[^A-Za-z0-9._]+", "_", str(r).rpartition(":")[2]) for r in _listed(value))
            )
        else:
            short = re.fullmatch(r"[A-Za-z0-9._-]{1,16}", text)
            parts.append(f"{key}={text}" if short else key)
            named = named and bool(short)
    label = "__".join(parts)
    if len(label) > 80 or not named:
        label = f"{label[:60]}-h{hashlib.sha256(json.dumps(differs, sort_keys=True).encode()).hexdigest()[:9]}"
    return label
