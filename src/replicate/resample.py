"""Means of bootstrap resamples, compiled, to the bit of numpy's.

``scipy.stats.bootstrap`` with ``statistic=np.mean`` gathers ``x[idx]`` (``n_resamples`` x n
values, 40 MB at 5000 x 1000) and takes ``np.mean(..., axis=-1)``; most of a BCa interval's
time is that gather. :func:`resample_means` sums the same values without gathering them, in
the order numpy's pairwise summation adds them (``pairwise_sum`` in numpy's
``_core/src/umath/loops_utils.h.src``: runs of fewer than 8 added in turn, blocks of up to 128
in eight interleaved partial sums, longer runs split in two at a multiple of 8), then divides by
n as ``np.mean`` does. The sums are therefore np.mean's to the bit, which
``tests/test_stats.py`` checks against numpy and against whole ``scipy.stats.bootstrap`` calls
on samples of many sizes.

Without numba, or for a process's first small samples (:func:`replicate.compiled.pays`),
:mod:`replicate.stats` lets scipy draw and gather the resamples itself: the same numbers.
"""

from __future__ import annotations

import numpy as np

from replicate.compiled import njit

__all__ = ["resample_means"]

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
    (n_resamples, n), bit for bit, without the (n_resamples, n) gather."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 1 or idx.ndim != 2 or idx.shape[1] != x.size:
        raise ValueError(f"resample_means: x of shape {x.shape} and idx of shape {idx.shape} do not match")
    out = np.empty(idx.shape[0])
    _means(x, np.ascontiguousarray(idx), out)
    return out
