"""The paper's claims, each test named after one, judged by the claims registry
(replicate.claims) over the experiments' own seeds (conf/exp/: 2000 for the body node, 200 for
the buoy), the pooled runs of their two seed blocks (replicate.claims.registry.seed_block).

Every test asserts that the status we measure on the pooled runs equals the one recorded in the
registry, which is what the report prints. Where that status is "not replicated" or "partly", the test pins the
outcome we measure, and the docstring says why. A model change that flips a claim fails here
until the registry and the report are updated with the explanation.
"""

import numpy as np
import pandas as pd
import pytest

from replicate.claims import CLAIMS, STATUSES, evaluate, registry
from replicate.claims.body import BODY_BASELINES, BODY_MARGIN, _adaptation_status
from replicate.claims.buoy import fig4_pattern, policy_agreement, top_bin_highest
from replicate.claims.registry import INCONCLUSIVE, NOT_REPLICATED, REPLICATED

BY_ID = {c.id: c for c in CLAIMS}
#: With ``pytest -n``, these tests share one worker, so the many-seed session fixtures run once.
pytestmark = pytest.mark.xdist_group("claims")


def expect(results, claim_id):
    """The committed verdict (``Claim.expected``) is the pooled runs' status."""
    claim = BY_ID[claim_id]
    measured = claim.check(results)
    assert measured.status == claim.expected, f"{claim_id}: measured {measured.status}: {measured.evidence}"


def test_every_claim_is_checked(results):
    assert [c.id for c, m in evaluate(results) if m is None] == []
    assert {f.__name__[len("test_") :] for f in TESTS} >= {c.id.split(".", 1)[1] for c in CLAIMS}


# --- body node: Figure 3 and Table 5 ---------------------------------------------------------------
def test_r3_flat(results):
    """Paper: R3 "does not make any difference between the activities". Replicated: every
    activity difference lies within the smallest behavioural step (0.019)."""
    expect(results, "fig3.r3_flat")


def test_r3_battery_above_75(results):
    """Paper: with R3 the battery is still above 75 % after the week. Replicated for the mean
    over the pooled runs (about 76 %); about one run in nine ends just below 75 %."""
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
    """Paper: R2 adapts like R1. Inconclusive on the data: the rise from relax to run (about
    0.011, CI 0.003-0.019 over the pooled runs) straddles the smallest behavioural step (0.019). The separability
    argument (recorded in the claim's why) carries the verdict: R2 cannot adapt."""
    expect(results, "fig3.r2_adapts")


def test_r2_below_r1(results):
    """Paper: R2 consumes less than R1 when walking and running. Not replicated, reversed (R2
    about 0.33 above R1), because R1's energy term is of order 1 under our reading; hardly a
    single run (under 0.5 %) shows the paper's ordering."""
    expect(results, "fig3.r2_below_r1")
    assert "single runs (0% [0%, 0%])" in BY_ID["fig3.r2_below_r1"].check(results).evidence


def test_r4_high_low_high(results):
    """Paper: R4 consumes more relaxing, less walking, more running. Not replicated: perf
    dominates R4 = perf * B, actions 1-2 win everywhere; the walk dip is under the margin. About
    a third of single runs show high-low-high by chance (no difference beyond the margin)."""
    expect(results, "fig3.r4_high_low_high")
    assert "single runs" in BY_ID["fig3.r4_high_low_high"].check(results).evidence


def test_r5_adapts(results):
    """Paper: R5 fulfils the objectives. Partly: consumption rises from relax to run by more
    than the margin (about 0.04), but walking and running the agent consumes what a uniformly
    random policy does (0.56 against 0.555), far from the oracle's 0.78: against the random
    policy and the oracle it has learnt the relax state only."""
    expect(results, "fig3.r5_adapts")


def test_configurable(results):
    """Table 5, configurable column. Replicated, and flagged definitional: R3-R5 have no beta."""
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
    from replicate.experiments.spec import RunSpec
    from replicate.models.body_node import BodyNode

    spec = RunSpec(BodyNode(days=2), QLearning(), ["R1", "R2", "R3", "R4", "R5"], {"beta": paper.BETA}, 0, 20)
    shared = body_results(spec)
    pd.testing.assert_frame_equal(run_fig3(spec).tables["consumption"], shared["fig3"]["consumption"])
    table5 = run_table5(spec).tables
    assert set(table5) == set(shared["table5"])
    for name, table in table5.items():
        pd.testing.assert_frame_equal(table.reset_index(drop=True), shared["table5"][name].reset_index(drop=True))


