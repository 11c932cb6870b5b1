"""Gymnasium front ends of the two nodes: one model, two front ends, no second physics.

``import replicate.envs`` registers ``replicate/BodyNode-v0`` and ``replicate/Buoy-v0``.
Each step calls the node's own ``step`` on a batch of one, so an episode reproduces a row of
the batched engine exactly: ``reset(seed=k)`` gives the environment of run ``k`` of an
experiment whose seed is ``experiment_seed``, the same draws as row ``k`` of
``replicate.engine.simulate(node, ..., seed=experiment_seed)``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from replicate import paper
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy


class _NodeEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, node, reward, reward_params=None, experiment_seed: int = 0):
        from replicate.engine import Arm

        self.node = node
        self.arm = Arm.make(reward, reward_params)
        self.experiment_seed = int(experiment_seed)
        self.action_space = spaces.Discrete(node.n_actions)
        self.observation_space = spaces.Discrete(node.n_states)
        self._rows = np.zeros(1, dtype=np.int64)
        self._evaluate = None
        self._env = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a deployment. ``seed`` is the run index (default: the next one)."""
        super().reset(seed=seed)
        run = seed if seed is not None else int(self.np_random.integers(2**31))
        self.run = int(run)
        self._env = self.node.sample_environment(self.experiment_seed, np.array([self.run]))
        self._t = 0
        self._charge = self.node.battery.initial_charge(1)
        state = self.node.observe(self._env, 0, self._charge, self._rows)
        return int(state[0]), {"run": self.run, "battery": float(self._charge[0] / self.node.capacity)}

    def step(self, action):
        if self._env is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        charge, quantities, log = self.node.step(self._env, self._t, np.array([int(action)]), self._charge, self._rows)
        if self._evaluate is None:
            self._evaluate = self.arm.reward.evaluator(quantities.keys(), self.arm.params)
        reward = float(np.asarray(self._evaluate(quantities)).reshape(-1)[0])
        self._charge = charge
        self._t += 1
        state = self.node.observe(self._env, self._t, charge, self._rows)
        truncated = self._t >= self.node.n_steps
        info = {"battery": float(charge[0] / self.node.capacity), **{k: float(np.ravel(v)[0]) for k, v in log.items()}}
        return int(state[0]), reward, False, truncated, info


class BodyNodeEnv(_NodeEnv):
    """The body sensor node of the paper, as a Gymnasium environment.

    ## Description
    A chest-worn heart-rate node with a kinetic harvester and a 100 mAh battery, for a week.
    The wearer starts a new activity (relax, walk, run) every 30 min; the node picks one of five
    operating modes every 20 min (paper, Section "Energy management of a body sensor node").

    ## Action space
    ``Discrete(5)``: actions 1-5 of the paper's Table "Set of actions" (index 0 is action 1,
    32 MHz and a measurement every minute, 0.6278 mA; index 4 is action 5, 1 MHz, every 60 min,
    0.1926 mA).

    ## Observation space
    ``Discrete(3)``: the activity class from the dominant motion frequency Fm: 0 relax
    (Fm <= 1 Hz), 1 walk (1 < Fm <= 2 Hz), 2 run (Fm > 2 Hz).

    ## Rewards
    The chosen reward (``"R1"`` ... ``"R5"``, ``"file.py:function"`` or a function of step
    quantities, see :mod:`replicate.rewards`), clipped to [-1, 1].

    ## Episode end
    Truncated after the deployment (504 decisions for a week); never terminated (an empty
    battery leaves demand unmet, recorded in ``info["unmet_mah"]``).

    ## Arguments
    ``reward`` (default ``"R1"``), ``reward_params`` (e.g. ``{"beta": 0.3}``),
    ``experiment_seed`` (the experiment whose run ``k`` ``reset(seed=k)`` reproduces), and any
    :class:`replicate.models.body_node.BodyNode` field as a keyword (``voltage_v=3.0``).
    """

    def __init__(self, reward="R1", reward_params=None, experiment_seed: int = 0, **node_kwargs):
        super().__init__(BodyNode(**node_kwargs), reward, reward_params or {"beta": paper.BETA}, experiment_seed)


class BuoyEnv(_NodeEnv):
    """The solar marine buoy near Lorient, as a Gymnasium environment.

    ## Description
    A buoy with an anemometer, a barometric sensor, a Cortex-M4 MCU, a CC1000 radio, a beacon
    at night, two 10 Wp panels and a 5.2 Ah battery (3.2 Ah in the paper's second experiment),
    for 21 days; the agent picks a measurement frequency every 30 min (paper, Sections on the
    piecewise and continuous rewards; model in :mod:`replicate.models.buoy`).

    ## Action space
    ``Discrete(5)``: measurement frequencies 2, 5, 10, 24, 55 per hour (index 0 to 4).

    ## Observation space
    ``Discrete(8)``: the battery's state of charge in 8 equal bins (bin edges on R6's bands).

    ## Rewards
    The chosen reward (``"R6"``, ``"R7"``, ``"file.py:function"`` or a function), clipped to
    [-1, 1].

    ## Episode end
    Truncated after the deployment (1008 decisions for 21 days); never terminated.

    ## Arguments
    ``reward`` (default ``"R7"``), ``reward_params`` (e.g. ``{"rho": [1, 0.6, 0.3, 0]}``),
    ``experiment_seed``, and any :class:`replicate.models.buoy.Buoy` field as a keyword
    (``capacity_ah=3.2``, ``cache_dir="data/cache/solar"``).
    """

    def __init__(self, reward="R7", reward_params=None, experiment_seed: int = 0, **node_kwargs):
        super().__init__(Buoy(**node_kwargs), reward, reward_params, experiment_seed)


def register_envs() -> None:
    """Register the environments with Gymnasium (done on import of this module)."""
    for env_id, entry in (("replicate/BodyNode-v0", "replicate.envs:BodyNodeEnv"), ("replicate/Buoy-v0", "replicate.envs:BuoyEnv")):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry)


register_envs()
