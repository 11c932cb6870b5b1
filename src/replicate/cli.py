"""The command line: the only module that knows Hydra.

``python -m replicate +exp=fig3`` composes ``conf/config.yaml`` with ``conf/exp/fig3.yaml``
against the schemas of :mod:`replicate.schema` (registered here in Hydra's ConfigStore), then
runs in five steps: compose (:func:`compose_overrides`), validate (:func:`validate` builds the
node, agent, rewards and options), resume check (:func:`already_done`), run (:func:`execute`)
and write (:func:`write`) ``data/results/fig3/`` and ``paper/figures/fig3.png``.
``python -m replicate.all`` runs every experiment, in parallel worker processes. A user mistake, Hydra-level ones
included (an unknown experiment, key or group option, a wrong type, a malformed override),
ends with a one-line message and exit code 2.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import sys
import time
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from replicate import outputs, preflight, progress, sweeps
from replicate.agent import QLearning
from replicate.errors import ConfigError, RewardError, check_int

CONFIG_PATH = "pkg://replicate.conf"
CONFIG_MODULE = "replicate.conf"
sweeps.watch_parent()  # in a sweep's worker (loky, submitit local): end with the sweep's process
# hydra.sweep.subdir: a portable job folder name from the job's overrides (replicate.sweeps).
if not OmegaConf.has_resolver("replicate_job_folder"):
    OmegaConf.register_new_resolver(
        "replicate_job_folder", lambda overrides, exclude=(): sweeps.job_folder_name(overrides, exclude)
    )


def _experiments() -> dict:
    from functools import partial

    from replicate.experiments import body, buoy, coursework, dqn, rho_sweep

    figures = {name: partial(buoy.run_buoy_figure, figure=name) for name in ("fig4", "fig5", "fig6", "fig7", "fig8")}
    return {
        "fig3": body.run_fig3,
        "table5": body.run_table5,
        "body_sensitivity": body.run_body_sensitivity,
        **figures,
        "learning_time": buoy.run_learning_time,
        "learning_time_sensitivity": buoy.run_sensitivity,
        "dqn": dqn.run_dqn,
        "diagnose": coursework.run_diagnose,
        "buoy_rewards": coursework.run_buoy_rewards,
        "rho_sweep": rho_sweep.run_rho_sweep,
    }


#: Experiments whose work the main job shares among its workers: each takes ``part=(k, m)``
#: (returns part k of m) and ``parts=[...]`` (makes its result from the m parts).
SPLIT = ("body_sensitivity", "dqn")


#: Experiments in the order ``python -m replicate.all`` runs them.
ORDER = (
    "fig3",
    "table5",
    "body_sensitivity",
    "fig4",
    "fig5",
    "fig6",
    "fig7",
    "fig8",
    "learning_time",
    "learning_time_sensitivity",
    "dqn",
    "diagnose",
    "buoy_rewards",
    "rho_sweep",
)
#: Experiments that need an optional extra: name -> (module it needs, extra).
NEEDS = {"dqn": ("stable_baselines3", "rl")}


class KeyMessageError(ConfigError):
    """A ConfigError whose one-line message is written out (an unknown key and its nearest valid one)."""

    def __init__(self, key: str, value, allowed: str, message: str):
        super().__init__(key, value, allowed)
        self.args = (message,)


# --- compose ------------------------------------------------------------------------------------
def register_configs() -> None:
    """Register the schemas of :mod:`replicate.schema` in Hydra's ConfigStore (idempotent)."""
    from hydra.core.config_store import ConfigStore

    from replicate import schema

    def editable(cls):
        node = OmegaConf.structured(cls)
        OmegaConf.set_readonly(node, False)  # the node classes are frozen; their configs are overridden
        return node

    cs = ConfigStore.instance()
    if "replicate_schema.yaml" in cs.repo:
        return
    cs.store(name="replicate_schema", node=editable(schema.Config))
    for name, config_cls in schema.NODES.items():
        cs.store(group="node", name=name, node=editable(config_cls))
    for name, cls in schema.AGENTS.items():
        cs.store(group="agent", name=name, node=editable(cls))
    cs.store(group="options", name="none", node=editable(schema.NoOptions))
    for name, cls in schema.OPTIONS.items():
        if cls is not schema.NoOptions:
            cs.store(group="options", name=name, node=editable(cls))


def compose_overrides(overrides) -> DictConfig:
    """The config that ``python -m replicate OVERRIDES`` runs, checked against the schemas.

    Raises:
        ConfigError: a Hydra-level failure (unknown experiment or group option, malformed
            override, a second ``+exp``, a wrong type, an unknown key), in one line.
    """
    from hydra import compose, initialize_config_module
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    overrides = list(overrides)
    register_configs()
    try:
        with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
            cfg = compose("config", overrides=overrides)
    except (HydraException, OmegaConfBaseException, ValueError) as exc:  # ValueError: Hydra's for group=null
        if isinstance(exc, ConfigError):
            raise
        raise explain(exc, overrides) from None
    check_keys(cfg)
    return cfg


