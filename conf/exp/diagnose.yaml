# @package _global_
# Reward diagnosis before any learning: per reward, the optimal policy from the model (the
# oracle on the body node, value iteration on the buoy's bin-level MDP), whether it depends on
# the state (can this reward adapt at all?), the gap to the second-best action, and the
# policy Q-learning learns beside it, and what each reward's learning did (outcomes.csv: battery
# and actions, paired against the first reward). The node is the config's: add node=buoy for
# the buoy (with buoy rewards: 'rewards=[R6,R7,my_rewards.py:r8b]'), or your own node
# (docs/new_node.md).
defaults:
  - override /options: diagnose
experiment: diagnose
rewards: [R1, R2, R3, R4, R5]
# options (n_runs, tie_tolerance, learned_policy): see docs/config.md
