# @package _global_
# The paper's learning-time claim (R7 under three days, R6 over two weeks, -81 %): learning
# time of R6 and R7 on both batteries, by the definition in replicate.learning.
defaults:
  - override /options: learning_time
  - override /node: buoy
experiment: learning_time
rewards: [R6, R7]
# options (capacities_ah, tolerance, tolerance_sweep): see docs/config.md
n_seeds: 200  # two seed blocks of the paper's 100 runs (replicate.claims.registry.seed_block)
