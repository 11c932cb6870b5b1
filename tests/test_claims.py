"""The paper's claims, each test named after one, judged by the claims registry
(replicate.claims) over the experiments' own seeds: 1000 for the body node, 100 for the buoy.

Every test asserts that the status we measure equals the one recorded in the registry, which
is what the report prints. Where that status is "not replicated" or "partly", the test pins the
outcome we measure, and the docstring says why. A model change that flips a claim fails here
until the registry and the report are updated with the explanation.
"""

import numpy as np
import pandas as pd

from replicate.claims import CLAIMS, evaluate

BY_ID = {c.id: c for c in CLAIMS}


def expect(results, claim_id):
    claim = BY_ID[claim_id]
    measured = claim.check(results)
    assert measured.status == claim.expected, f"{claim_id}: measured {measured.status}: {measured.evidence}"


def test_every_claim_is_checked(results):
    assert all(m is not None for _, m in evaluate(results))
    assert {f.__name__[len("test_"):] for f in TESTS} >= {c.id.split(".", 1)[1] for c in CLAIMS}


# --- body node: Figure 3 and Table 5 ---------------------------------------------------------------
def test_r3_flat(results):
    """Paper: R3 "does not make any difference between the activities". Replicated: every
    activity difference lies within the smallest behavioural step (0.019)."""
    expect(results, "fig3.r3_flat")


def test_r3_battery_above_75(results):
    """Paper: with R3 the battery is still above 75 % after the week. Replicated for the mean
    over 1000 runs (about 76 %); about one run in nine ends just below 75 %."""
    expect(results, "fig3.r3_battery_above_75")


def test_all_survive_a_week(results):
    """Paper: surviving the week "is achieved for all the reward functions". Replicated."""
    expect(results, "fig3.all_survive_a_week")


def test_r1_adapts(results):
    """Paper: R1 adapts consumption to the activity. Not replicated: R1 is flat. R1 =
    beta*perf(a) + (1-beta)*(h - c(a))*dt/scale separates into a term in the action and a term in
    the harvest, so the harvest cannot change which action is best (action 3 everywhere); this
    holds for any linear scaling of B_r(t) - B_r(t-1)."""
    expect(results, "fig3.r1_adapts")


def test_r2_adapts(results):
    """Paper: R2 adapts like R1. Not replicated: the same separability; the measured rise from
    relax to run (about 0.015) is below the smallest behavioural step, a residue of learning
    dynamics as the battery level drifts, not adaptation."""
    expect(results, "fig3.r2_adapts")


def test_r2_below_r1(results):
    """Paper: R2 consumes less than R1 when walking and running. Not replicated, reversed (R2
    about 0.33 above R1), because R1's energy term is of order 1 under our reading."""
    expect(results, "fig3.r2_below_r1")


def test_r4_high_low_high(results):
    """Paper: R4 consumes more relaxing, less walking, more running. Not replicated: perf
    dominates R4 = perf * B, actions 1-2 win everywhere; the walk dip is under the margin."""
    expect(results, "fig3.r4_high_low_high")


def test_r5_adapts(results):
    """Paper: R5 fulfils the objectives. Replicated: consumption rises from relax to walk and
    run by more than the margin; walk and run are alike, as N(Fm) of both lies nearest action 2."""
    expect(results, "fig3.r5_adapts")


def test_configurable(results):
    """Table 5, configurable column. Replicated."""
    expect(results, "table5.configurable")


def test_energy_consumption(results):
    """Table 5, energy consumption column (R3 least, R4 most). Replicated."""
    expect(results, "table5.energy_consumption")


def test_compliance(results):
    """Table 5, compliance column. Partly: R1 and R2 do not comply (see test_r1_adapts)."""
    expect(results, "table5.compliance")


def test_oracle_policy_is_the_same_in_every_activity_for_r1_to_r4(body):
    """Why R1-R4 cannot adapt: the best policy of each (argmax of the expected immediate reward)
    is one action in all three activities. R5's is not: action 5 relaxing, action 2 otherwise."""
    table = body["fig3"]["consumption"]
    oracle = table.groupby(["reward", "activity"])["oracle_action"].first().unstack()
    for reward in ("R1", "R2", "R3", "R4"):
        assert oracle.loc[reward].nunique() == 1, oracle.loc[reward]
    assert oracle.loc["R5", "relax"] == 5 and oracle.loc["R5", "walk"] == 2 and oracle.loc["R5", "run"] == 2


