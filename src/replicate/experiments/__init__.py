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
