"""Shared fixtures: the paper's experiments run once per test session, over many seeds."""

from __future__ import annotations

import pytest

from replicate.agent import QLearning
from replicate.experiments.body import run_fig3, run_table5
from replicate.models.body_node import BodyNode

#: Seeds behind every body-node claim test: the experiments' own 1000 (conf/exp/fig3.yaml).
CLAIM_SEEDS = 1000
PAPER_REWARDS = ["R1", "R2", "R3", "R4", "R5"]


@pytest.fixture(scope="session")
def body_node():
    return BodyNode()


@pytest.fixture(scope="session")
def fig3(body_node):
    return run_fig3(body_node, QLearning(), PAPER_REWARDS, {"beta": 0.3}, seed=0, n_seeds=CLAIM_SEEDS)


@pytest.fixture(scope="session")
def table5(body_node):
    return run_table5(body_node, QLearning(), PAPER_REWARDS, {"beta": 0.3}, seed=0, n_seeds=CLAIM_SEEDS)
