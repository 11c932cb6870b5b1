"""The buoy's tables over runs: quantile bands, the representative run, the learning-time reduction
and which learning-time definitions are uninformative.

Shared by the buoy figures (:mod:`replicate.experiments.buoy`), the DQN baseline
(:mod:`replicate.experiments.dqn`), their plots, the claims and the report.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from replicate.models.buoy import Buoy
from replicate.stats import N_RESAMPLES, bootstrap_rng

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd


def representative_run(soc: np.ndarray) -> int:
    """The run whose battery trajectory is closest (L2) to the pointwise median of all runs."""
    return int(np.argmin(((soc - np.median(soc, axis=0)) ** 2).sum(axis=1)))


#: Quantiles over runs drawn as bands in the buoy figures.
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def fs_24h(node: Buoy, fs: np.ndarray) -> np.ndarray:
    """Trailing 24-h mean of Fs per run, shape as ``fs`` (B, T)."""
    import pandas as pd

    daily = max(1, int(round(24 / node.step_h)))
    return pd.DataFrame(fs.T).rolling(daily, min_periods=1).mean().to_numpy().T


def band_table(node: Buoy, soc: np.ndarray, fs: np.ndarray) -> pd.DataFrame:
    """Quantiles over runs, per decision, of the battery level and the 24-h mean Fs."""
    import pandas as pd

    T = fs.shape[1]
    band = pd.DataFrame({"day": np.arange(T) * node.step_h / 24})
    for name, values in (("soc", soc[:, :T]), ("fs_24h", fs_24h(node, fs))):
        for p, row in zip(QUANTILES, np.quantile(values, QUANTILES, axis=0)):
            band[f"{name}_q{int(round(p * 100)):02d}"] = row
    return band


def reduction_ci(l6: np.ndarray, l7: np.ndarray, seed: int) -> tuple[float, float, float]:
    """1 - mean(L7) / mean(L6), paired over runs (shape (n,) each), with a BCa bootstrap CI
    seeded by ``seed`` (:func:`replicate.stats.bootstrap_rng`): (point, low, high). Where L7 is
    proportional to L6 (identical runs: R6 and R7 took the same actions) every resample gives the
    point, and so does the interval (BCa is undefined there)."""
    from scipy import stats

    def statistic(a, b, axis=-1):
        return 1 - b.mean(axis=axis) / a.mean(axis=axis)

    point = float(statistic(l6, l7))
    if np.allclose(l7 * l6.sum(), l6 * l7.sum(), rtol=1e-12, atol=0):
        return point, point, point
    res = stats.bootstrap(
        (l6, l7),
        statistic,
        paired=True,
        vectorized=True,
        n_resamples=N_RESAMPLES,
        method="BCa",
        rng=bootstrap_rng(seed),
    )
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def uninformative_definitions(table: pd.DataFrame) -> dict[str, str]:
    """Learning-time definitions whose criterion holds from the start in most runs, each with the
    reason: on some battery R6's or R7's median time is under one day (half the runs or more meet
    it on day 0, the first day of the daily definitions, or at the first decisions, for the
    policy's), so there is little learning to time and a reduction is a ratio of near-zero times.
    They are shown but left out of "under any of N definitions".

    Args:
        table: one row per definition, battery (``capacity_ah``) and reward with ``median_days``
            (``learning_time/definitions.csv``), or per definition and battery with
            ``median_days_R6`` and ``median_days_R7`` (``fidelity.csv`` of one variation).
    """
    early = table[(table.filter(like="median_days") < 1).any(axis=1)]
    return {
        name: f"uninformative: median under 1 day with {' and '.join(sorted({f'{c:g} Ah' for c in g['capacity_ah']}))}"
        ", the criterion holds from the start in most runs"
        for name, g in early.groupby("definition", sort=False)
    }
