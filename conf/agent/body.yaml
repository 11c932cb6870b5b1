# Tabular Q-learning (paper, Algorithm 1). The paper gives none of these for the body node.
gamma: 0.8         # the paper's buoy value, taken for the body node too
zeta: 1.0          # alpha = zeta / visited(s, a): Q(s, a) is the running mean of its targets
epsilon_min: 0.1   # assumption: one decision in ten explores once every state has been seen
epsilon_max: 1.0   # assumption: explore freely while states are unseen
k: 1.0             # assumption: epsilon = epsilon_min + (unseen fraction), capped at epsilon_max
q_init: 0.0        # "initialise Q(s, a) arbitrarily"
