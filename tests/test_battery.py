"""Physics of the battery and the body node: bounds, exact energy balance, known drains."""

import numpy as np
import pytest

from replicate.agent import QLearning
from replicate.engine import simulate
from replicate.errors import ConfigError
from replicate.models.battery import Battery
from replicate.models.body_node import BodyNode


def test_battery_stays_within_zero_and_capacity():
    rng = np.random.default_rng(1)
    charge = rng.uniform(0, 10, 1000)
    for _ in range(50):
        out = Battery(10.0).step(charge, rng.uniform(0, 4, 1000), rng.uniform(0, 4, 1000))
        assert (out.charge >= 0).all() and (out.charge <= 10.0).all()
        charge = out.charge


def test_battery_records_wasted_harvest_and_unmet_demand():
    out = Battery(10.0).step(np.array([9.0, 1.0]), np.array([3.0, 0.0]), np.array([0.5, 2.5]))
    np.testing.assert_allclose(out.charge, [9.5, 0.0])
    np.testing.assert_allclose(out.wasted, [2.0, 0.0])
    np.testing.assert_allclose(out.unmet, [0.0, 1.5])
    np.testing.assert_allclose(out.delivered, [0.5, 1.0])


def test_energy_balance_holds_at_every_step_of_a_simulation():
    node = BodyNode(voltage_v=3.0)  # at 3.0 V running recharges: the full-battery clamp is exercised
    sim = simulate(node, ["R1", "R3"], QLearning(), seed=3, n_seeds=20, record="all")
    harvest = node.sample_environment(3, np.arange(20)).harvest_mah
    k, T = node.substeps_per_decision, node.n_steps
    h = np.tile(harvest[:, : T * k].reshape(20, T, k).sum(axis=2), (2, 1))
    wasted = sim.log["wasted_mah"].sum(axis=2)
    delivered = sim.log["delivered_mah"].sum(axis=2)
    change = np.diff(sim.charge, axis=1)
    np.testing.assert_allclose(change, h - wasted - delivered, atol=1e-12)
    assert (sim.charge >= 0).all() and (sim.charge <= node.capacity_mah).all()
    assert wasted.sum() > 0, "the 3.0 V case should waste harvest on a full battery"


@pytest.mark.parametrize("action", range(5))
def test_each_action_current_gives_the_expected_drain(action):
    node = BodyNode(harvest_power_uw=(0.0, 0.0, 0.0))
    env = node.sample_environment(0, np.arange(1))
    charge = np.array([50.0])
    for t in range(3):  # one hour: three 20-min decisions
        charge, _, _ = node.step(env, t, np.array([action]), charge, np.array([0]))
    np.testing.assert_allclose(50.0 - charge, node.action_current_ma[action] * 1.0, rtol=1e-12)


def test_harvest_current_is_power_over_voltage():
    np.testing.assert_allclose(BodyNode().harvest_current_ma(), np.array([2.4, 180.3, 678.3]) / 3.7 / 1000)


def test_running_harvest_at_3v7_is_below_every_action_current():
    """The modelling fact behind "the harvester cannot fully recharge the battery"."""
    node = BodyNode()
    assert node.harvest_current_ma()[2] < min(node.action_current_ma)


def test_always_action_one_barely_survives_a_week():
    """Facts sheet sanity figure: about 105 mAh used, about 13 mAh harvested."""
    node = BodyNode()
    env = node.sample_environment(0, np.arange(200))
    harvested = env.harvest_mah[:, : node.n_steps * 2].sum(axis=1)
    assert abs(node.action_current_ma[0] * 168 - 105.5) < 0.1
    assert 12 < harvested.mean() < 14


def test_state_follows_the_papers_fm_thresholds():
    node = BodyNode()
    np.testing.assert_array_equal(node.classify(np.array([0.5, 1.0, 1.01, 2.0, 2.01])), [0, 0, 1, 1, 2])


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"capacity_mah": -1.0}, "node.capacity_mah"),
        ({"voltage_v": 0.0}, "node.voltage_v"),
        ({"activity_probabilities": (0.5, 0.5, 0.5)}, "node.activity_probabilities"),
        ({"initial_soc": 1.5}, "node.initial_soc"),
    ],
)
def test_bad_node_parameters_name_their_key(kwargs, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        BodyNode(**kwargs)
