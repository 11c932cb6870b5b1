"""The buoy's day/night state, planned on its own model, and the fidelity variations of the
learning-time sensitivity and of the body-node sensitivity."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from replicate.agent import QLearning
from replicate.analysis.arms import make_arms
from replicate.engine import Arm
from replicate.experiments import spec
from replicate.experiments.buoy import run_sensitivity
from replicate.experiments.spec import LearningTimeSensitivityOptions, RunSpec
from replicate.learning import DEFINITIONS, monotone_policy
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.planning import estimate_models, value_iteration

#: With ``pytest -n``, these tests share one worker, so the module fixture ``sensitivity`` runs once.
pytestmark = pytest.mark.xdist_group("fidelity")


def test_the_day_night_state_is_the_bin_plus_the_bins_when_the_sun_is_down():
    node = Buoy(n_battery_bins=4, day_night_state=True)
    assert node.n_states == 8 and node.state_groups == 2
    soc = np.array([0.3, 0.3, 1.0, 0.6, 0.0])
    dark = np.array([0.2, 0.8, 0.51, 0.5, 1.0])  # dark for exactly half the step is still day
    np.testing.assert_array_equal(node.state_of(soc, dark), [1, 5, 7, 2, 4])
    np.testing.assert_array_equal(np.array([1, 5, 7, 2, 4]) % node.n_battery_bins, [1, 1, 3, 2, 0])
    # observe reads the dark fraction of decision t
    env = SimpleNamespace(dark_fraction=np.array([0.0, 1.0]))
    charge = np.array([0.3, 0.9]) * node.capacity_wh
    np.testing.assert_array_equal(node.observe(env, 0, charge, None), [1, 3])
    np.testing.assert_array_equal(node.observe(env, 1, charge, None), [5, 7])
    # without it, the state is the bin, as before
    plain = Buoy(n_battery_bins=4)
    assert plain.n_states == 4
    np.testing.assert_array_equal(plain.state_of(soc, dark), plain.bin_of(soc))


def battery_after(battery_after):
    """A reward that is the charge after the decision."""
    return battery_after


class DayNightToy:
    """Two bins, day then night: by day the charge rises by 0.5, by night it falls by 0.25."""

    n_battery_bins, n_states, n_actions, n_steps, capacity = 2, 4, 1, 2, 1.0
    model_compiled = None  # counted by the numpy path: a toy has no compiled kernel
    state_of = Buoy.state_of
    day_night_state = True
    bin_of = Buoy.bin_of

    def sample_environment(self, seed, runs):
        return SimpleNamespace(dark_fraction=np.array([0.0, 1.0, 0.0]))

    def step(self, env, t, action, charge, rows):
        after = np.where(env.dark_fraction[t] < 0.5, np.minimum(charge + 0.5, 1.0), np.maximum(charge - 0.25, 0.0))
        return after, {"battery_after": after}, {}


def test_the_planner_maps_the_charge_after_and_the_next_decision_to_the_next_state():
    # charges 0.125, 0.375 (bin 0) and 0.625, 0.875 (bin 1); decision 0 is by day, decision 1 at night
    (model,) = estimate_models(DayNightToy(), [Arm.make(battery_after)], seed=0, n_weathers=2, n_charges=2, gamma=0.5)
    p = model.p[:, 0, :]
    # by day both bins charge into bin 1, and the next decision is at night: state 1 + 2 = 3
    np.testing.assert_array_equal(p[0], [0, 0, 0, 1])
    np.testing.assert_array_equal(p[1], [0, 0, 0, 1])
    # at night bin 0 stays in bin 0 (0 and 0.125), bin 1 falls to 0.375 or 0.625; the next is by day
    np.testing.assert_array_equal(p[2], [1, 0, 0, 0])
    np.testing.assert_array_equal(p[3], [0.5, 0.5, 0, 0])
    np.testing.assert_allclose(model.r[:, 0], [0.75, 1.0, 0.0625, 0.5])
    np.testing.assert_allclose(model.q, value_iteration(model.p, model.r, 0.5))


def test_monotone_policy_is_checked_within_each_half_of_a_day_night_state():
    fs = np.array([0.0, 1.0])
    visited = np.array([[0, 1, 2, 3]])  # 2 bins x (sun up, sun down), all visited by the last step
    # greedy Fs per state (up bin 0, up bin 1, down bin 0, down bin 1)
    falling_at_night = np.array([[[0b01, 0b10, 0b10, 0b01]]], dtype=np.uint32).repeat(4, axis=1)  # 0, 1, 1, 0
    rising_in_both = np.array([[[0b01, 0b10, 0b01, 0b10]]], dtype=np.uint32).repeat(4, axis=1)  # 0, 1, 0, 1
    assert not monotone_policy(falling_at_night, visited, fs, state_groups=2)[0, -1]
    assert monotone_policy(rising_in_both, visited, fs, state_groups=2)[0, -1]
    # read as one block of 4 bins, up bin 1 (Fs 1) before down bin 0 (Fs 0) would be a decrease
    assert not monotone_policy(rising_in_both, visited, fs, state_groups=1)[0, -1]


@pytest.fixture(scope="module")
def sensitivity(tmp_path_factory):
    node = Buoy(days=3, cache_dir=str(tmp_path_factory.mktemp("solar")))
    options = LearningTimeSensitivityOptions(start_dates=[node.start_date], mountings=[node.mounting])
    return node, run_sensitivity(RunSpec(node, QLearning(), ["R6", "R7"], {}, seed=0, n_seeds=4), options)


def test_the_fidelity_table_has_every_variation_on_its_batteries_under_every_definition(sensitivity):
    _, result = sensitivity
    table = result.tables["fidelity"]
    cases = set(zip(table["variation"], table["capacity_ah"]))
    loads = [f"{key}={value:g}" for key, value in spec.LOADS]
    variations = ("default", "4 bins", "8 bins + day/night", "16 bins", "gamma=0.9", "gamma=0.95", "gamma=0.99")
    expected = {(v, c) for v in (*variations, *loads) for c in (5.2, 3.2)} | {("battery 1.6 Ah", 1.6)}
    assert cases == expected
    for _, g in table.groupby(["variation", "capacity_ah"]):
        assert list(g["definition"]) == [d.name for d in DEFINITIONS]
    for column in (
        "restricted_mean_days_R6",
        "restricted_mean_days_R7",
        "median_days_R6",
        "learned_fraction_R7",
        "reduction",
        "ci_low",
        "ci_high",
        "optimal_policies_differ",
    ):
        assert column in table
    assert set(table.loc[table["variation"] == "8 bins + day/night", "n_states"]) == {16}
    assert set(table.loc[table["variation"] == "gamma=0.99", "gamma"]) == {0.99}
    assert {"sensitivity", "fidelity", "optimal_policies"} <= set(result.tables)
    assert "learning_time_fidelity" in result.figures


def test_each_load_assumption_is_varied_and_the_buoy_claims_are_measured_under_every_variation(sensitivity):
    """claims.csv: every claim Figures 4-7 and the learning time decide, under each variation
    with both of the figures' batteries (the report's robustness column reads it); the highest
    load moves with each load assumption, the harvest with the derate alone."""
    from replicate.claims import CLAIMS, STATUSES

    _, result = sensitivity
    assert {key for key, _ in spec.LOADS} == {"measurement_s", "mcu_w", "anemometer_w", "beacon_w", "derate"}
    claims = result.tables["claims"]
    decided = {c.id for c in CLAIMS if set(c.experiments) <= {"fig4", "fig5", "fig6", "fig7", "learning_time"}}
    assert "learning_time.reduction_81" in decided and "fig4.r6_needs_two_weeks" in decided
    for variation, g in claims.groupby("variation"):
        assert set(g["claim"]) == decided, variation
    assert "battery 1.6 Ah" not in set(claims["variation"])  # no Figure 4: the figures' batteries only
    assert claims["status"].isin(STATUSES).all()
    energy = result.tables["fidelity"].groupby("variation")[["max_load_wh_per_day", "mean_harvest_wh_per_day"]].first()
    default = energy.loc["default"]
    for key, value in spec.LOADS:
        moved = energy.loc[f"{key}={value:g}"] != default
        assert list(moved) == ([False, True] if key == "derate" else [True, False]), key


def test_a_bad_load_variation_is_named_with_what_is_allowed():
    from replicate.errors import ConfigError
    from replicate.experiments.buoy import _fidelity_cases

    run = RunSpec(Buoy(), QLearning(), ["R6", "R7"], {}, seed=0, n_seeds=2)
    for loads in ([["no_such_key", 1.0]], [["derate", 2.0]], [["derate", "high"]], [[1, 2, 3]]):
        with pytest.raises(ConfigError, match="options.loads"):
            _fidelity_cases(run, LearningTimeSensitivityOptions(loads=loads))


def test_the_optimal_policies_are_value_iteration_on_the_matching_model(sensitivity):
    node, result = sensitivity
    policies = result.tables["optimal_policies"]
    for variation, changed, gamma in (
        ("8 bins + day/night", {"day_night_state": True}, 0.8),
        ("16 bins", {"n_battery_bins": 16}, 0.8),
        ("gamma=0.99", {}, 0.99),
    ):
        buoy = dataclasses.replace(node, capacity_ah=3.2, **changed)
        models = estimate_models(buoy, make_arms(["R6", "R7"], {}), seed=0, gamma=gamma)
        for reward, model in zip(("R6", "R7"), models):
            got = policies[
                (policies["variation"] == variation) & (policies["capacity_ah"] == 3.2) & (policies["reward"] == reward)
            ]
            assert len(got) == buoy.n_states
            np.testing.assert_array_equal(got["optimal_action"].to_numpy() - 1, model.policy)
        differ = result.tables["fidelity"]
        row = differ[(differ["variation"] == variation) & (differ["capacity_ah"] == 3.2)].iloc[0]
        assert row["optimal_policies_differ"] == bool((models[0].policy != models[1].policy).any())


def test_the_sensitivity_table_is_unchanged_by_the_fidelity_variations(sensitivity, tmp_path):
    node, result = sensitivity
    alone = run_sensitivity(
        RunSpec(node, QLearning(), ["R6", "R7"], {}, seed=0, n_seeds=4),
        LearningTimeSensitivityOptions(
            start_dates=[node.start_date],
            mountings=[node.mounting],
            state_spaces=[],
            gammas=[],
            small_capacities_ah=[],
            loads=[],
        ),
    )
    assert alone.tables["sensitivity"].equals(result.tables["sensitivity"])
    assert set(alone.tables["fidelity"]["variation"]) == {"default"}


def test_the_sensitivity_table_gives_each_rewards_learned_fraction_in_its_last_column(sensitivity):
    """Appended last, so the columns before it are what they were; NaN on the reduction's rows."""
    _, result = sensitivity
    table = result.tables["sensitivity"]
    assert table.columns[-1] == "learned_fraction"
    rewards = table[table["reward"].isin(["R6", "R7"])]
    assert rewards["learned_fraction"].between(0, 1).all()
    assert table.loc[table["reward"] == "reduction R7 vs R6", "learned_fraction"].isna().all()


