"""A deep Q-learning baseline on the buoy: stable-baselines3 DQN beside tabular Q-learning.

The paper's conclusion names deep Q-learning as future work. This experiment trains a DQN
(:class:`stable_baselines3.DQN`, a small MLP on the one-hot battery bin, CPU) online for ONE
deployment per run, exactly as the tabular agent learns: ``node.n_steps`` environment steps,
never a second pass over the same weather. Run ``k`` of both methods sees the same weather
(the environment stream of run ``k``; :class:`replicate.envs.BuoyEnv` reproduces row ``k`` of
the batched engine), so the two are compared on paired runs.

Both learning times follow one definition (:mod:`replicate.learning`): the DQN's greedy
action per bin (argmax of its Q-network on each of the 8 one-hot observations) is recorded
after every decision in the engine's bit-set format, and its normalised regret is measured
against value iteration on the estimated bin-level MDP (:func:`replicate.planning.estimate_model`).

Needs the optional extra ``rl`` (``torch`` and ``stable-baselines3``; install ``torch==2.13.0`` first).

Exploration of the DQN (SB3's own schedule, documented in ``conf/exp/dqn.yaml``): uniform
actions for the first ``learning_starts`` steps (one day), then epsilon-greedy with epsilon
falling linearly from ``exploration_initial_eps`` (0.5) to ``exploration_final_eps`` (0.1) over
the first ``exploration_fraction`` of the deployment, then constant: the same range as the
tabular agent's heuristic (``epsilon_max`` = 0.5, ``epsilon_min`` = 0.1).
"""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pandas as pd

from replicate.errors import ConfigError, check_int
from replicate.experiments import ExperimentResult
from replicate.experiments.body import make_arms
from replicate.experiments.buoy import TOLERANCE, band_table, run_buoy
from replicate.learning import learning_time_steps, normalised_regret, occupancy
from replicate.models.buoy import Buoy
from replicate.planning import estimate_model
from replicate.stats import mean_ci

#: Seed stream of the DQN of run k: SeedSequence(seed, spawn_key=(k, DQN_STREAM)); streams 0 and
#: 1 are the environment and the tabular agent's exploration (:mod:`replicate.seeding`).
DQN_STREAM = 2

#: DQN hyper-parameters (keys of ``options.dqn``); gamma is the agent's (0.8).
DQN_DEFAULTS = {
    "learning_rate": 1e-3,          # Adam step size (SB3's 1e-4 is too slow for one deployment)
    "net_arch": [32, 32],           # hidden layers of the MLP on the one-hot bin
    "batch_size": 32,               # transitions per gradient step
    "buffer_size": None,            # replay capacity; None: the whole deployment
    "learning_starts": 48,          # uniform random actions, no training, for one day (48 steps)
    "train_freq": 1,                # a gradient step after every decision
    "gradient_steps": 1,            # gradient steps per training call
    "target_update_interval": 48,   # steps between hard target-network updates (one day)
    "exploration_fraction": 0.15,   # part of the deployment over which epsilon falls (about 3 days of 21)
    "exploration_initial_eps": 0.5,  # the tabular agent's epsilon_max
    "exploration_final_eps": 0.1,   # the tabular agent's epsilon_min
}

METHODS = ("dqn", "tabular")


def _require_sb3():
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the installed extras
        raise ConfigError("experiment", "dqn", "an install with the rl extra: pip install torch==2.13.0, then pip install -e '.[rl]'") from None


def dqn_settings(dqn: dict | None, n_steps: int) -> dict:
    """The DQN hyper-parameters: defaults updated by ``dqn``, checked."""
    settings = dict(DQN_DEFAULTS)
    for key, value in dict(dqn or {}).items():
        if key not in DQN_DEFAULTS:
            raise ConfigError(f"options.dqn.{key}", value, "a key of options.dqn: " + ", ".join(DQN_DEFAULTS))
        settings[key] = value
    for key in ("batch_size", "learning_starts", "train_freq", "gradient_steps", "target_update_interval"):
        settings[key] = check_int(f"options.dqn.{key}", settings[key], minimum=1 if key != "learning_starts" else 0)
    if settings["buffer_size"] is None:
        settings["buffer_size"] = n_steps
    settings["buffer_size"] = check_int("options.dqn.buffer_size", settings["buffer_size"], minimum=1)
    arch = settings["net_arch"]
    if not isinstance(arch, (list, tuple)) or not all(isinstance(h, int) and h > 0 for h in arch):
        raise ConfigError("options.dqn.net_arch", arch, "a list of positive layer widths")
    settings["net_arch"] = list(arch)
    for key in ("exploration_fraction", "exploration_initial_eps", "exploration_final_eps"):
        if not 0.0 <= float(settings[key]) <= 1.0:
            raise ConfigError(f"options.dqn.{key}", settings[key], "a number in [0, 1]")
    if not float(settings["learning_rate"]) > 0:
        raise ConfigError("options.dqn.learning_rate", settings["learning_rate"], "a number > 0")
    return settings


