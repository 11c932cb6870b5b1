# @package _global_
# The paper's Figure 6: battery level and measurement frequency over the deployment,
# R7, 5.2 Ah.
defaults:
  - override /options: fig6
  - override /node: buoy
experiment: fig6
rewards: [R7]
node:
  capacity_ah: 5.2
n_seeds: 200  # two seed blocks of the paper's 100 runs (replicate.claims.registry.seed_block)