# --- buoy: Figures 4-8 and the learning time --------------------------------------------------------
def test_frequency_follows_battery(results):
    """Paper: the agent adjusts the measurement frequency to the battery level. Partly, each
    reward judged against its optimum: R6's executed Fs and battery level are associated beyond
    a random policy's rho of 0 but under 0.2; R7's optimum's own rho is 0 (one action in every
    bin, see test_optimal_policies_of_r6_and_r7), so its association is unlearnt low bins, not
    the reward's: R7 not replicated."""
    expect(results, "buoy.frequency_follows_battery")
    assert "per reward: R6 partly, R7 not replicated" in BY_ID["buoy.frequency_follows_battery"].check(results).evidence


def test_r6_rarely_critical(results):
    """Paper: with 5.2 Ah the agent never explores the critical band. Partly ("rarely", not
    "never"): about 1 % of the deployment below 25 %, less than with 3.2 Ah, but about one run
    in seven goes below 25 % at least once, beyond the 5 % of runs "never" allows."""
    expect(results, "fig4.r6_rarely_critical")


def test_r7_learns_in_three_days(results):
    """Paper: R7 adapts in under three days. Partly: some runs, surely more than none, have learnt
    by day 3, but few (about one in a hundred at 3.2 Ah), because the battery keeps reaching bins
    the agent has not yet learnt as it drifts down."""
    expect(results, "fig6.r7_learns_in_three_days")


def test_r6_needs_two_weeks(results):
    """Paper: R6 needs more than two weeks. Partly: a fifth to a third of the runs have not learnt by day 14."""
    expect(results, "fig4.r6_needs_two_weeks")


def test_reduction_81(results):
    """Paper: R7 reduces the learning time by 81 %. Partly: no informative definition comes near
    81 %; under the regret definition R7 is surely slower on both batteries, under the onset of
    tracking surely faster by about a tenth. R6's and R7's optima agree (measure the most)
    wherever the battery usually is, so both learn the same thing about as fast."""
    expect(results, "learning_time.reduction_81")


def test_reduction_81_leaves_out_a_definition_that_holds_from_the_start():
    """Issue 24, item 5: a definition met at the first decisions in most runs (median under a
    day) times no learning; its reduction, however large, is shown but not counted."""
    caps, rows, reductions = (5.2, 3.2), [], []
    for name, median, (low, high) in (("regret", 10.0, (-0.2, 0.0)), ("f_early", 0.02, (0.3, 0.9))):
        for cap in caps:
            rows += [{"capacity_ah": cap, "definition": name, "reward": r, "median_days": median} for r in ("R6", "R7")]
            reductions.append({"capacity_ah": cap, "definition": name, "reduction": (low + high) / 2})
            reductions[-1] |= {"ci_low": low, "ci_high": high, "window_days": 21}
    medians = pd.DataFrame({"capacity_ah": caps, "text": "+0%", "r6_median_days": 10.0, "r7_median_days": 10.0})
    tables = {"definitions": pd.DataFrame(rows), "definition_reductions": pd.DataFrame(reductions)}
    measured = BY_ID["learning_time.reduction_81"].check({"learning_time": tables | {"median_reduction": medians}})
    assert measured.status == NOT_REPLICATED  # replicated, were f_early counted
    assert "under 0 of 1 informative definitions" in measured.evidence
    assert "f_early left out (uninformative: median under 1 day with 3.2 Ah and 5.2 Ah" in measured.evidence


def test_suitable_for_both_batteries(results):
    """Paper: R6 and R7 are both suitable regardless of the battery capacity. Partly: with 3.2 Ah,
    R7 lets the battery run empty in some runs (about one in twelve over 21 days, one in five
    over 24), because its optimum never measures less; R6 protects the critical band."""
    expect(results, "buoy.suitable_for_both_batteries")


def test_learns_loses_relearns(results):
    """Paper, Figure 4: a tracking behaviour learnt by about day 6, lost, relearnt around day 16.
    Inconclusive: about a quarter of R6's runs show it on their daily rho_d, but R7's runs on
    the same weathers show it as often (paired difference's CI straddles 0): no trace of R6's
    learning history beyond what any reward's daily rho_d gives."""
    expect(results, "fig4.learns_loses_relearns")


