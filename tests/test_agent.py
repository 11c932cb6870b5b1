"""The Q-learning agent: the paper's equations, one update by hand, determinism."""

import numpy as np
import pytest

from replicate.agent import BatchedQAgent, QLearning, epsilon, greedy_action, learning_rate
from replicate.engine import simulate
from replicate.errors import ConfigError
from replicate.models.body_node import BodyNode


def test_exploration_heuristic_matches_its_equation():
    # epsilon = min(eps_max, eps_min + k (S_max - S) / S_max)
    np.testing.assert_allclose(epsilon(np.array([0, 1, 2, 3]), 3, 0.1, 0.5, 1.0), [0.5, 0.5, 0.1 + 1 / 3, 0.1])
    np.testing.assert_allclose(epsilon(np.array([1, 3]), 3, 0.05, 1.0, 0.6), [0.05 + 0.4, 0.05])


def test_learning_rate_is_zeta_over_visits():
    np.testing.assert_allclose(learning_rate(np.array([1, 2, 4]), 0.8), [0.8, 0.4, 0.2])


def test_one_update_computed_by_hand():
    agent = BatchedQAgent(QLearning(gamma=0.8, zeta=0.5), batch=1, n_states=2, n_actions=2)
    agent.q[0] = [[0.2, -0.1], [0.4, 0.6]]
    agent.visits[0, 0, 1] = 1  # second visit: alpha = 0.5 / 2
    agent.update(np.array([0]), np.array([1]), np.array([0.3]), np.array([1]))
    expected = -0.1 + 0.25 * (0.3 + 0.8 * 0.6 - (-0.1))
    assert agent.q[0, 0, 1] == pytest.approx(expected)
    assert agent.visits[0, 0, 1] == 2
    np.testing.assert_array_equal(agent.q[0, 1], [0.4, 0.6])


def test_greedy_ties_are_broken_uniformly():
    q = np.zeros((4000, 3))
    q[:, 2] = -1
    picks = greedy_action(q, np.random.default_rng(0).random(4000))
    assert set(np.unique(picks)) == {0, 1}
    assert abs(picks.mean() - 0.5) < 0.05


def test_explores_with_probability_epsilon():
    agent = BatchedQAgent(QLearning(epsilon_min=0.2, epsilon_max=0.2), batch=3, n_states=1, n_actions=5)
    agent.q[:, 0, 4] = 1.0
    action, eps = agent.act(np.zeros(3, int), np.array([0.1, 0.2, 0.9]), np.array([0, 1, 2]), np.zeros(3))
    np.testing.assert_array_equal(action, [0, 1, 4])
    np.testing.assert_allclose(eps, 0.2)


def test_same_seed_gives_identical_results():
    node = BodyNode()
    a = simulate(node, ["R1", "R5"], QLearning(), seed=7, n_seeds=10)
    b = simulate(node, ["R1", "R5"], QLearning(), seed=7, n_seeds=10)
    np.testing.assert_array_equal(a.action, b.action)
    np.testing.assert_array_equal(a.q, b.q)
    c = simulate(node, ["R1", "R5"], QLearning(), seed=8, n_seeds=10)
    assert not np.array_equal(a.action, c.action)


@pytest.mark.parametrize("k", [0, 17, 49])
def test_batch_of_one_equals_row_k_of_a_batch_of_fifty(k):
    node = BodyNode()
    rewards = ["R1", "R2", "R3", "R4", "R5"]
    big = simulate(node, rewards, QLearning(), seed=11, n_seeds=50)
    one = simulate(node, rewards, QLearning(), seed=11, runs=[k])
    for arm in range(len(rewards)):
        row = arm * 50 + k
        np.testing.assert_array_equal(one.action[arm], big.action[row])
        np.testing.assert_array_equal(one.charge[arm], big.charge[row])
        np.testing.assert_array_equal(one.q[arm], big.q[row])


def test_fixed_environment_varies_only_exploration():
    node = BodyNode()
    sim = simulate(node, ["R3"], QLearning(), seed=2, n_seeds=5, fix_environment=True)
    assert (sim.env.activity == sim.env.activity[0]).all()
    assert not (sim.action == sim.action[0]).all()


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"gamma": 1.5}, "agent.gamma"),
        ({"zeta": 0.0}, "agent.zeta"),
        ({"epsilon_min": 0.5, "epsilon_max": 0.2}, "agent.epsilon_max"),
    ],
)
def test_bad_agent_parameters_name_their_key(kwargs, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        QLearning(**kwargs)
