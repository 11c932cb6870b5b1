"""Whole runs compiled with numba: every decision of a run (act, the node's step, the reward,
the update, the records) in one call, run by run.

Each kernel does, run by run, the same floating-point operations in the same order as the
numpy reference (:class:`replicate.agent.BatchedQAgent`, the nodes' ``step`` and
:func:`replicate.engine.simulate`), so both engines give bit-identical numbers where the
reward's arithmetic is the same (``tests/test_engine_paths.py``). The reward is an argument: a
numba ``cfunc`` of the node's step quantities (in ``STEP_QUANTITIES`` order) and
:data:`replicate.fused.N_SLOTS` parameter values, compiled from the reward's own numpy function
by :func:`replicate.fused.compiled_reward`. A function-typed argument keeps one compiled kernel
per node for every reward, on disk (``cache=True``).

Without numba, :data:`AVAILABLE` is False and the engine takes its numpy path.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit

    AVAILABLE = True
except Exception as exc:  # numba missing (ImportError) or broken (any error): the engine falls back to numpy
    AVAILABLE = False
    if not isinstance(exc, ImportError):
        import warnings

        warnings.warn(
            f"numba failed to import ({type(exc).__name__}: {exc}): the engine takes its numpy path (same numbers)",
            RuntimeWarning,
            stacklevel=2,
        )

    def njit(*args, **kwargs):
        return (lambda fn: fn) if not args or not callable(args[0]) else args[0]


#: What the run kernels record, by position in their ``record`` flags.
RECORD_STATE, RECORD_ACTION, RECORD_CHARGE, RECORD_REWARD, RECORD_EPSILON, RECORD_POLICY = range(6)


@njit(cache=True, inline="always", error_model="numpy")
def _act_one(q, seen, s, n_seen, u, random_action, tie_u, epsilon_min, epsilon_max, k):
    """``BatchedQAgent.act`` for one run in state ``s``, its tables ``q`` (S, A) and ``seen``
    (S,); returns (action, epsilon, n_seen)."""
    n_states, n_actions = q.shape
    if not seen[s]:
        seen[s] = True
        n_seen += 1
    e = epsilon_min + k * (n_states - n_seen) / n_states
    if epsilon_max < e:
        e = epsilon_max
    if u <= e:
        return random_action, e, n_seen
    best = q[s, 0]
    for a in range(1, n_actions):
        if q[s, a] > best:
            best = q[s, a]
    count = 0
    for a in range(n_actions):
        if q[s, a] == best:
            count += 1
    pick = int(tie_u * count)
    if pick > count - 1:
        pick = count - 1
    rank = 0
    for a in range(n_actions):
        if q[s, a] == best:
            if rank == pick:
                return a, e, n_seen
            rank += 1
    return 0, e, n_seen


@njit(cache=True, inline="always", error_model="numpy")
def _update_one(q, visits, s, a, reward, s2, zeta, gamma):
    """``BatchedQAgent.update`` for one run, its tables ``q`` and ``visits`` (S, A)."""
    n_actions = q.shape[1]
    visits[s, a] += 1
    alpha = zeta / visits[s, a]
    best = q[s2, 0]
    for j in range(1, n_actions):
        if q[s2, j] > best:
            best = q[s2, j]
    target = reward + gamma * best
    old = q[s, a]
    q[s, a] = old + alpha * (target - old)


@njit(cache=True, inline="always", error_model="numpy")
def _policy_one(q, out_row):
    """The maximising actions of each state of one run's ``q`` (S, A) as a bit set, into
    ``out_row`` (S,), as the engine's numpy path records them."""
    n_states, n_actions = q.shape
    for s in range(n_states):
        best = q[s, 0]
        for a in range(1, n_actions):
            if q[s, a] > best:
                best = q[s, a]
        bits = 0
        for a in range(n_actions):
            if q[s, a] == best:
                bits |= 1 << a
        out_row[s] = bits


