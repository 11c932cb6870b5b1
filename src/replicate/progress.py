"""Progress bars for long runs, off unless switched on (the command line switches them on when
standard error is a terminal, or with ``progress=true``)."""

from __future__ import annotations

from contextlib import contextmanager

_enabled = False


@contextmanager
def enabled(on: bool = True):
    """Show progress bars inside this block."""
    global _enabled
    before, _enabled = _enabled, bool(on)
    try:
        yield
    finally:
        _enabled = before


def iterate(iterable, desc: str, total: int | None = None):
    """``iterable``, wrapped in a tqdm bar when progress is on."""
    if not _enabled:
        return iterable
    from tqdm.auto import tqdm

    return tqdm(iterable, desc=desc, total=total, leave=False, mininterval=0.5)
