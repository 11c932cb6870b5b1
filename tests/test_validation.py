"""A student's reward is tried on the node's boundaries before anything runs: each mistake is
one line naming the reward, what failed and where, with a hint where one helps."""

import math

import numpy as np
import pytest

from replicate.errors import RewardError
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.validation import probe_quantities, validate_reward, validate_rewards


@pytest.fixture(scope="module")
def body_probe():
    return probe_quantities(BodyNode())


@pytest.fixture(scope="module")
def buoy(tmp_path_factory):
    return Buoy(cache_dir=str(tmp_path_factory.mktemp("solar")))


def test_the_probe_covers_empty_and_full_batteries_no_harvest_every_action_and_state(body_probe, buoy):
    for node, q in ((BodyNode(), body_probe), (buoy, probe_quantities(buoy))):
        assert q["battery_before"].min() == 0.0 and q["battery_before"].max() == 1.0
        assert q["battery_after"].min() == 0.0
        harvest = q["harvested_mah"] if "harvested_mah" in q else q["harvested_wh"]
        assert harvest.min() == 0.0 and harvest.max() > 0
        per_action = node.action_period_min if "period_min" in q else node.frequencies_per_h
        action_key = "period_min" if "period_min" in q else "frequency_per_h"
        assert set(np.unique(q[action_key])) == set(per_action)  # every action
    fm = body_probe["fm_hz"]
    assert (fm <= 1).any() and ((fm > 1) & (fm <= 2)).any() and (fm > 2).any()  # every activity


def test_the_papers_rewards_pass(buoy):
    validate_rewards(BodyNode(), ["R1", "R2", "R3", "R4", "R5"], {"beta": 0.3})
    validate_rewards(buoy, ["R6", "R7"], {})


def scalar_cos(perf):
    return math.cos(perf)


def scalar_if(battery_after):
    return 1.0 if battery_after < 0.5 else 0.0


def divides_by_zero(perf, capacity_mah):
    return perf * (1 / (capacity_mah - capacity_mah))  # capacity_mah is a Python float, as in the engine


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
    ],
)
def test_each_mistake_is_one_line_naming_the_reward_and_where(body_probe, fn, message):
    with pytest.raises(RewardError) as err:
        validate_reward(fn, body_probe)
    text = str(err.value)
    assert message in text and "\n" not in text and text.startswith("reward ")


def test_out_of_range_is_allowed_when_the_run_clips(body_probe):
    validate_reward(lambda perf: 3 * perf, body_probe, allow_out_of_range=True)
