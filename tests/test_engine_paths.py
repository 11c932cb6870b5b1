"""The two engines agree: the compiled path (whole runs, each reward compiled by numba from its
own numpy function) gives the numpy reference's numbers bit for bit where the arithmetic is
the same (the paper's rewards and a student's made of +, -, *, /, powers, comparisons, cos);
where numba's and numpy's functions round differently in the last bit (np.exp, np.tanh, ...),
the runs are equal in distribution. Both record only what is asked, in a memory its estimate
bounds; a stale cache never gives an edited reward's old numbers."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from replicate import compile_cost, compiled
from replicate.agent import QLearning
from replicate.engine import Arm, SparseLog, estimate_memory_bytes, simulate
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy
from replicate.zoo import ZOO

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba is not installed")

N_SEEDS = 200
FIELDS = ("state", "action", "reward", "epsilon", "charge", "policy", "q", "visits")


def soc_squared(perf, battery_after):
    """A student's reward, defined here: not in the registry."""
    return perf * battery_after**2 - 0.1


@pytest.fixture(scope="module")
def buoy(tmp_path_factory):
    return Buoy(cache_dir=str(tmp_path_factory.mktemp("solar")))


def both_paths(node, arms, agent=None, **kwargs):
    agent = QLearning() if agent is None else agent
    kwargs = {"seed": 3, "n_seeds": N_SEEDS, "record": "all", "record_policy": True, **kwargs}
    return (
        simulate(node, arms, agent, engine="numpy", **kwargs),
        simulate(node, arms, agent, engine="compiled", **kwargs),
    )


def assert_identical(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name, strict=True)
    assert a.log.keys() == b.log.keys()
    for key in a.log:
        np.testing.assert_array_equal(np.asarray(a.log[key]), np.asarray(b.log[key]), err_msg=key, strict=True)


@pytest.mark.parametrize("fix_environment", [False, True])
def test_both_paths_give_identical_numbers_on_the_body_node(fix_environment):
    arms = ["R1", "R2", "R3", "R4", "R5", soc_squared, Arm.make("R1", {"beta": 0.9}, "R1 beta=0.9")]
    n = N_SEEDS if not fix_environment else 50
    assert_identical(*both_paths(BodyNode(), arms, fix_environment=fix_environment, n_seeds=n))


def test_both_paths_give_identical_numbers_when_the_battery_runs_empty_or_full():
    # 20 mAh runs empty within the week; at 3.0 V running recharges a full battery (waste)
    for node in (BodyNode(capacity_mah=20.0), BodyNode(voltage_v=3.0)):
        a, b = both_paths(node, ["R1", "R3", soc_squared], n_seeds=50)
        assert_identical(a, b)
    assert (np.asarray(a.log["wasted_mah"]) > 0).any()


def test_both_paths_give_identical_numbers_under_other_agent_settings():
    agent = QLearning(gamma=0.0, zeta=0.5, epsilon_min=0.02, epsilon_max=1.0, k=0.98, q_init=0.5)
    assert_identical(*both_paths(BodyNode(), ["R2", "R5"], agent, seed=11, n_seeds=50))


@pytest.mark.parametrize("fix_environment", [False, True])
def test_both_paths_give_identical_numbers_on_the_buoy(buoy, fix_environment):
    n = 100 if not fix_environment else 30
    assert_identical(*both_paths(buoy, ["R6", "R7", soc_squared], fix_environment=fix_environment, n_seeds=n))
    small = Buoy(capacity_ah=1.0, cache_dir=buoy.cache_dir)  # empties at night: unmet load
    a, b = both_paths(small, ["R7"], n_seeds=30)
    assert_identical(a, b)
    assert a.log["unmet_wh"].sum() > 0


def test_both_paths_give_identical_numbers_on_the_day_night_buoy(buoy):
    node = Buoy(n_battery_bins=8, day_night_state=True, cache_dir=buoy.cache_dir)
    a, b = both_paths(node, ["R6", "R7"], n_seeds=30)
    assert_identical(a, b)
    assert a.q.shape[1] == 16 and (a.state >= 8).any() and (a.state < 8).any()  # both halves are met


