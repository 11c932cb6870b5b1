"""What a sensor node provides: the :class:`Node` protocol, and :class:`NodeDefaults` for the
optional parts.

The engine (:func:`replicate.engine.simulate`), the reward diagnosis (:mod:`replicate.diagnosis`),
the planners, the Gymnasium environment (:mod:`replicate.envs`) and the command line call a node
only through this protocol; none of them asks which node it has. A new node is one model file
(a frozen dataclass of its parameters that implements the protocol) plus one config
(``conf/node/<name>.yaml`` naming the class with ``_target_``); ``docs/new_node.md`` walks
through one (``examples/sine_node.py``).
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from replicate.errors import ConfigError
from replicate.models.battery import Battery
from replicate.models.quantities import StepQuantities


@runtime_checkable
class Node(Protocol):
    """A sensor node with a battery, deciding every ``decision_period`` how much energy to spend.

    ## Description
    The node's parameters are the fields of a frozen dataclass, each with its default, unit and
    source (:func:`replicate.params.param`); its ``__post_init__`` refuses a bad value with a
    :class:`~replicate.errors.ConfigError` naming ``node.<key>``, so a bad ``node.<key>=`` on the
    command line ends in one line. Everything is vectorised over a batch of runs: the engine
    steps thousands of runs at once, one decision ``t`` at a time.

    ## State Space
    ``n_states`` discrete states; :meth:`observe` gives the state of each run from the sampled
    environment, the decision index and the charge. :meth:`state_labels` names them.

    ## Action Space
    ``n_actions`` discrete actions, index 0 .. A - 1; :meth:`describe_actions` gives their
    physical meaning (a current, a measurement frequency), ``action_label`` its heading.

    ## Step Quantities
    :meth:`step` gives a reward the quantities declared in ``step_quantities`` (name, unit,
    meaning; :mod:`replicate.models.quantities`), as arrays broadcast to the batch. A reward
    asks for them by name (``perf``, ``battery_after``, ``consumed_mah`` ...). The paper's
    rewards registered for this node (``register_reward(node=name)``) fit it; a reward
    registered for another node is refused by name on the command line.

    ## Logs
    :meth:`step` also returns per-decision logs (charge delivered, wasted, unmet ...), arrays of
    the batch's shape, with a trailing axis for sub-steps where the node has them;
    ``default_log`` names those the engine keeps unless asked for others.

    ## Compiled kernels
    ``prepare_runs(env) -> (kernel, arguments)`` gives the node's whole-run kernel
    (:mod:`replicate.compiled`) and ``model_compiled`` the planner's compiled count; None (as in
    :class:`NodeDefaults`) where the node has none: the engine and the planner then run their
    numpy reference, with the same numbers. ``sparse_logs()`` names the sub-step logs stored only
    where they differ from a value per action.

    ## Optimum
    ``optimum`` says how the diagnosis finds a reward's optimal policy from the model:
    ``"immediate"``, argmax_a E[r | s, a] over steps replayed with every action (right when the
    action does not move the state, as the body node's activity), or ``"value_iteration"`` on
    the estimated battery-bin MDP (:mod:`replicate.planning`), which needs the node's
    ``n_battery_bins``, ``bin_of(soc)`` and ``state_of(soc, dark_fraction)`` and an
    environment with ``dark_fraction`` (the buoy's).

    ## Arguments
    The dataclass fields, overridden as ``node.<key>=value``; ``days`` and a decision period
    set ``n_steps``.

    Attributes:
        name: the node's name in configs, tables and reward registrations (``body``, ``buoy``).
        n_states, n_actions: sizes of the agent's Q-table, (S, A).
        n_steps: decisions per deployment, T.
        capacity: battery capacity in the node's charge unit (mAh, Wh); ``battery`` its model.
        step_quantities: what :meth:`step` gives a reward.
        default_log: the logs the engine records by default.
        optimum: ``"immediate"`` or ``"value_iteration"`` (see Optimum).
        action_label: heading of the first column of :meth:`describe_actions`, with its unit.
        cache_dir: the folder the node caches into (a field, as the buoy's clear-sky traces), or
            None: the command line checks that it is writable; the reward probe runs without it.
        prepare_runs, model_compiled: the compiled kernels, or None (see Compiled kernels).
    """

    name: str
    n_states: int
    n_actions: int
    n_steps: int
    capacity: float
    battery: Battery
    step_quantities: StepQuantities
    default_log: tuple[str, ...]
    optimum: str
    action_label: str
    cache_dir: str | None
    prepare_runs: Callable[[Any], tuple] | None
    model_compiled: Callable[..., None] | None

    def sample_environment(self, seed: int, runs) -> Any:
        """Everything random that the node does not control, for runs ``runs`` (shape (R,)),
        each drawn from its own stream ``replicate.seeding.stream(seed, run, ENVIRONMENT)``."""

    def observe(self, env, t, charge, rows) -> np.ndarray:
        """State index of each run at decision ``t``, from ``env``'s rows ``rows`` and the
        charge (shape (B,), the charge unit), int array of the batch's shape."""

    def step(self, env, t, action, charge, rows) -> tuple[np.ndarray, dict, dict]:
        """Apply ``action`` during decision ``t``; ``t``, ``action``, ``charge`` and ``rows``
        broadcast together (the diagnosis replays every action at once).

        Returns:
            (charge after, the step quantities dict, the logs dict).
        """

    def state_labels(self) -> list[str]:
        """A name per state, length S."""

    def describe_actions(self) -> dict[str, np.ndarray]:
        """Physical meaning of each action: column name (with its unit, ``current_ma``) -> value
        per action, shape (A,); the diagnosis adds them to its table as ``optimal_<name>``."""

    def sparse_logs(self) -> dict[str, np.ndarray]:
        """Sub-step logs stored only where they differ from their value per action, shape (A,)
        each (the body node's delivered and unmet charge, unless the battery runs short)."""


class NodeDefaults:
    """The protocol's optional parts, for a node class to inherit: no logs by default, the
    immediate-reward optimum, states named by number, actions by their index alone, no cache,
    no compiled kernels, no sparse logs."""

    default_log: ClassVar[tuple[str, ...]] = ()
    optimum: ClassVar[str] = "immediate"
    action_label: ClassVar[str] = "action"
    cache_dir: ClassVar[str | None] = None
    prepare_runs: ClassVar[None] = None
    model_compiled: ClassVar[None] = None

    def state_labels(self) -> list[str]:
        return [f"state {s}" for s in range(self.n_states)]

    def describe_actions(self) -> dict[str, np.ndarray]:
        return {}

    def sparse_logs(self) -> dict[str, np.ndarray]:
        return {}


def numbers(value, n: int | None = None) -> bool:
    """Whether ``value`` is a list or tuple of real numbers (no bools), of length ``n`` if given:
    the check of a node's list-valued keys."""
    if not isinstance(value, (list, tuple)) or (n is not None and len(value) != n):
        return False
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)


def node_class(target: str) -> type:
    """The node class a config's ``_target_`` names (``package.module.Class``); the working
    directory is searched too, so that a student's ``my_node.py`` beside their config is found.

    Raises:
        ConfigError: nothing importable by that name.
    """
    module, _, name = str(target).rpartition(".")
    if os.getcwd() not in sys.path:
        sys.path.append(os.getcwd())
    try:
        return getattr(importlib.import_module(module), name)
    except Exception as exc:  # a missing module, a typo, the user's file failing: one line
        raise ConfigError(
            "node._target_", target, f"an importable package.module.Class ({type(exc).__name__}: {exc})"
        ) from None


def check_node(node) -> None:
    """Refuse an object that lacks a member of the :class:`Node` protocol, naming them."""
    members = [*Node.__annotations__, *(k for k, v in vars(Node).items() if callable(v) and not k.startswith("_"))]
    missing = [m for m in members if not hasattr(node, m)]
    if missing:
        raise ConfigError(
            "node._target_", type(node).__name__, f"a Node (replicate.models.node.Node); it lacks {', '.join(missing)}"
        )