def dqn_seed(seed: int, run: int) -> int:
    """The DQN's seed for run ``run``: independent of the number of runs."""
    return int(np.random.SeedSequence(seed, spawn_key=(int(run), DQN_STREAM)).generate_state(1)[0])


def node_kwargs(node: Buoy) -> dict:
    """The node's constructor arguments (every init field; ``battery`` is derived)."""
    return {f.name: getattr(node, f.name) for f in dataclasses.fields(node) if f.init}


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


def _train_dqn(node: Buoy, arm, seed: int, run: int, gamma: float, settings: dict,
               fix_environment: bool = False) -> DQNRun:
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    from replicate.envs import BuoyEnv

    env_run = 0 if fix_environment else int(run)

    class FixedRun(gym.Wrapper):
        """SB3 seeds its VecEnv with the DQN's seed; BuoyEnv reads a reset seed as the run index."""

        def reset(self, *, seed=None, options=None):
            return self.env.reset(seed=env_run, options=options)

    env = FixedRun(BuoyEnv(reward=arm.reward, reward_params=arm.params, experiment_seed=seed, **node_kwargs(node)))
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

    s = settings
    model = DQN("MlpPolicy", env, learning_rate=s["learning_rate"], buffer_size=s["buffer_size"],
                learning_starts=s["learning_starts"], batch_size=s["batch_size"], gamma=gamma,
                train_freq=s["train_freq"], gradient_steps=s["gradient_steps"],
                target_update_interval=s["target_update_interval"], exploration_fraction=s["exploration_fraction"],
                exploration_initial_eps=s["exploration_initial_eps"], exploration_final_eps=s["exploration_final_eps"],
                policy_kwargs={"net_arch": s["net_arch"]}, seed=dqn_seed(seed, run), device="cpu", verbose=0)
    recorder = Recorder()
    model.learn(total_timesteps=T, callback=recorder, progress_bar=False)
    if len(recorder.actions) != T:
        raise RuntimeError(f"DQN made {len(recorder.actions)} decisions, expected {T}")
    final_bits, q = recorder.greedy_bits()
    policy = np.stack(recorder.greedy[1:] + [final_bits]).astype(np.uint32)  # after each decision
    soc = np.concatenate([[node.initial_soc], recorder.soc])
    return DQNRun(int(run), np.array(recorder.actions), soc, node.bin_of(soc[:-1]), np.array(recorder.harvest),
                  np.array(recorder.rewards), policy, q)


class _Isolated:
    """One torch thread (a 32-unit MLP gains nothing from more, and the float sums do not
    depend on the thread count), and the caller's global random states (numpy, random, torch) kept:
    SB3 seeds and draws from the global generators."""

    def __enter__(self):
        import torch as th

        self.saved = np.random.get_state(), random.getstate(), th.get_rng_state(), th.get_num_threads()
        th.set_num_threads(1)

    def __exit__(self, *exc):
        import torch as th

        np_state, py_state, th_state, threads = self.saved
        th.set_num_threads(threads)
        np.random.set_state(np_state)
        random.setstate(py_state)
        th.set_rng_state(th_state)


def train_dqn(node: Buoy, arm, seed: int, run: int, gamma: float, settings: dict,
              fix_environment: bool = False) -> DQNRun:
    """Train a DQN online on one deployment of the buoy (run ``run``'s weather, or run 0's
    with ``fix_environment``), seeded by :func:`dqn_seed`: the same numbers whatever else runs."""
    with _Isolated():
        return _train_dqn(node, arm, seed, run, gamma, settings, fix_environment)


