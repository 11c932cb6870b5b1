"""The arms of an experiment: one reward configuration each (see :class:`replicate.engine.Arm`)."""

from __future__ import annotations

from replicate.engine import Arm
from replicate.errors import ConfigError


def make_arms(rewards, reward_params: dict) -> list[Arm]:
    """One arm per reward spec, all with the same parameters."""
    if not rewards:
        raise ConfigError("rewards", list(rewards), "a non-empty list of reward names or file.py:function")
    arms = [Arm.make(spec, reward_params) for spec in rewards]
    labels = [a.label for a in arms]
    if len(set(labels)) != len(labels):
        raise ConfigError("rewards", list(rewards), "distinct rewards")
    return arms
