"""Coursework experiments: diagnose any reward before learning, and compare any rewards on the buoy
(and a student's rewards on the body node, :func:`body_comparison`).

* ``diagnose``: per reward, the optimal policy from the model (oracle on the body node, value
  iteration on the buoy), whether it depends on the state, and the learned policy beside it
  (:mod:`replicate.diagnosis`).
* ``buoy_rewards``: any list of rewards, the paper's and the user's, on both batteries and
  paired weathers; learning time against each reward's own value-iteration optimum, with the
  censoring kept (learned fraction, median, restricted mean), time below 25 %, runs that
  emptied the battery, mean Fs, energy used, and paired differences against R6 and R7.
"""

from __future__ import annotations

import numpy as np

from replicate._lazy import pd
from replicate.censored import median_days
from replicate.diagnosis import (
    diagnose_all,
    diagnosis_markdown,
    diagnosis_table,
    learned_agreement,
    learned_outcomes,
    metric_columns,
    metric_rows,
    outcomes_markdown,
)
from replicate.engine import Arm
from replicate.errors import check_in_range
from replicate.experiments import ExperimentResult
from replicate.experiments.buoy_runs import learned_by_day_table, per_seed_table, runs_by_capacity
from replicate.experiments.spec import BuoyRewardsOptions, DiagnoseOptions, RunSpec

#: The paper's buoy rewards, against which every reward of ``buoy_rewards`` is compared.
REFERENCES = ("R6", "R7")


# --- diagnose ----------------------------------------------------------------------------------
def run_diagnose(spec: RunSpec, options: DiagnoseOptions | None = None) -> ExperimentResult:
    """Reward diagnosis on the spec's node: can each reward adapt at all?

    ``spec.n_seeds`` Q-learning runs per reward make the learned policy (if
    ``options.learned_policy``); ``options.n_runs`` environments make the model the optimum is
    computed on (random-policy deployments on the body node, default 100; weathers of the
    estimated MDP on the buoy, default 20); actions within ``options.tie_tolerance`` tie. With the learned policy,
    ``outcomes`` compares what the rewards' learning did (battery and actions, paired against
    the first reward; :func:`replicate.diagnosis.learned_outcomes`).
    """
    from replicate.plots import plot_diagnosis

    options = options or DiagnoseOptions()
    node, tie_tolerance = spec.node, check_in_range("options.tie_tolerance", options.tie_tolerance, 0.0, 1.0)
    arms = spec.arms()  # diagnose checks options.n_runs
    diagnoses = diagnose_all(node, arms, spec.seed, spec.agent.gamma, options.n_runs, tie_tolerance)
    agreements, tables, texts = None, {}, {}
    if options.learned_policy:  # the rewards compared on the same environments: what their learning did
        sim = spec.simulate(arms)
        agreements = [learned_agreement(d, sim, i) for i, d in enumerate(diagnoses)]
        tables["outcomes"] = learned_outcomes(node, sim, spec.seed)
        texts["outcomes.md"] = outcomes_markdown(tables["outcomes"])
    table = diagnosis_table(node, diagnoses, agreements)
    fig = plot_diagnosis(table).figure
    return ExperimentResult(
        tables={"diagnosis": table, **tables},
        texts={"diagnosis.md": diagnosis_markdown(node, table, diagnoses), **texts},
        figures={"diagnose": fig},
        summary={
            "adapts": {d.label: d.adapts for d in diagnoses},
            "optimal_actions": {d.label: (d.policy + 1).tolist() for d in diagnoses},
            "smallest_gap": {d.label: float(np.nanmin(d.gap)) for d in diagnoses},
        },
    )


# --- buoy_rewards ------------------------------------------------------------------------------
#: Per-run metrics compared between rewards: column of the per-seed table -> (metric, kind).
#: ``proportion`` metrics get an exact binomial interval, ``mean`` ones a BCa bootstrap.
METRICS = (
    ("learned", "learned_fraction", "proportion"),
    ("restricted_learning_days", "restricted_mean_learning_days", "mean"),
    ("fraction_below_25", "fraction_below_25", "mean"),
    ("emptied_battery", "emptied_fraction", "proportion"),
    ("mean_fs", "mean_fs", "mean"),
    ("energy_wh_per_day", "energy_wh_per_day", "mean"),
)


