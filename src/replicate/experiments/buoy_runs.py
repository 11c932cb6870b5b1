"""One reward's runs on a buoy, and the per-run tables every buoy experiment writes.

:func:`run_buoy` simulates the arms and measures each run's learning time against value
iteration on the estimated bin-level MDP (:mod:`replicate.planning`); the tables below
(per seed, per battery bin, per day, the representative run) are shared by Figures 4-8, the
learning-time experiments, ``buoy_rewards``, ``rho_sweep`` and the DQN baseline.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from replicate import paper
from replicate._lazy import pd
from replicate.analysis.buoy import band_table, fs_24h, representative_run
from replicate.censored import learned_by_day
from replicate.engine import Arm, Simulation, greedy_sets
from replicate.errors import ConfigError, check_in_range
from replicate.experiments.spec import RunSpec
from replicate.learning import greedy_fs, learning_time_steps, normalised_regret, occupancy, windowed_spearman
from replicate.models.buoy import Buoy
from replicate.planning import estimate_models, solve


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
    model: object  #: the :class:`replicate.planning.BinModel` the regret is measured against (same gamma)

    @property
    def sl(self):
        return self.sim.arm_slice(self.index)

    @property
    def soc(self) -> np.ndarray:
        return self.sim.charge[self.sl] / self.node.capacity_wh

    @property
    def fs(self) -> np.ndarray:
        return self.node.fs(self.sim.action[self.sl])


def run_buoy(spec: RunSpec, arms, tolerance: float, models=None) -> list[BuoyRun]:
    """Simulate every arm on the spec's buoy and measure learning times against value iteration
    (``tolerance``: the regret tolerance; ``models``: the arms' :class:`replicate.planning.BinModel`
    when already estimated for this node and seed, solved for the agent's gamma)."""
    check_in_range("options.tolerance", tolerance, 0.0, 1.0)
    node = spec.node
    sim = spec.simulate(arms, record_policy=True)
    out = []
    if models is None:  # one transition model for all rewards
        models = estimate_models(node, sim.arms, spec.seed, gamma=spec.agent.gamma)
    for i, (arm, model) in enumerate(zip(sim.arms, models)):
        sl = sim.arm_slice(i)
        regret = normalised_regret(sim.policy[sl], occupancy(sim.state[sl], node.n_states), model.q)
        steps, learned = learning_time_steps(regret, tolerance)
        out.append(BuoyRun(node, arm, sim, i, regret, steps * node.step_h / 24, learned, model))
    return out


def frequency_by_battery(run: BuoyRun) -> pd.DataFrame:
    """Executed and greedy frequency per battery bin, per seed (bins a seed visited); with the
    buoy's ``day_night_state`` one row per bin and sun up / down (column ``sun_down``)."""
    node = run.node
    states = run.sim.state[run.sl]
    fs = run.fs
    sets = greedy_sets(run.sim.policy[run.sl, -1], node.n_actions)  # (n, S, A)
    greedy = (sets * node.fs(np.arange(node.n_actions))).sum(axis=2) / sets.sum(axis=2)  # mean Fs over ties
    visits = np.stack([np.bincount(s, minlength=node.n_states) for s in states])
    i, s = np.nonzero(visits)  # the (run, state) pairs visited, run by run
    n_bins = node.n_battery_bins  # with day_night_state a state is a bin and whether the sun is down
    b = s % n_bins
    return pd.DataFrame(
        {"reward": run.arm.label, "run": i, "bin": b}
        | ({"sun_down": s >= n_bins} if node.day_night_state else {})
        | {"soc_low": b / n_bins, "soc_high": (b + 1) / n_bins, "visits": visits[i, s]}
        | {"executed_fs": [fs[k][states[k] == j].mean() for k, j in zip(i, s)], "final_greedy_fs": greedy[i, s]}
        | {"optimal_fs": node.fs(run.model.policy)[s]}
    )


def spearman_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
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
    the (bin, action) pairs the run visited, over the range of Q* (max - min), shape (n,)."""
    q, seen = run.sim.q[run.sl], run.sim.visits[run.sl] > 0
    q_star = np.asarray(run.model.q, dtype=float)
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
    soc = run.soc
    unmet = run.sim.log["unmet_wh"][run.sl].sum(axis=1)
    states = run.sim.state[run.sl]
    optimal_fs = run.node.fs(run.model.policy)[states]
    return pd.DataFrame(
        {"reward": run.arm.label, "capacity_ah": run.node.capacity_ah, "days": run.node.days}
        | {"run": np.arange(len(soc)), "learning_time_days": run.learning_days, "learned": run.learned}
        | {"final_regret": run.regret[:, -1]}
        | {"min_soc": soc.min(axis=1), "final_soc": soc[:, -1]}
        | {"fraction_below_25": (soc[:, 1:] < paper.CRITICAL_SOC).mean(axis=1)}
        | {"reached_critical_band": (soc < paper.CRITICAL_SOC).any(axis=1)}
        | {"mean_fs": run.fs.mean(axis=1), "fs_battery_spearman": spearman_rows(soc[:, :-1], run.fs)}
        | {"unmet_wh": unmet, "alive": unmet == 0}
        | {"mean_fs_below_50": mean_fs_where(run, high=0.5), "mean_fs_above_75": mean_fs_where(run, low=0.75)}
        | {"optimal_fs_battery_spearman": spearman_rows(soc[:, : optimal_fs.shape[1]], optimal_fs)}
        | {"q_error": q_error(run)}
    )


def daily_rho_table(run: BuoyRun) -> pd.DataFrame:
    """rho_d, the within-day Spearman correlation of B and the executed Fs, per run and day d
    (:func:`replicate.learning.windowed_spearman`; NaN on a day where B or Fs is constant).

    Columns: run, day, rho.
    """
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
    node = run.node
    steps_per_day = int(round(24 / node.step_h))
    policy = run.sim.policy[run.sl]  # (n, T, S)
    T = policy.shape[1]
    ends = np.arange(steps_per_day, T + 1, steps_per_day) - 1
    g = greedy_fs(policy[:, ends], node.fs(np.arange(node.n_actions)))  # (n, D, S)
    D, S = len(ends), node.n_states
    visited = run.sim.state[run.sl][:, :T, None] == np.arange(node.n_states)  # (n, T, S)
    seen = np.logical_or.accumulate(visited, axis=1)[:, ends]  # (n, D, S): in the bin by the day's end
    # over the runs that have been in the bin: elsewhere the greedy set is every action (untried)
    greedy = [[g[seen[:, j, k], j, k].mean() if seen[:, j, k].any() else np.nan for k in range(S)] for j in range(D)]
    day, s = np.repeat(np.arange(1, D + 1), S), np.tile(np.arange(S), D)
    return pd.DataFrame(
        {"day": day, "bin": s, "soc_low": s / S, "soc_high": (s + 1) / S, "greedy_fs": np.ravel(greedy)}
        | {"visited_fraction": seen.mean(axis=0).ravel()}
    )


def trajectory_tables(run: BuoyRun) -> tuple[pd.DataFrame, pd.DataFrame, int]:
    """Per-step bands over seeds and the representative seed's trajectory."""
    node = run.node
    soc, fs = run.soc, run.fs
    T = fs.shape[1]
    shown = representative_run(soc)
    rep = pd.DataFrame(
        {"day": np.arange(T) * node.step_h / 24, "run": shown, "soc": soc[shown, :T], "fs": fs[shown]}
        | {"fs_24h": fs_24h(node, fs)[shown], "harvest_w": run.sim.log["harvest_wh"][run.sl][shown] / node.step_h}
        | {"dark_fraction": run.sim.env.dark_fraction[:T], "regret": run.regret[shown]}
    )
    return band_table(node, soc, fs), rep, shown


def check_r6_r7(rewards) -> None:
    if rewards is not None and sorted(str(r).upper() for r in rewards) != ["R6", "R7"]:
        raise ConfigError("rewards", list(rewards), "[R6, R7]: the learning-time experiments compare the paper's two")


def check_batteries(capacities_ah) -> None:
    """What the schema lets through: no battery (a tolerance outside [0, 1] is :func:`run_buoy`'s)."""
    if not capacities_ah:
        raise ConfigError("options.capacities_ah", capacities_ah, "a list of battery capacities in Ah, e.g. [5.2, 3.2]")


def runs_by_capacity(spec: RunSpec, arms, capacities_ah, tolerance: float, known: dict | None = None) -> dict:
    """``{capacity: run_buoy(...)}``: the arms on the spec's buoy with each battery, on paired weathers.

    ``known``: node -> the arms' models already estimated on it (p and r do not depend on gamma:
    they are solved again for the spec's agent)."""
    check_batteries(capacities_ah)
    out = {}
    for cap in capacities_ah:
        node = dataclasses.replace(spec.node, capacity_ah=cap)
        models = [solve(m, spec.agent.gamma) for m in known[node]] if known and node in known else None
        out[cap] = run_buoy(spec.replace(node=node), arms, tolerance, models)
    return out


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
