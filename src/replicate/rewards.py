"""Reward functions R1-R7 of the paper, a registry, and tools for writing your own.

A reward is a plain function of one decision step's quantities. It names what it needs as
arguments and the engine passes exactly those, from two sources:

* **step quantities** provided by the node (arrays of the batch's shape), declared with
  their units in each node's ``STEP_QUANTITIES`` (:data:`replicate.models.body_node.STEP_QUANTITIES`,
  :data:`replicate.models.buoy.STEP_QUANTITIES`; listed in the README): ``perf`` (the
  performance term: min(Ps)/Ps on the body node, the normalised measurement frequency Fs on
  the buoy, times the fraction of the step's load the battery could supply, so that an empty
  node earns nothing for measurements it did not make), ``battery_before`` and
  ``battery_after`` (state of charge B_r(t-1)/B_max and B_r(t)/B_max, in [0, 1]), the step's
  consumed and harvested energy, and node features such as ``fm_norm`` (body node);
* **parameters** from the config's ``reward_params`` (``beta``, ``rho``, readings), or the
  function's own default.

Values must lie in [-1, 1], the range the paper limits rewards to "to avoid divergence in the
Q-values". A reward that leaves it stops the run with a one-line error giving the range seen
(:func:`clipping` with ``True``, the command line's ``clip_rewards=true``, clips instead, as the
paper does); values beyond the range by rounding only (:data:`RANGE_TOLERANCE`) are clipped
silently. The paper's own rewards never leave it. Functions must work elementwise on numpy
arrays.

Ambiguous places in the paper are parameters, so each reading stays selectable:

* ``delta_b_reading``: how B_r(t) - B_r(t-1) in R1, R3 (and R5's literal reading) is scaled.
  ``"max_step_drain"`` (default) divides the change of charge by the most a decision can
  drain (action 1 for 20 min, 0.209 mAh), so the term spans about [-1, 0] like the
  performance term it is balanced against with beta; ``"capacity_fraction"`` uses the change
  of state of charge, about 1000 times smaller, which makes beta meaningless.
* ``r5_reading``: what "energy consumption" means in R5. ``"consumption"`` (default, the
  text's "difference between the normalized Fm and the energy consumption"): the step's
  consumed charge over the maximum, in [0.31, 1]; ``"net_consumption"``: consumed minus
  harvested, same scale; ``"battery_difference"``: the equation's literal B_r(t) - B_r(t-1)
  scaled by ``delta_b_reading``.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from replicate import paper
from replicate.errors import ConfigError, RewardError, check_choice, check_in_range
from replicate.models.quantities import sample_quantities

DELTA_B_READINGS = ("max_step_drain", "capacity_fraction")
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

    def bind(self, quantity_names, params: dict) -> tuple[list[str], dict]:
        """Split the function's arguments into step quantities and fixed parameters.

        Args:
            quantity_names: the step quantities' names, or a node's
                :class:`~replicate.models.quantities.StepQuantities` (errors then give units).
            params: the reward parameters.

        Returns:
            (names of the step quantities it takes, the parameter values it takes).

        Raises:
            RewardError: an argument is neither a step quantity, a parameter nor defaulted.
        """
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
                raise RewardError(
                    f"reward {self.name} asks for {arg.name!r}, which is neither a step quantity "
                    f"({_describe(quantity_names)}) nor a parameter in reward_params "
                    f"({', '.join(sorted(params)) or 'none'})"
                )
        return taken, fixed

    def parameter_values(self, quantity_names, params: dict) -> dict:
        """The values of the parameters the function takes: given in ``params`` or defaulted
        (what its numbers depend on besides the step quantities).

        Raises:
            RewardError: as :meth:`bind`.
        """
        taken, fixed = self.bind(quantity_names, params)
        values = {
            p.name: p.default
            for p in self.arguments
            if p.name not in taken and p.default is not inspect.Parameter.empty
        }
        values.update(fixed)
        return values

    def evaluator(self, quantity_names, params: dict) -> Callable[[dict], np.ndarray]:
        """A function of a quantities dict returning the reward in [-1, 1], arguments bound once.

        Raises (when called) a one-line :class:`RewardError` if the function raises or, unless
        :func:`clipping` is on, returns values outside [-1, 1] by more than rounding.
        """
        taken, fixed = self.bind(quantity_names, params)

        def evaluate(quantities: dict) -> np.ndarray:
            inputs = {k: quantities[k] for k in taken}
            try:
                value = self.fn(**inputs, **fixed)
            except Exception as exc:  # a student's mistake: one line with the inputs' ranges and a hint
                raise RewardError(describe_failure(self.name, exc, inputs)) from None
            if _CLIP["on"]:
                return np.clip(value, -1.0, 1.0)
            arr = np.asarray(value, dtype=float) if not isinstance(value, np.ndarray) else value
            if arr.size and leaves_range(arr.min(), arr.max()):
                raise RewardError(
                    f"reward {self.name} returned values in [{arr.min():.3g}, {arr.max():.3g}]; rewards "
                    "must lie in [-1, 1] (rescale it, or set clip_rewards=true to clip as the paper does)"
                )
            return np.clip(value, -1.0, 1.0)

        return evaluate


def _describe(quantity_names) -> str:
    """The step quantities for a message: with units when they come from a node's record."""
    describe = getattr(quantity_names, "describe", None)
    return describe() if describe is not None else ", ".join(sorted(quantity_names))