def test_small_battery_lowers_fs(results):
    """Paper, Figure 5: with 3.2 Ah R6 lowers Fs below 50 % more than with 5.2 Ah. Inconclusive:
    the mean is lower, but the paired difference over the seeds below 50 % with both batteries
    has a CI that includes 0."""
    expect(results, "fig5.small_battery_lowers_fs")


def test_r7_better_when_high(results):
    """Paper: R7 improves performance when the battery is high. Not replicated: above 75 % R7
    measures slightly less than R6 (paired by seed), as both optima measure the most there."""
    expect(results, "fig6.r7_better_when_high")


def test_fs_highest_at_full(results):
    """Paper, Figure 6: Fs is maximum at full charge. Replicated: in (nearly) every run the learnt
    greedy Fs of the top bin is the highest of the bins it visited."""
    expect(results, "fig6.fs_highest_at_full")


def test_same_policy(results):
    """Paper, Figures 7 and 8: the policy converges to the same behaviour. Not replicated: the same
    seed's final greedy policies at 21 and 24 days agree on about three bins in four, under the
    nine in ten stated in advance."""
    expect(results, "fig8.same_policy")


def test_q_values_converge(results):
    """Paper, Figure 8 confirms that the Q-values converge. Partly: closer to value iteration's Q*
    after 24 days than after 21 (paired), but still about a third of Q*'s range away."""
    expect(results, "fig8.q_values_converge")


def test_rho_best(results):
    """Paper: rho = (1, 0.6, 0.3, 0) are the best values. Partly, on the frontier, not best: on
    the paper's trade-off (mean Fs against time below 25 %, paired by weather) no other rho of the
    sweep dominates it on either battery, but it dominates only one of the four (the evenly
    spaced); the others trade Fs against time below 25 % (flatter: more of both; steeper: less)."""
    expect(results, "fig4.rho_best")
    evidence = BY_ID["fig4.rho_best"].check(results).evidence
    assert evidence.count("dominated by no other rho") == 2
    assert "it dominates 1 of 4 (R6 rho=0.8/0.6/0.4/0.2)" in evidence


def test_r6_r7_better_than_r1_r2(results):
    """Paper's conclusion: R6 and R7 do better than R1 and R2. As stated, two case studies; read on
    the buoy, R2 is R6 with a constant rho = beta. Partly: R6 and R7 dominate the constant balance
    in half the comparisons and lose none; the others are trade-offs, each named in the evidence."""
    expect(results, "conclusion.r6_r7_better_than_r1_r2")
    evidence = BY_ID["conclusion.r6_r7_better_than_r1_r2"].check(results).evidence
    assert "6 of 12 comparisons won, 0 lost, 6 trade-offs" in evidence
    assert "5.2 Ah R6 vs beta=0.3: trade-off" in evidence


def test_dominance_needs_a_sure_gain_and_no_sure_loss():
    """The rule of the rho sweep on hand-made CIs: surely better on one measure (CI of the
    paired difference wholly on the better side of 0) and surely worse on neither."""
    from replicate.analysis.trade_off import dominance

    def table(fs, below):
        return pd.DataFrame(
            [
                {"capacity_ah": 5.2, "reward": "A", "metric": m, "minus_R6_ci_low": lo, "minus_R6_ci_high": hi}
                for m, (lo, hi) in (("mean_fs", fs), ("fraction_below_25", below))
            ]
        )

    assert dominance(table((0.01, 0.02), (0.0, 0.01)), 5.2, "A", "R6") == "a"  # more Fs, energy not surely worse
    assert dominance(table((0.01, 0.02), (0.001, 0.01)), 5.2, "A", "R6") == "neither"  # a trade-off
    assert dominance(table((-0.01, 0.02), (-0.02, -0.01)), 5.2, "A", "R6") == "a"  # less time below 25 %
    assert dominance(table((-0.02, -0.01), (-0.01, 0.01)), 5.2, "A", "R6") == "b"
    assert dominance(table((-0.01, 0.01), (-0.01, 0.01)), 5.2, "A", "R6") == "neither"


