"""One source per parameter: a dataclass field's default, unit and source, written once.

The parameter classes (:class:`~replicate.models.body_node.BodyNode`,
:class:`~replicate.models.buoy.Buoy`, :class:`~replicate.agent.QLearning`) declare each field
with :func:`param`; the command line composes its configs against them, and the report's
parameter table and ``docs/config.md`` are generated from them (:func:`parameters`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


def param(default=dataclasses.MISSING, *, doc: str, source: str = "", unit: str = "", default_factory=None):
    """A dataclass field with its meaning, unit and source in its metadata.

    Args:
        default: the default value (a tuple for a sequence).
        doc: what the parameter is, in a few words, with the paper's symbol where it has one.
        source: where the value comes from: the paper's section or equation, a datasheet,
            climate normals, or ``"assumption: <reason>"``; empty for a setting with no
            physical meaning (a path).
        unit: the unit (``"mAh"``, ``"Hz"``, ``"1"`` for a fraction); empty for a name or flag.
        default_factory: instead of ``default``, for mutable defaults.
    """
    metadata = {"doc": doc, "source": source, "unit": unit}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


@dataclass(frozen=True)
class Parameter:
    """One documented field of a parameter class."""

    name: str
    default: Any
    doc: str
    source: str
    unit: str


def parameters(cls) -> list[Parameter]:
    """The documented fields of dataclass ``cls``, in declaration order (fields without a
    ``doc`` in their metadata are left out)."""
    out = []
    for f in dataclasses.fields(cls):
        if "doc" not in f.metadata:
            continue
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default
        out.append(Parameter(f.name, default, f.metadata["doc"], f.metadata["source"], f.metadata["unit"]))
    return out


def format_value(value) -> str:
    """A default as it is written on the command line: ``[1, 2]``, ``0.3``, ``vertical_opposed``."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, bool) or value is None:
        return {True: "true", False: "false", None: "null"}[value]
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {format_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, float):
        text = f"{value:.6g}"
        return text if any(c in text for c in ".ein") else text + ".0"  # 100.0 stays a float
    return str(value)