#: Values beyond [-1, 1] by at most this are rounding (R3 at the largest drain computes
#: -1 - 2e-16) and are clipped silently; anything further out is the reward's own range.
RANGE_TOLERANCE = 1e-9

_CLIP = {"on": False}


def leaves_range(low, high) -> bool:
    """Whether reward values spanning [low, high] stop a run: outside [-1, 1] beyond rounding
    while clipping is off."""
    return not _CLIP["on"] and (low < -1 - RANGE_TOLERANCE or high > 1 + RANGE_TOLERANCE)


@contextmanager
def clipping(on: bool = True):
    """Inside this block rewards outside [-1, 1] are clipped, as the paper does, instead of
    stopping the run (the command line's ``clip_rewards=true``)."""
    before, _CLIP["on"] = _CLIP["on"], bool(on)
    try:
        yield
    finally:
        _CLIP["on"] = before


#: What a scalar-only reward raises when it receives arrays, and the hint that fixes it.
SCALAR_ONLY_HINTS = (
    ("truth value of an array", "use np.where(condition, a, b) instead of if/else: the function receives arrays"),
    (
        "only length-1 arrays",
        "use numpy functions (np.cos, np.exp, ...) instead of math.*: the function receives arrays",
    ),
    (
        "only 0-dimensional arrays",
        "use numpy functions (np.cos, np.exp, ...) instead of math.*: the function receives arrays",
    ),
    ("only integer scalar arrays", "index with integer arrays or use np.where: the function receives arrays"),
)


def describe_failure(name: str, exc: Exception, inputs: dict) -> str:
    """One line for an exception raised inside reward ``name`` on ``inputs``."""
    text = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    hint = next((h for key, h in SCALAR_ONLY_HINTS if key in str(exc)), None)
    n = max((np.size(v) for v in inputs.values()), default=0)
    where = ", ".join(f"{k} in [{float(np.min(v)):.3g}, {float(np.max(v)):.3g}]" for k, v in inputs.items())
    return f"reward {name} raised {text} on arrays of {n} steps ({where})" + (f"; hint: {hint}" if hint else "")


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
    """Find a reward by registry name (case-insensitive), ``path/to/file.py:function``,
    ``package.module:function``, or return ``spec`` itself if it is a Reward or a function.

    Raises:
        ConfigError: the name, file or function does not exist.
    """
    if isinstance(spec, Reward):
        return spec
    if callable(spec):
        for reward in REWARDS.values():
            if reward.fn is spec:
                return reward
        return Reward(spec.__name__, spec)
    allowed = f"a registered reward ({', '.join(r.name for r in REWARDS.values())}) or path/to/file.py:function or module:function"
    if not isinstance(spec, str):
        raise ConfigError("rewards", spec, allowed)
    if spec.lower() in REWARDS:
        return REWARDS[spec.lower()]
    if ":" not in spec:
        raise ConfigError("rewards", spec, allowed)
    where, _, attr = spec.rpartition(":")
    module = _load_module(where, spec, allowed)
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise ConfigError("rewards", spec, f"{allowed}; {where!r} has no function {attr!r}")
    return get_reward(fn)


