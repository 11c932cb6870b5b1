"""The batched simulation: many runs of tabular Q-learning on one node, as arrays.

The batch is ``arms x seeds``: an *arm* is one reward with its parameters, and every arm sees
the same environment and exploration draws for a given run index (common random numbers), so
rewards are compared on paired runs. Each run's draws come from its own streams (see
:mod:`replicate.seeding`), so a run's result does not depend on the batch it shares.

A node provides ``n_states``, ``n_actions``, ``n_steps``, ``battery``,
``sample_environment(seed, runs)``, ``observe(env, t, charge, rows)`` and
``step(env, t, action, charge, rows) -> (charge, quantities, log)``; see
:class:`replicate.models.body_node.BodyNode`. Optionally ``step_compiled`` (the same step for
one decision of a batch, compiled, on what ``prepare_compiled(env)`` returns), ``default_log`` (the logs kept unless others are asked
for) and ``sparse_logs()`` (logs stored only where they differ from a value per action).

Two paths run the same loop: ``engine="compiled"`` runs the agents' act and update and the
node's step as numba kernels (:mod:`replicate.compiled`), ``engine="numpy"`` is the readable
reference; they give bit-identical numbers. The default, ``engine="auto"``, is the compiled
path except for small batches, which run on numpy until a process's batches add up to
:data:`AUTO_MIN_DECISIONS` decisions x runs: numpy runs them sooner than numba loads
(:func:`replicate.compile_cost.pays`). Rewards are numpy functions of the step
quantities on both paths, evaluated once per decision on each arm's part of the batch, so a
student's reward runs unchanged. Results are written one decision at a time into time-major
blocks and kept (B, T).

On the compiled path the paper's own rewards R1-R7 go further: their runs are compiled whole,
every decision of a run in one call (:mod:`replicate.fused`), with the same numbers again. A
batch that mixes them with a student's reward is split, each part on its path, and put back in
the order of the arms.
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


#: The engine paths: numba-compiled act, node step and update, or the numpy reference; "auto"
#: is the compiled path where it pays.
ENGINES = ("auto", "compiled", "numpy")
#: Decisions x runs from which the compiled path is faster even counting numba's one-time load
#: (about 1.5 s); measured on the body node in a fresh process: 250 000 take 1.0 s on the numpy
#: path and 1.7 s compiled, 2.5 million 3.6 s and 2.3 s (benchmarks/README.md).
AUTO_MIN_DECISIONS = 500_000
#: What :func:`simulate` can record besides the node's logs; the first three by default.
FIELDS = ("state", "action", "charge", "reward", "epsilon")
#: Decisions buffered time-major before they are written into the (B, T) arrays.
BLOCK_STEPS = 32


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


class _Columns:
    """A (B, n_columns, ...) C-order array written one column per step through a time-major
    block of BLOCK_STEPS columns: rows of the block are contiguous, so writing a step costs
    what writing a vector costs, and the public array keeps its (B, T) layout (numpy's sums
    depend on the layout, so the numbers stay those of a (B, T) array)."""

    def __init__(self, batch: int, n_columns: int, tail: tuple, dtype):
        self.out = np.empty((batch, n_columns) + tail, dtype=dtype)
        self.block = np.empty((min(BLOCK_STEPS, n_columns), batch) + tail, dtype=dtype)
        self.first = 0  # column of block[0]

    def row(self, column: int) -> np.ndarray:
        """The buffer of ``column`` (shape (B, ...)); columns are filled in order."""
        if column - self.first == len(self.block):
            self.flush(column)
        return self.block[column - self.first]

    def flush(self, end: int) -> None:
        if end > self.first:
            self.out[:, self.first : end] = np.swapaxes(self.block[: end - self.first], 0, 1)
        self.first = end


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
        engine: ``"compiled"`` (numba; the numpy path when numba is missing), ``"numpy"``
            (the reference) or ``"auto"`` (compiled, but small batches on numpy until the
            process's add up to :data:`AUTO_MIN_DECISIONS` decisions x runs); all give
            bit-identical numbers.

    Raises:
        RewardError: a reward asks for unknown arguments or returns NaN or a wrong shape.
    """
    from replicate import compile_cost
    from replicate.errors import check_choice

    seed = check_int("seed", seed, minimum=0)
    check_choice("engine", engine, ENGINES)
    if runs is None:
        runs = np.arange(check_int("n_seeds", n_seeds, minimum=1))
    runs = np.asarray(runs, dtype=np.int64)
    if runs.ndim != 1 or runs.size == 0 or (runs < 0).any():
        raise ConfigError("runs", runs.tolist(), "a non-empty list of run indices >= 0")
    n_seeds = runs.size
    arms = [a if isinstance(a, Arm) else Arm.make(a) for a in arms]
    fields, log_keys, record_policy = _what_to_record(node, record, record_policy)
    T, S, A = node.n_steps, node.n_states, node.n_actions
    if record_policy and A > 32:
        raise ConfigError("record_policy", True, "at most 32 actions")
    if engine == "auto":
        fast = compile_cost.pays(len(arms) * n_seeds * T, AUTO_MIN_DECISIONS)
    else:
        fast = engine == "compiled" and compile_cost.available()
        if fast:  # numba is loaded now: "auto" takes the compiled paths from here
            compile_cost.warm_up()
    if fast:  # numba is imported only here: a small run on numpy never pays its import
        from replicate import compiled, fused
    if fast and fused.available(node):
        codes = [fused.reward_code(node, arm) for arm in arms]
        if all(c is not None for c in codes):
            sim = _simulate_whole_runs(
                node, arms, codes, agent, seed, runs, fix_environment, fields, log_keys, record_policy
            )
            if sim is not None:
                return sim
        elif any(c is not None for c in codes):  # whole runs for the paper's rewards, decisions for the rest
            again = dict(
                runs=runs,
                fix_environment=fix_environment,
                record_policy=record_policy,
                record=record,
                engine="compiled",
            )
            parts = [
                [i for i, c in enumerate(codes) if c is not None],
                [i for i, c in enumerate(codes) if c is None],
            ]
            sims = [simulate(node, [arms[i] for i in part], agent, seed, **again) for part in parts]
            return _merge(sims, parts)
    env_runs, explore_runs = seeding.run_indices(runs, fix_environment)
    env = seeding.sampled_environment(node, seed, env_runs)
    if fast and hasattr(node, "step_compiled"):
        step, step_env = node.step_compiled, node.prepare_compiled(env)
    else:
        step, step_env = node.step, env
    draws = ExplorationDraws.draw(seed, explore_runs, T, A)
    # time-major copies: a decision's draws are one contiguous row
    explore_u, random_action, tie_u = (
        np.ascontiguousarray(x.T) for x in (draws.explore_u, draws.random_action, draws.tie_u)
    )
    del draws
    n_arms = len(arms)
    B = n_arms * n_seeds
    rows = np.tile(np.arange(n_seeds), n_arms)
    learner = BatchedQAgent(agent, B, S, A)
    charge = node.battery.initial_charge(B)

    columns = {}
    if "state" in fields:
        columns["state"] = _Columns(B, T, (), _small_int(S))
    if "action" in fields or log_keys is None or set(log_keys) & set(_sparse_logs(node)):
        columns["action"] = _Columns(B, T, (), _small_int(A))
    for name in ("reward", "epsilon"):
        if name in fields:
            columns[name] = _Columns(B, T, (), float)
    if "charge" in fields:
        columns["charge"] = _Columns(B, T + 1, (), float)
        columns["charge"].row(0)[:] = charge
    if record_policy:
        columns["policy"] = _Columns(B, T, (S,), np.uint32)
    bits = (1 << np.arange(A, dtype=np.uint32)).astype(np.uint32)
    sparse = {}  # key -> (value per action, [flat indices], [values])
    sparse_substeps = {}
    evaluators = None
    slices = [slice(i * n_seeds, (i + 1) * n_seeds) for i in range(n_arms)]
    n_seen = np.zeros(B, dtype=np.int64)
    action, eps = np.empty(B, dtype=np.int64), np.empty(B)
    p = agent

    state = node.observe(env, 0, charge, rows)
    for t in progress.iterate(range(T), desc=f"{n_arms} x {n_seeds} runs", total=T):
        if fast:
            compiled.act(
                learner.q,
                learner.seen,
                n_seen,
                state,
                explore_u[t],
                random_action[t],
                tie_u[t],
                rows,
                float(p.epsilon_min),
                float(p.epsilon_max),
                float(p.k),
                action,
                eps,
            )
        else:
            action, eps = learner.act(state, explore_u[t][rows], random_action[t][rows], tie_u[t][rows])
        charge, quantities, log = step(step_env, t, action, charge, rows)
        if evaluators is None:
            evaluators = [arm.reward.evaluator(quantities.keys(), arm.params) for arm in arms]
            # the quantities each reward takes (slicing only those is cheaper than all)
            takes = [arm.reward.bind(quantities.keys(), arm.params)[0] for arm in arms]
            log_keys = list(log) if log_keys is None else log_keys
            unknown = [k for k in log_keys if k not in log]
            if unknown:
                raise ConfigError("record", unknown[0], f"one of {', '.join(FIELDS + tuple(log))}")
            by_action = _sparse_logs(node)
            for k in log_keys:
                if k in by_action:
                    sparse[k] = (np.asarray(by_action[k], dtype=float), [], [])
                    sparse_substeps[k] = np.shape(log[k])[1]
                else:
                    v = np.asarray(log[k])
                    columns["log:" + k] = _Columns(B, T, v.shape[1:], v.dtype)
        reward = columns["reward"].row(t) if "reward" in columns else np.empty(B)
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
        if fast:
            compiled.update(learner.q, learner.visits, state, action, reward, next_state, float(p.zeta), float(p.gamma))
        else:
            learner.update(state, action, reward, next_state)
        for name, value in (("state", state), ("action", action), ("epsilon", eps)):
            if name in columns:
                columns[name].row(t)[:] = value
        if "charge" in columns:
            columns["charge"].row(t + 1)[:] = charge
        for k, (values, where, found) in sparse.items():
            v = np.asarray(log[k])
            differs = v != values[action][:, None]
            if differs.any():
                flat = np.flatnonzero(differs)  # (b, j) of this step, as b * k + j
                n_sub = v.shape[1]
                b, j = np.divmod(flat, n_sub)
                where.append((b * T + t) * n_sub + j)
                found.append(v.reshape(-1)[flat])
        for k in log_keys:
            if k not in sparse:
                columns["log:" + k].row(t)[:] = log[k]
        if record_policy:
            out = columns["policy"].row(t)
            if fast:
                compiled.greedy_bits(learner.q, out)
            else:
                q = learner.q
                out[:] = ((q == q.max(axis=2, keepdims=True)) * bits).sum(axis=2, dtype=np.uint32)
        state = next_state

    for c in columns.values():
        c.flush(len(c.out[0]))
    got = {name: c.out for name, c in columns.items()}
    logs = {}
    for k in log_keys:
        if k in sparse:
            values, where, found = sparse[k]
            order_where = np.concatenate(where) if where else np.empty(0, dtype=np.int64)
            order = np.argsort(order_where, kind="stable")
            logs[k] = SparseLog(
                values,
                got["action"],
                sparse_substeps[k],
                order_where[order],
                (np.concatenate(found) if found else np.empty(0))[order],
            )
        else:
            logs[k] = got["log:" + k]
    return Simulation(
        arms,
        n_seeds,
        seed,
        env,
        rows,
        got.get("state"),
        got["action"] if "action" in fields else None,
        got.get("reward"),
        got.get("epsilon"),
        got.get("charge"),
        logs,
        got.get("policy"),
        learner.q,
        learner.visits,
    )


