"""Reward diagnosis before any learning: the optimal policy a reward asks for, and whether it
can adapt at all.

A reward can make the node adapt only if its best action differs between states. The optimum
is computed from the model, without Q-learning, as the node's ``optimum`` says:

* ``"immediate"`` (the body node): argmax_a E[r | s, a], over the steps of ``n_runs``
  random-policy deployments (runs from :data:`FIRST_RUN`), each step replayed with every
  action from the charge the run had (the activity evolves whatever the node does);
* ``"value_iteration"`` (the buoy): Q*(s, a) of the estimated bin-level MDP
  (:func:`replicate.planning.estimate_model`) for the agent's gamma.

The reward *adapts* when the states' sets of optimal actions (within ``tie_tolerance``) have
no action in common: the report's argument that R1-R4 cannot adapt on the body node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replicate import paper, seeding
from replicate._lazy import pd
from replicate.censored import single_run_odds
from replicate.engine import Arm, Simulation, greedy_sets
from replicate.errors import check_choice, check_int
from replicate.stats import mean_ci

#: First run index of the sampled environments, apart from the experiments' runs.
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
    def optimal_sets(self) -> np.ndarray:
        """Actions within the tolerance of each state's best value, shape (S, A) bool."""
        return tied_best(self.value, self.tie_tolerance)

    @property
    def policy(self) -> np.ndarray:
        """The optimal action (0-based) per state, the first of ties; -1 if never sampled."""
        return oracle_policy(self.value)

    @property
    def gap(self) -> np.ndarray:
        """Best minus second-best value per state, shape (S,); 0 for a tie, NaN if never sampled."""
        v = np.sort(np.where(np.isnan(self.value), -np.inf, self.value), axis=1)
        with np.errstate(invalid="ignore"):
            return np.where(self.sampled, v[:, -1] - v[:, -2], np.nan)

    @property
    def adapts(self) -> bool:
        """No action is optimal in every sampled state (ties included)."""
        sets = self.optimal_sets[self.sampled]
        return bool(sets.shape[0] > 1 and not sets.all(axis=0).any())


def random_policy_rollout(node, seed: int, n_runs: int) -> tuple[object, np.ndarray, np.ndarray, np.ndarray]:
    """Runs ``FIRST_RUN ..`` of ``seed`` under a uniformly random policy (actions from their
    exploration streams), without learning.

    Returns:
        (env, rows (n,), states (n, T), charge before each step and after the last (n, T + 1)).
    """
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
    """The reward (n, T, A) every action would have earned at every step, replayed from the
    charge (n, >= T) each run had, so that rewards reading the battery see realistic levels."""
    T, A = node.n_steps, node.n_actions
    _, quantities, _ = node.step(
        env,
        np.arange(T)[None, :, None],
        np.arange(A)[None, None, :],
        np.asarray(charge)[:, :T, None],
        np.asarray(rows)[:, None, None],
    )
    evaluate = arm.reward.evaluator(quantities.keys(), arm.params)
    return np.broadcast_to(evaluate(quantities), (len(rows), T, A))


def expected_by_state(rewards, states, n_states: int) -> tuple[np.ndarray, np.ndarray]:
    """E[r | s, a] (S, A) pooled over runs and steps of ``rewards`` (n, T, A) in ``states``
    (n, T), NaN for a state never seen, and the steps per state (S,)."""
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


def tied_best(value: np.ndarray, tie_tolerance: float = TIE_TOLERANCE) -> np.ndarray:
    """The actions within ``tie_tolerance * max(1, max |value|)`` of each state's best value
    (every tied best action), shape (S, A) bool, of ``value`` (S, A); none in a state never
    sampled (all NaN)."""
    finite = np.abs(value[np.isfinite(value)])
    tolerance = tie_tolerance * max(1.0, float(finite.max()) if finite.size else 1.0)
    v = np.where(np.isnan(value), -np.inf, value)
    return (v >= v.max(axis=1, keepdims=True) - tolerance) & ~np.isnan(value).all(axis=1)[:, None]


def oracle_policy(expected: np.ndarray) -> np.ndarray:
    """argmax_a E[r | s, a] per state, shape (S,); -1 for a state never visited."""
    policy = np.nanargmax(np.where(np.isnan(expected), -np.inf, expected), axis=1)
    return np.where(np.isnan(expected).all(axis=1), -1, policy)


def _immediate(node, arms, seed: int, gamma: float, n_runs: int):
    env, rows, states, charge = random_policy_rollout(node, seed, n_runs)  # one rollout for every arm
    for arm in arms:
        expected, counts = expected_by_state(
            counterfactual_rewards(node, arm, env, rows, charge), states, node.n_states
        )
        yield "E[r | s, a]", expected, expected, counts


