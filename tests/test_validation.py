"""One reward checker (replicate.validation), used by the command line, check_reward, the envs
and the engine: the paper's rewards pass it on every probe; each mistake is one line naming the
reward, what failed and where, and what to write instead; a reward must be elementwise."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from replicate import check_reward
from replicate.errors import RANGE_TOLERANCE, ConfigError, RewardError, check_value
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.rewards import PAPER_PARAMS, clipping, get_reward, r3
from replicate.validation import check_reward_params, probe_quantities, validate_rewards


@pytest.fixture(scope="module")
def body_probe():
    return probe_quantities(BodyNode())


@pytest.fixture(scope="module")
def buoy(tmp_path_factory):
    return Buoy(cache_dir=str(tmp_path_factory.mktemp("solar")))


@pytest.fixture(scope="module")
def buoy_probe(buoy):
    return probe_quantities(buoy)


def test_the_probe_covers_empty_and_full_batteries_no_harvest_every_action_and_state(body_probe, buoy, buoy_probe):
    for node, q in ((BodyNode(), body_probe), (buoy, buoy_probe)):
        assert q["battery_before"].min() == 0.0 and q["battery_before"].max() == 1.0
        assert q["battery_after"].min() == 0.0
        harvest = q["harvested_mah"] if "harvested_mah" in q else q["harvested_wh"]
        assert harvest.min() == 0.0 and harvest.max() > 0
        per_action = node.action_period_min if "period_min" in q else node.frequencies_per_h
        action_key = "period_min" if "period_min" in q else "frequency_per_h"
        assert set(np.unique(q[action_key])) == set(per_action)  # every action
    fm = body_probe["fm_hz"]
    assert (fm <= 1).any() and ((fm > 1) & (fm <= 2)).any() and (fm > 2).any()  # every activity


@pytest.mark.parametrize(
    "params",
    [
        PAPER_PARAMS,
        {"beta": 0.1, "delta_b_reading": "capacity_fraction", "r5_reading": "net_consumption"},
        {"beta": 0.9, "r5_reading": "battery_difference"},
        {"rho": (0.9, 0.5, 0.2, 0.1)},
    ],
)
def test_the_papers_rewards_pass_on_every_probe(body_probe, buoy, buoy_probe, params):
    for name in ("R1", "R2", "R3", "R4", "R5"):
        check_reward(name, body_probe, params)
    for name in ("R6", "R7"):
        check_reward(name, buoy_probe, params)
    validate_rewards(BodyNode(), ["R1", "R2", "R3", "R4", "R5"], params)
    validate_rewards(buoy, ["R6", "R7"], params)


def test_r3_at_the_largest_drain_is_minus_one_up_to_rounding_and_passes(body_probe):
    """The probe's largest drain computes R3 = -1 - 9e-14: rounding, not a reward out of range."""
    low = r3(body_probe["battery_before"], body_probe["battery_after"], 100.0, BodyNode().max_step_drain_mah).min()
    assert -1 - RANGE_TOLERANCE < low < -1
    assert check_reward("R3", body_probe).name == "R3"
    assert check_reward("R3", BodyNode()).name == "R3"


def scalar_cos(perf):
    return math.cos(perf)


def scalar_if(battery_after):
    return 1.0 if battery_after < 0.5 else 0.0


def divides_by_zero(perf, capacity_mah):
    return perf * (1 / (capacity_mah - capacity_mah))  # capacity_mah is a Python float, as in the engine


def batch_mean(perf, battery_after):
    return float(np.mean(perf * battery_after))


def batch_max(battery_after):
    return battery_after / battery_after.max()


def batch_rank(perf):
    return np.argsort(np.argsort(perf)) / len(perf)


def forgets_return(perf):
    perf * 2  # noqa: B018