def _simulate_whole_runs(node, arms, codes, agent, seed, runs, fix_environment, fields, log_keys, record_policy):
    """:func:`simulate` on the fused path (:func:`replicate.fused.simulate_runs`), or None when
    the per-decision path must run instead."""
    from replicate import fused

    known = node.compiled_logs()
    log_keys = list(known) if log_keys is None else log_keys
    unknown = [k for k in log_keys if k not in known]
    if unknown:
        raise ConfigError("record", unknown[0], f"one of {', '.join(FIELDS + tuple(known))}")
    got = fused.simulate_runs(
        node, arms, codes, agent, seed, runs, fix_environment, fields, log_keys, record_policy, _small_int
    )
    if got is None:
        return None
    env, rows, recorded, logs, q, visits = got
    action = recorded.get("action")
    for key, log in logs.items():
        if isinstance(log, tuple):  # (value per action, where, values)
            by_action, where, values = log
            logs[key] = SparseLog(by_action, action, known[key][0], where, values)
    return Simulation(
        arms,
        runs.size,
        seed,
        env,
        rows,
        recorded.get("state"),
        action if "action" in fields else None,
        recorded.get("reward"),
        recorded.get("epsilon"),
        recorded.get("charge"),
        logs,
        recorded.get("policy"),
        q,
        visits,
    )


