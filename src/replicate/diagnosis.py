"""Reward diagnosis before any learning: the optimal policy a reward asks for, and whether it
can adapt at all.

A reward can only make the node adapt its energy use to the situation if the action it makes
best differs between states. This module computes, for a reward (with its parameters) on any
:class:`~replicate.models.node.Node`, the optimal policy *from the model*, without running
Q-learning, as the node's ``optimum`` says:

* ``"immediate"`` (the body node): the oracle argmax_a E[r | s, a], the expected immediate
  reward per state s (the wearer's activity evolves whatever the node does, so an action
  changes only its own step's reward, and a reward that reads the battery by a negligible
  amount). The expectation is over the steps of ``n_runs`` deployments simulated under a
  uniformly random policy (runs 10**6 ... of the seed, apart from the experiments' runs), each
  step replayed with every action from the charge the run had (:func:`counterfactual_rewards`),
  so rewards reading the battery see realistic levels; :func:`expected_immediate_reward` does
  the same over a finished simulation's steps;
* ``"value_iteration"`` (the buoy): value iteration on the estimated bin-level MDP
  (:func:`replicate.planning.estimate_model`), Q*(s, a) for the agent's gamma.

The reward *adapts* when no single action is (near-)optimal in every state: within
``tie_tolerance`` of the best value, the sets of optimal actions of the states have no action
in common. The gap between the best and the second-best action of each state makes near-ties
visible. Given a finished simulation, :func:`learned_agreement` puts the learned greedy policy
beside the optimal one.

This is the report's argument that R1-R4 cannot adapt on the body node (the same action is
best whatever the wearer does), as a check any reward can be put through.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from replicate import seeding
from replicate.engine import Arm, Simulation, greedy_sets
from replicate.errors import ConfigError, RewardError, check_int

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd

#: First run index of the diagnosis' sampled environments, apart from the experiments' runs
#: (as :func:`replicate.planning.estimate_model` does).
FIRST_RUN = 10**6
#: Relative tolerance under which two actions' values count as tied.
TIE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Diagnosis:
    """What a reward asks for on a node, from the model.

    Attributes:
        label: the reward's label (``R1``, ``r8`` ...).
        node: the node's name (``"body"``, ``"buoy"`` ...).
        criterion: what the optimum maximises: ``"E[r | s, a]"`` or ``"Q*(s, a)"``.
        expected_reward: expected immediate reward r(s, a), shape (S, A); NaN in a state never
            sampled.
        value: the criterion per state and action, shape (S, A) (``expected_reward``, or Q*).
        samples: steps behind each state's estimate, shape (S,).
        tie_tolerance: values within ``tie_tolerance * max(1, max |value|)`` of a state's best
            count as optimal.
    """

    label: str
    node: str
    criterion: str
    expected_reward: np.ndarray
    value: np.ndarray
    samples: np.ndarray
    tie_tolerance: float = TIE_TOLERANCE

    @property
    def sampled(self) -> np.ndarray:
        """States with an estimate, shape (S,) bool."""
        return ~np.isnan(self.value).all(axis=1)

    @property
    def tolerance(self) -> float:
        finite = np.abs(self.value[np.isfinite(self.value)])
        return self.tie_tolerance * max(1.0, float(finite.max()) if finite.size else 1.0)

    @property
    def optimal_sets(self) -> np.ndarray:
        """Actions within the tolerance of each state's best value, shape (S, A) bool."""
        v = np.where(np.isnan(self.value), -np.inf, self.value)
        return (v >= v.max(axis=1, keepdims=True) - self.tolerance) & self.sampled[:, None]

    @property
    def policy(self) -> np.ndarray:
        """The optimal action index (0-based) per state, the first of ties; -1 if never sampled."""
        v = np.where(np.isnan(self.value), -np.inf, self.value)
        return np.where(self.sampled, v.argmax(axis=1), -1)

    @property
    def gap(self) -> np.ndarray:
        """Best minus second-best value per state, shape (S,); 0 for a tie, NaN if never sampled."""
        v = np.sort(np.where(np.isnan(self.value), -np.inf, self.value), axis=1)
        with np.errstate(invalid="ignore"):
            return np.where(self.sampled, v[:, -1] - v[:, -2], np.nan)

    @property
    def adapts(self) -> bool:
        """Whether the optimal action depends on the state: no action is optimal in every
        sampled state (ties included)."""
        sets = self.optimal_sets[self.sampled]
        return bool(sets.shape[0] > 1 and not sets.all(axis=0).any())