def buoy_per_seed(run) -> pd.DataFrame:
    """One row per run: the buoy's per-seed table, with censored learning times kept censored.

    ``learning_time_days`` is empty (NaN) for a run that has not learnt within the window and
    ``learning_status`` says so; ``restricted_learning_days`` is min(L, window), the quantity
    whose mean is the restricted mean; ``emptied_battery`` is whether demand went unmet;
    ``energy_wh_per_day`` the energy the node used.
    """
    node = run.node
    table = per_seed_table(run)
    window = float(node.days)
    learned = table["learned"].to_numpy()
    table["restricted_learning_days"] = np.minimum(table["learning_time_days"].to_numpy(), window)
    table["learning_time_days"] = np.where(learned, table["learning_time_days"], np.nan)
    table["learning_status"] = np.where(learned, "learnt", f"not learnt within {window:g} days")
    table["emptied_battery"] = ~table["alive"].to_numpy()
    table["energy_wh_per_day"] = run.sim.log["delivered_wh"][run.sl].sum(axis=1) / window
    return table


def _median_text(m, window: float) -> str:
    if not np.isfinite(m.value):
        return f"not reached: fewer than half learnt within {window:g} days"
    high = f"{m.high:.2f}" if np.isfinite(m.high) else f"> {window:g}"
    return f"{m.value:.2f} [{m.low:.2f}, {high}]"


def compare_rewards(per_seed: pd.DataFrame, references: set, seed: int, metrics=METRICS) -> pd.DataFrame:
    """The comparison table: one row per battery x reward x metric of ``metrics``, with its 95 %
    interval and the paired difference (same runs, same weathers) against R6 and against R7.

    The median learning time (Kaplan-Meier, censoring kept) has no paired difference; it is
    NaN where fewer than half the runs learnt within the window (``text`` says so).
    """
    rows = []
    for cap, by_cap in per_seed.groupby("capacity_ah", sort=False):
        window = float(by_cap["days"].iloc[0])
        arrays = {reward: g.sort_values("run") for reward, g in by_cap.groupby("reward", sort=False)}
        for reward, g in arrays.items():
            base = {"capacity_ah": cap, "reward": reward, "reference": reward in references, "n_seeds": len(g)}
            base["window_days"] = window
            m = median_days(np.where(g["learned"], g["learning_time_days"], window), g["learned"])
            finite = [v if np.isfinite(v) else np.nan for v in (m.value, m.low, m.high)]
            rows.append(base | metric_columns("median_learning_days", *finite, _median_text(m, window)))
            rows += metric_rows(base, g, arrays, metrics, REFERENCES, seed)
    return pd.DataFrame(rows)


def comparison_markdown(table: pd.DataFrame, n_seeds: int, tolerance: float) -> str:
    """The comparison as Markdown: the metrics per reward and battery, then the paired
    differences against R6 and R7 (95 % CIs)."""
    names = {
        "learned_fraction": "learnt",
        "median_learning_days": "median learning time (days)",
        "restricted_mean_learning_days": "restricted mean (days)",
        "fraction_below_25": "time below 25 %",
        "emptied_fraction": "runs emptying the battery",
        "mean_fs": "mean Fs",
        "energy_wh_per_day": "energy used (Wh/day)",
    }
    window = table["window_days"].iloc[0]
    by_arm = [
        ([f"{cap:g} Ah", reward + (" (ref.)" if g["reference"].iloc[0] else "")], reward, g.set_index("metric"))
        for (cap, reward), g in table.groupby(["capacity_ah", "reward"], sort=False)
    ]
    lines = [
        f"Rewards on the buoy, {n_seeds} paired runs per reward and battery; learning time: the greedy policy "
        f"within {tolerance:.0%} regret of the reward's own value-iteration optimum, for good, within the "
        f'{window:g}-day window (runs that never get there are censored: "not learnt within {window:g} days"). '
        "(ref.) marks R6 and R7 added as references.",
        "",
    ]
    paired = [m for m in names if m != "median_learning_days"]
    return "\n".join(lines + comparison_tables(by_arm, ["battery", "reward"], names, paired, REFERENCES, "weathers"))