@njit(cache=True, inline="always", error_model="numpy")
def _checked(v, low, high, bad):
    """(min, max, non-finite count) of the raw rewards so far, with ``v``: the caller tells
    from them when the numpy path must run instead and say what went wrong."""
    if not math.isfinite(v):
        bad += 1
    if v < low:
        low = v
    if v > high:
        high = v
    return low, high, bad


@njit(cache=True, error_model="numpy")
def body_runs(node, rows, b0, b1, learning, reward_fn, rp, outputs, logs, short_out, checks):
    """Runs ``b0 .. b1 - 1`` of the body node, whole: per decision the act, the sub-steps and
    the quantities of ``BodyNode.step``, ``reward_fn(quantities..., rp[0], ..., rp[7])``, the update.

    ``node`` holds the node's arrays and constants (``BodyNode.prepare_runs``), ``learning`` the
    draws, the agent's parameters and tables (``replicate.engine._simulate_whole_runs``), ``outputs``
    and ``logs`` the recorded arrays. ``harvest`` and ``fm`` are the environment's (R, n_substeps)
    arrays, the draws (R, T), run ``b`` taking row ``rows[b]``; the (B, T) outputs are written
    where ``record`` says, the sub-step logs ``(b1 - b0, T, k)`` from row 0 when their first
    dimension is not 0, and ``short_out[b - b0]`` is set to 1 when run b's battery ran short (a
    sub-step delivered less than its load: where the sparse logs differ from their value per
    action).
    """
    harvest, fm, n_steps, k, load_by_action, period, min_period, fm_max, fm_low, fm_high, capacity, max_drain = node
    explore_u, random_action, tie_u, epsilon_min, epsilon_max, eps_k, zeta, gamma = learning[:8]
    q, visits, seen, charge0, record = learning[8:]
    state_out, action_out, charge_out, reward_out, eps_out, policy_out = outputs
    delivered_out, wasted_out, unmet_out = logs
    n_states, n_actions = q.shape[1], q.shape[2]
    low, high, bad = checks[0], checks[1], checks[2]
    for b in range(b0, b1):
        # the run's tables as fresh local arrays: nothing else can alias them, so they stay in cache and registers
        qb = np.empty((n_states, n_actions))
        vb = np.empty((n_states, n_actions), dtype=np.int64)
        sb = np.empty(n_states, dtype=np.bool_)
        qb[:] = q[b]
        vb[:] = visits[b]
        sb[:] = seen[b]
        n_seen = 0
        for j in range(n_states):
            n_seen += sb[j]
        r = rows[b]
        c = charge0[b]
        f0 = fm[r, 0]
        s = (1 if f0 > fm_low else 0) + (1 if f0 > fm_high else 0)
        i = b - b0
        for t in range(n_steps):
            a, e, n_seen = _act_one(
                qb, sb, s, n_seen, explore_u[r, t], random_action[r, t], tie_u[r, t], epsilon_min, epsilon_max, eps_k
            )
            load = load_by_action[a]
            before = c
            total_delivered = 0.0
            total_harvest = 0.0
            for j in range(k):
                h = harvest[r, t * k + j]
                raw = c + h
                stored = raw if raw < capacity else capacity
                d = load if load < stored else stored
                if d != load:
                    short_out[i] = 1
                if delivered_out.shape[0] > 0:
                    delivered_out[i, t, j] = d
                if wasted_out.shape[0] > 0:
                    wasted_out[i, t, j] = raw - stored
                if unmet_out.shape[0] > 0:
                    unmet_out[i, t, j] = load - d
                c = stored - d
                total_delivered = total_delivered + d
                total_harvest = total_harvest + h
            perf = min_period / period[a] * (total_delivered / (load * k))
            fm_now = fm[r, t * k]
            x = fm_now / fm_max
            fm_norm = x if x < 1.0 else 1.0
            v = reward_fn(
                perf, period[a], before / capacity, c / capacity, total_delivered, total_harvest, capacity,
                max_drain, fm_now, fm_norm, rp[0], rp[1], rp[2], rp[3], rp[4], rp[5], rp[6], rp[7],
            )  # fmt: skip
            low, high, bad = _checked(v, low, high, bad)
            reward = min(max(v, -1.0), 1.0)  # np.clip(v, -1, 1) of a finite value
            f = fm[r, (t + 1) * k]
            s2 = (1 if f > fm_low else 0) + (1 if f > fm_high else 0)
            _update_one(qb, vb, s, a, reward, s2, zeta, gamma)
            if record[RECORD_STATE]:
                state_out[b, t] = s
            if record[RECORD_ACTION]:
                action_out[b, t] = a
            if record[RECORD_CHARGE]:
                charge_out[b, t + 1] = c
            if record[RECORD_REWARD]:
                reward_out[b, t] = reward
            if record[RECORD_EPSILON]:
                eps_out[b, t] = e
            if record[RECORD_POLICY]:
                _policy_one(qb, policy_out[b, t])
            s = s2
        q[b] = qb
        visits[b] = vb
        seen[b] = sb
    checks[0], checks[1], checks[2] = low, high, bad


