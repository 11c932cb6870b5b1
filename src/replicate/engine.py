"""The batched simulation: many runs of tabular Q-learning on one node, as arrays.

The batch is ``arms x seeds``: an *arm* is one reward with its parameters, and every arm sees
the same environment and exploration draws for a given run index (common random numbers), so
rewards are compared on paired runs. Each run's draws come from its own streams (see
:mod:`replicate.seeding`), so a run's result does not depend on the batch it shares.

A node is a :class:`replicate.models.node.Node`: the engine reads its sizes, samples its
environment, observes and steps it, keeps its ``default_log`` unless asked for others, stores
its ``sparse_logs()`` only where they differ, and runs its whole-run kernel (``prepare_runs``,
see :mod:`replicate.fused`) where it has one.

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
from replicate.errors import ConfigError, RewardError, check_int, check_value
from replicate.models.quantities import sample_quantities  # noqa: F401  (public here: engine.sample_quantities)
from replicate.rewards import Reward, get_reward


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
    if record is None:
        return set(FIELDS[:3]), list(node.default_log), record_policy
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
    compiled = [fused.compiled_reward(node, arm) for arm in arms] if fast and node.prepare_runs is not None else [None]
    sim = None if None in compiled else _simulate_whole_runs(node, arms, compiled, *parsed[2:])
    return _simulate_numpy(*parsed) if sim is None else sim


class _Batch:
    """What both engines start from and fill, for :func:`simulate`'s parsed arguments: the sampled
    environment, the exploration draws, the agents, the recorded arrays (:func:`_outputs`), the
    dense logs (B, T, ...) and, for each sparse log, its value per action and the (flat indices
    into (B, T, k), values) found where it differs. Run 0's first step gives the rewards'
    arguments (``quantities``) and the logs' shapes (``log``, in the node's order).

    Raises:
        ConfigError: a log the node does not have.
    """

    def __init__(self, node, arms, agent, seed, runs, fix_environment, fields, log_keys, record_policy):
        self.arms, self.n_seeds, self.seed = arms, runs.size, seed
        self.fields, self.record_policy = fields, record_policy
        # fix_environment: every run sees run 0's environment (activity schedule or weather)
        self.env = seeding.sampled_environment(node, seed, np.zeros_like(runs) if fix_environment else runs)
        self.draws = ExplorationDraws.draw(seed, runs, node.n_steps, node.n_actions)
        self.rows = np.tile(np.arange(runs.size), len(arms))
        B = self.rows.size
        self.learner = BatchedQAgent(agent, B, node.n_states, node.n_actions)
        one = np.zeros(1, dtype=np.int64)
        _, self.quantities, self.log = node.step(self.env, 0, one, node.battery.initial_charge(1), one)
        self.log_keys = list(self.log) if log_keys is None else log_keys
        unknown = [k for k in self.log_keys if k not in self.log]
        if unknown:
            raise ConfigError("record", unknown[0], f"one of {', '.join(FIELDS + tuple(self.log))}")
        self.by_action = {k: np.asarray(v, dtype=float) for k, v in node.sparse_logs().items() if k in self.log_keys}
        keep_action = "action" in fields or bool(self.by_action)
        self.out = _outputs(node, B, fields, record_policy, keep_action, node.battery.initial_charge(B))
        self.dense = {
            k: np.empty((B, node.n_steps) + np.shape(v)[1:], dtype=np.asarray(v).dtype)
            for k, v in self.log.items()
            if k in self.log_keys and k not in self.by_action
        }
        self.found = {k: ([], []) for k in self.by_action}

    def keep_differing(self, key, values, action, batch_rows, t0: int) -> None:
        """Keep where the sub-step log ``key``'s ``values`` (n, m, k) of batch rows ``batch_rows``
        (n,) at decisions t0 .. t0 + m - 1 differ from its value per action (``action`` (n, m))."""
        T = self.out["action"].shape[1]  # kept wherever there is a sparse log
        flat = np.flatnonzero(values != self.by_action[key][action][..., None])
        row, t, j = np.unravel_index(flat, values.shape)
        self.found[key][0].append((batch_rows[row] * T + t0 + t) * values.shape[2] + j)
        self.found[key][1].append(values.reshape(-1)[flat])

    def result(self) -> Simulation:
        """The Simulation of the filled arrays: None for each field not asked for (the action
        kept for sparse logs included)."""
        logs = {}
        for k in self.log_keys:
            if k in self.dense:
                logs[k] = self.dense[k]
                continue
            where, values = (np.concatenate(part) for part in self.found[k])
            order = np.argsort(where, kind="stable")
            n_substeps = np.shape(self.log[k])[1]
            logs[k] = SparseLog(self.by_action[k], self.out["action"], n_substeps, where[order], values[order])
        kept = {name: self.out[name] if name in self.fields else None for name in FIELDS}
        return Simulation(
            self.arms, self.n_seeds, self.seed, self.env, self.rows, kept["state"], kept["action"], kept["reward"],
            kept["epsilon"], kept["charge"], logs, self.out["policy"] if self.record_policy else None, self.learner.q,
            self.learner.visits,
        )  # fmt: skip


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


def _simulate_numpy(node, arms, agent, seed, runs, fix_environment, fields, log_keys, record_policy) -> Simulation:
    """:func:`simulate` on numpy, decision by decision over the whole batch: the reference."""
    T, A = node.n_steps, node.n_actions
    n_seeds, n_arms = runs.size, len(arms)
    batch = _Batch(node, arms, agent, seed, runs, fix_environment, fields, log_keys, record_policy)
    env, draws, rows, learner, out = batch.env, batch.draws, batch.rows, batch.learner, batch.out
    B = rows.size
    slices = [slice(i * n_seeds, (i + 1) * n_seeds) for i in range(n_arms)]
    # the one step of run 0 tells the rewards' arguments
    evaluators = [arm.reward.evaluator(batch.quantities.keys(), arm.params) for arm in arms]
    takes = [arm.reward.bind(batch.quantities.keys(), arm.params)[0] for arm in arms]
    bits = (1 << np.arange(A, dtype=np.uint32)).astype(np.uint32)
    reward = np.empty(B)
    charge = node.battery.initial_charge(B)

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
                check_value(arm.label, value, (n_seeds,), allow_out_of_range=True)
            reward[sl] = value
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
        for k in batch.dense:
            batch.dense[k][:, t] = log[k]
        for k in batch.found:  # (B, n_sub): kept only where it differs from the action's value
            batch.keep_differing(k, np.asarray(log[k])[:, None], action[:, None], np.arange(B), t)
        state = next_state
    return batch.result()


def _simulate_whole_runs(node, arms, compiled, agent, seed, runs, fix_environment, fields, log_keys, record_policy):
    """:func:`simulate` on the compiled path, in chunks of :data:`replicate.fused.CHUNK_RUNS`
    runs, each arm's reward ``compiled[i]`` as :func:`replicate.fused.compiled_reward` gives it;
    or None when a reward value asks for the numpy path's error (not finite, or outside [-1, 1]
    beyond rounding while clipping is off): the numpy path then runs and says what went wrong."""
    from replicate import fused

    T, n_seeds, n_arms = node.n_steps, runs.size, len(arms)
    batch = _Batch(node, arms, agent, seed, runs, fix_environment, fields, log_keys, record_policy)
    learner, outputs, action = batch.learner, batch.out, batch.out["action"]
    kernel, prepared = node.prepare_runs(batch.env)
    checks = np.array([np.inf, -np.inf, 0.0])
    spans = [
        (i, b0, min(b0 + fused.CHUNK_RUNS, (i + 1) * n_seeds))
        for i in range(n_arms)
        for b0 in range(i * n_seeds, (i + 1) * n_seeds, fused.CHUNK_RUNS)
    ]
    chunk = min(fused.CHUNK_RUNS, n_seeds)
    tails = {k: np.shape(v)[1:] for k, v in batch.log.items()}  # in step's order: the kernel's
    buffers = {
        k: np.empty((chunk, T) + tail if k in batch.log_keys else (0,) * (2 + len(tail))) for k, tail in tails.items()
    }
    short = np.zeros(chunk, dtype=np.int8)
    # what every run kernel takes, in its order, from the exploration draws to the record flags
    draws = batch.draws
    agent_args = (draws.explore_u, draws.random_action, draws.tie_u)
    agent_args += tuple(float(getattr(agent, k)) for k in ("epsilon_min", "epsilon_max", "k", "zeta", "gamma"))
    record = np.array([v.size > 0 for v in outputs.values()])
    charge0 = node.battery.initial_charge(batch.rows.size)
    learning = (*agent_args, learner.q, learner.visits, learner.seen, charge0, record)
    for i, b0, b1 in progress.iterate(spans, desc=f"{n_arms} x {n_seeds} runs (compiled runs)"):
        logs = {k: v[: b1 - b0] for k, v in buffers.items()}  # in the kernel's order
        reward, slots = compiled[i]
        short[:] = 0
        kernel(prepared, batch.rows, b0, b1, learning, reward, slots, tuple(outputs.values()), tuple(logs.values()),
               short[: b1 - b0], checks)  # fmt: skip
        ran_short = np.flatnonzero(short[: b1 - b0])  # a sparse log differs only in the runs that ran short
        for k in batch.dense:
            batch.dense[k][b0:b1] = logs[k]
        for k in batch.found:
            batch.keep_differing(k, logs[k][ran_short], action[b0 + ran_short], b0 + ran_short, 0)
    if fused.needs_reference(checks):
        return None
    return batch.result()


def estimate_memory_bytes(node, n_arms: int, n_seeds: int, record_policy: bool = False) -> int:
    """Bytes :func:`simulate` allocates at its peak for ``n_arms`` x ``n_seeds`` runs of ``node``
    with its default ``record`` (and the greedy policies with ``record_policy``), from the same
    sizes it allocates: the sampled environment, the exploration draws, the agents' tables and
    the recorded arrays, with what each engine adds: one decision's temporaries on numpy, the
    buffers of one call's logs on the compiled path (:mod:`replicate.fused`); the larger of the
    two where both may run. Sparse logs count as empty (they grow only where the battery runs
    short)."""
    import importlib.util

    from replicate import fused

    n_arms = check_int("n_arms", n_arms, minimum=1)
    n_seeds = check_int("n_seeds", n_seeds, minimum=1)
    fields, log_keys, record_policy = _what_to_record(node, None, record_policy)
    T, S, A = node.n_steps, node.n_states, node.n_actions
    B = n_arms * n_seeds
    envs = [node.sample_environment(0, np.arange(n)) for n in (1, 2)]
    one, two = (seeding.environment_nbytes(e) for e in envs)
    env = one + (n_seeds - 1) * (two - one)  # what every run adds, plus what runs share
    draws = n_seeds * T * (8 + 8 + 8)  # explore_u, random_action, tie_u
    agent = B * S * A * (8 + 8) + B * S + B * 8 * 4  # q, visits, seen; n_seen, rows, charge, action
    sparse = node.sparse_logs()
    rows = np.zeros(1, dtype=np.int64)  # one run's step: the sizes of its quantities and logs
    _, quantities, log = node.step(envs[0], 0, rows, node.battery.initial_charge(1), rows)
    keys = [k for k in log_keys if k in log]
    per_decision = {k: np.asarray(log[k]).nbytes for k in keys}  # one run's, at one decision
    one_run = _outputs(node, 1, fields, record_policy, "action" in fields or bool(set(keys) & set(sparse)), 0.0)
    kept = B * sum(a.nbytes for a in one_run.values()) + T * B * sum(
        size for k, size in per_decision.items() if k not in sparse
    )
    # numpy: one decision's draws, quantities, logs, rewards and their temporaries
    per_run_step = sum(np.asarray(v).nbytes for v in quantities.values() if np.ndim(v)) + sum(
        np.asarray(v).nbytes for v in log.values()
    )
    stepwise = env + draws + agent + kept + 4 * B * per_run_step + 16 * B * 8
    # whole runs, where numba is installed (not imported: a size is estimated without its
    # import): one call's logs and, for a sparse log, its comparison with its value per action
    if node.prepare_runs is None or importlib.util.find_spec("numba") is None:
        return int(stepwise)
    chunk = min(fused.CHUNK_RUNS, n_seeds) * T
    buffers = sum(chunk * size for size in per_decision.values())
    compare = max((chunk * (8 + 8 + size // 8) for k, size in per_decision.items() if k in sparse), default=0)
    return int(max(stepwise, env + draws + agent + kept + buffers + compare))


def greedy_sets(policy_bits, n_actions: int) -> np.ndarray:
    """Decode recorded greedy sets: bool array of shape policy_bits.shape + (n_actions,)."""
    return (np.asarray(policy_bits)[..., None] >> np.arange(n_actions, dtype=np.uint32)) & 1 == 1
