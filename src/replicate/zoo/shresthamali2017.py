"""Shresthamali, Kondo and Nakamura 2017: a daily reward for the distance to energy-neutral battery.

Source (``5mali/eno_sarsa``, ``eno_sarsa.ipynb``, ``ENO.rewardfn``): hourly steps, a battery of
BMAX = 20000 mWh, an optimal level BOPT = 0.6 BMAX, and at the end of each day (0 otherwise)
the energy-neutral performance enp = BOPT - B (mWh, B after the day's last step) earns

    r = 1e6 N(enp; 0, 1000)           when |enp| <= 2400 mWh    (N: the normal density)
    r = -100 - 0.05 |enp|             otherwise

a peak of 1e6 / (sqrt(2 pi) 1000) = 398.94 at B = BOPT, falling to 22.4 at the window's edge,
then a penalty from -220 to -700 (an empty battery, |enp| = 12000 mWh).

Adaptation (both nodes, one registration: ``battery_after`` only):

* In units of BMAX, x = enp / BMAX = 0.6 - ``battery_after``; sigma 1000 mWh is 0.05, the window
  2400 mWh is 0.12, the penalty's slope 0.05 mWh/mWh is 0.05 * 20000 = 1000 per unit of x.
* The daily reward is given at every decision (the nodes' quantities say nothing of the day's
  end): the battery is asked to stay near BOPT at every step, not only at midnight; a stronger
  demand on the buoy, whose battery swings with the sun.
* Scaled by 1/700, so the lowest value (an empty battery) is -1 and the peak 0.570.
* On the body node the battery never recharges (its harvest is below every action's draw), so
  BOPT is a level to drain down to and hold as long as possible; the reward still applies.
"""

from __future__ import annotations

import math

import numpy as np

from replicate.zoo.registry import ZooEntry, zoo_reward

#: BOPT / BMAX, sigma / BMAX and the window |enp| / BMAX of the source (20000 mWh battery).
OPTIMUM, SIGMA, WINDOW = 0.6, 1000 / 20000, 2400 / 20000
#: The Gaussian's peak, 1e6 / (sqrt(2 pi) 1000), and the penalty at an empty battery (-700).
PEAK = 1e6 / (math.sqrt(2 * math.pi) * 1000)
SCALE = 100 + 0.05 * 20000 * OPTIMUM

ENTRY = ZooEntry(
    name="shresthamali2017",
    citation=(
        "S. Shresthamali, M. Kondo, H. Nakamura, 'Adaptive Power Management in Solar Energy Harvesting "
        "Sensor Node Using Reinforcement Learning', ACM Transactions on Embedded Computing Systems "
        "16(5s):181, 2017"
    ),
    identifier="doi:10.1145/3126495",
    code="5mali/eno_sarsa:eno_sarsa.ipynb@9a5b87e5dcbc0182052a84aec3a6a92f0e6324f2",
    nodes=("body", "buoy"),
    adaptation=(
        "x = enp/BMAX = 0.6 - battery_after; 398.94 exp(-(x/0.05)^2/2) for |x| <= 0.12, else "
        "-100 - 1000|x|; the daily reward given at every decision; scaled by 1/700 (empty battery -1)"
    ),
)


@zoo_reward(ENTRY)
def shresthamali2017(battery_after):
    """The normal density of the distance to BOPT = 60 %, a linear penalty outside 12 % (adapted).

    Args:
        battery_after: state of charge after the step, in [0, 1].
    """
    x = OPTIMUM - battery_after
    inside = PEAK * np.exp(-0.5 * (x / SIGMA) ** 2)
    return np.where(np.abs(x) <= WINDOW, inside, -100.0 - 1000.0 * np.abs(x)) / SCALE
