"""Replication of Rioual et al. (2021), "Design and Comparison of Reward Functions in
Reinforcement Learning for Energy Management of Sensor Nodes" (arXiv 2106.01114).

The library is plain Python and numpy; only :mod:`replicate.__main__` knows Hydra. The public
names below are imported when first used, so that ``python -m replicate`` can take Ctrl-C
before numpy and Hydra load (:func:`replicate.__main__.launch`).
"""

import importlib

_PUBLIC = {
    "ConfigError": "replicate.errors",
    "RewardError": "replicate.errors",
    "REWARDS": "replicate.rewards",
    "get_reward": "replicate.rewards",
    "register_reward": "replicate.rewards",
    "load_sweep": "replicate.sweeps",
    "check_reward": "replicate.validation",
}
__all__ = list(_PUBLIC)
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'replicate' has no attribute {name!r}")
