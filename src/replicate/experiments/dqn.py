"""A deep Q-learning baseline on the buoy: stable-baselines3 DQN beside tabular Q-learning.

The paper's conclusion names deep Q-learning as future work. This experiment trains the DQN of
:mod:`replicate.dqn_agent` online for one deployment per run, and tabular Q-learning on the same
runs: run ``i`` of both methods sees the same weather, so the two are compared on paired runs.

Both learning times follow one definition (:mod:`replicate.learning`): each method's greedy
policy after every decision is scored against value iteration on the estimated bin-level MDP
(:func:`replicate.planning.estimate_model`). The figure is
:func:`replicate.plots.plot_dqn_comparison`.

Needs the optional extra ``rl`` (``torch`` and ``stable-baselines3``; install ``torch==2.13.0`` first).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from replicate._lazy import pd
from replicate.analysis.buoy import band_table
from replicate.dqn_agent import dqn_settings, require_sb3, train_dqn
from replicate.errors import ConfigError, check_int
from replicate.experiments import ExperimentResult, shared
from replicate.experiments.buoy_runs import run_buoy
from replicate.experiments.spec import DQNOptions, RunSpec
from replicate.learning import learning_time_steps, normalised_regret, occupancy
from replicate.models.buoy import Buoy
from replicate.stats import mean_ci

METHODS = ("dqn", "tabular")


def method_band(node: Buoy, method: str, soc: np.ndarray, fs: np.ndarray) -> pd.DataFrame:
    """:func:`replicate.analysis.buoy.band_table`, labelled with the method and the step."""
    band = band_table(node, soc, fs)
    band.insert(0, "method", method)
    band.insert(1, "step", np.arange(len(band)))
    return band


def per_seed_rows(method: str, soc, fs, learning_days, learned, regret) -> pd.DataFrame:
    """One row per run of one method; ``soc`` (n, T + 1), ``fs`` and ``regret`` (n, T)."""
    return pd.DataFrame(
        {"method": method, "run": np.arange(len(soc)), "learning_time_days": learning_days, "learned": learned}
        | {"min_soc": soc.min(axis=1), "final_soc": soc[:, -1], "mean_fs": fs.mean(axis=1)}
        | {"final_regret": regret[:, -1]}
    )


def summarise(per_seed: pd.DataFrame, seed: int) -> pd.DataFrame:
    """Learning time (mean, 95 % CI, median), learned fraction, min SoC and mean Fs per method,
    and the paired difference dqn - tabular of the learning time."""
    rows = []
    days = {}
    for method in METHODS:
        g = per_seed[per_seed["method"] == method]
        days[method] = d = g["learning_time_days"]
        est = mean_ci(d, seed=seed)
        means = [float(g[c].mean()) for c in ("learned", "min_soc", "mean_fs")]
        rows.append((method, *est[:3], float(d.median()), *means, est.n))
    diff = days["dqn"].to_numpy() - days["tabular"].to_numpy()
    est = mean_ci(diff, seed=seed)
    rows.append(("dqn - tabular", *est[:3], float(np.median(diff)), np.nan, np.nan, np.nan, est.n))
    columns = ["method", "learning_time_days", "ci_low", "ci_high", "median_days", "learned_fraction"]
    return pd.DataFrame(rows, columns=columns + ["min_soc_mean", "mean_fs", "n_seeds"])


def run_dqn(
    spec: RunSpec,
    options: DQNOptions | None = None,
    part: tuple[int, int] | None = None,
    parts: list | None = None,
):
    """DQN (stable-baselines3) vs tabular Q-learning on the buoy, one deployment each, paired runs.

    ``spec.rewards`` is exactly one buoy reward (conf: [R7]); the agent's gamma is the DQN's
    too. ``options.dqn`` overrides :data:`replicate.dqn_agent.DQN_DEFAULTS`; ``options.total_days`` (None:
    ``node.days``) is the deployment's length.

    Args:
        part: ``(index, count)``: train only the DQNs of runs index, index + count, index +
            2 count ... and return them with their run indices (the main job's workers share
            the runs this way); each run is seeded on its own (:func:`replicate.dqn_agent.dqn_seed`).
        parts: the count parts' returns: the result made from their DQNs, trained elsewhere.
    """
    from replicate.plots import plot_dqn_comparison

    options = options or DQNOptions()
    if spec.node.name != "buoy":
        raise ConfigError("node", spec.node.name, "buoy (the DQN baseline runs on the buoy)")
    arms = spec.arms()
    if len(arms) != 1:
        raise ConfigError("rewards", list(spec.rewards), "exactly one buoy reward for the DQN baseline")
    if options.total_days is not None:
        days = check_int("options.total_days", options.total_days, minimum=1)
        spec = spec.replace(node=dataclasses.replace(spec.node, days=days))
    node, arm, seed, n_seeds, tolerance = spec.node, arms[0], spec.seed, spec.n_seeds, options.tolerance
    dqn = options.dqn  # DQNSettings from a config, or a dict of overrides from Python
    settings = dqn_settings(vars(dqn) if dataclasses.is_dataclass(dqn) else dqn, node.n_steps)

    def train(some_runs):  # here: every run, or those of this part
        require_sb3()
        return [train_dqn(node, arm, seed, run, spec.agent.gamma, settings, spec.fix_environment) for run in some_runs]

    runs = shared(range(n_seeds), train, part, parts)
    if part is not None:
        return runs
    tab = run_buoy(spec, [arm], tolerance)[0]
    model = tab.model  # value iteration on the estimated MDP, the DQN's reference as the tabular agent's
    states = np.stack([r.state for r in runs])
    regret = normalised_regret(np.stack([r.policy for r in runs]), occupancy(states, node.n_states), model.q)
    steps, learned = learning_time_steps(regret, tolerance)
    soc, fs = np.stack([r.soc for r in runs]), node.fs(np.stack([r.action for r in runs]))
    measured = {  # method -> soc, fs, learning days, learned, regret
        "dqn": (soc, fs, steps * node.step_h / 24, learned, regret),
        "tabular": (tab.soc, tab.fs, tab.learning_days, tab.learned, tab.regret),
    }
    per_seed = pd.concat([per_seed_rows(m, *v) for m, v in measured.items()], ignore_index=True)
    summary = summarise(per_seed, seed)
    band = pd.concat([method_band(node, m, v[0], v[1]) for m, v in measured.items()], ignore_index=True)
    # The tabular runs are the buoy figure's own first n_seeds runs (same seeds, same numbers):
    # its bands look unlike Figure 7's only because they are quantiles over fewer runs.
    fig = plot_dqn_comparison(
        band,
        summary,
        title=f"DQN vs tabular Q-learning, {arm.label}, {node.capacity_ah:g} Ah, "
        f"{node.days} days from {node.start_date} ({n_seeds} seeds)\ntabular: the same runs as "
        f"the buoy figure's seeds 0-{n_seeds - 1};\nbands over {n_seeds} runs, not the figure's "
        "100, hence their different look",
    ).figure
    by = summary.set_index("method")
    return ExperimentResult(
        tables={"per_seed": per_seed, "summary": summary, "band": band},
        figures={"dqn": fig},
        summary={
            **{
                f"{m}_learning_time_days": [by.loc[m, "learning_time_days"], by.loc[m, "ci_low"], by.loc[m, "ci_high"]]
                for m in (*METHODS, "dqn - tabular")
            },
            **{f"{m}_learned_fraction": by.loc[m, "learned_fraction"] for m in METHODS},
            **{f"{m}_min_soc_mean": by.loc[m, "min_soc_mean"] for m in METHODS},
            "dqn_settings": dict(settings),
            "optimal_fs_per_bin": node.fs(model.policy).round(4).tolist(),
        },
    )