def compose_experiment(name: str, overrides=()) -> DictConfig:
    """The composed config of ``+exp=name`` with ``overrides``, as the command line builds it.

    For notebooks and scripts: ``run(compose_experiment("fig3", ["n_seeds=30"]))`` does what
    ``python -m replicate +exp=fig3 n_seeds=30`` does.
    """
    return compose_overrides([f"+exp={name}", *overrides])


def override_section(line: str) -> str:
    """The top-level key or group an override sets: ``paths`` in ``paths.results=x``, ``hydra``
    in ``hydra/launcher=joblib`` or ``+hydra.job.chdir=true``."""
    return re.split(r"[./\[]", line.lstrip("+~").partition("=")[0], maxsplit=1)[0]


def _override_value(overrides, key: str):
    """The value the user gave ``key`` (``seed`` in ``seed=abc``), or None."""
    for line in overrides:
        k, eq, v = line.lstrip("+~").partition("=")
        if eq and (k == key or key.startswith(k + ".") or key.startswith(k + "[")):
            return v
    return None


_TYPE_WORDS = {
    "Integer": "an integer",
    "Float": "a number",
    "Boolean": "true or false",
    "String": "a string",
    "bool": "true or false",
}


def _allowed_type(message: str, element: bool) -> str:
    first = message.splitlines()[0]
    if "is not Optional" in first:
        return "a value, not null"
    if "is not a ListConfig, list or tuple" in first:
        return "a list [a, b, ...]"
    m = re.search(r"converted to (\w+)|not a valid (bool)", first)
    word = _TYPE_WORDS.get(m[1] or m[2], first) if m else first
    if element and word.startswith("a"):
        word = "a list of " + {"an integer": "integers", "a number": "numbers", "a string": "strings"}.get(word, word)
    return word


def unknown_key(key: str, value, valid) -> ConfigError:
    """``n_seed: unknown key; did you mean n_seeds?``, with the valid keys."""
    prefix, _, leaf = key.rpartition(".")
    valid = list(valid)
    near = difflib.get_close_matches(leaf, valid, n=1)
    where = f"keys of {prefix}" if prefix else "top-level keys"
    if not valid:
        hint = "this experiment takes no options" if prefix == "options" else f"{prefix} takes no keys"
    else:
        hint = (
            f"did you mean {prefix + '.' if prefix else ''}{near[0]}? " if near else ""
        ) + f"({where}: {', '.join(valid)})"
    return KeyMessageError(key, value, hint, f"{key}: unknown key; {hint}")


def explain(exc, overrides) -> ConfigError:
    """A Hydra or OmegaConf composition error as a one-line ConfigError naming the key and what
    is allowed."""
    from hydra.errors import MissingConfigException, OverrideParseException
    from omegaconf.errors import (
        ConfigAttributeError,
        ConfigKeyError,
        InterpolationResolutionError,
        MissingMandatoryValue,
        ValidationError,
    )

    message = str(exc)
    cause = exc.__cause__ if exc.__cause__ is not None else exc
    if isinstance(exc, MissingConfigException):
        m = re.search(r"Could not find '([^']+)'", message)
        group, _, choice = (m[1] if m else "config").rpartition("/")
        options = sorted(exc.options or [])
        how = " (choose with +exp=NAME)" if group == "exp" else f" (choose with {group}=NAME)"
        return ConfigError(
            group or "config", choice, ("one of " + ", ".join(options) if options else "an existing config") + how
        )
    m = re.match(r"Multiple values for (\S+?)\.", message)
    if m:
        group = m[1]
        given = [line.partition("=")[2] for line in overrides if line.lstrip("+~").partition("=")[0] == group]
        return ConfigError(
            group,
            given[-1] if given else None,
            f"one {group} per run (given: {', '.join(given)}); run several with -m +{group}=" + ",".join(given),
        )
    if isinstance(exc, OverrideParseException):
        from hydra.core.override_parser.overrides_parser import OverridesParser

        parser = OverridesParser.create()
        for line in overrides:
            try:
                parser.parse_override(line)
            except Exception:
                return ConfigError(
                    "override",
                    line,
                    "key=value, +key=value or group=option in Hydra's override "
                    "grammar (quote values with special characters)",
                )
        return ConfigError("override", " ".join(overrides), "overrides in Hydra's override grammar")
    if isinstance(cause, (ConfigAttributeError, ConfigKeyError)) and getattr(cause, "full_key", None):
        key = cause.full_key
        valid = (
            [f.name for f in dataclasses.fields(cause.object_type)]
            if dataclasses.is_dataclass(cause.object_type)
            else [k for k in (cause.parent_node or {}) if k != "_target_"]  # a YAML node's own keys
        )
        if key.rpartition(".")[2] in valid:  # ~key on a key of the schema
            return ConfigError(key, None, "a value: a key of the schema cannot be deleted (set it instead)")
        return unknown_key(key, _override_value(overrides, key), valid)
    if isinstance(cause, ValidationError) and getattr(cause, "full_key", None):
        element = bool(re.search(r"\[\d+\]$", cause.full_key))
        key = re.sub(r"\[\d+\]$", "", cause.full_key)
        return ConfigError(key, _override_value(overrides, key), _allowed_type(str(cause), element))
    if isinstance(cause, MissingMandatoryValue):
        return ConfigError(
            cause.full_key or "config", "???", "a value (this key has none: it was deleted or never set)"
        )
    if isinstance(cause, InterpolationResolutionError):
        key = cause.full_key or "config"
        return ConfigError(
            key,
            _override_value(overrides, key),
            "an interpolation of an existing key (" + str(cause).splitlines()[0] + ")",
        )
    if message.startswith("Config group override must be"):  # group=null
        group = next((line.partition("=")[0] for line in overrides if line.endswith("=null")), "group")
        return ConfigError(group, None, f"an option of {group}, not null (choose with {group}=NAME; see --help)")
    return ConfigError("overrides", " ".join(overrides), message.splitlines()[0] if message else type(exc).__name__)


