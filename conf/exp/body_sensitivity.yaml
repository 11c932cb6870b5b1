# @package _global_
# How the body-node claims (Figure 3, Table 5) depend on beta, the readings of the ambiguous
# rewards, the unreported agent hyper-parameters and the battery voltage: one change at a time.
defaults:
  - override /options: body_sensitivity
experiment: body_sensitivity
n_seeds: 1000  # as fig3
rewards: [R1, R2, R3, R4, R5]