def test_a_lost_comparison_refutes_r6_r7_better_than_r1_r2():
    """The conclusion's rule on a hand-made sweep: beta = 0.5 measures surely more than R6 and R7
    for no sure loss on energy (it dominates them: a loss), beta = 0.3 surely less (a win); one
    loss makes the claim not replicated, whatever is won."""
    arms = pd.DataFrame({"reward": ["R2 beta=0.3", "R2 beta=0.5"], "family": "constant rho (R2)"})
    rows = [
        {"capacity_ah": 5.2, "reward": arm, "metric": m, "n_seeds": 10}
        | {f"minus_{p}_ci_{end}": v for p in ("R6", "R7") for end, v in zip(("low", "high"), ci)}
        for arm, fs in (("R2 beta=0.3", (-0.02, -0.01)), ("R2 beta=0.5", (0.01, 0.02)))
        for m, ci in (("mean_fs", fs), ("fraction_below_25", (-0.01, 0.01)))
    ]
    sweep = {"rho_sweep": {"arms": arms, "comparison": pd.DataFrame(rows)}}
    measured = BY_ID["conclusion.r6_r7_better_than_r1_r2"].check(sweep)
    assert measured.status == NOT_REPLICATED
    assert "2 of 4 comparisons won, 2 lost" in measured.evidence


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


# --- the rules themselves, on hand-made tables ------------------------------------------------------
def test_every_recorded_status_and_robustness_is_one_of_the_defined():
    for claim in CLAIMS:
        assert claim.expected in STATUSES, claim.id
        assert claim.robustness.split(":")[0] in ("robust", "fragile", "definitional", "not assessed"), claim.id
        assert claim.check.__doc__, f"{claim.id}: the rule must be stated in the check's docstring"


def test_a_claim_id_is_registered_once():
    with pytest.raises(ValueError, match="registered twice"):
        registry.claim(CLAIMS[0].id, statement="", expected=REPLICATED, why="")(lambda results: None)
    assert len({c.id for c in CLAIMS}) == len(CLAIMS)


def test_a_ci_straddling_the_margin_is_inconclusive_not_refuted():
    from replicate.stats import Estimate

    m = BODY_MARGIN
    flat = Estimate(0.0, -0.001, 0.001, 10)
    rise = {"walk-relax": flat, "run-walk": flat}
    assert _adaptation_status({**rise, "run-relax": Estimate(m, m / 2, 2 * m, 10)}) == INCONCLUSIVE
    assert _adaptation_status({**rise, "run-relax": Estimate(2 * m, 1.5 * m, 3 * m, 10)}) == REPLICATED
    assert _adaptation_status({**rise, "run-relax": Estimate(0.0, -m / 2, m / 2, 10)}) == NOT_REPLICATED


def test_a_claim_on_several_cis_needs_every_one_on_its_side():
    """registry.sided, the rule of R2 < R1, R4's pattern and the paired differences."""
    from replicate.stats import Estimate

    up, across, down = Estimate(2, 1, 3, 10), Estimate(0, -1, 1, 10), Estimate(-2, -3, -1, 10)
    assert registry.sided([(up, 0, "above"), (down, 0, "below")]) == REPLICATED
    assert registry.sided([(up, 0, "above"), (across, 0, "below")]) == INCONCLUSIVE
    assert registry.sided([(across, 0, "above"), (up, 0, "below")]) == NOT_REPLICATED


def test_fig4_pattern_needs_learnt_lost_and_relearnt_days():
    days = np.arange(21)
    good = np.where((days >= 4) & (days <= 7) | (days >= 16), 0.5, -0.1)
    never_lost = np.full(21, 0.5)
    late_gap = good.copy()
    late_gap[18] = np.nan  # a day without tracking after day 16
    table = pd.DataFrame(
        {"run": np.repeat([0, 1, 2], 21), "day": np.tile(days, 3), "rho": np.concatenate([good, never_lost, late_gap])}
    )
    assert fig4_pattern(table).tolist() == [True, False, False]


def test_top_bin_highest_and_policy_agreement_on_hand_made_tables():
    freq = pd.DataFrame(
        {
            "run": [0, 0, 1, 1, 2],
            "bin": [6, 7, 6, 7, 5],
            "final_greedy_fs": [0.5, 1.0, 1.0, 0.5, 1.0],
            "optimal_fs": 1.0,
        }
    )
    assert top_bin_highest(freq).to_dict() == {0: True, 1: False}  # run 2 never reached the top bin
    other = freq.assign(final_greedy_fs=[0.5, 0.5, 1.0, 0.5, 0.0])
    assert policy_agreement(freq, other).tolist() == pytest.approx([0.5, 1.0, 0.0])