def check_keys(cfg, prefix: str = "") -> None:
    """Refuse a key that the schema of its section does not declare (``+n_seed=5``: Hydra adds
    a ``+key`` even to a structured config)."""
    schema_cls = OmegaConf.get_type(cfg)
    if not dataclasses.is_dataclass(schema_cls):
        return
    names = [f.name for f in dataclasses.fields(schema_cls)]
    for key in cfg.keys():
        node = cfg._get_node(key)
        if key not in names:
            raise unknown_key(prefix + str(key), node._value(), names)
        if isinstance(node, DictConfig) and not node._is_none() and not node._is_missing():
            check_keys(node, f"{prefix}{key}.")


# --- validate -----------------------------------------------------------------------------------
def _container(value, default):
    """A config value as plain Python (lists and dicts), ``default`` for null."""
    if value is None:
        return default
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def _tuples(values: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}


def check_rewards_fit_node(rewards, node) -> None:
    """A paper reward registered for one node is refused on another (R6 on the body node)."""
    from replicate.rewards import REWARDS, get_reward

    for spec in rewards:
        reward = get_reward(spec)
        if reward.node is not None and reward.node != node.name:
            own = [r.name for r in REWARDS.values() if r.node == node.name]
            paper = (f"{own[0]}-{own[-1]}" if len(own) > 2 else ", ".join(own)) if own else ""
            raise ConfigError(
                "rewards",
                spec,
                f"rewards for the {node.name} node: " + (f"the paper's {paper} or your own" if own else "your own"),
            )


def check_reward_params(rewards, params: dict) -> None:
    """Refuse a ``reward_params`` key that no reward of the run takes.

    Only keys that are new or differ from their default (:func:`replicate.schema.default_reward_params`,
    the paper's values) are checked: a setting no reward reads cannot change a number.
    """
    import inspect

    from replicate import schema
    from replicate.rewards import get_reward

    defaults = schema.default_reward_params()
    rewards = [get_reward(spec) for spec in rewards]
    takes = {}
    for reward in rewards:
        args = reward.arguments
        if any(a.kind == a.VAR_KEYWORD for a in args):
            return  # takes anything
        takes[reward.name] = [a.name for a in args if a.kind != a.VAR_POSITIONAL]
    for key, value in params.items():
        if key in defaults and defaults[key] == value:
            continue
        if any(key in names for names in takes.values()):
            continue
        parameters = {
            r.name: [a.name for a in r.arguments if a.default is not inspect.Parameter.empty] for r in rewards
        }
        said = "; ".join(f"{name} takes {', '.join(p) or 'none'}" for name, p in parameters.items())
        near = difflib.get_close_matches(key, sorted({p for ps in parameters.values() for p in ps}), n=1)
        hint = f"no reward of this run takes it{f' (did you mean {near[0]}?)' if near else ''}; {said}"
        raise KeyMessageError(f"reward_params.{key}", value, hint, f"reward_params.{key}: {hint}")


def build(cls, section, key: str, **extra):
    """``cls(**section)``: the section's keys and types were checked against the schema when
    composing; the class checks the values (ranges, lengths) itself."""
    values = OmegaConf.to_container(section, resolve=True) if OmegaConf.is_config(section) else dict(section)
    values.update(extra)
    try:
        return cls(**_tuples(values))
    except ConfigError:
        raise
    except (TypeError, ValueError, IndexError) as exc:  # a check the class lacks: still one line
        raise ConfigError(key, "...", f"valid {cls.__name__} arguments: {type(exc).__name__}: {exc}") from None


def build_node(cfg):
    """The node of ``cfg.node``: the class its ``_target_`` names (``node=body``, ``node=buoy``,
    or a ``conf/node/<name>.yaml`` of the user's, whose keys are checked here against the
    class's fields), built from the section's other keys."""
    from replicate.models.node import check_node, node_class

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


@dataclasses.dataclass
class Job:
    """Everything a run needs, validated: what :func:`validate` builds from a config."""

    name: str
    experiment: object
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
    sweep: bool
    skip_completed: bool
    resolved: dict
    comparable: dict
    clip_rewards: bool = False


