"""The batched engine against a compiled reference loop, per (seed x reward x decision), and
the body node's peak memory.

    .venv/bin/python benchmarks/bench_speed.py                  # 1000 and 10000 seeds
    .venv/bin/python benchmarks/bench_speed.py --seeds 1000 --repeat 3 --no-memory

Work: the body node (504 decisions), rewards R1-R5 with the paper's parameters (beta 0.3),
``QLearning()``, experiment seed 0, seeds 0 .. n-1: 5 n runs.

* engine: ``simulate(node, R1-R5, QLearning(), seed=0, n_seeds=n, engine=...)`` as a whole,
  for each path the installed package has (``compiled``, ``numpy``; code without ``engine=``
  is timed as ``default``). ``setup`` is the part both the engine and the reference share:
  sampling the environment and the exploration draws from each run's own streams.
* reference: one numba function doing the same work run by run (act, the two 10-min battery
  sub-steps, R1-R5 written out, update), on the environment and draws of ``setup``. Its
  actions are checked against the engine's for every run and reward.

ns per (seed x reward x decision) = seconds / (n x 5 x 504), seconds of CPU time
(``time.process_time``: everything here runs on one thread, and on a shared machine CPU time
is what stays comparable; on an idle machine it equals the wall time). The engine's ``loop`` time is its
total minus ``setup``. Timings are the best of ``--repeat`` (one at 10000 seeds), interleaved.
Peak memory is the ``tracemalloc`` peak of one ``simulate`` call at ``--memory-seeds`` (10000)
seeds, beside :func:`replicate.engine.estimate_memory_bytes` where the package has it. The
last line is ``ratio_to_compiled_at_10000_seeds: X``: engine loop / reference loop.
"""

from __future__ import annotations

import argparse
import gc
import inspect
import math
import os
import time
import tracemalloc

import numpy as np
from numba import njit

import replicate.engine as engine_module
from replicate.agent import ExplorationDraws, QLearning
from replicate.engine import simulate
from replicate.models.body_node import BodyNode

REWARDS = ["R1", "R2", "R3", "R4", "R5"]
GIB = 2.0**30


@njit(cache=True)
def reference_loop(
    harvest,
    fm,
    explore_u,
    random_action,
    tie_u,
    currents,
    periods,
    capacity,
    max_drain,
    fm_max,
    thresholds,
    gamma,
    zeta,
    eps_min,
    eps_max,
    k_eps,
    beta,
    actions_out,
):
    """Every run of every reward, one after the other: the engine's work written as loops."""
    n_runs, n_steps = explore_u.shape
    n_actions = currents.shape[0]
    n_states = 3
    k = 2
    dt_h = 10 / 60
    min_period = periods.min()
    for reward_id in range(5):
        for run in range(n_runs):
            q = np.zeros((n_states, n_actions))
            visits = np.zeros((n_states, n_actions), dtype=np.int64)
            seen = np.zeros(n_states, dtype=np.bool_)
            n_seen = 0
            c = capacity
            f = fm[run, 0]
            state = 0 if f <= thresholds[0] else (1 if f <= thresholds[1] else 2)
            for t in range(n_steps):
                if not seen[state]:
                    seen[state] = True
                    n_seen += 1
                e = eps_min + k_eps * (n_states - n_seen) / n_states
                if eps_max < e:
                    e = eps_max
                if explore_u[run, t] <= e:
                    a = random_action[run, t]
                else:
                    best = q[state, 0]
                    for j in range(1, n_actions):
                        if q[state, j] > best:
                            best = q[state, j]
                    count = 0
                    for j in range(n_actions):
                        if q[state, j] == best:
                            count += 1
                    pick = min(int(tie_u[run, t] * count), count - 1)
                    rank = 0
                    a = 0
                    for j in range(n_actions):
                        if q[state, j] == best:
                            if rank == pick:
                                a = j
                                break
                            rank += 1
                actions_out[reward_id, run, t] = a
                load = currents[a] * dt_h
                before = c
                consumed = 0.0
                harvested = 0.0
                for j in range(k):
                    h = harvest[run, t * k + j]
                    raw = c + h
                    stored = raw if raw < capacity else capacity
                    d = load if load < stored else stored
                    c = stored - d
                    consumed = consumed + d
                    harvested = harvested + h
                perf = min_period / periods[a] * (consumed / (currents[a] * dt_h * k))
                b0, b1 = before / capacity, c / capacity
                delta = (b1 - b0) * (capacity / max_drain)
                f = fm[run, t * k]
                if reward_id == 0:
                    r = beta * perf + (1 - beta) * delta
                elif reward_id == 1:
                    r = beta * perf + (1 - beta) * b1
                elif reward_id == 2:
                    r = delta
                elif reward_id == 3:
                    r = perf * b1
                else:
                    r = math.cos((min(f / fm_max, 1.0) - consumed / max_drain) / 2)
                r = min(max(r, -1.0), 1.0)
                f2 = fm[run, (t + 1) * k]
                next_state = 0 if f2 <= thresholds[0] else (1 if f2 <= thresholds[1] else 2)
                visits[state, a] += 1
                alpha = zeta / visits[state, a]
                best = q[next_state, 0]
                for j in range(1, n_actions):
                    if q[next_state, j] > best:
                        best = q[next_state, j]
                q[state, a] = q[state, a] + alpha * (r + gamma * best - q[state, a])
                state = next_state


