# Tabular Q-learning (paper, Algorithm 1), the same for both case studies.
gamma: 0.8         # paper (buoy); not given for the body node, the same value taken
zeta: 1.0          # alpha = zeta / visited(s, a): Q(s, a) is the running mean of its targets
epsilon_min: 0.1   # assumption: the textbook value (Sutton & Barto's examples)
epsilon_max: 0.5   # assumption: even knowing no state, the node acts on its estimates half the time
k: 0.4             # epsilon_max - epsilon_min: epsilon falls linearly from epsilon_max (no state known) to epsilon_min
q_init: 0.0        # "initialise Q(s, a) arbitrarily"