@njit(cache=True, error_model="numpy")
def buoy_runs(node, rows, b0, b1, learning, reward_fn, rp, outputs, logs, short_out, checks):
    """Runs ``b0 .. b1 - 1`` of the buoy, whole: per decision the act, the battery step (load
    ``load_table[t, a]``), the quantities of ``Buoy.step``, the reward ``reward_fn`` (as :func:`body_runs`),
    the update. The logs are ``(b1 - b0, T)``, from row 0, written when their first dimension
    is not 0."""
    harvest, dark, load_table, fs_by_action, freq_by_action, n_bins, day_night, n_steps, capacity = node
    explore_u, random_action, tie_u, epsilon_min, epsilon_max, eps_k, zeta, gamma = learning[:8]
    q, visits, seen, charge0, record = learning[8:]
    state_out, action_out, charge_out, reward_out, eps_out, policy_out = outputs
    delivered_out, wasted_out, unmet_out, harvest_out = logs
    n_states, n_actions = q.shape[1], q.shape[2]
    low, high, bad = checks[0], checks[1], checks[2]
    for b in range(b0, b1):
        # the run's tables as fresh local arrays (see body_runs); this and the records below are
        # written out in both kernels on purpose: as helpers taking the arrays they made the
        # kernels 2.3 times slower (numba's inlining then loses that nothing aliases them)
        qb = np.empty((n_states, n_actions))
        vb = np.empty((n_states, n_actions), dtype=np.int64)
        sb = np.empty(n_states, dtype=np.bool_)
        qb[:] = q[b]
        vb[:] = visits[b]
        sb[:] = seen[b]
        n_seen = 0
        for j in range(n_states):
            n_seen += sb[j]
        r = rows[b]
        c = charge0[b]
        s = min(int(c / capacity * n_bins), n_bins - 1)
        if day_night and dark[0] > 0.5:
            s += n_bins
        for t in range(n_steps):
            a, e, n_seen = _act_one(
                qb, sb, s, n_seen, explore_u[r, t], random_action[r, t], tie_u[r, t], epsilon_min, epsilon_max, eps_k
            )
            load = load_table[t, a]
            before = c
            h = harvest[r, t]
            raw = c + h
            stored = raw if raw < capacity else capacity
            d = load if load < stored else stored
            c = stored - d
            powered = d / load if load > 0 else 1.0
            v = reward_fn(
                fs_by_action[a] * powered, freq_by_action[a], before / capacity, c / capacity, d, h, capacity,
                rp[0], rp[1], rp[2], rp[3], rp[4], rp[5], rp[6], rp[7],
            )  # fmt: skip
            low, high, bad = _checked(v, low, high, bad)
            reward = min(max(v, -1.0), 1.0)  # np.clip(v, -1, 1) of a finite value
            s2 = min(int(c / capacity * n_bins), n_bins - 1)
            if day_night and dark[t + 1] > 0.5:
                s2 += n_bins
            _update_one(qb, vb, s, a, reward, s2, zeta, gamma)
            if record[RECORD_STATE]:
                state_out[b, t] = s
            if record[RECORD_ACTION]:
                action_out[b, t] = a
            if record[RECORD_CHARGE]:
                charge_out[b, t + 1] = c
            if record[RECORD_REWARD]:
                reward_out[b, t] = reward
            if record[RECORD_EPSILON]:
                eps_out[b, t] = e
            if record[RECORD_POLICY]:
                _policy_one(qb, policy_out[b, t])
            if delivered_out.shape[0] > 0:
                delivered_out[b - b0, t] = d
            if wasted_out.shape[0] > 0:
                wasted_out[b - b0, t] = raw - stored
            if unmet_out.shape[0] > 0:
                unmet_out[b - b0, t] = load - d
            if harvest_out.shape[0] > 0:
                harvest_out[b - b0, t] = h
            s = s2
        q[b] = qb
        visits[b] = vb
        seen[b] = sb
    checks[0], checks[1], checks[2] = low, high, bad


