"""Sums in numpy's order, compiled: bootstrap resample means and per-label row sums, to the bit.

numpy adds the values of a reduction by pairwise summation (``pairwise_sum`` in numpy's
``_core/src/umath/loops_utils.h.src``: runs of fewer than 8 added in turn, blocks of up to 128
in eight interleaved partial sums, longer runs split in two at a multiple of 8), and a
reduction starts from the identity 0.0. The kernels here add the same values in that order,
so their sums are numpy's to the bit (``tests/test_stats.py``), without the arrays numpy would
build first. The kernels are in :mod:`replicate.compiled` (``pairwise_*``), so this module
imports numba only when a sum is compiled:

* :func:`resample_means` is ``np.mean(x[idx], axis=-1)``: ``scipy.stats.bootstrap`` with
  ``statistic=np.mean`` gathers ``x[idx]`` (``n_resamples`` x n values, 40 MB at 5000 x 1000),
  most of a BCa interval's time;
* :func:`masked_row_sums` is ``(values * (labels == k)).sum(axis=1)`` for every label k: the
  body node's consumption per activity of the wearer (:mod:`replicate.experiments.body`).

Without numba, or for small work until it adds up (:func:`replicate.compile_cost.pays`), the
callers compute the same numbers with numpy (and :mod:`replicate.stats` lets scipy draw and
gather the resamples itself).
"""

from __future__ import annotations

import numpy as np

__all__ = ["masked_row_sums", "resample_means"]


def resample_means(x: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``np.mean(x[idx], axis=-1)`` for a 1-D float64 ``x`` and resample indices ``idx``
    (n_resamples, n), bit for bit, without the (n_resamples, n) gather (other dtypes of ``x``
    are summed as float64, which numpy would not do)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 1 or idx.ndim != 2 or idx.shape[1] != x.size:
        raise ValueError(f"resample_means: x of shape {x.shape} and idx of shape {idx.shape} do not match")
    from replicate import compiled

    out = np.empty(idx.shape[0])
    compiled.pairwise_means(x, np.ascontiguousarray(idx), out)
    return out


#: values x labels from which :func:`masked_row_sums` is worth loading numba for (about 1.5 s;
#: numpy takes about 4.6 ns a value and label, the kernel 1.5 ns).
MASKED_MIN_WORK = 500_000_000


def masked_row_sums(values: np.ndarray, labels: np.ndarray, n_labels: int) -> tuple[np.ndarray, np.ndarray]:
    """``(values * (labels == k)).sum(axis=1)`` and ``(labels == k).sum(axis=1)`` for k = 0 ..
    n_labels - 1, as (rows, n_labels) arrays, for float64 ``values`` and integer ``labels`` of
    one shape (rows, m): compiled where it pays (:func:`replicate.compile_cost.pays`), else that
    numpy expression; the same numbers bit for bit for C-ordered (row-major) float64 values, as
    the callers pass (numpy sums a Fortran-ordered array's rows in another order)."""
    from replicate import compile_cost

    values = np.ascontiguousarray(values, dtype=np.float64)
    labels = np.ascontiguousarray(labels)
    if n_labels < 1:
        raise ValueError(f"masked_row_sums: n_labels={n_labels}, at least 1")
    if values.ndim != 2 or labels.shape != values.shape or labels.dtype.kind not in "iu":
        raise ValueError(
            f"masked_row_sums: values {values.shape} and integer labels {labels.shape} ({labels.dtype}) must match"
        )
    if not compile_cost.pays(values.size * n_labels, MASKED_MIN_WORK):
        masks = [labels == k for k in range(n_labels)]
        sums = np.stack([(values * mask).sum(axis=1) for mask in masks], axis=1)
        return sums, np.stack([m.sum(axis=1) for m in masks], axis=1)
    from replicate import compiled

    sums = np.empty((values.shape[0], n_labels))
    counts = np.empty((values.shape[0], n_labels), dtype=np.int64)
    compiled.pairwise_masked_sums(values, labels, n_labels, sums, counts)
    return sums, counts
