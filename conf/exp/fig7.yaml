# @package _global_
# The paper's Figure 7: battery level and measurement frequency over the deployment,
# R7, 3.2 Ah.
defaults:
  - override /options: fig7
  - override /node: buoy
experiment: fig7
rewards: [R7]
node:
  capacity_ah: 3.2
n_seeds: 200  # two seed blocks of the paper's 100 runs (replicate.claims.registry.seed_block)
