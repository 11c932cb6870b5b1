"""Buoy experiments: the paper's Figures 4-8, the learning-time comparison and its sensitivity."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from replicate import paper, progress
from replicate.agent import QLearning
from replicate.analysis.arms import make_arms
from replicate.analysis.buoy import band_table, fs_24h, reduction_ci, representative_run
from replicate.engine import Arm, Simulation, greedy_sets, simulate
from replicate.errors import ConfigError, check_in_range
from replicate.experiments import ExperimentResult
from replicate.censored import learned_by_day, median_days
from replicate.learning import learning_time_steps, normalised_regret, occupancy
from replicate.models.buoy import Buoy
from replicate.planning import estimate_models
from replicate.stats import mean_ci

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd

#: Regret tolerance of the learning-time definition (see :mod:`replicate.learning`).
TOLERANCE = paper.LEARNING_TOLERANCE


@dataclasses.dataclass
class BuoyRun:
    """One reward's runs on one buoy, with everything derived from them."""

    node: Buoy
    arm: Arm
    sim: Simulation
    index: int
    regret: np.ndarray  #: (n, T)
    learning_days: np.ndarray  #: (n,)
    learned: np.ndarray  #: (n,)
    optimal_policy: np.ndarray  #: (S,)

    @property
    def sl(self):
        return self.sim.arm_slice(self.index)

    @property
    def soc(self) -> np.ndarray:
        return self.sim.charge[self.sl] / self.node.capacity_wh

    @property
    def fs(self) -> np.ndarray:
        return self.node.fs(self.sim.action[self.sl])


def run_buoy(node: Buoy, agent: QLearning, arms, seed: int, n_seeds: int, fix_environment=False,
             tolerance: float = TOLERANCE) -> list[BuoyRun]:
    """Simulate every arm on the buoy and measure learning times against value iteration."""
    check_in_range("options.tolerance", tolerance, 0.0, 1.0)
    sim = simulate(node, arms, agent, seed, n_seeds, fix_environment=fix_environment, record_policy=True)
    out = []
    models = estimate_models(node, sim.arms, seed, gamma=agent.gamma)  # one transition model for all rewards
    for i, (arm, model) in enumerate(zip(sim.arms, models)):
        sl = sim.arm_slice(i)
        regret = normalised_regret(sim.policy[sl], occupancy(sim.state[sl], node.n_states), model.q)
        steps, learned = learning_time_steps(regret, tolerance)
        out.append(BuoyRun(node, arm, sim, i, regret, steps * node.step_h / 24, learned, model.policy))
    return out


def frequency_by_battery(run: BuoyRun) -> pd.DataFrame:
    """Executed and greedy frequency per battery bin, per seed (bins a seed visited)."""
    import pandas as pd

    node = run.node
    states = run.sim.state[run.sl]
    fs = run.fs
    sets = greedy_sets(run.sim.policy[run.sl, -1], node.n_actions)  # (n, S, A)
    greedy = (sets * node.fs(np.arange(node.n_actions))).sum(axis=2) / sets.sum(axis=2)  # mean Fs over ties
    visits = np.stack([np.bincount(s, minlength=node.n_states) for s in states])
    rows = []
    for k in range(len(states)):
        for s in range(node.n_states):
            if visits[k, s]:
                rows.append({"reward": run.arm.label, "run": k, "bin": s,
                             "soc_low": s / node.n_states, "soc_high": (s + 1) / node.n_states,
                             "visits": int(visits[k, s]), "executed_fs": float(fs[k][states[k] == s].mean()),
                             "final_greedy_fs": float(greedy[k, s]),
                             "optimal_fs": float(node.fs(run.optimal_policy[s]))})
    return pd.DataFrame(rows)


def frequency_battery_correlation(run: BuoyRun) -> np.ndarray:
    """Spearman correlation, per seed, between the battery level and the executed Fs."""
    from scipy import stats

    soc, fs = run.soc[:, :-1], run.fs
    return np.array([stats.spearmanr(a, b).statistic if np.ptp(b) > 0 and np.ptp(a) > 0 else 0.0
                     for a, b in zip(soc, fs)])