def setup(node, n):
    env = node.sample_environment(0, np.arange(n))
    draws = ExplorationDraws.draw(0, np.arange(n), node.n_steps, node.n_actions)
    return env, draws


def run_reference(node, env, draws):
    p = QLearning()
    out = np.empty((5, len(draws.explore_u), node.n_steps), dtype=np.int64)
    reference_loop(
        env.harvest_mah,
        env.fm_hz,
        draws.explore_u,
        draws.random_action,
        draws.tie_u,
        np.asarray(node.action_current_ma),
        np.asarray(node.action_period_min),
        node.capacity_mah,
        node.max_step_drain_mah,
        node.fm_max_hz,
        np.asarray(node.fm_thresholds_hz),
        p.gamma,
        p.zeta,
        p.epsilon_min,
        p.epsilon_max,
        p.k,
        0.3,
        out,
    )
    return out


def engine_paths() -> list[str]:
    if "engine" in inspect.signature(simulate).parameters:
        return ["compiled", "numpy"]
    return ["default"]


def run_engine(node, n, path):
    forget_environment()
    kwargs = {} if path == "default" else {"engine": path}
    return simulate(node, REWARDS, QLearning(), seed=0, n_seeds=n, **kwargs)


def forget_environment():
    """Every timed call samples its environment: the engine keeps the last one it sampled
    (``replicate.seeding.sampled_environment``), which a repeated call would otherwise reuse."""
    import replicate.seeding as seeding

    getattr(seeding, "_LAST_ENVIRONMENT", {}).clear()


def seconds(fn) -> float:
    gc.collect()
    start = time.process_time()
    fn()
    return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--memory-seeds", type=int, default=10000)
    parser.add_argument("--no-memory", action="store_true")
    parser.add_argument("--paths", nargs="+", help="engine paths to time (default: all the package has)")
    args = parser.parse_args()
    node = BodyNode()
    paths = args.paths or engine_paths()
    print(
        f"bench_speed: {os.cpu_count()} cores, numpy {np.__version__}, engine paths {paths}, "
        f"package at {os.path.dirname(engine_module.__file__)}"
    )
    env, draws = setup(node, 2)  # warm-up: compile (or load the cache), first calls
    run_reference(node, env, draws)
    for path in paths:
        run_engine(node, 2, path)

    ratio = {}
    for n in args.seeds:
        work = n * len(REWARDS) * node.n_steps
        repeat = args.repeat if n <= 2000 else 1
        best = {name: math.inf for name in ["setup", "reference"] + paths}
        for _ in range(repeat):  # interleaved, so a busy moment hits every contender
            start = time.process_time()
            env, draws = setup(node, n)
            best["setup"] = min(best["setup"], time.process_time() - start)
            best["reference"] = min(
                best["reference"], seconds(lambda env=env, draws=draws: run_reference(node, env, draws))
            )
            for path in paths:
                best[path] = min(best[path], seconds(lambda: run_engine(node, n, path)))
        actions = run_reference(node, env, draws)
        sim = run_engine(node, n, paths[0])
        same = [bool(np.array_equal(actions[i], sim.action[sim.arm_slice(i)])) for i in range(len(REWARDS))]
        del sim, env, draws, actions
        ns = {name: s / work * 1e9 for name, s in best.items()}
        print(f"\n{n} seeds x {len(REWARDS)} rewards x {node.n_steps} decisions ({work:,}), best of {repeat}:")
        print(f"  setup (environment + draws, shared):    {best['setup']:8.3f} s  {ns['setup']:7.1f} ns")
        print(
            f"  reference compiled loop:                {best['reference']:8.3f} s  {ns['reference']:7.1f} ns"
            f"   actions equal to the engine's per reward: {same}"
        )
        for path in paths:
            loop = best[path] - best["setup"]
            print(
                f"  engine {path:>9} (whole simulate):      {best[path]:8.3f} s  {ns[path]:7.1f} ns   "
                f"loop {loop / work * 1e9:7.1f} ns = {loop / best['reference']:5.2f} x reference"
            )
        ratio[n] = (best[paths[0]] - best["setup"]) / best["reference"]

    if not args.no_memory:
        n = args.memory_seeds
        gc.collect()
        tracemalloc.start()
        try:
            sim = run_engine(node, n, paths[0])
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        del sim
        line = f"\npeak memory, body node, {n} seeds x R1-R5 ({paths[0]}): {peak / GIB:.3f} GiB (tracemalloc)"
        if hasattr(engine_module, "estimate_memory_bytes"):
            line += f"; estimate_memory_bytes: {engine_module.estimate_memory_bytes(node, 5, n) / GIB:.3f} GiB"
        print(line)
    if 10000 in ratio:
        print(f"ratio_to_compiled_at_10000_seeds: {ratio[10000]:.2f}")


if __name__ == "__main__":
    main()