def runs_whole(monkeypatch):
    """Count the compiled path's batches (replicate.engine._simulate_whole_runs calls)."""
    from replicate import engine

    calls = []
    real = engine._simulate_whole_runs
    monkeypatch.setattr(engine, "_simulate_whole_runs", lambda *a, **k: calls.append(len(a[1])) or real(*a, **k))
    return calls


def exp_reward(perf, battery_after, scale=3.0):
    """A student's reward through np.exp, which numba rounds differently from numpy in the last bit."""
    return perf * np.exp(-scale * (1 - battery_after))


def assert_equal_in_distribution(node, arms):
    """Both paths' runs of ``arms`` on ``node`` (400 seeds): the per-run means of reward and charge
    pass a two-sample KS test and their means agree within 3 standard errors."""
    from scipy import stats

    a, b = both_paths(node, arms, n_seeds=400, record=("charge", "reward"), record_policy=False)
    for name in ("reward", "charge"):
        x, y = getattr(a, name).mean(axis=1), getattr(b, name).mean(axis=1)
        assert stats.ks_2samp(x, y, method="asymp").pvalue > 0.01, name
        assert abs(x.mean() - y.mean()) < 3 * np.sqrt(x.var() / x.size + y.var() / y.size), name
    return a, b


def test_a_reward_rounded_differently_by_numba_gives_runs_equal_in_distribution():
    a, b = assert_equal_in_distribution(BodyNode(capacity_mah=20.0), [exp_reward])
    assert not np.array_equal(a.reward, b.reward)  # the last bits differ somewhere


#: The zoo's rewards through np.exp or np.log, which numba may round differently in the last bit.
ZOO_TRANSCENDENTAL = {"aces2020", "shresthamali2017", "shresthamali_dqn"}


@pytest.mark.parametrize("name", list(ZOO))
def test_both_paths_agree_on_every_zoo_reward(name, buoy, monkeypatch):
    calls = runs_whole(monkeypatch)
    # small batteries: the zoo's penalties at an empty or low battery are met
    nodes = {"body": BodyNode(capacity_mah=20.0), "buoy": Buoy(capacity_ah=1.0, cache_dir=buoy.cache_dir)}
    for node in ZOO[name].nodes:
        if name in ZOO_TRANSCENDENTAL:
            assert_equal_in_distribution(nodes[node], [name])
        else:
            assert_identical(*both_paths(nodes[node], [name], n_seeds=30))
    assert calls and all(n == 1 for n in calls), "numba compiled it: the runs went whole"


def expit_reward(perf):
    """A reward through scipy (a ufunc numba cannot compile): the numpy engine runs it."""
    from scipy.special import expit

    return 2 * expit(perf) - 1


def test_a_reward_numba_cannot_compile_runs_on_numpy_with_one_warning_naming_it(monkeypatch):
    calls = runs_whole(monkeypatch)
    with pytest.warns(UserWarning, match="reward expit_reward: numba cannot compile it") as caught:
        a, b = both_paths(BodyNode(days=2), ["R1", expit_reward], n_seeds=20)
    assert_identical(a, b)
    assert calls == [] and len([w for w in caught if "numba cannot" in str(w.message)]) == 1


def test_an_edited_reward_gives_its_new_numbers_never_the_cached_ones(tmp_path):
    path = tmp_path / "mine.py"
    node = BodyNode(days=2)
    results = []
    for body in ("perf * battery_after", "perf * battery_after * 0.5", "perf * battery_after"):
        path.write_text(f"def r8(perf, battery_after):\n    return {body}\n")
        a, b = both_paths(node, [f"{path}:r8"], n_seeds=20)
        assert_identical(a, b)
        results.append(b.reward)
    assert not np.array_equal(results[0], results[1])
    np.testing.assert_array_equal(results[0], results[2])


