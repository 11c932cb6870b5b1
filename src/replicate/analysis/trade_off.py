"""The paper's trade-off on the buoy, performance (mean Fs) against energy (time below 25 %):
which of two arms, paired by weather, is surely better. Shared by the rho sweep
(:mod:`replicate.experiments.rho_sweep`) and the claims judged on it (:mod:`replicate.claims`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for annotations only; imported where used, for a fast start-up
    import pandas as pd

#: The two measures of the paper's trade-off: (metric of the comparison table, sign of
#: "better": +1 where higher is better).
TRADE_OFF = (("mean_fs", +1), ("fraction_below_25", -1))


def dominance(comparison: pd.DataFrame, capacity_ah: float, a: str, b: str) -> str:
    """Whether arm ``a`` is surely better than arm ``b`` on the paper's trade-off, with ``b``
    R6 or R7 (the references the comparison table pairs every arm with).

    Rule: on each measure of :data:`TRADE_OFF` (mean Fs, higher is
    better; time below 25 %, lower is better) ``a`` is surely better when the 95 % CI of the
    paired difference a - b (same runs, same weathers) lies wholly on the better side of 0,
    surely worse when it lies wholly on the worse side. ``a`` dominates ``b`` when it is surely
    better on at least one measure and surely worse on none.

    Returns:
        ``"a"`` (a dominates b), ``"b"`` (b dominates a) or ``"neither"``.
    """
    rows = comparison[(comparison["capacity_ah"] == capacity_ah) & (comparison["reward"] == a)].set_index("metric")
    better = worse = 0
    for metric, sign in TRADE_OFF:
        low, high = rows.loc[metric, f"minus_{b}_ci_low"], rows.loc[metric, f"minus_{b}_ci_high"]
        low, high = (low, high) if sign > 0 else (-high, -low)
        better += low > 0
        worse += high < 0
    return "a" if better and not worse else ("b" if worse and not better else "neither")
