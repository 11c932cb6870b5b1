"""Body sensor node experiments: the paper's Figure 3 and Table 5."""

from __future__ import annotations

import dataclasses

import numpy as np

from replicate import paper, progress
from replicate._lazy import pd
from replicate.agent import QLearning
from replicate.analysis.body import flat_margin, masked_row_sums, policy_consumption, rate_rewards, weekly_consumption
from replicate.diagnosis import expected_immediate_reward, oracle_policy, tied_best
from replicate.engine import Arm, Simulation, sample_quantities
from replicate.errors import ConfigError, check_in_range
from replicate.experiments import ExperimentResult, claim_statuses, shared
from replicate.experiments.coursework import body_comparison, markdown_table
from replicate.experiments.spec import BodySensitivityOptions, NoOptions, RunSpec, Table5Options
from replicate.models.body_node import ACTIVITIES, BodyNode
from replicate.stats import mean_ci


def consumption_by_activity(node: BodyNode, sim: Simulation, expected: list[np.ndarray] | None) -> pd.DataFrame:
    """Tidy table, one row per run x arm x true activity of the wearer.

    Columns: reward, run, activity, time_fraction, avg_current_ma, consumption_norm
    (avg_current_ma over the largest action current), consumed_mah, harvested_mah,
    final_soc, min_soc, alive (the battery never ran empty), greedy_action (the learned
    greedy action, 1-5, in the state of that activity at the end), oracle_action (from
    ``expected``, the arms' E[r | s, a]; -1 when not given).
    """
    n, T, substeps = sim.n_seeds, node.n_steps, node.substeps_per_decision
    dt_h = node.substep_min / 60
    activity = sim.env.activity[:, : T * substeps]
    harvest = sim.env.harvest_mah[:, : T * substeps]
    harvested_by_rows: dict = {}  # the arms' runs share their environment rows
    frames = []
    for i, arm in enumerate(sim.arms):
        sl = sim.arm_slice(i)
        rows = sim.rows[sl]
        act = activity[rows]
        # per run and activity: (delivered * (act == a)).sum(axis=1) and the sub-steps of a
        consumed_by, steps_by = masked_row_sums(
            sim.log["delivered_mah"][sl].reshape(n, T * substeps), act, len(ACTIVITIES)
        )
        key = rows.tobytes()
        if key not in harvested_by_rows:
            harvested_by_rows[key] = masked_row_sums(harvest[rows], act, len(ACTIVITIES))[0]
        harvested_by = harvested_by_rows[key]
        unmet = sim.log["unmet_mah"][sl].sum(axis=(1, 2))
        soc = sim.charge[sl] / node.capacity_mah
        greedy = sim.q[sl].argmax(axis=2)
        # 1-based oracle action per state; NaN where not computed or the state was never seen
        oracle = (oracle_policy(expected[i]) + 1.0) if expected is not None else np.full(node.n_states, np.nan)
        oracle[oracle <= 0] = np.nan
        for a, name in enumerate(ACTIVITIES):
            steps, consumed = steps_by[:, a], consumed_by[:, a]
            with np.errstate(invalid="ignore", divide="ignore"):
                current = consumed / (steps * dt_h)
            frames.append(
                pd.DataFrame(
                    {"reward": arm.label, "run": np.arange(n), "activity": name}
                    | {"time_fraction": steps / (T * substeps), "avg_current_ma": current}
                    | {"consumption_norm": current / max(node.action_current_ma)}
                    | {"consumed_mah": consumed, "harvested_mah": harvested_by[:, a]}
                    | {"final_soc": soc[:, -1], "min_soc": soc.min(axis=1), "alive": unmet == 0}
                    | {"greedy_action": greedy[:, a] + 1, "oracle_action": oracle[a]}
                )
            )
    return pd.concat(frames, ignore_index=True)


