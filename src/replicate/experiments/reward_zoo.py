"""``reward_zoo``: every published reward, the paper's R1-R7 and the zoo's (:data:`replicate.zoo.ZOO`),
and any of the user's, on both nodes under the same agent, judged by what an application cares
about, never by a reward's own return.

Scenarios: the body node, and the buoy with each battery of ``options.capacities_ah``. The
config's node (``node=buoy`` in ``conf/exp/reward_zoo.yaml``) is one of the two; the other is
its class's defaults (the schema's, :class:`~replicate.models.body_node.BodyNode` or
:class:`~replicate.models.buoy.Buoy`). Each node runs the rewards made for it (``Reward.node``,
``ZooEntry.nodes``), and every reward of ``rewards`` that names no node. Run k of every reward
of a scenario sees the same environment (wearer or weather).

Measures per run (:data:`MEASURES`): the delivered measurement rate (QoS: the mean over decisions
of the action's rate over the node's fastest, times the share of its load the battery supplied:
the node's ``perf``), the time below the critical level (decisions ending below 25 %), the time
dead (decisions with unmet load), the energy wasted at a full battery (harvest a full battery
could not store, over the harvest), the adaptation (buoy: Spearman correlation of the day's
mean Fs with the day's harvest; body: normalised consumption while running minus while
resting, Table 5's compliance), survival (the battery never ran empty) and, on the buoy, the
learning time against the reward's own value-iteration optimum (censoring kept: learnt
fraction and restricted mean, as ``buoy_rewards``); the package computes no learning time on
the body node.

Score: QoS normalised per scenario between the uniformly random policy (0: Q-learning with
epsilon = 1, on the same environments) and the QoS optimum (1: the policy ``diagnose`` computes
for the reward ``perf``, value iteration on the buoy, the oracle of the immediate QoS on the body
node, run on the same environments), aggregated over a node's scenarios by
:mod:`replicate.analysis.leaderboard` (rliable).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from replicate import paper, seeding
from replicate._lazy import pd
from replicate.analysis.arms import expand_zoo, make_arms, published
from replicate.analysis.leaderboard import aggregates, improvement, normalise, pareto_front, profiles
from replicate.diagnosis import diagnose, verdict
from replicate.engine import Arm
from replicate.errors import ConfigError, RewardError
from replicate.experiments import ExperimentResult
from replicate.experiments.body import consumption_by_activity
from replicate.experiments.buoy_runs import check_batteries, runs_by_capacity, spearman_rows
from replicate.experiments.coursework import beside_learned, markdown_table, metric_rows
from replicate.experiments.spec import BuoyRewardsOptions, RunSpec
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy

#: Per-run measures: (column, metric, kind: ``proportion`` gets an exact binomial interval, ``mean``
#: a BCa bootstrap, better: ``max`` or ``min``, header).
MEASURES = (
    ("qos", "qos", "mean", "max", "QoS"),
    ("time_below_critical", "time_below_critical", "mean", "min", "time below 25 %"),
    ("time_dead", "time_dead", "mean", "min", "time dead"),
    ("wasted_fraction", "wasted_fraction", "mean", "min", "harvest wasted when full"),
    ("adaptation", "adaptation", "mean", "max", "adaptation"),
    ("survived", "survival", "proportion", "max", "survival"),
    ("learned", "learned_fraction", "proportion", "max", "learnt"),
    ("restricted_learning_days", "restricted_mean_learning_days", "mean", "min", "restricted mean learning (days)"),
)
#: The uniformly random policy: Q-learning that always explores.
RANDOM_AGENT = {"epsilon_min": 1.0, "epsilon_max": 1.0, "k": 0.0}
RANDOM = "random policy"
OTHER_NODE = {"buoy": BodyNode, "body": Buoy}


def qos(perf):
    """The QoS as a reward: the node's delivered measurement rate, ``perf`` (its optimum is the 1 anchor)."""
    return perf


def rates(node) -> np.ndarray:
    """Each action's measurement rate over the node's fastest, shape (A,): min(Ps)/Ps, or Fs."""
    if node.name == "body":
        return min(node.action_period_min) / np.asarray(node.action_period_min)
    return node.fs(np.arange(node.n_actions))


