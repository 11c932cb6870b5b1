"""Rewards R1-R7: hand-computed values, the registry, and users' own rewards (the checker: test_validation)."""

import math
import sys

import numpy as np
import pytest

from replicate import REWARDS, check_reward, get_reward, register_reward
from replicate.engine import sample_quantities
from replicate.errors import ConfigError, RewardError
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.rewards import r1, r2, r3, r4, r5, r6, r7


@pytest.fixture(scope="module")
def body_quantities():
    return sample_quantities(BodyNode(), n=64)


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    return {"body": BodyNode(), "buoy": Buoy(cache_dir=str(tmp_path_factory.mktemp("solar")))}


@pytest.mark.parametrize("name", sorted(REWARDS))
def test_every_registered_reward_passes_check_reward_on_its_nodes_probe(name, probes):
    reward = REWARDS[name]
    assert check_reward(name, probes[reward.node or "body"]).name == reward.name


DRAIN = 0.6278 / 3  # action 1 for 20 min, mAh


def test_r1_by_hand():
    # action 3 (Ps = 5 min) while relaxing: drains 0.2292/3 mAh, harvests 2.4 uW for 20 min
    delta_mah = 2.4e-3 / 3.7 / 3 - 0.2292 / 3
    after = 0.9 + delta_mah / 100
    value = r1(
        perf=0.2, battery_before=0.9, battery_after=after, capacity_mah=100.0, max_step_drain_mah=DRAIN, beta=0.3
    )
    assert value == pytest.approx(0.3 * 0.2 + 0.7 * delta_mah / DRAIN)
    literal = r1(0.2, 0.9, after, 100.0, DRAIN, beta=0.3, delta_b_reading="capacity_fraction")
    assert literal == pytest.approx(0.06 + 0.7 * delta_mah / 100)


def test_r2_by_hand():
    assert r2(perf=1.0, battery_after=0.8, beta=0.3) == pytest.approx(0.3 + 0.56)


def test_r3_by_hand():
    assert r3(0.5, 0.5 - DRAIN / 100, 100.0, DRAIN) == pytest.approx(-1.0)


def test_r4_by_hand():
    assert r4(perf=1 / 60, battery_after=0.9) == pytest.approx(0.015)


def test_r5_by_hand():
    # consumption reading: E = consumed / max step drain
    value = r5(
        fm_norm=0.8,
        consumed_mah=0.4873 / 3,
        harvested_mah=0.05,
        battery_before=0.5,
        battery_after=0.5,
        capacity_mah=100.0,
        max_step_drain_mah=DRAIN,
    )
    assert value == pytest.approx(math.cos((0.8 - 0.4873 / 0.6278) / 2))
    net = r5(0.8, 0.4873 / 3, 0.05, 0.5, 0.5, 100.0, DRAIN, r5_reading="net_consumption")
    assert net == pytest.approx(math.cos((0.8 - (0.4873 / 3 - 0.05) / DRAIN) / 2))
    literal = r5(0.8, 0.4873 / 3, 0.05, 0.5, 0.5 - DRAIN / 100, 100.0, DRAIN, r5_reading="battery_difference")
    assert literal == pytest.approx(math.cos((0.8 + 1.0) / 2))


@pytest.mark.parametrize(
    "b, rho",
    [(1.0, 1.0), (0.75, 1.0), (0.7499, 0.6), (0.5, 0.6), (0.4999, 0.3), (0.25, 0.3), (0.2499, 0.0), (0.0, 0.0)],
)
def test_r6_at_its_band_edges(b, rho):
    assert r6(perf=0.4, battery_after=b) == pytest.approx(0.4 * rho + b * (1 - rho))


def test_r7_by_hand():
    assert r7(perf=0.5, battery_after=0.6) == pytest.approx(0.5 * 0.6 + 0.6 * 0.4)
    np.testing.assert_allclose(r7(np.array([1.0, 0.0]), np.array([1.0, 0.5])), [1.0, 0.25])


def test_rewards_are_found_case_insensitively():
    assert get_reward("r3") is get_reward("R3")


@pytest.mark.parametrize("rho", [(1, 0.6, 0.6, 0), (0.5, 0.6, 0.3, 0), (1, 0.6, 0.3), (1.2, 0.6, 0.3, 0)])
def test_r6_rejects_unordered_rho(rho):
    with pytest.raises(ConfigError, match="reward_params.rho"):
        get_reward("R6").validate({"rho": rho})


@pytest.mark.parametrize("beta", [-0.1, 1.5, "x"])
def test_beta_outside_unit_interval_is_rejected(beta):
    with pytest.raises(ConfigError, match="reward_params.beta"):
        get_reward("R1").validate({"beta": beta})