def per_seed_table(run: BuoyRun) -> pd.DataFrame:
    import pandas as pd

    soc = run.soc
    unmet = run.sim.log["unmet_wh"][run.sl].sum(axis=1)
    return pd.DataFrame({
        "reward": run.arm.label, "capacity_ah": run.node.capacity_ah, "days": run.node.days,
        "run": np.arange(len(soc)),
        "learning_time_days": run.learning_days, "learned": run.learned,
        "final_regret": run.regret[:, -1],
        "min_soc": soc.min(axis=1), "final_soc": soc[:, -1],
        "fraction_below_25": (soc[:, 1:] < paper.CRITICAL_SOC).mean(axis=1),
        "reached_critical_band": (soc < paper.CRITICAL_SOC).any(axis=1),
        "mean_fs": run.fs.mean(axis=1),
        "fs_battery_spearman": frequency_battery_correlation(run),
        "unmet_wh": unmet, "alive": unmet == 0,
    })


def trajectory_tables(run: BuoyRun) -> tuple[pd.DataFrame, pd.DataFrame, int]:
    """Per-step bands over seeds and the representative seed's trajectory."""
    import pandas as pd

    node = run.node
    soc, fs = run.soc, run.fs
    T = fs.shape[1]
    days = np.arange(T) * node.step_h / 24
    fs_daily = fs_24h(node, fs)
    band = band_table(node, soc, fs)
    k = representative_run(soc)
    rep = pd.DataFrame({"day": days, "run": k, "soc": soc[k, :T], "fs": fs[k], "fs_24h": fs_daily[k],
                        "harvest_w": run.sim.log["harvest_wh"][run.sl][k] / node.step_h,
                        "dark_fraction": run.sim.env.dark_fraction[:T], "regret": run.regret[k]})
    return band, rep, k


def run_buoy_figure(node: Buoy, agent: QLearning, rewards, reward_params: dict, seed: int, n_seeds: int,
                    fix_environment: bool = False, figure: str = "fig", tolerance: float = TOLERANCE) -> ExperimentResult:
    """Figures 4-8: battery level and measurement frequency over the deployment, one reward."""
    from replicate.plots import plot_buoy_trajectory

    arms = make_arms(rewards, reward_params)
    if len(arms) != 1:
        raise ConfigError("rewards", list(rewards), "exactly one reward for a buoy trajectory figure")
    run = run_buoy(node, agent, arms, seed, n_seeds, fix_environment, tolerance)[0]
    band, rep, k = trajectory_tables(run)
    per_seed = per_seed_table(run)
    freq = frequency_by_battery(run)
    fig = plot_buoy_trajectory(band, rep, per_seed, title=f"{run.arm.label}, {node.capacity_ah:g} Ah, "
                               f"{node.days} days from {node.start_date} ({n_seeds} seeds)").figure
    lt = mean_ci(run.learning_days, seed=seed)
    # the median keeps the censoring (runs not learnt count as "later than the window"); inf,
    # written as null, when fewer than half the runs learnt
    median = [float(v) if np.isfinite(v) else None for v in median_days(run.learning_days, run.learned)]
    return ExperimentResult(
        tables={"per_seed": per_seed, "band": band, "representative": rep, "frequency_by_battery": freq},
        figures={figure: fig},
        summary={"representative_run": k, "learning_time_days": [lt.mean, lt.low, lt.high],
                 "learned_fraction": float(run.learned.mean()),
                 "median_learning_days": median,
                 "reached_critical_band_fraction": float(per_seed["reached_critical_band"].mean()),
                 "min_soc_mean": float(per_seed["min_soc"].mean()),
                 "optimal_fs_per_bin": node.fs(run.optimal_policy).round(4).tolist()},
    )


def _check_r6_r7(rewards) -> None:
    if rewards is not None and sorted(str(r).upper() for r in rewards) != ["R6", "R7"]:
        raise ConfigError("rewards", list(rewards), "[R6, R7]: the learning-time experiments compare the paper's two")


def _check_capacities(capacities_ah) -> None:
    if not isinstance(capacities_ah, (list, tuple)) or not capacities_ah:
        raise ConfigError("options.capacities_ah", capacities_ah, "a list of battery capacities in Ah, e.g. [5.2, 3.2]")


