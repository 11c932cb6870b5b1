"""The optimal policy of the buoy's decision process, by value iteration on an estimated model.

The agent sees only its state (the battery bin, and with the buoy's ``day_night_state``
whether the sun is down), so its decision process is the MDP on those states. Its
transition probabilities p(s' | s, a) and expected rewards r(s, a) are estimated from the
simulator: from charges spread at fixed quantiles inside each bin, at every step of the window and under
many sampled weathers, every action is applied for one step (:func:`estimate_model`). The
state before and after is the node's own (``node.state_of(soc, dark_fraction)`` where the node
has it, the matching model of the agent's state), so a day/night state is planned on a
day/night model. Value iteration then gives Q*(s, a) and the optimal policy for the agent's
gamma (the paper's 0.8).

This is the reference against which learning time is measured (:mod:`replicate.learning`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replicate.engine import Arm


@dataclass(frozen=True)
class BinModel:
    """An estimated bin-level MDP and its solution.

    Attributes:
        p: transition probabilities p(s' | s, a), shape (S, A, S).
        r: expected reward r(s, a), shape (S, A).
        q: optimal action values Q*(s, a) for ``gamma``, shape (S, A).
        gamma: the discount factor.
    """

    p: np.ndarray
    r: np.ndarray
    q: np.ndarray
    gamma: float

    @property
    def v(self) -> np.ndarray:
        return self.q.max(axis=1)

    @property
    def policy(self) -> np.ndarray:
        return self.q.argmax(axis=1)


def estimate_model(node, arm: Arm, seed: int, n_weathers: int = 20, n_charges: int = 4, gamma: float = 0.8) -> BinModel:
    """Estimate p and r of ``node``'s bin-level MDP for one reward and solve it.

    Args:
        node: a node whose ``optimum`` is ``"value_iteration"``
            (:class:`~replicate.models.node.Node`): its ``n_battery_bins``, ``bin_of(soc)`` and
            ``state_of(soc, dark_fraction)``, and an environment with ``dark_fraction``.
        arm: the reward and its parameters.
        seed: seed of the weather draws (runs 10**6 .. 10**6 + n_weathers - 1 of it, apart from
            the runs of the experiments).
        n_weathers: sampled weathers (cloudiness series).
        n_charges: charges per bin, at fixed quantiles (stratified, so the estimate is smooth).
        gamma: discount factor.
    """
    return estimate_models(node, [arm], seed, n_weathers, n_charges, gamma)[0]


#: Grid points x actions x arms from which the compiled count (:func:`_estimate_compiled`) pays
#: for loading numba in a process that has not loaded it.
PLANNER_MIN_WORK = 30_000_000


def estimate_models(node, arms, seed: int, n_weathers: int = 20, n_charges: int = 4, gamma: float = 0.8) -> list:
    """:func:`estimate_model` of every arm: p(s' | s, a) does not depend on the reward, so the
    node is stepped on the whole grid once and p counted once; only r(s, a) is per arm.

    The buoy with the paper's rewards is counted in one compiled pass
    (:meth:`replicate.models.buoy.Buoy.model_compiled`) where that pays
    (:func:`replicate.compile_cost.pays`); its numbers are the numpy reference's, bit for bit
    (``tests/test_engine_paths.py``)."""
    from replicate import compile_cost

    env = node.sample_environment(seed, np.arange(10**6, 10**6 + n_weathers))
    soc = charge_grid(node, n_charges)
    grid = n_weathers * node.n_steps * soc.size * node.n_actions * len(arms)
    estimated = _estimate_compiled(node, arms, env, soc) if compile_cost.pays(grid, PLANNER_MIN_WORK) else None
    p, rewards = estimated or _estimate_numpy(node, arms, env, soc, n_weathers)
    return [BinModel(p, r, value_iteration(p, r, gamma), gamma) for r in rewards]


def charge_grid(node, n_charges: int = 4) -> np.ndarray:
    """The states of charge the model steps from: ``n_charges`` fixed quantiles inside each
    battery bin, shape (bins, C)."""
    n_bins = node.n_battery_bins
    return (np.arange(n_bins)[:, None] + ((np.arange(n_charges) + 0.5) / n_charges)[None, :]) / n_bins


def _estimate_numpy(node, arms, env, soc, n_weathers: int) -> tuple[np.ndarray, list]:
    """(p, [r of each arm]) from the node's numpy step on the whole grid at once, counting
    (s, a, s') where they occur (the state at a decision is ``node.state_of``, so a day/night
    state is counted by the decision's sun)."""
    S, A, T = node.n_states, node.n_actions, node.n_steps
    n_bins, n_charges = soc.shape
    charge = (soc * node.capacity)[None, None, :, :, None]  # (1, 1, bins, C, 1)
    rows = np.arange(n_weathers)[:, None, None, None, None]  # (W, 1, 1, 1, 1)
    t = np.arange(T)[None, :, None, None, None]  # (1, T, 1, 1, 1)
    action = np.arange(A)[None, None, None, None, :]  # (1, 1, 1, 1, A)
    after, quantities, _ = node.step(env, t, action, charge, rows)
    shape = (n_weathers, T, n_bins, n_charges, A)
    dark = np.asarray(env.dark_fraction)
    state = np.broadcast_to(node.state_of(soc[None, None, :, :, None], dark[t]), shape)
    next_state = np.broadcast_to(node.state_of(np.broadcast_to(after, shape) / node.capacity, dark[t + 1]), shape)
    counts = np.bincount(((state * A + action) * S + next_state).ravel(), minlength=S * A * S).reshape(S, A, S)
    pairs = (state * A + action).ravel()
    sums = []
    for arm in arms:  # the sums per (s, a), added in the grid's C order; the means are _met_pairs'
        reward = np.broadcast_to(arm.reward.evaluator(quantities.keys(), arm.params)(quantities), shape)
        sums.append(np.bincount(pairs, weights=reward.ravel(), minlength=S * A).reshape(S, A))
    return _met_pairs(counts, sums)


def _met_pairs(counts, sums) -> tuple[np.ndarray, list]:
    """(p, [r of each arm]) from the counts of (s, a, s') where they occur (integers, S x A x S)
    and each arm's reward sums per (s, a). A (state, action) never met in the window (with a
    day/night state, none where the sun rises and sets every day) keeps p = 0 and r = 0: it
    adds nothing to the values of the states met."""
    met = counts.astype(float)
    total = met.sum(axis=2, keepdims=True)
    p = np.divide(met, total, out=np.zeros_like(met), where=total > 0)
    per_pair = counts.sum(axis=2)
    return p, [np.divide(s, per_pair, out=np.zeros(per_pair.shape), where=per_pair > 0) for s in sums]


def _estimate_compiled(node, arms, env, soc) -> tuple[np.ndarray, list] | None:
    """:func:`_estimate_numpy`'s numbers counted in one compiled pass over the grid, for a node
    that has it (the buoy) and rewards numba compiles, where numba works (the caller asks
    :func:`replicate.compile_cost.pays`); None otherwise, or when a reward leaves [-1, 1] (the
    numpy path then says so in its words)."""
    from replicate import fused

    if node.model_compiled is None:
        return None
    compiled = [fused.compiled_reward(node, arm) for arm in arms]
    if any(c is None for c in compiled):
        return None
    S, A = node.n_states, node.n_actions
    counts = np.zeros((S, A, S), dtype=np.int64)
    sums = np.zeros((len(arms), S, A))
    checks = np.array([np.inf, -np.inf, 0.0])
    for i, (reward, slots) in enumerate(compiled):  # the counts once, with the first reward
        node.model_compiled(env, soc, reward, slots, counts if i == 0 else counts[:0], sums[i], checks)
    if fused.needs_reference(checks):
        return None
    return _met_pairs(counts, list(sums))


def solve(model: BinModel, gamma: float) -> BinModel:
    """The same estimated p and r solved for another discount factor (they do not depend on it)."""
    if gamma == model.gamma:
        return model
    return BinModel(model.p, model.r, value_iteration(model.p, model.r, gamma), gamma)


def value_iteration(p, r, gamma: float, tol: float = 1e-12, max_iter: int = 100_000) -> np.ndarray:
    """Q* of a finite MDP: iterate Q <- r + gamma * p @ max_a Q until the change is below tol."""
    q = np.zeros_like(r)
    for _ in range(max_iter):
        new = r + gamma * p @ q.max(axis=1)
        if np.abs(new - q).max() < tol:
            return new
        q = new
    return q
