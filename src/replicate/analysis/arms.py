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


def published(node_name: str) -> list[str]:
    """Every published reward made for the node ``node_name``: the paper's (R1-R5 on the body
    node, R6 and R7 on the buoy) and the zoo's (:data:`replicate.zoo.ZOO`, by ``entry.nodes``)."""
    from replicate.rewards import REWARDS
    from replicate.zoo import ZOO

    paper = [r.name for r in REWARDS.values() if r.equation and r.node == node_name]
    return paper + [name for name, entry in ZOO.items() if node_name in entry.nodes and name not in paper]


def expand_zoo(rewards: list, node_name: str) -> list:
    """``rewards`` with the word ``zoo`` replaced by :func:`published` for the node (each reward once)."""
    out = []
    for spec in rewards:
        for reward in published(node_name) if isinstance(spec, str) and spec.lower() == "zoo" else [spec]:
            if reward not in out:
                out.append(reward)
    return out
