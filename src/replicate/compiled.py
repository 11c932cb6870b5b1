"""The engine's inner loop compiled with numba: the agent's act and update, the battery's
sub-steps, over the whole batch.

Each kernel does, run by run, the same floating-point operations in the same order as the
numpy reference (:class:`replicate.agent.BatchedQAgent`, :func:`replicate.models.battery.battery_step`
and the nodes' ``step``), so both engine paths give bit-identical numbers
(``tests/test_engine_paths.py``). Rewards are not compiled: they stay numpy functions of the
step quantities, evaluated once per decision over the batch.

``cache=True`` keeps the compiled code on disk (in ``__pycache__``), so only the first run on
a machine pays the compile time (a few seconds). Without numba, :data:`AVAILABLE` is False
and the engine takes its numpy path.
"""

from __future__ import annotations

try:
    from numba import njit

    AVAILABLE = True
except ImportError:  # numba missing or broken: the engine falls back to numpy
    AVAILABLE = False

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