def _value_iteration(node, arms, seed: int, gamma: float, n_runs: int):
    from replicate.planning import estimate_models

    for model in estimate_models(node, arms, seed, n_weathers=n_runs, gamma=gamma):  # p counted once
        yield "Q*(s, a)", model.r, model.q, np.full(node.n_states, n_runs)


#: A node's ``optimum`` -> (function, default n_runs); the function gives (criterion, r(s, a),
#: value, samples) per arm.
OPTIMA = {"immediate": (_immediate, 100), "value_iteration": (_value_iteration, 20)}


def diagnose(
    node, arm, seed: int = 0, gamma: float = 0.8, n_runs: int | None = None, tie_tolerance: float = TIE_TOLERANCE
) -> Diagnosis:
    """The optimal policy of one reward on ``node`` from the model, before any learning.

    Args:
        node: a :class:`~replicate.models.node.Node`; its ``optimum`` chooses the method.
        arm: an :class:`~replicate.engine.Arm` (or a reward spec, run with its defaults).
        seed: seed of the sampled environments.
        gamma: discount factor of value iteration (the agent's gamma, paper: 0.8).
        n_runs: random-policy deployments (``"immediate"``, default 100) or weathers of the
            model (``"value_iteration"``, default 20).
        tie_tolerance: relative tolerance of ties (see :class:`Diagnosis`).
    """
    return diagnose_all(node, [arm], seed, gamma, n_runs, tie_tolerance)[0]


def diagnose_all(node, arms, seed: int = 0, gamma: float = 0.8, n_runs=None, tie_tolerance=TIE_TOLERANCE) -> list:
    """:func:`diagnose` of every arm of ``arms``, the same numbers, with what the arms share done
    once (the random-policy rollout, the transition model)."""
    arms = [arm if isinstance(arm, Arm) else Arm.make(arm) for arm in arms]
    optimum, default_runs = OPTIMA[check_choice(f"{node.name}.optimum", node.optimum, OPTIMA)]
    n_runs = check_int("options.n_runs", default_runs if n_runs is None else n_runs, minimum=1)
    found = optimum(node, arms, seed, gamma, n_runs)
    return [Diagnosis(arm.label, node.name, *values, tie_tolerance) for arm, values in zip(arms, found)]


def learned_agreement(diagnosis: Diagnosis, sim: Simulation, arm_index: int) -> pd.DataFrame:
    """The learned greedy policy at the end of each run beside the optimal one, one row per
    state, over the runs that visited it: ``learned_agreement`` (mean of |greedy set & optimal
    set| / |greedy set|, as the agent breaks ties uniformly), ``learned_action`` (1-based, most
    often greedy), both NaN for a state no run visited, and ``visited_fraction`` (runs that
    visited the state)."""
    sl = sim.arm_slice(arm_index)
    q = sim.q[sl]
    sets = greedy_sets(sim.policy[sl, -1], q.shape[2]) if sim.policy is not None else q == q.max(axis=2, keepdims=True)
    S = sets.shape[1]
    visited = np.stack([np.bincount(s, minlength=S) > 0 for s in sim.state[sl]])  # (n, S)
    share = sets / sets.sum(axis=2, keepdims=True) * visited[:, :, None]  # the agent's chance of each action
    seen = visited.any(axis=0)
    with np.errstate(invalid="ignore"):
        agreement = (share * diagnosis.optimal_sets[None]).sum(axis=(0, 2)) / visited.sum(axis=0)
    return pd.DataFrame(
        {
            "state": np.arange(S),
            "learned_agreement": agreement,
            "learned_action": np.where(seen, share.sum(axis=0).argmax(axis=1) + 1, np.nan),
            "visited_fraction": visited.mean(axis=0),
        }
    )


def learned_outcomes(node, sim: Simulation, seed: int = 0) -> pd.DataFrame:
    """One row per reward x metric: its mean over runs with a 95 % BCa interval, and the
    paired difference against the first reward (run k of every reward sees one environment).

    Metrics per run: ``mean_<action>`` (mean physical value of the executed actions, the first
    of ``node.describe_actions()``, else the 1-based action), ``final_soc``, ``min_soc``,
    ``fraction_below_25`` (decisions ending below 25 %) and ``emptied`` (the battery ran empty).
    """
    name, values = next(iter(node.describe_actions().items()), ("action", np.arange(1, node.n_actions + 1)))
    runs = {}
    for i, arm in enumerate(sim.arms):
        sl = sim.arm_slice(i)
        soc = sim.charge[sl] / node.capacity
        runs[arm.label] = pd.DataFrame(
            {
                f"mean_{name}": np.asarray(values, dtype=float)[sim.action[sl]].mean(axis=1),
                "final_soc": soc[:, -1],
                "min_soc": soc.min(axis=1),
                "fraction_below_25": (soc[:, 1:] < paper.CRITICAL_SOC).mean(axis=1),
                "emptied": (soc.min(axis=1) <= 0).astype(float),
            }
        )
    columns, first = [(m, m, "mean") for m in runs[sim.arms[0].label]], [sim.arms[0].label]
    rows = [metric_rows({"reward": label}, g, runs, columns, first, seed) for label, g in runs.items()]
    return pd.DataFrame(sum(rows, [])).drop(columns="text")