def _merge(sims: list, parts: list) -> Simulation:
    """One Simulation of the arms that ``sims[j]`` ran as ``parts[j]`` (their positions in the
    caller's list): a run's numbers do not depend on the arms beside it, so the batch is the
    arms' blocks put back in order."""
    where = {i: (sim, j) for sim, part in zip(sims, parts) for j, i in enumerate(part)}
    blocks = [where[i] for i in range(len(where))]
    first = sims[0]
    n = first.n_seeds

    def joined(get):
        if get(first) is None:
            return None
        return np.concatenate([get(sim)[sim.arm_slice(j)] for sim, j in blocks])

    logs = {}
    for key, log in first.log.items():
        if not isinstance(log, SparseLog):
            logs[key] = joined(lambda sim: sim.log[key])
            continue
        per_arm = n * log.shape[1] * log.k
        indices, values = [], []
        for new, (sim, j) in enumerate(blocks):
            part = sim.log[key]
            lo, hi = np.searchsorted(part.where, (j * per_arm, (j + 1) * per_arm))
            indices.append(part.where[lo:hi] - j * per_arm + new * per_arm)
            values.append(part.values[lo:hi])
        action = joined(lambda sim: sim.log[key].action)
        logs[key] = SparseLog(log.by_action, action, log.k, np.concatenate(indices), np.concatenate(values))
    return Simulation(
        [sim.arms[j] for sim, j in blocks],
        n,
        first.seed,
        first.env,
        np.tile(np.arange(n), len(blocks)),
        joined(lambda sim: sim.state),
        joined(lambda sim: sim.action),
        joined(lambda sim: sim.reward),
        joined(lambda sim: sim.epsilon),
        joined(lambda sim: sim.charge),
        logs,
        joined(lambda sim: sim.policy),
        joined(lambda sim: sim.q),
        joined(lambda sim: sim.visits),
    )


