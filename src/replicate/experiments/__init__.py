"""Experiments: plain functions from parameters to tables and figures, one per artefact, and
:data:`EXPERIMENTS`, the one list of them.

Each returns an :class:`ExperimentResult`; the command line writes it to
``data/results/<name>/`` and ``paper/figures/<name>.png``.
"""

from __future__ import annotations

import importlib.util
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


def shared(items, compute, part: tuple[int, int] | None, parts: list | None) -> list:
    """How the main job's workers share an experiment's cases or runs (``part=`` and ``parts=`` of
    ``run_body_sensitivity`` and ``run_dqn``): ``compute(some items)`` returns one result per item.

    Returns:
        ``compute(items)`` (neither given); for ``part=(k, m)``, the (index, result) pairs of
        items k, k + m, k + 2m ... (a part's return); for ``parts``, the m parts' returns, their
        results in the items' order: what one call would have made.
    """
    if parts is not None:
        return [result for _, result in sorted((pair for p in parts for pair in p), key=lambda pair: pair[0])]
    indices = range(len(items)) if part is None else range(part[0], len(items), part[1])
    results = compute([items[i] for i in indices])
    return results if part is None else list(zip(indices, results))


def claim_statuses(columns: dict, results: dict) -> list[dict]:
    """The rows of a sensitivity table for one case: ``columns`` with the status of every claim
    that ``results`` (tables by experiment name) decides, its recorded status and the evidence."""
    from replicate.claims import CLAIMS

    rows = []
    for claim in CLAIMS:
        if set(claim.experiments) <= set(results):
            m = claim.check(results)
            rows.append(
                columns | {"claim": claim.id, "status": m.status, "recorded": claim.expected, "evidence": m.evidence}
            )
    return rows


@dataclass
class Experiment:
    """An experiment of the command line (``+exp=NAME``), an entry of :data:`EXPERIMENTS`.

    Attributes:
        function: ``module:function`` under :mod:`replicate.experiments`, imported when it runs.
        options: the name of its options class in :mod:`replicate.schema` (``NoOptions``: none).
        split: it takes ``part=(k, m)`` (part k of m of its work) and ``parts=[...]`` (its result
            from the m parts), so the main job shares its work among the workers.
        needs: (module, extra) of the optional extra it needs, else None.
        keywords: fixed keyword arguments of the function (the figure it draws).
        from_runs: ``module:function`` giving, from its tables with some runs' rows only, the
            tables over all runs its claims read, recomputed on those runs (a seed block's:
            :func:`replicate.claims.registry.seed_block`); empty: its claims read per-run tables.
            The bootstrap of a recomputed CI uses seed 0.
    """

    function: str
    options: str = "NoOptions"
    split: bool = False
    needs: tuple[str, str] | None = None
    keywords: dict = field(default_factory=dict)
    from_runs: str = ""

    def load(self, attribute: str = "function"):
        """The experiment's function (or its ``from_runs``)."""
        module, _, name = getattr(self, attribute).partition(":")
        return getattr(importlib.import_module(f"replicate.experiments.{module}"), name)

    def available(self) -> bool:
        """Whether its optional extra, if any, is installed."""
        return self.needs is None or importlib.util.find_spec(self.needs[0]) is not None


#: Every experiment, by name, in the order ``python -m replicate.all`` runs them.
EXPERIMENTS = {
    "fig3": Experiment("body:run_fig3"),
    "table5": Experiment("body:run_table5", "Table5Options", from_runs="body:table5_from_runs"),
    "body_sensitivity": Experiment("body:run_body_sensitivity", "BodySensitivityOptions", split=True),
    **{
        f"fig{i}": Experiment("buoy:run_buoy_figure", "BuoyFigureOptions", keywords={"figure": f"fig{i}"})
        for i in range(4, 9)
    },
    "learning_time": Experiment(
        "buoy:run_learning_time", "LearningTimeOptions", from_runs="buoy:learning_time_from_runs"
    ),
    "learning_time_sensitivity": Experiment("buoy:run_sensitivity", "LearningTimeSensitivityOptions"),
    "dqn": Experiment("dqn:run_dqn", "DQNOptions", split=True, needs=("stable_baselines3", "rl")),
    "diagnose": Experiment("coursework:run_diagnose", "DiagnoseOptions"),
    "buoy_rewards": Experiment("coursework:run_buoy_rewards", "BuoyRewardsOptions"),
    "rho_sweep": Experiment("rho_sweep:run_rho_sweep", "RhoSweepOptions", from_runs="rho_sweep:rho_sweep_from_runs"),
    "reward_zoo": Experiment("reward_zoo:run_reward_zoo", "BuoyRewardsOptions"),
}


def from_runs() -> dict:
    """Every experiment's ``from_runs``, loaded: ``{name: function}``, for
    :func:`replicate.claims.registry.block_statuses`."""
    return {name: e.load("from_runs") for name, e in EXPERIMENTS.items() if e.from_runs}