@njit(cache=True, error_model="numpy")
def buoy_model(node, soc, reward_fn, rp, counts, sums, checks):
    """The buoy's bin-level MDP counted on the planner's grid (:func:`replicate.planning.estimate_models`)
    for one reward: from charge ``soc[bin, c] * capacity`` at every step t of every weather w,
    every action a for one step; the same operations as the numpy step and reward.

    Fills ``counts[s, a, s']`` (int64, S x A x S; skipped when empty), where s is the grid bin
    (or, with ``day_night``, the state at the decision) and s' the state after, and
    ``sums[s, a]``, the rewards (clipped to [-1, 1]) added from 0.0 in the grid's C order (w, t,
    bin, c, a): numpy's order for a mean over the weathers, steps and charges and for
    ``bincount``'s weights. ``node`` as in :func:`buoy_runs`; ``reward_fn``, ``rp`` and ``checks``
    as in :func:`body_runs`.
    """
    harvest, dark, load_table, fs_by_action, freq_by_action, n_bins, day_night, _, capacity = node
    n_weathers = harvest.shape[0]
    n_steps, n_actions = load_table.shape
    n_charges = soc.shape[1]
    low, high, bad = checks[0], checks[1], checks[2]
    count = counts.shape[0] > 0
    for w in range(n_weathers):
        for t in range(n_steps):
            h = harvest[w, t]
            night_after = day_night and dark[t + 1] > 0.5
            for b in range(n_bins):
                for c in range(n_charges):
                    before = soc[b, c] * capacity
                    before_soc = before / capacity
                    s = b
                    if day_night:
                        s = min(int(soc[b, c] * n_bins), n_bins - 1)
                        if dark[t] > 0.5:
                            s += n_bins
                    raw = before + h  # the same for every action
                    stored = raw if raw < capacity else capacity
                    for a in range(n_actions):
                        load = load_table[t, a]
                        d = load if load < stored else stored
                        after = stored - d
                        after_soc = after / capacity
                        if count:
                            s2 = min(int(after_soc * n_bins), n_bins - 1)
                            if night_after:
                                s2 += n_bins
                            counts[s, a, s2] += 1
                        powered = d / load if load > 0 else 1.0
                        v = reward_fn(
                            fs_by_action[a] * powered, freq_by_action[a], before_soc, after_soc, d, h, capacity,
                            rp[0], rp[1], rp[2], rp[3], rp[4], rp[5], rp[6], rp[7],
                        )  # fmt: skip
                        low, high, bad = _checked(v, low, high, bad)
                        sums[s, a] += min(max(v, -1.0), 1.0)
    checks[0], checks[1], checks[2] = low, high, bad
