"""The batched simulation: many runs of tabular Q-learning on one node, as arrays.

The batch is ``arms x seeds``: an *arm* is one reward with its parameters, and every arm sees
the same environment and exploration draws for a given run index (common random numbers), so
rewards are compared on paired runs. Each run's draws come from its own streams (see
:mod:`replicate.seeding`), so a run's result does not depend on the batch it shares.

A node provides ``n_states``, ``n_actions``, ``n_steps``, ``battery``, ``step_quantities``,
``sample_environment(seed, runs)``, ``observe(env, t, charge, rows)`` and
``step(env, t, action, charge, rows) -> (charge, quantities, log)``; see
:class:`replicate.models.body_node.BodyNode`. Optionally ``default_log`` (the logs kept unless
others are asked for), ``sparse_logs()`` (logs stored only where they differ from a value per
action) and a whole-run kernel (``prepare_runs``, see :mod:`replicate.fused`).

Two engines: ``engine="numpy"`` is the readable reference below (:func:`_simulate_numpy`);
``engine="compiled"`` runs every run whole in numba (:mod:`replicate.fused`), each reward
compiled from the same numpy function, with the reference's numbers. The default,
``engine="auto"``, is the compiled path except for small batches, which run on numpy until a
process's batches add up to :data:`AUTO_MIN_DECISIONS` decisions x runs: numpy runs them
sooner than numba loads (:func:`replicate.compile_cost.pays`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from replicate import progress, seeding
from replicate.agent import BatchedQAgent, ExplorationDraws, QLearning
from replicate.errors import ConfigError, RewardError, check_int
from replicate.models.quantities import sample_quantities  # noqa: F401  (public here: engine.sample_quantities)
from replicate.rewards import Reward, _check_value, get_reward


@dataclass(frozen=True)
class Arm:
    """One reward configuration of an experiment.

    Args:
        label: name in tables and figures (e.g. ``R1`` or ``R1 beta=0.7``).
        reward: the Reward.
        params: the parameters passed to it (``beta``, ``rho``, readings ...).
    """

    label: str
    reward: Reward
    params: dict = field(default_factory=dict)

    @classmethod
    def make(cls, spec, params=None, label=None) -> Arm:
        reward = get_reward(spec)
        params = dict(params or {})
        if reward.validate is not None:
            reward.validate(params)
        return cls(label or reward.name, reward, params)


@dataclass
class Simulation:
    """Result of :func:`simulate`. Batch axis first, ``arm * n_seeds + seed_row``.

    Attributes:
        arms, n_seeds, seed: what was run.
        env: the sampled environment (one row per seed).
        rows: environment row of each batch element, shape (B,).
        state, action: shape (B, T), the smallest integer type that holds them.
        reward: clipped rewards, shape (B, T) (only if recorded: ``record`` names it).
        epsilon: exploration probability used, shape (B, T) (only if recorded).
        charge: charge before each step and after the last, shape (B, T + 1).
        log: the node's per-step logs that were recorded, each of shape (B, T, ...); the body
            node's sub-step logs are :class:`SparseLog` (arrays on indexing).
        policy: the greedy actions per state after each step as a bit set (bit a set when
            action a maximises Q(s, .), so ties are kept), shape (B, T, S), if recorded;
            decode with :func:`greedy_sets`.
        q, visits: the agents' final tables, shape (B, S, A).

    A field that was not recorded is None.
    """

    arms: list
    n_seeds: int
    seed: int
    env: object
    rows: np.ndarray
    state: np.ndarray | None
    action: np.ndarray | None
    reward: np.ndarray | None
    epsilon: np.ndarray | None
    charge: np.ndarray | None
    log: dict
    policy: np.ndarray | None
    q: np.ndarray
    visits: np.ndarray

    def arm_slice(self, i: int) -> slice:
        return slice(i * self.n_seeds, (i + 1) * self.n_seeds)


#: The engines: the whole-run kernels, the numpy reference, or "auto": compiled where it pays.
ENGINES = ("auto", "compiled", "numpy")
#: Decisions x runs from which the compiled path is faster even counting numba's one-time load.
AUTO_MIN_DECISIONS = 500_000
#: What :func:`simulate` can record besides the node's logs; the first three by default.
FIELDS = ("state", "action", "charge", "reward", "epsilon")


class SparseLog:
    """A per-sub-step log of shape (B, T, k) stored as what it is at almost every sub-step,
    a value per action (the body node's ``sparse_logs``: delivered = the action's load,
    unmet = 0), plus the sub-steps where it differs (the battery ran short).

    Indexing (``log[sl]``) or :func:`numpy.asarray` gives the dense array, the same numbers
    a dense log would hold; a slice of the batch axis builds only those rows.
    """

    def __init__(self, by_action, action, n_substeps: int, where, values):
        self.by_action, self.action, self.k = by_action, action, n_substeps
        self.where, self.values = where, values  #: flat indices into (B, T, k), their values
        self.shape = action.shape + (n_substeps,)
        self.dtype = np.dtype(float)
        self.ndim = 3

    def __len__(self) -> int:
        return self.shape[0]

    def _rows(self, start: int, stop: int) -> np.ndarray:
        dense = np.repeat(self.by_action[self.action[start:stop]][:, :, None], self.k, axis=2)
        per_row = self.shape[1] * self.k
        lo, hi = np.searchsorted(self.where, (start * per_row, stop * per_row))
        dense.reshape(-1)[self.where[lo:hi] - start * per_row] = self.values[lo:hi]
        return dense

    def __array__(self, dtype=None, copy=None):
        dense = self._rows(0, self.shape[0])
        return dense if dtype is None else dense.astype(dtype)

    def __getitem__(self, key):
        if isinstance(key, slice) and key.step in (None, 1):
            start, stop, _ = key.indices(self.shape[0])
            return self._rows(start, max(start, stop))
        return np.asarray(self)[key]

    def sum(self, *args, **kwargs):
        return np.asarray(self).sum(*args, **kwargs)


def _small_int(n: int):
    return np.int8 if n <= 127 else np.int16 if n <= 32767 else np.int64


def _what_to_record(node, record, record_policy: bool) -> tuple[set, list | None, bool]:
    """(fields, log keys or None for all, record_policy) that simulate keeps; see its ``record``."""
    default_log = tuple(getattr(node, "default_log", ()))
    if record is None:
        return set(FIELDS[:3]), list(default_log), record_policy
    if record == "all":
        return set(FIELDS), None, record_policy
    if isinstance(record, str) or not isinstance(record, (list, tuple, set, frozenset)):
        raise ConfigError(
            "record", record, f"None, 'all' or a list of names among {', '.join(FIELDS)}, policy and the node's logs"
        )
    names = [n for n in record if n != "policy"]
    return (
        {n for n in names if n in FIELDS},
        [n for n in names if n not in FIELDS],
        record_policy or "policy" in record,
    )


def simulate(
    node,
    arms,
    agent: QLearning,
    seed: int,
    n_seeds: int | None = None,
    *,
    runs=None,
    fix_environment: bool = False,
    record_policy: bool = False,
    record=None,
    engine: str = "auto",
) -> Simulation:
    """Run every arm on ``n_seeds`` runs of ``node`` with batched Q-learning.

    Per decision t: the agents act, the node steps, each arm's reward (a numpy function of
    the step quantities) is evaluated on its part of the batch, the agents update.

    Args:
        node: a node model (body node or buoy).
        arms: list of :class:`Arm` (or reward specs, run with their default parameters).
        agent: the agent's hyper-parameters.
        seed: the experiment's seed, an integer >= 0.
        n_seeds: number of independent runs per arm: runs 0 .. n_seeds - 1.
        runs: alternatively, the run indices to simulate (run k gives the same numbers
            whichever runs share its batch).
        fix_environment: every run sees run 0's environment; only exploration varies.
        record_policy: keep the greedy policy after every step (for learning times).
        record: what to keep besides the final Q-tables: None (default) keeps state, action,
            charge and the logs the experiments read (``node.default_log``); ``"all"`` keeps
            every field and log; a list keeps exactly the names it gives, among
            :data:`FIELDS` and the node's log keys (e.g. ``("charge", "reward", "wasted_mah")``).
        engine: ``"compiled"`` (numba; the numpy path when numba is missing or cannot compile
            a reward, which a warning names), ``"numpy"`` (the reference) or ``"auto"``
            (compiled, but small batches on numpy until the process's add up to
            :data:`AUTO_MIN_DECISIONS` decisions x runs).

    Raises:
        RewardError: a reward asks for unknown arguments or returns NaN or a wrong shape.
    """
    from replicate import compile_cost, fused
    from replicate.errors import check_choice

    seed = check_int("seed", seed, minimum=0)
    check_choice("engine", engine, ENGINES)
    if runs is None:
        runs = np.arange(check_int("n_seeds", n_seeds, minimum=1))
    runs = np.asarray(runs, dtype=np.int64)
    if runs.ndim != 1 or runs.size == 0 or (runs < 0).any():
        raise ConfigError("runs", runs.tolist(), "a non-empty list of run indices >= 0")
    arms = [a if isinstance(a, Arm) else Arm.make(a) for a in arms]
    fields, log_keys, record_policy = _what_to_record(node, record, record_policy)
    if record_policy and node.n_actions > 32:
        raise ConfigError("record_policy", True, "at most 32 actions")
    if engine == "auto":
        fast = compile_cost.pays(len(arms) * runs.size * node.n_steps, AUTO_MIN_DECISIONS)
    else:
        fast = engine == "compiled" and compile_cost.available()
        if fast:  # numba is loaded now: "auto" takes the compiled path from here
            compile_cost.warm_up()
    parsed = (node, arms, agent, seed, runs, fix_environment, fields, log_keys, record_policy)
    if fast and fused.available(node):
        compiled = [fused.compiled_reward(node, arm) for arm in arms]
        sim = None if None in compiled else _simulate_whole_runs(node, arms, compiled, *parsed[2:])
        if sim is not None:
            return sim
    return _simulate_numpy(*parsed)


def _setup(node, agent, seed, runs, fix_environment, n_arms):
    """What both engines start from: (env, draws, rows, learner, initial charge (B,))."""
    # fix_environment: every run sees run 0's environment (activity schedule or weather)
    env = seeding.sampled_environment(node, seed, np.zeros_like(runs) if fix_environment else runs)
    draws = ExplorationDraws.draw(seed, runs, node.n_steps, node.n_actions)
    B = n_arms * runs.size
    learner = BatchedQAgent(agent, B, node.n_states, node.n_actions)
    return env, draws, np.tile(np.arange(runs.size), n_arms), learner, node.battery.initial_charge(B)


def _outputs(node, B, fields, record_policy, keep_action, charge) -> dict:
    """The recorded (B, T, ...) arrays by name, in the kernels' order; an empty one (same dtype
    and dimensions) for each not recorded (``keep_action``: the action, for a sparse log)."""
    T, S, A = node.n_steps, node.n_states, node.n_actions

    def out(shape, dtype, wanted):
        return np.empty(shape if wanted else (0,) * len(shape), dtype=dtype)

    out = {
        "state": out((B, T), _small_int(S), "state" in fields),
        "action": out((B, T), _small_int(A), keep_action),
        "charge": out((B, T + 1), float, "charge" in fields),
        "reward": out((B, T), float, "reward" in fields),
        "epsilon": out((B, T), float, "epsilon" in fields),
        "policy": out((B, T, S), np.uint32, record_policy),
    }
    if out["charge"].size:
        out["charge"][:, 0] = charge
    return out


def _sparse(by_action, action, n_substeps, found) -> SparseLog:
    """The SparseLog of the (flat indices, values) pieces ``found`` where a log differs."""
    where, values = np.concatenate(found[0]), np.concatenate(found[1])
    order = np.argsort(where, kind="stable")
    return SparseLog(np.asarray(by_action, dtype=float), action, n_substeps, where[order], values[order])


def _logs_of(node, env, log_keys):
    """(log keys, one step's logs) of run 0: the keys to record (all for None) and their shapes.

    Raises:
        ConfigError: a key the node does not log.
    """
    rows = np.zeros(1, dtype=np.int64)
    _, quantities, log = node.step(env, 0, rows, node.battery.initial_charge(1), rows)
    log_keys = list(log) if log_keys is None else log_keys
    unknown = [k for k in log_keys if k not in log]
    if unknown:
        raise ConfigError("record", unknown[0], f"one of {', '.join(FIELDS + tuple(log))}")
    return log_keys, quantities, log


def _simulate_numpy(node, arms, agent, seed, runs, fix_environment, fields, log_keys, record_policy) -> Simulation:
    """:func:`simulate` on numpy, decision by decision over the whole batch: the reference."""
    T, A = node.n_steps, node.n_actions
    n_seeds, n_arms = runs.size, len(arms)
    env, draws, rows, learner, charge = _setup(node, agent, seed, runs, fix_environment, n_arms)
    B = rows.size
    slices = [slice(i * n_seeds, (i + 1) * n_seeds) for i in range(n_arms)]
    # the one step of run 0 tells the rewards' arguments and the logs' shapes
    log_keys, quantities, log = _logs_of(node, env, log_keys)
    evaluators = [arm.reward.evaluator(quantities.keys(), arm.params) for arm in arms]
    takes = [arm.reward.bind(quantities.keys(), arm.params)[0] for arm in arms]
    by_action = {k: np.asarray(v, dtype=float) for k, v in _sparse_logs(node).items() if k in log_keys}
    sparse = {k: ([], []) for k in by_action}  # flat indices into (B, T, k), their values
    out = _outputs(node, B, fields, record_policy, "action" in fields or bool(sparse), charge)
    dense = {k: np.empty((B, T) + np.shape(log[k])[1:], dtype=np.asarray(log[k]).dtype) for k in log_keys}
    dense = {k: v for k, v in dense.items() if k not in sparse}
    bits = (1 << np.arange(A, dtype=np.uint32)).astype(np.uint32)
    reward = np.empty(B)

    state = node.observe(env, 0, charge, rows)
    for t in progress.iterate(range(T), desc=f"{n_arms} x {n_seeds} runs", total=T):
        action, eps = learner.act(state, draws.explore_u[rows, t], draws.random_action[rows, t], draws.tie_u[rows, t])
        charge, quantities, log = node.step(env, t, action, charge, rows)
        for arm, sl, evaluate, taken in zip(arms, slices, evaluators, takes):
            part = {k: (quantities[k][sl] if np.ndim(quantities[k]) else quantities[k]) for k in taken}
            try:
                value = evaluate(part)
            except RewardError as exc:  # raised inside the reward, or out of [-1, 1]: say when
                raise RewardError(f"{exc}, at decision {t} of {T}") from None
            if t == 0:
                _check_value(arm.label, value, (sl.stop - sl.start,), strict_range=False)
            reward[sl] = value
        if not np.isfinite(reward).all():  # one check per decision; name the reward
            for arm, sl in zip(arms, slices):
                _check_value(arm.label, reward[sl], (sl.stop - sl.start,), strict_range=False)
        next_state = node.observe(env, t + 1, charge, rows)
        learner.update(state, action, reward, next_state)
        for name, value in (("state", state), ("action", action), ("reward", reward), ("epsilon", eps)):
            if out[name].size:
                out[name][:, t] = value
        if out["charge"].size:
            out["charge"][:, t + 1] = charge
        if record_policy:
            q = learner.q
            out["policy"][:, t] = ((q == q.max(axis=2, keepdims=True)) * bits).sum(axis=2, dtype=np.uint32)
        for k in dense:
            dense[k][:, t] = log[k]
        for k, (where, values) in sparse.items():
            v = np.asarray(log[k])  # (B, n_sub): kept only where it differs from the action's value
            flat = np.flatnonzero(v != by_action[k][action][:, None])
            b, j = np.divmod(flat, v.shape[1])
            where.append((b * T + t) * v.shape[1] + j)
            values.append(v.reshape(-1)[flat])
        state = next_state

    logs = {
        k: dense[k] if k in dense else _sparse(by_action[k], out["action"], np.shape(log[k])[1], sparse[k])
        for k in log_keys
    }
    return _result(arms, n_seeds, seed, env, rows, out, fields, record_policy, logs, learner.q, learner.visits)


def _result(arms, n_seeds, seed, env, rows, out, fields, record_policy, logs, q, visits) -> Simulation:
    """The Simulation of either engine's arrays ``out`` (:func:`_outputs`): None for each field
    not asked for (the action kept for sparse logs included)."""
    kept = {name: out[name] if name in fields else None for name in FIELDS}
    return Simulation(
        arms, n_seeds, seed, env, rows, kept["state"], kept["action"], kept["reward"], kept["epsilon"],
        kept["charge"], logs, out["policy"] if record_policy else None, q, visits,
    )  # fmt: skip


def _simulate_whole_runs(node, arms, compiled, agent, seed, runs, fix_environment, fields, log_keys, record_policy):
    """:func:`simulate` on the compiled path, in chunks of :data:`replicate.fused.CHUNK_RUNS`
    runs, each arm's reward ``compiled[i]`` as :func:`replicate.fused.compiled_reward` gives it;
    or None when a reward value asks for the numpy path's error (not finite, or outside [-1, 1]
    beyond rounding while clipping is off): the numpy path then runs and says what went wrong."""
    from replicate import fused

    T, n_seeds, n_arms = node.n_steps, runs.size, len(arms)
    env, draws, rows, learner, charge0 = _setup(node, agent, seed, runs, fix_environment, n_arms)
    B = rows.size
    log_keys, _, log = _logs_of(node, env, log_keys)
    log_tails = {k: np.shape(v)[1:] for k, v in log.items()}  # in step's order: the kernel's
    by_action = _sparse_logs(node)
    sparse = [k for k in log_keys if k in by_action]
    outputs = _outputs(node, B, fields, record_policy, "action" in fields or bool(sparse), charge0)
    action = outputs["action"]
    dense = {k: np.empty((B, T) + log_tails[k]) for k in log_keys if k not in by_action}
    found = {k: ([], []) for k in sparse}  # flat indices into (B, T, k), their values
    kernel, prepared = node.prepare_runs(env)
    checks = np.array([np.inf, -np.inf, 0.0])
    spans = [
        (i, b0, min(b0 + fused.CHUNK_RUNS, (i + 1) * n_seeds))
        for i in range(n_arms)
        for b0 in range(i * n_seeds, (i + 1) * n_seeds, fused.CHUNK_RUNS)
    ]
    chunk = min(fused.CHUNK_RUNS, n_seeds)
    buffers = {
        k: np.empty((chunk, T) + tail if k in log_keys else (0,) * (2 + len(tail))) for k, tail in log_tails.items()
    }
    short = np.zeros(chunk, dtype=np.int8)
    # what every run kernel takes, in its order, from the exploration draws to the record flags
    agent_args = (draws.explore_u, draws.random_action, draws.tie_u)
    agent_args += tuple(float(getattr(agent, k)) for k in ("epsilon_min", "epsilon_max", "k", "zeta", "gamma"))
    record = np.array([v.size > 0 for v in outputs.values()])
    learning = (*agent_args, learner.q, learner.visits, learner.seen, charge0, record)
    for i, b0, b1 in progress.iterate(spans, desc=f"{n_arms} x {n_seeds} runs (compiled runs)"):
        logs = {k: v[: b1 - b0] for k, v in buffers.items()}  # in the kernel's order
        reward, slots = compiled[i]
        short[:] = 0
        kernel(prepared, rows, b0, b1, learning, reward, slots, tuple(outputs.values()), tuple(logs.values()),
               short[: b1 - b0], checks)  # fmt: skip
        ran_short = np.flatnonzero(short[: b1 - b0])  # a sparse log differs only in the runs that ran short
        for k in dense:
            dense[k][b0:b1] = logs[k]
        for k, (where, values) in found.items():
            some = logs[k][ran_short]
            per_run = int(np.prod(some.shape[1:]))
            flat = np.flatnonzero(some != np.asarray(by_action[k], dtype=float)[action[b0 + ran_short]][..., None])
            run, within = np.divmod(flat, per_run)
            where.append((b0 + ran_short[run]) * per_run + within)
            values.append(some.reshape(-1)[flat])
    if fused.needs_reference(checks):
        return None
    logs = {k: dense[k] if k in dense else _sparse(by_action[k], action, log_tails[k][0], found[k]) for k in log_keys}
    return _result(arms, n_seeds, seed, env, rows, outputs, fields, record_policy, logs, learner.q, learner.visits)


def estimate_memory_bytes(
    node, n_arms: int, n_seeds: int, record_policy: bool = False, record=None, engine: str = "auto"
) -> int:
    """Bytes :func:`simulate` allocates at its peak for ``n_arms`` x ``n_seeds`` runs of ``node``,
    from the same sizes it allocates: the sampled environment, the exploration draws, the
    agents' tables and the recorded arrays, with what each engine adds: one decision's
    temporaries on numpy, the buffers of one call's logs on the compiled path
    (:mod:`replicate.fused`); the larger of the two where both may run. Sparse logs count as
    empty (they grow only where the battery runs short).

    Args: as :func:`simulate`; ``record`` and ``record_policy`` change what is kept.
    """
    import importlib.util

    from replicate import fused

    n_arms = check_int("n_arms", n_arms, minimum=1)
    n_seeds = check_int("n_seeds", n_seeds, minimum=1)
    fields, log_keys, record_policy = _what_to_record(node, record, record_policy)
    T, S, A = node.n_steps, node.n_states, node.n_actions
    B = n_arms * n_seeds
    envs = [node.sample_environment(0, np.arange(n)) for n in (1, 2)]
    one, two = (seeding.environment_nbytes(e) for e in envs)
    env = one + (n_seeds - 1) * (two - one)  # what every run adds, plus what runs share
    draws = n_seeds * T * (8 + 8 + 8)  # explore_u, random_action, tie_u
    agent = B * S * A * (8 + 8) + B * S + B * 8 * 4  # q, visits, seen; n_seen, rows, charge, action
    sparse = _sparse_logs(node)
    _, quantities, log = node.step(  # one run's step: the sizes of its quantities and logs
        envs[0], 0, np.zeros(1, dtype=np.int64), node.battery.initial_charge(1), np.zeros(1, dtype=np.int64)
    )
    keys = list(log) if log_keys is None else [k for k in log_keys if k in log]
    per_decision = {
        k: np.asarray(log[k]).dtype.itemsize * int(np.prod(np.shape(log[k])[1:], dtype=np.int64)) for k in keys
    }
    one_run = _outputs(node, 1, fields, record_policy, "action" in fields or bool(set(keys) & set(sparse)), 0.0)
    kept = B * sum(a.nbytes for a in one_run.values()) + sum(
        T * B * size for k, size in per_decision.items() if k not in sparse
    )
    # numpy: one decision's draws, quantities, logs, rewards and their temporaries
    per_run_step = sum(np.asarray(v).nbytes for v in quantities.values() if np.ndim(v)) + sum(
        np.asarray(v).nbytes for v in log.values()
    )
    stepwise = env + draws + agent + kept + 4 * B * per_run_step + 16 * B * 8
    # whole runs, where numba is installed (not imported: a size is estimated without its
    # import): one call's logs and, for a sparse log, its comparison with its value per action
    if engine == "numpy" or not hasattr(node, "prepare_runs") or importlib.util.find_spec("numba") is None:
        return int(stepwise)
    chunk = min(fused.CHUNK_RUNS, n_seeds) * T
    buffers = sum(chunk * size for size in per_decision.values())
    compare = max((chunk * (8 + 8 + size // 8) for k, size in per_decision.items() if k in sparse), default=0)
    return int(max(stepwise, env + draws + agent + kept + buffers + compare))


def _sparse_logs(node) -> dict:
    return node.sparse_logs() if hasattr(node, "sparse_logs") else {}


def greedy_sets(policy_bits, n_actions: int) -> np.ndarray:
    """Decode recorded greedy sets: bool array of shape policy_bits.shape + (n_actions,)."""
    return (np.asarray(policy_bits)[..., None] >> np.arange(n_actions, dtype=np.uint32)) & 1 == 1
