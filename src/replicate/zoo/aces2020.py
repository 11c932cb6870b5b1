"""Fraternali et al. 2020 (ACES): the action's level, a large penalty at a low storage level.

Source (``francescofraternali/ACES``, ``Reward_Policies_Func_Sim.py``, ``rew_func``; the same
rule in ``Reward_Policies_Func_Real.py`` and in ``francescofraternali/gym_ener_harv``): the
action a in {0, 1, 2, 3} sends 1, 3, 15 or 60 packets per 15 min, and

    r = a                        (the action's level)
    r = -300                     when SC_norm <= 3
    r = -100                     when SC_norm <= 3 and a = 0

with SC_norm = round(10 (V - 2.3) / (5.4 - 2.3)), the supercapacitor's voltage V (V) on 11 levels,
read at the decision (before the action's energy is spent).

Adaptation (both nodes, one registration: ``perf`` and ``battery_before`` only):

* The level: the source's rates are geometric (1 to 60), its reward linear in the level, so the
  level is read on the same log scale, a / 3 = 1 + ln(perf) / ln(60), clipped at 0 (a rate 60
  times below the fastest, the body node's 60-minute period, is level 0; the buoy's slowest,
  1/27.5 of its fastest, is 0.19).
* The low storage level: SC_norm <= 3 is V < 2.3 + 0.35 (5.4 - 2.3) = 3.385 V; the energy stored
  above the 2.3 V cutoff, (V^2 - 2.3^2) / (5.4^2 - 2.3^2), is then below 25.8 % of the usable
  energy, which is ``battery_before`` < 0.258 (a battery's state of charge is its stored energy's
  fraction at a near-constant voltage).
* "a = 0" is a level that rounds to the source's lowest, a / 3 < 1/6: the body node's slowest
  action; no buoy action at full supply (its slowest is at 0.19), so on the buoy the milder
  penalty applies only when the battery could not supply the step.
* Scaled by 1/300: the penalty -300 is -1, -100 is -1/3, the level term 3 (a/3) / 300 is at most
  0.01; one positive factor, the source's ratios kept.

Variant: the version at commit d355c54 (and gym_ener_harv, and the deployment's
``Reward_Policies_Func_Real.py`` at the same commit) has the milder -100, taken as the rule the
deployed motes ran; another simulation version (f74c0eb, a 2.1-5.5 V range) gives -300 whatever
the action. gym_ener_harv compares the voltage itself (not SC_norm) with 3, a slip there; the
ACES paper's own equation could not be read (only its abstract is stored).
"""

from __future__ import annotations

import math

import numpy as np

from replicate.zoo.registry import ZooEntry, zoo_reward

#: The ratio of the source's fastest to slowest sending rate (60 and 1 packets per 15 min).
RATE_RATIO = 60.0
#: SC_norm <= 3 as a fraction of the supercapacitor's usable energy (V from 2.3 to 5.4 V).
LOW_LEVEL = ((2.3 + 0.35 * 3.1) ** 2 - 2.3**2) / (5.4**2 - 2.3**2)
_LOG_RATIO = math.log(RATE_RATIO)

ENTRY = ZooEntry(
    name="aces2020",
    citation=(
        "F. Fraternali, B. Balaji, Y. Agarwal, R. K. Gupta (co-authors not confirmed in the stored pages), "
        "'ACES: Automatic Configuration of Energy Harvesting Sensors with Reinforcement Learning', "
        "ACM Transactions on Sensor Networks, 2020"
    ),
    identifier="DOI not confirmed (arXiv preprint of 2019-09-04, id not confirmed)",
    code="francescofraternali/ACES:Reward_Policies_Func_Sim.py@d355c544ad079a5f6915a5d57f64dd761b227342",
    nodes=("body", "buoy"),
    adaptation=(
        "level a/3 = 1 + ln(perf)/ln(60) clipped at 0 (the source's rates 1..60 per 15 min are "
        "geometric); SC_norm <= 3 (V < 3.385 V) is battery_before < 0.258, its energy fraction above "
        "2.3 V; a = 0 is a/3 < 1/6; scaled by 1/300: level/100, -1 (the -300) and -1/3 (the -100)"
    ),
)


@zoo_reward(ENTRY)
def aces2020(perf, battery_before):
    """level / 100, or -1 at a low storage level (-1/3 for the lowest level) (ACES, adapted).

    Args:
        perf: the step's relative measurement rate, in [0, 1].
        battery_before: state of charge at the decision, in [0, 1].
    """
    level = np.maximum(1.0 + np.log(np.maximum(perf, 1.0 / RATE_RATIO)) / _LOG_RATIO, 0.0)
    penalty = np.where(level < 1.0 / 6.0, -1.0 / 3.0, -1.0)
    return np.where(battery_before < LOW_LEVEL, penalty, level / 100.0)