@pytest.mark.parametrize(
    "fn, message",
    [
        (lambda battery_after: np.log(battery_after), "returned -inf at battery_after=0.0"),
        (lambda battery_after: battery_after / battery_after, "returned NaN at battery_after=0.0"),
        (scalar_cos, "hint: use numpy functions (np.cos"),
        (scalar_if, "hint: use np.where"),
        (divides_by_zero, "raised ZeroDivisionError"),
        (lambda perf: "high", "returned str, not numbers"),
        (lambda perf: perf[:3], "returned shape (3,)"),
        (lambda perf: 0.1 + 2.8 * perf, "returned values in [0.1, 2.9]"),
        (lambda batery: batery, "asks for 'batery', which is neither a step quantity"),
        (lambda battery_afer: battery_afer, "; did you mean battery_after?"),
        (batch_mean, "not float(np.mean(perf * battery_after))"),
        (batch_max, "is not elementwise"),
        (batch_rank, "is not elementwise"),
        (forgets_return, "returned None: did you forget return?"),
    ],
)
def test_each_mistake_is_one_line_naming_the_reward_and_what_to_write(body_probe, fn, message):
    with pytest.raises(RewardError) as err:
        check_reward(fn, body_probe)
    text = str(err.value)
    assert message in text and "\n" not in text and text.startswith("reward "), text
    assert "the engine clips" not in text  # it does not, unless clip_rewards=true


def test_out_of_range_says_how_to_clip_and_passes_when_the_run_clips(body_probe):
    with pytest.raises(RewardError, match=r"rewards must lie in \[-1, 1\].*clip_rewards=true"):
        check_reward(lambda perf: 3 * perf, body_probe)
    check_reward(lambda perf: 3 * perf, body_probe, allow_out_of_range=True)
    with clipping():
        check_reward(lambda perf: 3 * perf, body_probe)


def test_the_engines_evaluator_gives_the_checkers_messages(body_probe):
    """One set of messages: a run's per-decision check says what the check before it says."""
    for fn in (lambda battery_after: np.log(battery_after), lambda perf: 0.1 + 2.8 * perf, lambda perf: perf[:3]):
        with pytest.raises(RewardError) as before:
            check_reward(fn, body_probe)
        with pytest.raises(RewardError) as during, np.errstate(all="ignore"):
            get_reward(fn).evaluator(body_probe.keys(), {})(body_probe)
        assert str(during.value) == str(before.value)


# --- parameters -------------------------------------------------------------------------------
def own_beta(perf, battery_after, fm_norm, beta=0.9):
    return beta * perf + (1 - beta) * battery_after


def own_rho(perf, battery_after, rho=0.5):
    return rho * perf + (1 - rho) * battery_after


def test_a_rewards_own_default_stands_unless_the_run_sets_it(body_probe):
    reward = get_reward(own_beta)
    values = reward.parameter_values(body_probe.keys(), dict(PAPER_PARAMS))  # every run carries the paper's
    assert values == {"beta": 0.9}
    assert reward.parameter_values(body_probe.keys(), {**PAPER_PARAMS, "beta": 0.5}) == {"beta": 0.5}
    assert reward.parameter_values(body_probe.keys(), {**PAPER_PARAMS, "own_beta": {"beta": 0.3}}) == {"beta": 0.3}
    assert get_reward("R1").parameter_values(body_probe.keys(), {"r1": {"beta": 0.7}})["beta"] == 0.7
    check_reward(own_rho, body_probe, dict(PAPER_PARAMS))  # the paper's rho list is R6's, not own_rho's


def test_a_parameter_of_the_wrong_kind_is_one_line_naming_the_reward_and_the_key(body_probe):
    with pytest.raises(ConfigError) as err:
        check_reward(own_rho, body_probe, {**PAPER_PARAMS, "rho": [1, 0.5, 0.2, 0]})
    text = str(err.value)
    assert text.startswith("reward_params.rho=") and "reward own_rho" in text and "reward_params.own_rho.rho" in text


# --- properties -------------------------------------------------------------------------------
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
unit = st.floats(-1, 1, allow_nan=False)