def validate(cfg: DictConfig) -> Job:
    """Build the node, agent, rewards and options of ``cfg``; raise ConfigError on bad input
    (a missing value or a broken interpolation too, which OmegaConf finds only when read)."""
    from omegaconf.errors import OmegaConfBaseException

    try:
        return _validate(cfg)
    except OmegaConfBaseException as exc:
        raise explain(exc, []) from None


def _validate(cfg: DictConfig) -> Job:
    from replicate import schema

    check_keys(cfg)
    experiments = _experiments()
    name = cfg.get("experiment")
    if name not in experiments:
        raise ConfigError("experiment", name, "one of " + ", ".join(experiments) + " (choose with +exp=NAME)")
    seed = check_int("seed", cfg.seed, minimum=0)
    n_seeds = check_int("n_seeds", cfg.n_seeds, minimum=1)
    node = build_node(cfg)
    agent = build(QLearning, cfg.agent, "agent")
    rewards = _container(cfg.get("rewards"), [])
    if not isinstance(rewards, list):
        rewards = [rewards]
    check_rewards_fit_node(rewards, node)
    reward_params = _container(cfg.get("reward_params"), {})
    check_reward_params(rewards, reward_params)
    options_type = OmegaConf.get_type(cfg, "options") if "options" in cfg else None
    wanted = schema.OPTIONS.get(name, schema.NoOptions)
    if options_type is not wanted and not (options_type in (dict, None) and not cfg.get("options")):
        raise ConfigError(
            "options",
            _container(cfg.get("options"), {}),
            f"the options of {name} (conf/exp/{name}.yaml chooses them: override /options: {name})",
        )
    options = OmegaConf.to_object(cfg.options) if cfg.get("options") else wanted()
    results_dir, figures_dir, sweep = output_dirs(cfg, name)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    comparable = {k: v for k, v in resolved.items() if k not in VOLATILE_KEYS}
    code = reward_code(rewards)
    if code:  # a student's reward file edited since the last run makes the run differ
        comparable["reward_code_sha256"] = code
    return Job(
        name=name,
        experiment=experiments[name],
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
        skip_completed=_flag(cfg, "skip_completed", sweep),
        resolved=resolved,
        comparable=comparable,
        clip_rewards=_flag(cfg, "clip_rewards", False),
    )


def reward_code(rewards) -> dict:
    """SHA-256 of the code of every user reward of a run (the paper's are in the package's own
    fingerprint): the whole file of ``file.py:function``, the module's source of
    ``module:function``. Part of the completeness key, so an edited reward reruns."""
    import hashlib
    import inspect

    from replicate.rewards import get_reward

    out = {}
    for spec in rewards:
        if not isinstance(spec, str) or ":" not in spec:
            continue
        where = spec.rpartition(":")[0]
        if where.endswith(".py"):
            text = Path(where).expanduser().resolve().read_bytes()
        else:
            fn = get_reward(spec).fn
            text = inspect.getsource(inspect.getmodule(fn)).encode()
        out[spec] = hashlib.sha256(text).hexdigest()
    return out


# --- resume check, run, write -------------------------------------------------------------------
def already_done(job: Job, environment: dict) -> bool:
    """Whether the job may be skipped: asked to skip completed runs, and its folder holds one."""
    return job.skip_completed and is_complete(job.results_dir, job.comparable, environment)


def execute(job: Job, **extra):
    """Run the job's experiment (with ``extra`` keyword arguments, e.g. ``part``); returns (its
    ExperimentResult, compute seconds)."""
    start = time.perf_counter()
    from replicate.experiments.spec import RunSpec
    from replicate.rewards import clipping

    spec = RunSpec(job.node, job.agent, job.rewards, job.reward_params, job.seed, job.n_seeds, job.fix_environment)
    with progress.enabled(job.show_progress), clipping(job.clip_rewards):
        result = job.experiment(spec, job.options, **extra)
    return result, time.perf_counter() - start


def write(job: Job, result, elapsed: float, environment: dict) -> list[Path]:
    """Write the job's tables, texts, metadata and figures, each folder replaced whole."""
    files = {f"{stem}.csv": table.to_csv(index=False, float_format="%.6g") for stem, table in result.tables.items()}
    files.update(result.texts)
    files["metadata.json"] = outputs.dumps_json(
        {
            "experiment": job.name,
            "config": job.resolved,
            "seeds": {
                "seed": job.seed,
                "n_seeds": job.n_seeds,
                "fix_environment": job.fix_environment,
                "scheme": "run i, stream k (0 environment, 1 exploration): SeedSequence(seed, spawn_key=(i, k))",
            },
            "command": outputs.argv(),
            "compute_seconds": round(elapsed, 3),
            "environment": environment,
            "comparable_config": job.comparable,
            "summary": result.summary,
        }
    )
    if job.sweep:  # a job keeps the overrides it was run with (replicate.sweeps)
        files.update(sweeps.job_files(_hydra_job()[2]))
    figures = {job.figures_dir / f"{fig_name}.png": outputs.figure_png(fig) for fig_name, fig in result.figures.items()}
    written = outputs.write_experiment(job.results_dir, files, figures)
    print(
        f"{job.name}: {job.n_seeds} seeds in {elapsed:.1f} s -> {job.results_dir}/" + "".join(f", {p}" for p in figures)
    )
    if not job.sweep and job.results_dir.name != job.name:
        print(
            f"{job.name}: not the replication's own rewards or parameters, so written to {job.results_dir}/ "
            f"(the replication's results in {job.results_dir.parent / job.name}/ are untouched)"
        )
    return written


