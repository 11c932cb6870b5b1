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


_LAST_ENVIRONMENT: dict = {}  # (node, seed, env_runs) -> the environment sampled last
_KEEP_BYTES = 64 * 2**20


def sampled_environment(node, seed: int, env_runs):
    """``node.sample_environment(seed, env_runs)``, the same object again when asked twice in a
    row (the cases of a sensitivity study rerun one node with other rewards or agents). Only
    an environment of at most 64 MiB is kept, and only for a hashable node; nothing writes
    into an environment."""
    env_runs = np.asarray(env_runs, dtype=np.int64)
    key = (node, int(seed), env_runs.tobytes())
    try:
        found = _LAST_ENVIRONMENT.get(key)
    except TypeError:  # a node that is not hashable: sampled each time
        return node.sample_environment(seed, env_runs)
    if found is not None:
        return found
    env = node.sample_environment(seed, env_runs)
    _LAST_ENVIRONMENT.clear()
    if environment_nbytes(env) <= _KEEP_BYTES:
        _LAST_ENVIRONMENT[key] = env
    return env


def environment_nbytes(env) -> int:
    """Bytes of an environment's arrays; a view (e.g. the body node's trimmed repeats) keeps
    its whole base alive."""
    arrays = [v for v in vars(env).values() if isinstance(v, np.ndarray)]
    return sum((a.base if isinstance(a.base, np.ndarray) else a).nbytes for a in arrays)
