"""The zoo's registry: :class:`ZooEntry`, :data:`ZOO` and :func:`zoo_reward` (re-exported by
:mod:`replicate.zoo`, whose modules import them from here, so the package imports no cycle)."""

from __future__ import annotations

from dataclasses import dataclass

from replicate.rewards import register_reward


@dataclass(frozen=True)
class ZooEntry:
    """One published reward, as the package adapts it.

    Attributes:
        name: its registered name (``rewards=[name]``).
        citation: authors, title, venue and year of the paper that proposes it.
        identifier: the paper's DOI or arXiv id.
        code: where the formula and its constants were read (``owner/repo:path`` at a commit).
        nodes: the nodes it applies to (``"body"``, ``"buoy"``); why not the others: ``adaptation``.
        adaptation: how the source's quantities map onto the nodes' step quantities, which
            variant and constants were taken and why, and where code and paper may differ.
    """

    name: str
    citation: str
    identifier: str
    code: str
    nodes: tuple[str, ...]
    adaptation: str


#: Every zoo reward, by registered name, in the order of the leaderboard.
ZOO: dict[str, ZooEntry] = {}


def zoo_reward(entry: ZooEntry, **register):
    """Register the decorated function as reward ``entry.name`` (``register``: the keywords of
    :func:`replicate.rewards.register_reward`) and list it in :data:`ZOO`."""

    def decorate(fn):
        register_reward(entry.name, node=entry.nodes[0] if len(entry.nodes) == 1 else None, **register)(fn)
        ZOO[entry.name] = entry
        return fn

    return decorate