def _load_module(where: str, spec: str, allowed: str):
    try:
        if where.endswith(".py"):
            path = Path(where).expanduser().resolve()
            if not path.is_file():
                raise ConfigError("rewards", spec, f"{allowed}; no file {str(path)!r}")
            name = f"replicate_user_{path.stem}_{abs(hash(str(path)))}"
            # loaded again when its content changed: an edited file in a notebook's kernel is
            # the edited reward, never the one loaded before under the new file's key
            source = path.read_bytes()
            digest = hashlib.blake2b(source, digest_size=16).hexdigest()
            loaded = sys.modules.get(name)
            if loaded is not None and getattr(loaded, "__replicate_digest__", None) == digest:
                return loaded
            loader_spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(loader_spec)
            module.__replicate_digest__ = digest
            registered = dict(REWARDS)
            sys.modules[name] = module
            global _RELOADING
            _RELOADING = name if loaded is not None else None
            try:
                # the bytes read for the digest, compiled: never a __pycache__ of the file that
                # an edit within the same second and of the same size would leave looking current
                exec(compile(source, str(path), "exec"), module.__dict__)
            except BaseException:
                del sys.modules[name]
                REWARDS.clear()  # what the failed file registered goes with it
                REWARDS.update(registered)
                raise
            finally:
                _RELOADING = None
            return module
        return importlib.import_module(where)
    except ConfigError:
        raise
    except Exception as exc:  # the user's file failed to import: say why in one line
        raise ConfigError("rewards", spec, f"{allowed}; importing it failed: {type(exc).__name__}: {exc}") from None


# --- shared pieces of the paper's rewards ---------------------------------------------------
def battery_difference(battery_before, battery_after, capacity_mah, max_step_drain_mah, reading="max_step_drain"):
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


def _check_beta(params):
    check_in_range("reward_params.beta", params.get("beta", paper.BETA), 0.0, 1.0)
    check_choice("reward_params.delta_b_reading", params.get("delta_b_reading", "max_step_drain"), DELTA_B_READINGS)


def _check_delta_reading(params):
    check_choice("reward_params.delta_b_reading", params.get("delta_b_reading", "max_step_drain"), DELTA_B_READINGS)


def _check_readings(params):
    check_choice("reward_params.delta_b_reading", params.get("delta_b_reading", "max_step_drain"), DELTA_B_READINGS)
    check_choice("reward_params.r5_reading", params.get("r5_reading", "consumption"), R5_READINGS)


def is_rho(rho) -> bool:
    """Whether ``rho`` is R6's balance vector (Eq. R6): 4 numbers, 1 >= rho1 > rho2 > rho3 > rho4 >= 0."""
    return (
        isinstance(rho, (list, tuple))
        and len(rho) == 4
        and all(isinstance(r, (int, float)) and not isinstance(r, bool) for r in rho)
        and 1 >= rho[0] > rho[1] > rho[2] > rho[3] >= 0
    )


def _check_rho(params):
    rho = params.get("rho", paper.RHO)
    if not is_rho(rho):
        raise ConfigError(
            "reward_params.rho",
            list(rho) if isinstance(rho, tuple) else rho,
            "4 numbers with 1 >= rho1 > rho2 > rho3 > rho4 >= 0",
        )


# --- the paper's rewards ----------------------------------------------------------------------
@register_reward("R1", equation="R1", node="body", balancing=("beta",), validate=_check_beta)
def r1(
    perf,
    battery_before,
    battery_after,
    capacity_mah,
    max_step_drain_mah,
    beta=paper.BETA,
    delta_b_reading="max_step_drain",
):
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


