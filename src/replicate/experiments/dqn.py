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
from typing import TYPE_CHECKING

import numpy as np

from replicate.analysis.buoy import band_table
from replicate.dqn_agent import DQN_DEFAULTS, dqn_settings, require_sb3, train_dqn
from replicate.errors import ConfigError, check_int
from replicate.experiments import ExperimentResult, joined, part_of
from replicate.experiments.buoy_runs import run_buoy
from replicate.experiments.spec import DQNOptions, RunSpec
from replicate.learning import learning_time_steps, normalised_regret, occupancy
from replicate.models.buoy import Buoy
from replicate.planning import estimate_model
from replicate.stats import mean_ci

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd

# DQN_DEFAULTS (the keys and defaults of ``options.dqn``) is re-exported from replicate.dqn_agent.
__all__ = ["DQN_DEFAULTS", "METHODS", "run_dqn"]

METHODS = ("dqn", "tabular")


def method_band(node: Buoy, method: str, soc: np.ndarray, fs: np.ndarray) -> pd.DataFrame:
    """:func:`replicate.analysis.buoy.band_table`, labelled with the method and the step."""
    band = band_table(node, soc, fs)
    band.insert(0, "method", method)
    band.insert(1, "step", np.arange(len(band)))
    return band


def per_seed_rows(node: Buoy, method: str, soc, fs, learning_days, learned, regret) -> pd.DataFrame:
    import pandas as pd

    return pd.DataFrame(
        {
            "method": method,
            "run": np.arange(len(soc)),
            "learning_time_days": learning_days,
            "learned": learned,
            "min_soc": soc.min(axis=1),
            "final_soc": soc[:, -1],
            "mean_fs": fs.mean(axis=1),
            "final_regret": regret[:, -1],
        }
    )


def summarise(per_seed: pd.DataFrame, seed: int) -> pd.DataFrame:
    import pandas as pd

    rows = []
    for method in METHODS:
        g = per_seed[per_seed["method"] == method]
        est = mean_ci(g["learning_time_days"], seed=seed)
        rows.append(
            {
                "method": method,
                "learning_time_days": est.mean,
                "ci_low": est.low,
                "ci_high": est.high,
                "median_days": float(g["learning_time_days"].median()),
                "learned_fraction": float(g["learned"].mean()),
                "min_soc_mean": float(g["min_soc"].mean()),
                "mean_fs": float(g["mean_fs"].mean()),
                "n_seeds": est.n,
            }
        )
    d = (
        per_seed[per_seed["method"] == "dqn"]["learning_time_days"].to_numpy()
        - per_seed[per_seed["method"] == "tabular"]["learning_time_days"].to_numpy()
    )
    est = mean_ci(d, seed=seed)
    rows.append(
        {
            "method": "dqn - tabular",
            "learning_time_days": est.mean,
            "ci_low": est.low,
            "ci_high": est.high,
            "median_days": float(np.median(d)),
            "learned_fraction": np.nan,
            "min_soc_mean": np.nan,
            "mean_fs": np.nan,
            "n_seeds": est.n,
        }
    )
    return pd.DataFrame(rows)


def run_dqn(
    spec: RunSpec,
    options: DQNOptions | None = None,
    part: tuple[int, int] | None = None,
    parts: list | None = None,
):
    """DQN (stable-baselines3) vs tabular Q-learning on the buoy, one deployment each, paired runs.

    ``spec.rewards`` is exactly one buoy reward (conf: [R7]); the agent's gamma is the DQN's
    too. ``options.dqn`` overrides :data:`DQN_DEFAULTS`; ``options.total_days`` (None:
    ``node.days``) is the deployment's length.

    Args:
        part: ``(index, count)``: train only the DQNs of runs index, index + count, index +
            2 count ... and return them with their run indices (the main job's workers share
            the runs this way); each run is seeded on its own (:func:`replicate.dqn_agent.dqn_seed`).
        parts: the count parts' returns: the result made from their DQNs, trained elsewhere.
    """
    import pandas as pd

    from replicate.plots import plot_dqn_comparison

    options = options or DQNOptions()
    node, agent, tolerance = spec.node, spec.agent, options.tolerance
    if not isinstance(node, Buoy):
        raise ConfigError("node.kind", type(node).__name__, "buoy (the DQN baseline runs on the buoy)")
    arms = spec.arms()
    if len(arms) != 1:
        raise ConfigError("rewards", list(spec.rewards), "exactly one buoy reward for the DQN baseline")
    if options.total_days is not None:
        node = dataclasses.replace(node, days=check_int("options.total_days", options.total_days, minimum=1))
    seed = check_int("seed", spec.seed, minimum=0)
    n_seeds = check_int("n_seeds", spec.n_seeds, minimum=1)
    spec = spec.replace(node=node, seed=seed, n_seeds=n_seeds)
    arm = arms[0]
    dqn = options.dqn  # DQNSettings from a config, or a dict of overrides from Python
    settings = dqn_settings(vars(dqn) if dataclasses.is_dataclass(dqn) else dqn, node.n_steps)
    if parts is None:  # train here: every run, or those of this part
        require_sb3()
        mine = [
            (run, train_dqn(node, arm, seed, run, agent.gamma, settings, spec.fix_environment))
            for run, _ in part_of(range(n_seeds), part)
        ]
        if part is not None:
            return mine
        parts = [mine]
    runs = joined(parts)
    tab = run_buoy(spec, [arm], tolerance)[0]
    model = estimate_model(node, arm, seed, gamma=agent.gamma)
    policy = np.stack([r.policy for r in runs])  # (B, T, S)
    states = np.stack([r.state for r in runs])
    regret = normalised_regret(policy, occupancy(states, node.n_states), model.q)
    steps, learned = learning_time_steps(regret, tolerance)
    soc_d = np.stack([r.soc for r in runs])
    fs_d = node.fs(np.stack([r.action for r in runs]))

    per_seed = pd.concat(
        [
            per_seed_rows(node, "dqn", soc_d, fs_d, steps * node.step_h / 24, learned, regret),
            per_seed_rows(node, "tabular", tab.soc, tab.fs, tab.learning_days, tab.learned, tab.regret),
        ],
        ignore_index=True,
    )
    summary = summarise(per_seed, seed)
    band = pd.concat(
        [method_band(node, "dqn", soc_d, fs_d), method_band(node, "tabular", tab.soc, tab.fs)], ignore_index=True
    )
    # The tabular runs are the buoy figure's own first n_seeds runs (same seeds, same numbers):
    # its bands look unlike Figure 7's only because they are quantiles over fewer runs.
    fig = plot_dqn_comparison(
        band,
        summary,
        title=f"DQN vs tabular Q-learning, {arm.label}, {node.capacity_ah:g} Ah, "
        f"{node.days} days from {node.start_date} ({n_seeds} seeds)\ntabular: the same runs as "
        f"the buoy figure's seeds 0-{n_seeds - 1}; bands over {n_seeds} runs, not the figure's "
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
