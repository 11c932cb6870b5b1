"""Buoy experiments: the paper's Figures 4-8, the learning-time comparison and its sensitivity."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from replicate import paper, progress
from replicate.agent import QLearning
from replicate.analysis.arms import make_arms
from replicate.analysis.buoy import band_table, fs_24h, reduction_ci, representative_run
from replicate.censored import learned_by_day, median_days, median_reduction
from replicate.engine import Arm, Simulation, greedy_sets, simulate
from replicate.errors import ConfigError, check_in_range
from replicate.experiments import ExperimentResult
from replicate.learning import greedy_fs, learning_time_steps, normalised_regret, occupancy, windowed_spearman
from replicate.models.buoy import Buoy
from replicate.planning import estimate_models, solve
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
    q_star: np.ndarray | None = None  #: (S, A), value iteration's Q* for this reward (same gamma)
    model: object = None  #: the :class:`replicate.planning.BinModel` the regret is measured against

    @property
    def sl(self):
        return self.sim.arm_slice(self.index)

    @property
    def soc(self) -> np.ndarray:
        return self.sim.charge[self.sl] / self.node.capacity_wh

    @property
    def fs(self) -> np.ndarray:
        return self.node.fs(self.sim.action[self.sl])


def run_buoy(
    node: Buoy,
    agent: QLearning,
    arms,
    seed: int,
    n_seeds: int,
    fix_environment=False,
    tolerance: float = TOLERANCE,
    models=None,
) -> list[BuoyRun]:
    """Simulate every arm on the buoy and measure learning times against value iteration
    (``models``: the arms' :class:`replicate.planning.BinModel` when already estimated for this
    node and seed, solved for the agent's gamma)."""
    check_in_range("options.tolerance", tolerance, 0.0, 1.0)
    sim = simulate(node, arms, agent, seed, n_seeds, fix_environment=fix_environment, record_policy=True)
    out = []
    if models is None:
        models = estimate_models(node, sim.arms, seed, gamma=agent.gamma)  # one transition model for all rewards
    for i, (arm, model) in enumerate(zip(sim.arms, models)):
        sl = sim.arm_slice(i)
        regret = normalised_regret(sim.policy[sl], occupancy(sim.state[sl], node.n_states), model.q)
        steps, learned = learning_time_steps(regret, tolerance)
        out.append(BuoyRun(node, arm, sim, i, regret, steps * node.step_h / 24, learned, model.policy, model.q, model))
    return out


def frequency_by_battery(run: BuoyRun) -> pd.DataFrame:
    """Executed and greedy frequency per battery bin, per seed (bins a seed visited); with the
    buoy's ``day_night_state`` one row per bin and sun up / down (column ``sun_down``)."""
    import pandas as pd

    node = run.node
    states = run.sim.state[run.sl]
    fs = run.fs
    sets = greedy_sets(run.sim.policy[run.sl, -1], node.n_actions)  # (n, S, A)
    greedy = (sets * node.fs(np.arange(node.n_actions))).sum(axis=2) / sets.sum(axis=2)  # mean Fs over ties
    visits = np.stack([np.bincount(s, minlength=node.n_states) for s in states])
    rows = []
    n_bins = node.n_battery_bins  # with day_night_state a state is a bin and whether the sun is down
    for k in range(len(states)):
        for s in range(node.n_states):
            if visits[k, s]:
                b = s % n_bins
                rows.append(
                    {
                        "reward": run.arm.label,
                        "run": k,
                        "bin": b,
                        **({"sun_down": s >= n_bins} if node.day_night_state else {}),
                        "soc_low": b / n_bins,
                        "soc_high": (b + 1) / n_bins,
                        "visits": int(visits[k, s]),
                        "executed_fs": float(fs[k][states[k] == s].mean()),
                        "final_greedy_fs": float(greedy[k, s]),
                        "optimal_fs": float(node.fs(run.optimal_policy[s])),
                    }
                )
    return pd.DataFrame(rows)


def frequency_battery_correlation(run: BuoyRun) -> np.ndarray:
    """Spearman correlation, per seed, between the battery level and the executed Fs."""
    return _spearman_rows(run.soc[:, :-1], run.fs)


def _spearman_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Spearman correlation of each row pair; 0 where either row is constant (no association).

    The numbers of ``scipy.stats.spearmanr(x, y).statistic`` row by row, computed as it does
    (average ranks, then ``np.corrcoef`` of the ranks as the two columns of one array, in the
    same memory layout), with the ranks of all rows from one ``rankdata`` call.
    """
    from scipy import stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    out = np.zeros(a.shape[0])
    varies = (np.ptp(a, axis=1) > 0) & (np.ptp(b, axis=1) > 0)
    if varies.any():
        ranks_a, ranks_b = stats.rankdata(a[varies], axis=1), stats.rankdata(b[varies], axis=1)
        out[varies] = [np.corrcoef(np.stack([x, y]).T, rowvar=False)[1, 0] for x, y in zip(ranks_a, ranks_b)]
    return out


def mean_fs_where(run: BuoyRun, low: float = 0.0, high: float = np.inf) -> np.ndarray:
    """Mean executed Fs per run over the decisions taken with low <= B < high; NaN for a run
    that never had its battery there. Shape (n,)."""
    soc, fs = run.soc[:, : run.fs.shape[1]], run.fs
    inside = (soc >= low) & (soc < high)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(inside.any(axis=1), (fs * inside).sum(axis=1) / inside.sum(axis=1), np.nan)


def q_error(run: BuoyRun) -> np.ndarray:
    """Distance of each run's final Q-table from value iteration's Q*: the mean |Q_T - Q*| over
    the (bin, action) pairs the run visited, over the range of Q* (max - min), shape (n,).

    0 when the run's Q-values equal the optimal ones where it has any; NaN without Q*.
    """
    n = run.sim.n_seeds
    if run.q_star is None:
        return np.full(n, np.nan)
    q, visits = run.sim.q[run.sl], run.sim.visits[run.sl]
    q_star = np.asarray(run.q_star, dtype=float)
    seen = visits > 0
    span = float(np.ptp(q_star)) or 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        return (np.abs(q - q_star[None]) * seen).sum(axis=(1, 2)) / seen.sum(axis=(1, 2)) / span


def per_seed_table(run: BuoyRun) -> pd.DataFrame:
    """One row per run: learning time, battery, Fs and its association with the battery.

    Besides the learning time (days, censored where ``learned`` is False) and the battery's
    extremes: ``mean_fs_below_50`` and ``mean_fs_above_75`` (mean executed Fs while B < 50 % /
    B >= 75 %; NaN if never there), ``fs_battery_spearman`` (Spearman rho of B and the executed
    Fs over the deployment), ``optimal_fs_battery_spearman`` (the same for the Fs that value
    iteration's policy prescribes in the bins the run visited, its baseline: 0 where the optimum
    is one action in every bin) and ``q_error`` (:func:`q_error`).
    """
    import pandas as pd

    soc = run.soc
    unmet = run.sim.log["unmet_wh"][run.sl].sum(axis=1)
    states = run.sim.state[run.sl]
    optimal_fs = run.node.fs(run.optimal_policy)[states]
    return pd.DataFrame(
        {
            "reward": run.arm.label,
            "capacity_ah": run.node.capacity_ah,
            "days": run.node.days,
            "run": np.arange(len(soc)),
            "learning_time_days": run.learning_days,
            "learned": run.learned,
            "final_regret": run.regret[:, -1],
            "min_soc": soc.min(axis=1),
            "final_soc": soc[:, -1],
            "fraction_below_25": (soc[:, 1:] < paper.CRITICAL_SOC).mean(axis=1),
            "reached_critical_band": (soc < paper.CRITICAL_SOC).any(axis=1),
            "mean_fs": run.fs.mean(axis=1),
            "fs_battery_spearman": frequency_battery_correlation(run),
            "unmet_wh": unmet,
            "alive": unmet == 0,
            "mean_fs_below_50": mean_fs_where(run, high=0.5),
            "mean_fs_above_75": mean_fs_where(run, low=0.75),
            "optimal_fs_battery_spearman": _spearman_rows(soc[:, : optimal_fs.shape[1]], optimal_fs),
            "q_error": q_error(run),
        }
    )


def daily_rho_table(run: BuoyRun) -> pd.DataFrame:
    """rho_d, the within-day Spearman correlation of B and the executed Fs, per run and day d
    (:func:`replicate.learning.windowed_spearman`; NaN on a day where B or Fs is constant).

    Columns: run, day, rho.
    """
    import pandas as pd

    steps_per_day = int(round(24 / run.node.step_h))
    fs = run.fs
    T = fs.shape[1] // steps_per_day * steps_per_day
    rho = windowed_spearman(run.soc[:, :T], fs[:, :T], steps_per_day, 1)
    n, d = rho.shape
    return pd.DataFrame({"run": np.repeat(np.arange(n), d), "day": np.tile(np.arange(d), n), "rho": rho.ravel()})


def greedy_by_day_table(run: BuoyRun) -> pd.DataFrame:
    """The learnt greedy Fs per battery bin at the end of each day, mean over runs (each state's
    greedy set's mean Fs, :func:`replicate.learning.greedy_fs`): what the agent would do in each
    bin, day by day, the daily tracking that a 24-h mean of the executed Fs hides.

    Columns: day (1 = end of the first day), bin, soc_low, soc_high, greedy_fs (mean over
    the runs that had visited the bin by then; NaN if none had), visited_fraction (the share
    of runs that had).
    """
    import pandas as pd

    node = run.node
    steps_per_day = int(round(24 / node.step_h))
    policy = run.sim.policy[run.sl]  # (n, T, S)
    T = policy.shape[1]
    ends = np.arange(steps_per_day, T + 1, steps_per_day) - 1
    g = greedy_fs(policy[:, ends], node.fs(np.arange(node.n_actions)))  # (n, D, S)
    states = run.sim.state[run.sl][:, :T]
    rows = []
    for j, t in enumerate(ends):
        seen = np.stack([np.bincount(s[: t + 1], minlength=node.n_states) > 0 for s in states])  # (n, S)
        for s in range(node.n_states):
            # over the runs that have been in the bin: elsewhere the greedy set is every action (untried)
            fs_seen = g[seen[:, s], j, s]
            rows.append(
                {
                    "day": j + 1,
                    "bin": s,
                    "soc_low": s / node.n_states,
                    "soc_high": (s + 1) / node.n_states,
                    "greedy_fs": float(fs_seen.mean()) if fs_seen.size else np.nan,
                    "visited_fraction": float(seen[:, s].mean()),
                }
            )
    return pd.DataFrame(rows)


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
    rep = pd.DataFrame(
        {
            "day": days,
            "run": k,
            "soc": soc[k, :T],
            "fs": fs[k],
            "fs_24h": fs_daily[k],
            "harvest_w": run.sim.log["harvest_wh"][run.sl][k] / node.step_h,
            "dark_fraction": run.sim.env.dark_fraction[:T],
            "regret": run.regret[k],
        }
    )
    return band, rep, k


def run_buoy_figure(
    node: Buoy,
    agent: QLearning,
    rewards,
    reward_params: dict,
    seed: int,
    n_seeds: int,
    fix_environment: bool = False,
    figure: str = "fig",
    tolerance: float = TOLERANCE,
) -> ExperimentResult:
    """Figures 4-8: battery level and measurement frequency over the deployment, one reward."""
    from replicate.plots import plot_buoy_trajectory

    arms = make_arms(rewards, reward_params)
    if len(arms) != 1:
        raise ConfigError("rewards", list(rewards), "exactly one reward for a buoy trajectory figure")
    run = run_buoy(node, agent, arms, seed, n_seeds, fix_environment, tolerance)[0]
    band, rep, k = trajectory_tables(run)
    per_seed = per_seed_table(run)
    freq = frequency_by_battery(run)
    greedy_by_day = greedy_by_day_table(run)
    fig = plot_buoy_trajectory(
        band,
        rep,
        per_seed,
        greedy_by_day=greedy_by_day,
        title=f"{run.arm.label}, {node.capacity_ah:g} Ah, {node.days} days from {node.start_date} ({n_seeds} seeds)",
    ).figure
    lt = mean_ci(run.learning_days, seed=seed)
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
            "representative_run": k,
            "learning_time_days": [lt.mean, lt.low, lt.high],
            "learned_fraction": float(run.learned.mean()),
            "median_learning_days": median,
            "reached_critical_band_fraction": float(per_seed["reached_critical_band"].mean()),
            "min_soc_mean": float(per_seed["min_soc"].mean()),
            "optimal_fs_per_bin": node.fs(run.optimal_policy).round(4).tolist(),
        },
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
            rows.append(
                {
                    "tolerance": tolerance,
                    "capacity_ah": cap,
                    "reward": r.arm.label,
                    "learning_time_days": est.mean,
                    "ci_low": est.low,
                    "ci_high": est.high,
                    "median_days": float(np.median(days[r.arm.label])),
                    "learned_fraction": float(learned.mean()),
                    "n_seeds": est.n,
                    "paper_days": paper.LEARNING_DAYS[r.arm.label],
                }
            )
        point, low, high = reduction_ci(days["R6"], days["R7"], seed)
        rows.append(
            {
                "tolerance": tolerance,
                "capacity_ah": cap,
                "reward": "reduction R7 vs R6",
                "learning_time_days": point,
                "ci_low": low,
                "ci_high": high,
                "median_days": np.nan,
                "learned_fraction": np.nan,
                "n_seeds": len(days["R6"]),
                "paper_days": paper.REDUCTION,
            }
        )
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
            frames.append(
                pd.DataFrame(
                    {"reward": r.arm.label, "capacity_ah": cap, "day": grid, "fraction": frac, "low": low, "high": high}
                )
            )
    return pd.concat(frames, ignore_index=True)


def median_reduction_table(runs_by_cap: dict, seed: int, tolerance: float) -> pd.DataFrame:
    """The reduction of the median learning time, 1 - median(L7) / median(L6), per battery, with
    its bootstrap CI paired by seed (:func:`replicate.censored.median_reduction`): medians of
    Kaplan-Meier with the censoring kept, not means that count an unlearnt run as the window.

    Returns:
        Columns tolerance, capacity_ah, r6_median_days, r7_median_days (inf: not reached),
        reduction, ci_low, ci_high (NaN where a median is not reached in some resample),
        not_reached_fraction (of the resamples), n_seeds, paper_reduction, text.
    """
    import pandas as pd

    rows = []
    for cap, runs in runs_by_cap.items():
        by = {r.arm.label: r for r in runs}
        m = median_reduction(by["R6"].learning_days, by["R6"].learned, by["R7"].learning_days, by["R7"].learned, seed)
        if not np.isfinite(m.value):
            text = "no number: a median is not reached (fewer than half the runs learnt)"
        elif not np.isfinite(m.low):
            text = f"{m.value:+.0%}, no CI: a median is not reached in {m.not_reached_fraction:.1%} of the resamples"
        else:
            text = f"{m.value:+.0%} [{m.low:+.0%}, {m.high:+.0%}]"
        rows.append(
            {
                "tolerance": tolerance,
                "capacity_ah": cap,
                "r6_median_days": m.median_a,
                "r7_median_days": m.median_b,
                "reduction": m.value,
                "ci_low": m.low,
                "ci_high": m.high,
                "not_reached_fraction": m.not_reached_fraction,
                "n_seeds": len(by["R6"].learned),
                "paper_reduction": paper.REDUCTION,
                "text": text,
            }
        )
    return pd.DataFrame(rows)


def learning_time_comparison(
    node: Buoy,
    agent: QLearning,
    seed: int,
    n_seeds: int,
    capacities_ah,
    reward_params,
    fix_environment=False,
    tolerance=TOLERANCE,
) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Learning times of R6 and R7 per battery: the per-seed table, the summary table and the runs."""
    import pandas as pd

    _check_capacities(capacities_ah)
    runs_by_cap = {}
    for cap in capacities_ah:
        buoy = dataclasses.replace(node, capacity_ah=cap)
        runs_by_cap[cap] = run_buoy(
            buoy, agent, make_arms(["R6", "R7"], reward_params), seed, n_seeds, fix_environment, tolerance
        )
    per_seed = pd.concat([per_seed_table(r) for runs in runs_by_cap.values() for r in runs], ignore_index=True)
    return per_seed, summarise_learning(runs_by_cap, seed, tolerance), runs_by_cap


def run_learning_time(
    node: Buoy,
    agent: QLearning,
    rewards,
    reward_params: dict,
    seed: int,
    n_seeds: int,
    fix_environment: bool = False,
    capacities_ah=paper.CAPACITIES_AH,
    tolerance: float = TOLERANCE,
    tolerance_sweep=(0.05, 0.1, 0.2, 0.3),
) -> ExperimentResult:
    """R6 vs R7 learning time on both batteries, beside the paper's 81 % reduction, at the
    chosen regret tolerance and, in ``tolerance_sweep.csv``, at others; ``median_reduction.csv``
    gives the reduction of the censored (Kaplan-Meier) medians with its paired bootstrap CI."""
    import matplotlib.pyplot as plt
    import pandas as pd

    from replicate.experiments.learning_readings import definition_tables
    from replicate.plots import plot_learned_by_day, plot_learning_times

    _check_r6_r7(rewards)
    if not isinstance(tolerance_sweep, (list, tuple)):
        raise ConfigError("options.tolerance_sweep", tolerance_sweep, "a list of tolerances in [0, 1]")
    for tol in tolerance_sweep:
        check_in_range("options.tolerance_sweep", tol, 0.0, 1.0)
    per_seed, summary, runs = learning_time_comparison(
        node, agent, seed, n_seeds, capacities_ah, reward_params, fix_environment, tolerance
    )
    sweep = pd.concat([summarise_learning(runs, seed, tol) for tol in tolerance_sweep], ignore_index=True)
    definitions_per_seed, definitions, reductions = definition_tables(runs, seed, tolerance)
    curves = learned_by_day_table(runs)
    medians = median_reduction_table(runs, seed, tolerance)
    _, (left, right) = plt.subplots(1, 2, figsize=(14, 4.2), constrained_layout=True)
    fig = plot_learning_times(per_seed, summary, tolerance, ax=left, medians=medians).figure
    plot_learned_by_day(curves, window_days=float(node.days), ax=right)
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


#: The fidelity variations of the learning-time sensitivity (issues 10 and 13), at the node's own
#: season and mounting. The paper never defines the buoy's state: 4 bins put the edges on R6's
#: rho bands only (25 / 50 / 75 % need 4 equal bins), 8 bins with day/night let the agent see
#: the coming night, 16 bins resolve the 1 % moves of one decision better. Each is
#: [n_battery_bins, day_night_state].
STATE_SPACES = ((4, False), (8, True), (16, False))
#: The report explains R6 = R7 by gamma = 0.8's short horizon (about 5 decisions, while one
#: decision moves the battery by about 1 %): longer horizons test that explanation.
GAMMAS = (0.9, 0.95, 0.99)
#: Half of the paper's smaller battery: a decision then moves the charge twice as much, the
#: other half of the capacity-to-load ratio the explanation rests on.
SMALL_CAPACITIES_AH = (1.6,)


def _listed(value):
    return [_listed(v) for v in value] if isinstance(value, (list, tuple)) else value


def _fidelity_cases(node: Buoy, agent: QLearning, capacities_ah, state_spaces, gammas, small_capacities_ah) -> list:
    """(variation, node, agent, capacities) of every fidelity case, the default first."""
    if not isinstance(state_spaces, (list, tuple)) or any(
        not isinstance(v, (list, tuple)) or len(v) != 2 or not isinstance(v[1], bool) for v in state_spaces
    ):
        raise ConfigError(
            "options.state_spaces",
            _listed(state_spaces),
            "a list of [n_battery_bins, day_night_state] pairs, e.g. [[4, false], [8, true]]",
        )
    for key, values in (("options.gammas", gammas), ("options.small_capacities_ah", small_capacities_ah)):
        if not isinstance(values, (list, tuple)):
            raise ConfigError(key, values, "a list of numbers (empty: none)")
    for g in gammas:
        check_in_range("options.gammas", g, 0.0, 1.0)
    cases = [("default", node, agent, list(capacities_ah))]
    for bins, day_night in state_spaces:
        label = f"{bins} bins" + (" + day/night" if day_night else "")
        cases.append(
            (
                label,
                dataclasses.replace(node, n_battery_bins=bins, day_night_state=day_night),
                agent,
                list(capacities_ah),
            )
        )
    for g in gammas:  # the agent's gamma, and value iteration's with it (run_buoy)
        cases.append((f"gamma={g:g}", node, dataclasses.replace(agent, gamma=g), list(capacities_ah)))
    for cap in small_capacities_ah:
        cases.append((f"battery {cap:g} Ah", node, agent, [cap]))
    return cases


def fidelity_tables(
    cases,
    seed: int,
    n_seeds: int,
    reward_params,
    fix_environment: bool,
    tolerance: float,
    default_runs: dict | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The learning-time claim under every fidelity variation and every learning-time definition.

    Args:
        cases: from :func:`_fidelity_cases`.
        default_runs: the default case's runs when already simulated (``{capacity: runs}``).

    Returns:
        (fidelity, optimal_policies): per variation, battery and definition the restricted mean,
        median and learned fraction of R6 and R7, the paired reduction with its CI, and whether
        value iteration's optimal policies of R6 and R7 differ in any state; and those optimal
        policies, one row per variation, battery, reward and state.
    """
    import pandas as pd

    from replicate.experiments.learning_readings import definition_tables

    rows, policies = [], []
    estimated = {}  # (node, capacity) -> the R6 and R7 models (p, r) of the cases run so far
    for variation, buoy, agent, caps in progress.iterate(cases, desc="fidelity cases"):
        if variation == "default" and default_runs is not None and set(caps) <= set(default_runs):
            runs_by_cap = {cap: default_runs[cap] for cap in caps}
        else:
            runs_by_cap = {}
            for cap in caps:
                b = dataclasses.replace(buoy, capacity_ah=cap)
                arms = make_arms(["R6", "R7"], reward_params)
                # p and r do not depend on gamma: the default's model, solved again, when it is the same node
                known = estimated.get((b, cap))
                models = None if known is None else [solve(m, agent.gamma) for m in known]
                runs_by_cap[cap] = run_buoy(b, agent, arms, seed, n_seeds, fix_environment, tolerance, models)
        for cap, runs in runs_by_cap.items():
            estimated.setdefault((runs[0].node, cap), [r.model for r in runs])
        _, by_reward, reductions = definition_tables(runs_by_cap, seed, tolerance)
        for cap, runs in runs_by_cap.items():
            optimal = {r.arm.label: r.optimal_policy for r in runs}
            differ = [int(s) for s in np.flatnonzero(optimal["R6"] != optimal["R7"])]
            node = runs[0].node
            for r in runs:
                for s, a in enumerate(r.optimal_policy):
                    policies.append(
                        {
                            "variation": variation,
                            "capacity_ah": cap,
                            "reward": r.arm.label,
                            "gamma": agent.gamma,
                            "state": s,
                            "battery_bin": s % node.n_battery_bins,
                            "sun_down": bool(node.day_night_state and s >= node.n_battery_bins),
                            "optimal_action": int(a) + 1,
                            "optimal_fs": float(node.fs(a)),
                        }
                    )
            for red in reductions[reductions["capacity_ah"] == cap].itertuples():
                g = by_reward[(by_reward["capacity_ah"] == cap) & (by_reward["definition"] == red.definition)]
                per = {row.reward: row for row in g.itertuples()}
                rows.append(
                    {
                        "variation": variation,
                        "capacity_ah": cap,
                        "n_states": node.n_states,
                        "gamma": agent.gamma,
                        "definition": red.definition,
                        "kind": red.kind,
                        **{
                            f"{k}_{lab}": getattr(per[lab], col)
                            for lab in ("R6", "R7")
                            for k, col in (
                                ("restricted_mean_days", "restricted_mean_days"),
                                ("median_days", "median_days"),
                                ("learned_fraction", "learned_fraction"),
                            )
                        },
                        "reduction": red.reduction,
                        "ci_low": red.ci_low,
                        "ci_high": red.ci_high,
                        "optimal_policies_differ": bool(differ),
                        "states_differing": " ".join(map(str, differ)),
                        "n_seeds": red.n_seeds,
                        "window_days": red.window_days,
                    }
                )
    return pd.DataFrame(rows), pd.DataFrame(policies)


def run_sensitivity(
    node: Buoy,
    agent: QLearning,
    rewards,
    reward_params: dict,
    seed: int,
    n_seeds: int,
    fix_environment: bool = False,
    start_dates=("2021-01-01", "2021-04-01", "2021-07-01", "2021-10-01"),
    mountings=("horizontal", "tilted_south", "vertical_south", "vertical_opposed"),
    capacities_ah=paper.CAPACITIES_AH,
    tolerance: float = TOLERANCE,
    state_spaces=STATE_SPACES,
    gammas=GAMMAS,
    small_capacities_ah=SMALL_CAPACITIES_AH,
) -> ExperimentResult:
    """The learning-time claim across season, panel mounting and battery size
    (``sensitivity.csv``) and, at the node's own season and mounting, across the fidelity
    variations of the model: state spaces, gamma and a smaller battery, under every
    learning-time definition (``fidelity.csv``, ``optimal_policies.csv``)."""
    import pandas as pd

    from replicate.plots import plot_fidelity, plot_sensitivity

    _check_r6_r7(rewards)
    _check_capacities(capacities_ah)
    cases = _fidelity_cases(node, agent, capacities_ah, state_spaces, gammas, small_capacities_ah)

    rows = []
    default_runs = None
    scenarios = [(start, mounting) for start in start_dates for mounting in mountings]
    for start, mounting in progress.iterate(scenarios, desc="scenarios"):
        buoy = dataclasses.replace(node, start_date=start, mounting=mounting)
        per_seed, summary, runs = learning_time_comparison(
            buoy, agent, seed, n_seeds, capacities_ah, reward_params, fix_environment, tolerance
        )
        if buoy == node:  # the fidelity table's default case: the same runs
            default_runs = runs
        sim = next(iter(runs.values()))[0].sim  # the weather is the same for every battery and reward
        harvest = sim.log["harvest_wh"][: sim.n_seeds]
        max_load = float(buoy.load_wh(buoy.n_actions - 1, sim.env.dark_fraction[: buoy.n_steps]).sum() / buoy.days)
        for r in summary.itertuples():
            g = per_seed[(per_seed["capacity_ah"] == r.capacity_ah) & (per_seed["reward"] == r.reward)]
            rows.append(
                {
                    "start_date": start,
                    "mounting": mounting,
                    "capacity_ah": r.capacity_ah,
                    "reward": r.reward,
                    "value": r.learning_time_days,
                    "ci_low": r.ci_low,
                    "ci_high": r.ci_high,
                    "min_soc_mean": g["min_soc"].mean() if len(g) else np.nan,
                    "mean_harvest_wh_per_day": harvest.sum(axis=1).mean() / buoy.days,
                    "max_load_wh_per_day": max_load,
                    # appended last, so the columns before it stay as they were: the share of runs
                    # learnt within the window (the Kaplan-Meier fraction at its end; NaN on the
                    # reduction's row)
                    "learned_fraction": r.learned_fraction,
                }
            )
    table = pd.DataFrame(rows)
    fig = plot_sensitivity(table).figure
    red = table[table["reward"] == "reduction R7 vs R6"]
    holds = red[red["ci_low"] > 0]
    fidelity, policies = fidelity_tables(cases, seed, n_seeds, reward_params, fix_environment, tolerance, default_runs)
    regret = fidelity[fidelity["definition"] == "regret"]
    return ExperimentResult(
        tables={"sensitivity": table, "fidelity": fidelity, "optimal_policies": policies},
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
