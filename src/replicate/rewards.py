"""Reward functions R1-R7 of the paper, a registry, and tools for writing your own.

A reward is a plain elementwise numpy function of one decision step. Its arguments name what
it needs, and the engine passes exactly those:

* **step quantities** of the node, arrays of the batch's shape, declared with their units in
  each node's ``step_quantities`` (listed in the README): ``perf`` (min(Ps)/Ps on the body
  node, Fs on the buoy, times the share of the step's load the battery could supply),
  ``battery_before`` and ``battery_after`` (B_r(t-1)/B_max and B_r(t)/B_max), the step's
  consumed and harvested energy, node features such as ``fm_norm``;
* **parameters** from ``reward_params`` (``beta``, ``rho``, readings), else the function's
  default. A default of the function's own stands unless the run sets another value than the
  paper's (:data:`PAPER_PARAMS`) or sets it in the reward's section (:meth:`Reward.own_params`).

Values lie in [-1, 1], the paper's range "to avoid divergence in the Q-values"
(:func:`replicate.validation.check_reward` checks it). The paper's ambiguities are parameters:

* ``delta_b_reading``, the scale of B_r(t) - B_r(t-1) in R1, R3 (and R5's literal reading):
  ``"max_step_drain"`` (default) divides the change of charge by the most a decision can
  drain, so the term spans about [-1, 0] like the performance term beta balances it against;
  ``"capacity_fraction"`` uses the change of state of charge, capacity / max drain (about 480) times smaller.
* ``r5_reading``, E in R5: ``"consumption"`` (default, the text's "energy consumption"), the
  step's consumed charge over the maximum drain; ``"net_consumption"``, consumed minus
  harvested on that scale; ``"battery_difference"``, the equation's literal B_r(t) - B_r(t-1).
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import inspect
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from replicate import paper
from replicate.errors import (  # noqa: F401  (public here)
    ConfigError,
    RewardError,
    Stopped,
    check_choice,
    check_in_range,
    check_value,
    clipping,
    describe_failure,
    leaves_range,
)
from replicate.models.node import numbers

DRAIN = "max_step_drain"  # the default reading of B_r(t) - B_r(t-1)
DELTA_B_READINGS = (DRAIN, "capacity_fraction")
R5_READINGS = ("consumption", "net_consumption", "battery_difference")


@dataclass(frozen=True)
class Reward:
    """A registered reward function.

    Attributes:
        name: display name (``R1`` ... ``R7`` for the paper's, the function name otherwise).
        fn: the function.
        equation: the paper's equation label, or None.
        node: ``"body"`` or ``"buoy"`` if the reward belongs to one case study, else None.
        balancing: names of the parameters that balance performance against energy
            (Table 5's "configurable" column is measured by varying these).
        validate: optional function checking a params dict, raising ConfigError.
    """

    name: str
    fn: Callable
    equation: str | None = None
    node: str | None = None
    balancing: tuple[str, ...] = ()
    validate: Callable | None = field(default=None, repr=False)

    @property
    def arguments(self) -> list[inspect.Parameter]:
        return list(inspect.signature(self.fn).parameters.values())

    def own_params(self, params: dict) -> dict:
        """The run's ``reward_params`` as this reward takes them: its own section
        (``reward_params.<name>``) over the shared keys, and a shared key still at the paper's
        value (:data:`PAPER_PARAMS`) leaves a default of the reward's own standing (a student's
        ``beta=0.9`` stays 0.9, a ``rho=0.5`` is not replaced by R6's list)."""
        own = {p.name for p in self.arguments if p.default is not p.empty}
        shared = {
            k: v
            for k, v in params.items()
            if not isinstance(v, dict) and not (k in own and k in PAPER_PARAMS and same_value(v, PAPER_PARAMS[k]))
        }
        section = next((v for k, v in params.items() if isinstance(v, dict) and k.lower() == self.name.lower()), {})
        return {**shared, **section}

    def bind(self, quantity_names, params: dict) -> tuple[list[str], dict]:
        """Split the function's arguments into step quantities and fixed parameters.

        Args:
            quantity_names: the step quantities' names, or a node's
                :class:`~replicate.models.quantities.StepQuantities` (errors then give units).
            params: the run's reward parameters (:meth:`own_params` says which it takes).

        Returns:
            (names of the step quantities it takes, the parameter values it takes).

        Raises:
            RewardError: an argument is neither a step quantity, a parameter nor defaulted.
        """
        params = self.own_params(params)
        if self.validate is not None:
            self.validate(params)
        taken, fixed = [], {}
        for arg in self.arguments:
            if arg.kind in (arg.VAR_POSITIONAL, arg.VAR_KEYWORD):
                continue
            if arg.name in quantity_names:
                taken.append(arg.name)
            elif arg.name in params:
                fixed[arg.name] = params[arg.name]
            elif arg.default is inspect.Parameter.empty:
                near = difflib.get_close_matches(arg.name, [*quantity_names, *params], n=1)
                raise RewardError(
                    f"reward {self.name} asks for {arg.name!r}, which is neither a step quantity "
                    f"({_describe(quantity_names)}) nor a parameter in reward_params "
                    f"({', '.join(sorted(params)) or 'none'})" + (f"; did you mean {near[0]}?" if near else "")
                )
        if not taken:  # tempfile:mkdtemp, pdb:set_trace ...: refused before it is ever called
            raise RewardError(f"reward {self.name} takes none of the step quantities ({_describe(quantity_names)})")
        return taken, fixed

    def parameter_values(self, quantity_names, params: dict) -> dict:
        """The values of the parameters the function takes: given in ``params`` or defaulted
        (what its numbers depend on besides the step quantities).

        Raises:
            RewardError: as :meth:`bind`.
        """
        taken, fixed = self.bind(quantity_names, params)
        values = {p.name: p.default for p in self.arguments if p.name not in taken and p.default is not p.empty}
        return {**values, **fixed}

    def evaluator(self, quantity_names, params: dict) -> Callable[[dict], np.ndarray]:
        """A function of a quantities dict returning the reward as a float array in [-1, 1],
        arguments bound once; each value checked by :func:`replicate.errors.check_value`.

        Raises (when called) a one-line :class:`RewardError` if the function raises, or returns
        another shape than its inputs', NaN, inf, or (unless :func:`clipping` is on) values
        outside [-1, 1] beyond rounding.
        """
        taken, fixed = self.bind(quantity_names, params)

        def evaluate(quantities: dict) -> np.ndarray:
            inputs = {k: quantities[k] for k in taken}
            shape = np.broadcast_shapes(*map(np.shape, inputs.values()))
            # a grid's inputs (diagnosis: runs x steps x actions) are broadcast, as views, to one
            # shape, so that a reward ignoring the larger ones still gives a value per element
            inputs = {k: v if np.shape(v) in ((), shape) else np.broadcast_to(v, shape) for k, v in inputs.items()}
            try:
                value = self.fn(**inputs, **fixed)
            except Stopped:
                raise
            except (Exception, SystemExit) as exc:  # a student's mistake: one line with the inputs' ranges and a hint
                raise RewardError(describe_failure(self.name, exc, inputs)) from None
            return check_value(self.name, value, shape, inputs)

        return evaluate


def same_value(a, b) -> bool:
    """Equal values, a list and a tuple of the same numbers alike."""
    a, b = (list(v) if isinstance(v, (list, tuple, np.ndarray)) else v for v in (a, b))
    return bool(a == b)


def _describe(quantity_names) -> str:
    """The step quantities for a message: with units when they come from a node's record."""
    describe = getattr(quantity_names, "describe", None)
    return describe() if describe is not None else ", ".join(sorted(quantity_names))


#: The registry: lower-case name -> Reward.
REWARDS: dict[str, Reward] = {}
#: The module name of a reward file being loaded again after an edit (its registrations replace
#: those of its earlier version), else None.
_RELOADING: str | None = None


def register_reward(name: str | None = None, *, equation=None, node=None, balancing=(), validate=None, overwrite=False):
    """Decorator registering a reward function under ``name`` (default: the function's name).

    Example (in your own file, no change to the library)::

        from replicate import register_reward

        @register_reward("r8")
        def r8(perf, battery_after):
            return perf * battery_after**2
    """

    def decorate(fn):
        key = (name or fn.__name__).lower()
        old = REWARDS[key].fn if key in REWARDS else fn
        # a reward file loaded again (edited) replaces its own registrations
        reloaded = _RELOADING is not None and old.__module__ == fn.__module__ == _RELOADING
        if not (overwrite or old is fn or reloaded):
            raise RewardError(f"a reward named {key!r} is already registered; pass overwrite=True to replace it")
        REWARDS[key] = Reward(name or fn.__name__, fn, equation, node, tuple(balancing), validate)
        return fn

    return decorate


def get_reward(spec) -> Reward:
    """Find a reward by registry name (case-insensitive; the zoo's too, :mod:`replicate.zoo`), ``path/to/file.py:function``,
    ``package.module:function``, or return ``spec`` itself if it is a Reward or a function.

    Raises:
        ConfigError: the name, file or function does not exist.
    """
    if isinstance(spec, Reward):
        return spec
    if callable(spec):
        if not inspect.isfunction(spec):  # a built-in, class or callable object: refused, never called
            what = getattr(spec, "__name__", type(spec).__name__)
            raise ConfigError(
                "rewards", what, "a Python function (def) of step quantities, not a built-in, class or object"
            )
        return next((r for r in REWARDS.values() if r.fn is spec), None) or Reward(spec.__name__, spec)
    if isinstance(spec, str) and spec.lower() not in REWARDS and ":" not in spec:
        importlib.import_module("replicate.zoo")  # registers the zoo's rewards (once: then cached)
    if isinstance(spec, str) and spec.lower() in REWARDS:
        return REWARDS[spec.lower()]
    names = [r.name for r in REWARDS.values()]
    allowed = f"a registered reward ({', '.join(names)}), zoo (every published one) or path/to/file.py:function or module:function"
    if not isinstance(spec, str) or ":" not in spec:
        near = difflib.get_close_matches(str(spec), names, n=1) if isinstance(spec, str) else []
        raise ConfigError("rewards", spec, allowed + (f" (did you mean {near[0]}?)" if near else ""))
    where, _, attr = spec.rpartition(":")
    module = _load_module(where, spec, allowed)
    fn = getattr(module, attr, None)
    if not callable(fn):
        near = difflib.get_close_matches(attr, [k for k, v in vars(module).items() if inspect.isfunction(v)], n=1)
        hint = f" (did you mean {where}:{near[0]}?)" if near else ""
        raise ConfigError("rewards", spec, f"{allowed}; {where!r} has no function {attr!r}{hint}")
    if not inspect.isfunction(fn):
        raise ConfigError(
            "rewards", spec, f"a Python function (def) of step quantities; {attr!r} is a {type(fn).__name__}"
        )
    return get_reward(fn)


def _load_module(where: str, spec: str, allowed: str):
    """The module of ``where``: a file (loaded again when its content changed, so that an edited
    file in a notebook's kernel is the edited reward) or an importable module."""
    try:
        if not where.endswith(".py"):
            return importlib.import_module(where)
        path = Path(where).expanduser().resolve()
        if not path.is_file():
            raise ConfigError("rewards", spec, f"{allowed}; no file {str(path)!r}")
        name = f"replicate_user_{path.stem}_{abs(hash(str(path)))}"
        source = path.read_bytes()
        digest = hashlib.blake2b(source, digest_size=16).hexdigest()
        loaded = sys.modules.get(name)
        if loaded is not None and getattr(loaded, "__replicate_digest__", None) == digest:
            return loaded
        module = importlib.util.module_from_spec(importlib.util.spec_from_file_location(name, path))
        module.__replicate_digest__ = digest
        registered = dict(REWARDS)
        sys.modules[name] = module
        global _RELOADING
        _RELOADING = name if loaded is not None else None
        try:
            # the bytes read for the digest, compiled: never a __pycache__ of the file that an
            # edit within the same second and of the same size would leave looking current
            exec(compile(source, str(path), "exec"), module.__dict__)
        except BaseException:
            del sys.modules[name]
            REWARDS.clear()  # what the failed file registered goes with it
            REWARDS.update(registered)
            raise
        finally:
            _RELOADING = None
        return module
    except (ConfigError, Stopped):
        raise
    except (Exception, SystemExit) as exc:  # the user's file failed to import: say why in one line
        raise ConfigError("rewards", spec, f"{allowed}; importing it failed: {type(exc).__name__}: {exc}") from None


# --- shared pieces of the paper's rewards ---------------------------------------------------
def battery_difference(battery_before, battery_after, capacity_mah, max_step_drain_mah, reading=DRAIN):
    """B_r(t) - B_r(t-1) under a reading (see the module docstring).

    Args:
        battery_before, battery_after: state of charge in [0, 1].
        capacity_mah: B_max in mAh.
        max_step_drain_mah: the charge the most consuming action draws in one decision.
        reading: ``"max_step_drain"`` or ``"capacity_fraction"``.
    """
    delta = np.asarray(battery_after) - np.asarray(battery_before)
    if reading == "capacity_fraction":
        return delta
    return delta * (capacity_mah / max_step_drain_mah)


def _check_paper_params(params):
    """The paper's parameters in ``params`` (or their defaults) are valid, else a ConfigError on the key."""
    check_in_range("reward_params.beta", params.get("beta", paper.BETA), 0.0, 1.0)
    check_choice("reward_params.delta_b_reading", params.get("delta_b_reading", DRAIN), DELTA_B_READINGS)
    check_choice("reward_params.r5_reading", params.get("r5_reading", "consumption"), R5_READINGS)
    check_rho("reward_params.rho", params.get("rho", paper.RHO))


def check_rho(key: str, rho, allowed: str = "4 numbers with 1 >= rho1 > rho2 > rho3 > rho4 >= 0") -> tuple:
    """R6's balance vector (Eq. R6) as floats, or a ConfigError on ``key``: 4 numbers,
    1 >= rho1 > rho2 > rho3 > rho4 >= 0."""
    if not (numbers(rho, 4) and 1 >= rho[0] > rho[1] > rho[2] > rho[3] >= 0):
        raise ConfigError(key, list(rho) if isinstance(rho, tuple) else rho, allowed)
    return tuple(float(r) for r in rho)


# --- the paper's rewards ----------------------------------------------------------------------
@register_reward("R1", equation="R1", node="body", balancing=("beta",), validate=_check_paper_params)
def r1(perf, battery_before, battery_after, capacity_mah, max_step_drain_mah, beta=paper.BETA, delta_b_reading=DRAIN):
    """R1 = beta * min(Ps)/Ps + (1 - beta) * (B_r(t) - B_r(t-1))   (paper, Eq. R1).

    Balances the sleep period Ps against the step's change of residual energy B_r.

    Args:
        perf: min(Ps)/Ps, in (0, 1].
        battery_before, battery_after: B_r(t-1)/B_max and B_r(t)/B_max.
        capacity_mah, max_step_drain_mah: scale of the battery difference.
        beta: balancing parameter in [0, 1] (paper: 0.3).
        delta_b_reading: scaling of B_r(t) - B_r(t-1), see :func:`battery_difference`.
    """
    delta = battery_difference(battery_before, battery_after, capacity_mah, max_step_drain_mah, delta_b_reading)
    return beta * perf + (1 - beta) * delta


@register_reward("R2", equation="R2", node="body", balancing=("beta",), validate=_check_paper_params)
def r2(perf, battery_after, beta=paper.BETA):
    """R2 = beta * min(Ps)/Ps + (1 - beta) * B_r(t)/B_max   (paper, Eq. R2).

    Args:
        perf: min(Ps)/Ps, in (0, 1].
        battery_after: B_r(t)/B_max, in [0, 1].
        beta: balancing parameter in [0, 1] (paper: 0.3).
    """
    return beta * perf + (1 - beta) * battery_after


@register_reward("R3", equation="R3", node="body", validate=_check_paper_params)
def r3(battery_before, battery_after, capacity_mah, max_step_drain_mah, delta_b_reading=DRAIN):
    """R3 = B_r(t) - B_r(t-1)   (paper, Eq. R3): the energy term alone, no performance.

    Args: as :func:`r1`.
    """
    return battery_difference(battery_before, battery_after, capacity_mah, max_step_drain_mah, delta_b_reading)


@register_reward("R4", equation="R4", node="body")
def r4(perf, battery_after):
    """R4 = min(Ps)/Ps * B_r(t)   (paper, Eq. R4), with B_r(t) as a fraction of B_max.

    Read in mAh, B_r(t) would exceed 1 and every value would be clipped to 1.

    Args:
        perf: min(Ps)/Ps, in (0, 1].
        battery_after: B_r(t)/B_max, in [0, 1].
    """
    return perf * battery_after


@register_reward("R5", equation="R5", node="body", validate=_check_paper_params)
def r5(
    fm_norm,
    consumed_mah,
    harvested_mah,
    battery_before,
    battery_after,
    capacity_mah,
    max_step_drain_mah,
    r5_reading="consumption",
    delta_b_reading=DRAIN,
):
    """R5 = cos((N(Fm) - E) / 2)   (paper, Eq. R5), E the step's energy consumption.

    Largest when the normalised consumption matches the normalised dominant motion
    frequency N(Fm) = min(Fm / fm_max, 1).

    Args:
        fm_norm: N(Fm), in [0, 1].
        consumed_mah, harvested_mah: the step's consumed and harvested charge.
        battery_before, battery_after, capacity_mah, max_step_drain_mah: as :func:`r1`.
        r5_reading: what E is: ``"consumption"`` (consumed / max step drain, default),
            ``"net_consumption"`` ((consumed - harvested) / max step drain) or
            ``"battery_difference"`` (the literal B_r(t) - B_r(t-1)).
        delta_b_reading: scaling for the literal reading.
    """
    if r5_reading == "battery_difference":
        energy = battery_difference(battery_before, battery_after, capacity_mah, max_step_drain_mah, delta_b_reading)
    else:
        energy = (
            np.asarray(consumed_mah) - (harvested_mah if r5_reading == "net_consumption" else 0)
        ) / max_step_drain_mah
    return np.cos((np.asarray(fm_norm) - energy) / 2)


@register_reward("R6", equation="R6", node="buoy", balancing=("rho",), validate=_check_paper_params)
def r6(perf, battery_after, rho=paper.RHO):
    """R6 = Fs * rho_i + B * (1 - rho_i), rho_i chosen by the band of B   (paper, Eq. R6).

    Bands: rho1 for B >= 75 %, rho2 for 75 % > B >= 50 %, rho3 for 50 % > B >= 25 %,
    rho4 otherwise; 1 >= rho1 > rho2 > rho3 > rho4 >= 0 (paper: 1, 0.6, 0.3, 0).

    Args:
        perf: Fs, the normalised measurement frequency, in (0, 1].
        battery_after: B, the state of charge after the step, in [0, 1].
        rho: (rho1, rho2, rho3, rho4).
    """
    b = np.asarray(battery_after)
    weight = np.asarray(rho, dtype=float)[3 - np.digitize(b, paper.R6_BANDS)]
    return perf * weight + b * (1 - weight)


@register_reward("R7", equation="R7", node="buoy")
def r7(perf, battery_after):
    """R7 = Fs * B + B * (1 - B)   (paper, Eq. R7): R6 with rho replaced by B itself.

    Args:
        perf: Fs, the normalised measurement frequency, in (0, 1].
        battery_after: B, the state of charge after the step, in [0, 1].
    """
    b = np.asarray(battery_after)
    return perf * b + b * (1 - b)


#: The paper's reward parameters, as R1-R7 default them: what a run's ``reward_params`` hold
#: unless it sets them.
PAPER_PARAMS = {
    p.name: p.default
    for fn in (r1, r2, r3, r4, r5, r6, r7)
    for p in inspect.signature(fn).parameters.values()
    if p.default is not p.empty
}
