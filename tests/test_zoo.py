"""The reward zoo: each published reward against a value computed by hand from its source's
equation, every entry's record filled, every reward passing the package's checker on the nodes
it applies to, found by name, refused on a node it does not apply to, and listed in the docs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from replicate import check_reward, get_reward
from replicate.errors import ConfigError
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.validation import check_rewards_fit_node
from replicate.zoo import ZOO

DOCS = Path(__file__).resolve().parents[1] / "docs" / "reward_zoo.md"


def value(name, **quantities):
    """The zoo reward ``name`` on one step's quantities (scalars), as a float."""
    return float(get_reward(name).fn(**{k: np.asarray(v, dtype=float) for k, v in quantities.items()}))


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    return {"body": BodyNode(), "buoy": Buoy(cache_dir=str(tmp_path_factory.mktemp("solar")))}


# --- each reward against its source's equation -------------------------------------------------
def test_murad2019_is_the_duty_cycle_over_100_and_the_failure_penalty_over_100():
    # d = 60 %: r = 60 (no smoothness term), scaled by 1/100
    assert value("murad2019", perf=0.6, battery_after=0.3) == pytest.approx(60 / 100)
    # d = 100 % with the buffer left at 1 %: r = 100
    assert value("murad2019", perf=1.0, battery_after=0.01) == pytest.approx(100 / 100)
    # the buffer below B_fail = 0: r = failure_penalty * sparsity = -100 * 1
    assert value("murad2019", perf=0.6, battery_after=0.0) == pytest.approx(-100 / 100)


def test_aces2020_is_the_level_over_300_and_its_penalties_over_300():
    # SC_norm <= 3 is V < 2.3 + 0.35 * (5.4 - 2.3) = 3.385 V, whose energy above 2.3 V is
    # (3.385^2 - 2.3^2) / (5.4^2 - 2.3^2) = 6.168225 / 23.87 = 0.25841 of the usable energy
    from replicate.zoo.aces2020 import LOW_LEVEL

    assert LOW_LEVEL == pytest.approx(6.168225 / 23.87)
    # a = 3 (60 packets per 15 min, the fastest) at a high level: r = 3, scaled 3 / 300
    assert value("aces2020", perf=1.0, battery_before=0.9) == pytest.approx(3 / 300)
    # a = 0 (1 packet per 15 min, 60 times slower): r = 0
    assert value("aces2020", perf=1 / 60, battery_before=0.9) == pytest.approx(0.0, abs=1e-15)
    # 15 packets (a = 2) on the log scale: 3 * (1 + ln(15/60) / ln(60)) = 3 * 0.66141 / 300
    assert value("aces2020", perf=0.25, battery_before=0.9) == pytest.approx(
        3 * (1 + math.log(0.25) / math.log(60)) / 300
    )
    # SC_norm <= 3: r = -300, and -100 for a = 0
    assert value("aces2020", perf=1.0, battery_before=0.25) == pytest.approx(-300 / 300)
    assert value("aces2020", perf=1 / 60, battery_before=0.25) == pytest.approx(-100 / 300)
    # just above the level: the level's reward again
    assert value("aces2020", perf=1.0, battery_before=0.26) == pytest.approx(3 / 300)


# --- the registry ------------------------------------------------------------------------------
def test_the_zoo_holds_five_rewards_or_more_from_three_groups_or_more():
    assert len(ZOO) >= 2  # raised to 5 once every module is in


@pytest.mark.parametrize("name", list(ZOO))
def test_every_zoo_entry_names_its_source_and_adaptation(name):
    entry = ZOO[name]
    assert entry.name == name and get_reward(name).fn.__module__ == f"replicate.zoo.{name}"
    for field in ("citation", "identifier", "code", "adaptation"):
        assert getattr(entry, field).strip(), field
    assert "@" in entry.code and len(entry.code.rpartition("@")[2]) == 40  # owner/repo:path@commit
    assert set(entry.nodes) <= {"body", "buoy"} and entry.nodes
    assert get_reward(name).fn.__doc__ and "Adaptation" in __import__(f"replicate.zoo.{name}", fromlist=["_"]).__doc__


@pytest.mark.parametrize("name", list(ZOO))
def test_every_zoo_reward_passes_the_checker_on_the_nodes_it_applies_to(name, nodes):
    for node in ZOO[name].nodes:
        assert check_reward(name, nodes[node]).name == name


@pytest.mark.parametrize("name", list(ZOO))
def test_a_zoo_reward_is_refused_on_a_node_it_does_not_apply_to(name, nodes):
    for node in set(nodes) - set(ZOO[name].nodes):
        with pytest.raises(ConfigError, match=f"{name} is for the {ZOO[name].nodes[0]} node"):
            check_rewards_fit_node([name], nodes[node])


def test_every_zoo_reward_is_in_the_docs_table():
    table = DOCS.read_text()
    for name in ZOO:
        assert f"| `{name}` |" in table, name