def estimate_memory_bytes(
    node, n_arms: int, n_seeds: int, record_policy: bool = False, record=None, engine: str = "auto"
) -> int:
    """Bytes :func:`simulate` allocates at its peak for ``n_arms`` x ``n_seeds`` runs of ``node``,
    from the same sizes it allocates: the sampled environment, the exploration draws, the
    agents' tables and the recorded arrays, with what each path adds: the per-decision path's
    time-major blocks and one decision's temporaries, the fused path's buffers of one call's
    logs (:mod:`replicate.fused`). The larger of the two paths' peaks, when both may run.
    Sparse logs count as empty (they grow only where the battery runs short).

    Args: as :func:`simulate`; ``record`` and ``record_policy`` change what is kept.
    """
    import importlib.util

    from replicate import fused

    n_arms = check_int("n_arms", n_arms, minimum=1)
    n_seeds = check_int("n_seeds", n_seeds, minimum=1)
    fields, log_keys, record_policy = _what_to_record(node, record, record_policy)
    T, S, A = node.n_steps, node.n_states, node.n_actions
    B = n_arms * n_seeds
    # auto: either path may run. Whether numba is installed, not whether it imports: a size
    # is estimated without numba's import (the larger peak if it turns out broken)
    fast = engine in ("auto", "compiled") and importlib.util.find_spec("numba") is not None

    envs = [node.sample_environment(0, np.arange(n)) for n in (1, 2)]
    one, two = (seeding.environment_nbytes(e) for e in envs)
    env = one + (n_seeds - 1) * (two - one)  # what every run adds, plus what runs share
    if fast and hasattr(node, "prepare_compiled"):
        one, two = (seeding.environment_nbytes(node.prepare_compiled(e)) for e in envs)
        prepared = one + (n_seeds - 1) * (two - one)
    else:
        prepared = 0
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

    def kept(extra_columns: int) -> int:  # the (B, T, ...) arrays, with extra_columns more each
        total = 0
        if "state" in fields:
            total += (T + extra_columns) * B * np.dtype(_small_int(S)).itemsize
        if "action" in fields or set(keys) & set(sparse):
            total += (T + extra_columns) * B * np.dtype(_small_int(A)).itemsize
        total += (T + extra_columns) * B * 8 * sum(name in fields for name in ("reward", "epsilon"))
        if "charge" in fields:
            total += (T + 1 + extra_columns) * B * 8
        if record_policy:
            total += (T + extra_columns) * B * 4 * S
        return total + sum((T + extra_columns) * B * size for k, size in per_decision.items() if k not in sparse)

    # per decision: time-major copies of the draws (the originals are freed), blocks of
    # BLOCK_STEPS columns, and one decision's quantities, logs, rewards and their temporaries
    per_run_step = sum(np.asarray(v).nbytes for v in quantities.values() if np.ndim(v)) + sum(
        np.asarray(v).nbytes for v in log.values()
    )
    stepwise = env + prepared + draws + agent + kept(min(BLOCK_STEPS, T)) + 4 * B * per_run_step + 16 * B * 8
    if not (fast and hasattr(node, "runs_compiled")):  # fused.available, without importing numba
        return int(stepwise)
    # whole runs: one call's logs (CHUNK_RUNS runs) and, for a sparse log, the comparison with
    # its value per action (the actions as indices, the values, a bool per sub-step)
    chunk = min(fused.CHUNK_RUNS, n_seeds) * T
    buffers = sum(chunk * size for size in per_decision.values())
    compare = max((chunk * (8 + 8 + size // 8) for k, size in per_decision.items() if k in sparse), default=0)
    whole_runs = env + draws + agent + kept(0) + buffers + compare
    return int(max(stepwise, whole_runs))


def _sparse_logs(node) -> dict:
    return node.sparse_logs() if hasattr(node, "sparse_logs") else {}


def greedy_sets(policy_bits, n_actions: int) -> np.ndarray:
    """Decode recorded greedy sets: bool array of shape policy_bits.shape + (n_actions,)."""
    return (np.asarray(policy_bits)[..., None] >> np.arange(n_actions, dtype=np.uint32)) & 1 == 1