def run(cfg: DictConfig) -> list[Path]:
    """Run the experiment named by ``cfg.experiment`` and write its artefacts: validate, check
    whether it is already done, run, write."""
    import matplotlib

    if not _interactive():
        matplotlib.use("Agg")  # figures are written to files, never shown
    job = validate(cfg)
    environment = outputs.environment_metadata()
    if already_done(job, environment):
        print(
            f"{job.name}: already complete in {job.results_dir}/ (same config and code), skipped; "
            "rerun with skip_completed=false"
        )
        return []
    check_before_running(job)
    result, elapsed = execute(job)
    return write(job, result, elapsed, environment)


def check_before_running(job: Job) -> None:
    """The preflight (:func:`preflight_check`), then every reward tried on the node's states
    (:func:`replicate.validation.validate_rewards`): the checks of a run before its computation."""
    from replicate.validation import validate_rewards

    preflight_check(job)  # first: non-finite physics is the node's key, not the reward's fault
    validate_rewards(job.node, job.rewards, job.reward_params, allow_out_of_range=job.clip_rewards)


def preflight_check(job: Job) -> None:
    """Fail before any computation (:mod:`replicate.preflight`): folders writable, the cache
    usable, the disk not full, the arrays within the available memory, the physics finite."""
    folders = [
        ("hydra.sweep.dir" if job.sweep else "paths.results", job.results_dir, True),
        ("hydra.sweep.dir" if job.sweep else "paths.figures", job.figures_dir, False),
    ]
    if getattr(job.node, "cache_dir", None) is not None:
        folders.append(("paths.cache", Path(job.node.cache_dir), False))
    n_arms = preflight.batch_arms(job.experiment, job.rewards, job.reward_params, job.options)
    preflight.check_run(job.name, job.node, job.rewards, job.reward_params, n_arms, job.n_seeds, folders)


#: Keys that do not change an experiment's numbers, ignored when recognising a completed run.
VOLATILE_KEYS = ("progress", "skip_completed", "paths")


def _flag(cfg, key: str, default: bool) -> bool:
    value = cfg.get(key)
    if value is None:
        return default
    if not isinstance(value, bool):
        raise ConfigError(key, value, "true, false or null (automatic)")
    return value


def output_dirs(cfg, name: str) -> tuple[Path, Path, bool]:
    """Where an experiment writes: ``data/results/<name>/`` and ``paper/figures/`` for a single
    run; in a Hydra multirun, every job writes both into its own sweep folder
    (``data/sweeps/<name>/<overrides>/``), so parallel jobs never share a file."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        hc = HydraConfig.get()
        job_dir = Path(hc.sweep.dir) / str(hc.sweep.subdir)
        return job_dir, job_dir, True
    label = own_label(cfg, name)
    if label:  # not the replication's own run: its own folder, its figure inside it
        own = Path(cfg.paths.results) / f"{name}-{label}"
        return own, own, False
    return Path(cfg.paths.results) / name, Path(cfg.paths.figures), False


def experiment_defaults(name: str) -> dict:
    """The rewards and reward parameters of ``+exp=name`` as committed: the schema's defaults
    with ``conf/exp/<name>.yaml``'s own values, read without composing (this runs inside
    Hydra's app)."""
    from importlib import resources

    from replicate import schema

    path = resources.files(CONFIG_MODULE).joinpath("exp", f"{name}.yaml")
    exp = OmegaConf.to_container(OmegaConf.load(str(path)), resolve=False) if path.is_file() else {}
    return {
        "rewards": exp.get("rewards", list(schema.Config().rewards)),
        "reward_params": {**schema.default_reward_params(), **exp.get("reward_params", {})},
    }


def own_label(cfg, name: str) -> str | None:
    """A folder label for a run whose rewards or reward parameters differ from the
    experiment's own (a student's run), so that it never overwrites the replication's
    results; None for the experiment's own rewards. The label names the rewards, with a short
    hash of the reward parameters where they differ. (Other keys, such as a node's voltage,
    are the replication's own sensitivity questions and write the experiment's folder; set
    ``paths.results`` to keep such a run apart.)"""
    import hashlib
    import json
    import re

    try:
        own = experiment_defaults(name)
    except (OSError, KeyError, ValueError):
        return None
    rewards = _container(cfg.get("rewards"), [])
    rewards = rewards if isinstance(rewards, list) else [rewards]
    params = _container(cfg.get("reward_params"), {})

    def norm(value):
        return json.loads(json.dumps(value, sort_keys=True, default=str))

    same_rewards = [str(r).upper() for r in rewards] == [str(r).upper() for r in own["rewards"]]
    same_params = norm(params) == norm(own["reward_params"])
    if same_rewards and same_params:
        return None
    names = [re.sub(r"[^A-Za-z0-9._]+", "_", str(r).rpartition(":")[2] or str(r)) for r in rewards]
    label = "-".join(names)[:60]
    if not same_params:
        label += "-" + hashlib.sha256(json.dumps(norm(params), sort_keys=True).encode()).hexdigest()[:6]
    return label


