"""Learning time: when the greedy policy has become, and stays, near-optimal.

Definition (written in the report). For run k let pi_t be the greedy policy after decision t
(where several actions tie for the largest Q-value, as in a state not yet visited, pi_t picks
among them uniformly, as the agent does),
Q*, V* the optimal values of the bin-level MDP (:mod:`replicate.planning`) and w_s the
fraction of the run's decisions spent in state s. The policy's *normalised regret* is

    d_t = sum_s w_s (V*(s) - Q*(s, pi_t(s))) / sum_s w_s (V*(s) - min_a Q*(s, a))

(0 for an optimal policy, 1 for the worst one, on the states the run actually visits; a
near-tie between actions costs almost nothing). The learning time is the first time after
which d stays at or below ``tolerance`` until the end of the deployment; a run whose final
d exceeds the tolerance has not learned within the window (its time is censored at the
window's length).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


def _mean_over_sets(values) -> np.ndarray:
    """Mean of ``values`` (..., A) over every set of actions, indexed by its bit set: (..., 2^A).

    The agent picks uniformly among tied greedy actions, so a greedy set is worth the mean over
    it; a table over all 2^A sets keeps memory at the size of the history. NaN for the empty set.
    """
    A = values.shape[-1]
    sets = (np.arange(2**A, dtype=np.uint32)[:, None] >> np.arange(A, dtype=np.uint32)) & 1  # (2^A, A)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (sets * values[..., None, :]).sum(axis=-1) / sets.sum(axis=1)


def normalised_regret(policy_bits, occupancy, q_star) -> np.ndarray:
    """d_t for every run and decision.

    Args:
        policy_bits: greedy action sets per state after each decision, shape (B, T, S), as
            recorded by :func:`replicate.engine.simulate` with ``record_policy``.
        occupancy: w_s per run, shape (B, S), rows summing to 1.
        q_star: optimal action values, shape (S, A).

    Returns:
        Regret in [0, 1], shape (B, T).
    """
    if q_star.shape[1] > 12:
        raise ValueError("normalised_regret tabulates every set of greedy actions: at most 12 actions")
    v = q_star.max(axis=1)
    worst = (occupancy * (v - q_star.min(axis=1))).sum(axis=1)  # (B,)
    table = _mean_over_sets(v[:, None] - q_star)  # expected loss of each greedy set, (S, 2^A)
    loss = table[np.arange(q_star.shape[0])[None, None, :], policy_bits]  # (B, T, S)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = (loss * occupancy[:, None, :]).sum(axis=2) / worst[:, None]
    return np.where(worst[:, None] > 0, d, 0.0)


def learning_time_steps(regret, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """First step after which regret stays <= tolerance, per run.

    Args:
        regret: shape (B, T).
        tolerance: in [0, 1].

    Returns:
        (steps, learned): steps in [1, T] (the number of decisions until it holds; T when it
        never holds, censored), and whether it holds at the end, shapes (B,).
    """
    index, learned = first_time_holding(~(regret > tolerance))
    return np.where(learned, index + 1, regret.shape[1]), learned


def occupancy(states, n_states: int) -> np.ndarray:
    """Fraction of each run's decisions spent in each state, shape (B, S)."""
    counts = np.stack([np.bincount(row, minlength=n_states) for row in states])
    return counts / counts.sum(axis=1, keepdims=True)


# Other fair readings of "the agent has learnt": the paper judged learning from its figures,
# when the executed measurement frequency starts to follow the battery's daily swings. Each
# gives (time, learned) per run; a run that never meets it is censored at the window's length.


def _first_true(ok) -> tuple[np.ndarray, np.ndarray]:
    """First index where ``ok`` (B, N) holds, N where it never does; and whether it does."""
    learned = ok.any(axis=1)
    first = np.argmax(ok, axis=1) if ok.shape[1] else np.zeros(len(ok), dtype=np.int64)
    return np.where(learned, first, ok.shape[1]), learned


def first_time_holding(ok) -> tuple[np.ndarray, np.ndarray]:
    """First index from which ``ok`` holds at every later index, per row.

    Args:
        ok: bool array (B, N).

    Returns:
        (index, learned): index in [0, N - 1] of the first element of the final run of True,
        or N where the last element is False (censored); learned = ok[:, -1].
    """
    ok = np.asarray(ok, dtype=bool)
    trailing, _ = _first_true(~ok[:, ::-1])  # the length of the final run of True
    return ok.shape[1] - trailing, trailing > 0


