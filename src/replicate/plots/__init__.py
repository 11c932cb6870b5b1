"""Figures. Each function takes ``ax=None`` (or ``axes=None``), draws, and returns the Axes; none
saves. By concern: :mod:`~replicate.plots.body` (the body node), :mod:`~replicate.plots.buoy`
(the buoy), :mod:`~replicate.plots.comparison` (rewards compared) and what they share,
:mod:`~replicate.plots.common`; every figure is importable from here."""

# ruff: noqa: F401 (the figures, re-exported)
from replicate.plots.body import plot_claim_statuses, plot_consumption_by_activity
from replicate.plots.buoy import (
    plot_buoy_trajectory,
    plot_dqn_comparison,
    plot_fidelity,
    plot_greedy_by_day,
    plot_learning_times,
    plot_sensitivity,
)
from replicate.plots.comparison import plot_diagnosis, plot_learned_by_day, plot_reward_comparison, plot_rho_sweep
from replicate.plots.leaderboard import plot_leaderboard
