# @package _global_
# How the body-node claims (Figure 3, Table 5) depend on beta, the readings of the ambiguous
# rewards, the unreported agent hyper-parameters, the battery voltage (1.0 V: a harvest above consumption),
# the activity mix and the Fm distributions: one change at a time.
defaults:
  - override /options: body_sensitivity
experiment: body_sensitivity
n_seeds: 1000  # the runs of fig3's first seed block (0-999): its variations are the costly part of the main job
rewards: [R1, R2, R3, R4, R5]
