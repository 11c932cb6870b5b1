"""The batched simulation: many runs of tabular Q-learning on one node, as arrays.

The batch is ``arms x seeds``: an *arm* is one reward with its parameters, and every arm sees
the same environment and exploration draws for a given run index (common random numbers), so
rewards are compared on paired runs. Each run's draws come from its own streams (see
:mod:`replicate.seeding`), so a run's result does not depend on the batch it shares.

A node provides ``n_states``, ``n_actions``, ``n_steps``, ``battery``,
``sample_environment(seed, runs)``, ``observe(env, t, charge, rows)`` and
``step(env, t, action, charge, rows) -> (charge, quantities, log)``; see
:class:`replicate.models.body_node.BodyNode`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from replicate import progress, seeding
from replicate.agent import BatchedQAgent, ExplorationDraws, QLearning
from replicate.errors import ConfigError, RewardError, check_int
from replicate.models.quantities import sample_quantities  # noqa: F401  (public here: engine.sample_quantities)
from replicate.rewards import Reward, _check_value, get_reward


@dataclass(frozen=True)
class Arm:
    """One reward configuration of an experiment.

    Args:
        label: name in tables and figures (e.g. ``R1`` or ``R1 beta=0.7``).
        reward: the Reward.
        params: the parameters passed to it (``beta``, ``rho``, readings ...).
    """

    label: str
    reward: Reward
    params: dict = field(default_factory=dict)

    @classmethod
    def make(cls, spec, params=None, label=None) -> "Arm":
        reward = get_reward(spec)
        params = dict(params or {})
        if reward.validate is not None:
            reward.validate(params)
        return cls(label or reward.name, reward, params)


@dataclass
class Simulation:
    """Result of :func:`simulate`. Batch axis first, ``arm * n_seeds + seed_row``.

    Attributes:
        arms, n_seeds, seed: what was run.
        env: the sampled environment (one row per seed).
        rows: environment row of each batch element, shape (B,).
        state, action: shape (B, T) int.
        reward: clipped rewards, shape (B, T).
        epsilon: exploration probability used, shape (B, T).
        charge: charge before each step and after the last, shape (B, T + 1).
        log: the node's per-step logs, each of shape (B, T, ...).
        policy: the greedy actions per state after each step as a bit set (bit a set when
            action a maximises Q(s, .), so ties are kept), shape (B, T, S), if recorded;
            decode with :func:`greedy_sets`.
        q, visits: the agents' final tables, shape (B, S, A).
    """

    arms: list
    n_seeds: int
    seed: int
    env: object
    rows: np.ndarray
    state: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    epsilon: np.ndarray
    charge: np.ndarray
    log: dict
    policy: np.ndarray | None
    q: np.ndarray
    visits: np.ndarray

    def arm_slice(self, i: int) -> slice:
        return slice(i * self.n_seeds, (i + 1) * self.n_seeds)


def simulate(node, arms, agent: QLearning, seed: int, n_seeds: int | None = None, *, runs=None,
             fix_environment: bool = False, record_policy: bool = False) -> Simulation:
    """Run every arm on ``n_seeds`` runs of ``node`` with batched Q-learning.

    Args:
        node: a node model (body node or buoy).
        arms: list of :class:`Arm` (or reward specs, run with their default parameters).
        agent: the agent's hyper-parameters.
        seed: the experiment's seed, an integer >= 0.
        n_seeds: number of independent runs per arm: runs 0 .. n_seeds - 1.
        runs: alternatively, the run indices to simulate (run k gives the same numbers
            whichever runs share its batch).
        fix_environment: every run sees run 0's environment; only exploration varies.
        record_policy: keep the greedy policy after every step (for learning times).

    Raises:
        RewardError: a reward asks for unknown arguments or returns NaN or a wrong shape.
    """
    seed = check_int("seed", seed, minimum=0)
    if runs is None:
        runs = np.arange(check_int("n_seeds", n_seeds, minimum=1))
    runs = np.asarray(runs, dtype=np.int64)
    if runs.ndim != 1 or runs.size == 0 or (runs < 0).any():
        raise ConfigError("runs", runs.tolist(), "a non-empty list of run indices >= 0")
    n_seeds = runs.size
    arms = [a if isinstance(a, Arm) else Arm.make(a) for a in arms]
    env_runs, explore_runs = seeding.run_indices(runs, fix_environment)
    env = node.sample_environment(seed, env_runs)
    T, S, A = node.n_steps, node.n_states, node.n_actions
    draws = ExplorationDraws.draw(seed, explore_runs, T, A)
    n_arms = len(arms)
    B = n_arms * n_seeds
    rows = np.tile(np.arange(n_seeds), n_arms)
    learner = BatchedQAgent(agent, B, S, A)
    charge = node.battery.initial_charge(B)

    state_log = np.empty((B, T), dtype=np.int64)
    action_log = np.empty((B, T), dtype=np.int64)
    reward_log = np.empty((B, T))
    eps_log = np.empty((B, T))
    charge_log = np.empty((B, T + 1))
    charge_log[:, 0] = charge
    if record_policy and A > 32:
        raise ConfigError("record_policy", True, "at most 32 actions")
    policy_log = np.empty((B, T, S), dtype=np.uint32) if record_policy else None
    bits = (1 << np.arange(A, dtype=np.uint32)).astype(np.uint32)
    logs: dict = {}
    evaluators = None
    slices = [slice(i * n_seeds, (i + 1) * n_seeds) for i in range(n_arms)]

    state = node.observe(env, 0, charge, rows)
    for t in progress.iterate(range(T), desc=f"{n_arms} x {n_seeds} runs", total=T):
        action, eps = learner.act(state, draws.explore_u[rows, t], draws.random_action[rows, t], draws.tie_u[rows, t])
        charge, quantities, log = node.step(env, t, action, charge, rows)
        if evaluators is None:
            evaluators = [arm.reward.evaluator(quantities.keys(), arm.params) for arm in arms]
            logs = {k: np.empty((B, T) + np.shape(v)[1:], dtype=np.asarray(v).dtype) for k, v in log.items()}
        reward = np.empty(B)
        for arm, sl, evaluate in zip(arms, slices, evaluators):
            part = {k: (v[sl] if np.ndim(v) else v) for k, v in quantities.items()}
            value = evaluate(part)
            if t == 0 or not np.isfinite(value).all():
                _check_value(arm.label, value, (sl.stop - sl.start,), strict_range=False)
            reward[sl] = value
        next_state = node.observe(env, t + 1, charge, rows)
        learner.update(state, action, reward, next_state)
        state_log[:, t], action_log[:, t], reward_log[:, t], eps_log[:, t] = state, action, reward, eps
        charge_log[:, t + 1] = charge
        for k, v in log.items():
            logs[k][:, t] = v
        if record_policy:
            q = learner.q
            policy_log[:, t] = ((q == q.max(axis=2, keepdims=True)) * bits).sum(axis=2, dtype=np.uint32)
        state = next_state

    return Simulation(arms, n_seeds, seed, env, rows, state_log, action_log, reward_log, eps_log, charge_log, logs,
                      policy_log, learner.q, learner.visits)


def greedy_sets(policy_bits, n_actions: int) -> np.ndarray:
    """Decode recorded greedy sets: bool array of shape policy_bits.shape + (n_actions,)."""
    return (np.asarray(policy_bits)[..., None] >> np.arange(n_actions, dtype=np.uint32)) & 1 == 1


def counterfactual_rewards(node, sim: Simulation, arm_index: int) -> np.ndarray:
    """The reward every action would have earned at every step of an arm's runs.

    Each step is replayed from the charge the run actually had, so rewards that depend on the
    battery level see the levels the learner saw.

    Returns:
        Rewards of shape (n_seeds, T, A), clipped to [-1, 1].
    """
    sl = sim.arm_slice(arm_index)
    arm = sim.arms[arm_index]
    T, A = node.n_steps, node.n_actions
    rows = sim.rows[sl][:, None, None]
    t = np.arange(T)[None, :, None]
    action = np.arange(A)[None, None, :]
    charge = sim.charge[sl, :T][:, :, None]
    _, quantities, _ = node.step(sim.env, t, action, charge, rows)
    evaluate = arm.reward.evaluator(quantities.keys(), arm.params)
    shape = (sl.stop - sl.start, T, A)
    value = np.broadcast_to(evaluate(quantities), shape)
    if not np.isfinite(value).all():
        raise RewardError(f"reward {arm.label} returned non-finite values")
    return value


def estimate_memory_bytes(node, n_arms: int, n_seeds: int, record_policy: bool = False) -> int:
    """Bytes :func:`simulate` allocates for ``n_arms x n_seeds`` runs of ``node`` (an estimate).

    Counted, with B = n_arms * n_seeds runs, R = n_seeds environment rows, T steps, S states
    and A actions: the state, action, reward and epsilon logs (B, T) and the charge (B, T + 1),
    8 bytes each; the node's logs (the body node: 3 arrays (B, T, sub-steps); the buoy: 4
    arrays (B, T)); the greedy policy (B, T, S) as uint32 if recorded; the exploration draws
    3 x (R, T); the sampled environment (body: activity, Fm and harvest per sub-step; buoy:
    harvest (R, T + 1) and the daily sunshine); the Q and visit tables (B, S, A); and a few
    (B,) temporaries per step. What an experiment derives afterwards is not counted.
    """
    B, R = int(n_arms) * int(n_seeds), int(n_seeds)
    T, S, A = int(node.n_steps), int(node.n_states), int(node.n_actions)
    total = 4 * B * T * 8 + B * (T + 1) * 8
    sub = getattr(node, "substeps_per_decision", None)
    if sub is not None:  # body node: per-sub-step logs and environment
        total += 3 * B * T * int(sub) * 8
        total += R * (T + 1) * int(sub) * (1 + 8 + 8)
    else:  # buoy: four (B, T) logs, harvest per step and sunshine per day
        total += 4 * B * T * 8
        total += R * (T + 1) * 8 + R * int(getattr(node, "days", 1)) * 8
    if record_policy:
        total += B * T * S * 4
    total += 3 * R * T * 8
    total += 2 * B * S * A * 8
    total += 32 * B * 8
    return int(total)
