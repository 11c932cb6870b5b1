"""rho_sweep: R6's rho, and a constant balance (R2 on the buoy), against the paper's R6 and R7.

The paper chose rho = (1, 0.6, 0.3, 0) as "the best values" after "several experiments"
(Section 'Design of a piecewise reward function'), without naming a measure; its conclusion
says R6 and R7 do better than the body node's R1 and R2. This experiment runs, on both
batteries and paired weathers (run i has the same weather for every arm and battery):

* ``R6``: the paper's rho (``reward_params.rho``), the reference every other arm is paired with;
* ``R6 rho=...``: R6 with each rho of ``options.rhos`` (by default
  :data:`replicate.experiments.spec.RHOS`, chosen before any run, reasons there);
* ``R7``: rho replaced by B itself (the paper's continuous reward), a reference arm;
* ``R2 beta=...``: R2 = beta Fs + (1 - beta) B on the buoy, for each beta of ``options.betas``.
  R2's idea, one balance parameter between performance and battery, transfers to the buoy
  unchanged: its performance term is the buoy's Fs and its battery term B, so R2 is R6 with
  rho1 = rho2 = rho3 = rho4 = beta (a constant balance). It is run as R2 itself, so R6's own
  check of 1 >= rho1 > rho2 > rho3 > rho4 >= 0 stays as it is. R1 does not transfer: its
  B_r(t) - B_r(t-1) term needs a scale per decision (the body node's largest step drain)
  that the paper gives for the body node only.

The measures are ``buoy_rewards``' (:func:`replicate.experiments.coursework.compare_rewards`); the
trade-off the paper names, performance (mean Fs) against energy (time below 25 %), is judged by
:func:`replicate.analysis.trade_off.dominance`.
"""

from __future__ import annotations

import numpy as np

from replicate import paper
from replicate._lazy import pd
from replicate.analysis.trade_off import dominance
from replicate.engine import Arm
from replicate.errors import check_in_range
from replicate.experiments import ExperimentResult
from replicate.experiments.buoy_runs import check_r6_r7
from replicate.experiments.coursework import (
    METRICS,
    compare_arms_on_buoy,
    compare_rewards,
    comparison_markdown,
    markdown_table,
)
from replicate.experiments.spec import RHOS, RhoSweepOptions, RunSpec
from replicate.rewards import check_rho


def rho_label(rho) -> str:
    """``R6 rho=1/0.8/0.5/0.2``: an arm's label (no commas, so CSV cells need no quotes)."""
    return "R6 rho=" + "/".join(f"{r:g}" for r in rho)


def sweep_arms(reward_params: dict, options: RhoSweepOptions) -> tuple[list[Arm], pd.DataFrame]:
    """The arms of the sweep and a table describing them.

    Args:
        reward_params: the run's reward parameters; its ``rho`` (default the paper's) is R6's.
        options: ``rhos``, the other rho vectors (a rho equal to R6's own is skipped), and
            ``betas``, the balances of the constant-rho arms (R2 on the buoy).

    Returns:
        (arms, table with columns reward, family, rho1-rho4 (NaN for R7), why).
    """
    allowed = "a list of rho vectors, each 4 numbers with 1 >= rho1 > rho2 > rho3 > rho4 >= 0"
    rhos, betas = [check_rho("options.rhos", rho, allowed) for rho in options.rhos], options.betas
    for beta in betas:
        check_in_range("options.betas", beta, 0.0, 1.0)
    why = {tuple(r): w for r, w in RHOS}
    own = tuple(float(r) for r in reward_params.get("rho", paper.RHO))
    arms = [Arm.make("R6", reward_params)]
    rows = [("R6", "paper's rho", own, "the paper's choice")]
    for rho in dict.fromkeys(rhos):
        if rho != own:
            arms.append(Arm.make("R6", {**reward_params, "rho": list(rho)}, label=rho_label(rho)))
            rows.append((rho_label(rho), "other rho", rho, why.get(rho, "given in options.rhos")))
    arms.append(Arm.make("R7", reward_params))
    rows.append(("R7", "R7 (rho = B)", (np.nan,) * 4, "the paper's continuous reward: rho replaced by B"))
    for beta in dict.fromkeys(float(b) for b in betas):
        label = f"R2 beta={beta:g}"
        arms.append(Arm.make("R2", {"beta": beta}, label=label))
        rows.append((label, "constant rho (R2)", (beta,) * 4, "R2 on the buoy: R6 with every rho_i = beta"))
    table = pd.DataFrame(
        [{"reward": r, "family": f, **{f"rho{i + 1}": v for i, v in enumerate(rho)}, "why": w} for r, f, rho, w in rows]
    )
    return arms, table