def run_measures(node, sim) -> list[dict]:
    """Per arm of ``sim``: each measure of its runs (:data:`MEASURES` but learning), shape (n,)."""
    unit, T, out = "mah" if node.name == "body" else "wh", node.n_steps, []
    if node.name == "body":
        by_activity = consumption_by_activity(node, sim, None).pivot(
            index=["reward", "run"], columns="activity", values="consumption_norm"
        )
    for index, arm in enumerate(sim.arms):
        sl, rows = sim.arm_slice(index), sim.rows[sim.arm_slice(index)]
        delivered, unmet = (np.asarray(sim.log[f"{k}_{unit}"][sl], dtype=float) for k in ("delivered", "unmet"))
        if node.name == "body":  # sub-steps summed per decision
            delivered, unmet = delivered.sum(axis=2), unmet.sum(axis=2)
            harvest = sim.env.harvest_mah[rows, : T * node.substeps_per_decision].sum(axis=1)
            adapts = (by_activity.loc[arm.label, "run"] - by_activity.loc[arm.label, "relax"]).to_numpy()
        else:
            harvest = sim.env.harvest_wh[rows, :T].sum(axis=1)
            per_day = int(round(24 / node.step_h))
            days = T // per_day
            fs = node.fs(sim.action[sl][:, : days * per_day]).reshape(-1, days, per_day).mean(axis=2)
            daily = sim.env.harvest_wh[rows, : days * per_day].reshape(-1, days, per_day).sum(axis=2)
            adapts = spearman_rows(fs, daily)
        load, charge = delivered + unmet, sim.charge[sl]
        supplied = np.where(load > 0, delivered / np.where(load > 0, load, 1.0), 1.0)
        # charge' = charge + harvest - wasted - delivered at every step, so over the whole run:
        wasted = np.maximum(charge[:, 0] + harvest - delivered.sum(axis=1) - charge[:, -1], 0.0)
        out.append(
            {
                "qos": (rates(node)[sim.action[sl]] * supplied).mean(axis=1),
                "time_below_critical": (charge[:, 1:] / node.capacity < paper.CRITICAL_SOC).mean(axis=1),
                "time_dead": (unmet > 0).mean(axis=1),
                "wasted_fraction": np.divide(wasted, harvest, out=np.zeros_like(wasted), where=harvest > 0),
                "adaptation": adapts,
                "survived": (unmet.sum(axis=1) == 0).astype(float),
            }
        )
    return out


def policy_qos(node, policy, seed: int, n: int) -> np.ndarray:
    """QoS of runs 0 .. n - 1 under a fixed policy (S,), without learning, shape (n,)."""
    rows = np.arange(n)
    env, charge, total = seeding.sampled_environment(node, seed, rows), node.battery.initial_charge(n), 0.0
    for t in range(node.n_steps):
        charge, quantities, _ = node.step(env, t, policy[node.observe(env, t, charge, rows)], charge, rows)
        total = total + quantities["perf"]
    return total / node.n_steps


def anchors(spec: RunSpec, n_runs) -> tuple[dict, np.ndarray]:
    """(the random policy's measures, the QoS optimum's QoS per run) on the spec's node and runs."""
    arm = Arm.make(qos)
    random = spec.replace(agent=dataclasses.replace(spec.agent, **RANDOM_AGENT)).simulate([arm])
    policy = diagnose(spec.node, arm, spec.seed, spec.agent.gamma, n_runs).policy
    policy = np.where(policy < 0, int(np.argmax(rates(spec.node))), policy)  # a state never sampled: fastest
    return run_measures(spec.node, random)[0], policy_qos(spec.node, policy, spec.seed, spec.n_seeds)


def node_arms(spec: RunSpec, node) -> list[Arm]:
    """The arms on ``node``: its published rewards (:func:`~replicate.analysis.arms.published`),
    then each other reward of ``spec.rewards`` that is made for no other node."""
    from replicate.rewards import get_reward

    every = set(published("body")) | set(published("buoy"))
    rewards = [get_reward(r) for r in expand_zoo(list(spec.rewards), node.name)]
    own = [r for r in rewards if r.name not in every and r.node in (None, node.name)]
    for reward in own:  # before any run: a reward that names no node runs on both
        try:
            reward.bind(node.step_quantities, spec.reward_params)
        except RewardError as exc:
            how = 'register it with @register_reward("name", node=...) to run it on one node only'
            raise RewardError(f"{exc}; on the {node.name} node ({reward.name} names no node): {how}") from None
    return make_arms(published(node.name) + [r.fn for r in own], spec.reward_params)


