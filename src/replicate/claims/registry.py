"""What a claim is, the registry its decorator fills, and the verdict rules the checks share.

A check is a function of ``{experiment: {table: DataFrame}}`` (:func:`load_results`) that
returns a :class:`Measured`; :func:`claim` records it with the paper's statement, the status
we expect and why. :data:`CLAIMS` keeps the order of registration, the order of the report.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from replicate.censored import single_run_odds

REPLICATED, PARTLY, NOT_REPLICATED = "replicated", "partly", "not replicated"
#: A CI that straddles the rule's threshold: the data alone do not decide; the claim's ``why``
#: says which argument (if any) carries the verdict.
INCONCLUSIVE = "inconclusive"
#: A claim no experiment of this model can test (its ``why`` says why).
UNTESTABLE = "untestable"
#: A claim that could be tested but is not by this package (its ``why`` says where it could be).
NOT_TESTED = "not tested here"
STATUSES = (REPLICATED, PARTLY, NOT_REPLICATED, INCONCLUSIVE, UNTESTABLE, NOT_TESTED)


@dataclass(frozen=True)
class Measured:
    """A check's verdict: one of :data:`STATUSES` and the numbers behind it (the report's cell)."""

    status: str
    evidence: str


@dataclass(frozen=True)
class Claim:
    """One claim of the paper.

    Attributes:
        id: ``<figure, table or topic>.<name>``.
        experiments: the experiments whose results the check reads (by default the id's first part).
        statement: the paper's claim, in our words, with where it is made.
        check: function of ``{experiment: {table: DataFrame}}`` returning a Measured.
        expected: the status we record.
        why: the explanation of the recorded status.
        robustness: how far the verdict can be leaned on, assessed by hand, for a claim that no
            sensitivity experiment reruns: ``robust``, ``fragile: <why>`` or ``not assessed``.
            The body node's claims have none: the report computes theirs from
            ``body_sensitivity``, and that of the claims ``learning_time_sensitivity`` reruns
            from it, this assessment beside (:func:`replicate.report.robustness`).
        revised: when and why the rule was last changed after its numbers had been seen, or the
            verdict moved with more runs, with the verdict before (empty: the rule is the one
            first written).
    """

    id: str
    experiments: tuple[str, ...]
    statement: str
    check: Callable[[dict], Measured]
    expected: str
    why: str
    robustness: str = "not assessed"
    revised: str = ""


#: Every registered claim, in the order of registration (the report's order).
CLAIMS: list[Claim] = []


def claim(id: str, *, statement: str, expected: str, why: str, robustness="not assessed", experiments=(), revised=""):
    """Register the decorated check as claim ``id`` (the fields of :class:`Claim`)."""

    def register(check: Callable[[dict], Measured]):
        if any(c.id == id for c in CLAIMS):
            raise ValueError(f"claim {id!r} is registered twice")
        used = tuple(experiments) or (id.split(".")[0],)
        CLAIMS.append(Claim(id, used, statement, check, expected, why, robustness, revised))
        return check

    return register


def load_results(root: Path, experiments=None, differs=None) -> dict:
    """Read ``root/<experiment>/*.csv`` into ``{experiment: {table: DataFrame}}``, each folder
    as one whole write (:func:`replicate.outputs.read_results`).

    ``differs``, if given, is ``differs(experiment, comparable_config) -> {key: value}``, the
    keys in which a folder's recorded configuration (its ``metadata.json``) is not the
    experiment's own (:func:`replicate.jobs.differing_keys`): a folder with any is refused, a
    ConfigError naming it and them, so that no claim is measured on another configuration.
    """
    import io
    import json

    import pandas as pd

    from replicate import outputs
    from replicate.errors import ConfigError

    found = outputs.read_results(root, experiments)
    for name, files in found.items() if differs else ():
        if keys := differs(name, json.loads(files.get("metadata.json", b"{}")).get("comparable_config")):
            why = f"not {name}'s own configuration (it differs in {', '.join(keys)}): the report reads only those"
            raise ConfigError(name, keys, why, f"{Path(root) / name}/: {why}; rerun python -m replicate +exp={name}")
    return {
        name: {Path(f).stem: pd.read_csv(io.BytesIO(data)) for f, data in files.items() if f.endswith(".csv")}
        for name, files in found.items()
    }


def _measure(claim: Claim, results: dict) -> Measured | None:
    try:
        return claim.check(results) if all(e in results for e in claim.experiments) else None
    except KeyError:  # results written before the table or column the check reads existed
        return None


def evaluate(results: dict) -> list[tuple[Claim, Measured | None]]:
    """Every claim with its measurement; None (not run) where its experiments are not all in
    ``results``, or their tables lack what its check reads (results older than the check:
    rerun the experiment)."""
    return [(c, _measure(c, results)) for c in CLAIMS]


def seed_block(results: dict, k: int, n: int = 2, from_runs=None) -> dict:
    """Block ``k`` of ``n`` of ``results``: per experiment, the rows of its per-run tables (those
    with a ``run`` column) of the k-th of n consecutive equal slices of its runs, and its tables
    over all runs recomputed from them by ``from_runs[experiment]``
    (:func:`replicate.experiments.from_runs`; not where the results lack a table it reads); its
    other tables are left out, so a claim reading one is not judged on the block. Run i draws its seeds from (seed, i) alone
    (:mod:`replicate.seeding`): the blocks are independent sets of seeds, and pooled they are
    the experiment's runs."""
    import pandas as pd

    blocks, from_runs = {}, from_runs or {}
    for name, tables in results.items():
        per_run = {t: v for t, v in tables.items() if isinstance(v, pd.DataFrame) and "run" in v.columns}
        if not per_run:
            continue
        runs = np.array_split(np.unique(np.concatenate([v["run"].to_numpy() for v in per_run.values()])), n)[k]
        blocks[name] = {t: v[v["run"].isin(runs)].reset_index(drop=True) for t, v in per_run.items()}
        try:
            blocks[name] |= from_runs[name](tables | blocks[name]) if name in from_runs else {}
        except KeyError:  # results written before a table its from_runs reads existed: rerun the experiment
            pass
    return blocks


def block_statuses(results: dict, from_runs=None, n: int = 2, blocks=None) -> dict[str, list]:
    """Per claim id, its status on each of ``n`` seed blocks (:func:`seed_block`; those numbered
    in ``blocks`` only, if given): None on a block where it cannot be judged (its experiments did
    not run, or it reads a table over all runs that ``from_runs`` does not recompute). A claim
    whose blocks differ is fragile."""
    views = [seed_block(results, k, n, from_runs) for k in (range(n) if blocks is None else blocks)]
    return {c.id: [m.status if (m := _measure(c, view)) else None for view in views] for c in CLAIMS}


# --- the rules and the evidence's formats the checks share ----------------------------------------
def interval(value, low, high, spec: str) -> str:
    """``value [low, high]``, each in the format ``spec`` (``".3f"``, ``"+.0%"``)."""
    return f"{value:{spec}} [{low:{spec}}, {high:{spec}}]"


def ci_text(est, digits=3) -> str:
    """``mean [low, high]`` of a :class:`replicate.stats.Estimate`."""
    return interval(est.mean, est.low, est.high, f".{digits}f")


def odds_text(pattern) -> str:
    """``k of n single runs (fraction [Clopper-Pearson 95 % CI])`` of a bool array."""
    pattern = np.asarray(pattern, dtype=bool)
    if pattern.size == 0:
        return "no runs"
    odds = single_run_odds(pattern)
    return f"{int(pattern.sum())} of {pattern.size} single runs ({odds.value:.0%} [{odds.low:.0%}, {odds.high:.0%}])"


def beyond(est, threshold) -> str:
    """Where a CI lies against a threshold: ``above`` (low > threshold), ``below`` (high <
    threshold) or ``straddles``."""
    return "above" if est.low > threshold else ("below" if est.high < threshold else "straddles")


def graded(full: bool, part: bool) -> str:
    """Replicated if ``full`` holds, partly if ``part`` does, not replicated otherwise."""
    return REPLICATED if full else (PARTLY if part else NOT_REPLICATED)


def sided(claimed) -> str:
    """The rule of the claims on CIs: ``claimed`` is a list of (CI, threshold, ``above`` or
    ``below``, the side the claim puts it on). Replicated if every CI lies wholly on its claimed
    side, not replicated if one lies wholly on the other, inconclusive otherwise (a CI straddles)."""
    where = [(beyond(est, threshold), side) for est, threshold, side in claimed]
    if all(w == side for w, side in where):
        return REPLICATED
    return NOT_REPLICATED if any(w not in (side, "straddles") for w, side in where) else INCONCLUSIVE


def equivalent(ests, margin) -> str:
    """The rule of the "same" / "similar" claims: replicated if every CI lies within
    +-``margin``, not replicated if one lies wholly beyond it, inconclusive otherwise."""
    if all(-margin < e.low and e.high < margin for e in ests):
        return REPLICATED
    return NOT_REPLICATED if any(e.low >= margin or e.high <= -margin for e in ests) else INCONCLUSIVE
