"""Tabular Q-learning as in the paper's Algorithm 1, batched over many independent runs.

Exploration follows the paper's heuristic (its Eq. "heuristic", after Khan & Zhang 2014)::

    epsilon = min(epsilon_max, epsilon_min + k * (S_max - S) / S_max)

with S_max the number of states and S the number already visited; with probability epsilon
the action is uniform, otherwise greedy in Q (ties broken uniformly). The learning rate is
the paper's Eq. "alpha" (after Bianchi et al. 2004)::

    alpha = zeta / visited(s, a)

with visited(s, a) counting the visits including the current one, and the update is
Q(s, a) <- Q(s, a) + alpha * (r + gamma * max_a' Q(s', a') - Q(s, a)).

The paper gives none of epsilon_min, epsilon_max, k and zeta, and gamma only for the buoy
(0.8); the defaults here and their reasons are in the report's parameter table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replicate import seeding
from replicate.errors import ConfigError, changed_key, check_in_range, check_positive
from replicate.params import param


@dataclass(frozen=True)
class QLearning:
    """Hyper-parameters of the agent; each field's meaning and source is in its metadata
    (:func:`replicate.params.parameters`, ``docs/config.md``)."""

    gamma: float = param(
        0.8,
        unit="1",
        doc="discount factor",
        source="paper (buoy): 0.8; not given for the body node, the same value taken",
    )
    zeta: float = param(
        1.0,
        unit="1",
        doc="numerator of the learning rate alpha = zeta / visited(s, a), in (0, 1]",
        source="assumption: 1, so that Q(s, a) is the running mean of its targets",
    )
    epsilon_min: float = param(
        0.1,
        unit="1",
        doc="lower limit of the exploration probability",
        source="assumption: the textbook value of Sutton & Barto's examples",
    )
    epsilon_max: float = param(
        0.5,
        unit="1",
        doc="upper limit of the exploration probability",
        source="assumption: even with no state known, a deployed node acts on its estimates half of the time",
    )
    k: float = param(
        0.4,
        unit="1",
        doc="weight of the unvisited fraction in the epsilon heuristic",
        source="assumption: epsilon_max - epsilon_min, so that epsilon falls linearly from "
        "epsilon_max (no state known) to epsilon_min (all known); S counts the current "
        "state, so the first decision has S = 1",
    )
    q_init: float = param(
        0.0, unit="", doc="initial Q-value of every pair", source='paper, Algorithm 1: "initialise Q(s, a) arbitrarily"'
    )

    def __post_init__(self):
        check_in_range("agent.gamma", self.gamma, 0.0, 1.0)
        check_positive("agent.zeta", self.zeta)
        check_in_range("agent.zeta", self.zeta, 0.0, 1.0)
        check_in_range("agent.epsilon_min", self.epsilon_min, 0.0, 1.0)
        check_in_range("agent.epsilon_max", self.epsilon_max, 0.0, 1.0)
        if self.epsilon_max < self.epsilon_min:  # blame the one the user set
            key = changed_key(self, "epsilon_min", "epsilon_max")
            other, bound = ("epsilon_max", "<=") if key == "epsilon_min" else ("epsilon_min", ">=")
            raise ConfigError(
                f"agent.{key}", getattr(self, key), f"a number {bound} agent.{other}={getattr(self, other)}"
            )
        check_positive("agent.k", self.k, strict=False)
        check_in_range("agent.q_init", self.q_init, -1e6, 1e6)


def epsilon(n_visited, n_states: int, epsilon_min: float, epsilon_max: float, k: float):
    """Exploration probability, the paper's Eq. "heuristic".

    Args:
        n_visited: S, the number of states visited so far, shape (B,).
        n_states: S_max, the size of the state space.
    """
    return np.minimum(epsilon_max, epsilon_min + k * (n_states - np.asarray(n_visited)) / n_states)


def learning_rate(visits, zeta: float):
    """alpha = zeta / visited(s, a), the paper's Eq. "alpha"; ``visits`` counts this visit."""
    return zeta / np.asarray(visits)


@dataclass(frozen=True)
class ExplorationDraws:
    """The exploration stream of each run, drawn up front: arrays of shape (R, n_steps)."""

    explore_u: np.ndarray  #: uniform in [0, 1): explore when <= epsilon
    random_action: np.ndarray  #: the uniform action taken when exploring
    tie_u: np.ndarray  #: uniform in [0, 1): which of several greedy actions to take

    @classmethod
    def draw(cls, seed: int, runs, n_steps: int, n_actions: int) -> ExplorationDraws:
        u = np.empty((len(runs), n_steps))
        a = np.empty((len(runs), n_steps), dtype=np.int64)
        tie = np.empty((len(runs), n_steps))
        for row, run in enumerate(runs):
            rng = seeding.stream(seed, int(run), seeding.EXPLORATION)
            u[row] = rng.random(n_steps)
            a[row] = rng.integers(n_actions, size=n_steps)
            tie[row] = rng.random(n_steps)
        return cls(u, a, tie)


class BatchedQAgent:
    """B independent tabular Q-learners held as arrays.

    Attributes:
        q: Q-values, shape (B, S, A).
        visits: visited(s, a) counts, shape (B, S, A).
        seen: whether each state has been visited, shape (B, S).
    """

    def __init__(self, params: QLearning, batch: int, n_states: int, n_actions: int):
        self.params = params
        self.n_states, self.n_actions = n_states, n_actions
        self.q = np.full((batch, n_states, n_actions), float(params.q_init))
        self.visits = np.zeros((batch, n_states, n_actions), dtype=np.int64)
        self.seen = np.zeros((batch, n_states), dtype=bool)
        self._rows = np.arange(batch)

    def act(self, state, explore_u, random_action, tie_u):
        """Choose actions for every run in ``state`` (shape (B,)); returns (action, epsilon)."""
        rows = self._rows
        self.seen[rows, state] = True
        p = self.params
        eps = epsilon(self.seen.sum(axis=1), self.n_states, p.epsilon_min, p.epsilon_max, p.k)
        greedy = greedy_action(self.q[rows, state], tie_u)
        return np.where(explore_u <= eps, random_action, greedy), eps

    def update(self, state, action, reward, next_state):
        """One Q-learning update per run (Algorithm 1)."""
        rows = self._rows
        self.visits[rows, state, action] += 1
        alpha = learning_rate(self.visits[rows, state, action], self.params.zeta)
        target = reward + self.params.gamma * self.q[rows, next_state].max(axis=1)
        q = self.q[rows, state, action]
        self.q[rows, state, action] = q + alpha * (target - q)


def greedy_action(q_rows, tie_u):
    """argmax over the last axis of ``q_rows`` (B, A), ties broken by ``tie_u`` (B,) uniformly."""
    best = q_rows == q_rows.max(axis=1, keepdims=True)
    count = best.sum(axis=1)
    pick = np.minimum((tie_u * count).astype(np.int64), count - 1)
    rank = best.cumsum(axis=1) - 1
    return np.argmax(best & (rank == pick[:, None]), axis=1)