def dominance_table(comparison: pd.DataFrame, arms: pd.DataFrame) -> pd.DataFrame:
    """Per battery, every arm against R6 and against R7 by :func:`dominance`."""
    rows = []
    for cap in comparison["capacity_ah"].unique():
        for arm, ref in ((arm, ref) for arm in arms["reward"] for ref in ("R6", "R7") if arm != ref):
            winner = {"a": arm, "b": ref}.get(dominance(comparison, cap, arm, ref), "neither")
            rows.append({"capacity_ah": cap, "reward": arm, "against": ref, "dominates": winner})
    return pd.DataFrame(rows)


def run_rho_sweep(spec: RunSpec, options: RhoSweepOptions | None = None) -> ExperimentResult:
    """R6 with other rho, R2 on the buoy (a constant rho) and R7, against the paper's R6, on
    each battery of ``options.capacities_ah``, on paired weathers.

    ``spec.rewards`` must be [R6, R7]: the sweep builds its arms from ``options.rhos`` and
    ``options.betas``. Writes the arms (``arms.csv``), the per-seed table, the comparison
    table (CSV and Markdown), who dominates whom on the trade-off (``dominance.csv``), the
    learned-by-day curves, each arm's diagnosis, and one figure: mean Fs against time below
    25 % per arm.
    """
    from replicate.plots import plot_rho_sweep

    options = options or RhoSweepOptions()
    check_r6_r7(spec.rewards)
    arms, arm_table = sweep_arms(spec.reward_params, options)
    tables = compare_arms_on_buoy(spec, arms, set(), options)
    table = tables["comparison"]
    dominated = dominance_table(table, arm_table)
    fig = plot_rho_sweep(table, arm_table).figure
    text = comparison_markdown(table, spec.n_seeds, options.tolerance) + "\n" + dominance_markdown(dominated)
    return ExperimentResult(
        tables={"arms": arm_table, **tables, "dominance": dominated},
        texts={"rho_sweep.md": text},
        figures={"rho_sweep": fig},
        summary={
            "dominates": {
                f"{r.reward} vs {r.against}/{r.capacity_ah:g} Ah": r.dominates for r in dominated.itertuples()
            }
        },
    )


def rho_sweep_from_runs(tables: dict) -> dict:
    """The comparison and dominance tables (and the arms) recomputed from ``per_seed``'s rows
    (:attr:`replicate.experiments.Experiment.from_runs`), on the trade-off's two measures (mean
    Fs, time below 25 %) and the median learning time; the bootstrap's seed is 0."""
    per_seed, arms = tables["per_seed"], tables["arms"]
    trade_off = [m for m in METRICS if m[0] in ("mean_fs", "fraction_below_25")]
    comparison = compare_rewards(per_seed, set(per_seed.loc[per_seed["reference"], "reward"]), 0, trade_off)
    return {"arms": arms, "comparison": comparison, "dominance": dominance_table(comparison, arms)}


def dominance_markdown(table: pd.DataFrame) -> str:
    """Who dominates whom on the trade-off (mean Fs, time below 25 %), per battery."""
    rows = []
    for (cap, reward), g in table.groupby(["capacity_ah", "reward"], sort=False):
        cells = {r.against: r.dominates for r in g.itertuples()}
        rows.append([f"{cap:g} Ah", reward, cells.get("R6", ""), cells.get("R7", "")])
    lines = [
        "Trade-off (mean Fs higher, time below 25 % lower): an arm dominates another when the paired 95 % CI "
        "shows it surely better on one measure and surely worse on neither.",
        "",
        *markdown_table(["battery", "arm", "against R6", "against R7"], rows),
    ]
    return "\n".join(lines) + "\n"


def _batch_arms(rewards, reward_params, options: RhoSweepOptions) -> int:
    """The arms :func:`run_rho_sweep` simulates in one batch (the preflight's memory estimate)."""
    return len(sweep_arms(reward_params, options)[0])


run_rho_sweep.batch_arms = _batch_arms