def oracle_table(node: BodyNode, sim: Simulation, expected_by_arm: list[np.ndarray]) -> pd.DataFrame:
    """E[r | state, action] per arm, and which actions the oracle picks (``oracle``: every
    action tied for the best, :func:`replicate.diagnosis.tied_best`)."""
    S, A = len(ACTIVITIES), node.n_actions
    frames = [
        pd.DataFrame(
            {"reward": arm.label, "state": np.repeat(ACTIVITIES, A), "action": np.tile(np.arange(1, A + 1), S)}
            | {"current_ma": np.tile(node.action_current_ma, S), "expected_reward": expected.ravel()}
            | {"oracle": tied_best(expected).ravel()}
        )
        for arm, expected in zip(sim.arms, expected_by_arm)
    ]
    return pd.concat(frames, ignore_index=True)


def summarise(per_seed: pd.DataFrame, node: BodyNode, seed: int, oracle: pd.DataFrame) -> pd.DataFrame:
    """Mean and 95 % bootstrap CI of the normalised consumption per reward and activity, and
    the oracle's: ``oracle_consumption_norm`` of its first best action, ``oracle_actions``
    (every tied best action of ``oracle``, :func:`oracle_table`) and the span of their
    consumption (``oracle_consumption_low``, ``_high``)."""
    currents = np.asarray(node.action_current_ma) / max(node.action_current_ma)
    tied = oracle[oracle["oracle"]].groupby(["reward", "state"])["action"].agg(list)
    rows = []
    for (reward, activity), g in per_seed.groupby(["reward", "activity"], sort=False):
        first, actions = g["oracle_action"].iloc[0], tied.get((reward, activity), [])
        norms = currents[np.asarray(actions, dtype=int) - 1]
        span = (norms.min(), norms.max()) if len(norms) else (np.nan, np.nan)
        oracle_columns = (np.nan if np.isnan(first) else currents[int(first) - 1], " ".join(map(str, actions)), *span)
        est = mean_ci(g["consumption_norm"], seed=seed)
        rows.append((reward, activity, *est, *oracle_columns, g["final_soc"].mean(), g["alive"].mean()))
    columns = ["reward", "activity", "consumption_norm", "ci_low", "ci_high", "n_seeds", "oracle_consumption_norm"]
    oracle_columns = ["oracle_actions", "oracle_consumption_low", "oracle_consumption_high"]
    return pd.DataFrame(rows, columns=columns + oracle_columns + ["final_soc", "alive_fraction"])


def run_fig3(spec: RunSpec, options: NoOptions | None = None) -> ExperimentResult:
    """Figure 3: normalised average consumption per activity for each reward (the paper's
    beta = 0.3, :data:`replicate.paper.BETA`, comes in ``spec.reward_params``)."""
    from replicate.plots import plot_consumption_by_activity

    node = spec.node
    sim = spec.simulate(spec.arms())
    expected = [expected_immediate_reward(node, sim, i) for i in range(len(sim.arms))]  # (S, A) per arm
    per_seed, oracle = consumption_by_activity(node, sim, expected), oracle_table(node, sim, expected)
    summary = summarise(per_seed, node, spec.seed, oracle)
    fig = plot_consumption_by_activity(
        per_seed, summary, max_current_ma=max(node.action_current_ma), baselines=policy_consumption(node)
    ).figure
    headline = {
        row.reward + "/" + row.activity: [round(row.consumption_norm, 4), round(row.ci_low, 4), round(row.ci_high, 4)]
        for row in summary.itertuples()
    }
    result = ExperimentResult(
        tables={"consumption": per_seed, "summary": summary, "oracle": oracle},
        figures={"fig3": fig},
        summary={"consumption_norm_ci": headline},
    )
    return with_comparison(result, per_seed, sim.arms, spec.seed)


def with_comparison(result: ExperimentResult, per_seed: pd.DataFrame, arms, seed: int) -> ExperimentResult:
    """``result`` with ``comparison.csv`` and ``comparison.md`` where a reward is the user's
    (:func:`replicate.experiments.coursework.body_comparison`)."""
    if compared := body_comparison(per_seed, arms, seed):
        result.tables["comparison"], result.texts["comparison.md"] = compared
    return result