def test_r1_and_r2_consumption_rises_with_beta(body):
    """Paper: beta regulates the importance of energy. From beta = 0.1 to 0.9 both R1's and
    R2's weekly consumption rise."""
    sweep = body["table5"]["beta_sweep"]
    for reward in ("R1", "R2"):
        values = sweep[sweep["reward"] == reward].sort_values("beta")["weekly_consumption_norm"].to_numpy()
        assert values[-1] > values[0]


def test_figure_3_and_table_5_write_the_tables_the_claims_are_judged_on():
    """The claims' fixture simulates R1-R5 once for both (conftest ``body``): run_fig3 and
    run_table5 write exactly its tables, whatever arms share their batch (here on 20 seeds)."""
    from replicate import paper
    from replicate.agent import QLearning
    from replicate.experiments.body import body_results, run_fig3, run_table5
    from replicate.models.body_node import BodyNode

    args = (BodyNode(days=2), QLearning(), ["R1", "R2", "R3", "R4", "R5"], {"beta": paper.BETA})
    shared = body_results(*args, seed=0, n_seeds=20)
    pd.testing.assert_frame_equal(run_fig3(*args, seed=0, n_seeds=20).tables["consumption"], shared["fig3"]["consumption"])
    table5 = run_table5(*args, seed=0, n_seeds=20).tables
    assert set(table5) == set(shared["table5"])
    for name, table in table5.items():
        pd.testing.assert_frame_equal(table.reset_index(drop=True), shared["table5"][name].reset_index(drop=True))


# --- buoy: Figures 4-8 and the learning time --------------------------------------------------------
def test_frequency_follows_battery(results):
    """Paper: the agent adjusts the measurement frequency to the battery level. Replicated in
    behaviour (executed Fs and battery level correlate positively, and the learnt Fs is higher
    in the top bin than below 50 %), for R7 not because its optimum prescribes it (see
    test_optimal_policies_of_r6_and_r7): the advantage Fs * B shrinks with B, so low bins are
    learnt least."""
    expect(results, "buoy.frequency_follows_battery")


def test_r6_rarely_critical(results):
    """Paper: with 5.2 Ah the agent never explores the critical band. Replicated as "rarely":
    about 1 % of the deployment below 25 %, less than with 3.2 Ah."""
    expect(results, "fig4.r6_rarely_critical")


def test_r7_learns_in_three_days(results):
    """Paper: R7 adapts in under three days. Not replicated: about 11-13 days, because the
    battery keeps reaching bins the agent has not yet learnt as it drifts down."""
    expect(results, "fig6.r7_learns_in_three_days")


def test_r6_needs_two_weeks(results):
    """Paper: R6 needs more than two weeks. Not replicated: about 10-12 days, like R7."""
    expect(results, "fig4.r6_needs_two_weeks")


def test_reduction_81(results):
    """Paper: R7 reduces the learning time by 81 %. Not replicated: the reduction's 95 % CI is
    near 0 (R7 is slightly slower) on both batteries. R6's and R7's optima agree (measure the
    most) wherever the battery usually is, so both learn the same thing equally fast."""
    expect(results, "learning_time.reduction_81")


def test_suitable_for_both_batteries(results):
    """Paper: R6 and R7 are both suitable regardless of the battery capacity. Partly: with 3.2 Ah,
    R7 lets the battery run empty in some runs (about one in twelve over 21 days, one in five
    over 24), because its optimum never measures less; R6 protects the critical band."""
    expect(results, "buoy.suitable_for_both_batteries")


def test_converges_in_24_days(results):
    """Paper: 24 days confirm R7's convergence. Partly: about four runs in five have learnt by
    the end, no more than at 21 days."""
    expect(results, "fig8.converges_in_24_days")


def test_optimal_policies_of_r6_and_r7(buoy_figures):
    """Value iteration on the bin-level MDP (gamma = 0.8): R6's optimum measures least below
    25 % and most above; R7's measures most in every bin, because a step's effect on B (under
    1 % of charge) never outweighs Fs * B within the 2.5-h horizon of gamma = 0.8."""
    r6 = np.array(buoy_figures["fig4"].summary["optimal_fs_per_bin"])
    r7 = np.array(buoy_figures["fig6"].summary["optimal_fs_per_bin"])
    assert (r6[:2] < 0.1).all() and (r6[2:] == 1.0).all()
    assert (r7 == 1.0).all()


TESTS = [v for k, v in dict(globals()).items() if k.startswith("test_") and callable(v)]

