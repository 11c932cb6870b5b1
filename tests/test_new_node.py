"""A new node is one model file plus one config, and the generic experiments run on it
unchanged: the example of docs/new_node.md (examples/sine_node.py, examples/conf/node/sine.yaml),
copied into a student's folder, runs ``diagnose`` (its reward comparison included) through the
command line and the Gymnasium environment, with no file of the package edited."""

from __future__ import annotations

import dataclasses
import importlib.util
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import python_m

from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.models.node import Node, check_node

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load_example():
    """examples/sine_node.py as a module (imported once), without putting examples/ on the path."""
    if "sine_node_example" not in sys.modules:
        spec = importlib.util.spec_from_file_location("sine_node_example", EXAMPLES / "sine_node.py")
        sys.modules[spec.name] = module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return sys.modules["sine_node_example"]


@pytest.fixture
def student(tmp_path) -> Path:
    """A student's folder: the model file and its config, nothing else."""
    shutil.copy(EXAMPLES / "sine_node.py", tmp_path)
    shutil.copytree(EXAMPLES / "conf", tmp_path / "conf")
    return tmp_path


def replicate(folder: Path, *overrides: str):
    """``python -m replicate`` on the sine node from ``folder`` (:func:`conftest.python_m`)."""
    return python_m(
        "replicate", "node=sine", "hydra.searchpath=[file://conf]", "progress=false", *overrides, cwd=folder
    )


@pytest.mark.parametrize("node", [BodyNode(days=1), Buoy(days=1), load_example().SineNode()], ids=lambda n: n.name)
def test_every_node_is_a_node(node):
    assert isinstance(node, Node)
    check_node(node)
    assert len(node.state_labels()) == node.n_states
    assert all(np.shape(v) == (node.n_actions,) for v in node.describe_actions().values())


def test_the_config_lists_every_field_so_each_can_be_overridden():
    config = yaml.safe_load((EXAMPLES / "conf/node/sine.yaml").read_text())
    assert config.pop("_target_") == "sine_node.SineNode"
    assert list(config) == [f.name for f in dataclasses.fields(load_example().SineNode)]


def test_diagnose_and_a_reward_comparison_run_on_a_new_node_from_the_students_folder(student):
    done = replicate(
        student, "+exp=diagnose", "rewards=[sine_node.py:eager,sine_node.py:careful]", "n_seeds=3", "node.days=2"
    )
    assert done.returncode == 0, done.stderr
    (out,) = (student / "data/results").glob("diagnose-eager-careful__*")  # not diagnose's own: labelled
    diagnosis = pd.read_csv(out / "diagnosis.csv")
    assert set(diagnosis["node"]) == {"sine"} and len(diagnosis) == 2 * 8  # 2 rewards x 8 states
    assert diagnosis["state_label"].iloc[-1] == "75-100 %, dark" and "optimal_power_mw" in diagnosis
    assert (diagnosis["criterion"] == "Q*(s, a)").all()  # the node's optimum: value iteration
    outcomes = pd.read_csv(out / "outcomes.csv")
    assert set(outcomes["reward"]) == {"eager", "careful"} and "mean_power_mw" in set(outcomes["metric"])
    assert (outcomes.loc[outcomes["reward"] == "eager", "minus_eager"] == 0).all()
    assert "eager cannot adapt" in (out / "diagnosis.md").read_text()
    assert not list((EXAMPLES.parent / "data/results").glob("diagnose-eager*"))  # all of it in the student's folder


def test_a_mistake_on_the_new_node_is_one_line(student):
    done = replicate(student, "+exp=diagnose", "rewards=[sine_node.py:eager]", "node.capcity_mwh=3")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: node.capcity_mwh: unknown key; did you mean node.capacity_mwh? (keys of node: capacity_mwh, "
        "initial_soc, action_power_mw, peak_harvest_mw, period_h, amplitude_min, decision_period_min, days, "
        "n_battery_bins)"
    ]


def test_a_paper_reward_for_another_node_is_refused_by_the_nodes_name():
    from replicate.errors import ConfigError
    from replicate.validation import check_rewards_fit_node

    with pytest.raises(ConfigError, match="rewards for the sine node: your own"):
        check_rewards_fit_node(["R6"], load_example().SineNode())
    with pytest.raises(ConfigError, match="rewards for the body node: the paper's R1-R5 or your own"):
        check_rewards_fit_node(["R6"], BodyNode(days=1))
    with pytest.raises(ConfigError, match="rewards for the buoy node: the paper's R6, R7 or your own"):
        check_rewards_fit_node(["R1"], Buoy(days=1))


def test_the_gymnasium_env_runs_on_a_new_node():
    from gymnasium.utils.env_checker import check_env

    from replicate.envs import NodeEnv

    example = load_example()
    env = NodeEnv(example.SineNode(days=1), example.careful)
    check_env(env, skip_render_check=True)
    state, info = env.reset(seed=0)
    total = 0.0
    for _ in range(env.node.n_steps):
        state, reward, terminated, truncated, info = env.step(0)
        total += reward
    assert truncated and not terminated and 0 <= total <= env.node.n_steps