# --- Table 5 -------------------------------------------------------------------------------------
def body_results(
    spec: RunSpec,
    options: Table5Options | None = None,
    oracle: bool = True,
    cache: dict | None = None,
    sweep_table: bool = True,
) -> dict:
    """One simulation of R1-R5 and of ``options.beta_sweep``; the tables Figure 3's and Table 5's
    claims read, as ``{"fig3": {"consumption": ..., "activity_steps": ...}, "table5": {"table5":
    ..., ...}}``. ``activity_steps`` (:func:`replicate.analysis.body.activity_steps`), computed
    once for Table 5's compliance, is passed to the claims, which would otherwise bootstrap it again.

    ``cache`` (a dict, kept by the caller across calls) holds each simulated arm's rows of the
    consumption table by what determines them (:func:`arm_identity`): an arm already there is
    not simulated again. ``sweep_table=False`` leaves out the ``beta_sweep`` table (a CI per
    reward and beta, which no claim reads)."""
    beta_sweep = (options or Table5Options()).beta_sweep
    seed = spec.seed
    if len(set(beta_sweep)) != len(beta_sweep) or len(beta_sweep) < 2:
        raise ConfigError("options.beta_sweep", beta_sweep, "a list of at least two distinct values of beta in [0, 1]")
    for b in beta_sweep:
        check_in_range("options.beta_sweep", b, 0.0, 1.0)
    arms = spec.arms()
    balancing = {a.label: a.reward.balancing for a in arms}

    def with_beta(arm, value):  # a sweep value equal to the arm's own beta is that arm: same parameters, same draws
        same = value == arm.params.get("beta", paper.BETA)
        return arm if same else Arm(f"{arm.label} beta={value}", arm.reward, {**arm.params, "beta": value})

    balanced = [arm for arm in arms if "beta" in arm.reward.balancing]
    sweep_arms = [(arm.label, value, with_beta(arm, value)) for arm in balanced for value in beta_sweep]
    extra = [s[2] for s in sweep_arms if s[2] not in arms]
    per_seed_all = _consumption_of_arms(spec, arms + extra, oracle, cache)
    main = per_seed_all[per_seed_all["reward"].isin([a.label for a in arms])]
    weekly = weekly_consumption(per_seed_all)
    weekly_of = [(base, value, weekly.loc[arm.label].to_numpy()) for base, value, arm in sweep_arms]
    sweep = pd.DataFrame(weekly_of, columns=["reward", "value", "weekly"])
    table, steps = rate_rewards(main, sweep, balancing, seed, flat_margin(spec.node))
    tables = {"table5": table}
    if sweep_table:
        tables["beta_sweep"] = pd.DataFrame(
            [(r, v, float(np.mean(w)), *mean_ci(w, seed=seed)[1:3]) for r, v, w in sweep.itertuples(index=False)],
            columns=["reward", "beta", "weekly_consumption_norm", "ci_low", "ci_high"],
        )
    tables["weekly_consumption"] = weekly.stack().rename("consumption_norm").reset_index()
    tables["consumption"] = main[["reward", "run", "activity", "time_fraction", "consumption_norm"]]
    return {"fig3": {"consumption": main, "activity_steps": steps}, "table5": tables}


def table5_from_runs(tables: dict) -> dict:
    """Table 5's ratings recomputed from the rows of ``consumption`` (R1-R5 per run and
    activity) and ``weekly_consumption`` (every arm, the beta sweep's among them) by
    :func:`replicate.analysis.body.rate_rewards` (:attr:`replicate.experiments.Experiment.from_runs`);
    the bootstrap's seed is 0."""
    weekly = tables["weekly_consumption"].pivot(index="reward", columns="run", values="consumption_norm")
    arms = {(a.split(" beta=")[0], float(a.split(" beta=")[1])): a for a in weekly.index if " beta=" in a}
    pairs = tables["beta_sweep"][["reward", "beta"]].itertuples(index=False)  # the arm's own beta: the arm
    sweep = [(r, v, weekly.loc[arms.get((r, v), r)].to_numpy()) for r, v in pairs]
    sweep = pd.DataFrame(sweep, columns=["reward", "value", "weekly"])
    balancing = {r: ("beta",) for r in sweep["reward"]}
    return {"table5": rate_rewards(tables["consumption"], sweep, balancing, 0, flat_margin(BodyNode()))[0]}