def test_random_policy_of_the_paper_node_consumes_the_mean_current():
    """The baselines of Figure 3 and of fig3.r5_adapts: a uniformly random policy consumes the
    mean action current (0.555 of action 1's), always action 5 the least (0.307)."""
    assert BODY_BASELINES["random"] == pytest.approx(0.5547, abs=1e-4)
    assert BODY_BASELINES["always action 1"] == 1.0
    assert BODY_BASELINES["always action 5"] == pytest.approx(0.3068, abs=1e-4)


# --- the claims of Sections 5-6 and the conclusion added in issue 24 ----------------------------------
def test_adaptation_not_as_good(results):
    """Paper, Section 5 on Figure 5: with 3.2 Ah the adaptation is "not as good as previously".
    Not replicated: paired by seed, rho(B, Fs) is higher with 3.2 Ah (about 0.21 against 0.10),
    as is the optimum's own (more time in the low bins, where R6's optimum measures less)."""
    expect(results, "fig5.adaptation_not_as_good")


def test_r7_similar_to_r6(results):
    """Paper, end of Section 5: R7's performance "remains similar" to R6's. Replicated: the
    paired mean Fs differ by well under one action step (0.055) on both batteries."""
    expect(results, "fig6.r7_similar_to_r6")


def test_r7_adapts_more_efficiently(results):
    """Paper, Section 6: R7 "adapts more efficiently the measurements' frequency to the battery".
    Not replicated: paired by seed, R7's rho(B, Fs) is lower than R6's on both batteries, as the
    optima prescribe (R7's measures the most in every bin)."""
    expect(results, "fig6.r7_adapts_more_efficiently")


def test_complies_with_daily_variation(results):
    """Paper, Figure 8: the agent "ends up complying with the daily variation". Replicated: over
    the three days Figure 8 adds, the mean daily rho_d is above 0.2 (a random policy's is 0)."""
    expect(results, "fig8.complies_with_daily_variation")


def test_generic_as_good_as_specific(results):
    """Paper's conclusion: the generic rewards (R1, R2) achieve the specific R5's performance.
    Not replicated: R5's rise from relaxing to running exceeds R1's and R2's by more than the
    smallest behavioural step (paired by seed)."""
    expect(results, "conclusion.generic_as_good_as_specific")


def test_r6_faster_than_r2(results):
    """Paper, opening of Section 6: R6 "increases the learning speed" over the earlier rewards.
    Replicated on the buoy: against every constant balance beta (R2) and on both batteries, R6
    has learnt its own optimum by day 14 in surely more runs (paired by seed)."""
    expect(results, "rho_sweep.r6_faster_than_r2")


def test_equivalent_needs_every_ci_within_the_margin():
    """registry.equivalent, the rule of the "same" and "similar" claims."""
    from replicate.stats import Estimate

    inside, across, outside = Estimate(0, -1, 1, 10), Estimate(2, 1, 3, 10), Estimate(5, 4, 6, 10)
    assert registry.equivalent([inside, inside], 2) == REPLICATED
    assert registry.equivalent([inside, across], 2) == INCONCLUSIVE
    assert registry.equivalent([across, outside], 2) == NOT_REPLICATED


TESTS = [v for k, v in dict(globals()).items() if k.startswith("test_") and callable(v)]


def test_the_robustness_of_a_body_claim_is_generated_from_body_sensitivity_never_typed():
    import pandas as pd

    from replicate.report import robustness

    body = [c for c in CLAIMS if set(c.experiments) <= {"fig3", "table5"}]
    assert body and all(c.robustness == "not assessed" for c in body), "a body claim's robustness is typed"
    claim = body[0]
    table = pd.DataFrame(
        {
            "claim": [claim.id] * 3,
            "section": ["default", "node", "agent"],
            "variation": ["default", "voltage_v=1.0", "gamma=0.5"],
            "status": ["replicated", "not replicated", "replicated"],
        }
    )
    said = robustness(claim, {"body_sensitivity": {"sensitivity": table}})
    assert said == (
        "fragile: replicated by default, other in 1 of 2 variations of body_sensitivity (voltage_v=1.0: not replicated)"
    )
    steady = table.assign(status="replicated")
    assert robustness(claim, {"body_sensitivity": {"sensitivity": steady}}).startswith("robust: replicated in all 2")
    assert robustness(claim, {}).endswith("(by hand: no sensitivity run reruns it)")


