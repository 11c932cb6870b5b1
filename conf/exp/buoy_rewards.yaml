# @package _global_
# Any rewards on the buoy, the paper's and your own ('rewards=[R6,R7,my_rewards.py:r8b]'),
# on both batteries and paired weathers: learning time against each reward's own
# value-iteration optimum (learned fraction, median, restricted mean; censored runs are "not
# learnt within N days"), time below 25 %, runs emptying the battery, mean Fs, energy used,
# and paired differences against R6 and R7 (added as reference arms when not in the list).
defaults:
  - override /options: buoy_rewards
  - override /node: buoy
experiment: buoy_rewards
rewards: [R6, R7]
# options (capacities_ah, tolerance, n_runs): see docs/config.md
