"""The engine's fused path: whole runs with one of the paper's own rewards in one compiled call.

The per-decision path (:func:`replicate.engine.simulate`'s loop) calls into numpy or numba a
dozen times per decision for the whole batch, and evaluates each reward as a numpy function:
that is what lets a student's reward run unchanged. For the paper's own rewards the whole run
can be compiled instead: :func:`replicate.compiled.body_runs` and
:func:`replicate.compiled.buoy_runs` run each run's every decision (act, the node's step, the
reward, the update, the records) in one call, run by run, with the same floating-point
operations in the same order, so the numbers are bit-identical to both other paths
(``tests/test_engine_paths.py``).

Which rewards: R1-R7 of :mod:`replicate.rewards`, the registry's own functions (a function
registered under one of their names with ``overwrite=True`` is a student's and takes the
per-decision path, as does every reward of a batch that also holds a student's reward when
the batch is split: the paper's arms run whole, the others decision by decision, and the
blocks are put back in order). R5's ``cos`` is the C library's on both paths (numpy's float64
``cos`` calls it; the tests check the two bit for bit on many runs).

When a run gives a value outside [-1, 1] beyond rounding (unless clipping is on) or a value
that is not finite, :func:`simulate_runs` returns None and the engine runs the per-decision
path, which stops with its one-line error naming the reward and the decision.
"""

from __future__ import annotations

import numpy as np

from replicate import paper, progress, rewards, seeding
from replicate.agent import BatchedQAgent, ExplorationDraws
from replicate.errors import RewardError

#: Runs per kernel call: the sub-step logs of one call are buffered densely ((runs, T, k)
#: floats each) before the engine keeps only what it keeps (sparse logs where they differ).
CHUNK_RUNS = 1024


def available(node) -> bool:
    """Whether ``node`` has whole-run kernels (the body node and the buoy) and numba is there."""
    from replicate import compile_cost

    return hasattr(node, "runs_compiled") and compile_cost.available()


def _scaled(node, reading) -> tuple[float, float]:
    """(1 if B_r(t) - B_r(t-1) is scaled else 0, the scale), as :func:`rewards.battery_difference`."""
    return (0.0 if reading == "capacity_fraction" else 1.0), node.capacity_mah / node.max_step_drain_mah


def reward_code(node, arm) -> tuple[int, np.ndarray] | None:
    """(code, parameters) of :func:`replicate.compiled.paper_reward` for ``arm`` on ``node``, or
    None when the arm takes the per-decision path (a student's reward, or a reward the node
    cannot give its quantities)."""
    from replicate import compiled

    fn = arm.reward.fn
    if fn not in (rewards.r1, rewards.r2, rewards.r3, rewards.r4, rewards.r5, rewards.r6, rewards.r7):
        return None
    try:
        p = arm.reward.parameter_values(node.step_quantities, arm.params)
    except RewardError:  # the per-decision path says what is missing, in its words
        return None
    rp = np.zeros(8)
    if fn is rewards.r1:
        rp[:4] = (p["beta"], 1 - p["beta"], *_scaled(node, p["delta_b_reading"]))
        return compiled.R1, rp
    if fn is rewards.r2:
        rp[:2] = (p["beta"], 1 - p["beta"])
        return compiled.R2, rp
    if fn is rewards.r3:
        rp[:2] = _scaled(node, p["delta_b_reading"])
        return compiled.R3, rp
    if fn is rewards.r4:
        return compiled.R4, rp
    if fn is rewards.r5:
        reading = rewards.R5_READINGS.index(p["r5_reading"])
        rp[:4] = (reading, node.max_step_drain_mah, *_scaled(node, p["delta_b_reading"]))
        return compiled.R5, rp
    if fn is rewards.r6:
        rp[:4] = np.asarray(p["rho"], dtype=float)
        rp[4:7] = paper.R6_BANDS
        return compiled.R6, rp
    return compiled.R7, rp


def needs_reference(checks) -> bool:
    """Whether the raw reward values a kernel saw, ``checks`` = (min, max, non-finite count),
    hold one the per-decision path stops on (not finite, or outside [-1, 1] beyond rounding
    while clipping is off): it must then run instead, to say what went wrong."""
    low, high, bad = checks
    if bad > 0:
        return True
    return rewards.leaves_range(low, high)