def windowed_spearman(soc, fs, steps_per_day: int, window_days: int = 1) -> np.ndarray:
    """rho_d: Spearman correlation between the battery level and the executed Fs within each
    window of ``window_days`` days starting at day d (d = 0, 1, ..., sliding by one day).

    Ranks are those of :func:`scipy.stats.rankdata` (ties averaged); a window in which the
    battery level or Fs is constant has no correlation and gets NaN (it shows no tracking).

    Args:
        soc: state of charge before each decision, shape (B, T); T a whole number of days.
        fs: executed normalised frequency Fs, shape (B, T).
        steps_per_day: decisions per day (48 for 30-min decisions).
        window_days: window length in days (1 or 2 in the report).

    Returns:
        rho, shape (B, D - window_days + 1) with D = T / steps_per_day.
    """
    from scipy import stats

    soc, fs = np.asarray(soc, dtype=float), np.asarray(fs, dtype=float)
    days = fs.shape[1] // steps_per_day
    if days * steps_per_day != fs.shape[1] or soc.shape != fs.shape:
        raise ValueError(
            f"soc and fs must have the same shape (B, days * {steps_per_day}), got {soc.shape}, {fs.shape}"
        )
    starts = np.arange(days - window_days + 1) * steps_per_day
    index = starts[:, None] + np.arange(window_days * steps_per_day)[None, :]  # (windows, width)
    x = stats.rankdata(soc[:, index], axis=-1)
    y = stats.rankdata(fs[:, index], axis=-1)
    constant = (np.ptp(x, axis=-1) == 0) | (np.ptp(y, axis=-1) == 0)
    x, y = x - x.mean(axis=-1, keepdims=True), y - y.mean(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        # Pearson's r of the ranks is Spearman's rho
        rho = (x * y).sum(axis=-1) / np.sqrt((x * x).sum(axis=-1) * (y * y).sum(axis=-1))
    return np.where(constant, np.nan, rho)


def tracking_from(rho, threshold: float = 0.0, share: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """First day d from which rho > ``threshold`` on at least ``share`` of the days d, d+1, ...

    ``share = 1`` is "on every later day" (definitions a, b, c); ``share = 0.8`` is
    definition e. NaN counts as not above the threshold.

    Args:
        rho: per-window correlations, shape (B, N), from :func:`windowed_spearman`.

    Returns:
        (day index in [0, N - 1], or N when censored; learned), shapes (B,).
    """
    above = np.asarray(rho, dtype=float) > threshold
    N = above.shape[1]
    later = np.cumsum(above[:, ::-1], axis=1)[:, ::-1]  # days above from d to the end
    return _first_true(later / (N - np.arange(N))[None, :] >= min(share, 1.0))


def tracking_onset(rho, threshold: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """First day with rho > ``threshold`` (definition d: an onset, it need not last).

    Returns:
        (day index, or N when it never happens; learned), shapes (B,).
    """
    return _first_true(np.asarray(rho, dtype=float) > threshold)


def greedy_fs(policy_bits, fs_of_action) -> np.ndarray:
    """Mean Fs over each state's greedy set (the agent picks uniformly among ties).

    Args:
        policy_bits: greedy sets, shape (B, T, S) (see :func:`replicate.engine.greedy_sets`).
        fs_of_action: Fs of each action, shape (A,).

    Returns:
        Greedy Fs per state after each decision, shape (B, T, S).
    """
    return _mean_over_sets(np.asarray(fs_of_action, dtype=float))[np.asarray(policy_bits)]


def monotone_policy(policy_bits, states, fs_of_action, state_groups: int = 1) -> np.ndarray:
    """Whether the greedy Fs never decreases with the battery bin over the bins visited so far.

    Args:
        policy_bits: greedy sets after each decision, shape (B, T, S).
        states: the state of each decision, shape (B, T) (bins are ordered by charge).
        fs_of_action: Fs of each action, shape (A,).
        state_groups: the states are this many consecutive blocks of S / state_groups bins,
            each ordered by charge (2 for the buoy's day/night state: sun up, sun down); the
            order is checked within each block, never across.

    Returns:
        bool, shape (B, T): at decision t, over the bins visited at or before t, greedy Fs
        is non-decreasing in the bin.
    """
    states = np.asarray(states)
    B, T = states.shape
    S = np.asarray(policy_bits).shape[2]
    if S % state_groups:
        raise ValueError(f"{S} states do not split into {state_groups} blocks of bins")
    visited = np.zeros((B, T, S), dtype=bool)
    visited[np.arange(B)[:, None], np.arange(T)[None, :], states] = True
    visited = np.logical_or.accumulate(visited, axis=1)
    g = np.where(visited, greedy_fs(policy_bits, fs_of_action), -np.inf)
    g = g.reshape(B, T, state_groups, S // state_groups)
    visited = visited.reshape(g.shape)
    prev_max = np.concatenate(
        [np.full((B, T, state_groups, 1), -np.inf), np.maximum.accumulate(g, axis=3)[..., :-1]], axis=3
    )
    return ~(visited & (g < prev_max - 1e-12)).any(axis=(2, 3))


def last_policy_change(policy_bits, stable_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Decisions until the greedy policy's last change in any state (definition g).

    A state's greedy set changes only when it is visited (its Q-values move), so this is the
    last change in a visited bin. The first decision always changes it (from "all actions
    tie"). The run counts as learnt if the policy then stays unchanged for at least
    ``stable_steps`` decisions before the end (e.g. one day); otherwise it is censored.

    Args:
        policy_bits: greedy sets after each decision, shape (B, T, S).
        stable_steps: decisions without a change required at the end.

    Returns:
        (steps in [1, T] until the last change, or T when censored; learned), shapes (B,).
    """
    bits = np.asarray(policy_bits)
    changed = np.ones(bits.shape[:2], dtype=bool)
    changed[:, 1:] = (bits[:, 1:] != bits[:, :-1]).any(axis=2)
    since = np.argmax(changed[:, ::-1], axis=1)  # decisions after the last change
    learned = since >= stable_steps
    return np.where(learned, bits.shape[1] - since, bits.shape[1]), learned


@dataclass(frozen=True)
class History:
    """What the learning-time definitions read from a batch of runs of one reward.

    Attributes:
        soc: state of charge before each decision, shape (B, T).
        fs: executed normalised frequency Fs of each decision, shape (B, T).
        states: the state (battery bin) of each decision, shape (B, T).
        policy_bits: greedy sets after each decision, shape (B, T, S).
        regret: normalised regret after each decision (:func:`normalised_regret`), (B, T).
        steps_per_day: decisions per day.
        fs_of_action: Fs of each action, shape (A,).
        state_groups: blocks of consecutive states, each ordered by bin (2 for the buoy's
            day/night state; see :func:`monotone_policy`).
    """

    soc: np.ndarray
    fs: np.ndarray
    states: np.ndarray
    policy_bits: np.ndarray
    regret: np.ndarray
    steps_per_day: int
    fs_of_action: np.ndarray
    state_groups: int = 1
    _rho: dict = field(default_factory=dict, repr=False, compare=False)  # window_days -> rho_d

    @property
    def days(self) -> int:
        return self.fs.shape[1] // self.steps_per_day

    def rho(self, window_days: int) -> np.ndarray:
        """:func:`windowed_spearman` of these runs, computed once per window length."""
        if window_days not in self._rho:
            self._rho[window_days] = windowed_spearman(self.soc, self.fs, self.steps_per_day, window_days)
        return self._rho[window_days]


@dataclass(frozen=True)
class Definition:
    """One operational definition of the learning time.

    Attributes:
        name: short key (``regret``, ``a_daily_rho_pos`` ...), used in tables.
        kind: ``policy value``, ``behaviour`` (read from what a figure shows) or ``policy``.
        text: the definition in one sentence, for the report.
        index: function of (History, tolerance) returning (time, learned), shapes (B,): the
            time in decisions if ``in_decisions``, else in days.
    """

    name: str
    kind: str
    text: str
    index: Callable
    in_decisions: bool = False

    def measure(self, h: History, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
        """(days, learned), shapes (B,); censored runs get the window's length."""
        index, learned = self.index(h, tolerance)
        unit = h.steps_per_day if self.in_decisions else 1.0
        return np.where(learned, np.asarray(index) / unit, float(h.days)), learned


def _monotone_steps(h: History, tolerance: float):
    index, learned = first_time_holding(monotone_policy(h.policy_bits, h.states, h.fs_of_action, h.state_groups))
    return index + 1, learned  # holds after decision index t: t + 1 decisions


#: Every definition the learning-time experiment reports, in the report's order.
DEFINITIONS: tuple[Definition, ...] = (
    Definition(
        "regret",
        "policy value",
        "the greedy policy's normalised regret against value iteration stays at or below the tolerance",
        lambda h, tolerance: learning_time_steps(h.regret, tolerance),
        in_decisions=True,
    ),
    Definition(
        "a_daily_rho_pos",
        "behaviour",
        "the first day from which the within-day Spearman rho(B, Fs) > 0 on every later day",
        lambda h, _: tracking_from(h.rho(1), 0.0),
    ),
    Definition("b_2day_rho_pos", "behaviour", "as (a), on sliding 2-day windows", lambda h, _: tracking_from(h.rho(2))),
    Definition("c_daily_rho_0.2", "behaviour", "as (a), with rho > 0.2", lambda h, _: tracking_from(h.rho(1), 0.2)),
    Definition(
        "d_onset_rho_0.2",
        "behaviour",
        "the first day with rho > 0.2 (an onset; it need not last)",
        lambda h, _: tracking_onset(h.rho(1), 0.2),
    ),
    Definition(
        "e_daily_rho_pos_80",
        "behaviour",
        "the first day from which rho > 0 on at least 80 % of the later days",
        lambda h, _: tracking_from(h.rho(1), 0.0, 0.8),
    ),
    Definition(
        "f_monotone_policy",
        "policy",
        "from when the greedy Fs never decreases with the battery bin over the bins visited so far",
        _monotone_steps,
        in_decisions=True,
    ),
    Definition(
        "g_last_policy_change",
        "policy",
        "the greedy policy's last change in any visited bin (learnt if it then holds for a day)",
        lambda h, _: last_policy_change(h.policy_bits, h.steps_per_day),
        in_decisions=True,
    ),
)


def learning_times(history: History, tolerance: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every definition of :data:`DEFINITIONS` on one reward's runs: name -> (days, learned)."""
    return {d.name: d.measure(history, tolerance) for d in DEFINITIONS}
