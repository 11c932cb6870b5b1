"""The paper's numbers, and the thresholds of our verdicts on its claims, each written once.

Every number here is either the paper's (Rioual et al. 2021, arXiv 2106.01114; cited by its
section, equation or table) or one of this replication's own rules for reading a claim
(marked "ours", with the reason). Nothing else in the package types these values: rewards,
experiments, claims and plots import them from here.

The node models' parameters (currents, capacities, harvests, ...) are not here: each is a
field of its node's dataclass, with its source (:mod:`replicate.models`).
"""

from __future__ import annotations

# --- the paper's rewards and their settings -------------------------------------------------------

#: beta of R1 and R2 in Figure 3 and Table 5: "The parameter beta is fixed at 0.3" (Section
#: "Energy management of a body sensor node", Simulation results).
BETA = 0.3

#: rho_1 .. rho_4 of R6, "the best values" the authors found (Section "Design of a piecewise
#: reward function", Eq. R6): 1 >= rho_1 > rho_2 > rho_3 > rho_4 >= 0.
RHO = (1.0, 0.6, 0.3, 0.0)

#: R6's battery bands, as fractions of the capacity: rho_1 for B >= 75 %, rho_2 for
#: 75 % > B >= 50 %, rho_3 for 50 % > B >= 25 %, rho_4 below (Eq. R6, "four equal-sized parts").
R6_BANDS = (0.25, 0.5, 0.75)

#: The critical band of the buoy: below R6's lowest band edge (25 %) R6 rewards the battery
#: alone (Eq. R6); Figure 4's text says the 5.2 Ah battery never gets there.
CRITICAL_SOC = R6_BANDS[0]

#: The buoy's two batteries in Ah: 5.2 Ah (Figures 4 and 6) and the smaller 3.2 Ah of the second
#: experiment with each reward (Figures 5, 7 and 8) (Sections "Design of a piecewise reward
#: function" and "Continuous reward function").
CAPACITIES_AH = (5.2, 3.2)

# --- the paper's claims ---------------------------------------------------------------------------

#: R3 "At the end of the simulation, the battery charge is still above 75 %" (Section "Energy
#: management of a body sensor node", on Figure 3), as a state of charge.
R3_FINAL_SOC = 0.75

#: Table 5 ("Evaluation of the different reward functions"): (configurable, energy
#: consumption, compliance with the objective) per reward, in the paper's stars.
TABLE5 = {
    "R1": ("***", "**", "***"),
    "R2": ("***", "**", "***"),
    "R3": ("--", "***", "--"),
    "R4": ("--", "*", "--"),
    "R5": ("--", "**", "***"),
}

#: Learning times in days: R7 adapts "in less than three days, when it needs more than two weeks
#: to adapt in the previous experiments" (R6) (Section "Continuous reward function", on Fig. 6).
LEARNING_DAYS = {"R6": 14.0, "R7": 3.0}

#: "the learning time is reduced by 81 %" (Section "Continuous reward function"): 1 - L7 / L6.
REDUCTION = 0.81

# --- our verdict thresholds -----------------------------------------------------------------------

#: Ours: "rarely" in the Figure 4 claim read as less than 5 % of the deployment's time below
#: the critical band (the paper says the battery "does not" go there; a few exploratory dips
#: of a 21-day run should not count against it).
RARELY_FRACTION = 0.05

#: Ours: a reward "keeps the node alive" / "converges" when at least 95 % of runs do, the
#: usual 5 % allowance for the tail of a distribution over seeds.
MOST_RUNS_STRICT = 0.95

#: Ours: below that, the claim still holds in part when most runs (more than half) do.
MOST_RUNS = 0.5

#: Ours: the regret tolerance of the learning-time definition (:mod:`replicate.learning`): a
#: policy within 10 % of the optimal policy's advantage over the worst counts as learnt.
LEARNING_TOLERANCE = 0.1

#: Ours: the values of beta swept for Table 5's "configurable" column: across [0, 1] in equal
#: steps, through the paper's 0.3.
BETA_SWEEP = (0.1, 0.3, 0.5, 0.7, 0.9)

#: Ours: the smallest Spearman rho(B, Fs) that counts as "the frequency follows the battery",
#: the threshold of the learning-time definition (c) (:data:`replicate.learning.DEFINITIONS`),
#: added in c0887ad after the first Spearman numbers were published (the claim's ``revised``
#: note); a random policy's rho is 0 (its Fs does not depend on B).
TRACKING_RHO = 0.2

#: Figure 4's story of one run (Section "Design of a piecewise reward function"): a behaviour
#: that tracks the daily battery variation by "around day 6" (3), lost when the battery
#: decreases again (4), relearnt "around the 16th day" (5). Ours: read on the daily rho_d as
#: rho_d > 0 on some day of FIG4_LEARNT_DAYS, rho_d <= 0 (or undefined) on some day of
#: FIG4_LOST_DAYS, and rho_d > 0 on every day from FIG4_RELEARNT_DAY to the end (days from 0).
FIG4_LEARNT_DAYS = (4, 7)
FIG4_LOST_DAYS = (8, 14)
FIG4_RELEARNT_DAY = 16

#: Ours: Figures 7 and 8 "converge to the same behaviour" when the final greedy Fs of run k
#: at 21 and 24 days agree on at least this share of the bins both visited (nine bins in ten).
POLICY_AGREEMENT = 0.9

#: Ours: Q-values have "converged" when the mean |Q_T - Q*| over the visited (bin, action)
#: pairs is within this share of Q*'s range, the same 10 % as the regret tolerance.
Q_TOLERANCE = 0.1

# The margin of the body-node verdicts is not a number but a rule, computed from the node:
# the smallest change of behaviour its action set can express (the smallest gap between two
# actions' currents over the largest current), :func:`replicate.analysis.body.flat_margin`.