def is_complete(results_dir: Path, comparable: dict, environment: dict) -> bool:
    """Whether ``results_dir`` holds a finished run of the same config by the same code.

    A run is finished once its folder exists (it is moved into place whole, so an interrupted
    run leaves none); "same code" means the same package versions and the same source and
    config files (:func:`replicate.outputs.code_fingerprint`).
    """
    import json

    if not outputs.verify_manifest(results_dir):  # every file listed, with its SHA-256
        return False
    path = Path(results_dir) / "metadata.json"
    if not path.exists():
        return False
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    before = meta.get("environment", {})
    same_code = before.get("packages") == environment.get("packages") and before.get("code_sha256") == environment.get(
        "code_sha256"
    )
    return same_code and meta.get("comparable_config") == json.loads(outputs.dumps_json(comparable))


def _interactive() -> bool:
    return "ipykernel" in sys.modules


def report_errors(fn, *args):
    """Call ``fn``; turn a user mistake into one line on stderr and exit code 2."""
    try:
        return fn(*args)
    except (ConfigError, RewardError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)


def precheck(argv) -> DictConfig | None:
    """Compose every job of the command line ``argv`` before Hydra runs it, so that a Hydra-level
    failure ends in one line and exit code 2 (Hydra itself prints several lines and exits 1).

    ``--help``, ``--cfg`` and multirun (``-m``, every job of the sweep) are checked the same way;
    a run that names its own config (``--config-dir``, ``--config-name``) is left to Hydra.

    Returns the composed config of a plain run (overrides only: none of Hydra's own keys, flags
    or ``${hydra:...}`` interpolations), which :func:`main` runs without composing it twice more through Hydra (about 0.5 s:
    with ``hydra.run.dir: .``, no output subdirectory and no logging set up, Hydra adds nothing
    to such a run); None for everything else.
    """
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra._internal.utils import get_args_parser
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = get_args_parser()

    def refuse(message):  # argparse would print its usage over several lines
        raise ConfigError("arguments", " ".join(argv), f"Hydra's command line ({message}; see --help)")

    parser.error = refuse
    args = parser.parse_args(argv)
    if args.shell_completion or args.config_path or args.config_dir or args.config_name or args.experimental_rerun:
        return
    jobs = [args.overrides]
    if args.multirun:
        try:
            parsed = OverridesParser.create().parse_overrides(args.overrides)
        except HydraException as exc:
            raise explain(exc, args.overrides) from None
        jobs = [job for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]
    composed = [compose_overrides(job) for job in jobs]
    flags = ("help", "hydra_help", "cfg", "resolve", "package", "run", "multirun", "info")
    hydras = [o for o in args.overrides if override_section(o) == "hydra" or "${hydra:" in o]
    return composed[0] if not (hydras or any(getattr(args, flag) for flag in flags)) else None


def main(argv=None) -> None:
    """``python -m replicate [overrides]``: check the overrides, then let Hydra run them (a plain
    run, checked and composed, runs at once: :func:`precheck`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    plain = report_errors(precheck, argv)
    if plain is not None:
        saved = sys.argv
        sys.argv = [saved[0] if saved else "replicate", *argv]  # as Hydra's run: the recorded command
        try:
            report_errors(run, plain)
        finally:
            sys.argv = saved
        return
    import hydra

    register_configs()

    @hydra.main(config_path=CONFIG_PATH, config_name="config", version_base="1.3")
    def _main(cfg: DictConfig) -> None:
        job = _hydra_job()
        if job is None:
            report_errors(run, cfg)
        else:  # a sweep job: a failure is recorded and the sweep goes on (replicate.sweeps)
            sweep_dir, folder, overrides = job
            sweeps.run_job(run, cfg, sweep_dir=sweep_dir, folder=folder, overrides=overrides)

    saved = sys.argv
    sys.argv = [saved[0] if saved else "replicate", *argv]
    try:
        _main()
    finally:
        sys.argv = saved


def _hydra_job():
    """(sweep folder, job folder name, overrides) of the running multirun job, else None."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not (HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN):
        return None
    hc = HydraConfig.get()
    return Path(hc.sweep.dir), str(hc.sweep.subdir), list(hc.overrides.task)


class SweepCallback:
    """Hydra callback (conf/config.yaml, hydra.callbacks): marks the sweep's process, so its
    workers end with it, and at the end writes the sweep's index and exits non-zero if a job
    failed (replicate.sweeps)."""

    def __init__(self):
        self.since = time.time()

    def on_multirun_start(self, config, **kwargs) -> None:
        self.since = time.time()
        sweeps.mark_parent()

    def on_multirun_end(self, config, **kwargs) -> None:
        code = sweeps.finish_sweep(Path(str(config.hydra.sweep.dir)), self.since)
        if code:
            sys.exit(code)

    def __getattr__(self, name):  # every other hook of hydra.experimental.callback.Callback: nothing
        if name.startswith("on_"):
            return lambda *args, **kwargs: None
        raise AttributeError(name)


