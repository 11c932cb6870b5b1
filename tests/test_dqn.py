"""The DQN baseline: its tables, its recorded policies, determinism, and the engine's weather."""

import importlib.util

import numpy as np
import pytest

from replicate.agent import QLearning
from replicate.dqn_agent import dqn_settings, train_dqn
from replicate.engine import Arm, simulate
from replicate.errors import ConfigError
from replicate.experiments.dqn import run_dqn
from replicate.experiments.spec import DQNOptions, RunSpec
from replicate.models.buoy import Buoy

pytestmark = [
    # looked up, not imported: torch is imported by the tests that train, not by every worker's collection
    pytest.mark.skipif(
        importlib.util.find_spec("stable_baselines3") is None,
        reason="the [rl] extra (stable-baselines3, torch) is not installed",
    ),
    # with pytest -n, one worker: the module fixtures (and torch's import) once
    pytest.mark.xdist_group("dqn"),
]

N_SEEDS = 2
SEED = 3


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    # two days (96 decisions): the first day is SB3's warm-up, the second trains
    return Buoy(capacity_ah=3.2, days=2, cache_dir=str(tmp_path_factory.mktemp("solar")))


@pytest.fixture(scope="module")
def arm():
    return Arm.make("R7", {})


@pytest.fixture(scope="module")
def result(node):
    import matplotlib

    matplotlib.use("Agg")
    state = np.random.get_state()
    out = run_dqn(RunSpec(node, QLearning(), ["R7"], {}, seed=SEED, n_seeds=N_SEEDS))
    after = np.random.get_state()
    assert after[0] == state[0] and np.array_equal(after[1], state[1]) and after[2:] == state[2:], (
        "run_dqn left numpy's global random state changed"
    )
    yield out
    import matplotlib.pyplot as plt

    plt.close("all")


def test_tables_have_one_row_per_method_and_run(result, node):
    per_seed, summary, band = (result.tables[k] for k in ("per_seed", "summary", "band"))
    assert len(per_seed) == 2 * N_SEEDS
    assert set(per_seed.columns) >= {
        "method",
        "run",
        "learning_time_days",
        "learned",
        "min_soc",
        "final_soc",
        "mean_fs",
        "final_regret",
    }
    assert sorted(per_seed["method"].unique()) == ["dqn", "tabular"]
    assert per_seed["learning_time_days"].between(0, node.days).all()
    assert per_seed["final_regret"].between(0, 1).all()
    assert list(summary["method"]) == ["dqn", "tabular", "dqn - tabular"]
    assert (summary["ci_low"] <= summary["learning_time_days"] + 1e-12).all()
    assert len(band) == 2 * node.n_steps
    assert {f"soc_q{p:02d}" for p in (5, 25, 50, 75, 95)} <= set(band.columns)
    assert (band["soc_q05"] <= band["soc_q95"]).all()
    assert "dqn" in result.figures


def test_the_greedy_policy_history_is_one_bit_per_bin(node, arm):
    run = train_dqn(node, arm, SEED, 0, 0.8, dqn_settings(None, node.n_steps))
    assert run.policy.shape == (node.n_steps, node.n_states) and run.policy.dtype == np.uint32
    assert (run.policy != 0).all()
    assert ((run.policy & (run.policy - 1)) == 0).all(), "exactly one greedy action (the argmax) per bin"
    assert (run.policy < 2**node.n_actions).all()
    np.testing.assert_array_equal(run.policy[-1], 1 << run.q.argmax(axis=1))
    assert run.action.shape == run.state.shape == (node.n_steps,)


def test_a_dqn_run_leaves_nothing_in_the_temporary_directory(node, arm, tmp_path, monkeypatch):
    """SB3's default logger makes a folder in the temporary directory at every learn()."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    train_dqn(node, arm, SEED, 0, 0.8, dqn_settings(None, node.n_steps))
    assert list(tmp_path.iterdir()) == []


def test_the_same_seed_gives_the_same_dqn_whatever_the_batch(node, arm):
    settings = dqn_settings(None, node.n_steps)
    alone = train_dqn(node, arm, SEED, 1, 0.8, settings)
    batch = [train_dqn(node, arm, SEED, k, 0.8, settings) for k in range(2)]
    for a, b in ((alone, batch[1]),):
        np.testing.assert_array_equal(a.action, b.action)
        np.testing.assert_array_equal(a.soc, b.soc)
        np.testing.assert_array_equal(a.policy, b.policy)
        np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(batch[0].action, batch[1].action), "runs 0 and 1 explore differently"


def test_a_dqn_run_sees_the_weather_of_the_engines_row(node, arm, result):
    sim = simulate(node, [arm], QLearning(), SEED, N_SEEDS)
    settings = dqn_settings(None, node.n_steps)
    runs = [train_dqn(node, arm, SEED, k, 0.8, settings) for k in range(N_SEEDS)]
    for k, run in enumerate(runs):
        np.testing.assert_array_equal(run.harvest_wh, sim.log["harvest_wh"][k])
    assert not np.array_equal(runs[0].harvest_wh, runs[1].harvest_wh)
    dqn = result.tables["per_seed"].query("method == 'dqn'")
    np.testing.assert_array_equal(dqn["min_soc"], [r.soc.min() for r in runs])  # run_dqn trained the same DQNs


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"rewards": ["R6", "R7"]}, "rewards"),
        ({"dqn": {"lr": 0.1}}, "options.dqn.lr"),
        ({"total_days": 0}, "options.total_days"),
    ],
)
def test_bad_input_names_the_key(node, kwargs, key):
    args = {"rewards": ["R7"], **kwargs}
    rewards = args.pop("rewards")
    with pytest.raises(ConfigError) as err:
        run_dqn(RunSpec(node, QLearning(), rewards, {}, seed=0, n_seeds=1), DQNOptions(**args))
    assert err.value.key == key


def test_the_runs_shared_among_the_main_jobs_workers_give_the_same_tables(result, node):
    """python -m replicate.all trains the DQNs in parts, run k in part k mod m, and makes the
    result from them: every table as one call's."""
    spec = RunSpec(node, QLearning(), ["R7"], {}, seed=SEED, n_seeds=N_SEEDS)
    parts = [run_dqn(spec, part=(k, 2)) for k in (1, 0)]
    assert [[run for run, _ in p] for p in parts] == [[1], [0]]
    combined = run_dqn(spec, parts=parts)
    for name, table in result.tables.items():
        assert combined.tables[name].to_csv() == table.to_csv(), name


def test_the_dqn_takes_the_same_cpu_code_paths_on_every_machine(tmp_path):
    """MKL and ATen choose their kernels by processor, so the same seed gave other numbers on
    another machine (issue 23 item 7); the DQN pins both (``CPU_DISPATCH``). Two processes, one
    asking for MKL's SSE2-compatible path as an older processor's automatic choice would (without
    the pin, that alone changes the Q-network's bits), train the same Q-network to the last bit."""
    import os
    import subprocess
    import sys

    code = (
        "from replicate.dqn_agent import dqn_settings, train_dqn; from replicate.engine import Arm;"
        "from replicate.models.buoy import Buoy;"
        f"node = Buoy(capacity_ah=3.2, days=2, cache_dir={str(tmp_path)!r});"
        "print(train_dqn(node, Arm.make('R7', {}), 3, 1, 0.8, dqn_settings(None, node.n_steps)).q.tobytes().hex())"
    )
    out = []
    for machine in ({}, {"MKL_CBWR": "COMPATIBLE"}):
        env = {**os.environ, **machine}
        out.append(
            subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
        )
    assert out[0] == out[1]
