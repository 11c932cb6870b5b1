"""Shresthamali, Kondo and Nakamura's DQN power manager: battery limits every hour, ENP daily.

Source (``5mali/no_spark``, ``py_scripts/C.py``, ``CAPM.step`` and ``CAPM.rewardfn``): hourly
steps, BOPT = 0.5 BMAX, and

    every step:   -2 when B < 0.15 BMAX or B > 0.95 BMAX, a further -2 when B < 0.15 BMAX
    day's end:    + 2 - 3 / (1 + exp(-15 (|enp| - 0.15 BMAX) / BMAX)),  enp = BOPT - B
                  - 3 when a limit was crossed during the day

(B after the step, before it is clipped to [0, BMAX]). The daily term is 1.71 at B = BOPT, 0 at
|enp| = 0.15 + ln(2) / 15 = 0.196 BMAX and -0.98 at an empty or full battery.

Training (the same script) adds the day's reward to each of the day's 24 hourly transitions
and multiplies each transition's reward by LAMBDA^(23 - h), LAMBDA = 0.95, h the hour.

Adaptation (both nodes, one registration: ``battery_after`` only):

* b = ``battery_after`` (clipped, which leaves both limit tests as they are), |enp| / BMAX = |0.5 - b|.
* The daily term is added at every decision, on the battery after it, as the source's training
  adds it to every hour of the day (there on the day's last battery); the decay LAMBDA^(23 - h)
  needs the hour, which no step quantity gives, and is dropped (it weighs the day's first hours
  0.95^23 = 0.31 of the last).
* The day's -3 for any crossing needs a memory of the day that no step quantity holds: dropped
  (the hourly penalties still punish each crossing).
* Scaled by 1 / (4 + 0.98) = 1/4.98, so an empty battery is -1 and B = BOPT 0.34.

The repository ("corrected version of all_spark") holds many lettered experiment scripts; C.py,
the one of ``py_scripts/`` with the most stored versions, is taken. Later ones change the daily term (O7.py at
05bca38: the sigmoid centred at 0.075 BMAX inside |enp| < 0.3 BMAX, -5 |enp| / BMAX + 0.6
outside); which one the group published could not be told: the paper itself could not be
identified from the stored pages.
"""

from __future__ import annotations

import math

import numpy as np

from replicate.zoo.registry import ZooEntry, zoo_reward

#: The source's limits, optimum, ENP margin / 2 and sigmoid sharpness (fractions of BMAX).
LOW, HIGH, OPTIMUM, HALF_MARGIN, SHARPNESS = 0.15, 0.95, 0.5, 0.15, 15.0
#: The lowest value's size, at an empty battery: both penalties and the daily term's minimum.
SCALE = 4 - (2 - 3 / (1 + math.exp(-SHARPNESS * (OPTIMUM - HALF_MARGIN))))

ENTRY = ZooEntry(
    name="shresthamali_dqn",
    citation=(
        "S. Shresthamali, M. Kondo, H. Nakamura, the deep-Q power manager of their repository "
        "5mali/no_spark (Univ. of Tokyo); its paper could not be identified"
    ),
    identifier="DOI not confirmed (publication not identified)",
    code="5mali/no_spark:py_scripts/C.py@529d772cc17057de9bf1458455f838e5bfc943bc",
    nodes=("body", "buoy"),
    adaptation=(
        "b = battery_after: -2 outside [0.15, 0.95], a further -2 below 0.15, plus the daily "
        "2 - 3/(1 + exp(-15 (|0.5 - b| - 0.15))) at every decision (training adds it to every hour); "
        "its decay by the hour and the day's -3 for a crossing dropped; scaled by 1/4.98"
    ),
)


@zoo_reward(ENTRY)
def shresthamali_dqn(battery_after):
    """Penalties outside the battery limits plus the daily ENP sigmoid (adapted).

    Args:
        battery_after: state of charge after the step, in [0, 1].
    """
    b = battery_after
    daily = 2.0 - 3.0 / (1.0 + np.exp(-SHARPNESS * (np.abs(OPTIMUM - b) - HALF_MARGIN)))
    limits = np.where(b < LOW, -4.0, np.where(b > HIGH, -2.0, 0.0))
    return (limits + daily) / SCALE
