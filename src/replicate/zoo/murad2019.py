"""Murad et al. 2019: the duty cycle, a large penalty when the energy buffer fails.

Source (``Abdulmajid-Murad/IoT-Sensor-Gym``, ``SensorGym.py``, ``SensorGymEnv.step``): each hour
the node runs at a duty cycle d in [20, 100] % and earns

    r = d_t - 0.01 * (d_t - d_{t-1})^2        (damping_factor = 0.01)
    r = -100 * sparsity                        when the buffer falls below B_fail = 0 mWh

summed over ``sparsity`` hours (default 24: one reward a day; ``sparsity = 1``: one an hour), the
sum cast to an integer. At a failure the buffer keeps its level and the duty cycle is recorded as
0; the code sets ``done`` there but overwrites it with the episode-length test a few lines on, so
the episode goes on (its docstring says it ends).

Adaptation (both nodes, one registration: it takes ``perf`` and ``battery_after`` only):

* d / 100 is ``perf``: the action's measurement rate relative to the fastest (min(Ps)/Ps on the
  body node, Fs on the buoy) times the share of its load the battery supplied; the per-step
  reward (``sparsity = 1``) is taken: the default daily sum adds 24 of them, its penalty 24 times
  larger, the same ratio.
* Scaled by 1/100, so the penalty -100 is -1 and the duty-cycle term is ``perf`` in (0, 1]:
  one positive factor, the source's ratio of reward to penalty kept.
* The failure (buffer below B_fail = 0) is an empty battery after the step,
  ``battery_after <= 0``, penalised at every decision that ends empty (as the source's code,
  whose episode goes on); the nodes spend what the battery holds, where the source's step is
  undone.
* Dropped: the smoothness term 0.01 (d_t - d_{t-1})^2 needs the previous decision's duty cycle,
  which no node gives a reward (the step quantities describe one decision); on the source's
  scale it reaches 0.01 * 80^2 = 64, so the adapted reward has no incentive to change the action
  gradually. The integer cast (a resolution of 1 %) is dropped too.
"""

from __future__ import annotations

import numpy as np

from replicate.zoo.registry import ZooEntry, zoo_reward

ENTRY = ZooEntry(
    name="murad2019",
    citation=(
        "A. Murad, F. A. Kraemer, K. Bach, G. Taylor, 'Autonomous Management of Energy-Harvesting "
        "IoT Nodes Using Deep Reinforcement Learning', arXiv preprint (the repository's citation), 2019"
    ),
    identifier="arXiv:1905.04181",
    code="Abdulmajid-Murad/IoT-Sensor-Gym:SensorGym.py@04ff09835e53002909b385ea9e30cca8636e53eb",
    nodes=("body", "buoy"),
    adaptation=(
        "d/100 = perf; per-step reward (sparsity 1) scaled by 1/100: perf, and -1 (the penalty -100) "
        "when battery_after <= 0 (buffer below B_fail = 0); the smoothness term 0.01 (d_t - d_{t-1})^2 "
        "is dropped (no step quantity gives the previous action), and the integer cast"
    ),
)


@zoo_reward(ENTRY)
def murad2019(perf, battery_after):
    """perf, or -1 when the battery is empty after the step (Murad et al. 2019, adapted).

    Args:
        perf: the duty cycle d / 100, the step's relative measurement rate, in [0, 1].
        battery_after: state of charge after the step, in [0, 1].
    """
    return np.where(battery_after <= 0.0, -1.0, perf)