def _parse_jobs(argv: list[str]) -> tuple[int | None, list[str]]:
    """``--jobs N`` (or ``--jobs=N``) taken out of ``argv``: (N or None, the other arguments)."""
    jobs, rest, i = None, [], 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--jobs" or arg.startswith("--jobs="):
            value = arg.partition("=")[2] if "=" in arg else (argv[i + 1] if i + 1 < len(argv) else "")
            i += 1 if "=" in arg else 2
            try:
                jobs = int(value)
            except ValueError:
                jobs = None
            if jobs is None or jobs < 1 or str(jobs) != value.strip():
                raise ConfigError("--jobs", value, "a positive integer (the worker processes; default: the cores)")
            continue
        rest.append(arg)
        i += 1
    return jobs, rest


def _default_jobs() -> int:
    import os

    try:
        return max(len(os.sched_getaffinity(0)), 1)  # the cores this process may use
    except AttributeError:  # pragma: no cover - not on Linux
        return max(os.cpu_count() or 1, 1)


def _longest_first(names: list[str], results: Path) -> list[str]:
    """``names`` ordered by the compute time their last run recorded (``metadata.json`` under
    ``results``, else the committed one under ``data/results``), the longest first, so that the
    workers end together; unknown ones keep their place after."""
    import json

    def last_seconds(name: str) -> float:
        for folder in (results, Path("data/results")):
            try:
                return float(json.loads((folder / name / "metadata.json").read_text())["compute_seconds"])
            except (OSError, ValueError, KeyError, TypeError):
                continue
        return -1.0

    return sorted(names, key=lambda name: (-last_seconds(name), names.index(name)))


