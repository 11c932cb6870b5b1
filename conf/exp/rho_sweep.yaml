# @package _global_
# R6's rho swept (the paper's (1, 0.6, 0.3, 0) against flatter, steeper, evenly spaced and
# shifted-up vectors), a constant balance (R2 on the buoy: R6 with every rho_i = beta) and R7,
# on both batteries and paired weathers: time below 25 %, runs emptying the battery, mean Fs,
# learning time against each arm's own optimum (censored), paired differences against R6 and
# R7, and who dominates whom on the trade-off (mean Fs against time below 25 %).
defaults:
  - override /options: rho_sweep
  - override /node: buoy
experiment: rho_sweep
rewards: [R6, R7]
# options (rhos, betas, capacities_ah, tolerance, n_runs): see docs/config.md
n_seeds: 200  # two seed blocks of the paper's 100 runs (replicate.claims.registry.seed_block)
