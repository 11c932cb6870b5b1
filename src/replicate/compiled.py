"""The engine's inner loop compiled with numba: the agent's act and update, the battery's
sub-steps, over the whole batch.

Each kernel does, run by run, the same floating-point operations in the same order as the
numpy reference (:class:`replicate.agent.BatchedQAgent`, :func:`replicate.models.battery.battery_step`
and the nodes' ``step``), so both engine paths give bit-identical numbers
(``tests/test_engine_paths.py``). Rewards are not compiled on this per-decision path: they stay
numpy functions of the step quantities, evaluated once per decision over the batch. The run
kernels (:func:`body_runs`, :func:`buoy_runs`) are the fused path of :mod:`replicate.fused`:
whole runs with the paper's own rewards (:func:`paper_reward`), run by run.

``cache=True`` keeps the compiled code on disk (in ``__pycache__``), so only the first run on
a machine pays the compile time (a few seconds). Without numba, :data:`AVAILABLE` is False
and the engine takes its numpy path. Small computations take the numpy path too until they add
up to what pays for loading numba (:func:`replicate.compile_cost.pays`).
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


@njit(cache=True)
def act(
    q, seen, n_seen, state, explore_u, random_action, tie_u, rows, epsilon_min, epsilon_max, k, action_out, eps_out
):
    """Epsilon-heuristic choice of every run, as ``BatchedQAgent.act``; fills action_out, eps_out.

    Args:
        q: Q-values (B, S, A); seen: visited states (B, S), updated; n_seen: their count (B,),
        updated; state: (B,); explore_u, random_action, tie_u: this decision's draws of each
        exploration stream (R,), run b taking row ``rows[b]``.
    """
    n_batch, n_states, n_actions = q.shape
    for b in range(n_batch):
        s = state[b]
        if not seen[b, s]:
            seen[b, s] = True
            n_seen[b] += 1
        # epsilon = min(epsilon_max, epsilon_min + k (S_max - S) / S_max), numpy's order
        e = epsilon_min + k * (n_states - n_seen[b]) / n_states
        if epsilon_max < e:
            e = epsilon_max
        eps_out[b] = e
        r = rows[b]
        if explore_u[r] <= e:
            action_out[b] = random_action[r]
            continue
        # greedy: the pick-th of the maximising actions, pick = min(floor(tie_u * count), count - 1)
        best = q[b, s, 0]
        for a in range(1, n_actions):
            if q[b, s, a] > best:
                best = q[b, s, a]
        count = 0
        for a in range(n_actions):
            if q[b, s, a] == best:
                count += 1
        pick = int(tie_u[r] * count)
        if pick > count - 1:
            pick = count - 1
        rank = 0
        chosen = 0
        for a in range(n_actions):
            if q[b, s, a] == best:
                if rank == pick:
                    chosen = a
                    break
                rank += 1
        action_out[b] = chosen


@njit(cache=True)
def update(q, visits, state, action, reward, next_state, zeta, gamma):
    """Q(s, a) += zeta / visited(s, a) * (r + gamma max_a' Q(s', a') - Q(s, a)), every run."""
    n_batch, _, n_actions = q.shape
    for b in range(n_batch):
        s, a, s2 = state[b], action[b], next_state[b]
        visits[b, s, a] += 1
        alpha = zeta / visits[b, s, a]
        best = q[b, s2, 0]
        for j in range(1, n_actions):
            if q[b, s2, j] > best:
                best = q[b, s2, j]
        target = reward[b] + gamma * best
        old = q[b, s, a]
        q[b, s, a] = old + alpha * (target - old)


@njit(cache=True)
def greedy_bits(q, out):
    """The set of maximising actions of every state as a bit set, out[b, s] (uint32)."""
    n_batch, n_states, n_actions = q.shape
    for b in range(n_batch):
        for s in range(n_states):
            best = q[b, s, 0]
            for a in range(1, n_actions):
                if q[b, s, a] > best:
                    best = q[b, s, a]
            bits = 0
            for a in range(n_actions):
                if q[b, s, a] == best:
                    bits |= 1 << a
            out[b, s] = bits


@njit(cache=True)
def battery_substeps(
    harvest,
    rows,
    first_column,
    load_by_action,
    action,
    charge,
    capacity,
    charge_out,
    delivered,
    wasted,
    unmet,
    consumed,
    harvested,
):
    """``k`` battery steps of every run (:func:`replicate.models.battery.battery_step`).

    Sub-step j of run b takes the harvest ``harvest[first_column + j, rows[b]]`` (a time-major
    copy of the environment's, so that a sub-step's harvests are contiguous) and the load
    ``load_by_action[action[b]]``. Fills charge_out (B,), delivered, wasted, unmet (B, k), and
    consumed, harvested (B,): the sums over sub-steps from 0, left to right, as Python's
    ``sum`` over the sub-step arrays.
    """
    n_batch, k = delivered.shape
    for b in range(n_batch):
        r = rows[b]
        load = load_by_action[action[b]]
        c = charge[b]
        total_delivered = 0.0
        total_harvest = 0.0
        for j in range(k):
            h = harvest[first_column + j, r]
            raw = c + h
            stored = raw if raw < capacity else capacity
            d = load if load < stored else stored
            delivered[b, j] = d
            wasted[b, j] = raw - stored
            unmet[b, j] = load - d
            c = stored - d
            total_delivered = total_delivered + d
            total_harvest = total_harvest + h
        charge_out[b] = c
        consumed[b] = total_delivered
        harvested[b] = total_harvest


@njit(cache=True)
def body_step(
    harvest,
    fm,
    rows,
    t,
    k,
    load_by_action,
    action,
    charge,
    capacity,
    period,
    min_period,
    fm_max,
    charge_out,
    delivered,
    wasted,
    unmet,
    consumed,
    harvested,
    perf,
    before_soc,
    after_soc,
    fm_out,
    fm_norm,
):
    """The body node's decision ``t`` of every run: :func:`battery_substeps` (sub-step load
    ``load_by_action``) and the step quantities of ``BodyNode._quantities``, each with numpy's
    operations in numpy's order (``period`` is each run's Ps as a float; ``harvest`` and ``fm``
    time-major, (n_substeps, R))."""
    battery_substeps(
        harvest,
        rows,
        t * k,
        load_by_action,
        action,
        charge,
        capacity,
        charge_out,
        delivered,
        wasted,
        unmet,
        consumed,
        harvested,
    )
    for b in range(charge.shape[0]):
        perf[b] = min_period / period[b] * (consumed[b] / (load_by_action[action[b]] * k))
        before_soc[b] = charge[b] / capacity
        after_soc[b] = charge_out[b] / capacity
        f = fm[t * k, rows[b]]
        fm_out[b] = f
        x = f / fm_max
        fm_norm[b] = x if x < 1.0 else 1.0


# --- whole runs: the fused path for the paper's own rewards ---------------------------------------
#: Reward codes of :func:`paper_reward` (:mod:`replicate.fused` builds them and their parameters).
R1, R2, R3, R4, R5, R6, R7 = 1, 2, 3, 4, 5, 6, 7

#: What the run kernels record, by position in their ``record`` flags.
RECORD_STATE, RECORD_ACTION, RECORD_CHARGE, RECORD_REWARD, RECORD_EPSILON, RECORD_POLICY = range(6)


@njit(cache=True, inline="always", error_model="numpy")
def paper_reward(code, rp, perf, before, after, consumed, harvested, fm_norm):
    """The paper's rewards on one step's scalars, each with numpy's operations in numpy's order
    (:mod:`replicate.rewards`); ``rp`` holds the parameters :mod:`replicate.fused` lays out."""
    if code == R1:  # beta * perf + (1 - beta) * delta, delta = B_r(t) - B_r(t-1), scaled unless rp[2] == 0
        delta = after - before
        if rp[2] != 0.0:
            delta = delta * rp[3]
        return rp[0] * perf + rp[1] * delta
    if code == R2:  # beta * perf + (1 - beta) * B
        return rp[0] * perf + rp[1] * after
    if code == R3:  # delta alone
        delta = after - before
        if rp[0] != 0.0:
            delta = delta * rp[1]
        return delta
    if code == R4:
        return perf * after
    if code == R5:  # cos((N(Fm) - E) / 2), E by the reading rp[0]: 0 consumption, 1 net, 2 delta
        if rp[0] == 0.0:
            energy = consumed / rp[1]
        elif rp[0] == 1.0:
            energy = (consumed - harvested) / rp[1]
        else:
            energy = after - before
            if rp[2] != 0.0:
                energy = energy * rp[3]
        return math.cos((fm_norm - energy) / 2)
    if code == R6:  # rho_i by the band of B: rho[3 - digitize(B, bands)], bands rp[4:7]
        band = 0
        for j in range(3):
            if after >= rp[4 + j]:
                band += 1
        weight = rp[3 - band]
        return perf * weight + after * (1 - weight)
    # R7
    return perf * after + after * (1 - after)


@njit(cache=True, inline="always", error_model="numpy")
def _act_one(q, seen, s, n_seen, u, random_action, tie_u, epsilon_min, epsilon_max, k):
    """:func:`act` for one run, its tables ``q`` (S, A) and ``seen`` (S,); returns (action,
    epsilon, n_seen)."""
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
    """:func:`update` for one run, its tables ``q`` and ``visits`` (S, A)."""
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
    """:func:`greedy_bits` of one run's ``q`` (S, A) into ``out_row`` (S,)."""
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
def _clipped(v):
    """np.clip(v, -1, 1) of a finite value."""
    if v < -1.0:
        return -1.0
    if v > 1.0:
        return 1.0
    return v


@njit(cache=True, inline="always", error_model="numpy")
def _checked(v, low, high, bad):
    """(min, max, non-finite count) of the raw rewards so far, with ``v``: the caller tells
    from them when the per-decision path must run instead and say what went wrong."""
    if not math.isfinite(v):
        bad += 1
    if v < low:
        low = v
    if v > high:
        high = v
    return low, high, bad


@njit(cache=True, error_model="numpy")
def body_runs(
    harvest,
    fm,
    rows,
    b0,
    b1,
    n_steps,
    k,
    load_by_action,
    period,
    min_period,
    fm_max,
    fm_low,
    fm_high,
    capacity,
    explore_u,
    random_action,
    tie_u,
    epsilon_min,
    epsilon_max,
    eps_k,
    zeta,
    gamma,
    code,
    rp,
    q,
    visits,
    seen,
    charge0,
    record,
    state_out,
    action_out,
    charge_out,
    reward_out,
    eps_out,
    policy_out,
    delivered_out,
    wasted_out,
    unmet_out,
    short_out,
    checks,
):
    """Runs ``b0 .. b1 - 1`` of the body node with a paper reward, whole: per decision the
    act, the sub-steps and quantities of :func:`body_step`, the reward, the update; the same
    operations in the same order as the per-decision path, run by run.

    ``harvest`` and ``fm`` are the environment's (R, n_substeps) arrays, the draws (R, T), run
    ``b`` taking row ``rows[b]``; the (B, T) outputs are written where ``record`` says, the
    sub-step logs ``(b1 - b0, T, k)`` from row 0 when their first dimension is not 0, and
    ``short_out[b - b0]`` is set to 1 when run b's battery ran short (a sub-step delivered less
    than its load: where the sparse logs differ from their value per action).
    """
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
            x = fm[r, t * k] / fm_max
            fm_norm = x if x < 1.0 else 1.0
            v = paper_reward(code, rp, perf, before / capacity, c / capacity, total_delivered, total_harvest, fm_norm)
            low, high, bad = _checked(v, low, high, bad)
            reward = _clipped(v)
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
def buoy_runs(
    harvest,
    dark,
    load_table,
    fs_by_action,
    n_bins,
    day_night,
    rows,
    b0,
    b1,
    n_steps,
    capacity,
    explore_u,
    random_action,
    tie_u,
    epsilon_min,
    epsilon_max,
    eps_k,
    zeta,
    gamma,
    code,
    rp,
    q,
    visits,
    seen,
    charge0,
    record,
    state_out,
    action_out,
    charge_out,
    reward_out,
    eps_out,
    policy_out,
    delivered_out,
    wasted_out,
    unmet_out,
    harvest_out,
    checks,
):
    """Runs ``b0 .. b1 - 1`` of the buoy with a paper reward, whole: per decision the act, the
    battery step of :func:`battery_substeps` (one sub-step, load ``load_table[t, a]``), the
    quantities of ``Buoy._quantities``, the reward, the update; the same operations in the
    same order as the per-decision path, run by run. The logs are ``(b1 - b0, T)``, from row 0,
    written when their first dimension is not 0."""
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
            # (R5 takes the body node's quantities: it is never given a code here)
            v = paper_reward(code, rp, fs_by_action[a] * powered, before / capacity, c / capacity, d, h, 0.0)
            low, high, bad = _checked(v, low, high, bad)
            reward = _clipped(v)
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
def buoy_model(
    harvest, dark, load_table, fs_by_action, n_bins, day_night, capacity, soc, codes, rps, counts, sums, checks
):
    """The buoy's bin-level MDP counted on the planner's grid (:func:`replicate.planning.estimate_models`):
    from charge ``soc[bin, c] * capacity`` at every step t of every weather w, every action a
    for one step; the same operations as the numpy step and rewards.

    Fills ``counts[s, a, s']`` (int64, S x A x S), where s is the grid bin (or, with
    ``day_night``, the state at the decision) and s' the state after, and ``sums[arm, s, a]``,
    the arms' rewards (clipped to [-1, 1]) added from 0.0 in the grid's C order (w, t, bin, c,
    a): numpy's order for a mean over the weathers, steps and charges and for ``bincount``'s
    weights. ``checks`` as in :func:`body_runs`.
    """
    n_weathers = harvest.shape[0]
    n_steps, n_actions = load_table.shape
    n_charges = soc.shape[1]
    low, high, bad = checks[0], checks[1], checks[2]
    for i in range(codes.shape[0]):  # one pass per arm: its reward's branch is the same all pass long
        code, rp = codes[i], rps[i]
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
                            if i == 0:
                                s2 = min(int(after_soc * n_bins), n_bins - 1)
                                if night_after:
                                    s2 += n_bins
                                counts[s, a, s2] += 1
                            powered = d / load if load > 0 else 1.0
                            v = paper_reward(code, rp, fs_by_action[a] * powered, before_soc, after_soc, d, h, 0.0)
                            low, high, bad = _checked(v, low, high, bad)
                            sums[i, s, a] += _clipped(v)
    checks[0], checks[1], checks[2] = low, high, bad
