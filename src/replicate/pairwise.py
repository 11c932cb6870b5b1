"""Sums in numpy's order, compiled: bootstrap resample means and per-label row sums, to the bit.

numpy adds the values of a reduction by pairwise summation (``pairwise_sum`` in numpy's
``_core/src/umath/loops_utils.h.src``: runs of fewer than 8 added in turn, blocks of up to 128
in eight interleaved partial sums, longer runs split in two at a multiple of 8), and a
reduction starts from the identity 0.0. The kernels here add the same values in that order,
so their sums are numpy's to the bit (``tests/test_stats.py``), without the arrays numpy would
build first:

* :func:`resample_means` is ``np.mean(x[idx], axis=-1)``: ``scipy.stats.bootstrap`` with
  ``statistic=np.mean`` gathers ``x[idx]`` (``n_resamples`` x n values, 40 MB at 5000 x 1000),
  most of a BCa interval's time;
* :func:`masked_row_sums` is ``(values * (labels == k)).sum(axis=1)`` for every label k: the
  body node's consumption per activity of the wearer (:mod:`replicate.experiments.body`).

Without numba, or for small work until it adds up (:func:`replicate.compiled.pays`), the
callers compute the same numbers with numpy (and :mod:`replicate.stats` lets scipy draw and
gather the resamples itself).
"""

from __future__ import annotations

import numpy as np

from replicate.compiled import njit

__all__ = ["masked_row_sums", "resample_means"]

#: numpy's PW_BLOCKSIZE: the longest run summed without splitting.
_BLOCK = 128


@njit(cache=True)
def _block(x, row, start, n):
    """sum(x[row[start:start + n]]) for n <= 128, as numpy's pairwise summation adds it."""
    if n < 8:
        res = 0.0
        for i in range(start, start + n):
            res += x[row[i]]
        return res
    r0 = x[row[start]]
    r1 = x[row[start + 1]]
    r2 = x[row[start + 2]]
    r3 = x[row[start + 3]]
    r4 = x[row[start + 4]]
    r5 = x[row[start + 5]]
    r6 = x[row[start + 6]]
    r7 = x[row[start + 7]]
    i = start + 8
    end = start + n - n % 8
    while i < end:
        r0 += x[row[i]]
        r1 += x[row[i + 1]]
        r2 += x[row[i + 2]]
        r3 += x[row[i + 3]]
        r4 += x[row[i + 4]]
        r5 += x[row[i + 5]]
        r6 += x[row[i + 6]]
        r7 += x[row[i + 7]]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < start + n:
        res += x[row[i]]
        i += 1
    return res


@njit(cache=True)
def _pairwise(x, row, n, f_start, f_n, f_stage, f_left):
    """sum(x[row[:n]]) as numpy's pairwise summation adds it: a run longer than 128 is the sum
    of its two halves, split at a multiple of 8. The recursion is walked with an explicit stack
    (``f_*``, frames of (start, length, stage, left half's sum)): numba's cache does not keep
    recursive functions (numba issue 6061)."""
    depth = 0
    f_start[0], f_n[0], f_stage[0] = 0, n, 0
    value = 0.0
    while depth >= 0:
        if f_n[depth] <= _BLOCK:  # a leaf: its sum goes to the frame below
            value = _block(x, row, f_start[depth], f_n[depth])
            depth -= 1
        elif f_stage[depth] == 0:  # sum the first half
            f_stage[depth] = 1
            half = f_n[depth] // 2
            half -= half % 8
            f_start[depth + 1], f_n[depth + 1], f_stage[depth + 1] = f_start[depth], half, 0
            depth += 1
            continue
        elif f_stage[depth] == 1:  # first half summed (in value): sum the second
            f_left[depth] = value
            f_stage[depth] = 2
            half = f_n[depth] // 2
            half -= half % 8
            f_start[depth + 1], f_n[depth + 1], f_stage[depth + 1] = f_start[depth] + half, f_n[depth] - half, 0
            depth += 1
            continue
        else:  # both halves summed
            value = f_left[depth] + value
            depth -= 1
    return value


