"""A reward tried on a node before anything runs: every action, every state, an empty and a
full battery, no harvest, and realistic draws; each failure in one line that names the reward,
what failed, at which inputs, and a hint where one helps.

The command line calls :func:`validate_rewards` for every reward of a run before simulating,
so a student's mistake (a NaN at an empty battery, code that only works on scalars, values
outside [-1, 1]) stops the run with exit code 2 and nothing written, instead of a traceback
late in the run or, worse, a silent wrong number.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from replicate.errors import RewardError
from replicate.rewards import RANGE_TOLERANCE, describe_failure


def _harvest_field(env) -> str:
    names = [f.name for f in dataclasses.fields(env) if f.name.startswith("harvest")]
    if not names:
        raise TypeError(f"{type(env).__name__} has no harvest array")
    return names[0]


def probe_quantities(node, n_random: int = 64, seed: int = 0) -> dict[str, np.ndarray]:
    """Step quantities of ``node`` on its boundaries and on random draws, as 1-D arrays.

    The boundary cases are every action x every state x a battery that is empty, nearly
    empty, half full and full (on the buoy, where the state is the battery bin, the charge
    also runs through the middle of every bin) x the sampled harvest and no harvest at all.
    The random cases are steps of sampled environments from uniformly random charges.
    Constants of the node (``capacity_mah`` ...) stay scalars, as the engine passes them.
    """
    from replicate.engine import sample_quantities

    # one day is enough to meet every state, and without the cache nothing is written before
    # the run has been checked
    node = dataclasses.replace(node, days=1, **({"cache_dir": None} if hasattr(node, "cache_dir") else {}))
    runs = np.arange(8)
    env = node.sample_environment(seed, runs)
    dry = dataclasses.replace(env, **{_harvest_field(env): np.zeros_like(getattr(env, _harvest_field(env)))})
    # one (row, decision) per state of the node, found in the sampled environments
    places = {}
    for t in range(node.n_steps):
        states = np.asarray(node.observe(env, t, node.battery.initial_charge(len(runs)), runs))
        for row, s in enumerate(states.tolist()):
            places.setdefault(s, (row, t))
        if len(places) == node.n_states:
            break
    levels = [0.0, 0.01, 0.5, 1.0] + [(b + 0.5) / node.n_states for b in range(node.n_states)]
    rows, ts, actions, charges = [], [], [], []
    for row, t in places.values():
        for a in range(node.n_actions):
            for level in levels:
                rows.append(row), ts.append(t), actions.append(a), charges.append(level * node.battery.capacity)
    rows, ts, actions, charges = map(np.asarray, (rows, ts, actions, charges))
    parts = [node.step(environment, ts, actions, charges, rows)[1] for environment in (env, dry)]
    random = sample_quantities(node, n=n_random, seed=seed)
    out = {}
    for k, v in parts[0].items():
        if np.ndim(v) == 0:  # a constant of the node (capacity ...): a scalar, as the engine passes it
            out[k] = v
        else:
            out[k] = np.concatenate(
                [
                    np.broadcast_to(parts[0][k], rows.shape),
                    np.broadcast_to(parts[1][k], rows.shape),
                    np.broadcast_to(random[k], (n_random,)),
                ]
            )
    return out


def _number(x: float) -> str:
    text = f"{x:.4g}"
    return text if any(c in text for c in ".en") else text + ".0"


def _inputs_at(quantities: dict, names, index: int) -> str:
    return ", ".join(
        f"{k}={_number(float(np.ravel(quantities[k])[index if np.ndim(quantities[k]) else 0]))}" for k in names
    )


def validate_reward(reward, quantities: dict, params: dict | None = None, *, allow_out_of_range: bool = False):
    """Try ``reward`` on ``quantities`` (from :func:`probe_quantities`); raise a one-line
    :class:`RewardError` on the first problem, naming the inputs where it happens.

    Args:
        reward: a registry name, ``file.py:function`` spec, Reward or function.
        quantities: step quantities, 1-D arrays of one length.
        params: the run's reward parameters.
        allow_out_of_range: values outside [-1, 1] are allowed (the run clips them).

    Returns:
        The Reward.
    """
    from replicate.rewards import get_reward

    reward = get_reward(reward)
    params = dict(params or {})
    taken, fixed = reward.bind(quantities.keys(), params)
    n = max(np.size(v) for v in quantities.values())
    name = f"reward {reward.name}"
    try:
        with np.errstate(all="ignore"):  # a NaN or inf is reported below, with where it happens
            value = reward.fn(**{k: quantities[k] for k in taken}, **fixed)
    except Exception as exc:  # the student's code failed: say why, with a hint, in one line
        raise RewardError(describe_failure(reward.name, exc, {k: quantities[k] for k in taken})) from None
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RewardError(
            f"{name} returned {type(value).__name__}, not numbers: it must return one number per step"
        ) from None
    if arr.shape not in ((), (n,)):
        raise RewardError(
            f"{name} returned shape {arr.shape}; it must return shape ({n},) (one value per step) or a scalar"
        )
    arr = np.broadcast_to(arr, (n,))
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        kind = "NaN" if np.isnan(arr[i]) else ("inf" if arr[i] > 0 else "-inf")
        raise RewardError(
            f"{name} returned {kind} at {_inputs_at(quantities, taken, i)} "
            f"({int(bad.sum())} of {n} probe steps non-finite)"
        )
    outside = (arr < -1 - RANGE_TOLERANCE) | (arr > 1 + RANGE_TOLERANCE)
    if not allow_out_of_range and outside.any():
        i = int(np.argmax(outside))
        raise RewardError(
            f"{name} returned values in [{arr.min():.3g}, {arr.max():.3g}], e.g. {arr[i]:.3g} at "
            f"{_inputs_at(quantities, taken, i)}; rewards must lie in [-1, 1] "
            "(rescale it, or set clip_rewards=true to clip as the paper does)"
        )
    return reward


def validate_rewards(node, rewards, params: dict | None = None, *, allow_out_of_range: bool = False) -> list:
    """:func:`validate_reward` for every reward of a run on ``node``'s probe quantities."""
    quantities = probe_quantities(node)
    return [validate_reward(r, quantities, params, allow_out_of_range=allow_out_of_range) for r in rewards]
