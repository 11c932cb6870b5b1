# The body sensor node (paper, Section "Energy management of a body sensor node").
kind: body
capacity_mah: 100.0          # paper
voltage_v: 3.7               # assumption: 3.7 V LiPo; at 3.7 V the battery never recharges
initial_soc: 1.0             # assumption: deployed full
action_current_ma: [0.6278, 0.4873, 0.2292, 0.2044, 0.1926]  # paper, Table "Set of actions"
action_period_min: [1, 1, 5, 20, 60]                         # Ps, paper
action_clock_mhz: [32, 4, 4, 4, 1]                           # Fp, paper
harvest_power_uw: [2.4, 180.3, 678.3]  # relax, walk, run; paper after Gorlatova et al. 2014
activity_probabilities: [0.3333333333333333, 0.3333333333333333, 0.3333333333333334]  # assumption: uniform
activity_period_min: 30      # paper: a new activity every 30 min
decision_period_min: 20      # paper: an action every 20 min
days: 7                      # paper: a week-long deployment
fm_thresholds_hz: [1.0, 2.0] # paper: relax <= 1 Hz < walk <= 2 Hz < run
fm_relax_range_hz: [0.1, 1.0]  # assumption: uniform below the paper's 1 Hz threshold
fm_walk_hz: [1.9, 0.1]       # mean, std; MacDougall & Moore 2005 (1.9 +/- 0.1 Hz at 1.4 m/s)
fm_run_hz: [2.5, 0.15]       # mean (about 2.5 Hz, facts sheet), std (assumption)
fm_max_hz: 3.0               # N(Fm) = min(Fm / 3 Hz, 1); assumption: top of human cadence
