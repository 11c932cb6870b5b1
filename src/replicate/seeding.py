"""All randomness flows from one integer seed split with :class:`numpy.random.SeedSequence`.

Run ``i`` of an experiment with seed ``seed`` uses ``SeedSequence(seed, spawn_key=(i, k))``
for stream ``k``; this is what ``SeedSequence(seed).spawn(n)[i].spawn(...)`` would give, but
does not depend on ``n``. So a run's numbers do not depend on how many runs share its batch.
"""

from __future__ import annotations

import numpy as np

#: Stream indices: the environment (activity, motion, weather) and the agent's exploration.
ENVIRONMENT, EXPLORATION = 0, 1


def stream(seed: int, run: int, kind: int) -> np.random.Generator:
    """The generator of stream ``kind`` (ENVIRONMENT or EXPLORATION) of run ``run``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, kind)))


def run_indices(runs, fix_environment: bool) -> tuple[np.ndarray, np.ndarray]:
    """Which run index each run takes its environment and exploration streams from.

    Args:
        runs: the run indices, shape (R,).
        fix_environment: every run sees the environment of run 0 (the same activity schedule
            or weather) while its exploration still varies.
    """
    runs = np.asarray(runs, dtype=np.int64)
    return (np.zeros_like(runs) if fix_environment else runs), runs