def comparison_tables(by_arm, first: list[str], names: dict, paired: list[str], references, same: str) -> list[str]:
    """Markdown lines: the value [95 % CI] of each metric of ``names`` (metric -> column header)
    per arm, then per reward of ``references`` the paired differences of the ``paired`` metrics
    against it (run k of every arm sees the same ``same``).

    Args:
        by_arm: (leading cells, reward, the arm's rows of the comparison table indexed by metric)
            per arm; ``first`` names the leading cells.
    """
    metrics = list(names)
    lines = markdown_table([*first, *names.values()], [[*cells, *g.loc[metrics, "text"]] for cells, _, g in by_arm])
    for ref in references:
        lines += ["", f"Paired differences, reward minus {ref} (same {same}), mean [95 % CI]:", ""]
        rows = [
            [*cells, *(_difference_text(g, m, ref) for m in paired)] for cells, reward, g in by_arm if reward != ref
        ]
        lines += markdown_table([*first, *(names[m] for m in paired)], rows)
    return lines + [""]


def _difference_text(g, metric: str, ref: str) -> str:
    """``+d [+low, +high]``: the paired difference of ``metric`` against ``ref`` and its CI."""
    d, low, high = (g.loc[metric, f"minus_{ref}{suffix}"] for suffix in ("", "_ci_low", "_ci_high"))
    return f"{d:+.3g} [{low:+.3g}, {high:+.3g}]"


def markdown_table(header: list[str], rows) -> list[str]:
    """A Markdown table's lines (:meth:`pandas.DataFrame.to_markdown`): the header, its rule,
    one line per row of cells (strings, kept as written)."""
    return pd.DataFrame(list(rows), columns=header).to_markdown(index=False, disable_numparse=True).splitlines()


# --- a student's rewards on the body node ------------------------------------------------------
#: Per-run measures of the body experiments compared between rewards (as :data:`METRICS`):
#: normalised consumption per activity and overall, the relax-run rise (Table 5's
#: compliance), the final state of charge and the runs whose battery never ran empty.
BODY_METRICS = (
    *((f"consumption_{a}", f"consumption_{a}", "mean") for a in ("relax", "walk", "run")),
    ("weekly_consumption_norm", "weekly_consumption_norm", "mean"),
    ("run_minus_relax", "run_minus_relax", "mean"),
    ("final_soc", "final_soc", "mean"),
    ("alive", "alive_fraction", "proportion"),
)
BODY_NAMES = ("relax", "walk", "run", "overall", "run - relax", "final SoC", "never emptied")


def body_comparison(per_seed: pd.DataFrame, arms: list[Arm], seed: int) -> tuple[pd.DataFrame, str] | None:
    """The comparison table and its Markdown of a body-node run with a reward of the user's
    (None for the paper's rewards alone): :data:`BODY_METRICS` per reward with 95 % intervals,
    and paired differences (run k of every reward sees the same wearer) against each of the
    paper's rewards in the run.

    Args:
        per_seed: :func:`replicate.experiments.body.consumption_by_activity` of ``arms``.
    """
    from replicate.analysis.body import weekly_consumption

    if all(arm.reward.equation for arm in arms):
        return None
    references = [arm.label for arm in arms if arm.reward.equation]
    runs = per_seed.pivot(index=["reward", "run"], columns="activity", values="consumption_norm")
    runs = runs.add_prefix("consumption_").assign(
        run_minus_relax=lambda t: t["consumption_run"] - t["consumption_relax"]
    )
    runs["weekly_consumption_norm"] = weekly_consumption(per_seed).stack()
    runs = runs.join(per_seed.groupby(["reward", "run"])[["final_soc", "alive"]].first()).reset_index()
    by_reward = {arm.label: runs[runs["reward"] == arm.label] for arm in arms}
    rows = []
    for reward, g in by_reward.items():
        base = {"reward": reward, "reference": reward in references, "n_seeds": len(g)}
        rows += metric_rows(base, g, by_reward, BODY_METRICS, references, seed)
    table = pd.DataFrame(rows)
    n = len(runs) // len(arms)
    lines = [
        f"Rewards on the body node, {n} paired runs per reward (run k of every reward sees the same wearer): "
        "normalised consumption (average current over the largest action current) per activity and overall "
        "(time-weighted), the rise from relax to run (Table 5's compliance), the final state of charge and "
        "the runs whose battery never ran empty; mean [95 % CI]."
        + ("" if references else " No paper reward is in the run: add R1-R5 to rewards for paired differences."),
        "",
    ]
    by_arm = [([reward], reward, g.set_index("metric")) for reward, g in table.groupby("reward", sort=False)]
    names = dict(zip((m for _, m, _ in BODY_METRICS), BODY_NAMES))
    return table, "\n".join(lines + comparison_tables(by_arm, ["reward"], names, list(names), references, "wearer"))


