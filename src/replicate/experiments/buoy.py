"""Buoy experiments: the paper's Figures 4-8, the learning-time comparison and its sensitivity.

The runs and their per-run tables are :mod:`replicate.experiments.buoy_runs`'.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from replicate import paper, progress
from replicate._lazy import pd
from replicate.analysis.arms import make_arms
from replicate.analysis.buoy import reduction_ci
from replicate.censored import median_days, median_reduction
from replicate.errors import ConfigError, check_in_range
from replicate.experiments import ExperimentResult, claim_statuses
from replicate.experiments.buoy_runs import (
    check_r6_r7,
    daily_rho_table,
    frequency_by_battery,
    greedy_by_day_table,
    learned_by_day_table,
    per_seed_table,
    run_buoy,
    runs_by_capacity,
    trajectory_tables,
)
from replicate.experiments.learning_readings import definition_summaries, definition_tables
from replicate.experiments.spec import (
    BuoyFigureOptions,
    LearningTimeOptions,
    LearningTimeSensitivityOptions,
    RunSpec,
    listed,
)
from replicate.learning import learning_time_steps
from replicate.stats import mean_ci


def run_buoy_figure(spec: RunSpec, options: BuoyFigureOptions | None = None, figure: str = "fig") -> ExperimentResult:
    """Figures 4-8 (``figure``: the figure's name): battery level and measurement frequency
    over the deployment, one reward."""
    from replicate.plots import plot_buoy_trajectory

    options, node = options or BuoyFigureOptions(), spec.node
    arms = spec.arms()
    if len(arms) != 1:
        raise ConfigError("rewards", list(spec.rewards), "exactly one reward for a buoy trajectory figure")
    run = run_buoy(spec, arms, options.tolerance)[0]
    band, rep, shown = trajectory_tables(run)
    per_seed, freq, greedy_by_day = per_seed_table(run), frequency_by_battery(run), greedy_by_day_table(run)
    title = f"{run.arm.label}, {node.capacity_ah:g} Ah, {node.days} days from {node.start_date} ({spec.n_seeds} seeds)"
    fig = plot_buoy_trajectory(band, rep, per_seed, greedy_by_day=greedy_by_day, title=title).figure
    lt = mean_ci(run.learning_days, seed=spec.seed)
    # the median keeps the censoring (runs not learnt count as "later than the window"); inf,
    # written as null, when fewer than half the runs learnt
    median = [float(v) if np.isfinite(v) else None for v in median_days(run.learning_days, run.learned)]
    return ExperimentResult(
        tables={
            "per_seed": per_seed,
            "band": band,
            "representative": rep,
            "frequency_by_battery": freq,
            "daily_rho": daily_rho_table(run),
            "greedy_by_day": greedy_by_day,
        },
        figures={figure: fig},
        summary={
            "representative_run": shown,
            "learning_time_days": [lt.mean, lt.low, lt.high],
            "learned_fraction": float(run.learned.mean()),
            "median_learning_days": median,
            "reached_critical_band_fraction": float(per_seed["reached_critical_band"].mean()),
            "min_soc_mean": float(per_seed["min_soc"].mean()),
            "optimal_fs_per_bin": node.fs(run.model.policy).round(4).tolist(),
        },
    )


def summarise_learning(runs_by_cap: dict, seed: int, tolerance: float) -> pd.DataFrame:
    """Learning time of R6 and R7 per battery at one regret tolerance, with the reduction.

    A run that has not learnt by the end counts as the window's length (censored): the
    median and the learned fraction are given beside the mean for that reason.
    """
    columns = ["tolerance", "capacity_ah", "reward", "learning_time_days", "ci_low", "ci_high", "median_days"]
    rows = []
    for cap, runs in runs_by_cap.items():
        days = {}
        for r in runs:
            steps, learned = learning_time_steps(r.regret, tolerance)
            days[r.arm.label] = d = steps * r.node.step_h / 24
            est = mean_ci(d, seed=seed)
            median, paper_days = float(np.median(d)), paper.LEARNING_DAYS[r.arm.label]
            rows.append(
                (tolerance, cap, r.arm.label, est.mean, est.low, est.high, median, learned.mean(), est.n, paper_days)
            )
        point, low, high = reduction_ci(days["R6"], days["R7"], seed)
        reduction = "reduction R7 vs R6"
        rows.append((tolerance, cap, reduction, point, low, high, np.nan, np.nan, len(days["R6"]), paper.REDUCTION))
    return pd.DataFrame(rows, columns=columns + ["learned_fraction", "n_seeds", "paper_days"])


def median_reduction_table(per_seed: pd.DataFrame, seed: int, tolerance: float) -> pd.DataFrame:
    """The reduction of the median learning time, 1 - median(L7) / median(L6), per battery of
    ``per_seed`` (:func:`replicate.experiments.buoy_runs.per_seed_table` of R6 and R7), with its
    bootstrap CI paired by seed (:func:`replicate.censored.median_reduction`): medians of
    Kaplan-Meier with the censoring kept, not means that count an unlearnt run as the window.

    Returns:
        Columns tolerance, capacity_ah, r6_median_days, r7_median_days (inf: not reached),
        reduction, ci_low, ci_high (NaN where a median is not reached in some resample),
        not_reached_fraction (of the resamples), n_seeds, paper_reduction, text.
    """
    rows = []
    for cap, g in per_seed.groupby("capacity_ah", sort=False):
        by = {r: g[g["reward"] == r].sort_values("run") for r in ("R6", "R7")}
        times = [by[r][c].to_numpy() for r in ("R6", "R7") for c in ("learning_time_days", "learned")]
        m = median_reduction(*times, seed)
        if not np.isfinite(m.value):
            text = "no number: a median is not reached (fewer than half the runs learnt)"
        elif not np.isfinite(m.low):
            text = f"{m.value:+.0%}, no CI: a median is not reached in {m.not_reached_fraction:.1%} of the resamples"
        else:
            text = f"{m.value:+.0%} [{m.low:+.0%}, {m.high:+.0%}]"
        rows.append(
            {"tolerance": tolerance, "capacity_ah": cap, "r6_median_days": m.median_a, "r7_median_days": m.median_b}
            | {"reduction": m.value, "ci_low": m.low, "ci_high": m.high, "not_reached_fraction": m.not_reached_fraction}
            | {"n_seeds": len(by["R6"]), "paper_reduction": paper.REDUCTION, "text": text}
        )
    return pd.DataFrame(rows)


def learning_time_from_runs(tables: dict) -> dict:
    """The tables over all runs that learning_time's claim reads, recomputed from the rows of
    ``per_seed`` and ``definitions_per_seed`` (:attr:`replicate.experiments.Experiment.from_runs`);
    the bootstrap's seed is 0."""
    per_seed = tables["per_seed"]
    windows = per_seed.groupby("capacity_ah")["days"].first().astype(float).to_dict()
    definitions, reductions = definition_summaries(tables["definitions_per_seed"], windows, 0)
    tolerance = float(tables["median_reduction"]["tolerance"].iloc[0])
    medians = median_reduction_table(per_seed, 0, tolerance)
    return {"definitions": definitions, "definition_reductions": reductions, "median_reduction": medians}


def learning_time_comparison(spec: RunSpec, capacities_ah, tolerance: float) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Learning times of R6 and R7 on the spec's buoy with each battery of ``capacities_ah``:
    the per-seed table, the summary table and the runs (``{capacity: runs}``)."""
    runs_by_cap = runs_by_capacity(spec, make_arms(["R6", "R7"], spec.reward_params), capacities_ah, tolerance)
    per_seed = pd.concat([per_seed_table(r) for runs in runs_by_cap.values() for r in runs], ignore_index=True)
    return per_seed, summarise_learning(runs_by_cap, spec.seed, tolerance), runs_by_cap


def run_learning_time(spec: RunSpec, options: LearningTimeOptions | None = None) -> ExperimentResult:
    """R6 vs R7 learning time on both batteries, beside the paper's 81 % reduction, at the
    chosen regret tolerance and, in ``tolerance_sweep.csv``, at others; ``median_reduction.csv``
    gives the reduction of the censored (Kaplan-Meier) medians with its paired bootstrap CI."""
    import matplotlib.pyplot as plt

    from replicate.plots import plot_learned_by_day, plot_learning_times

    options = options or LearningTimeOptions()
    seed, tolerance, tolerance_sweep = spec.seed, options.tolerance, options.tolerance_sweep
    check_r6_r7(spec.rewards)
    for tol in tolerance_sweep:
        check_in_range("options.tolerance_sweep", tol, 0.0, 1.0)
    per_seed, summary, runs = learning_time_comparison(spec, options.capacities_ah, tolerance)
    sweep = pd.concat([summarise_learning(runs, seed, tol) for tol in tolerance_sweep], ignore_index=True)
    definitions_per_seed, definitions, reductions = definition_tables(runs, seed, tolerance)
    curves = learned_by_day_table(runs)
    medians = median_reduction_table(per_seed, seed, tolerance)
    _, (left, right) = plt.subplots(1, 2, figsize=(14, 4.2), constrained_layout=True)
    fig = plot_learning_times(per_seed, summary, tolerance, ax=left, medians=medians).figure
    plot_learned_by_day(curves, window_days=float(spec.node.days), ax=right)
    red = summary[summary["reward"] == "reduction R7 vs R6"]
    return ExperimentResult(
        tables={
            "per_seed": per_seed,
            "summary": summary,
            "tolerance_sweep": sweep,
            "learned_by_day": curves,
            "definitions_per_seed": definitions_per_seed,
            "definitions": definitions,
            "definition_reductions": reductions,
            "median_reduction": medians,
        },
        figures={"learning_time": fig},
        summary={
            "reduction": {str(r.capacity_ah): [r.learning_time_days, r.ci_low, r.ci_high] for r in red.itertuples()},
            "median_reduction": {str(r.capacity_ah): r.text for r in medians.itertuples()},
        },
    )


def _fidelity_cases(spec: RunSpec, options: LearningTimeSensitivityOptions) -> list:
    """(variation, node, agent, capacities, claimed) of every fidelity case, the default first;
    ``claimed``: the claims are measured on it (:func:`claim_rows`): the default and the load
    variations, which change the node's energy balance (the model-fidelity ones are left out:
    the main job's time)."""
    if any(not isinstance(v, (list, tuple)) or len(v) != 2 or not isinstance(v[1], bool) for v in options.state_spaces):
        raise ConfigError(
            "options.state_spaces",
            listed(options.state_spaces),
            "a list of [n_battery_bins, day_night_state] pairs, e.g. [[4, false], [8, true]]",
        )
    for g in options.gammas:
        check_in_range("options.gammas", g, 0.0, 1.0)
    node, agent, caps = spec.node, spec.agent, list(options.capacities_ah)
    cases = [("default", node, agent, caps, True)]
    for bins, day_night in options.state_spaces:
        label = f"{bins} bins" + (" + day/night" if day_night else "")
        cases.append(
            (label, dataclasses.replace(node, n_battery_bins=bins, day_night_state=day_night), agent, caps, False)
        )
    # the agent's gamma, and value iteration's with it (run_buoy)
    cases += [(f"gamma={g:g}", node, dataclasses.replace(agent, gamma=g), caps, False) for g in options.gammas]
    fields = {f.name for f in dataclasses.fields(node)}
    for pair in options.loads:
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2 and pair[0] in fields):
            raise ConfigError(
                "options.loads", listed(options.loads), "[buoy parameter, value] pairs, e.g. [[derate, 0.86]]"
            )
        try:
            cases.append((f"{pair[0]}={pair[1]:g}", dataclasses.replace(node, **{pair[0]: pair[1]}), agent, caps, True))
        except (ConfigError, TypeError, ValueError) as exc:  # the node's own check, or a value that is no number
            allowed = exc.allowed if isinstance(exc, ConfigError) else "a number"
            raise ConfigError("options.loads", listed(pair), f"node.{pair[0]}: {allowed}") from None
    return cases + [(f"battery {cap:g} Ah", node, agent, [cap], False) for cap in options.small_capacities_ah]


