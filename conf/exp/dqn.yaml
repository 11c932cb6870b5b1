# @package _global_
# Deep Q-learning, the paper's future work: stable-baselines3 DQN beside tabular Q-learning on
# the buoy, R7, 3.2 Ah (the paper's harder case), each learning online over ONE deployment of
# the same weather per run. Learning time of both by replicate.learning's definition.
# Needs the rl extra: pip install torch==2.13.0, then pip install -e ".[rl]". DQN is slow: 30 seeds, not 100.
defaults:
  - override /options: dqn
  - override /node: buoy
experiment: dqn
rewards: [R7]
n_seeds: 30
node:
  capacity_ah: 3.2
# options (total_days, tolerance and the DQN's hyper-parameters options.dqn.*): see docs/config.md
