"""When the compiled paths pay for loading numba, decided without importing it.

numba's one-time cost in a process (importing it, starting its compiler's target and loading
the first kernels from the on-disk cache) is about 1.5 s on the 2-core machine of
environment.md; a kernel loaded, the next ones cost little. Small work goes to the numpy
reference until the work sent there adds up to that cost (:func:`pays`). This module imports
neither numba nor :mod:`replicate.compiled` until then, so a small run (a check, a test, a
notebook's few seeds) never pays numba's import either.
"""

from __future__ import annotations

#: Whether this process takes the compiled paths from now on (:func:`pays` has said so once:
#: the work sent to numpy has paid for numba's load; or :func:`warm_up`).
_warm = False
#: The work done on numpy instead so far in this process, in units of what pays for that cost.
_rented = 0.0


def pays(work: float, worth: float) -> bool:
    """Whether to run a kernel on ``work`` (the caller's units), ``worth`` of which save more
    than numba's one-time cost over the numpy code. Small work goes to numpy until the work
    sent there adds up to that cost, then everything is compiled (as renting until the rent
    paid equals the price: never more than twice the best choice made knowing the future);
    always compiled once a kernel has run, never without numba. Both give the same numbers,
    so only the time differs."""
    global _warm, _rented
    if not _warm:
        _rented += work / worth
        _warm = _rented >= 1.0
    return _warm and available()


def warm_up() -> None:
    """Take the compiled paths from now on in this process, whatever the work (the main job's
    workers, which run every experiment; an explicit ``engine="compiled"``)."""
    global _warm
    _warm = True


def available() -> bool:
    """Whether numba works here (imports it and :mod:`replicate.compiled`, once)."""
    from replicate import compiled

    return compiled.AVAILABLE
