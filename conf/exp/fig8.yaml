# @package _global_
# The paper's Figure 8: battery level and measurement frequency over the deployment,
# R7, 3.2 Ah, 24 days.
defaults:
  - override /options: fig8
  - override /node: buoy
experiment: fig8
rewards: [R7]
node:
  capacity_ah: 3.2
  days: 24
n_seeds: 200  # two seed blocks of the paper's 100 runs (replicate.claims.registry.seed_block)