def summarise_learning(runs_by_cap: dict, seed: int, tolerance: float) -> pd.DataFrame:
    """Learning time of R6 and R7 per battery at one regret tolerance, with the reduction.

    A run that has not learnt by the end counts as the window's length (censored): the
    median and the learned fraction are given beside the mean for that reason.
    """
    import pandas as pd

    rows = []
    for cap, runs in runs_by_cap.items():
        days = {}
        for r in runs:
            steps, learned = learning_time_steps(r.regret, tolerance)
            days[r.arm.label] = steps * r.node.step_h / 24
            est = mean_ci(days[r.arm.label], seed=seed)
            rows.append({"tolerance": tolerance, "capacity_ah": cap, "reward": r.arm.label,
                         "learning_time_days": est.mean, "ci_low": est.low, "ci_high": est.high,
                         "median_days": float(np.median(days[r.arm.label])), "learned_fraction": float(learned.mean()),
                         "n_seeds": est.n, "paper_days": paper.LEARNING_DAYS[r.arm.label]})
        point, low, high = reduction_ci(days["R6"], days["R7"], seed)
        rows.append({"tolerance": tolerance, "capacity_ah": cap, "reward": "reduction R7 vs R6",
                     "learning_time_days": point, "ci_low": low, "ci_high": high, "median_days": np.nan,
                     "learned_fraction": np.nan, "n_seeds": len(days["R6"]), "paper_days": paper.REDUCTION})
    return pd.DataFrame(rows)


def learned_by_day_table(runs_by_cap: dict) -> pd.DataFrame:
    """Fraction of runs that have learnt by day d, per reward and battery, at every decision of
    the window, with its 95 % pointwise band (Kaplan-Meier, :func:`replicate.censored.learned_by_day`).

    Runs not learnt by the end are censored at the window's length: they lower the curve,
    never add a learning time.

    Args:
        runs_by_cap: capacity in Ah -> list of :class:`BuoyRun`.

    Returns:
        Columns reward, capacity_ah, day, fraction, low, high.
    """
    import pandas as pd

    frames = []
    for cap, runs in runs_by_cap.items():
        for r in runs:
            grid = np.arange(r.node.n_steps + 1) * r.node.step_h / 24
            frac, low, high = learned_by_day(r.learning_days, r.learned, grid)
            frames.append(pd.DataFrame({"reward": r.arm.label, "capacity_ah": cap, "day": grid, "fraction": frac,
                                        "low": low, "high": high}))
    return pd.concat(frames, ignore_index=True)


