# @package _global_
# Where the learning-time claim holds: R7 vs R6 across season, panel mounting and battery.
defaults:
  - override /node: buoy
experiment: learning_time_sensitivity
rewards: [R6, R7]
options:
  start_dates: ["2021-01-01", "2021-04-01", "2021-07-01", "2021-10-01"]
  mountings: [horizontal, tilted_south, vertical_south, vertical_opposed]
  capacities_ah: [5.2, 3.2]
  tolerance: 0.1