def arm_identity(node, agent: QLearning, arm: Arm, quantity_names) -> tuple:
    """What an arm's runs depend on: the node, the agent and the reward with the values of the
    parameters it takes (given or defaulted). R3 ignores beta, so R3 with any beta is one arm;
    a reading equal to the default is the default. Seeds and the environment flag are the
    caller's to add."""
    effective = arm.reward.parameter_values(quantity_names, arm.params)
    hashable = tuple(sorted((name, tuple(v) if isinstance(v, list) else v) for name, v in effective.items()))
    fn = arm.reward.fn
    return node, agent, arm.reward.name, fn.__module__, fn.__qualname__, id(fn), hashable


def _consumption_of_arms(spec: RunSpec, arms, oracle: bool, cache: dict | None) -> pd.DataFrame:
    """:func:`consumption_by_activity` of ``arms``, simulating only the arms not in ``cache``."""
    node = spec.node

    def simulate_table(some):
        sim = spec.simulate(some)
        expected = [expected_immediate_reward(node, sim, i) for i in range(len(some))] if oracle else None
        return consumption_by_activity(node, sim, expected)

    if cache is None:
        return simulate_table(arms)
    names = cache.setdefault(("quantity names", node), tuple(sample_quantities(node, n=1)))
    runs = (spec.seed, spec.n_seeds, spec.fix_environment)
    keys = [(arm_identity(node, spec.agent, arm, names), *runs, oracle) for arm in arms]
    missing = {}
    for arm, key in zip(arms, keys):
        if key not in cache and key not in missing:
            missing[key] = arm
    if missing:
        table = simulate_table(list(missing.values()))
        for key, arm in missing.items():  # an arm's runs do not depend on the arms beside it
            cache[key] = table[table["reward"] == arm.label].reset_index(drop=True)
    parts = [cache[key].assign(reward=arm.label) for arm, key in zip(arms, keys)]
    return pd.concat(parts, ignore_index=True)


def run_table5(spec: RunSpec, options: Table5Options | None = None) -> ExperimentResult:
    """Table 5: the paper's three ratings of R1-R5, measured over ``spec.n_seeds`` runs."""
    results = body_results(spec, options, oracle=False)
    tables, table = results["table5"], results["table5"]["table5"]
    result = ExperimentResult(
        tables=tables,
        texts={"table5.md": table5_markdown(table, spec.n_seeds)},
        summary={
            "ratings": {r.reward: [r.configurable, r.energy_consumption, r.compliance] for r in table.itertuples()}
        },
    )
    return with_comparison(result, results["fig3"]["consumption"], spec.arms(), spec.seed)


def beta_sweep_arms(rewards, reward_params, options: Table5Options) -> int:
    """The arms :func:`body_results` simulates in its one batch: every reward, and each beta of
    the sweep for the rewards balanced by beta (the preflight's memory estimate)."""
    from replicate.rewards import get_reward

    with_beta = sum("beta" in get_reward(reward).balancing for reward in rewards)
    return max(len(rewards), 1) + with_beta * len(options.beta_sweep)


run_table5.batch_arms = beta_sweep_arms


