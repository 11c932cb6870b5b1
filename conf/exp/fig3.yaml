# @package _global_
# The paper's Figure 3: normalised average consumption per activity, R1-R5, beta = 0.3,
# a week on the body sensor node.
experiment: fig3
# 2000 runs, two seed blocks of 1000: R2 and R4 spread widely over runs (sd about 0.2), and
# their CIs must be narrower than the 0.019 flatness margin for a verdict (see tests/test_claims.py).
n_seeds: 2000
rewards: [R1, R2, R3, R4, R5]  # beta: the rewards' default, the paper's 0.3
