"""Fraternali et al. 2020 (Ember): events caught minus events missed, -1 when the node dies.

Source (``francescofraternali/Ember``, ``Pible_func.py``, ``reward_func``; the constants in
``Pible_parameters.py``): an event sensor (a PIR) that is on or off for the next wake-up
interval, with e events in that interval, earns

    r = 0.01 e        when on and e > 0 (events detected)
    r = -0.01 e       when off and e > 0 (events missed)
    r = -0.001        when on and e = 0 (a wasted wake-up)
    r = -1            when the supercapacitor's voltage after the step is <= SC_volt_die = 3.0 V

with the supercapacitor between SC_volt_min = 2.3 V and SC_volt_max = 5.5 V.

Adaptation (both nodes, one registration: ``perf`` and ``battery_after`` only):

* No node has events; a node that measures at ``perf`` of its fastest rate (min(Ps)/Ps on the
  body node, Fs on the buoy, times the share of the load the battery supplied) is read as
  catching that fraction of the events the fastest would catch, and each decision is read as
  holding one event (Ember's default 100 events a day is 1.4 per 20-minute body decision and
  2.1 per 30-minute buoy decision; one is taken for both): detected minus missed is
  0.01 (perf - (1 - perf)) = 0.01 (2 perf - 1). The wasted wake-up (-0.001, steps without
  events) has no counterpart once every decision holds an event, and is dropped.
* Death at V <= 3.0 V: the energy above the 2.3 V cutoff, (V^2 - 2.3^2) / (5.5^2 - 2.3^2), is
  then at most 14.9 % of the usable energy, which is ``battery_after`` <= 0.149.
* Already within [-1, 1] (the source's own scale, -1 at death): no scaling.

The repository holds many copies of this file (hierarchical and meta-RL agents among them);
the top-level ``Pible_func.py``, which the top-level ``Pible_class.py`` environment calls, is the
one taken. Only the paper's abstract is stored, so its equation could not be compared.
"""

from __future__ import annotations

import numpy as np

from replicate.zoo.registry import ZooEntry, zoo_reward

#: SC_volt_die = 3.0 V as a fraction of the supercapacitor's usable energy (2.3 to 5.5 V).
DEATH_LEVEL = (3.0**2 - 2.3**2) / (5.5**2 - 2.3**2)

ENTRY = ZooEntry(
    name="ember2020",
    citation=(
        "F. Fraternali, B. Balaji, D. Sengupta, D. Hong, R. K. Gupta (co-authors not confirmed in the "
        "stored pages), 'Ember: Energy Management of Batteryless Event Detection Sensors with Deep "
        "Reinforcement Learning', ACM SenSys 2020"
    ),
    identifier="DOI not confirmed",
    code="francescofraternali/Ember:Pible_func.py@4fe53e759f112b4a9d51eaea1fa18b0aa6dd0e3a",
    nodes=("body", "buoy"),
    adaptation=(
        "one event per decision, caught with probability perf: 0.01 (2 perf - 1); the wasted "
        "wake-up term dropped; death (V <= 3.0 V) is battery_after <= 0.149, its energy fraction "
        "above 2.3 V of 5.5 V; -1 there; no scaling"
    ),
)


@zoo_reward(ENTRY)
def ember2020(perf, battery_after):
    """0.01 (2 perf - 1), or -1 when the battery is at Ember's death level (Ember, adapted).

    Args:
        perf: the fraction of the decision's event caught, the relative measurement rate, in [0, 1].
        battery_after: state of charge after the step, in [0, 1].
    """
    return np.where(battery_after <= DEATH_LEVEL, -1.0, 0.01 * (2.0 * perf - 1.0))
