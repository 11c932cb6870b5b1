"""Errors raised for user mistakes.

The command line turns these into a one-line message and a non-zero exit, without a
traceback. Each message names the offending key, the value given and what is allowed.
"""

import math


class ConfigError(ValueError):
    """A configuration value is invalid.

    Args:
        key: dotted config key, e.g. ``node.capacity_mah``.
        value: the value that was given.
        allowed: a short description of what is allowed.
    """

    def __init__(self, key: str, value, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key}={value!r} is invalid: allowed {allowed}")


class RewardError(ValueError):
    """A reward function is not well formed (wrong arguments, shape, NaN, range)."""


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


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