def test_a_users_reward_from_their_own_file(tmp_path, body_quantities):
    path = tmp_path / "my_rewards.py"
    path.write_text("def r8(perf, battery_after):\n    return perf * battery_after\n")
    reward = get_reward(f"{path}:r8")
    assert reward.name == "r8"
    check_reward(reward, body_quantities)


def test_an_edited_reward_file_is_loaded_again_in_the_same_process(tmp_path):
    """A notebook's kernel keeps running: after an edit, the file's reward is the edited one."""
    path = tmp_path / "edited_rewards.py"
    path.write_text("def r8(perf):\n    return perf\n")
    first = get_reward(f"{path}:r8")
    assert get_reward(f"{path}:r8").fn is first.fn, "an unchanged file is not executed again"
    path.write_text("def r8(perf):\n    return -perf\n")
    edited = get_reward(f"{path}:r8")
    assert edited.fn(np.array([0.5])) == -0.5


def test_an_edited_file_that_registers_its_reward_replaces_its_own_registration(tmp_path):
    path = tmp_path / "registering_rewards.py"
    source = "from replicate import register_reward\n\n@register_reward('test_only_reloaded')\ndef r9(perf):\n    return {}\n"
    try:
        path.write_text(source.format("perf"))
        get_reward(f"{path}:r9")
        path.write_text(source.format("-perf"))
        get_reward(f"{path}:r9")
        assert get_reward("test_only_reloaded").fn(np.array([0.5])) == -0.5
    finally:
        REWARDS.pop("test_only_reloaded", None)


def test_an_edit_of_the_same_size_within_a_second_is_still_the_edited_reward(tmp_path, monkeypatch):
    """Python's bytecode cache trusts a file whose size and mtime (whole seconds) are unchanged;
    the reward file is compiled from the bytes read, so no cached bytecode stands in for them."""
    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    path = tmp_path / "quick_edit.py"
    path.write_text("def r8(perf):\n    return perf * 0.5\n")
    assert get_reward(f"{path}:r8").fn(np.array([1.0])) == 0.5
    path.write_text("def r8(perf):\n    return perf * 0.7\n")  # same size, same second
    assert get_reward(f"{path}:r8").fn(np.array([1.0])) == 0.7


def test_a_file_that_fails_after_an_edit_takes_its_registrations_with_it(tmp_path):
    path = tmp_path / "failing_rewards.py"
    body = "from replicate import register_reward\n\n@register_reward('test_only_failing')\ndef r9(perf):\n    return perf\n"
    try:
        path.write_text(body + "raise ValueError('broken')\n")
        with pytest.raises(ConfigError, match="importing it failed"):
            get_reward(f"{path}:r9")
        assert "test_only_failing" not in REWARDS, "a half-imported file's reward stays unregistered"
    finally:
        REWARDS.pop("test_only_failing", None)


def test_unknown_reward_names_what_is_allowed():
    with pytest.raises(ConfigError, match="R1, R2"):
        get_reward("R9")


def test_register_reward_refuses_to_overwrite_silently():
    @register_reward("test_only_reward")
    def mine(perf):
        return perf

    with pytest.raises(RewardError, match="already registered"):
        register_reward("test_only_reward")(lambda perf: perf)
    del REWARDS["test_only_reward"]


def own_beta(perf, battery_after, fm_norm, beta=0.9):
    return beta * perf * fm_norm + (1 - beta) * battery_after


def own_rho(perf, battery_after, rho=0.5):
    return rho * perf + (1 - rho) * battery_after


def test_a_run_with_the_papers_parameters_keeps_a_rewards_own_defaults():
    """Every run carries the paper's beta and rho; a student's reward keeps its own beta=0.9, and
    its rho=0.5 is not replaced by R6's list (which failed with a broadcast error)."""
    from replicate.agent import QLearning
    from replicate.engine import Arm, simulate
    from replicate.rewards import PAPER_PARAMS

    def q_table(spec, params):
        return simulate(BodyNode(days=1), [Arm.make(spec, params)], QLearning(), seed=0, n_seeds=2, engine="numpy").q

    np.testing.assert_array_equal(q_table(own_beta, dict(PAPER_PARAMS)), q_table(own_beta, {}))
    assert not np.array_equal(q_table(own_beta, {**PAPER_PARAMS, "own_beta": {"beta": 0.3}}), q_table(own_beta, {}))
    np.testing.assert_array_equal(q_table(own_rho, dict(PAPER_PARAMS)), q_table(own_rho, {"rho": 0.5}))


def test_the_configs_default_reward_params_are_the_paper_rewards_own_defaults():
    """schema.RewardParams writes the paper's values out; they must stay the keyword defaults of
    R1-R7 (rewards.PAPER_PARAMS), or the command line and a direct call would differ."""
    from replicate import rewards, schema

    own = {k: list(v) if isinstance(v, tuple) else v for k, v in rewards.PAPER_PARAMS.items()}
    assert schema.default_reward_params() == own
