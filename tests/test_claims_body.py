"""The paper's claims about the body sensor node (its Figure 3 and Table 5), over 1000 seeds.

Each test is named after the claim it checks. Where our measurement differs from the paper,
the test pins what we measure and its docstring says why. Differences are paired over runs
(every reward sees the same activities and exploration draws) with 95 % BCa bootstrap CIs.

"Flat" means every activity-to-activity difference of normalised consumption has its CI
inside +/- FLAT_MARGIN, the smallest change of behaviour the action set can express: the step
between the two least-consuming actions (0.2044 - 0.1926 = 0.0118 mA, 0.019 of action 1's
current). A rise counts as adaptation only if its CI lies above the margin.
"""

import numpy as np
import pytest

from replicate.experiments.body import flat_margin
from replicate.models.body_node import BodyNode
from replicate.stats import mean_ci

FLAT_MARGIN = flat_margin(BodyNode())


def by_activity(result, reward):
    table = result.tables["consumption"]
    return table[table["reward"] == reward].pivot(index="run", columns="activity", values="consumption_norm")


def diff_ci(result, reward, hi, lo):
    act = by_activity(result, reward)
    return mean_ci(act[hi] - act[lo])


def assert_flat(result, reward):
    for hi, lo in (("walk", "relax"), ("run", "walk"), ("run", "relax")):
        est = diff_ci(result, reward, hi, lo)
        assert -FLAT_MARGIN < est.low and est.high < FLAT_MARGIN, (reward, hi, lo, est)


def final_soc(result, reward):
    table = result.tables["consumption"]
    return table[(table["reward"] == reward) & (table["activity"] == "relax")]["final_soc"].to_numpy()


def test_r3_consumption_is_flat_across_activities(fig3):
    """Paper: R3 "does not make any difference between the activities". Replicated."""
    assert_flat(fig3, "R3")


def test_r3_battery_ends_above_75_percent(fig3):
    """Paper: with R3 "the battery charge is still above 75 %" after the week. Replicated for
    the mean over seeds (about 76 %); about one run in eight ends just below 75 %."""
    est = mean_ci(final_soc(fig3, "R3"))
    assert est.low > 0.75, est


def test_every_reward_keeps_the_node_alive_for_a_week(fig3):
    """Paper: surviving a week "is achieved for all the reward functions". Replicated: no run
    of any reward ever finds the battery empty."""
    assert fig3.tables["consumption"]["alive"].all()
    assert (fig3.tables["consumption"]["min_soc"] > 0).all()


def test_r3_has_the_lowest_consumption(table5):
    """Paper, Table 5: R3 is the only three-star reward for energy consumption. Replicated."""
    table = table5.tables["table5"].set_index("reward")
    assert table["weekly_consumption_norm"].idxmin() == "R3"
    assert table.loc["R3", "energy_consumption"] == "***"


def test_r4_has_the_highest_consumption(table5):
    """Paper, Table 5: R4 is the only one-star reward for energy consumption. Replicated."""
    table = table5.tables["table5"].set_index("reward")
    assert table["weekly_consumption_norm"].idxmax() == "R4"
    assert table.loc["R4", "energy_consumption"] == "*"


def test_r5_consumption_rises_with_harvested_energy(fig3):
    """Paper: R5 "fulfills the different objectives", consuming more when more is harvested.
    Replicated: consumption rises from relax to walk; walk and run are alike because N(Fm) of
    both lies nearest action 2's normalised consumption (see the oracle)."""
    assert diff_ci(fig3, "R5", "run", "relax").low > FLAT_MARGIN
    assert diff_ci(fig3, "R5", "walk", "relax").low > FLAT_MARGIN


def test_r1_consumption_does_not_adapt_to_activity(fig3):
    """Paper: R1 "successfully adapts the energy consumption according to the activity".
    Not replicated: R1 is flat. R1 = beta*perf(a) + (1-beta)*(h - c(a))*dt/scale is a sum of a
    term in the action and a term in the harvest, so the harvest cannot change which action
    is best; the oracle picks action 3 in every activity. Any linear scaling of
    B_r(t) - B_r(t-1) gives the same conclusion."""
    assert_flat(fig3, "R1")


