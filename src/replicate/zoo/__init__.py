"""The reward zoo: rewards that other groups published for energy-harvesting nodes, each a plain
numpy function of the nodes' step quantities in its own module, registered (like R1-R7) under a
short name, with where its formula was read.

:data:`ZOO` lists them in order; importing this package registers them all, and
:func:`replicate.rewards.get_reward` imports it when a name is not yet registered.
"""

from __future__ import annotations

from replicate.zoo.registry import ZOO, ZooEntry, zoo_reward

# each module registers its reward on import; ZOO keeps this order (the leaderboard's)
# isort: off
from replicate.zoo import (  # noqa: F401
    murad2019,
    aces2020,
    ember2020,
    shresthamali2017,
    shresthamali_dqn,
)
# isort: on

__all__ = ["ZOO", "ZooEntry", "zoo_reward"]
