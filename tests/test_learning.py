"""Learning time, regret and value iteration, on cases computed by hand."""

import warnings

import numpy as np
import pytest

from replicate.analysis.buoy import reduction_ci
from replicate.learning import learning_time_steps, normalised_regret, occupancy
from replicate.planning import value_iteration
from replicate.stats import mean_ci


def test_learning_time_is_the_first_step_after_which_regret_stays_low():
    regret = np.array(
        [
            [0.5, 0.05, 0.3, 0.05, 0.0],  # last above at index 2: learnt after 4 decisions
            [0.0, 0.0, 0.0, 0.0, 0.0],  # never above: after the first decision
            [0.0, 0.0, 0.0, 0.0, 0.2],
        ]
    )  # above at the end: not learnt, censored at T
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


def test_a_reduction_between_identical_runs_is_exactly_zero_without_a_warning():
    # R6 and R7 taking the same actions in every run (the 15 s measurement): every resample's
    # reduction is 0, so is the interval; scipy's BCa alone would give NaN and a warning
    l6 = np.random.default_rng(0).choice([0.5, 3.0, 21.0], 100)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert reduction_ci(l6, l6.copy(), seed=0) == (0.0, 0.0, 0.0)
        point, low, high = reduction_ci(l6, 0.5 * l6, seed=0)  # proportional: the ratio is constant
    assert point == low == high == pytest.approx(0.5)


def test_mean_ci_contains_the_mean_and_handles_constant_data():
    est = mean_ci(np.random.default_rng(1).normal(2.0, 1.0, 200))
    assert est.low < est.mean < est.high and est.n == 200
    flat = mean_ci(np.full(10, 3.0))
    assert flat.low == flat.mean == flat.high == 3.0


# --- the other definitions of the learning time, by hand ---------------------------------------
from replicate.learning import (  # noqa: E402
    DEFINITIONS,
    History,
    first_time_holding,
    greedy_fs,
    last_policy_change,
    learning_times,
    monotone_policy,
    tracking_from,
    tracking_onset,
    windowed_spearman,
)


def test_first_time_holding_finds_the_final_run_of_true():
    ok = np.array([[False, True, False, True, True], [True] * 5, [True, True, True, True, False]])
    index, learned = first_time_holding(ok)
    np.testing.assert_array_equal(index, [3, 0, 5])
    np.testing.assert_array_equal(learned, [True, True, False])


def test_windowed_spearman_by_hand():
    # two days of 4 decisions: day 0 Fs rises with B (rho = 1), day 1 falls with it (rho = -1)
    soc = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]])
    fs = np.array([[0.1, 0.2, 0.5, 1.0, 1.0, 0.5, 0.2, 0.1]])
    np.testing.assert_allclose(windowed_spearman(soc, fs, 4, 1), [[1.0, -1.0]])
    # one 2-day window: ranks of fs (1, 3, 5.5, 7.5, 7.5, 5.5, 3, 1) against 1..8: rho = 0
    np.testing.assert_allclose(windowed_spearman(soc, fs, 4, 2), [[0.0]], atol=1e-12)
    # constant Fs within a day: no correlation (NaN)
    assert np.isnan(windowed_spearman(soc, np.ones((1, 8)), 4, 1)).all()


def test_tracking_definitions_by_hand():
    rho = np.array(
        [[-0.5, 0.3, -0.1, 0.1, 0.3, 0.25], [0.5, 0.5, np.nan, 0.5, 0.5, 0.5], [0.1, 0.1, 0.1, 0.1, 0.1, -0.2]]
    )
    day, learned = tracking_from(rho, 0.0)  # (a): rho > 0 on every later day
    np.testing.assert_array_equal(day, [3, 3, 6])
    np.testing.assert_array_equal(learned, [True, True, False])
    day, _ = tracking_from(rho, 0.2)  # (c): rho > 0.2 on every later day
    np.testing.assert_array_equal(day, [4, 3, 6])
    # (e): rho > 0 on at least 80 % of the days from d on: row 0 from day 1 (4 of 5),
    # row 1 from day 0 (5 of 6), row 2 from day 0 (5 of 6)
    day, learned = tracking_from(rho, 0.0, share=0.8)
    np.testing.assert_array_equal(day, [1, 0, 0])
    day, learned = tracking_onset(rho, 0.2)  # (d): first day above 0.2
    np.testing.assert_array_equal(day, [1, 0, 6])
    np.testing.assert_array_equal(learned, [True, True, False])


def test_greedy_fs_averages_ties():
    fs = np.array([0.1, 0.5, 1.0])
    np.testing.assert_allclose(greedy_fs(np.array([0b001, 0b100, 0b110, 0b111]), fs), [0.1, 1.0, 0.75, 1.6 / 3])


def test_monotone_policy_over_the_bins_visited_so_far():
    fs = np.array([0.1, 1.0])
    # 3 bins, 4 decisions; bits after each decision (1: action 0, 2: action 1, 3: tie)
    bits = np.array([[[3, 2, 3], [3, 2, 3], [1, 2, 1], [1, 2, 2]]], dtype=np.uint32)
    states = np.array([[1, 1, 2, 0]])
    # t0, t1: only bin 1 visited: monotone; t2: bins 1, 2 visited, Fs 1.0 then 0.1: not;
    # t3: bins 0, 1, 2: 0.1, 1.0, 1.0: monotone
    np.testing.assert_array_equal(monotone_policy(bits, states, fs), [[True, True, False, True]])


def test_last_policy_change_and_its_stability_window():
    bits = np.array(
        [
            [[1], [1], [2], [2], [2], [2]],  # last change at decision 2: 3 decisions
            [[1], [1], [1], [1], [1], [2]],
        ],  # changes at the last decision: censored
        dtype=np.uint32,
    )
    steps, learned = last_policy_change(bits, stable_steps=3)
    np.testing.assert_array_equal(steps, [3, 6])
    np.testing.assert_array_equal(learned, [True, False])


def test_every_definition_returns_days_within_the_window_and_censors_at_its_end():
    rng = np.random.default_rng(0)
    B, days, per_day, S, A = 6, 4, 8, 3, 3
    T = days * per_day
    h = History(
        soc=rng.random((B, T)),
        fs=rng.choice([0.1, 0.5, 1.0], (B, T)),
        states=rng.integers(S, size=(B, T)),
        policy_bits=rng.integers(1, 2**A, size=(B, T, S)).astype(np.uint32),
        regret=rng.random((B, T)),
        steps_per_day=per_day,
        fs_of_action=np.array([0.1, 0.5, 1.0]),
    )
    out = learning_times(h, 0.5)
    assert list(out) == [d.name for d in DEFINITIONS] and len(out) == 8
    for name, (t, learned) in out.items():
        assert t.shape == learned.shape == (B,), name
        assert ((t >= 0) & (t <= days)).all(), name
        np.testing.assert_array_equal(t[~learned], days, err_msg=name)
