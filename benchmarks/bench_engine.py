"""Speed of the batched engine against a plain per-seed Gymnasium loop, same model and seeds.

    .venv/bin/python benchmarks/bench_engine.py            # full run (a few minutes)
    .venv/bin/python benchmarks/bench_engine.py --quick    # under a minute

For each case study (body node, reward R1 with beta 0.3; buoy, reward R7) it compares

* the engine: ``simulate(node, [arm], QLearning(), seed=0, n_seeds=n)``, all n runs at once;
* the loop a user would write: one ``gym.make(id)`` env, then for each seed k ``reset(seed=k)``
  and the same tabular agent (``BatchedQAgent`` with a batch of 1 and
  ``ExplorationDraws.draw(0, [k], ...)``) stepping through the episode in Python.

Time is wall time (``time.perf_counter``): the engine's best of ``--repeat``; the loop, one
pass over min(n, ``--loop-max``) seeds, extrapolated linearly to n (marked ``*``). Peak memory
is the ``tracemalloc`` peak (MiB, numpy's buffers included) in a separate, untimed pass: the
engine at every n, the loop over min(n, ``--mem-seeds``) seeds plus the (n - m) x T action
rows it would still keep (marked ``*`` when extrapolated). The loop's actions are asserted
equal to the engine's rows for every looped seed. Then the engine's growth with the
deployment length (``--days-seeds`` seeds). The last line is ``speedup_at_1000_seeds: X``,
loop time / engine time at 1000 seeds for the buoy.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import tempfile
import time
import tracemalloc
from pathlib import Path

import gymnasium as gym
import numpy as np

import replicate.envs  # noqa: F401  (registers the environment ids)
from replicate.agent import BatchedQAgent, ExplorationDraws, QLearning
from replicate.engine import simulate
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy

REPO = Path(__file__).resolve().parents[1]
MIB = 2.0**20
SEED = 0  # the experiment seed of both front ends

CASES = {
    "body_node": dict(
        title="body node, R1 (beta 0.3)",
        env_id="replicate/BodyNode-v0",
        env_kwargs=dict(reward="R1", reward_params={"beta": 0.3}),
        days_full=(7, 14, 28),
        days_quick=(7, 14),
        node=lambda days, cache: BodyNode(days=days),
    ),
    "buoy": dict(
        title="buoy, R7",
        env_id="replicate/Buoy-v0",
        env_kwargs=dict(reward="R7"),
        days_full=(7, 21, 42),
        days_quick=(7, 21),
        node=lambda days, cache: Buoy(days=days, cache_dir=cache),
    ),
}


# --- the two front ends ---------------------------------------------------------------------
def run_engine(node, arm, n: int):
    import replicate.seeding as seeding

    getattr(seeding, "_LAST_ENVIRONMENT", {}).clear()  # every timed call samples its environment
    return simulate(node, [arm], QLearning(), seed=SEED, n_seeds=n)


def run_loop(env, seeds, on_seed=None) -> np.ndarray:
    """The plain loop: one episode per seed through the Gymnasium API; returns the actions."""
    node = env.unwrapped.node
    T, S, A = node.n_steps, node.n_states, node.n_actions
    params = QLearning()
    actions = np.empty((len(seeds), T), dtype=np.int64)
    for i, k in enumerate(seeds):
        agent = BatchedQAgent(params, 1, S, A)
        draws = ExplorationDraws.draw(SEED, [k], T, A)
        state, _ = env.reset(seed=int(k))
        truncated, t = False, 0
        while not truncated:
            action, _ = agent.act(
                np.array([state]), draws.explore_u[:, t], draws.random_action[:, t], draws.tie_u[:, t]
            )
            next_state, reward, _, truncated, _ = env.step(int(action[0]))
            agent.update(np.array([state]), action, np.array([reward]), np.array([next_state]))
            actions[i, t] = action[0]
            state, t = next_state, t + 1
        assert t == T, (t, T)
        if on_seed is not None:
            on_seed(i)
    return actions


# --- measurements ---------------------------------------------------------------------------
def best_seconds(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        gc.collect()
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
        del result
    return best


def peak_mib(fn) -> float:
    gc.collect()
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        result = fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    del result
    return peak / MIB


def timed_loop(env, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Run the loop on seeds 0 .. m-1 once; cumulative[i] = seconds after seed i."""
    cumulative = np.empty(m)
    start = time.perf_counter()

    def tick(i):
        cumulative[i] = time.perf_counter() - start

    gc.collect()
    actions = run_loop(env, range(m), tick)
    return cumulative, actions


def rate(n: int, steps: int, seconds: float) -> str:
    return f"{n * steps / seconds:,.0f}"


