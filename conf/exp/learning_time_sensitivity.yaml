# @package _global_
# Where the learning-time claim holds: R7 vs R6 across season, panel mounting and battery.
defaults:
  - override /options: learning_time_sensitivity
  - override /node: buoy
experiment: learning_time_sensitivity
rewards: [R6, R7]
# options (start_dates, mountings, capacities_ah, tolerance; the fidelity variations state_spaces, gammas,
# small_capacities_ah of fidelity.csv, at the node's own season and mounting): see docs/config.md
