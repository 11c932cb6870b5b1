"""Errors raised for user mistakes, and the checks that raise them.

The command line turns these, and Ctrl-C or SIGTERM (:func:`stopping`), into a one-line message
and a non-zero exit, without a traceback. A config value's message names the key, the value given and what is allowed; a
reward's value (:func:`check_value`, the one check of every reward value, before and during a
run) names the reward, what is wrong, where, and what to write instead.
"""

from __future__ import annotations

import math
import signal
import sys
from contextlib import contextmanager

import numpy as np


class ConfigError(ValueError):
    """A configuration value is invalid.

    Args:
        key: dotted config key, e.g. ``node.capacity_mah``.
        value: the value that was given.
        allowed: a short description of what is allowed.
        message: the whole line, where it is not ``key=value is invalid: allowed ...``.
    """

    def __init__(self, key: str, value, allowed: str, message: str | None = None):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(message or f"{key}={value!r} is invalid: allowed {allowed}")


class RewardError(ValueError):
    """A reward function is not well formed (wrong arguments, shape, NaN, range)."""


def report_errors(fn, *args):
    """``fn(*args)``; a user mistake ends as one line on standard error and exit code 2."""
    try:
        return fn(*args)
    except (ConfigError, RewardError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)


class Stopped(SystemExit):
    """The exit a SIGTERM raises (:func:`stopping`), told apart from a reward's own ``sys.exit``."""


