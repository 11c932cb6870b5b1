"""numpy's pairwise summation, compiled (replicate.pairwise): the same sums to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from replicate import compile_cost, compiled, pairwise

SIZES = [*range(1, 40), 63, 64, 65, 120, 127, 128, 129, 130, 136, 255, 256, 257, 263, 511, 513, 999, 1000, 1001, 4097]


@pytest.mark.parametrize("n", SIZES)
def test_resample_means_are_numpys_means_to_the_bit(n):
    """Every size exercises another split of numpy's pairwise summation (runs under 8, blocks up
    to 128, halves at a multiple of 8); values over twelve orders of magnitude make any other
    order of the additions show in the last bits."""
    rng = np.random.default_rng(n)
    x = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6, size=n)
    idx = rng.integers(0, n, (300, n))
    expected = np.mean(x[idx], axis=-1)
    for indices in (idx, idx.astype(np.uint32)):
        got = pairwise.resample_means(x, indices)
        assert np.array_equal(got.view(np.int64), expected.view(np.int64))


def test_resample_means_carry_non_finite_values_as_numpy_does():
    x = np.array([1.0, np.inf, -np.inf, np.nan, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    idx = np.random.default_rng(0).integers(0, x.size, (200, x.size))
    with np.errstate(invalid="ignore"):
        expected = np.mean(x[idx], axis=-1)
    got = pairwise.resample_means(x, idx)
    assert np.array_equal(np.isnan(got), np.isnan(expected))
    assert np.array_equal(got[~np.isnan(got)], expected[~np.isnan(expected)])


@pytest.mark.parametrize("m", [1, 5, 8, 9, 127, 128, 129, 300, 1008, 2017])
def test_masked_row_sums_are_numpys_to_the_bit(m, monkeypatch):
    """Negative values (x * 0.0 is -0.0), values over twelve orders of magnitude, a label
    that never occurs and one out of range, on both paths."""
    rng = np.random.default_rng(m)
    values = rng.normal(size=(40, m)) * 10.0 ** rng.uniform(-6, 6, size=(40, m))
    labels = rng.integers(-1, 4, size=(40, m)).astype(np.int8)  # labels 0-3 of 5; -1 is none
    n_labels = 5
    expected = [(values * (labels == k)).sum(axis=1) for k in range(n_labels)]
    counts = [(labels == k).sum(axis=1) for k in range(n_labels)]
    for warm, available in ((True, True), (False, False)):  # compiled; as without numba
        monkeypatch.setattr(compile_cost, "_warm", warm)
        monkeypatch.setattr(compiled, "AVAILABLE", available)
        sums, got_counts = pairwise.masked_row_sums(values, labels, n_labels)
        for k in range(n_labels):
            assert np.array_equal(sums[:, k].view(np.int64), expected[k].view(np.int64))
            np.testing.assert_array_equal(got_counts[:, k], counts[k])


def test_the_consumption_table_is_the_same_on_both_paths(monkeypatch):
    from replicate.agent import QLearning
    from replicate.engine import simulate
    from replicate.experiments.body import consumption_by_activity
    from replicate.models.body_node import BodyNode

    node = BodyNode(capacity_mah=20.0)  # the battery runs short: sparse logs differ from the actions'
    sim = simulate(node, ["R1", "R3", "R5"], QLearning(), seed=2, n_seeds=30, engine="compiled")
    tables = []
    for warm, available in ((True, True), (False, False)):
        monkeypatch.setattr(compile_cost, "_warm", warm)
        monkeypatch.setattr(compiled, "AVAILABLE", available)
        tables.append(consumption_by_activity(node, sim, None).to_csv())
    assert tables[0] == tables[1]
