# node=sine: the example node of docs/new_node.md. _target_ names its class (found from the
# working directory: sine_node.py beside this conf/ folder); the other keys are its fields, all
# of them, so that each can be overridden as node.<key>=value (the defaults are the class's).
_target_: sine_node.SineNode
capacity_mwh: 20.0
initial_soc: 1.0
action_power_mw: [0.25, 0.5, 1.0, 2.0]
peak_harvest_mw: 4.0
period_h: 24.0
amplitude_min: 0.3
decision_period_min: 60
days: 7
n_battery_bins: 4
