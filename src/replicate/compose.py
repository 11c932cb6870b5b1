"""Compose a run's config with Hydra, and explain Hydra's and OmegaConf's errors in one line.

``compose_experiment("fig3", ["n_seeds=30"])`` is the config of ``python -m replicate +exp=fig3
n_seeds=30``: ``conf/config.yaml`` with ``conf/exp/fig3.yaml``, checked against the schemas of
:mod:`replicate.schema` (registered in Hydra's ConfigStore). Every failure (an unknown
experiment, key or group option, a wrong type, a malformed override) is a one-line ConfigError
naming the key, the value and what is allowed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import re

from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.plugins import Plugins
from hydra.errors import HydraException, MissingConfigException, OverrideParseException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import (
    ConfigAttributeError,
    ConfigKeyError,
    InterpolationResolutionError,
    MissingMandatoryValue,
    OmegaConfBaseException,
    ValidationError,
)

from replicate import schema
from replicate.errors import ConfigError

CONFIG_MODULE = "replicate.conf"


def register_configs() -> None:
    """Register the schemas of :mod:`replicate.schema` in Hydra's ConfigStore, and the package's
    sweeper (idempotent)."""
    cs = ConfigStore.instance()
    if "replicate_schema.yaml" in cs.repo:
        return
    from hydra_plugins.replicate_sweeper.replicate_sweeper import ReplicateSweeper  # stores its config

    Plugins.instance().register(ReplicateSweeper)  # Hydra's scan misses it in an editable install
    options = {"none": schema.NoOptions, **{n: c for n, c in schema.OPTIONS.items() if c is not schema.NoOptions}}
    groups = {None: {"replicate_schema": schema.Config}, "node": schema.NODES, "agent": schema.AGENTS}
    for group, classes in {**groups, "options": options}.items():
        for name, cls in classes.items():
            node = OmegaConf.structured(cls)
            OmegaConf.set_readonly(node, False)  # the node classes are frozen; their configs are overridden
            cs.store(group=group, name=name, node=node)


def compose_overrides(overrides) -> DictConfig:
    """The config that ``python -m replicate OVERRIDES`` runs, checked against the schemas."""
    overrides = list(overrides)
    register_configs()
    inside = GlobalHydra.instance().is_initialized()  # in Hydra's own run: compose with its search path
    try:
        with contextlib.nullcontext() if inside else initialize_config_module(CONFIG_MODULE, version_base="1.3"):
            cfg = compose("config", overrides=overrides)
    except ConfigError:
        raise
    except (HydraException, OmegaConfBaseException, ValueError) as exc:  # ValueError: Hydra's for group=null
        raise explain(exc, overrides) from None
    check_keys(cfg)
    for field in dataclasses.fields(schema.Config):  # OmegaConf reads 2 or "yes" as true: only true/false
        given = override_value(overrides, field.name) if "bool" in str(field.type) else None
        if given is not None and given.lower() not in ("true", "false", "null"):
            raise ConfigError(
                field.name, given, "true or false" + (" or null (automatic)" if "Optional" in str(field.type) else "")
            )
    return cfg


def compose_experiment(name: str, overrides=()) -> DictConfig:
    """The config of ``+exp=name`` with ``overrides``: ``run(compose_experiment("fig3",
    ["n_seeds=30"]))`` does what ``python -m replicate +exp=fig3 n_seeds=30`` does."""
    return compose_overrides([f"+exp={name}", *overrides])


def override_section(line: str) -> str:
    """The top-level key or group an override sets: ``paths`` in ``paths.results=x``, ``hydra``
    in ``hydra/launcher=joblib`` or ``+hydra.job.chdir=true``."""
    return re.split(r"[./\[]", line.lstrip("+~").partition("=")[0], maxsplit=1)[0]


def override_value(overrides, key: str):
    """The value the user gave ``key`` (``seed`` in ``seed=abc``), or None."""
    for line in overrides:
        k, eq, v = line.lstrip("+~").partition("=")
        if eq and (k == key or key.startswith(k + ".") or key.startswith(k + "[")):
            return v
    return None


_TYPE_WORDS = {"Integer": "an integer", "Float": "a number", "Boolean": "true or false", "String": "a string"}
_PLURALS = {"an integer": "integers", "a number": "numbers", "a string": "strings"}


def _allowed_type(message: str, element: bool) -> str:
    """What a key of OmegaConf's ValidationError ``message`` allows (``a list of numbers``)."""
    first = message.splitlines()[0]
    if "is not Optional" in first:
        return "a value, not null"
    if "is not a ListConfig, list or tuple" in first:
        return "a list [a, b, ...]"
    m = re.search(r"converted to (\w+)|not a valid (bool)", first)
    word = ("true or false" if m[2] else _TYPE_WORDS.get(m[1], first)) if m else first
    if element and word.startswith("a"):
        word = "a list of " + _PLURALS.get(word, word)
    return word


