"""The step quantities a node gives a reward: declared once per node, with their units.

Each node module declares a :class:`StepQuantities` record (``replicate.models.body_node``,
``replicate.models.buoy``). The node's ``step`` builds its quantities through the record
(:meth:`StepQuantities.of`, which refuses a missing or undeclared one), the rewards' checks
name them with their units, and the README's list of what a reward can ask for is generated
from the records (``python -m replicate.readme``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Quantity:
    """One step quantity.

    Attributes:
        name: the argument name a reward asks for it by (``perf``, ``consumed_mah``).
        unit: its unit (``mAh``, ``Hz``, ``1/h``); ``""`` when dimensionless.
        description: what it is, with the paper's symbol and its range.
    """

    name: str
    unit: str
    description: str


@dataclass(frozen=True)
class StepQuantities:
    """The quantities one node's ``step`` gives a reward, in order.

    Iterating gives the names; ``name in record`` tests one.
    """

    node: str
    quantities: tuple[Quantity, ...]

    def __post_init__(self):
        names = [q.name for q in self.quantities]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.node}: a step quantity is declared twice: {names}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(q.name for q in self.quantities)

    def __iter__(self):
        return iter(self.names)

    def of(self, **values) -> dict:
        """The quantities dict of one step, in declared order; every declared quantity, no other.

        Raises:
            ValueError: a quantity is missing or not declared (a mistake in the node's code).
        """
        if values.keys() != set(self.names):
            missing, extra = sorted(set(self.names) - values.keys()), sorted(values.keys() - set(self.names))
            raise ValueError(f"{self.node} step quantities: missing {missing}, undeclared {extra}")
        return {name: values[name] for name in self.names}

    def describe(self) -> str:
        """One line: every name with its unit, for error messages."""
        return ", ".join(f"{q.name} [{q.unit}]" if q.unit else q.name for q in self.quantities)

    def markdown(self) -> str:
        """A Markdown list: name, unit and description of each quantity."""
        return "\n".join(
            f"- `{q.name}`" + (f" ({q.unit})" if q.unit else "") + f": {q.description}" for q in self.quantities
        )


def sample_quantities(node, n: int = 64, seed: int = 0) -> dict:
    """Realistic step quantities of ``node`` for ``n`` random (state, action, charge) draws.

    Each quantity is an array of shape (n,), in the order of ``node.step_quantities`` (part of
    :func:`replicate.validation.probe_quantities`).
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**31,)))
    rows = np.arange(n)
    env = node.sample_environment(seed, rows)
    t, action = rng.integers(node.n_steps, size=n), rng.integers(node.n_actions, size=n)
    charge = rng.uniform(0.0, 1.0, size=n) * node.battery.capacity
    _, quantities, _ = node.step(env, t, action, charge, rows)
    return {k: np.broadcast_to(quantities[k], (n,)).copy() for k in node.step_quantities}