def source(label: str) -> str:
    """Where a reward of the leaderboard comes from: paper, zoo, yours (or reference)."""
    from replicate.rewards import REWARDS
    from replicate.zoo import ZOO

    if label == RANDOM:
        return "reference"
    known = REWARDS.get(label.lower())
    return "paper" if known and known.equation else "zoo" if label in ZOO else "yours"


def scenario_runs(spec: RunSpec, options: BuoyRewardsOptions) -> list[tuple]:
    """(scenario, node, per-run table, diagnosis table, diagnoses, anchors) of every scenario:
    the body node, then the buoy with each battery."""
    nodes = {spec.node.name: spec.node}
    nodes.setdefault(OTHER_NODE[spec.node.name].name, OTHER_NODE[spec.node.name]())
    out = []
    for name in ("body", "buoy"):
        node = nodes[name]
        arms, on_node = node_arms(spec, node), spec.replace(node=node)
        if name == "body":
            sim = on_node.simulate(arms)
            cases = [("body", node, sim, run_measures(node, sim), None)]
        else:
            runs_by_cap = runs_by_capacity(on_node, arms, options.capacities_ah, options.tolerance)
            cases = []
            for cap, runs in runs_by_cap.items():
                measures = run_measures(runs[0].node, runs[0].sim)
                for m, run in zip(measures, runs):  # as buoy_rewards' per-seed table (coursework.buoy_per_seed)
                    m |= {"learned": run.learned.astype(float)}
                    m |= {"restricted_learning_days": np.minimum(run.learning_days, float(run.node.days))}
                cases.append((f"buoy {cap:g} Ah", runs[0].node, runs[0].sim, measures, cap))
        for scenario, case_node, sim, measures, cap in cases:
            n_runs = options.n_runs if name == "buoy" else None
            diagnosis, diagnoses = beside_learned(case_node, arms, sim, spec, n_runs)
            random, optimum = anchors(spec.replace(node=case_node), n_runs)
            frames = [
                pd.DataFrame({"reward": label, "run": np.arange(spec.n_seeds)} | m)
                for label, m in [*zip((a.label for a in arms), measures), (RANDOM, random)]
            ]
            per_run = pd.concat(frames, ignore_index=True).assign(node=name, scenario=scenario, capacity_ah=cap)
            anchor = {"random": float(random["qos"].mean()), "optimum": float(optimum.mean())}
            per_run["score"] = normalise(per_run["qos"], anchor["random"], anchor["optimum"])
            out.append((scenario, case_node, per_run, diagnosis.assign(scenario=scenario), diagnoses, anchor))
    return out


def measures_table(per_seed: pd.DataFrame, seed: int) -> pd.DataFrame:
    """One row per scenario x reward x measure: its value, 95 % interval and text, and whether the
    reward is on the scenario's Pareto front of QoS against time below 25 % (the random policy
    is shown, never on the front)."""
    rows = []
    for scenario, runs in per_seed.groupby("scenario", sort=False):
        by_reward = {r: g.sort_values("run") for r, g in runs.groupby("reward", sort=False)}
        means = runs.groupby("reward", sort=False)[["qos", "time_below_critical"]].mean().drop(index=RANDOM)
        front = dict(zip(means.index, pareto_front(means["qos"], means["time_below_critical"])))
        for reward, g in by_reward.items():
            base = {"node": g["node"].iloc[0], "scenario": scenario, "reward": reward, "source": source(reward)}
            base |= {"pareto": front.get(reward, False), "n_seeds": len(g)}
            kept = [(c, m, k) for c, m, k, _, _ in MEASURES if g[c].notna().all()]
            rows += metric_rows(base, g, by_reward, kept, (), seed)
    return pd.DataFrame(rows)


