# @package _global_
# The paper's Figure 5: battery level and measurement frequency over the deployment,
# R6, 3.2 Ah.
defaults:
  - override /options: fig5
  - override /node: buoy
experiment: fig5
rewards: [R6]
node:
  capacity_ah: 3.2
n_seeds: 200  # two seed blocks of the paper's 100 runs (replicate.claims.registry.seed_block)