def random_policy_rollout(node, seed: int, n_runs: int) -> tuple[object, np.ndarray, np.ndarray, np.ndarray]:
    """Deployments of ``node`` under a uniformly random policy, without learning.

    Runs ``FIRST_RUN .. FIRST_RUN + n_runs - 1`` of ``seed``: their environment stream gives
    the environment, their exploration stream the actions.

    Returns:
        (env, rows, states of shape (n, T), charge before each step and after the last,
        shape (n, T + 1)).
    """
    n_runs = check_int("options.n_runs", n_runs, minimum=1)
    runs = np.arange(FIRST_RUN, FIRST_RUN + n_runs)
    env = node.sample_environment(seed, runs)
    T, A = node.n_steps, node.n_actions
    actions = np.stack([seeding.stream(seed, int(run), seeding.EXPLORATION).integers(A, size=T) for run in runs])
    rows = np.arange(n_runs)
    charge = np.empty((n_runs, T + 1))
    states = np.empty((n_runs, T), dtype=np.int64)
    charge[:, 0] = node.battery.initial_charge(n_runs)
    for t in range(T):
        states[:, t] = node.observe(env, t, charge[:, t], rows)
        charge[:, t + 1], _, _ = node.step(env, t, actions[:, t], charge[:, t], rows)
    return env, rows, states, charge


def counterfactual_rewards(node, arm: Arm, env, rows, charge) -> np.ndarray:
    """The reward every action would have earned at every step, replayed from the charge each
    run had, so that rewards reading the battery see the levels the runs saw.

    Args:
        env, rows: the sampled environment and each run's row in it, shape (n,).
        charge: charge before each step, shape (n, >= T).

    Returns:
        Rewards as the engine computes them, shape (n, T, A).
    """
    T, A = node.n_steps, node.n_actions
    n = len(rows)
    _, quantities, _ = node.step(
        env,
        np.arange(T)[None, :, None],
        np.arange(A)[None, None, :],
        np.asarray(charge)[:, :T, None],
        np.asarray(rows)[:, None, None],
    )
    evaluate = arm.reward.evaluator(quantities.keys(), arm.params)
    value = np.broadcast_to(evaluate(quantities), (n, T, A))
    if not np.isfinite(value).all():
        raise RewardError(f"reward {arm.label} returned non-finite values")
    return value


def expected_by_state(rewards, states, n_states: int) -> tuple[np.ndarray, np.ndarray]:
    """E[r | s, a] pooled over runs and steps.

    Args:
        rewards: shape (n, T, A).
        states: shape (n, T).

    Returns:
        (expected reward of shape (S, A), NaN for a state never seen; steps per state, (S,)).
    """
    states = np.asarray(states).ravel()
    flat = np.asarray(rewards).reshape(states.size, -1)
    counts = np.bincount(states, minlength=n_states)
    sums = np.stack([np.bincount(states, weights=flat[:, a], minlength=n_states) for a in range(flat.shape[1])], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts[:, None] > 0, sums / counts[:, None], np.nan), counts


def expected_immediate_reward(node, sim: Simulation, arm_index: int) -> np.ndarray:
    """E[r | s, a] of one arm of a finished simulation, pooled over its runs and steps, shape
    (S, A); NaN in a state never visited."""
    sl = sim.arm_slice(arm_index)
    rewards = counterfactual_rewards(node, sim.arms[arm_index], sim.env, sim.rows[sl], sim.charge[sl])
    return expected_by_state(rewards, sim.state[sl], node.n_states)[0]


def oracle_policy(expected: np.ndarray) -> np.ndarray:
    """argmax_a E[r | s, a] per state, shape (S,); -1 for a state never visited."""
    policy = np.nanargmax(np.where(np.isnan(expected), -np.inf, expected), axis=1)
    return np.where(np.isnan(expected).all(axis=1), -1, policy)


def _immediate(node, arm: Arm, seed: int, gamma: float, n_runs: int | None):
    env, rows, states, charge = random_policy_rollout(node, seed, 100 if n_runs is None else n_runs)
    expected, counts = expected_by_state(counterfactual_rewards(node, arm, env, rows, charge), states, node.n_states)
    return "E[r | s, a]", expected, expected, counts


def _value_iteration(node, arm: Arm, seed: int, gamma: float, n_runs: int | None):
    from replicate.planning import estimate_model

    n_runs = 20 if n_runs is None else check_int("options.n_runs", n_runs, minimum=1)
    model = estimate_model(node, arm, seed, n_weathers=n_runs, gamma=gamma)
    return "Q*(s, a)", model.r, model.q, np.full(node.n_states, n_runs)


#: A node's ``optimum`` -> (node, arm, seed, gamma, n_runs) -> (criterion, r(s, a), value, samples).
OPTIMA = {"immediate": _immediate, "value_iteration": _value_iteration}