def learning_time_comparison(node: Buoy, agent: QLearning, seed: int, n_seeds: int, capacities_ah, reward_params,
                             fix_environment=False, tolerance=TOLERANCE) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Learning times of R6 and R7 per battery: the per-seed table, the summary table and the runs."""
    import pandas as pd

    _check_capacities(capacities_ah)
    runs_by_cap = {}
    for cap in capacities_ah:
        buoy = dataclasses.replace(node, capacity_ah=cap)
        runs_by_cap[cap] = run_buoy(buoy, agent, make_arms(["R6", "R7"], reward_params), seed, n_seeds,
                                    fix_environment, tolerance)
    per_seed = pd.concat([per_seed_table(r) for runs in runs_by_cap.values() for r in runs], ignore_index=True)
    return per_seed, summarise_learning(runs_by_cap, seed, tolerance), runs_by_cap


def run_learning_time(node: Buoy, agent: QLearning, rewards, reward_params: dict, seed: int, n_seeds: int,
                      fix_environment: bool = False, capacities_ah=paper.CAPACITIES_AH, tolerance: float = TOLERANCE,
                      tolerance_sweep=(0.05, 0.1, 0.2, 0.3)) -> ExperimentResult:
    """R6 vs R7 learning time on both batteries, beside the paper's 81 % reduction, at the
    chosen regret tolerance and, in ``tolerance_sweep.csv``, at others."""
    import matplotlib.pyplot as plt
    import pandas as pd

    from replicate.experiments.learning_readings import definition_tables
    from replicate.plots import plot_learned_by_day, plot_learning_times

    _check_r6_r7(rewards)
    if not isinstance(tolerance_sweep, (list, tuple)):
        raise ConfigError("options.tolerance_sweep", tolerance_sweep, "a list of tolerances in [0, 1]")
    for tol in tolerance_sweep:
        check_in_range("options.tolerance_sweep", tol, 0.0, 1.0)
    per_seed, summary, runs = learning_time_comparison(node, agent, seed, n_seeds, capacities_ah, reward_params,
                                                       fix_environment, tolerance)
    sweep = pd.concat([summarise_learning(runs, seed, tol) for tol in tolerance_sweep], ignore_index=True)
    definitions_per_seed, definitions, reductions = definition_tables(runs, seed, tolerance)
    curves = learned_by_day_table(runs)
    _, (left, right) = plt.subplots(1, 2, figsize=(14, 4.2), constrained_layout=True)
    fig = plot_learning_times(per_seed, summary, tolerance, ax=left).figure
    plot_learned_by_day(curves, window_days=float(node.days), ax=right)
    red = summary[summary["reward"] == "reduction R7 vs R6"]
    return ExperimentResult(
        tables={"per_seed": per_seed, "summary": summary, "tolerance_sweep": sweep, "learned_by_day": curves,
                "definitions_per_seed": definitions_per_seed, "definitions": definitions,
                "definition_reductions": reductions},
        figures={"learning_time": fig},
        summary={"reduction": {str(r.capacity_ah): [r.learning_time_days, r.ci_low, r.ci_high] for r in red.itertuples()}},
    )


def run_sensitivity(node: Buoy, agent: QLearning, rewards, reward_params: dict, seed: int, n_seeds: int,
                    fix_environment: bool = False, start_dates=("2021-01-01", "2021-04-01", "2021-07-01", "2021-10-01"),
                    mountings=("horizontal", "tilted_south", "vertical_south", "vertical_opposed"),
                    capacities_ah=paper.CAPACITIES_AH, tolerance: float = TOLERANCE) -> ExperimentResult:
    """The learning-time claim across season, panel mounting and battery size."""
    import pandas as pd

    from replicate.plots import plot_sensitivity

    _check_r6_r7(rewards)

    rows = []
    scenarios = [(start, mounting) for start in start_dates for mounting in mountings]
    for start, mounting in progress.iterate(scenarios, desc="scenarios"):
        buoy = dataclasses.replace(node, start_date=start, mounting=mounting)
        per_seed, summary, runs = learning_time_comparison(buoy, agent, seed, n_seeds, capacities_ah, reward_params,
                                                           fix_environment, tolerance)
        sim = next(iter(runs.values()))[0].sim  # the weather is the same for every battery and reward
        harvest = sim.log["harvest_wh"][: sim.n_seeds]
        max_load = float(buoy.load_wh(buoy.n_actions - 1, sim.env.dark_fraction[: buoy.n_steps]).sum() / buoy.days)
        for r in summary.itertuples():
            g = per_seed[(per_seed["capacity_ah"] == r.capacity_ah) & (per_seed["reward"] == r.reward)]
            rows.append({"start_date": start, "mounting": mounting, "capacity_ah": r.capacity_ah,
                         "reward": r.reward, "value": r.learning_time_days, "ci_low": r.ci_low,
                         "ci_high": r.ci_high,
                         "min_soc_mean": g["min_soc"].mean() if len(g) else np.nan,
                         "mean_harvest_wh_per_day": harvest.sum(axis=1).mean() / buoy.days,
                         "max_load_wh_per_day": max_load})
    table = pd.DataFrame(rows)
    fig = plot_sensitivity(table).figure
    red = table[table["reward"] == "reduction R7 vs R6"]
    holds = red[red["ci_low"] > 0]
    return ExperimentResult(
        tables={"sensitivity": table}, figures={"learning_time_sensitivity": fig},
        summary={"scenarios": int(len(red)), "r7_faster_significantly": int(len(holds)),
                 "reduction_at_least_81_percent": int((red["value"] >= paper.REDUCTION).sum())},
    )
