"""Battery energy accounting, vectorised over a batch of runs.

The same model serves both nodes; only the unit of charge differs (mAh for the body node,
Wh for the buoy). Per step::

    stored    = min(charge + harvest, capacity)          # harvest beyond full is wasted
    delivered = min(load, stored)                        # demand beyond empty is unmet
    charge'   = stored - delivered

so that ``charge' = charge + harvest - wasted - (load - unmet)`` holds exactly, up to
floating-point rounding, at every step. Harvest is credited before the load within a step:
over a sub-step of ten or thirty minutes both flow together, and crediting the harvest first
means a node is not declared empty while it is being recharged.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from replicate.errors import check_in_range, check_positive


class BatteryStep(NamedTuple):
    """Outcome of one battery step; every field has the batch's shape and the charge unit."""

    charge: np.ndarray  #: charge after the step, in [0, capacity]
    wasted: np.ndarray  #: harvest that did not fit in a full battery
    unmet: np.ndarray  #: load that an empty battery could not supply
    delivered: np.ndarray  #: load actually supplied (load - unmet)


class Battery:
    """A battery of fixed capacity.

    Args:
        capacity: capacity in the node's charge unit (mAh or Wh), > 0.
        initial_soc: state of charge at the start, in [0, 1].
        key: config key of the capacity, used in error messages.
    """

    def __init__(self, capacity: float, initial_soc: float = 1.0, key: str = "node.capacity"):
        self.capacity = check_positive(key, capacity)
        self.initial_soc = check_in_range("node.initial_soc", initial_soc, 0.0, 1.0)

    def initial_charge(self, batch: int) -> np.ndarray:
        """Charge of ``batch`` fresh batteries, shape (batch,)."""
        return np.full(batch, self.initial_soc * self.capacity)

    def step(self, charge, harvest, load) -> BatteryStep:
        """Advance the battery by one step.

        Args:
            charge: charge before the step, shape (B,), in [0, capacity].
            harvest: harvested charge over the step, >= 0, broadcastable to (B,).
            load: charge the node draws over the step, >= 0, broadcastable to (B,).

        Returns:
            BatteryStep with the new charge and the wasted, unmet and delivered amounts.
        """
        raw = np.asarray(charge, dtype=float) + harvest
        stored = np.minimum(raw, self.capacity)
        delivered = np.minimum(load, stored)
        return BatteryStep(stored - delivered, raw - stored, load - delivered, delivered)
