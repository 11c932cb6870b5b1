# @package _global_
# The paper's Table 5, rated from measurements: R1-R5 at beta = 0.3, and the rewards with a
# balancing parameter also across options.beta_sweep (for the "configurable" column).
defaults:
  - override /options: table5
experiment: table5
n_seeds: 2000  # as fig3 (two seed blocks of 1000)
rewards: [R1, R2, R3, R4, R5]
# beta: the rewards' default, the paper's 0.3; options.beta_sweep: see docs/config.md