# --- one case study -------------------------------------------------------------------------
def bench_case(name: str, args, cache: str) -> float:
    case = CASES[name]
    kwargs = dict(case["env_kwargs"], **({"cache_dir": cache} if name == "buoy" else {}))
    env = gym.make(case["env_id"], **kwargs)
    node, arm = env.unwrapped.node, env.unwrapped.arm  # the engine gets the env's own model
    T = node.n_steps
    print(
        f"\n== {case['title']}: {T} decisions per seed ({node.days:g} days), {node.n_states} states, "
        f"{node.n_actions} actions =="
    )

    # warm-up (imports, first-call paths, the solar trace cache), not timed
    run_engine(node, arm, 2)
    run_loop(env, [0])

    m = min(max(args.seeds), args.loop_max)
    cumulative, loop_actions = timed_loop(env, m)
    reference = run_engine(node, arm, m).action
    assert np.array_equal(loop_actions, reference), "the loop's actions differ from the engine's rows"
    assert np.array_equal(loop_actions[m - 1], reference[m - 1])
    print(f"verified: loop actions == engine rows for all {m} looped seeds (0..{m - 1})")
    del reference

    rows, speedups = [], {}
    for n in args.seeds:
        repeat = args.repeat if n * T <= 2_000_000 else 1
        e_s = best_seconds(lambda: run_engine(node, arm, n), repeat)
        e_mib = peak_mib(lambda: run_engine(node, arm, n))
        k = min(n, m)
        l_s = cumulative[k - 1] * n / k
        l_ext = k < n
        mm = min(n, args.mem_seeds)
        l_mib = peak_mib(lambda: run_loop(env, range(mm))) + (n - mm) * T * 8 / MIB
        speedups[n] = l_s / e_s
        rows.append((n, e_s, rate(n, T, e_s), e_mib, l_s, l_ext, rate(n, T, l_s), l_mib, mm < n, l_s / e_s))

    base = rows[0][1]
    print(
        f"{'seeds':>6} | {'engine s':>9} {'decisions/s':>12} {'peak MiB':>9} {'x t(1)':>7} | "
        f"{'loop s':>9} {'decisions/s':>12} {'peak MiB':>9} | {'speedup':>8}"
    )
    for n, e_s, e_r, e_mib, l_s, l_ext, l_r, l_mib, m_ext, sp in rows:
        star, mstar = ("*" if l_ext else " "), ("*" if m_ext else " ")
        print(
            f"{n:>6} | {e_s:>9.3f} {e_r:>12} {e_mib:>9.1f} {e_s / base:>7.1f} | "
            f"{l_s:>8.2f}{star} {l_r:>12} {l_mib:>8.1f}{mstar} | {sp:>8.1f}"
        )
    print(
        f"* loop time extrapolated linearly from the first {m} seeds (measured {cumulative[-1]:.2f} s, "
        f"{cumulative[-1] / m * 1e3:.1f} ms per seed); loop peak memory measured on "
        f"{min(max(args.seeds), args.mem_seeds)} seeds plus the kept action rows"
    )

    days = case["days_quick"] if args.quick else case["days_full"]
    print(f"\nengine growth with deployment length ({args.days_seeds} seeds):")
    print(f"{'days':>5} {'decisions':>10} {'engine s':>9} {'decisions/s':>12} {'peak MiB':>9} {'x t(first)':>10}")
    first = None
    for d in days:
        dnode = case["node"](d, cache)
        run_engine(dnode, arm, 1)  # warm-up: the buoy's solar trace for this window
        s = best_seconds(lambda: run_engine(dnode, arm, args.days_seeds), args.repeat)
        mib = peak_mib(lambda: run_engine(dnode, arm, args.days_seeds))
        first = first or s
        print(
            f"{d:>5} {dnode.n_steps:>10} {s:>9.3f} {rate(args.days_seeds, dnode.n_steps, s):>12} {mib:>9.1f} "
            f"{s / first:>10.2f}"
        )
    env.close()
    return speedups[1000]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer points: under a minute")
    parser.add_argument("--seeds", type=int, nargs="+", help="seed counts (default 1 100 1000 10000; quick 1 100 1000)")
    parser.add_argument("--loop-max", type=int, help="seeds the loop really runs, L (default 1000; quick 20)")
    parser.add_argument("--mem-seeds", type=int, default=5, help="seeds of the loop's memory pass (default 5)")
    parser.add_argument(
        "--repeat", type=int, help="engine timings: best of this many (default 3; quick 2; 1 above 2e6 decisions)"
    )
    parser.add_argument("--days-seeds", type=int, default=100, help="seeds of the days growth table (100)")
    parser.add_argument(
        "--cache-dir",
        default=str(REPO / "data" / "cache" / "solar"),
        help="solar trace cache (default data/cache/solar, gitignored); 'tmp' for a temp dir",
    )
    parser.add_argument("--case", choices=list(CASES), nargs="+", default=list(CASES))
    args = parser.parse_args()
    args.seeds = sorted(set(args.seeds or ([1, 100, 1000] if args.quick else [1, 100, 1000, 10000])) | {1000})
    args.loop_max = args.loop_max or (20 if args.quick else 1000)
    args.repeat = args.repeat or (2 if args.quick else 3)

    start = time.perf_counter()
    print(
        f"bench_engine: {'quick' if args.quick else 'full'} run, {os.cpu_count()} cores, "
        f"python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}"
    )
    print(f"seeds {args.seeds}, loop runs at most {args.loop_max} seeds, engine best of {args.repeat}")
    with tempfile.TemporaryDirectory() as tmp:
        cache = tmp if args.cache_dir == "tmp" else args.cache_dir
        speedups = {name: bench_case(name, args, cache) for name in args.case}
    print(f"\ntotal wall time {time.perf_counter() - start:.1f} s")
    if "buoy" in speedups:
        print(f"speedup_at_1000_seeds: {speedups['buoy']:.1f}")


if __name__ == "__main__":
    main()
