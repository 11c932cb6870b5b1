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


class NodeEnv(gym.Env):
    """Any :class:`~replicate.models.node.Node` as an environment:
    ``NodeEnv(SineNode(), "file.py:reward")``; the reward is checked as the command line checks
    a run's."""

    metadata = {"render_modes": []}

    def __init__(self, node, reward, reward_params=None, experiment_seed: int = 0):
        from replicate import validation
        from replicate.engine import Arm

        params = dict(reward_params or {})
        validation.check_rewards_fit_node([reward], node)
        validation.check_reward_params([reward], params)
        validation.validate_rewards(node, [reward], params)
        self.node = node
        self.arm = Arm.make(reward, params)
        self.experiment_seed = int(experiment_seed)
        self.action_space = spaces.Discrete(node.n_actions)
        self.observation_space = spaces.Discrete(node.n_states)
        self._rows = np.zeros(1, dtype=np.int64)
        self._evaluate = self.arm.reward.evaluator(node.step_quantities, params)
        self._env = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a deployment. ``seed`` is the run index (default: the next one)."""
        super().reset(seed=seed)
        self.run = int(seed if seed is not None else self.np_random.integers(2**31))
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
        reward = float(np.ravel(self._evaluate(quantities))[0])
        self._charge = charge
        self._t += 1
        state = self.node.observe(self._env, self._t, charge, self._rows)
        truncated = self._t >= self.node.n_steps
        info = {"battery": float(charge[0] / self.node.capacity), **{k: float(np.ravel(v)[0]) for k, v in log.items()}}
        return int(state[0]), reward, False, truncated, info


class BodyNodeEnv(NodeEnv):
    """The body sensor node of the paper, as a Gymnasium environment.

    ## Description
    A chest-worn heart-rate node with a kinetic harvester and a 100 mAh battery, worn for a
    week. The wearer starts a new activity (relax, walk, run) every 30 min; every 20 min the
    node picks one of five operating modes, trading how often it measures against how much
    current it draws (paper, Section "Energy management of a body sensor node"; model in
    :mod:`replicate.models.body_node`).

    ## Action Space
    ``Discrete(5)``. Index ``i`` is the paper's action ``i + 1`` (Table "Set of actions").
    Index 0 draws the MOST energy and index 4 the LEAST: the opposite of the buoy's order,
    where index 4 measures most.

    | index | paper's action | clock Fp | measurement period Ps | current | charge per 20-min decision |
    |---|---|---|---|---|---|
    | 0 | action 1 | 32 MHz | every minute | 0.6278 mA | 0.209 mAh (the most energy) |
    | 1 | action 2 | 4 MHz | every minute | 0.4873 mA | 0.162 mAh |
    | 2 | action 3 | 4 MHz | every 5 min | 0.2292 mA | 0.076 mAh |
    | 3 | action 4 | 4 MHz | every 20 min | 0.2044 mA | 0.068 mAh |
    | 4 | action 5 | 1 MHz | every 60 min | 0.1926 mA | 0.064 mAh (the least energy) |

    ## Observation Space
    ``Discrete(3)``: the activity class of the dominant motion frequency Fm at the start of the
    decision:

    | observation | activity | Fm | harvest (at 3.7 V) |
    |---|---|---|---|
    | 0 | relax | Fm <= 1 Hz | 2.4 uW (0.0006 mA) |
    | 1 | walk | 1 < Fm <= 2 Hz | 180.3 uW (0.049 mA) |
    | 2 | run | Fm > 2 Hz | 678.3 uW (0.183 mA) |

    ## Rewards
    The chosen reward of the step's quantities (``"R1"`` ... ``"R5"``, ``"file.py:function"``
    or a function, see :mod:`replicate.rewards`), as the batched engine computes it, checked
    when the environment is made as the command line checks a run's (:mod:`replicate.validation`).
    ``perf`` is min(Ps)/Ps: 1 for indices 0 and 1, 1/60 for index 4.

    ## Starting State
    The battery full (``initial_soc`` 1.0); the activity schedule and Fm of run ``k`` of the
    experiment whose seed is ``experiment_seed``, for ``reset(seed=k)``.

    ## Episode End
    Truncated after the deployment (504 decisions for a week); never terminated: an empty
    battery leaves demand unmet (``info["unmet_mah"]``) and earns ``perf`` 0.

    ## Arguments
    ``reward`` (default ``"R1"``), ``reward_params`` (default ``{"beta": 0.3}``),
    ``experiment_seed`` (the experiment whose run ``k`` ``reset(seed=k)`` reproduces), and any
    :class:`replicate.models.body_node.BodyNode` field as a keyword (``voltage_v=3.0``,
    ``days=1``).

    ```python
    env = gymnasium.make("replicate/BodyNode-v0", reward="R5")
    state, info = env.reset(seed=0)          # run 0's week
    state, reward, terminated, truncated, info = env.step(4)   # action 5: 1 MHz, every 60 min
    ```
    """

    def __init__(self, reward="R1", reward_params=None, experiment_seed: int = 0, **node_kwargs):
        super().__init__(BodyNode(**node_kwargs), reward, reward_params or {"beta": paper.BETA}, experiment_seed)


class BuoyEnv(NodeEnv):
    """The solar marine buoy near Lorient, as a Gymnasium environment.

    ## Description
    A buoy with an anemometer, a barometric sensor, a Cortex-M4 MCU, a CC1000 radio, a beacon
    at night, two 10 Wp panels and a 5.2 Ah battery (3.2 Ah in the paper's second experiment),
    deployed for 21 days from 1 October; every 30 min the agent picks a measurement frequency
    (paper, Sections on the piecewise and continuous rewards; model in
    :mod:`replicate.models.buoy`).

    ## Action Space
    ``Discrete(5)``: the measurement frequency. Index 0 draws the LEAST energy and index 4 the
    MOST: the opposite of the body node's order, where index 0 draws most. Each measurement
    powers the sensors and MCU for 65 s and the radio for 1 s (0.0158 Wh); the beacon adds
    0.2125 W while dark, whatever the action.

    | index | measurements per hour | Fs (= ``perf``) | mean power, beacon off | energy per 30-min decision |
    |---|---|---|---|---|
    | 0 | 2 | 0.036 | 0.032 W | 0.016 Wh (the least energy) |
    | 1 | 5 | 0.091 | 0.079 W | 0.040 Wh |
    | 2 | 10 | 0.182 | 0.158 W | 0.079 Wh |
    | 3 | 24 | 0.436 | 0.380 W | 0.190 Wh |
    | 4 | 55 | 1.0 | 0.871 W | 0.436 Wh (the most energy) |

    ## Observation Space
    ``Discrete(8)``: the battery's state of charge B in 8 equal bins, observation ``i`` for
    ``i/8 <= B < (i+1)/8`` (the last bin closed): 0 is 0-12.5 %, 7 is 87.5-100 %; the bin edges
    fall on R6's bands at 25, 50 and 75 %.

    ## Rewards
    The chosen reward of the step's quantities (``"R6"``, ``"R7"``, ``"file.py:function"`` or a
    function, see :mod:`replicate.rewards`), as the batched engine computes it, checked when the
    environment is made (:mod:`replicate.validation`). ``perf`` is Fs times the share of the load
    the battery could supply.

    ## Starting State
    The battery full (``initial_soc`` 1.0); the daily cloudiness of run ``k`` of the experiment
    whose seed is ``experiment_seed``, for ``reset(seed=k)``.

    ## Episode End
    Truncated after the deployment (1008 decisions for 21 days); never terminated: an empty
    battery leaves demand unmet (``info["unmet_wh"]``) and earns ``perf`` 0.

    ## Arguments
    ``reward`` (default ``"R7"``), ``reward_params`` (e.g. ``{"rho": [1, 0.6, 0.3, 0]}``),
    ``experiment_seed``, and any :class:`replicate.models.buoy.Buoy` field as a keyword
    (``capacity_ah=3.2``, ``days=24``, ``cache_dir="data/cache/solar"``).

    ```python
    env = gymnasium.make("replicate/Buoy-v0", reward="R7", capacity_ah=3.2)
    state, info = env.reset(seed=0)          # run 0's weather
    state, reward, terminated, truncated, info = env.step(4)   # 55 measurements per hour
    ```
    """

    def __init__(self, reward="R7", reward_params=None, experiment_seed: int = 0, **node_kwargs):
        super().__init__(Buoy(**node_kwargs), reward, reward_params, experiment_seed)


for _name, _cls in (("BodyNode", "BodyNodeEnv"), ("Buoy", "BuoyEnv")):  # registered on import
    if f"replicate/{_name}-v0" not in gym.registry:
        gym.register(id=f"replicate/{_name}-v0", entry_point=f"replicate.envs:{_cls}")
