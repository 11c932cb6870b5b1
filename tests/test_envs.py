"""The Gymnasium environments: the API checker, exactly the batched engine's trajectories, and the
command line's checks of a reward and its parameters."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import replicate.envs  # noqa: F401  (registers the ids)
from replicate.agent import BatchedQAgent, ExplorationDraws, QLearning
from replicate.engine import simulate
from replicate.errors import ConfigError, RewardError


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("solar"))


def make(env_id, cache, **kwargs):
    kwargs = {"cache_dir": cache, **kwargs} if "Buoy" in env_id else kwargs
    return gym.make(env_id, **kwargs).unwrapped


@pytest.mark.parametrize("env_id", ["replicate/BodyNode-v0", "replicate/Buoy-v0"])
def test_environments_pass_the_gymnasium_checker(env_id, cache):
    check_env(make(env_id, cache), skip_render_check=True)


@pytest.mark.parametrize("env_id, reward, k", [("replicate/BodyNode-v0", "R5", 3), ("replicate/Buoy-v0", "R7", 5)])
def test_an_episode_reproduces_row_k_of_the_batched_engine(env_id, reward, k, cache):
    env = make(env_id, cache, reward=reward)
    node, params = env.node, QLearning()
    batch = simulate(node, [env.arm], params, seed=0, n_seeds=k + 2, record=("action", "charge", "reward"))
    agent = BatchedQAgent(params, 1, node.n_states, node.n_actions)
    draws = ExplorationDraws.draw(0, [k], node.n_steps, node.n_actions)
    state, _ = env.reset(seed=k)
    actions, charges, rewards = [], [], []
    truncated = False
    t = 0
    while not truncated:
        action, _ = agent.act(np.array([state]), draws.explore_u[:, t], draws.random_action[:, t], draws.tie_u[:, t])
        next_state, reward_t, _, truncated, info = env.step(int(action[0]))
        agent.update(np.array([state]), action, np.array([reward_t]), np.array([next_state]))
        actions.append(int(action[0]))
        charges.append(env._charge[0])
        rewards.append(reward_t)
        state, t = next_state, t + 1
    np.testing.assert_array_equal(actions, batch.action[k])
    np.testing.assert_array_equal(charges, batch.charge[k, 1:])
    np.testing.assert_array_equal(rewards, batch.reward[k])
    np.testing.assert_array_equal(agent.q[0], batch.q[k])


def nan_when_empty(battery_after):
    return battery_after / battery_after


@pytest.mark.parametrize(
    "env_id, kwargs, error, says",
    [
        (
            "replicate/BodyNode-v0",
            {"reward": nan_when_empty},
            RewardError,
            "returned NaN at battery_after=0.0",
        ),
        ("replicate/BodyNode-v0", {"reward_params": {"bta": 0.9}}, ConfigError, "reward_params.bta: no reward"),
        (
            "replicate/BodyNode-v0",
            {"reward": "R6"},
            ConfigError,
            "rewards for the body node: the paper's R1-R5 or your own",
        ),
        ("replicate/Buoy-v0", {"reward": lambda perf: 2 * perf}, RewardError, "must lie in [-1, 1]"),
    ],
)
def test_the_envs_check_rewards_and_parameters_as_the_command_line_does(env_id, kwargs, error, says, cache):
    with pytest.raises(error) as err, np.errstate(all="ignore"):
        make(env_id, cache, **kwargs)
    assert says in str(err.value) and "\n" not in str(err.value)