def train_dqns(node: Buoy, arm, seed: int, n_seeds: int, gamma: float, settings: dict,
               fix_environment: bool = False) -> list[DQNRun]:
    """Runs 0 .. n_seeds-1 (see :func:`train_dqn`)."""
    return [train_dqn(node, arm, seed, k, gamma, settings, fix_environment) for k in range(n_seeds)]


def method_band(node: Buoy, method: str, soc: np.ndarray, fs: np.ndarray) -> pd.DataFrame:
    """:func:`replicate.experiments.buoy.band_table`, labelled with the method and the step."""
    band = band_table(node, soc, fs)
    band.insert(0, "method", method)
    band.insert(1, "step", np.arange(len(band)))
    return band


def per_seed_rows(node: Buoy, method: str, soc, fs, learning_days, learned, regret) -> pd.DataFrame:
    return pd.DataFrame({
        "method": method, "run": np.arange(len(soc)), "learning_time_days": learning_days,
        "learned": learned, "min_soc": soc.min(axis=1), "final_soc": soc[:, -1],
        "mean_fs": fs.mean(axis=1), "final_regret": regret[:, -1],
    })


def summarise(per_seed: pd.DataFrame, seed: int) -> pd.DataFrame:
    rows = []
    for method in METHODS:
        g = per_seed[per_seed["method"] == method]
        est = mean_ci(g["learning_time_days"], seed=seed)
        rows.append({"method": method, "learning_time_days": est.mean, "ci_low": est.low, "ci_high": est.high,
                     "median_days": float(g["learning_time_days"].median()),
                     "learned_fraction": float(g["learned"].mean()), "min_soc_mean": float(g["min_soc"].mean()),
                     "mean_fs": float(g["mean_fs"].mean()), "n_seeds": est.n})
    d = (per_seed[per_seed["method"] == "dqn"]["learning_time_days"].to_numpy()
         - per_seed[per_seed["method"] == "tabular"]["learning_time_days"].to_numpy())
    est = mean_ci(d, seed=seed)
    rows.append({"method": "dqn - tabular", "learning_time_days": est.mean, "ci_low": est.low, "ci_high": est.high,
                 "median_days": float(np.median(d)), "learned_fraction": np.nan, "min_soc_mean": np.nan,
                 "mean_fs": np.nan, "n_seeds": est.n})
    return pd.DataFrame(rows)


def run_dqn(node: Buoy, agent, rewards, reward_params: dict, seed: int, n_seeds: int, fix_environment: bool = False,
            total_days: int | None = None, dqn: dict | None = None, tolerance: float = TOLERANCE) -> ExperimentResult:
    """DQN (stable-baselines3) vs tabular Q-learning on the buoy, one deployment each, paired runs.

    Args:
        node: the buoy.
        agent: the tabular agent's hyper-parameters; its gamma is the DQN's too.
        rewards: exactly one buoy reward (conf: [R7]).
        total_days: deployment length in days (None: ``node.days``).
        dqn: DQN hyper-parameters overriding :data:`DQN_DEFAULTS`.
        tolerance: regret tolerance of the learning-time definition.
    """
    if not isinstance(node, Buoy):
        raise ConfigError("node.kind", type(node).__name__, "buoy (the DQN baseline runs on the buoy)")
    arms = make_arms(rewards, reward_params)
    if len(arms) != 1:
        raise ConfigError("rewards", list(rewards), "exactly one buoy reward for the DQN baseline")
    if total_days is not None:
        node = dataclasses.replace(node, days=check_int("options.total_days", total_days, minimum=1))
    seed = check_int("seed", seed, minimum=0)
    n_seeds = check_int("n_seeds", n_seeds, minimum=1)
    _require_sb3()
    arm = arms[0]
    settings = dqn_settings(dqn, node.n_steps)

    tab = run_buoy(node, agent, [arm], seed, n_seeds, fix_environment, tolerance)[0]
    runs = train_dqns(node, arm, seed, n_seeds, agent.gamma, settings, fix_environment)
    model = estimate_model(node, arm, seed, gamma=agent.gamma)
    policy = np.stack([r.policy for r in runs])  # (B, T, S)
    states = np.stack([r.state for r in runs])
    regret = normalised_regret(policy, occupancy(states, node.n_states), model.q)
    steps, learned = learning_time_steps(regret, tolerance)
    soc_d = np.stack([r.soc for r in runs])
    fs_d = node.fs(np.stack([r.action for r in runs]))

    per_seed = pd.concat([
        per_seed_rows(node, "dqn", soc_d, fs_d, steps * node.step_h / 24, learned, regret),
        per_seed_rows(node, "tabular", tab.soc, tab.fs, tab.learning_days, tab.learned, tab.regret),
    ], ignore_index=True)
    summary = summarise(per_seed, seed)
    band = pd.concat([method_band(node, "dqn", soc_d, fs_d), method_band(node, "tabular", tab.soc, tab.fs)],
                     ignore_index=True)
    fig = plot_dqn_comparison(band, summary, title=f"DQN vs tabular Q-learning, {arm.label}, {node.capacity_ah:g} Ah, "
                              f"{node.days} days from {node.start_date} ({n_seeds} seeds)").figure
    by = summary.set_index("method")
    return ExperimentResult(
        tables={"per_seed": per_seed, "summary": summary, "band": band},
        figures={"dqn": fig},
        summary={**{f"{m}_learning_time_days": [by.loc[m, "learning_time_days"], by.loc[m, "ci_low"], by.loc[m, "ci_high"]]
                    for m in (*METHODS, "dqn - tabular")},
                 **{f"{m}_learned_fraction": by.loc[m, "learned_fraction"] for m in METHODS},
                 **{f"{m}_min_soc_mean": by.loc[m, "min_soc_mean"] for m in METHODS},
                 "dqn_settings": dict(settings),
                 "optimal_fs_per_bin": node.fs(model.policy).round(4).tolist()},
    )


