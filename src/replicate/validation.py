"""The reward checker, with one set of messages: :func:`check_reward` before a run (the command
line, the Gymnasium envs, a notebook); every value it and the engine see passes
:func:`replicate.errors.check_value`.

A reward is an elementwise numpy function of one decision step's quantities. Before a run,
:func:`check_reward` tries it on a node's probe (:func:`probe_quantities`: every action, every
state, an empty and a full battery, no harvest, and realistic draws) and checks, in order:
its arguments bind (step quantities or ``reward_params``), it runs, it returns numbers of the
batch's shape, its value at a step depends on that step's inputs alone (the probe, a
permutation of it and single steps agree), it is finite, and it lies in [-1, 1] (the paper's
range, "to avoid divergence in the Q-values") beyond rounding unless the run clips. The value
checks are :func:`replicate.errors.check_value`'s, which also checks every decision's values
during a run, at the cost of a min and a max.

Each failure is one line that names the reward, what was wrong, where, and what to write
instead; the command line prints it and exits with code 2 before anything is written.
"""

from __future__ import annotations

import dataclasses
import difflib

import numpy as np

from replicate.errors import ConfigError, RewardError, Stopped, as_text, at_step, check_value, describe_failure
from replicate.models.quantities import sample_quantities
from replicate.rewards import PAPER_PARAMS, REWARDS, get_reward, same_value

#: Relative and absolute tolerance of the elementwise check (a SIMD loop may round a value's
#: last digit differently from the scalar loop that finishes an array).
_SAME = dict(rtol=1e-9, atol=1e-12, equal_nan=True)


def _kind(value) -> str | None:
    """``"a number"``, ``"a string"``, ``"a list"``, or None (booleans, None, anything else)."""
    kinds = ((bool, None), ((int, float, np.number), "a number"), (str, "a string"), ((list, tuple), "a list"))
    return next((kind for types, kind in kinds if isinstance(value, types)), None)


def _parameter_at_fault(reward, fixed: dict, params: dict):
    """The ConfigError for a parameter of another kind than the reward's own default (a list
    where it defaults to a number), the likely cause of a failure, named by the key that set it
    (``reward_params.<reward>.<key>`` or the shared ``reward_params.<key>``); None if there is none."""
    section = next((v for k, v in params.items() if isinstance(v, dict) and k.lower() == reward.name.lower()), {})
    for p in reward.arguments:
        if p.name in fixed and _kind(p.default) and _kind(fixed[p.name]) and _kind(p.default) != _kind(fixed[p.name]):
            own = p.name in section
            how = "" if own else f" (set it for this reward alone with +reward_params.{reward.name}.{p.name}=VALUE)"
            key = f"reward_params.{reward.name}.{p.name}" if own else f"reward_params.{p.name}"
            return ConfigError(
                key, fixed[p.name], f"{_kind(p.default)} for reward {reward.name}, like its default {p.default!r}{how}"
            )
    return None


