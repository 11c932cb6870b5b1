"""Physics of the buoy: energy balance, the beacon, battery sizes, bad input."""

import dataclasses

import numpy as np
import pytest

from replicate.agent import QLearning
from replicate.engine import simulate
from replicate.errors import ConfigError
from replicate.models.buoy import Buoy


@pytest.fixture(scope="module")
def buoy(tmp_path_factory):
    return Buoy(cache_dir=str(tmp_path_factory.mktemp("solar")))


def test_energy_balance_holds_at_every_step(buoy):
    sim = simulate(buoy, ["R6", "R7"], QLearning(), seed=4, n_seeds=10, record="all")
    log = sim.log
    change = np.diff(sim.charge, axis=1)
    np.testing.assert_allclose(change, log["harvest_wh"] - log["wasted_wh"] - log["delivered_wh"], atol=1e-12)
    assert (sim.charge >= 0).all() and (sim.charge <= buoy.capacity_wh + 1e-12).all()
    assert log["wasted_wh"].sum() > 0, "a full battery at noon should waste harvest"


def test_beacon_draws_only_in_the_dark(buoy):
    for action in range(buoy.n_actions):
        day, night = buoy.load_wh(action, 0.0), buoy.load_wh(action, 1.0)
        assert night - day == pytest.approx(buoy.beacon_w * buoy.step_h)
    trace = buoy.clear_sky()
    np.testing.assert_array_equal(trace["power_w"][trace["dark_fraction"] == 1.0], 0.0)
    dark = trace["dark_fraction"] > 0
    assert 0.4 < dark.mean() < 0.65  # October nights at 48 N: about 13 h


def test_measurement_energy_matches_the_component_budget(buoy):
    """Facts sheet: about 0.93 W for 65 s per measurement: 55 per hour is about 1 Wh/h."""
    assert buoy.measurement_wh == pytest.approx((0.66 + 0.084 + 0.132) * 65 / 3600 + 0.08 / 3600, rel=1e-3)
    assert 20 < buoy.load_wh(buoy.n_actions - 1, 0.0) * 48 < 24
    assert buoy.load_wh(0, 0.0) * 48 < 1.0


def test_smaller_battery_falls_lower_under_the_same_policy_and_weather(buoy):
    small = dataclasses.replace(buoy, capacity_ah=3.2)
    lows = []
    for node in (buoy, small):
        env = node.sample_environment(0, np.arange(20))
        charge = node.battery.initial_charge(20)
        low = np.ones(20)
        for t in range(node.n_steps):
            charge, _, _ = node.step(env, t, np.full(20, 3), charge, np.arange(20))  # 24 per hour
            low = np.minimum(low, charge / node.capacity_wh)
        lows.append(low)
    assert (lows[1] < lows[0]).all()


def test_highest_load_is_comparable_to_the_mean_harvest(buoy):
    """The model is not trivial: at the highest frequency the buoy draws about what it harvests
    (facts sheet B), so the battery swings over days."""
    env = buoy.sample_environment(0, np.arange(200))
    harvest = env.harvest_wh[:, :-1].sum(axis=1).mean() / buoy.days
    load = buoy.load_wh(buoy.n_actions - 1, env.dark_fraction[:-1]).sum() / buoy.days
    assert 0.6 < harvest / load < 1.2, (harvest, load)


def test_state_bins_put_edges_on_r6s_bands(buoy):
    np.testing.assert_array_equal(buoy.bin_of(np.array([0.0, 0.2499, 0.25, 0.5, 0.75, 1.0])), [0, 1, 2, 4, 6, 7])


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"capacity_ah": 0.0}, "node.capacity_ah"),
        ({"capacity_ah": -3.2}, "node.capacity_ah"),
        ({"days": 400}, "days"),
        ({"start_date": "2021-13-01"}, "start_date"),
        ({"mounting": "on_a_stick"}, "mounting"),
        ({"latitude_deg": 95.0}, "latitude_deg"),
        ({"frequencies_per_h": (5.0, 2.0)}, "node.frequencies_per_h"),
        ({"days": 0}, "node.days"),
        ({"cloud_ar1": 1.0}, "node.cloud_ar1"),
        ({"cloud_concentration": -1.0}, "node.cloud_concentration"),
        ({"derate": 1.5}, "node.derate"),
    ],
)
def test_bad_buoy_parameters_name_their_key(kwargs, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        Buoy(**kwargs)


def test_the_per_seed_spearman_is_scipys_spearmanr_to_the_bit():
    """Figures 4-8's per-seed correlation of Fs with the battery ranks all runs at once; each
    row's number is exactly scipy.stats.spearmanr's, ties and constant rows (0) included."""
    from scipy import stats

    from replicate.experiments.buoy_runs import spearman_rows

    rng = np.random.default_rng(7)
    soc = rng.random((60, 300)).round(2)  # ties, as binned charges have
    fs = rng.integers(0, 5, (60, 300)) * 0.25
    soc[0], fs[1] = 0.5, 1.0  # constant rows: no association
    expected = [stats.spearmanr(x, y).statistic if np.ptp(x) > 0 and np.ptp(y) > 0 else 0.0 for x, y in zip(soc, fs)]
    assert spearman_rows(soc, fs).tolist() == expected