COLOURS = {"dqn": "#8c564b", "tabular": "#2a6f97"}


def plot_dqn_comparison(band: pd.DataFrame, summary: pd.DataFrame, title: str = "", axes=None):
    """Battery level (top) and 24-h mean Fs (bottom) over days, 25-75 % and 5-95 % bands and
    median per method, with the mean learning times (95 % CI) marked and written in a box.

    Returns:
        The Axes of the top panel (its ``.figure`` holds both).
    """
    import matplotlib.pyplot as plt

    from replicate.plots import style_battery_frequency_axes

    if axes is None:
        _, axes = plt.subplots(2, 1, figsize=(10, 5.6), sharex=True, constrained_layout=True)
    top, bottom = axes
    by = summary.set_index("method")
    for method in METHODS:
        b = band[band["method"] == method]
        if b.empty:
            continue
        day, colour = b["day"].to_numpy(), COLOURS[method]
        for name, ax in (("soc", top), ("fs_24h", bottom)):
            ax.fill_between(day, b[f"{name}_q05"], b[f"{name}_q95"], color=colour, alpha=0.12, lw=0)
            ax.fill_between(day, b[f"{name}_q25"], b[f"{name}_q75"], color=colour, alpha=0.28, lw=0)
            ax.plot(day, b[f"{name}_q50"], color=colour, lw=1.6, label=f"{method} (median, 25-75 %, 5-95 %)")
        if method in by.index:
            for ax in axes:
                ax.axvline(by.loc[method, "learning_time_days"], color=colour, lw=1, ls="--")
    lines = [f"{m}: learnt in {by.loc[m, 'learning_time_days']:.1f} d [{by.loc[m, 'ci_low']:.1f}, {by.loc[m, 'ci_high']:.1f}],"
             f" {by.loc[m, 'learned_fraction']:.0%} learned" for m in METHODS if m in by.index]
    if "dqn - tabular" in by.index:
        r = by.loc["dqn - tabular"]
        lines.append(f"DQN - tabular: {r.learning_time_days:+.1f} d [{r.ci_low:+.1f}, {r.ci_high:+.1f}]")
    bottom.text(0.99, 0.03, "\n".join(lines), transform=bottom.transAxes, ha="right", va="bottom", fontsize=7.5,
             bbox={"facecolor": "white", "alpha": 0.85, "lw": 0.5})
    style_battery_frequency_axes(top, bottom, "measurement frequency Fs\n(24-h mean)",
                                 "day of deployment (dashed: mean learning time)", title)
    top.legend(fontsize=7, loc="lower left")
    return top
