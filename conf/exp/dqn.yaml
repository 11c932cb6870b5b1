# @package _global_
# Deep Q-learning, the paper's future work: stable-baselines3 DQN beside tabular Q-learning on
# the buoy, R7, 3.2 Ah (the paper's harder case), each learning online over ONE deployment of
# the same weather per run. Learning time of both by replicate.learning's definition.
# Needs the rl extra: pip install torch==2.13.0, then pip install -e ".[rl]". DQN is slow: 30 seeds, not 100.
defaults:
  - override /node: buoy
experiment: dqn
rewards: [R7]
n_seeds: 30
node:
  capacity_ah: 3.2
options:
  total_days: null   # deployment length in days; null: node.days (21)
  tolerance: 0.1     # regret tolerance of the learning-time definition (as learning_time)
  dqn:               # DQN hyper-parameters (gamma is agent.gamma = 0.8, the paper's)
    learning_rate: 1.0e-3          # Adam step size (SB3's default 1e-4 learns too little in 1008 steps)
    net_arch: [32, 32]             # hidden layers of the MLP on the one-hot battery bin
    batch_size: 32                 # transitions per gradient step (SB3 default)
    buffer_size: null              # replay capacity; null: the whole deployment (nothing forgotten)
    learning_starts: 48            # one day of uniform random actions before the first update
    train_freq: 1                  # one training call after every decision
    gradient_steps: 1              # gradient steps per training call
    target_update_interval: 48     # decisions between hard target-network copies (one day)
    exploration_fraction: 0.15     # epsilon falls linearly over the first 15 % of the deployment (~3 days)
    exploration_initial_eps: 0.5   # from the tabular agent's epsilon_max ...
    exploration_final_eps: 0.1     # ... to its epsilon_min, then constant
