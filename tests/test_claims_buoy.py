"""The paper's claims about the marine buoy (Figures 4-8, the learning time), over 100 seeds.

Each test is named after the claim it checks. Where our measurement differs from the paper,
the test pins what we measure and its docstring says why. The learning time is defined in
replicate.learning: the first time after which the greedy policy's regret, under the optimal
values of the bin-level MDP (value iteration on a model estimated from the simulator), stays
within 10 % of the worst policy's.
"""

import numpy as np
import pandas as pd
import pytest

from replicate.agent import QLearning
from replicate.experiments.buoy import run_buoy_figure, run_learning_time
from replicate.models.buoy import Buoy
from replicate.stats import mean_ci

SEEDS = 100
FIGURES = {"fig4": ("R6", 5.2, 21), "fig5": ("R6", 3.2, 21), "fig6": ("R7", 5.2, 21), "fig7": ("R7", 3.2, 21),
           "fig8": ("R7", 3.2, 24)}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("solar"))


@pytest.fixture(scope="module")
def figures(cache):
    return {name: run_buoy_figure(Buoy(capacity_ah=cap, days=days, cache_dir=cache), QLearning(), [reward],
                                  {"rho": [1.0, 0.6, 0.3, 0.0]}, seed=0, n_seeds=SEEDS, figure=name)
            for name, (reward, cap, days) in FIGURES.items()}


@pytest.fixture(scope="module")
def learning(cache):
    return run_learning_time(Buoy(cache_dir=cache), QLearning(), ["R6", "R7"], {"rho": [1.0, 0.6, 0.3, 0.0]},
                             seed=0, n_seeds=SEEDS)


def summary_row(learning, cap, reward):
    table = learning.tables["summary"]
    return table[(table["capacity_ah"] == cap) & (table["reward"] == reward)].iloc[0]


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_learned_frequency_rises_with_the_battery_level(figures, name):
    """Paper: the agent adapts the measurement frequency to the battery level (Figures 4-8).
    Replicated in behaviour: executed Fs and battery level correlate positively in every
    figure, and the final greedy Fs is higher in the top bin than below 50 %. For R7 this is
    not what its optimum prescribes (see test_optimal_policies_of_r6_and_r7): the advantage of
    measuring more, Fs * B, shrinks with B, so low bins are learnt least."""
    per_seed = figures[name].tables["per_seed"]
    assert mean_ci(per_seed["fs_battery_spearman"]).low > 0
    freq = figures[name].tables["frequency_by_battery"]
    by_bin = freq.groupby("bin")["final_greedy_fs"].mean()
    assert by_bin.loc[by_bin.index.max()] > by_bin.loc[by_bin.index < 4].mean()


def test_r6_with_the_5_2_ah_battery_rarely_reaches_the_critical_band(figures):
    """Paper: with 5.2 Ah "the agent never explores the environment when the battery level is
    critical" (below 25 %), hence the 3.2 Ah experiment. Replicated as "rarely": the battery
    spends under 5 % of the deployment below 25 % (about 1 %), less than with 3.2 Ah."""
    big, small = figures["fig4"].tables["per_seed"], figures["fig5"].tables["per_seed"]
    est = mean_ci(big["fraction_below_25"])
    assert est.high < 0.05, est
    assert big["fraction_below_25"].mean() < small["fraction_below_25"].mean()
    assert big["min_soc"].mean() > small["min_soc"].mean()


def test_optimal_policies_of_r6_and_r7(figures):
    """Value iteration on the bin-level MDP (gamma = 0.8): R6's optimum measures least below
    25 % and most above; R7's measures most in every bin, because the 30-min effect of Fs on B
    (under 1 % of charge) never outweighs Fs * B within the 2.5-h horizon of gamma = 0.8."""
    r6 = np.array(figures["fig4"].summary["optimal_fs_per_bin"])
    r7 = np.array(figures["fig6"].summary["optimal_fs_per_bin"])
    assert (r6[:2] < 0.1).all() and (r6[2:] == 1.0).all()
    assert (r7 == 1.0).all()


@pytest.mark.parametrize("cap", [5.2, 3.2])
def test_r7_learning_time_is_not_81_percent_shorter_than_r6s(learning, cap):
    """Paper: R7 adapts in under three days where R6 needs over two weeks: -81 %. Not
    replicated: both optima are "measure the most" above 25 % (test_optimal_policies_of_r6_and_r7),
    so both rewards learn the same thing in the states the battery visits; learning time is
    set by when the battery first reaches new bins. We measure a reduction near 0 (between
    -20 % and +10 %), its 95 % CI far below 81 %; R7 takes about 10-14 days, R6 about as long."""
    red = summary_row(learning, cap, "reduction R7 vs R6")
    assert red.ci_high < 0.81
    assert -0.3 < red.learning_time_days < 0.15
    assert summary_row(learning, cap, "R7").ci_low > 3.0


def test_a_24_day_run_still_learns(figures):
    """Paper: the 24-day run (Figure 8) "confirms the convergence" with R7 and 3.2 Ah.
    Partly replicated: most runs have learnt by the end (regret within tolerance), but three
    more days do not make more runs learn than in Figure 7, because the battery keeps reaching
    lower bins."""
    learned_24 = figures["fig8"].summary["learned_fraction"]
    assert learned_24 > 0.5
    assert pd.isna(figures["fig8"].tables["per_seed"]["final_regret"]).sum() == 0