def _worker_init() -> None:
    """A worker's start: Ctrl-C left to the parent, and the libraries every experiment uses
    imported while the parent composes the configs."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers
    if hasattr(signal, "pthread_sigmask"):  # spawned with SIGINT blocked (_start_pool); one pending is dropped
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    import pandas  # noqa: F401
    import scipy.stats  # noqa: F401

    from replicate import compile_cost, compiled, experiments  # noqa: F401

    compile_cost.warm_up()  # a worker runs whole experiments: the compiled paths pay from the first


def _run_in_worker(name: str, cfg: DictConfig, part: tuple[int, int] | None = None):
    """Run experiment ``name`` from its config, composed and checked by the parent, in a worker
    process: the whole of it (returns None), or its part ``(k, m)`` (returns (the part's rows,
    compute seconds)); a user mistake comes back as its one line (a str)."""
    try:
        if part is None:
            run(cfg)
            return None
        job = validate(cfg)
        check_before_running(job)
        return execute(job, part=part)
    except (ConfigError, RewardError) as exc:
        return str(exc)


def _combine(name: str, cfg: DictConfig, parts: list) -> None:
    """Write experiment ``name`` from its parts' (partial result, seconds); its compute seconds
    are the parts' added, with the combining's."""
    import matplotlib

    if not _interactive():
        matplotlib.use("Agg")  # as run: the figure is written to a file
    job = validate(cfg)
    environment = outputs.environment_metadata()
    result, elapsed = execute(job, parts=[partial for partial, _ in parts])
    write(job, result, sum(seconds for _, seconds in parts) + elapsed, environment)


def main_all(argv=None) -> None:
    """Run every experiment, then the report (``python -m replicate.all [--jobs N] [overrides ...]``).

    Every experiment's config is composed and validated first, so that a mistake stops the
    command before anything runs. The experiments then run in ``--jobs`` worker processes
    (default: the cores this process may use), the longest first. Each experiment draws from its
    own seeds and writes its own folder, so the numbers do not depend on the number of workers
    or on the order. On Ctrl-C or SIGTERM the workers are stopped; an interrupted write is
    finished or undone at the next start (:mod:`replicate.outputs`).
    """
    import importlib.util

    argv = list(sys.argv[1:] if argv is None else argv)
    jobs, overrides = report_errors(_parse_jobs, argv)
    jobs = _default_jobs() if jobs is None else jobs
    started = time.perf_counter()
    wanted = [name for name in ORDER if name not in NEEDS or importlib.util.find_spec(NEEDS[name][0]) is not None]
    for name in ORDER:
        if name not in wanted:
            print(f"{name}: skipped, it needs the optional extra [{NEEDS[name][1]}] (see README)")
    import signal

    def stop(signum, frame):
        print(
            "stopped (SIGTERM): the workers were stopped; an interrupted write is undone at the next start",
            file=sys.stderr,
        )
        raise SystemExit(128 + signum)

    # While the workers start and the configs are composed, Ctrl-C and SIGTERM wait for the end
    # of the step they arrive in (a fraction of a second): a signal inside Hydra's composition or
    # a worker's start-up would leave either half done (a wrong one-line error, a worker's
    # traceback) instead of the interrupted run's one line.
    pending = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: pending.append(signum))
    previous_int = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))

    def deliver():
        if pending and pending[0] == signal.SIGINT:
            raise KeyboardInterrupt
        if pending:
            stop(pending[0], None)

    workers = min(jobs, len(wanted))
    pool = None
    configs = {}
    try:
        # the workers start (and import) while the configs are composed and checked here
        pool = _start_pool(workers) if workers > 1 else None
        for name in wanted:
            deliver()
            configs[name] = report_errors(compose_experiment, name, overrides)
            report_errors(validate, configs[name])
        deliver()
        signal.signal(signal.SIGTERM, stop)
        signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C: KeyboardInterrupt, below
        deliver()
        if not configs:
            return
        results = Path(str(next(iter(configs.values())).paths.results))
        if pool is None:
            from replicate import compile_cost

            compile_cost.warm_up()  # every experiment: the compiled paths pay from the first
            for cfg in configs.values():
                report_errors(run, cfg)
        else:
            _run_parallel(pool, _longest_first(list(configs), results), configs, workers)
        if pool is not None:
            pool.shutdown(wait=True)
            pool = None
    except KeyboardInterrupt:
        print(
            "interrupted: the workers were stopped; an interrupted write is undone at the next start", file=sys.stderr
        )
        sys.exit(130)
    finally:
        if pool is not None:  # a mistake, Ctrl-C, SIGTERM or a worker that died: stop the others now
            _stop_pool(pool)
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
    print(f"all {len(configs)} experiments in {time.perf_counter() - started:.0f} s ({jobs} worker(s))")
    from replicate import report

    if Path("paper/README.md").exists() and results.resolve() == Path("data/results").resolve():
        report.main(["paper/README.md", "data/results"])


def _start_pool(jobs: int):
    """``jobs`` fresh worker processes (spawned: fresh interpreters, whatever threads this one
    has, numba's or BLAS's, and whatever the OS), started at once so that they import while the
    caller composes the configs, and ending with this process even if it is killed
    (:func:`replicate.sweeps.watch_parent`). A worker that dies makes the pending results
    raise ``BrokenProcessPool`` instead of never arriving."""
    import multiprocessing
    import signal
    from concurrent.futures import ProcessPoolExecutor

    sweeps.mark_parent()
    from multiprocessing import resource_tracker

    pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init)
    # A terminal's Ctrl-C reaches the whole process group: a worker still starting (the
    # interpreter, its imports) would die of it with a traceback. The workers are spawned with
    # SIGINT blocked, which they inherit; each ignores it, then unblocks it (_worker_init). Here
    # a Ctrl-C arriving meanwhile waits for the spawns (a fraction of a second), then reaches
    # main_all's handler, which defers it to the end of the step. multiprocessing's resource
    # tracker unblocks SIGINT when it starts, so it is started first.
    resource_tracker.ensure_running()
    masking = hasattr(signal, "pthread_sigmask")
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if masking else None
    try:
        for _ in range(jobs):
            pool.submit(int)  # one task each: every worker starts (and runs its initializer) now
    finally:
        if masking:
            signal.pthread_sigmask(signal.SIG_SETMASK, before)
    return pool


def _stop_pool(pool) -> None:
    """Stop the workers now, whatever they do: queued experiments are dropped, running ones
    terminated (an interrupted write is undone at the next start)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # None once the pool is shut down
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=10)
        if process.is_alive():
            process.kill()
            process.join()


def _run_parallel(pool, names: list[str], configs: dict, workers: int) -> None:
    """Run ``names`` (their ``configs``) in the ``pool``'s ``workers``, the work of an experiment
    that can share it (:data:`SPLIT`) split into one part per worker and written here
    when its parts are back; the first user mistake stops them all (the caller stops the
    workers, as on SIGTERM or Ctrl-C)."""
    from concurrent.futures.process import BrokenProcessPool

    environment = outputs.environment_metadata()
    whole, parts_of = [], []  # (name, part or None)
    for name in names:
        # an experiment that would be skipped as complete runs whole (run says so)
        split = name in SPLIT and not already_done(validate(configs[name]), environment)
        if split:
            parts_of += [(name, (k, workers)) for k in range(workers)]
        else:
            whole.append((name, None))
    # the parts alternate with the longest other experiments: the workers start on different
    # experiments, so that on a fresh clone they do not compile the same kernels side by side
    tasks = [task for pair in zip(parts_of, whole) for task in pair]
    tasks += parts_of[len(tasks) // 2 :] + whole[len(tasks) // 2 :]
    pending = [pool.submit(_run_in_worker, name, configs[name], part) for name, part in tasks]
    parts: dict = {}
    for (name, part), result in zip(tasks, pending):
        try:
            got = result.result()
        except BrokenProcessPool:
            print(
                f"error: {name}: a worker process of the main job ended abruptly (killed?); rerun it", file=sys.stderr
            )
            sys.exit(1)
        if isinstance(got, str):
            print(f"error: {name}: {got}", file=sys.stderr)
            sys.exit(2)
        if part is not None:
            parts.setdefault(name, []).append(got)
            if len(parts[name]) == part[1]:
                _combine(name, configs[name], parts.pop(name))