def check_reward(reward, quantities, params: dict | None = None, *, allow_out_of_range=None):
    """Check a reward on sample step quantities: every check of the module docstring.

    Args:
        reward: a registry name, ``file.py:function`` spec, Reward or function.
        quantities: step quantities (1-D arrays of one length, constants as scalars), e.g. from
            :func:`probe_quantities`; or a node (``BodyNode()``), whose probe is then used and
            whose quantities' units the messages give.
        params: the run's reward parameters (default: none, so the function's defaults apply).
        allow_out_of_range: values outside [-1, 1] pass (the run clips them); default: whether
            :func:`clipping` is on.

    Returns:
        The Reward.

    Raises:
        RewardError, or ConfigError on a parameter: one line that says what is wrong.
    """
    reward = get_reward(reward)
    record = getattr(quantities, "step_quantities", None)  # a node: its probe, and units in the messages
    quantities = quantities if record is None else probe_quantities(quantities)
    taken, fixed = reward.bind(quantities.keys() if record is None else record, dict(params or {}))
    n = max((np.size(v) for v in quantities.values() if np.ndim(v)), default=1)

    def run(rows):
        inputs = {k: (np.asarray(quantities[k])[rows] if np.ndim(quantities[k]) else quantities[k]) for k in taken}
        try:
            with np.errstate(all="ignore"):  # a NaN or inf is reported by check_value, with where it happens
                return inputs, reward.fn(**inputs, **fixed)
        except Stopped:
            raise
        except (Exception, SystemExit) as exc:  # the student's code failed: say why, with a hint, in one line
            raise RewardError(describe_failure(reward.name, exc, inputs, fixed)) from None

    try:
        inputs, value = run(slice(None))
        check_value(reward.name, value, (n,), inputs, allow_out_of_range)
    except RewardError as exc:  # a parameter of the wrong kind is the likelier cause: name its key
        raise _parameter_at_fault(reward, fixed, dict(params or {})) or exc from None
    arr = np.asarray(value, dtype=float)
    perm = np.random.default_rng(0).permutation(n)
    cases = [(perm, "in a permutation of the batch")] + [
        (np.array([i]), "alone") for i in sorted({0, n // 2, n - 1, int(np.argmin(arr)), int(np.argmax(arr))})
    ]
    for rows, how in cases:
        again = np.asarray(run(rows)[1], dtype=float)
        same = again.shape == rows.shape and np.isclose(again, arr[rows], **_SAME)
        if not np.all(same):
            j = int(np.argmin(np.broadcast_to(same, rows.shape)))
            got = np.ravel(again)[j] if again.size else float("nan")
            raise RewardError(
                f"reward {reward.name} is not elementwise:{at_step(inputs, (n,), rows[j])} it gives {as_text(arr[rows[j]])} "
                f"in the batch but {as_text(got)} {how}; compute each step's value from that step's inputs alone "
                "(divide by a bound known in advance, not x.max() or np.mean(x))"
            )
    return reward


def validate_rewards(node, rewards, params: dict | None = None, *, allow_out_of_range=None) -> list:
    """:func:`check_reward` for every reward of a run on ``node``'s probe quantities."""
    quantities = probe_quantities(node)
    return [check_reward(r, quantities, params, allow_out_of_range=allow_out_of_range) for r in rewards]


def probe_quantities(node, n_random: int = 64, seed: int = 0) -> dict[str, np.ndarray]:
    """Step quantities of ``node`` on its boundaries and on random draws, as 1-D arrays.

    The boundary cases are every action x every state x a battery that is empty, nearly
    empty, half full and full (on the buoy, where the state is the battery bin, the charge
    also runs through the middle of every bin) x the sampled harvest and no harvest at all.
    The random cases are steps of sampled environments from uniformly random charges.
    Constants of the node (``capacity_mah`` ...) stay scalars, as the engine passes them.
    """
    # one day is enough to meet every state, and without the cache nothing is written before
    # the run has been checked
    node = dataclasses.replace(node, days=1, **({"cache_dir": None} if node.cache_dir is not None else {}))
    runs = np.arange(8)
    env = node.sample_environment(seed, runs)
    harvest = next((f.name for f in dataclasses.fields(env) if f.name.startswith("harvest")), None)
    if harvest is None:
        raise TypeError(f"{type(env).__name__} has no harvest array")
    dry = dataclasses.replace(env, **{harvest: np.zeros_like(getattr(env, harvest))})
    # one (row, decision) per state of the node, found in the sampled environments
    places = {}
    for t in range(node.n_steps):
        states = np.asarray(node.observe(env, t, node.battery.initial_charge(len(runs)), runs))
        for row, s in enumerate(states.tolist()):
            places.setdefault(s, (row, t))
        if len(places) == node.n_states:
            break
    levels = [0.0, 0.01, 0.5, 1.0] + [(b + 0.5) / node.n_states for b in range(node.n_states)]
    grid = [(row, t, a, level) for row, t in places.values() for a in range(node.n_actions) for level in levels]
    rows, ts, actions, soc = (np.array(column) for column in zip(*grid))
    charges = soc * node.battery.capacity
    parts = [node.step(environment, ts, actions, charges, rows)[1] for environment in (env, dry)]
    parts.append(sample_quantities(node, n=n_random, seed=seed))
    sizes = (rows.size, rows.size, n_random)
    return {  # a constant of the node (capacity ...) stays a scalar, as the engine passes it
        k: v if np.ndim(v) == 0 else np.concatenate([np.broadcast_to(p[k], (n,)) for p, n in zip(parts, sizes)])
        for k, v in parts[0].items()
    }


# --- the run's choice of rewards and parameters ------------------------------------------------
def check_rewards_fit_node(rewards, node) -> None:
    """A reward made for one node (``Reward.node``) is refused on another (R6 on the body node)."""
    for spec in rewards:
        reward = get_reward(spec)
        if reward.node is not None and reward.node != node.name:
            own = [r.name for r in REWARDS.values() if r.node == node.name and r.equation]  # the paper's
            paper = f"{own[0]}-{own[-1]}" if len(own) > 2 else ", ".join(own)
            allowed = f"the paper's {paper} or your own" if own else "your own"
            hint = f"; {reward.name} is for the {reward.node} node (node={reward.node})"
            raise ConfigError("rewards", spec, f"rewards for the {node.name} node: {allowed}{hint}")


def check_reward_params(rewards, params: dict) -> None:
    """Refuse a ``reward_params`` key that no reward of the run takes, with its nearest name.

    Only keys that are new or differ from the paper's (:data:`replicate.rewards.PAPER_PARAMS`)
    are checked: a setting no reward reads cannot change a number. A section named after a
    reward of the run (``reward_params.r8.beta``) sets parameters of that reward alone.
    """
    rewards = [get_reward(spec) for spec in rewards]
    if any(a.kind == a.VAR_KEYWORD for r in rewards for a in r.arguments):
        return  # takes anything
    takes = {r.name: [a.name for a in r.arguments] for r in rewards}
    defaulted = {r.name: [a.name for a in r.arguments if a.default is not a.empty] for r in rewards}
    said = "; ".join(f"{name} takes {', '.join(names) or 'none'}" for name, names in defaulted.items())
    sections = {name.lower(): name for name in takes}
    for key, value in params.items():
        section = sections.get(key.lower()) if isinstance(value, dict) else None
        for inner, v in value.items() if section else [(key, value)]:
            if inner in (takes[section] if section else sum(takes.values(), [])) or (
                not section and inner in PAPER_PARAMS and same_value(PAPER_PARAMS[inner], v)
            ):
                continue  # taken, or the paper's value that every run carries
            near = difflib.get_close_matches(
                inner, defaulted[section] if section else sorted(sum(defaulted.values(), []))
            )
            who = f"reward {section} does not take it" if section else "no reward of this run takes it"
            hint = f"{who}{f' (did you mean {near[0]}?)' if near else ''}; {said}"
            where = f"reward_params.{key}" + (f".{inner}" if section else "")
            raise ConfigError(where, v, hint, f"{where}: {hint}")  # the key and the hint, as an unknown key's