def simulate_runs(node, arms, codes, agent, seed, runs, fix_environment, fields, log_keys, record_policy, small_int):
    """The runs of :func:`replicate.engine.simulate` for ``arms`` (every one with a code) on the
    fused path.

    Arguments are the engine's, parsed: ``fields``, ``log_keys`` (names among the node's
    :meth:`compiled_logs`) and ``record_policy`` as its ``_what_to_record`` gives them.

    Returns:
        None when a reward value asks for the per-decision path's error (see the module
        docstring); else ``(env, rows, recorded, logs, q, visits)``: ``recorded`` maps the
        names among ``state, action, charge, reward, epsilon, policy`` to their arrays (the
        action always, when a sparse log needs it), ``logs`` each log to its (B, T, ...)
        array or, for a sparse log, to ``(value per action, where, values)``.
    """
    T, S, A = node.n_steps, node.n_states, node.n_actions
    n_seeds = runs.size
    env_runs, explore_runs = seeding.run_indices(runs, fix_environment)
    env = seeding.sampled_environment(node, seed, env_runs)
    draws = ExplorationDraws.draw(seed, explore_runs, T, A)
    n_arms = len(arms)
    B = n_arms * n_seeds
    rows = np.tile(np.arange(n_seeds), n_arms)
    learner = BatchedQAgent(agent, B, S, A)
    charge0 = node.battery.initial_charge(B)

    log_tails = node.compiled_logs()
    by_action = node.sparse_logs() if hasattr(node, "sparse_logs") else {}
    sparse = [k for k in log_keys if k in by_action]

    def out(shape, dtype, wanted):  # an array the kernel fills, or an empty one it leaves
        return np.empty(shape if wanted else (0,) * len(shape), dtype=dtype)

    keep_action = "action" in fields or bool(sparse)
    state = out((B, T), small_int(S), "state" in fields)
    action = out((B, T), small_int(A), keep_action)
    charge = out((B, T + 1), float, "charge" in fields)
    if charge.size:
        charge[:, 0] = charge0
    reward = out((B, T), float, "reward" in fields)
    eps = out((B, T), float, "epsilon" in fields)
    policy = out((B, T, S), np.uint32, record_policy)
    wanted = [
        "state" in fields,
        keep_action,
        "charge" in fields,
        "reward" in fields,
        "epsilon" in fields,
        record_policy,
    ]
    dense = {k: np.empty((B, T) + log_tails[k]) for k in log_keys if k not in by_action}
    found = {k: ([], []) for k in sparse}  # flat indices into (B, T, k), their values
    prepared = node.prepare_runs(env)
    checks = np.array([np.inf, -np.inf, 0.0])
    spans = [
        (i, b0, min(b0 + CHUNK_RUNS, (i + 1) * n_seeds))
        for i in range(n_arms)
        for b0 in range(i * n_seeds, (i + 1) * n_seeds, CHUNK_RUNS)
    ]
    chunk = min(CHUNK_RUNS, n_seeds)
    buffers = {k: out((chunk, T) + tail, float, k in log_keys) for k, tail in log_tails.items()}
    outputs = (state, action, charge, reward, eps, policy)
    short = np.zeros(chunk, dtype=np.int8)
    # what every run kernel takes, in its order, from the exploration draws to the record flags
    agent_args = (draws.explore_u, draws.random_action, draws.tie_u)
    agent_args += tuple(float(getattr(agent, k)) for k in ("epsilon_min", "epsilon_max", "k", "zeta", "gamma"))
    record = np.array(wanted)
    for i, b0, b1 in progress.iterate(spans, desc=f"{n_arms} x {n_seeds} runs (compiled runs)"):
        logs = {k: v[: b1 - b0] for k, v in buffers.items()}
        code, rp = codes[i]
        short[:] = 0
        learning = (*agent_args, code, rp, learner.q, learner.visits, learner.seen, charge0, record)
        node.runs_compiled(prepared, rows, b0, b1, learning, outputs, logs, short[: b1 - b0], checks)
        ran_short = np.flatnonzero(short[: b1 - b0])  # a sparse log differs only in the runs that ran short
        for k in log_keys:
            if k in dense:
                dense[k][b0:b1] = logs[k]
                continue
            some = logs[k][ran_short]
            per_run = int(np.prod(some.shape[1:]))
            flat = np.flatnonzero(some != np.asarray(by_action[k], dtype=float)[action[b0 + ran_short]][..., None])
            run, within = np.divmod(flat, per_run)
            found[k][0].append((b0 + ran_short[run]) * per_run + within)
            found[k][1].append(some.reshape(-1)[flat])
    if needs_reference(checks):
        return None
    logs = {}
    for k in log_keys:
        if k in dense:
            logs[k] = dense[k]
        else:
            where, values = found[k]
            logs[k] = (np.asarray(by_action[k], dtype=float), np.concatenate(where), np.concatenate(values))
    names = ("state", "action", "charge", "reward", "epsilon", "policy")
    recorded = {name: array for name, array, kept in zip(names, outputs, wanted) if kept}
    return env, rows, recorded, logs, learner.q, learner.visits