def table5_markdown(table: pd.DataFrame, n_seeds: int) -> str:
    """Table 5 as Markdown: our measured ratings beside the paper's."""
    ratings = ("configurable", "energy_consumption", "compliance")
    rows = [
        [r.reward, *(f"{getattr(r, k)} / {getattr(r, 'paper_' + k) or '?'}" for k in ratings)]
        + [f"{r.weekly_consumption_norm:.3f}"]
        for r in table.itertuples()
    ]
    header = ["Reward", "Configurable", "Energy consumption", "Compliance with the objective"]
    lines = markdown_table([*header, "weekly consumption (norm.)"], rows)
    return "\n".join([f"Table 5, measured over {n_seeds} seeds (ours / paper's).", "", *lines]) + "\n"


# --- sensitivity of the body-node claims -----------------------------------------------------------
def sensitivity_cases(variations, spec: RunSpec | None = None) -> list[tuple]:
    """The cases of :func:`run_body_sensitivity`: the default, then (section, key, value) of
    each one-at-a-time variation; a key that ``spec``'s agent or node lacks (if given) is refused before any run."""
    cases = [("default", "", None)]
    for section, key, values in variations:
        if section not in ("reward_params", "agent", "node"):
            raise ConfigError("options.variations", section, "reward_params, agent or node")
        if (
            spec is not None
            and section != "reward_params"
            and key not in (keys := [f.name for f in dataclasses.fields(getattr(spec, section))])
        ):
            raise ConfigError(
                "options.variations", f"[{section}, {key}, ...]", f"a key of {section}: {', '.join(keys)}"
            )
        cases += [(section, key, v) for v in values]
    return cases


def sensitivity_rows(spec: RunSpec, cases, options: Table5Options) -> list:
    """The rows of the sensitivity table, a list per case of ``cases``: every body-node claim
    measured on Figure 3's and Table 5's tables rerun under the case."""
    per_case = []
    cache: dict = {}  # each distinct arm is simulated once across the cases
    agent = spec.agent
    for section, key, value in progress.iterate(cases, desc="body_sensitivity cases"):
        n, a, p = spec.node, agent, dict(spec.reward_params)
        if section == "agent":
            changes = {key: value}
            if key == "epsilon_max":  # keep k = epsilon_max - epsilon_min, as the default does
                changes["k"] = max(value - agent.epsilon_min, 0.0)
            a = dataclasses.replace(agent, **changes)
        elif section == "node":
            if isinstance(value, list):  # a tuple field given as a list (from a config): hashable, as the node's own
                value = tuple(value)
            n = dataclasses.replace(n, **{key: value})
        elif section == "reward_params":
            p[key] = value
        case = spec.replace(node=n, agent=a, reward_params=p)
        results = body_results(case, options, oracle=False, cache=cache, sweep_table=False)
        label = "default" if section == "default" else f"{key}={value}"
        per_case.append(claim_statuses({"variation": label, "section": section, "key": key, "value": value}, results))
    return per_case


def run_body_sensitivity(
    spec: RunSpec,
    options: BodySensitivityOptions | None = None,
    part: tuple[int, int] | None = None,
    parts: list | None = None,
):
    """The status of every body-node claim under one-at-a-time changes of the unreported
    parameters, the readings and beta (Figure 3 and Table 5 rerun for each).

    The main job's workers share the cases: ``part=(index, count)`` computes only cases index,
    index + count, index + 2 count ... and returns their rows with their positions; ``parts``
    (the count parts' returns) makes the result from them. The rows of a case do not depend on
    which cases share its part."""
    from replicate.plots import plot_claim_statuses

    options = options or BodySensitivityOptions()
    cases = sensitivity_cases(options.variations, spec)
    rows = shared(cases, lambda some: sensitivity_rows(spec, some, options), part, parts)
    if part is not None:
        return rows
    table = pd.DataFrame([row for case in rows for row in case])
    changed = table[table["status"] != table["recorded"]]
    return ExperimentResult(
        tables={"sensitivity": table},
        figures={"body_sensitivity": plot_claim_statuses(table).figure},
        summary={
            "cases": len(cases),
            "claims": table["claim"].nunique(),
            "flips": {c: sorted(set(g["variation"])) for c, g in changed.groupby("claim")},
        },
    )


run_body_sensitivity.batch_arms = beta_sweep_arms