def test_a_fresh_process_loads_the_compiled_kernel_and_rewards_from_the_cache(tmp_path):
    import subprocess
    import sys

    (tmp_path / "mine.py").write_text("def r8(perf, battery_after):\n    return perf * battery_after - 0.5\n")
    code = (
        "import warnings; warnings.simplefilter('error')\n"
        "from replicate import compiled, fused\n"
        "from replicate.agent import QLearning\n"
        "from replicate.engine import simulate\n"
        "from replicate.models.body_node import BodyNode\n"
        f"arms = ['R1', {str(tmp_path / 'mine.py:r8')!r}]\n"
        "simulate(BodyNode(days=2), arms, QLearning(), seed=0, n_seeds=3, engine='compiled')\n"
        "print(sum(compiled.body_runs.stats.cache_misses.values()), [c.cache_hits for c, _ in fused._COMPILED.values()])\n"
    )
    for _ in range(2):  # the first may fill the cache; the second must find everything there
        ran = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert ran.returncode == 0, ran.stderr
    assert ran.stdout.split() == ["0", "[1,", "1]"], ran.stdout + ran.stderr


def test_auto_runs_a_first_small_batch_on_numpy_and_compiled_from_then_on(monkeypatch):
    """engine="auto": numba's one-time load (about 1.5 s) is not worth a small batch, unless a
    kernel has already run in the process; a large batch takes the kernels at once."""
    from replicate import engine

    monkeypatch.setattr(engine, "AUTO_MIN_DECISIONS", 20_000)  # the rule, on batches of seconds' work
    calls = runs_whole(monkeypatch)
    monkeypatch.setattr(compile_cost, "_warm", False)
    monkeypatch.setattr(compile_cost, "_rented", 0.0)
    node = BodyNode(days=1)
    small = simulate(node, ["R1"], QLearning(), seed=0, n_seeds=3)
    assert calls == [] and not compile_cost._warm
    large = -(-engine.AUTO_MIN_DECISIONS // node.n_steps)  # decisions x runs >= AUTO_MIN_DECISIONS
    simulate(node, ["R1"], QLearning(), seed=0, n_seeds=large)
    assert calls == [1] and compile_cost._warm
    again = simulate(node, ["R1"], QLearning(), seed=0, n_seeds=3)
    assert calls == [1, 1]
    assert_identical(small, again)
    # many small batches: on numpy until their work adds up to a large one's, then compiled
    monkeypatch.setattr(compile_cost, "_warm", False)
    monkeypatch.setattr(compile_cost, "_rented", 0.0)
    calls.clear()
    quarter = -(-large // 4)
    for _ in range(5):
        simulate(node, ["R1"], QLearning(), seed=0, n_seeds=quarter)
    assert calls == [1, 1], "the fourth batch pays for numba's load, the fifth runs compiled"


def test_the_paper_rewards_run_whole_with_the_reference_numbers_under_every_reading(monkeypatch):
    calls = runs_whole(monkeypatch)
    readings = [
        Arm.make("R1", {"delta_b_reading": "capacity_fraction"}, "R1 fraction"),
        Arm.make("R3", {"delta_b_reading": "capacity_fraction"}, "R3 fraction"),
        Arm.make("R5", {"r5_reading": "net_consumption"}, "R5 net"),
        Arm.make("R5", {"r5_reading": "battery_difference"}, "R5 delta"),
        Arm.make("R5", {"r5_reading": "battery_difference", "delta_b_reading": "capacity_fraction"}, "R5 both"),
        Arm.make("R2", {"beta": 1}, "R2 beta=1"),
    ]
    arms = ["R1", "R2", "R3", "R4", "R5", "R6", "R7", *readings]
    for node in (BodyNode(), BodyNode(capacity_mah=20.0)):
        assert_identical(*both_paths(node, arms, n_seeds=40))
    assert calls == [len(arms)] * 2  # one whole-run batch each: no arm went decision by decision


def test_the_buoy_rewards_run_whole_with_the_reference_numbers(buoy, monkeypatch):
    calls = runs_whole(monkeypatch)
    arms = ["R6", "R7", Arm.make("R6", {"rho": [0.9, 0.5, 0.2, 0.1]}, "R6 flat"), "R2", "R4"]
    for node in (buoy, Buoy(n_battery_bins=8, day_night_state=True, cache_dir=buoy.cache_dir)):
        assert_identical(*both_paths(node, arms, n_seeds=40))
    assert calls == [len(arms)] * 2


def test_a_paper_reward_out_of_range_stops_both_paths_with_the_same_line(monkeypatch):
    from replicate.errors import RewardError
    from replicate.rewards import clipping

    calls = runs_whole(monkeypatch)
    node = BodyNode(harvest_power_uw=(2.4, 180.2, 5000.0))  # running recharges faster than any drain: R3 > 1
    messages = []
    for engine in ("numpy", "compiled"):
        with pytest.raises(RewardError) as caught:
            simulate(node, ["R3"], QLearning(), seed=0, n_seeds=20, engine=engine)
        messages.append(str(caught.value))
    assert messages[0] == messages[1] and "R3" in messages[0] and calls == [1]
    with clipping():  # clipped as the paper does: the whole runs stand, equal to the reference
        assert_identical(*both_paths(node, ["R3"], n_seeds=20))


def test_the_default_record_keeps_what_the_experiments_read():
    node = BodyNode(capacity_mah=20.0)
    full = simulate(node, ["R1", "R5"], QLearning(), seed=1, n_seeds=30, record="all")
    lean = simulate(node, ["R1", "R5"], QLearning(), seed=1, n_seeds=30)
    assert lean.reward is None and lean.epsilon is None and lean.policy is None
    assert set(lean.log) == {"delivered_mah", "unmet_mah"}
    assert isinstance(lean.log["delivered_mah"], SparseLog)
    for key in lean.log:
        np.testing.assert_array_equal(np.asarray(lean.log[key]), full.log[key])
        np.testing.assert_array_equal(lean.log[key][30:60], full.log[key][30:60])
    np.testing.assert_array_equal(lean.charge, full.charge)
    only = simulate(node, ["R1"], QLearning(), seed=1, n_seeds=30, record=("reward", "wasted_mah"))
    assert only.state is None and only.charge is None and set(only.log) == {"wasted_mah"}
    np.testing.assert_array_equal(only.reward, full.reward[:30])


def test_a_log_the_node_does_not_have_is_a_config_error():
    from replicate.errors import ConfigError

    with pytest.raises(ConfigError, match="record"):
        simulate(BodyNode(), ["R1"], QLearning(), seed=0, n_seeds=2, record=("delivered_wh",))


def test_the_memory_estimate_bounds_the_traced_peak():
    node = BodyNode()
    simulate(node, ["R1"], QLearning(), seed=0, n_seeds=2, engine="compiled")  # warm-up: numba loaded, caches
    tracemalloc.start()
    try:
        simulate(node, ["R1", "R2", "R3", "R4", "R5"], QLearning(), seed=0, n_seeds=400)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = estimate_memory_bytes(node, 5, 400)
    assert 0.8 * estimate <= peak <= estimate, (peak, estimate)


def test_an_arm_is_identified_by_the_parameters_its_reward_takes():
    from replicate.engine import sample_quantities
    from replicate.experiments.body import arm_identity

    node, agent = BodyNode(), QLearning()
    names = tuple(sample_quantities(node, n=1))

    def key(spec, params):
        return arm_identity(node, agent, Arm.make(spec, params), names)

    assert key("R3", {"beta": 0.1}) == key("R3", {"beta": 0.7}) == key("R3", {})  # R3 takes no beta
    assert key("R1", {"beta": 0.3}) == key("R1", {})  # the default, given or not
    assert key("R1", {"beta": 0.1}) != key("R1", {"beta": 0.3})
    assert key("R5", {"delta_b_reading": "capacity_fraction"}) != key("R5", {})  # R5 takes the argument
    assert key("R2", {"r5_reading": "net_consumption"}) == key("R2", {})
    assert key("R1", {}) != arm_identity(node, QLearning(gamma=0.5), Arm.make("R1"), names)


def test_one_transition_model_serves_every_reward(buoy):
    from replicate.planning import estimate_model, estimate_models

    small = Buoy(days=3, cache_dir=buoy.cache_dir)
    arms = [Arm.make("R6"), Arm.make("R7")]
    together = estimate_models(small, arms, seed=2, n_weathers=3)
    for arm, model in zip(arms, together):
        alone = estimate_model(small, arm, seed=2, n_weathers=3)
        for name in ("p", "r", "q"):
            np.testing.assert_array_equal(getattr(model, name), getattr(alone, name))
    assert together[0].p is together[1].p


def test_the_compiled_transition_model_is_the_numpy_one_bit_for_bit(buoy):
    from replicate import planning

    arms = [Arm.make("R6"), Arm.make("R7"), Arm.make("R2"), Arm.make("R6", {"rho": [0.9, 0.5, 0.2, 0.1]})]
    arms.append(Arm.make(soc_squared))  # a student's, compiled too
    nodes = [
        Buoy(days=4, cache_dir=buoy.cache_dir),
        Buoy(days=4, n_battery_bins=5, capacity_ah=3.2, cache_dir=buoy.cache_dir),
        Buoy(days=4, n_battery_bins=6, day_night_state=True, cache_dir=buoy.cache_dir),
    ]
    for node in nodes:
        env = node.sample_environment(4, np.arange(10**6, 10**6 + 5))
        soc = (np.arange(node.n_battery_bins)[:, None] + (np.arange(3) + 0.5)[None, :] / 3) / node.n_battery_bins
        p, rewards = planning._estimate_compiled(node, arms, env, soc)
        p_ref, rewards_ref = planning._estimate_numpy(node, arms, env, soc, 5)
        np.testing.assert_array_equal(p, p_ref, strict=True)
        for r, r_ref in zip(rewards, rewards_ref):
            np.testing.assert_array_equal(r, r_ref, strict=True)


def test_without_numba_the_engine_runs_its_numpy_path(monkeypatch):
    import importlib.util
    import sys

    monkeypatch.setitem(sys.modules, "numba", None)  # import numba now fails
    spec = importlib.util.find_spec("replicate.compiled")
    fresh = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fresh)
    assert not fresh.AVAILABLE
    monkeypatch.setattr(compiled, "AVAILABLE", False)
    a = simulate(BodyNode(), ["R1"], QLearning(), seed=5, n_seeds=5, engine="compiled", record="all")
    b = simulate(BodyNode(), ["R1"], QLearning(), seed=5, n_seeds=5, engine="numpy", record="all")
    assert_identical(a, b)


def test_an_unknown_engine_is_a_config_error():
    from replicate.errors import ConfigError

    with pytest.raises(ConfigError, match="engine"):
        simulate(BodyNode(), ["R1"], QLearning(), seed=0, n_seeds=1, engine="fast")


def test_the_last_environment_is_reused_only_for_the_same_node_seed_and_runs():
    from replicate import seeding

    node, runs = BodyNode(), np.arange(5)
    env = seeding.sampled_environment(node, 3, runs)
    assert seeding.sampled_environment(node, 3, runs.copy()) is env
    other = seeding.sampled_environment(node, 4, runs)
    assert other is not env and not np.array_equal(other.fm_hz, env.fm_hz)
    again = seeding.sampled_environment(BodyNode(voltage_v=3.0), 4, runs)
    assert again is not other and np.array_equal(again.fm_hz, other.fm_hz)  # same draws, another harvest
    np.testing.assert_array_equal(
        seeding.sampled_environment(node, 3, runs).fm_hz, node.sample_environment(3, runs).fm_hz
    )
