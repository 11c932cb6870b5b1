"""A deep Q-learning agent for the buoy: stable-baselines3's DQN, trained online on one deployment.

The paper's conclusion names deep Q-learning as future work. :func:`train_dqn` trains a DQN
(:class:`stable_baselines3.DQN`, a small MLP on the one-hot battery bin, CPU) online for ONE
deployment, exactly as the tabular agent learns: ``node.n_steps`` environment steps, never a
second pass over the same weather. Run ``k`` sees the weather of the environment stream of run
``k`` (:class:`replicate.envs.NodeEnv` reproduces row ``k`` of the batched engine), and its
DQN is seeded by :func:`dqn_seed`, so its numbers do not depend on what else runs.

The DQN's greedy action per bin (argmax of its Q-network on each of the one-hot observations)
is recorded after every decision in the engine's bit-set format
(:attr:`replicate.engine.Simulation.policy`), so that its learning time follows the tabular
agent's definition (:mod:`replicate.learning`). The comparison with the tabular agent, its
tables and its figure are :mod:`replicate.experiments.dqn`.

Needs the optional extra ``rl`` (``torch`` and ``stable-baselines3``; install ``torch==2.13.0`` first).

Exploration (SB3's own schedule, documented in ``conf/exp/dqn.yaml``): uniform actions for the
first ``learning_starts`` steps (one day), then epsilon-greedy with epsilon falling linearly
from ``exploration_initial_eps`` (0.5) to ``exploration_final_eps`` (0.1) over the first
``exploration_fraction`` of the deployment, then constant: the same range as the tabular
agent's heuristic (``epsilon_max`` = 0.5, ``epsilon_min`` = 0.1).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import random
import sys
import warnings

import numpy as np

from replicate.errors import ConfigError, check_in_range, check_int, check_positive
from replicate.models.buoy import Buoy

#: Seed stream of the DQN of run k: SeedSequence(seed, spawn_key=(k, DQN_STREAM)); streams 0 and
#: 1 are the environment and the tabular agent's exploration (:mod:`replicate.seeding`).
DQN_STREAM = 2

#: DQN hyper-parameters (keys of ``options.dqn``); gamma is the agent's (0.8).
DQN_DEFAULTS = {
    "learning_rate": 1e-3,  # Adam step size (SB3's 1e-4 is too slow for one deployment)
    "net_arch": [32, 32],  # hidden layers of the MLP on the one-hot bin
    "batch_size": 32,  # transitions per gradient step
    "buffer_size": None,  # replay capacity; None: the whole deployment
    "learning_starts": 48,  # uniform random actions, no training, for one day (48 steps)
    "train_freq": 1,  # a gradient step after every decision
    "gradient_steps": 1,  # gradient steps per training call
    "target_update_interval": 48,  # steps between hard target-network updates (one day)
    "exploration_fraction": 0.15,  # part of the deployment over which epsilon falls (about 3 days of 21)
    "exploration_initial_eps": 0.5,  # the tabular agent's epsilon_max
    "exploration_final_eps": 0.1,  # the tabular agent's epsilon_min
}

#: torch's CPU code paths, fixed before torch loads: MKL's reproducible mode and ATen's kernels
#: without instruction-set-specific vectorisation. Left automatic, they depend on the processor
#: (AVX2 or AVX-512, Intel or AMD), and a learning run turns a last-bit difference into another
#: trajectory, so the same seed gave other numbers on another machine.
CPU_DISPATCH = {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "default"}

_INTEGERS = ("batch_size", "learning_starts", "train_freq", "gradient_steps", "target_update_interval", "buffer_size")


def pin_cpu_dispatch() -> None:
    """Set :data:`CPU_DISPATCH` for torch, or warn (one line) where torch was loaded before with
    other settings: its numbers may then differ in the last digits from another machine's."""
    if "torch" not in sys.modules:
        os.environ.update(CPU_DISPATCH)
    elif any(os.environ.get(key) != value for key, value in CPU_DISPATCH.items()):
        settings = " ".join(f"{k}={v}" for k, v in CPU_DISPATCH.items())
        warnings.warn(
            f"torch was imported before replicate.dqn_agent; set {settings} before it for machine-independent DQN numbers",
            stacklevel=2,
        )


def require_sb3():
    pin_cpu_dispatch()
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the installed extras
        raise ConfigError(
            "experiment", "dqn", "an install with the rl extra: pip install torch==2.13.0, then pip install -e '.[rl]'"
        ) from None


def dqn_settings(dqn: dict | None, n_steps: int) -> dict:
    """The DQN hyper-parameters: defaults updated by ``dqn``, checked."""
    settings = dict(DQN_DEFAULTS)
    for key, value in dict(dqn or {}).items():
        if key not in DQN_DEFAULTS:
            raise ConfigError(f"options.dqn.{key}", value, "a key of options.dqn: " + ", ".join(DQN_DEFAULTS))
        settings[key] = value
    if settings["buffer_size"] is None:
        settings["buffer_size"] = n_steps
    for key in _INTEGERS:
        settings[key] = check_int(f"options.dqn.{key}", settings[key], minimum=int(key != "learning_starts"))
    arch = settings["net_arch"]
    if not isinstance(arch, (list, tuple)) or not all(isinstance(h, int) and h > 0 for h in arch):
        raise ConfigError("options.dqn.net_arch", arch, "a list of positive layer widths")
    settings["net_arch"] = list(arch)
    for key in ("exploration_fraction", "exploration_initial_eps", "exploration_final_eps"):
        check_in_range(f"options.dqn.{key}", settings[key], 0, 1)
    check_positive("options.dqn.learning_rate", settings["learning_rate"])
    return settings