def test_the_robustness_of_a_buoy_claim_is_generated_from_the_load_variations_with_its_own_assessment():
    import pandas as pd

    from replicate.report import robustness

    claim = next(c for c in CLAIMS if c.id == "learning_time.reduction_81")
    assert claim.robustness != "not assessed"
    table = pd.DataFrame(
        {
            "claim": [claim.id] * 3,
            "variation": ["default", "derate=0.86", "measurement_s=15"],
            "status": ["not replicated", "not replicated", "partly"],
        }
    )
    said = robustness(claim, {"learning_time_sensitivity": {"claims": table}})
    assert said == (
        "fragile: not replicated by default, other in 1 of 2 variations of learning_time_sensitivity "
        f"(measurement_s=15: partly); by hand: {claim.robustness}"
    )


def test_every_rule_revised_after_its_numbers_is_listed_and_none_is_said_set_in_advance():
    from pathlib import Path

    from replicate.report import revisions_block

    block = revisions_block()
    assert all(f"`{c.id}`" in block for c in CLAIMS if c.revised)
    assert sum(f"`{c.id}`" in block for c in CLAIMS) == sum(bool(c.revised) for c in CLAIMS)
    report = (Path(__file__).parents[1] / "paper/README.md").read_text()
    for said in ("before the numbers were read", "stated before the numbers", "set in advance"):
        assert said not in report, said


# --- seed blocks (issue 24, item 1) ------------------------------------------------------------------
def test_every_claim_is_judged_on_two_seed_blocks(results):
    """Every claim has a status on each half of its experiments' runs; the report marks those
    whose blocks and pooled runs differ fragile."""
    from replicate.experiments import from_runs

    blocks = registry.block_statuses(results, from_runs())
    assert [c for c, statuses in blocks.items() if None in statuses or len(statuses) != 2] == []


def test_from_runs_on_every_run_gives_the_experiments_own_tables(results):
    """An experiment's ``from_runs`` recomputes, from its per-run tables, the tables over all runs
    its claims read: on all the runs, the very tables it wrote."""
    from replicate.experiments import from_runs

    assert set(from_runs()) == {"table5", "learning_time", "rho_sweep"}
    for name, recompute in from_runs().items():
        for table, value in recompute(results[name]).items():
            written = results[name][table]
            if "metric" in written:  # rho_sweep's: the measures its claims read
                written = written[written["metric"].isin(value["metric"])]
            pd.testing.assert_frame_equal(value.reset_index(drop=True), written.reset_index(drop=True))


def test_a_seed_block_is_a_half_of_each_experiments_runs():
    """Block k keeps the rows of the k-th half of each experiment's runs; a table over all runs
    with no ``from_runs`` to recompute it is left out (its claims are not judged on blocks)."""
    runs = pd.DataFrame({"run": [0, 1, 2, 3, 4, 5], "x": range(6)})
    results = {"fig4": {"per_seed": runs, "band": pd.DataFrame({"day": [0]})}, "dqn": {"summary": runs[["x"]]}}
    first, second = (registry.seed_block(results, k) for k in (0, 1))
    assert set(first) == {"fig4"} and set(first["fig4"]) == {"per_seed"}
    assert first["fig4"]["per_seed"]["run"].tolist() == [0, 1, 2]
    assert second["fig4"]["per_seed"]["run"].tolist() == [3, 4, 5]


def test_a_claim_whose_blocks_differ_is_marked_fragile(monkeypatch):
    """The report gives each block's status beside the pooled one, and fragile where they differ."""
    from replicate import report
    from replicate.claims import Measured

    pooled = [(c, Measured(REPLICATED, "x")) for c in CLAIMS]
    monkeypatch.setattr(report, "evaluate", lambda results: pooled)
    monkeypatch.setattr(report, "block_statuses", lambda results, f: {c.id: [REPLICATED] * 2 for c in CLAIMS})
    steady = report.claims_block({}).splitlines()[2]
    assert "| replicated; replicated |" in steady and "fragile: the seed blocks" not in steady
    monkeypatch.setattr(report, "block_statuses", lambda results, f: {c.id: [REPLICATED, INCONCLUSIVE] for c in CLAIMS})
    split = report.claims_block({}).splitlines()[2]
    assert "| replicated; inconclusive |" in split
    assert (
        "fragile: the seed blocks and the pooled runs differ (block 1 replicated; block 2 inconclusive; pooled replicated)"
        in split
    )
