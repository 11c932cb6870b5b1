# @package _global_
# The paper's Figure 4: battery level and measurement frequency over the deployment,
# R6, 5.2 Ah.
defaults:
  - override /options: fig4
  - override /node: buoy
experiment: fig4
rewards: [R6]
node:
  capacity_ah: 5.2
n_seeds: 200  # two seed blocks of the paper's 100 runs (replicate.claims.registry.seed_block)
