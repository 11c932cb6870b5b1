# @package _global_
# The reward zoo: every published reward (the paper's R1-R7 and replicate.zoo's, on the nodes
# each is made for) and yours ('rewards=[zoo,my_reward.py:r8]', ranked among them in a labelled
# folder) on the body node and the buoy's two batteries, paired wearers and weathers, judged by
# reward-independent measures (QoS, time below 25 % and dead, harvest wasted when full,
# adaptation, survival, learning time against each reward's own optimum): leaderboard.md/.csv
# (rliable's IQM of the QoS normalised between the random policy and the QoS optimum, ranks
# with bootstrap CIs, the Pareto front of QoS against time below 25 %) and each reward's
# diagnosis. node=buoy is the config's; the body node is its schema's defaults. A reward of
# yours that names no node runs on both (register it with node="buoy" or "body" for one).
defaults:
  - override /options: reward_zoo
  - override /node: buoy
experiment: reward_zoo
rewards: [zoo]
# options (capacities_ah, tolerance, n_runs): see docs/config.md