#: The figures whose runs a case of the learning-time sensitivity repeats: (figure, reward,
#: battery), as conf/exp/fig4.yaml ... fig7.yaml set them.
_BIG, _SMALL = paper.CAPACITIES_AH
FIGURE_RUNS = (("fig4", "R6", _BIG), ("fig5", "R6", _SMALL), ("fig6", "R7", _BIG), ("fig7", "R7", _SMALL))


def claim_rows(variation: str, runs_by_cap: dict, seed: int, tolerance: float, definitions, reductions) -> list:
    """Every claim that Figures 4-7's and the learning time's tables decide, measured on one
    case's runs of R6 and R7 (``definitions`` and ``reductions``: its tables of
    :func:`replicate.experiments.learning_readings.definition_tables`): rows variation, claim,
    status, recorded, evidence, as body_sensitivity's; none for a case without the figures' batteries."""
    runs = {(r.arm.label, cap): r for cap, some in runs_by_cap.items() for r in some}
    if any((reward, cap) not in runs for _, reward, cap in FIGURE_RUNS):
        return []

    per_seed = {key: per_seed_table(run) for key, run in runs.items()}
    made = {"frequency_by_battery": frequency_by_battery, "daily_rho": daily_rho_table}
    results = {
        name: {"per_seed": per_seed[reward, cap]} | {k: f(runs[reward, cap]) for k, f in made.items()}
        for name, reward, cap in FIGURE_RUNS
    }
    medians = median_reduction_table(pd.concat(per_seed.values(), ignore_index=True), seed, tolerance)
    results["learning_time"] = dict(definitions=definitions, definition_reductions=reductions, median_reduction=medians)
    return claim_statuses({"variation": variation}, results)


