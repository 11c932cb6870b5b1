"""Learning time, regret and value iteration, on cases computed by hand."""

import numpy as np
import pytest

from replicate.analysis.buoy import reduction_ci
from replicate.learning import learning_time_steps, normalised_regret, occupancy
from replicate.planning import value_iteration
from replicate.stats import mean_ci


def test_learning_time_is_the_first_step_after_which_regret_stays_low():
    regret = np.array([[0.5, 0.05, 0.3, 0.05, 0.0],    # last above at index 2: learnt after 4 decisions
                       [0.0, 0.0, 0.0, 0.0, 0.0],      # never above: after the first decision
                       [0.0, 0.0, 0.0, 0.0, 0.2]])     # above at the end: not learnt, censored at T
    steps, learned = learning_time_steps(regret, 0.1)
    np.testing.assert_array_equal(steps, [4, 1, 5])
    np.testing.assert_array_equal(learned, [True, True, False])


def test_normalised_regret_scores_greedy_sets_by_hand():
    q_star = np.array([[1.0, 0.0], [0.0, 2.0]])  # best: action 0 in state 0, action 1 in state 1
    occ = np.array([[0.5, 0.5]])
    bits = np.array([[[0b01, 0b10], [0b10, 0b10], [0b11, 0b01]]], dtype=np.uint32)  # (1 run, 3 steps, 2 states)
    # worst possible loss: 0.5 * 1 + 0.5 * 2 = 1.5
    np.testing.assert_allclose(normalised_regret(bits, occ, q_star)[0], [0.0, 0.5 / 1.5, (0.5 * 0.5 + 0.5 * 2) / 1.5])


def test_occupancy_counts_each_state():
    np.testing.assert_allclose(occupancy(np.array([[0, 0, 1, 2]]), 3), [[0.5, 0.25, 0.25]])


def test_value_iteration_solves_a_two_state_chain():
    # action 0 stays (reward 0 in s0, 1 in s1); action 1 moves to the other state (reward 0)
    p = np.zeros((2, 2, 2))
    p[0, 0, 0] = p[1, 0, 1] = 1.0
    p[0, 1, 1] = p[1, 1, 0] = 1.0
    r = np.array([[0.0, 0.0], [1.0, 0.0]])
    q = value_iteration(p, r, gamma=0.5)
    # V(s1) = 1 / (1 - 0.5) = 2; from s0, moving is worth 0 + 0.5 * 2 = 1
    np.testing.assert_allclose(q, [[0.5, 1.0], [2.0, 0.5]])


def test_reduction_interval_contains_its_point_estimate():
    rng = np.random.default_rng(0)
    l6 = rng.uniform(5, 15, 100)
    l7 = l6 * rng.uniform(0.1, 0.3, 100)
    point, low, high = reduction_ci(l6, l7, seed=0)
    assert low <= point <= high
    assert point == pytest.approx(1 - l7.mean() / l6.mean())
    assert 0.7 < point < 0.9


def test_mean_ci_contains_the_mean_and_handles_constant_data():
    est = mean_ci(np.random.default_rng(1).normal(2.0, 1.0, 200))
    assert est.low < est.mean < est.high and est.n == 200
    flat = mean_ci(np.full(10, 3.0))
    assert flat.low == flat.mean == flat.high == 3.0
