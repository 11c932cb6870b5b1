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


def test_ember2020_is_caught_minus_missed_events_and_minus_one_at_death():
    # death at SC_volt_die = 3.0 V: (3.0^2 - 2.3^2) / (5.5^2 - 2.3^2) = 3.71 / 24.96 of the usable energy
    from replicate.zoo.ember2020 import DEATH_LEVEL

    assert DEATH_LEVEL == pytest.approx(3.71 / 24.96)
    # one event, caught (PIR on): 0.01 * 1; missed (off): -0.01 * 1; half of it: 0.005 - 0.005
    assert value("ember2020", perf=1.0, battery_after=0.5) == pytest.approx(0.01)
    assert value("ember2020", perf=0.0, battery_after=0.5) == pytest.approx(-0.01)
    assert value("ember2020", perf=0.5, battery_after=0.5) == pytest.approx(0.0, abs=1e-15)
    # V <= 3.0 V: -1, whatever was caught
    assert value("ember2020", perf=1.0, battery_after=0.14) == -1.0
    assert value("ember2020", perf=1.0, battery_after=0.15) == pytest.approx(0.01)


def test_shresthamali2017_is_the_normal_density_of_enp_and_its_linear_penalty_over_700():
    peak = 1e6 / (math.sqrt(2 * math.pi) * 1000)  # 398.94: 1e6 N(0; 0, 1000)
    # B = BOPT = 0.6 BMAX: enp = 0
    assert value("shresthamali2017", battery_after=0.6) == pytest.approx(peak / 700)
    # B = 0.65 BMAX: enp = -0.05 * 20000 = -1000 mWh, one sigma: 398.94 * exp(-1/2) = 241.97
    assert value("shresthamali2017", battery_after=0.65) == pytest.approx(peak * math.exp(-0.5) / 700)
    # B = 0.4 BMAX: enp = 4000 mWh > 2400: -100 - 0.05 * 4000 = -300
    assert value("shresthamali2017", battery_after=0.4) == pytest.approx(-300 / 700)
    # an empty battery: enp = 12000 mWh: -100 - 600 = -700
    assert value("shresthamali2017", battery_after=0.0) == pytest.approx(-1.0)
    # the window's edge, |enp| = 2400 mWh: the density still, 398.94 * exp(-2.4^2 / 2) = 22.39
    assert value("shresthamali2017", battery_after=0.48) == pytest.approx(peak * math.exp(-2.88) / 700)


def test_shresthamali_dqn_is_the_limit_penalties_plus_the_daily_sigmoid_over_4_98():
    scale = 4 + 3 / (1 + math.exp(-15 * 0.35)) - 2  # an empty battery: -4 + (2 - 3 / (1 + e^-5.25))
    assert scale == pytest.approx(4.98434, abs=1e-5)
    # B = BOPT = 0.5 BMAX: no penalty; 2 - 3 / (1 + exp(-15 (0 - 0.15))) = 2 - 3 / (1 + e^2.25) = 1.71395
    assert value("shresthamali_dqn", battery_after=0.5) == pytest.approx((2 - 3 / (1 + math.exp(2.25))) / scale)
    # B = 0.1 BMAX < 0.15: -2 - 2; |enp| = 0.4: 2 - 3 / (1 + e^-3.75) = -0.93107
    assert value("shresthamali_dqn", battery_after=0.1) == pytest.approx((-4 + 2 - 3 / (1 + math.exp(-3.75))) / scale)
    # B = 0.97 BMAX > 0.95: -2; |enp| = 0.47: 2 - 3 / (1 + e^-4.8)
    assert value("shresthamali_dqn", battery_after=0.97) == pytest.approx((-2 + 2 - 3 / (1 + math.exp(-4.8))) / scale)
    assert value("shresthamali_dqn", battery_after=0.0) == pytest.approx(-1.0)


# --- the registry ------------------------------------------------------------------------------
def test_the_zoo_holds_five_rewards_or_more_from_three_groups_or_more():
    first_authors = {entry.citation.split(",")[0] for entry in ZOO.values()}
    assert len(ZOO) >= 5 and len(first_authors) >= 3, first_authors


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


def test_a_zoo_reward_for_one_node_is_refused_on_the_other_in_one_line(nodes, monkeypatch):
    """Every zoo reward applies to both nodes; one made for the body node alone is refused on the
    buoy by the node check every run makes, as R1 is."""
    from replicate import rewards
    from replicate.zoo import registry

    monkeypatch.setattr(rewards, "REWARDS", dict(rewards.REWARDS))
    monkeypatch.setattr(registry, "ZOO", dict(registry.ZOO))
    entry = registry.ZooEntry("body_only", "c", "i", "owner/repo:f.py@" + "0" * 40, ("body",), "a")
    registry.zoo_reward(entry)(lambda perf: perf)
    check_rewards_fit_node(["body_only"], nodes["body"])
    with pytest.raises(
        ConfigError, match=r"^rewards='body_only' is invalid: .*; body_only is for the body node \(node=body\)$"
    ):
        check_rewards_fit_node(["body_only"], nodes["buoy"])
    for name in ZOO:  # and the zoo's own fit both
        for node in ZOO[name].nodes:
            check_rewards_fit_node([name], nodes[node])


def test_every_zoo_reward_is_in_the_docs_table():
    table = DOCS.read_text()
    for name in ZOO:
        assert f"| `{name}` |" in table, name