def test_r2_consumption_does_not_rise_with_activity(fig3):
    """Paper: R2 adapts like R1. Not replicated: the same separability as R1 holds (the oracle
    picks action 2 in every activity: R2's level term B_r(t)/B_max moves by at most 0.2 % of
    capacity between actions, so perf = min(Ps)/Ps decides). The measured rise from relax to
    run is about 0.015, below the smallest behavioural step: a residue of learning dynamics
    (R2's runs split between actions 1-2 and 3 as the battery level drifts), not adaptation."""
    rise = diff_ci(fig3, "R2", "run", "relax")
    assert rise.low < FLAT_MARGIN, rise
    assert rise.high < 2 * FLAT_MARGIN, rise


def test_r2_consumes_more_than_r1_when_walking_and_running(fig3):
    """Paper: R2 achieves "lowest energy consumption than" R1 when walking and running.
    Not replicated, reversed: under the reading that makes beta balance commensurate terms,
    R1's energy term is of order 1 and pulls it to action 3, while R2's is nearly constant."""
    for activity in ("walk", "run"):
        r1, r2 = by_activity(fig3, "R1")[activity], by_activity(fig3, "R2")[activity]
        assert mean_ci(r2 - r1).low > 0


def test_r4_consumption_does_not_dip_while_walking(fig3):
    """Paper: R4 consumes more when relaxing, less when walking, more when running.
    Not replicated: no significant dip while walking. R4 = perf(a) * B_r(t) is dominated by
    perf, so actions 1 and 2 win in every activity."""
    dip = diff_ci(fig3, "R4", "walk", "relax")
    assert dip.low > -FLAT_MARGIN, dip


def test_oracle_policy_is_the_same_in_every_activity_for_r1_to_r4(fig3):
    """Why R1-R4 cannot adapt: the best policy of each (argmax of the expected reward) is one
    action for all three activities. R5's is not: action 5 relaxing, action 2 otherwise."""
    table = fig3.tables["consumption"]
    oracle = table.groupby(["reward", "activity"])["oracle_action"].first().unstack()
    for reward in ("R1", "R2", "R3", "R4"):
        assert oracle.loc[reward].nunique() == 1, oracle.loc[reward]
    assert oracle.loc["R5", "relax"] == 5 and oracle.loc["R5", "walk"] == 2 and oracle.loc["R5", "run"] == 2


@pytest.mark.parametrize("reward, paper, ours", [
    ("R1", ("***", "**", "***"), ("***", "**", "--")),
    ("R2", ("***", "**", "***"), ("***", "**", "--")),
    ("R3", ("--", "***", "--"), ("--", "***", "--")),
    ("R4", ("--", "*", "--"), ("--", "*", "--")),
    ("R5", ("--", "**", "***"), ("--", "**", "***")),
])
def test_table5_ratings(table5, reward, paper, ours):
    """Table 5 rated from measurements (rules in replicate.experiments.body.rate_rewards).
    Replicated except the compliance of R1 and R2 (see
    test_r1_consumption_does_not_adapt_to_activity): 13 of 15 ratings agree."""
    row = table5.tables["table5"].set_index("reward").loc[reward]
    assert (row.paper_configurable, row.paper_energy_consumption, row.paper_compliance) == paper
    assert (row.configurable, row.energy_consumption, row.compliance) == ours


def test_r1_and_r2_are_configurable_through_beta(table5):
    """Paper: beta regulates "the importance given to the energy consumption". Replicated: from
    beta = 0.1 to 0.9 the weekly consumption of both rises (R1 from action 5-like to action
    1-2-like behaviour)."""
    sweep = table5.tables["beta_sweep"]
    for reward in ("R1", "R2"):
        values = sweep[sweep["reward"] == reward].sort_values("beta")["weekly_consumption_norm"].to_numpy()
        assert values[-1] > values[0]
        assert np.all(np.diff(values) > -FLAT_MARGIN)
