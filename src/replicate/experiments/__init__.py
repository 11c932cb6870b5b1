"""Experiments: plain functions from parameters to tables and figures, one per artefact.

Each returns an :class:`ExperimentResult`; the command line writes it to
``data/results/<name>/`` and ``paper/figures/<name>.png``.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class ExperimentResult:
    """What an experiment produced, in memory.

    Attributes:
        tables: file stem -> pandas DataFrame, written as CSV.
        texts: file name -> text (Markdown tables and the like).
        figures: figure name -> matplotlib Figure, written to ``paper/figures/<name>.png``.
        summary: small JSON-able dict of headline numbers, written into the metadata.
    """

    tables: dict = field(default_factory=dict)
    texts: dict = field(default_factory=dict)
    figures: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)


def part_of(items, part: tuple[int, int] | None) -> list:
    """The (index, item) pairs of part ``(k, m)`` of ``items``: indices k, k + m, k + 2m ...
    (all of them for ``part=None``). How the main job's workers share an experiment's cases or
    runs (``part=`` of ``run_body_sensitivity`` and ``run_dqn``)."""
    indexed = list(enumerate(items))
    return indexed if part is None else indexed[part[0] :: part[1]]


def joined(parts) -> list:
    """The items of the parts' (index, item) pairs, in index order: what the experiment would
    have made in one call (``parts=``)."""
    return [item for _, item in sorted((pair for p in parts for pair in p), key=lambda pair: pair[0])]