@register_reward("R2", equation="R2", node="body", balancing=("beta",), validate=_check_beta)
def r2(perf, battery_after, beta=paper.BETA):
    """R2 = beta * min(Ps)/Ps + (1 - beta) * B_r(t)/B_max   (paper, Eq. R2).

    Args:
        perf: min(Ps)/Ps, in (0, 1].
        battery_after: B_r(t)/B_max, in [0, 1].
        beta: balancing parameter in [0, 1] (paper: 0.3).
    """
    return beta * perf + (1 - beta) * battery_after


@register_reward("R3", equation="R3", node="body", validate=_check_delta_reading)
def r3(battery_before, battery_after, capacity_mah, max_step_drain_mah, delta_b_reading="max_step_drain"):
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


@register_reward("R5", equation="R5", node="body", validate=_check_readings)
def r5(
    fm_norm,
    consumed_mah,
    harvested_mah,
    battery_before,
    battery_after,
    capacity_mah,
    max_step_drain_mah,
    r5_reading="consumption",
    delta_b_reading="max_step_drain",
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
    if r5_reading == "consumption":
        energy = np.asarray(consumed_mah) / max_step_drain_mah
    elif r5_reading == "net_consumption":
        energy = (np.asarray(consumed_mah) - harvested_mah) / max_step_drain_mah
    else:
        energy = battery_difference(battery_before, battery_after, capacity_mah, max_step_drain_mah, delta_b_reading)
    return np.cos((np.asarray(fm_norm) - energy) / 2)


@register_reward("R6", equation="R6", node="buoy", balancing=("rho",), validate=_check_rho)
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


# --- checking a student's reward ---------------------------------------------------------------
def check_reward(reward, quantities, params: dict | None = None) -> Reward:
    """Check that a reward is well formed on sample step quantities.

    Checks that its arguments are known, that it returns a finite numeric array of the batch's
    shape (or a scalar), and that its values lie in [-1, 1] (the engine would clip them).

    Args:
        reward: a registry name, ``file.py:function`` spec, Reward or function.
        quantities: sample step quantities, e.g. from :func:`replicate.engine.sample_quantities`,
            or a node (``BodyNode()``, ``Buoy()``), whose quantities are then sampled and named
            with their units in the messages.
        params: reward parameters (default: none, so the function's defaults apply).

    Returns:
        The Reward.

    Raises:
        RewardError: with a message that says what is wrong.
    """
    reward = get_reward(reward)
    params = dict(params or {})
    record = getattr(quantities, "step_quantities", None)
    if record is not None:
        quantities = sample_quantities(quantities)
    taken, fixed = reward.bind(record if record is not None else quantities.keys(), params)
    shape = np.broadcast_shapes(*(np.shape(v) for v in quantities.values()))
    try:
        value = reward.fn(**{k: quantities[k] for k in taken}, **fixed)
    except Exception as exc:
        raise RewardError(
            f"reward {reward.name} fails on arrays of shape {shape}: {type(exc).__name__}: {exc}"
        ) from None
    _check_value(reward.name, value, shape, strict_range=True)
    return reward


def _check_value(name, value, shape, strict_range: bool):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RewardError(f"reward {name} returned {type(value).__name__}, not numbers") from None
    if arr.shape not in ((), shape):
        raise RewardError(
            f"reward {name} returned shape {arr.shape}; it must return shape {shape} (one value per run) or a scalar"
        )
    if not np.isfinite(arr).all():
        raise RewardError(f"reward {name} returned {int((~np.isfinite(arr)).sum())} non-finite values (NaN or inf)")
    if strict_range and (arr.min() < -1 or arr.max() > 1):
        raise RewardError(
            f"reward {name} returned values in [{arr.min():.3g}, {arr.max():.3g}]; rewards must lie in [-1, 1] "
            "(the engine clips them, as the paper does, which would hide part of your signal)"
        )
    return arr
