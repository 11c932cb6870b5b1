"""Learning time: when the greedy policy has become, and stays, near-optimal.

Definition (written in the report). For run k let pi_t be the greedy policy after decision t
(where several actions tie for the largest Q-value, as in a state not yet visited, pi_t picks
among them uniformly, as the agent does),
Q*, V* the optimal values of the bin-level MDP (:mod:`replicate.planning`) and w_s the
fraction of the run's decisions spent in state s. The policy's *normalised regret* is

    d_t = sum_s w_s (V*(s) - Q*(s, pi_t(s))) / sum_s w_s (V*(s) - min_a Q*(s, a))

(0 for an optimal policy, 1 for the worst one, on the states the run actually visits; a
near-tie between actions costs almost nothing). The learning time is the first time after
which d stays at or below ``tolerance`` until the end of the deployment; a run whose final
d exceeds the tolerance has not learned within the window (its time is censored at the
window's length).
"""

from __future__ import annotations

import numpy as np


def normalised_regret(policy_bits, occupancy, q_star) -> np.ndarray:
    """d_t for every run and decision.

    Args:
        policy_bits: greedy action sets per state after each decision, shape (B, T, S), as
            recorded by :func:`replicate.engine.simulate` with ``record_policy``.
        occupancy: w_s per run, shape (B, S), rows summing to 1.
        q_star: optimal action values, shape (S, A).

    Returns:
        Regret in [0, 1], shape (B, T).
    """
    if q_star.shape[1] > 12:
        raise ValueError("normalised_regret tabulates every set of greedy actions: at most 12 actions")
    v = q_star.max(axis=1)
    worst = (occupancy * (v - q_star.min(axis=1))).sum(axis=1)  # (B,)
    gap = v[:, None] - q_star  # (S, A)
    bits = (1 << np.arange(q_star.shape[1], dtype=np.uint32)).astype(np.uint32)
    # expected loss of a uniform choice within each greedy set, per (S, set): a lookup table
    # over all 2^A sets keeps memory at the size of the history
    sets = (np.arange(2 ** q_star.shape[1], dtype=np.uint32)[:, None] & bits) > 0  # (2^A, A)
    with np.errstate(invalid="ignore", divide="ignore"):
        table = (sets[None, :, :] * gap[:, None, :]).sum(axis=2) / sets.sum(axis=1)[None, :]  # (S, 2^A)
    s_index = np.arange(q_star.shape[0])
    loss = table[s_index[None, None, :], policy_bits]  # (B, T, S)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = (loss * occupancy[:, None, :]).sum(axis=2) / worst[:, None]
    return np.where(worst[:, None] > 0, d, 0.0)


def learning_time_steps(regret, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """First step after which regret stays <= tolerance, per run.

    Args:
        regret: shape (B, T).
        tolerance: in [0, 1].

    Returns:
        (steps, learned): steps in [1, T] (the number of decisions until it holds; T when it
        never holds, censored), and whether it holds at the end, shapes (B,).
    """
    above = regret > tolerance
    T = regret.shape[1]
    # index of the last decision above tolerance; learned from the one after it
    last_above = np.where(above.any(axis=1), T - 1 - np.argmax(above[:, ::-1], axis=1), -1)
    learned = ~above[:, -1]
    steps = np.where(learned, last_above + 2, T)
    return steps, learned


def occupancy(states, n_states: int) -> np.ndarray:
    """Fraction of each run's decisions spent in each state, shape (B, S)."""
    counts = np.stack([np.bincount(row, minlength=n_states) for row in states])
    return counts / counts.sum(axis=1, keepdims=True)