@njit(cache=True)
def _means(x, idx, out):
    n_resamples, n = idx.shape
    # frames of the pairwise walk: the depth is at most log2(n / 128) + 2
    f_start = np.empty(64, np.int64)
    f_n = np.empty(64, np.int64)
    f_stage = np.empty(64, np.int64)
    f_left = np.empty(64)
    for b in range(n_resamples):
        # np.add.reduce starts from the identity 0.0; np.mean then divides by n
        out[b] = (0.0 + _pairwise(x, idx[b], n, f_start, f_n, f_stage, f_left)) / n


def resample_means(x: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``np.mean(x[idx], axis=-1)`` for a 1-D float64 ``x`` and resample indices ``idx``
    (n_resamples, n), bit for bit, without the (n_resamples, n) gather (other dtypes of ``x``
    are summed as float64, which numpy would not do)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 1 or idx.ndim != 2 or idx.shape[1] != x.size:
        raise ValueError(f"resample_means: x of shape {x.shape} and idx of shape {idx.shape} do not match")
    out = np.empty(idx.shape[0])
    _means(x, np.ascontiguousarray(idx), out)
    return out


@njit(cache=True)
def _masked(values, labels, n_labels, sums, counts):
    n_rows, m = values.shape
    identity = np.arange(m).astype(np.uint32)
    row = np.empty(m)
    f_start = np.empty(64, np.int64)
    f_n = np.empty(64, np.int64)
    f_stage = np.empty(64, np.int64)
    f_left = np.empty(64)
    for r in range(n_rows):
        for k in range(n_labels):
            count = 0
            for j in range(m):
                # numpy's values * mask: the bool as 1.0 or 0.0, so -x * 0.0 is -0.0, nan * 0.0 nan
                hit = labels[r, j] == k
                row[j] = values[r, j] * (1.0 if hit else 0.0)
                count += hit
            sums[r, k] = 0.0 + _pairwise(row, identity, m, f_start, f_n, f_stage, f_left)
            counts[r, k] = count


#: values x labels from which :func:`masked_row_sums` is worth loading numba for (about 1.5 s;
#: numpy takes about 4.6 ns a value and label, the kernel 1.5 ns).
MASKED_MIN_WORK = 500_000_000


def masked_row_sums(values: np.ndarray, labels: np.ndarray, n_labels: int) -> tuple[np.ndarray, np.ndarray]:
    """``(values * (labels == k)).sum(axis=1)`` and ``(labels == k).sum(axis=1)`` for k = 0 ..
    n_labels - 1, as (rows, n_labels) arrays, for float64 ``values`` and integer ``labels`` of
    one shape (rows, m): compiled where it pays (:func:`replicate.compiled.pays`), else that
    numpy expression; the same numbers bit for bit for C-ordered (row-major) float64 values, as
    the callers pass (numpy sums a Fortran-ordered array's rows in another order)."""
    from replicate import compiled

    values = np.ascontiguousarray(values, dtype=np.float64)
    labels = np.ascontiguousarray(labels)
    if n_labels < 1:
        raise ValueError(f"masked_row_sums: n_labels={n_labels}, at least 1")
    if values.ndim != 2 or labels.shape != values.shape or labels.dtype.kind not in "iu":
        raise ValueError(
            f"masked_row_sums: values {values.shape} and integer labels {labels.shape} ({labels.dtype}) must match"
        )
    if not compiled.pays(values.size * n_labels, MASKED_MIN_WORK):
        masks = [labels == k for k in range(n_labels)]
        sums = np.stack([(values * mask).sum(axis=1) for mask in masks], axis=1)
        return sums.reshape(values.shape[0], n_labels), np.stack([m.sum(axis=1) for m in masks], axis=1)
    sums = np.empty((values.shape[0], n_labels))
    counts = np.empty((values.shape[0], n_labels), dtype=np.int64)
    _masked(values, labels, n_labels, sums, counts)
    return sums, counts
