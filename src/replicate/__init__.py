"""Replication of Rioual et al. (2021), "Design and Comparison of Reward Functions in
Reinforcement Learning for Energy Management of Sensor Nodes" (arXiv 2106.01114).

The library is plain Python and numpy; only :mod:`replicate.__main__` knows Hydra.
"""

from replicate.errors import ConfigError, RewardError
from replicate.rewards import REWARDS, get_reward, register_reward
from replicate.sweeps import load_sweep
from replicate.validation import check_reward

__all__ = [
    "ConfigError",
    "RewardError",
    "REWARDS",
    "check_reward",
    "get_reward",
    "load_sweep",
    "register_reward",
]
__version__ = "0.1.0"