def leaderboard_table(per_seed: pd.DataFrame, adapts: pd.DataFrame, seed: int) -> tuple:
    """(the leaderboard: one row per node x reward, ranked by the IQM of the normalised score;
    the probabilities of improvement; the performance profiles), the random policy left out."""
    boards, better, curves = [], [], []
    for node, runs in per_seed[per_seed["reward"] != RANDOM].groupby("node", sort=False):
        wide = runs.pivot_table(index=["reward", "run"], columns="scenario", values="score", sort=False)
        scores = {r: wide.loc[r].to_numpy() for r in runs["reward"].unique()}
        board = aggregates(scores, seed).assign(node=node)
        board.insert(1, "source", board["reward"].map(source))
        pairs = improvement(scores).assign(node=node)
        paper_best = board[board["source"] == "paper"].sort_values("iqm")["reward"].iloc[-1]
        over = pairs[pairs["over"] == paper_best].set_index("reward")["probability"]
        board["paper_best"], board["p_over_paper_best"] = paper_best, board["reward"].map(over)
        taus = np.linspace(min(0.0, np.nanmin(wide)), max(1.0, np.nanmax(wide)), 51)
        boards.append(board.sort_values(["rank", "reward"]))
        better.append(pairs)
        curves.append(profiles(scores, taus).assign(node=node))
    board = pd.concat(boards, ignore_index=True)
    kept = adapts[adapts["adapts"]].groupby(["node", "reward"])["scenario"].agg(", ".join)
    board["adapts_on"] = [kept.get((n, r), "none") for n, r in zip(board["node"], board["reward"])]
    return board, pd.concat(better, ignore_index=True), pd.concat(curves, ignore_index=True)


def _header(n_seeds: int, anchors: pd.DataFrame, tolerance: float) -> list[str]:
    spans = "; ".join(f"{a.scenario}: {a.random:.3f} to {a.optimum:.3f}" for a in anchors.itertuples())
    return [
        f"# The reward zoo's leaderboard ({n_seeds} paired runs per reward and scenario)",
        "",
        "Every reward is judged by what an application of the node cares about, never by its own return. A "
        "*scenario* is the body node, or the buoy with one battery; run k of every reward of a scenario sees the "
        "same wearer or weather. Measures per run, defined before any number:",
        "",
        "- **QoS**, the delivered measurement rate: the mean over decisions of the action's measurement rate "
        "over the node's fastest (min(Ps)/Ps on the body node, Fs on the buoy) times the share of its load the "
        "battery supplied (the nodes' `perf`);",
        "- **time below 25 %**: the decisions ending below the critical level (25 % of the capacity); "
        "**time dead**: the decisions with load the battery could not supply;",
        "- **harvest wasted when full**: the harvest a full battery could not store, over the harvest;",
        "- **adaptation**: on the buoy, Spearman's rho of the day's mean Fs with the day's harvest (measuring "
        "more on sunny days); on the body node, the normalised consumption while running minus while resting "
        "(Table 5's compliance);",
        "- **survival**: the runs whose battery never ran empty;",
        f"- **learning** (buoy only; the package computes no learning time on the body node): the greedy "
        f"policy within {tolerance:.0%} regret of the reward's own value-iteration optimum for good; runs that "
        "never get there are censored: the learnt fraction and the restricted mean, min(L, window).",
        "",
        "**Score**: a run's QoS normalised on its scenario, (QoS - random) / (optimum - random), with 0 the "
        "uniformly random policy (Q-learning with epsilon = 1 on the same environments) and 1 the QoS optimum "
        "(the policy that `diagnose` computes for the reward QoS: value iteration on the buoy's bin-level model; "
        "on the body node, where the activity evolves whatever the node does, the oracle argmax E[QoS | s, a], "
        "which the package computes there instead of a planning optimum; a state never sampled takes the fastest "
        f"rate), run on the same environments. QoS of the anchors: {spans}. A score above 1 beats that optimum. "
        "**Rank**: by the interquartile mean (IQM) of the scores over the node's scenarios (rliable); 95 % "
        "percentile intervals of a stratified bootstrap (each scenario's runs resampled on their own, the same "
        "runs for every reward), with scipy.stats.bootstrap in place of rliable.library, which cannot be "
        "imported with the pinned pandas. **P(> paper's best)**: rliable's probability of improvement over the "
        "paper's reward with the highest IQM on the node. **Pareto**: not dominated in mean QoS (higher) and "
        "mean time below 25 % (lower). Other measures: mean [95 % CI], exact binomial intervals for proportions.",
        "",
    ]


