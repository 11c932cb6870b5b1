"""Each node declares its step quantities once, with units: the node's step gives exactly those,
the reward checks name them, and the README's list is generated from them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from replicate import RewardError, check_reward, readme
from replicate.engine import sample_quantities
from replicate.models import body_node, buoy
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.models.quantities import Quantity, StepQuantities

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture(scope="module", params=["body", "buoy"])
def node(request, tmp_path_factory):
    if request.param == "body":
        return BodyNode()
    return Buoy(days=2, cache_dir=str(tmp_path_factory.mktemp("solar")))


def test_the_step_gives_exactly_the_declared_quantities_in_order(node):
    q = sample_quantities(node, n=8)
    assert tuple(q) == node.step_quantities.names
    assert all(v.shape == (8,) for v in q.values())
    env = node.sample_environment(0, np.arange(2))
    _, quantities, _ = node.step(env, 0, np.array([0, 1]), node.battery.initial_charge(2), np.arange(2))
    assert tuple(quantities) == node.step_quantities.names


def test_every_quantity_has_a_description_and_units_in_its_name_where_it_has_one():
    for record in (body_node.STEP_QUANTITIES, buoy.STEP_QUANTITIES):
        for q in record.quantities:
            assert q.description
            suffix = {"mAh": "_mah", "Wh": "_wh", "Hz": "_hz", "min": "_min", "1/h": "_per_h"}.get(q.unit, "")
            assert q.name.endswith(suffix), f"{record.node}: {q.name} is in {q.unit}: name it *{suffix}"


def test_a_node_refuses_a_missing_or_undeclared_quantity():
    record = StepQuantities("toy", (Quantity("perf", "", "performance"), Quantity("charge_mah", "mAh", "charge")))
    assert record.of(charge_mah=1.0, perf=0.5) == {"perf": 0.5, "charge_mah": 1.0}
    with pytest.raises(ValueError, match="missing \\['charge_mah'\\]"):
        record.of(perf=0.5)
    with pytest.raises(ValueError, match="undeclared \\['temperature'\\]"):
        record.of(perf=0.5, charge_mah=1.0, temperature=3.0)
    with pytest.raises(ValueError, match="declared twice"):
        StepQuantities("toy", (Quantity("perf", "", "a"), Quantity("perf", "", "b")))


def test_check_reward_on_a_node_names_its_quantities_with_units():
    assert check_reward("R5", BodyNode()).name == "R5"

    def unknown_argument(perf, temperature):
        return perf

    with pytest.raises(RewardError, match=r"consumed_mah \[mAh\].*fm_hz \[Hz\]"):
        check_reward(unknown_argument, BodyNode())


def test_the_readme_lists_the_declared_quantities():
    text = README.read_text()
    assert readme.generate(text) == text, "README.md is out of date: run python -m replicate.readme"
    for record in readme.RECORDS:
        for q in record.quantities:
            assert f"`{q.name}`" in text