def test_the_body_sensitivity_varies_the_live_coupling_the_activity_mix_and_the_fm_distribution():
    cases = {(section, key): values for section, key, values in spec.SENSITIVITY}
    assert 1.0 in cases[("node", "voltage_v")]
    assert {(0.6, 0.3, 0.1), (0.1, 0.3, 0.6)} <= set(cases[("node", "activity_probabilities")])
    assert (1.6, 0.2) in cases[("node", "fm_walk_hz")] and (2.8, 0.2) in cases[("node", "fm_run_hz")]
    for (section, key), values in cases.items():
        if section == "node":
            for value in values:
                BodyNode(**{key: value})  # each is a valid node
    # at 1.0 V the running harvest exceeds the largest action's current: a full battery wastes harvest
    node = BodyNode(voltage_v=1.0)
    assert node.harvest_current_ma()[2] > max(node.action_current_ma)


def test_a_window_longer_than_the_run_leaves_every_run_censored():
    from replicate.learning import tracking_from, tracking_onset

    rho = np.empty((3, 0))  # a 2-day window in a 1-day run: no window
    for index, learned in (tracking_from(rho), tracking_from(rho, share=0.8), tracking_onset(rho)):
        np.testing.assert_array_equal(index, [0, 0, 0])
        assert not learned.any()
