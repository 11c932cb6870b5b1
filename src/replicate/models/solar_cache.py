"""The on-disk cache of clear-sky traces: each scenario computed once, checked on every read.

:func:`cached_clear_sky_trace` stores :func:`replicate.models.solar_trace.clear_sky_trace`'s
arrays under a key made from its (normalised) arguments, beside a sidecar naming them and
pvlib's version, and reuses a stored trace only when both agree with the request.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from replicate.models import solar_trace
from replicate.outputs import atomic_write_bytes

#: Bump when the content of a cached trace changes for the same kwargs.
CACHE_FORMAT = 1

_READ_ONLY = contextvars.ContextVar("solar_cache_read_only", default=False)


@contextlib.contextmanager
def read_only():
    """Within this context :func:`cached_clear_sky_trace` reads a stored trace but writes
    nothing: a missing one is computed and not stored (the preflight checks of a run estimate
    its memory from the trace before anything may be written)."""
    token = _READ_ONLY.set(True)
    try:
        yield
    finally:
        _READ_ONLY.reset(token)


def cache_key(**kwargs) -> str:
    """First 16 hex digits of the SHA-256 of the canonical JSON of the (normalised) kwargs."""
    text = json.dumps(solar_trace.validate_trace_args(**kwargs), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _load_cached(npz_path: Path, json_path: Path, meta: dict, n: int):
    """The cached trace if both files exist, agree with ``meta`` and hold (n,) arrays, else None."""
    try:
        if json.loads(json_path.read_text(encoding="utf-8")) != meta:
            return None
        with np.load(npz_path, allow_pickle=False) as data:
            # the npz's own copy of the metadata must match too: an npz from another pvlib
            # version beside a fresh sidecar is not taken
            if json.loads(str(data["meta_json"])) != meta:
                return None
            trace = {k: np.array(data[k]) for k in solar_trace.TRACE_KEYS}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None  # missing, truncated or corrupted: recompute
    return trace if all(v.shape == (n,) for v in trace.values()) else None


def cached_clear_sky_trace(cache_dir, **kwargs) -> dict[str, np.ndarray]:
    """:func:`~replicate.models.solar_trace.clear_sky_trace` computed once per scenario and stored under ``cache_dir``.

    Files: ``<key>.npz`` (the arrays plus a copy of the metadata) and ``<key>.json`` (the
    sidecar: the full, normalised kwargs, the pvlib version and a format number), where
    ``key`` is :func:`cache_key`. A cached trace is reused only if the sidecar and the npz's
    metadata both equal the request and the arrays have the right shape; otherwise it is
    recomputed and rewritten atomically.

    Args:
        cache_dir: directory, created if missing (e.g. ``data/cache/solar``).
        **kwargs: the arguments of :func:`~replicate.models.solar_trace.clear_sky_trace`.

    Returns:
        The trace dict, as :func:`~replicate.models.solar_trace.clear_sky_trace`.
    """
    from importlib.metadata import version  # the installed version, without importing pvlib

    canonical = solar_trace.validate_trace_args(**kwargs)
    meta = {"kwargs": canonical, "pvlib_version": version("pvlib"), "format": CACHE_FORMAT}
    cache_dir, key = Path(cache_dir), cache_key(**canonical)  # canonical kwargs are their own canonical form
    npz_path, json_path = cache_dir / f"{key}.npz", cache_dir / f"{key}.json"
    trace = _load_cached(npz_path, json_path, meta, canonical["days"] * 1440 // canonical["step_min"])
    if trace is not None:
        return trace
    trace = solar_trace.clear_sky_trace(**canonical)
    if _READ_ONLY.get():
        return trace
    cache_dir.mkdir(parents=True, exist_ok=True)
    meta_json = json.dumps(meta, sort_keys=True)
    buffer = io.BytesIO()
    np.savez(buffer, meta_json=np.array(meta_json), **trace)
    # the npz first, then the sidecar: a crash in between leaves a sidecar that does not match
    # the npz's own metadata (or none), which the next call treats as a miss
    # each through a temporary beside it: readers see the old file or the new one (a torn one
    # after a crash fails the checks on read and is recomputed)
    atomic_write_bytes(npz_path, buffer.getvalue())
    atomic_write_bytes(json_path, meta_json.encode("utf-8"))
    return trace