def energy_balance(runs_by_cap: dict) -> dict:
    """The buoy's mean daily harvest over the runs' weathers (the same for every battery and
    reward) and its highest daily load (every decision at the highest frequency), in Wh/day."""
    run = next(iter(runs_by_cap.values()))[0]
    buoy, sim = run.node, run.sim
    harvest = sim.log["harvest_wh"][: sim.n_seeds].sum(axis=1).mean() / buoy.days
    load = float(buoy.load_wh(buoy.n_actions - 1, sim.env.dark_fraction[: buoy.n_steps]).sum() / buoy.days)
    return {"mean_harvest_wh_per_day": harvest, "max_load_wh_per_day": load}


def fidelity_tables(
    spec: RunSpec, cases, tolerance: float, default_runs: dict | None = None
) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The learning-time claim under every fidelity variation and every learning-time definition.

    Args:
        spec: the runs' seeds and reward parameters (each case has its own node and agent).
        cases: from :func:`_fidelity_cases`.
        default_runs: the default case's runs when already simulated (``{capacity: runs}``).

    Returns:
        (fidelity, optimal_policies, claims): per variation, battery and definition the restricted
        mean, median and learned fraction of R6 and R7, the paired reduction with its CI, whether
        value iteration's optimal policies of R6 and R7 differ in any state, and the energy
        balance (:func:`energy_balance`); those optimal policies, one row per variation, battery,
        reward and state; and every buoy claim's status in each claimed case (:func:`claim_rows`).
    """

    rows, policies, claims = [], [], []
    estimated = {}  # node -> the R6 and R7 models (p, r) of the cases run so far
    for variation, buoy, agent, caps, claimed in progress.iterate(cases, desc="fidelity cases"):
        if variation == "default" and default_runs is not None:  # the scenarios' runs at the node's own
            runs_by_cap = default_runs
        else:
            arms = make_arms(["R6", "R7"], spec.reward_params)
            runs_by_cap = runs_by_capacity(spec.replace(node=buoy, agent=agent), arms, caps, tolerance, estimated)
        for runs in runs_by_cap.values():
            estimated.setdefault(runs[0].node, [r.model for r in runs])
        _, by_reward, reductions = definition_tables(runs_by_cap, spec.seed, tolerance)
        if claimed:
            claims += claim_rows(variation, runs_by_cap, spec.seed, tolerance, by_reward, reductions)
        energy = energy_balance(runs_by_cap)
        for cap, runs in runs_by_cap.items():
            optimal = {r.arm.label: r.model.policy for r in runs}
            differ = [int(s) for s in np.flatnonzero(optimal["R6"] != optimal["R7"])]
            node = runs[0].node
            for r in runs:
                for s, a in enumerate(r.model.policy):
                    policies.append(
                        {"variation": variation, "capacity_ah": cap, "reward": r.arm.label, "gamma": agent.gamma}
                        | {"state": s, "battery_bin": s % node.n_battery_bins}
                        | {"sun_down": bool(node.day_night_state and s >= node.n_battery_bins)}
                        | {"optimal_action": int(a) + 1, "optimal_fs": float(node.fs(a))}
                    )
            for red in reductions[reductions["capacity_ah"] == cap].itertuples():
                g = by_reward[(by_reward["capacity_ah"] == cap) & (by_reward["definition"] == red.definition)]
                per = {row.reward: row for row in g.itertuples()}
                by_reward_columns = {
                    f"{col}_{lab}": getattr(per[lab], col)
                    for lab in ("R6", "R7")
                    for col in ("restricted_mean_days", "median_days", "learned_fraction")
                }
                rows.append(
                    {"variation": variation, "capacity_ah": cap, "n_states": node.n_states, "gamma": agent.gamma}
                    | {"definition": red.definition, "kind": red.kind}
                    | by_reward_columns
                    | {"reduction": red.reduction, "ci_low": red.ci_low, "ci_high": red.ci_high}
                    | {"optimal_policies_differ": bool(differ), "states_differing": " ".join(map(str, differ))}
                    | {"n_seeds": red.n_seeds, "window_days": red.window_days}
                    | energy
                )
    return pd.DataFrame(rows), pd.DataFrame(policies), pd.DataFrame(claims)


def run_sensitivity(spec: RunSpec, options: LearningTimeSensitivityOptions | None = None) -> ExperimentResult:
    """The learning-time claim across season, panel mounting and battery size
    (``sensitivity.csv``) and, at the node's own season and mounting, across the fidelity
    variations of the model: state spaces, gamma, the buoy's load assumptions and a smaller
    battery, under every learning-time definition (``fidelity.csv``, ``optimal_policies.csv``),
    with every claim of Figures 4-7 and the learning time measured under each (``claims.csv``)."""
    from replicate.plots import plot_fidelity, plot_sensitivity

    options = options or LearningTimeSensitivityOptions()
    node, tolerance = spec.node, options.tolerance
    check_r6_r7(spec.rewards)
    cases = _fidelity_cases(spec, options)
    rows = []
    default_runs = None
    scenarios = [(start, mounting) for start in options.start_dates for mounting in options.mountings]
    for start, mounting in progress.iterate(scenarios, desc="scenarios"):
        buoy = dataclasses.replace(node, start_date=start, mounting=mounting)
        per_seed, summary, runs = learning_time_comparison(spec.replace(node=buoy), options.capacities_ah, tolerance)
        if buoy == node:  # the fidelity table's default case: the same runs
            default_runs = runs
        energy = energy_balance(runs)
        for r in summary.itertuples():
            g = per_seed[(per_seed["capacity_ah"] == r.capacity_ah) & (per_seed["reward"] == r.reward)]
            rows.append(
                {"start_date": start, "mounting": mounting, "capacity_ah": r.capacity_ah, "reward": r.reward}
                | {"value": r.learning_time_days, "ci_low": r.ci_low, "ci_high": r.ci_high}
                | {"min_soc_mean": g["min_soc"].mean() if len(g) else np.nan}
                | energy
                | {"learned_fraction": r.learned_fraction}
            )
    table = pd.DataFrame(rows)
    fig = plot_sensitivity(table).figure
    red = table[table["reward"] == "reduction R7 vs R6"]
    holds = red[red["ci_low"] > 0]
    fidelity, policies, claims = fidelity_tables(spec, cases, tolerance, default_runs)
    regret = fidelity[fidelity["definition"] == "regret"]
    return ExperimentResult(
        tables={"sensitivity": table, "fidelity": fidelity, "optimal_policies": policies, "claims": claims},
        figures={"learning_time_sensitivity": fig, "learning_time_fidelity": plot_fidelity(fidelity).figure},
        summary={
            "scenarios": int(len(red)),
            "r7_faster_significantly": int(len(holds)),
            "reduction_at_least_81_percent": int((red["value"] >= paper.REDUCTION).sum()),
            "fidelity": {
                f"{r.variation} / {r.capacity_ah:g} Ah": {
                    "regret_reduction": [r.reduction, r.ci_low, r.ci_high],
                    "optimal_policies_differ": r.optimal_policies_differ,
                }
                for r in regret.itertuples()
            },
        },
    )