def metric_columns(metric: str, value, low, high, text: str) -> dict:
    """A row's metric, value, 95 % interval and its text."""
    return {"metric": metric, "value": value, "ci_low": low, "ci_high": high, "text": text}


def metric_rows(base: dict, runs: pd.DataFrame, by_reward: dict, metrics, references, seed: int) -> list[dict]:
    """One row per metric of ``metrics`` ((column, metric, kind), as
    :data:`replicate.experiments.coursework.METRICS`) of one reward's ``runs`` (one row per run,
    in run order): ``base`` with the metric's value, 95 % interval and text, and the paired
    difference (run k minus run k) against each reward of ``references``, whose runs
    ``by_reward`` holds (:func:`learned_outcomes`, ``buoy_rewards``, a student's body rewards)."""
    rows = []
    for column, metric, kind in metrics:
        x = runs[column].to_numpy(dtype=float)
        est = single_run_odds(x > 0.5) if kind == "proportion" else mean_ci(x, seed=seed)
        row = base | metric_columns(metric, *est[:3], f"{est[0]:.3g} [{est[1]:.3g}, {est[2]:.3g}]")
        for ref in references:
            d = mean_ci(x - by_reward[ref][column].to_numpy(dtype=float), seed=seed)
            row.update({f"minus_{ref}": d.mean, f"minus_{ref}_ci_low": d.low, f"minus_{ref}_ci_high": d.high})
        rows.append(row)
    return rows


def outcomes_markdown(table: pd.DataFrame) -> str:
    """:func:`learned_outcomes` as Markdown: mean [95 % CI] per reward, and minus the first."""
    minus = table.columns[5].replace("_", " ")
    lines = [f"| reward | metric | mean [95 % CI] | {minus} [95 % CI] |", "|---|---|---|---|"]
    lines += [
        f"| {r[0]} | {r[1]} | {r[2]:.3g} [{r[3]:.3g}, {r[4]:.3g}] | {r[5]:+.3g} [{r[6]:+.3g}, {r[7]:+.3g}] |"
        for r in table.itertuples(index=False)
    ]
    return "\n".join(lines) + "\n"


def diagnosis_table(node, diagnoses, agreements=None) -> pd.DataFrame:
    """One row per reward x state: the optimal action and its physical meaning, each action's
    expected reward (and Q* where that is the criterion), the gap to the second best, the
    verdict; ``agreements``: optional :func:`learned_agreement` tables (or None), one per diagnosis."""
    labels, actions, A = node.state_labels(), node.describe_actions(), node.n_actions
    rows = []
    for d, agree in zip(diagnoses, agreements if agreements is not None else [None] * len(diagnoses)):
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
                **{f"optimal_{name}": values[a] if a >= 0 else np.nan for name, values in actions.items()},
                **{f"expected_reward_a{k + 1}": d.expected_reward[s, k] for k in range(A)},
            }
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
    first = diagnoses[0] if diagnoses else None
    shown = pd.DataFrame(
        {
            "reward": table["reward"],
            "state": table["state_label"],
            "optimal action": table["optimal_actions"],
            node.action_label: table[physical].map("{:g}".format),
            "gap to 2nd best": table["gap"].map("{:.3g}".format),
            "adapts": np.where(table["adapts"], "yes", "no"),
        }
    )
    if "learned_agreement" in table:  # the learned policy, in the states the runs visited
        seen = table["visited_fraction"] > 0
        shown["learned action"] = np.where(seen, table["learned_action"].map("{:.0f}".format), "not visited")
        shown["visited"] = table["visited_fraction"].map("{:.0%}".format)
        shown["learned agreement"] = np.where(seen, table["learned_agreement"].map("{:.0%}".format), "")
    head = [
        f"Reward diagnosis on the {first.node if first else ''} node, from the model "
        f"(optimum: argmax of {first.criterion if first else ''}).",
        "",
        *(f"- {verdict(d, node)}" for d in diagnoses),
        "",
    ]
    return "\n".join([*head, shown.to_markdown(index=False, disable_numparse=True)]) + "\n"
