"""The best policy of the body node's MDP, computed from the model rather than learned.

On the body node the wearer's activity, hence the state, evolves whatever the node does, so
an action changes only its own step's reward (and, for rewards that read the battery level,
later rewards by a negligible amount: a decision moves the charge by at most 0.2 % of the
capacity). The best policy is then, per state s, argmax_a E[r(s, a)], the expected immediate
reward. The expectation is taken over the simulated steps: every step of every run is
replayed with every action from the charge the run had (see
:func:`replicate.engine.counterfactual_rewards`).
"""

from __future__ import annotations

import numpy as np

from replicate.engine import Simulation, counterfactual_rewards


def expected_immediate_reward(node, sim: Simulation, arm_index: int) -> np.ndarray:
    """E[r | s, a] for one arm, pooled over all its runs and steps, shape (S, A).

    States never visited get NaN.
    """
    rewards = counterfactual_rewards(node, sim, arm_index)
    states = sim.state[sim.arm_slice(arm_index)]
    S, A = node.n_states, node.n_actions
    sums = np.zeros((S, A))
    counts = np.bincount(states.ravel(), minlength=S)
    for s in range(S):
        sums[s] = rewards[states == s].sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return sums / counts[:, None]


def oracle_policy(expected: np.ndarray) -> np.ndarray:
    """argmax_a E[r | s, a] per state, shape (S,); -1 for a state never visited."""
    policy = np.nanargmax(np.where(np.isnan(expected), -np.inf, expected), axis=1)
    return np.where(np.isnan(expected).all(axis=1), -1, policy)