def _section_of(leaf: str) -> str | None:
    """The section whose schema declares ``leaf`` (``node`` for ``days``), or None."""
    sections = {"node": schema.NODES.values(), "agent": schema.AGENTS.values(), "options": schema.OPTIONS.values()}
    sections["reward_params"] = [schema.RewardParams]
    return next((s for s, cs in sections.items() for c in cs if leaf in (f.name for f in dataclasses.fields(c))), None)


def unknown_key(key: str, value, valid, line: str | None = None) -> ConfigError:
    """``n_seed: unknown key; did you mean n_seeds?``, with the valid keys; ``days`` is
    ``node.days``; an unknown ``reward_params`` key given by ``line`` may be added with ``+``."""
    prefix, _, leaf = key.rpartition(".")
    valid = list(valid)
    near = difflib.get_close_matches(leaf, valid, n=1)
    if not (near or prefix) and _section_of(leaf):
        near = [f"{_section_of(leaf)}.{leaf}"]
    if not valid:
        hint = "this experiment takes no options" if prefix == "options" else f"{prefix} takes no keys"
    else:
        where = f"keys of {prefix}" if prefix else "top-level keys"
        listed = f"{where}: {', '.join(valid)}"
        hint = f"did you mean {prefix + '.' if prefix else ''}{near[0]}? ({listed})" if near else listed
    if line and key.startswith("reward_params."):
        hint += f"; a new key is added with a +: +{line}"
    return ConfigError(key, value, hint, f"{key}: unknown key; {hint}")


def explain(exc, overrides) -> ConfigError:
    """A Hydra or OmegaConf composition error as a one-line ConfigError naming the key and what
    is allowed."""
    message = str(exc)
    cause = exc.__cause__ if exc.__cause__ is not None else exc
    key = getattr(cause, "full_key", None)
    if isinstance(exc, MissingConfigException):
        m = re.search(r"Could not find '([^']+)'", message)
        group, _, choice = (m[1] if m else "config").rpartition("/")
        allowed = "one of " + ", ".join(sorted(exc.options)) if exc.options else "an existing config"
        how = f" (choose with {'+exp' if group == 'exp' else group}=NAME)"
        return ConfigError(group or "config", choice, allowed + how)
    if m := re.match(r"Multiple values for (\S+?)\.", message):
        given = [line.partition("=")[2] for line in overrides if line.lstrip("+~").partition("=")[0] == m[1]]
        how = f"one {m[1]} per run (given: {', '.join(given)}); run several with -m +{m[1]}=" + ",".join(given)
        return ConfigError(m[1], given[-1] if given else None, how)
    if m := re.match(r"Could not override '([^']+)'\. No match in the defaults list", message):
        value = override_value(overrides, m[1])  # exp=fig3: a group without a default is added, +exp=fig3
        return ConfigError(m[1], value, f"+{m[1]}={value} (a leading +: {m[1]} has no default to override)")
    if m := re.match(r"Ambiguous value for argument '([^=]+)=(.*)'", message):  # rewards=R1,R5
        return ConfigError(m[1], m[2], f"a list {m[1]}=[{m[2]}], or one job each with -m {m[1]}={m[2]}")
    if isinstance(exc, OverrideParseException):
        for line in overrides:
            try:
                OverridesParser.create().parse_override(line)
            except Exception:
                grammar = "key=value, +key=value or group=option in Hydra's override grammar"
                return ConfigError("override", line, grammar + " (quote values with special characters)")
        return ConfigError("override", " ".join(overrides), "overrides in Hydra's override grammar")
    if isinstance(cause, (ConfigAttributeError, ConfigKeyError)) and key:
        valid = [k for k in (cause.parent_node or {}) if k != "_target_"]  # a YAML node's own keys
        if dataclasses.is_dataclass(cause.object_type):
            valid = [f.name for f in dataclasses.fields(cause.object_type)]
        if key.rpartition(".")[2] in valid:  # ~key on a key of the schema
            return ConfigError(key, None, "a value: a key of the schema cannot be deleted (set it instead)")
        line = next((o.lstrip("+~") for o in overrides if o.lstrip("+~").startswith(key)), None)
        return unknown_key(key, override_value(overrides, key), valid, line)
    if isinstance(cause, ValidationError) and key:
        element = bool(re.search(r"\[\d+\]$", key))
        key = re.sub(r"\[\d+\]$", "", key)
        return ConfigError(key, override_value(overrides, key), _allowed_type(str(cause), element))
    if isinstance(cause, MissingMandatoryValue):
        return ConfigError(key or "config", "???", "a value (this key has none: it was deleted or never set)")
    if isinstance(cause, InterpolationResolutionError):
        key = key or "config"
        allowed = "an interpolation of an existing key (" + str(cause).splitlines()[0] + ")"
        given = override_value(overrides, key)
        if given is None and getattr(cause, "child_node", None) is not None:  # found when read, after composing
            given = cause.child_node._value()
        return ConfigError(key, given, allowed)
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