def leaderboard_markdown(board, measures, anchors, verdicts, n_seeds: int, tolerance: float) -> str:
    """The leaderboard as Markdown: the definitions, the ranking per node, every measure per
    scenario with the Pareto front, and each reward's diagnosis."""
    lines = _header(n_seeds, anchors, tolerance)

    def ci(row, name, fmt="{:.3f}"):
        return f"{fmt.format(row[name])} [{fmt.format(row[name + '_ci_low'])}, {fmt.format(row[name + '_ci_high'])}]"

    for node, g in board.groupby("node", sort=False):
        lines += [f"## Ranking on the {node} node", ""]
        header = [
            "rank [95 % CI]",
            "reward",
            "source",
            "IQM score",
            "mean score",
            "optimality gap",
            "P(> paper's best)",
        ]
        rows = [
            [ci(r, "rank", "{:.0f}"), r["reward"], r["source"], ci(r, "iqm"), ci(r, "mean"), ci(r, "optimality_gap")]
            + [f"{r['p_over_paper_best']:.2f}" if r["reward"] != r["paper_best"] else "(paper's best)"]
            for _, r in g.iterrows()
        ]
        lines += markdown_table(header + ["adapts (diagnosis)"], [row + [a] for row, a in zip(rows, g["adapts_on"])])
        lines.append("")
    for scenario, g in measures.groupby("scenario", sort=False):
        names = [(m, head) for _, m, _, _, head in MEASURES if m in set(g["metric"])]
        table = g.pivot_table(index="reward", columns="metric", values="text", aggfunc="first", sort=False).fillna("")
        front = g.groupby("reward", sort=False)["pareto"].first()
        lines += [f"## Measures on {scenario}", ""]
        rows = [
            [r + (" (Pareto)" if front[r] else ""), *(table.loc[r].get(m, "") for m, _ in names)] for r in table.index
        ]
        lines += markdown_table(["reward", *(head for _, head in names)], rows)
        lines += ["", f"Pareto front of QoS against time below 25 %: {', '.join(front.index[front]) or 'none'}.", ""]
        if same := [head for m, head in names if g.loc[g["metric"] == m, "text"].nunique() == 1]:
            lines += [f"The same for every reward and the random policy, to the digits shown: {', '.join(same)}.", ""]
    lines += ["## Diagnosis: can each reward adapt before any learning?", ""]
    lines += [f"- {v.scenario}: {v.verdict}" for v in verdicts.itertuples()]
    return "\n".join(lines) + "\n"


def run_reward_zoo(spec: RunSpec, options: BuoyRewardsOptions | None = None) -> ExperimentResult:
    """Every published reward and the user's on the body node and the buoy's batteries: the
    per-run measures, their table with CIs, the leaderboard (rliable), the probabilities of
    improvement, the performance profiles, the diagnosis per reward and scenario, one figure."""
    from replicate.plots import plot_leaderboard

    options = options or BuoyRewardsOptions()
    check_batteries(options.capacities_ah)  # before the body node's runs
    if spec.node.name not in OTHER_NODE:
        raise ConfigError(
            "node", spec.node.name, "node=buoy or node=body: the zoo runs on both, the other from defaults"
        )
    cases = scenario_runs(spec, options)
    per_seed = pd.concat([c[2] for c in cases], ignore_index=True)
    diagnosis = pd.concat([c[3] for c in cases], ignore_index=True)
    verdicts = pd.DataFrame(
        [
            {
                "node": node.name,
                "scenario": scenario,
                "reward": d.label,
                "adapts": d.adapts,
                "verdict": verdict(d, node),
            }
            for scenario, node, _, _, diagnoses, _ in cases
            for d in diagnoses
        ]
    )
    anchors = pd.DataFrame([{"scenario": c[0], "node": c[1].name, **c[5]} for c in cases])
    measures = measures_table(per_seed, spec.seed)
    board, better, curves = leaderboard_table(per_seed, verdicts, spec.seed)
    text = leaderboard_markdown(board, measures, anchors, verdicts, spec.n_seeds, options.tolerance)
    fig = plot_leaderboard(board, measures)[0, 0].figure
    return ExperimentResult(
        tables={"leaderboard": board, "measures": measures, "per_seed": per_seed, "anchors": anchors}
        | {"improvement": better, "profiles": curves, "diagnosis": diagnosis, "adaptation": verdicts},
        texts={"leaderboard.md": text},
        figures={"reward_zoo": fig},
        summary={
            "first": {n: g["reward"].iloc[0] for n, g in board.groupby("node", sort=False)},
            "rank": {f"{r.node}/{r.reward}": [r.rank, r.rank_ci_low, r.rank_ci_high] for r in board.itertuples()},
            "adapts": {f"{v.scenario}/{v.reward}": bool(v.adapts) for v in verdicts.itertuples()},
        },
    )


def zoo_arms(rewards, reward_params: dict, options) -> int:
    """The most arms one batch of :func:`run_reward_zoo` simulates (the preflight's memory estimate)."""
    return max(len(published("body")), len(published("buoy"))) + len(rewards)


run_reward_zoo.batch_arms = zoo_arms