def dqn_seed(seed: int, run: int) -> int:
    """The DQN's seed for run ``run``: independent of the number of runs."""
    return int(np.random.SeedSequence(seed, spawn_key=(int(run), DQN_STREAM)).generate_state(1)[0])


@dataclasses.dataclass
class DQNRun:
    """One DQN deployment. Arrays over decisions t = 0 .. T-1 unless said."""

    run: int
    action: np.ndarray  #: (T,)
    soc: np.ndarray  #: state of charge before each decision and after the last, (T + 1,)
    state: np.ndarray  #: battery bin before each decision, (T,)
    harvest_wh: np.ndarray  #: (T,)
    reward: np.ndarray  #: (T,)
    policy: np.ndarray  #: greedy action bit per bin after each decision, uint32 (T, S)
    q: np.ndarray  #: final Q-network values per bin, (S, A)


@contextlib.contextmanager
def _isolated():
    """One torch thread (a 32-unit MLP gains nothing from more, and the float sums do not depend
    on the thread count); the caller's global random states (numpy, random, torch) restored
    after: SB3 seeds and draws from the global generators."""
    pin_cpu_dispatch()
    import torch as th

    saved = np.random.get_state(), random.getstate(), th.get_rng_state(), th.get_num_threads()
    th.set_num_threads(1)
    try:
        yield
    finally:
        th.set_num_threads(saved[3])
        np.random.set_state(saved[0])
        random.setstate(saved[1])
        th.set_rng_state(saved[2])


def train_dqn(
    node: Buoy, arm, seed: int, run: int, gamma: float, settings: dict, fix_environment: bool = False
) -> DQNRun:
    """Train a DQN online on one deployment of the buoy (run ``run``'s weather, or run 0's
    with ``fix_environment``), seeded by :func:`dqn_seed`: the same numbers whatever else runs."""
    with _isolated():
        import gymnasium as gym
        import torch as th
        from stable_baselines3 import DQN
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.logger import Logger

        from replicate.envs import NodeEnv

        env_run = 0 if fix_environment else int(run)

        class FixedRun(gym.Wrapper):
            """SB3 seeds its VecEnv with the DQN's seed; NodeEnv reads a reset seed as the run index."""

            def reset(self, *, seed=None, options=None):
                return self.env.reset(seed=env_run, options=options)

        S, A, T = node.n_states, node.n_actions, node.n_steps
        bits = (1 << np.arange(A, dtype=np.uint32)).astype(np.uint32)

        class Recorder(BaseCallback):
            def __init__(self):
                super().__init__()
                self.actions, self.soc, self.harvest, self.rewards, self.greedy = [], [], [], [], []

            def greedy_bits(self):
                with th.no_grad():
                    q = self.model.q_net(th.arange(S, dtype=th.long)).cpu().numpy()
                return bits[q.argmax(axis=1)], q

            def _on_step(self) -> bool:
                info = self.locals["infos"][0]
                self.actions.append(int(self.locals["actions"][0]))
                self.soc.append(info["battery"])
                self.harvest.append(info["harvest_wh"])
                self.rewards.append(float(self.locals["rewards"][0]))
                # called before this step's gradient update: the policy after decision t-1
                self.greedy.append(self.greedy_bits()[0])
                return True

        env = FixedRun(NodeEnv(node, arm.reward, arm.params, experiment_seed=seed))
        model = DQN(
            "MlpPolicy",
            env,
            gamma=gamma,
            policy_kwargs={"net_arch": settings["net_arch"]},
            seed=dqn_seed(seed, run),
            device="cpu",
            verbose=0,
            **{key: value for key, value in settings.items() if key != "net_arch"},  # the keys of DQN_DEFAULTS
        )
        # a logger that writes nowhere: SB3's default makes an empty SB3-<time> folder in the
        # temporary directory on every learn()
        model.set_logger(Logger(folder=None, output_formats=[]))
        recorder = Recorder()
        model.learn(total_timesteps=T, callback=recorder, progress_bar=False)
        if len(recorder.actions) != T:
            raise RuntimeError(f"DQN made {len(recorder.actions)} decisions, expected {T}")
        final_bits, q = recorder.greedy_bits()
        policy = np.stack(recorder.greedy[1:] + [final_bits]).astype(np.uint32)  # after each decision
        soc = np.concatenate([[node.initial_soc], recorder.soc])
        actions, harvest, rewards = (np.array(x) for x in (recorder.actions, recorder.harvest, recorder.rewards))
        return DQNRun(int(run), actions, soc, node.bin_of(soc[:-1]), harvest, rewards, policy, q)