def diagnose(
    node, arm, seed: int = 0, gamma: float = 0.8, n_runs: int | None = None, tie_tolerance: float = TIE_TOLERANCE
) -> Diagnosis:
    """The optimal policy of one reward on ``node`` from the model, before any learning.

    Args:
        node: a :class:`~replicate.models.node.Node`; its ``optimum`` chooses the method.
        arm: an :class:`~replicate.engine.Arm` (or a reward spec, run with its defaults).
        seed: seed of the sampled environments.
        gamma: discount factor of value iteration (the agent's gamma, paper: 0.8).
        n_runs: ``"immediate"``: random-policy deployments sampled (default 100);
            ``"value_iteration"``: weathers of the model (default 20, those of the
            learning-time experiments' optimum).
        tie_tolerance: relative tolerance of ties (see :class:`Diagnosis`).
    """
    arm = arm if isinstance(arm, Arm) else Arm.make(arm)
    if node.optimum not in OPTIMA:
        raise ConfigError(f"{node.name}.optimum", node.optimum, "one of " + ", ".join(OPTIMA))
    criterion, expected, value, samples = OPTIMA[node.optimum](node, arm, seed, gamma, n_runs)
    return Diagnosis(arm.label, node.name, criterion, expected, value, samples, tie_tolerance)


def learned_agreement(diagnosis: Diagnosis, sim: Simulation, arm_index: int) -> pd.DataFrame:
    """The learned greedy policy at the end of each run beside the optimal one, per state.

    Where several actions tie for a run's largest Q-value the agent picks uniformly among them,
    so a run agrees with probability |greedy set & optimal set| / |greedy set|.

    Returns:
        One row per state: ``learned_agreement`` (mean over runs of that probability),
        ``learned_action`` (1-based, the action the runs' greedy choices pick most often) and
        ``visited_fraction`` (runs that visited the state at least once).
    """
    import pandas as pd

    sl = sim.arm_slice(arm_index)
    A = sim.q.shape[2]
    if sim.policy is not None:
        sets = greedy_sets(sim.policy[sl, -1], A)  # (n, S, A)
    else:
        q = sim.q[sl]
        sets = q == q.max(axis=2, keepdims=True)
    share = sets / sets.sum(axis=2, keepdims=True)  # the agent's chance of each action
    agreement = (share * diagnosis.optimal_sets[None]).sum(axis=2).mean(axis=0)
    S = sets.shape[1]
    visited = np.stack([np.bincount(s, minlength=S) > 0 for s in sim.state[sl]]).mean(axis=0)
    return pd.DataFrame(
        {
            "state": np.arange(S),
            "learned_agreement": agreement,
            "learned_action": share.sum(axis=0).argmax(axis=1) + 1,
            "visited_fraction": visited,
        }
    )


def learned_outcomes(node, sim: Simulation, seed: int = 0) -> pd.DataFrame:
    """What each reward's learning did on ``node``, compared on the same environments: one row
    per reward x metric, its mean over runs with a 95 % BCa interval, and the paired difference
    against the first reward (run k of every reward sees the same environment).

    Metrics, per run: ``mean_<action>`` (the mean physical value of the executed actions, the
    first of ``node.describe_actions()``; the 1-based action without one), ``final_soc``,
    ``min_soc``, ``fraction_below_25`` (decisions ending below 25 %) and ``emptied`` (1 if the
    battery ran empty).
    """
    import pandas as pd

    from replicate.paper import CRITICAL_SOC
    from replicate.stats import mean_ci

    name, values = next(iter(node.describe_actions().items()), ("action", np.arange(1, node.n_actions + 1)))
    metrics = []
    for i in range(len(sim.arms)):
        sl = sim.arm_slice(i)
        soc = sim.charge[sl] / node.capacity
        metrics.append(
            {
                f"mean_{name}": np.asarray(values, dtype=float)[sim.action[sl]].mean(axis=1),
                "final_soc": soc[:, -1],
                "min_soc": soc.min(axis=1),
                "fraction_below_25": (soc[:, 1:] < CRITICAL_SOC).mean(axis=1),
                "emptied": (soc.min(axis=1) <= 0).astype(float),
            }
        )
    ref, rows = sim.arms[0].label, []
    for arm, by_metric in zip(sim.arms, metrics):
        for metric, x in by_metric.items():
            (m, lo, hi, _), (d, dlo, dhi, _) = mean_ci(x, seed=seed), mean_ci(x - metrics[0][metric], seed=seed)
            rows.append([arm.label, metric, m, lo, hi, d, dlo, dhi])
    minus = f"minus_{ref}"
    columns = ["reward", "metric", "value", "ci_low", "ci_high", minus, f"{minus}_ci_low", f"{minus}_ci_high"]
    return pd.DataFrame(rows, columns=columns)