@contextmanager
def stopping(what: str):
    """Ctrl-C (SIGINT) and SIGTERM inside this block end the process with one line,
    ``interrupted: WHAT`` or ``stopped (SIGTERM): WHAT``, and exit code 130 or 143 (128 + the
    signal), not a traceback; a write they interrupt is finished or undone on the way out
    (:mod:`replicate.outputs`). Yields the SIGTERM handler."""

    def stop(signum, frame):
        print(f"stopped (SIGTERM): {what}", file=sys.stderr)
        raise Stopped(128 + signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield stop
    except KeyboardInterrupt:
        print(f"interrupted: {what}", file=sys.stderr)
        sys.exit(130)
    finally:
        signal.signal(signal.SIGTERM, previous)


def check_positive(key: str, value, *, strict: bool = True) -> float:
    """Return ``value`` as a float, or raise ConfigError unless it is (strictly) positive."""
    if not (_is_number(value) and (value > 0 if strict else value >= 0)):
        raise ConfigError(key, value, "a number > 0" if strict else "a number >= 0")
    return float(value)


def check_int(key: str, value, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int, or raise ConfigError if it is not an integer >= minimum."""
    if isinstance(value, bool) or not isinstance(value, int) or (minimum is not None and value < minimum):
        raise ConfigError(key, value, "an integer" + (f" >= {minimum}" if minimum is not None else ""))
    return value


def check_in_range(key: str, value, low: float, high: float) -> float:
    """Return ``value`` as a float, or raise ConfigError unless low <= value <= high."""
    if not (_is_number(value) and low <= value <= high):
        raise ConfigError(key, value, f"a number in [{low}, {high}]")
    return float(value)


def check_choice(key: str, value, choices) -> str:
    """Return ``value`` or raise ConfigError unless it is one of ``choices``."""
    if value not in choices:
        raise ConfigError(key, value, "one of " + ", ".join(map(str, choices)))
    return value


def changed_key(obj, *names: str) -> str:
    """The first of the dataclass fields ``names`` of ``obj`` whose value differs from its
    default (the one the user most likely set, so the one a cross-check blames), else the last."""
    import dataclasses

    defaults = {f.name: f.default for f in dataclasses.fields(obj)}
    return next((n for n in names if getattr(obj, n) != defaults.get(n)), names[-1])


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


# --- a reward's values ------------------------------------------------------------------------
#: Values beyond [-1, 1] by at most this are rounding (R3 at the largest drain computes
#: -1 - 1e-13) and are clipped silently; anything further out is the reward's own range.
RANGE_TOLERANCE = 1e-9

_CLIP = {"on": False}


class NonFiniteReward(RewardError):
    """A reward returned NaN or inf (the preflight tells a node's fault from a reward's by it)."""


@contextmanager
def clipping(on: bool = True):
    """Inside this block rewards outside [-1, 1] are clipped, as the paper does, instead of
    stopping the run (the command line's ``clip_rewards=true``)."""
    before, _CLIP["on"] = _CLIP["on"], bool(on)
    try:
        yield
    finally:
        _CLIP["on"] = before


def leaves_range(low, high) -> bool:
    """Whether reward values spanning [low, high] stop a run: outside [-1, 1] beyond rounding
    while clipping is off."""
    return not _CLIP["on"] and (low < -1 - RANGE_TOLERANCE or high > 1 + RANGE_TOLERANCE)


#: What a scalar-only reward raises when it receives arrays, and the hint that fixes it.
_MATH = "use numpy functions (np.cos, np.exp, ...) instead of math.*: the function receives arrays"
SCALAR_ONLY_HINTS = (
    ("truth value of an array", "use np.where(condition, a, b) instead of if/else: the function receives arrays"),
    ("only length-1 arrays", _MATH),
    ("only 0-dimensional arrays", _MATH),
    ("only integer scalar arrays", "index with integer arrays or use np.where: the function receives arrays"),
)


def as_text(x) -> str:
    """A number as the messages write it: 4 significant digits, a float written as one (``1.0``)."""
    text = f"{float(x):.4g}"
    return text if any(c in text for c in ".en") else text + ".0"


def at_step(inputs: dict | None, shape: tuple, index) -> str:
    """`` at perf=0.5, battery_after=0.0``: the inputs of the step at ``index`` of a batch of ``shape``."""
    if not inputs:
        return ""
    values = {k: (np.broadcast_to(v, shape)[index] if np.ndim(v) else v) for k, v in inputs.items()}
    return " at " + ", ".join(f"{k}={as_text(v)}" for k, v in values.items())


def describe_failure(name: str, exc: Exception, inputs: dict, params: dict | None = None) -> str:
    """One line for an exception raised inside reward ``name`` on ``inputs`` (and ``params``)."""
    text = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    hint = next((h for key, h in SCALAR_ONLY_HINTS if key in str(exc)), None)
    n = max((np.size(v) for v in inputs.values()), default=0)
    where = ", ".join(f"{k} in [{float(np.min(v)):.3g}, {float(np.max(v)):.3g}]" for k, v in inputs.items())
    where += "".join(f", {k}={v!r}" for k, v in (params or {}).items())
    return f"reward {name} raised {text} on arrays of {n} steps ({where})" + (f"; hint: {hint}" if hint else "")


def check_value(name: str, value, shape: tuple, inputs: dict | None = None, allow_out_of_range=None) -> np.ndarray:
    """A reward's value on a batch of ``shape``, checked, as a float array clipped to [-1, 1].

    Args:
        name: the reward's name, for messages.
        value: what the reward returned.
        shape: the batch's shape (the broadcast shape of the reward's inputs).
        inputs: the step quantities it was given, to say where a value is wrong.
        allow_out_of_range: values outside [-1, 1] are clipped, not refused (default: whether
            :func:`clipping` is on).

    Raises:
        RewardError: not numbers, another shape, NaN or inf, or outside [-1, 1] beyond rounding.
    """
    allow = _CLIP["on"] if allow_out_of_range is None else allow_out_of_range
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == shape:
        low, high = value.min(initial=0.0), value.max(initial=0.0)  # NaN propagates: it fails both tests
        if -1.0 <= low and high <= 1.0:
            return value  # the common case: two passes over the values, nothing copied
    if value is None:
        raise RewardError(f"reward {name} returned None: did you forget return?")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RewardError(
            f"reward {name} returned {type(value).__name__}, not numbers: it must return one number per step"
        ) from None
    if arr.shape != tuple(shape):
        if arr.shape == () and shape != ():
            raise RewardError(
                f"reward {name} returned one number for a batch of shape {shape}: a reward is elementwise, each "
                "step's value from that step's inputs (write perf * battery_after, not "
                "float(np.mean(perf * battery_after)); np.full_like(perf, 0.5) for a constant)"
            )
        raise RewardError(
            f"reward {name} returned shape {arr.shape}; it must return shape {tuple(shape)}, one value per step "
            "computed from that step's inputs"
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        i = np.unravel_index(int(np.argmax(bad)), arr.shape)
        kind = "NaN" if np.isnan(arr[i]) else ("inf" if arr[i] > 0 else "-inf")
        raise NonFiniteReward(
            f"reward {name} returned {kind}{at_step(inputs, arr.shape, i)} ({int(bad.sum())} of {arr.size} steps non-finite): "
            "make it finite at every input (np.where(x > 0, np.log(x), -1.0) guards a log or a division)"
        )
    outside = (arr < -1 - RANGE_TOLERANCE) | (arr > 1 + RANGE_TOLERANCE)
    if not allow and outside.any():
        i = np.unravel_index(int(np.argmax(outside)), arr.shape)
        raise RewardError(
            f"reward {name} returned values in [{arr.min():.3g}, {arr.max():.3g}], e.g. {arr[i]:.3g}"
            f"{at_step(inputs, arr.shape, i)}; rewards must lie in [-1, 1]: rescale it by a bound known in advance, or set "
            "clip_rewards=true to clip as the paper does"
        )
    return np.clip(arr, -1.0, 1.0)