@SETTINGS
@given(a=unit, b=unit, power=st.integers(1, 3))
def test_every_elementwise_reward_in_range_passes(body_probe, a, b, power):
    def reward(perf, battery_after):
        return (a * perf**power + b * np.cos(battery_after)) / 2

    check_reward(reward, body_probe)


REDUCERS = {
    "mean": np.mean,
    "max": np.max,
    "median": np.median,
    "sum": lambda x: np.sum(x) / x.size,
    "first": lambda x: x[0],
}


@SETTINGS
@given(reducer=st.sampled_from(sorted(REDUCERS)), as_scalar=st.booleans(), weight=st.floats(0.1, 1))
def test_every_batch_dependent_reward_is_refused(body_probe, reducer, as_scalar, weight):
    def reward(battery_after):
        shared = REDUCERS[reducer](battery_after)
        return shared * weight if as_scalar else weight * (battery_after - shared) / 2

    with pytest.raises(RewardError, match="elementwise"):
        check_reward(reward, body_probe)


@SETTINGS
@given(scale=st.floats(0, 2), shift=st.floats(-1, 1))
def test_the_range_check_refuses_exactly_what_leaves_the_range_beyond_rounding(body_probe, scale, shift):
    def reward(perf):
        return scale * perf - shift * (1 - perf)

    values = reward(body_probe["perf"])
    inside = values.min() >= -1 - RANGE_TOLERANCE and values.max() <= 1 + RANGE_TOLERANCE
    if inside:
        check_reward(reward, body_probe)
    else:
        with pytest.raises(RewardError, match="must lie in"):
            check_reward(reward, body_probe)


@SETTINGS
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=20))
def test_check_value_passes_and_clips_values_in_range_and_refuses_the_rest(values):
    arr = np.array(values)
    ok = np.isfinite(arr).all() and arr.min() >= -1 - RANGE_TOLERANCE and arr.max() <= 1 + RANGE_TOLERANCE
    if ok:
        np.testing.assert_array_equal(check_value("r", arr, arr.shape), np.clip(arr, -1, 1))
    else:
        with pytest.raises(RewardError, match="^reward r returned "):
            check_value("r", arr, arr.shape)


def test_a_section_sets_a_parameter_for_one_reward_and_its_keys_are_checked():
    check_reward_params(["R1", own_beta], {**PAPER_PARAMS, "own_beta": {"beta": 0.3}})
    with pytest.raises(ConfigError) as err:
        check_reward_params(["R1", own_beta], {**PAPER_PARAMS, "own_beta": {"bta": 0.3}})
    assert str(err.value).startswith(
        "reward_params.own_beta.bta: reward own_beta does not take it (did you mean beta?)"
    )


def test_a_reward_ignoring_an_input_evaluates_on_a_grid():
    """Diagnosis evaluates on a (runs, steps, actions) grid whose inputs have different shapes."""
    grid = {"battery_before": np.full((2, 3, 1), 0.5), "battery_after": np.full((2, 3, 4), 0.25)}
    value = get_reward(lambda battery_before, battery_after: battery_before).evaluator(grid.keys(), {})(grid)
    assert value.shape == (2, 3, 4) and (value == 0.5).all()


@pytest.mark.parametrize(
    "params, key, hint",
    [
        ({"own_beta": {"beta": [1, 2]}}, "reward_params.own_beta.beta", False),  # its own section: that key
        ({"beta": "abc"}, "reward_params.beta", True),  # the shared key: and how to set it for it alone
    ],
)
def test_a_parameter_of_the_wrong_kind_names_the_key_that_set_it(params, key, hint):
    with pytest.raises(ConfigError) as err:
        check_reward(own_beta, BodyNode(days=1), params)
    assert err.value.key == key, str(err.value)
    assert ("+reward_params.own_beta.beta=VALUE" in str(err.value)) == hint, str(err.value)
