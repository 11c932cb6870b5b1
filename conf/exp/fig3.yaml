# @package _global_
# The paper's Figure 3: normalised average consumption per activity, R1-R5, beta = 0.3,
# a week on the body sensor node.
experiment: fig3
rewards: [R1, R2, R3, R4, R5]
reward_params:
  beta: 0.3