def outcomes_markdown(table: pd.DataFrame) -> str:
    """:func:`learned_outcomes` as Markdown: mean [95 % CI] per reward, and minus the first."""
    lines = [
        f"| reward | metric | mean [95 % CI] | {table.columns[5].replace('_', ' ')} [95 % CI] |",
        "|---|---|---|---|",
    ]
    for r in table.itertuples(index=False):
        lines.append(
            f"| {r[0]} | {r[1]} | {r[2]:.3g} [{r[3]:.3g}, {r[4]:.3g}] | {r[5]:+.3g} [{r[6]:+.3g}, {r[7]:+.3g}] |"
        )
    return "\n".join(lines) + "\n"


def diagnosis_table(node, diagnoses, agreements=None) -> pd.DataFrame:
    """One row per reward x state: the optimal action and what it means physically, each
    action's expected reward (and Q* on the buoy), the gap to the second best, the verdict.

    Args:
        node: the node the diagnoses are of.
        diagnoses: list of :class:`Diagnosis`.
        agreements: optional list (one per diagnosis, or None) of :func:`learned_agreement` tables.
    """
    import pandas as pd

    labels = node.state_labels()
    actions = node.describe_actions()
    A = node.n_actions
    rows = []
    for i, d in enumerate(diagnoses):
        agree = agreements[i] if agreements is not None else None
        sets, policy, gap = d.optimal_sets, d.policy, d.gap
        for s in range(node.n_states):
            a = int(policy[s])
            row = {
                "node": d.node,
                "reward": d.label,
                "state": s,
                "state_label": labels[s],
                "samples": int(d.samples[s]),
                "criterion": d.criterion,
                "optimal_action": a + 1 if a >= 0 else np.nan,
                "optimal_actions": " ".join(str(k + 1) for k in np.flatnonzero(sets[s])),
            }
            row.update({f"optimal_{name}": values[a] if a >= 0 else np.nan for name, values in actions.items()})
            row.update({f"expected_reward_a{k + 1}": d.expected_reward[s, k] for k in range(A)})
            if d.criterion != "E[r | s, a]":
                row.update({f"q_star_a{k + 1}": d.value[s, k] for k in range(A)})
            row.update({"gap": gap[s], "adapts": d.adapts})
            if agree is not None:
                row.update(agree.iloc[s].drop("state").to_dict())
            rows.append(row)
    return pd.DataFrame(rows)


def verdict(d: Diagnosis, node) -> str:
    """One sentence: can this reward adapt, and why."""
    sets = d.optimal_sets[d.sampled]
    common = np.flatnonzero(sets.all(axis=0)) if sets.size else np.array([], dtype=int)
    if d.adapts:
        best = ", ".join(f"{lab}: {int(a) + 1}" for lab, a, ok in zip(node.state_labels(), d.policy, d.sampled) if ok)
        return f"{d.label} can adapt: its optimal action depends on the state ({best})."
    if common.size:
        return (
            f"{d.label} cannot adapt: action {' or '.join(str(a + 1) for a in common)} is optimal in every state "
            f"(smallest gap to the second best: {np.nanmin(d.gap):.3g})."
        )
    return f"{d.label} cannot adapt: fewer than two states were sampled."


def diagnosis_markdown(node, table: pd.DataFrame, diagnoses) -> str:
    """The diagnosis as Markdown: one verdict per reward, then the table per reward x state."""
    physical = "optimal_" + next(iter(node.describe_actions()), "action")
    unit = node.action_label
    learned = "learned_agreement" in table
    criterion = diagnoses[0].criterion if diagnoses else ""
    lines = [
        f"Reward diagnosis on the {diagnoses[0].node if diagnoses else ''} node, from the model "
        f"(optimum: argmax of {criterion}).",
        "",
    ]
    lines += [f"- {verdict(d, node)}" for d in diagnoses]
    lines += [
        "",
        "| reward | state | optimal action | "
        + unit
        + " | gap to 2nd best | adapts |"
        + (" learned agreement |" if learned else ""),
        "|---|---|---|---|---|---|" + ("---|" if learned else ""),
    ]
    for r in table.itertuples():
        lines.append(
            f"| {r.reward} | {r.state_label} | {r.optimal_actions} | {getattr(r, physical):g} | {r.gap:.3g} | "
            f"{'yes' if r.adapts else 'no'} |" + (f" {r.learned_agreement:.0%} |" if learned else "")
        )
    return "\n".join(lines) + "\n"