def run_buoy_rewards(spec: RunSpec, options: BuoyRewardsOptions | None = None) -> ExperimentResult:
    """Any rewards on the buoy, on each battery of ``options.capacities_ah``, on paired weathers.

    Every reward's runs see the same weathers (common random numbers: run i has the same
    weather for every reward and battery); R6 and R7 are added as reference arms when the list
    lacks them. Writes the per-seed table, the comparison table (CSV and Markdown), the
    learned-by-day curves, each reward's diagnosis (on ``options.n_runs`` weathers) with its
    learned policy beside it, and one figure.
    """
    from replicate.plots import plot_reward_comparison

    options = options or BuoyRewardsOptions()
    arms = spec.arms()  # R6 and R7 added as references where the list lacks them
    added = [Arm.make(name, spec.reward_params) for name in REFERENCES if name not in {a.label for a in arms}]
    arms, references = arms + added, {a.label for a in added}
    tables = compare_arms_on_buoy(spec, arms, references, options)
    table = tables["comparison"]
    fig = plot_reward_comparison(tables["learned_by_day"], table, window_days=float(spec.node.days)).figure
    headline = table[table["metric"].isin(["learned_fraction", "median_learning_days"])]
    return ExperimentResult(
        tables=tables,
        texts={"comparison.md": comparison_markdown(table, spec.n_seeds, options.tolerance)},
        figures={"buoy_rewards": fig},
        summary={
            "references_added": sorted(references),
            "learning": {f"{r.reward}/{r.capacity_ah:g} Ah/{r.metric}": r.text for r in headline.itertuples()},
        },
    )


def compare_arms_on_buoy(spec: RunSpec, arms: list[Arm], references: set, options: BuoyRewardsOptions) -> dict:
    """Every arm (R6 and R7 among them) on the spec's buoy with each battery of
    ``options.capacities_ah``, on paired weathers: the tables ``per_seed``, ``comparison``
    (:func:`compare_rewards`), ``learned_by_day`` and ``diagnosis`` (each arm's, on
    ``options.n_runs`` weathers, with its learned policy beside it).

    Args:
        references: labels of the arms added only as references (marked in the tables).
    """
    runs_by_cap = runs_by_capacity(spec, arms, options.capacities_ah, options.tolerance)
    diagnosis_tables = [
        beside_learned(runs[0].node, arms, runs[0].sim, spec, options.n_runs)[0].assign(capacity_ah=cap)
        for cap, runs in runs_by_cap.items()
    ]
    per_seed = pd.concat([buoy_per_seed(r) for runs in runs_by_cap.values() for r in runs], ignore_index=True)
    per_seed["reference"] = per_seed["reward"].isin(references)
    return {
        "per_seed": per_seed,
        "comparison": compare_rewards(per_seed, references, spec.seed),
        "learned_by_day": learned_by_day_table(runs_by_cap),
        "diagnosis": pd.concat(diagnosis_tables, ignore_index=True),
    }


def beside_learned(node, arms, sim, spec: RunSpec, n_runs: int | None = None) -> tuple[pd.DataFrame, list]:
    """Each arm's diagnosis on ``node`` (``n_runs`` environments of the model) with the policy
    its runs in ``sim`` learnt beside it: (:func:`replicate.diagnosis.diagnosis_table`, the diagnoses)."""
    diagnoses = diagnose_all(node, arms, spec.seed, spec.agent.gamma, n_runs)
    agreements = [learned_agreement(d, sim, i) for i, d in enumerate(diagnoses)]
    return diagnosis_table(node, diagnoses, agreements), diagnoses
