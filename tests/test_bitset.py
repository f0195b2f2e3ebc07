"""Packed bitsets against NumPy loops; the OR scatter under deliberately colliding indices."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.learn import bitset as bs


def np_or_scatter(table, idx, rows, active):
    """Reference: apply the writes one by one in a Python loop."""
    out = np.array(table, np.uint32)
    for b in range(len(idx)):
        if active[b]:
            out[idx[b]] |= rows[b]
    return out


@pytest.mark.parametrize("n", [1, 31, 32, 33, 70, 256])
def test_pack_unpack_roundtrip_and_numpy_reference(n):
    rng = np.random.default_rng(n)
    bits = rng.random((5, n)) < 0.4
    words = bs.pack(bits)
    assert words.shape == (5, bs.n_words(n)) and words.dtype == jnp.uint32
    np.testing.assert_array_equal(np.asarray(words), bs.np_pack(bits))
    np.testing.assert_array_equal(np.asarray(bs.unpack(words, n)), bits)
    # Padding bits of the last word stay zero.
    assert np.all(np.asarray(bs.unpack(words, bs.n_words(n) * 32))[:, n:] == 0)


def test_popcount_and_set_operations_match_python_sets():
    rng = np.random.default_rng(1)
    n = 100
    a = rng.random((7, n)) < 0.3
    b = rng.random((7, n)) < 0.3
    wa, wb = bs.pack(a), bs.pack(b)
    np.testing.assert_array_equal(np.asarray(bs.popcount(wa)), a.sum(-1))
    per_word = [[bin(int(w)).count("1") for w in row] for row in np.asarray(wa)]
    np.testing.assert_array_equal(np.asarray(bs.popcount_words(wa)), per_word)
    np.testing.assert_array_equal(np.asarray(bs.unpack(bs.intersect(wa, wb), n)), a & b)
    np.testing.assert_array_equal(np.asarray(bs.unpack(bs.union(wa, wb), n)), a | b)
    np.testing.assert_array_equal(np.asarray(bs.unpack(bs.difference(wa, wb), n)), a & ~b)
    np.testing.assert_array_equal(np.asarray(bs.intersects(wa, wb)), (a & b).any(-1))
    np.testing.assert_array_equal(np.asarray(bs.any_bits(wa)), a.any(-1))
    np.testing.assert_array_equal(np.asarray(bs.is_subset(bs.intersect(wa, wb), wa)), True)
    np.testing.assert_array_equal(np.asarray(bs.is_subset(wa, wb)), ~(a & ~b).any(-1))
    np.testing.assert_array_equal(np.asarray(bs.unpack(bs.union_reduce(wa, 0), n)), a.any(0))
    # Full word (all 32 bits) counts 32: population_count must treat uint32 as unsigned.
    assert int(bs.popcount(jnp.array([0xFFFFFFFF], jnp.uint32))) == 32


def test_singleton():
    n = 70
    idx = jnp.array([0, 31, 32, 69, -1, 70])
    got = np.asarray(bs.unpack(bs.singleton(idx, n), n))
    want = np.zeros((6, n), bool)
    for r, i in enumerate([0, 31, 32, 69]):
        want[r, i] = True  # out-of-range indices (-1, 70) give the empty set
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("impl", [bs.or_scatter, bs.or_scatter_dense])
def test_or_scatter_with_colliding_indices(impl):
    rng = np.random.default_rng(7)
    n_rows, n_bits, batch = 12, 70, 200
    w = bs.n_words(n_bits)
    table = bs.np_pack(rng.random((n_rows, n_bits)) < 0.05)
    # Every write goes to one of 3 rows: ~67 collisions per row, and single-bit rows whose
    # max would differ from their OR.
    idx = rng.choice([2, 5, 11], size=batch)
    rows = bs.np_pack(rng.random((batch, n_bits)) < 0.03)
    active = rng.random(batch) < 0.7
    got = np.asarray(jax.jit(impl)(table, idx, rows, active))
    want = np_or_scatter(table, idx, rows, active)
    np.testing.assert_array_equal(got, want)
    # The inactive writes really were ignored, and .max would have been wrong here.
    assert not np.array_equal(want, np_or_scatter(table, idx, rows, np.ones(batch, bool)))
    maxed = np.asarray(jnp.asarray(table).at[idx].max(jnp.where(active[:, None], rows, 0)))
    assert not np.array_equal(maxed, want)
    assert got.shape == (n_rows, w)


def test_or_scatter_all_inactive_and_all_same_index():
    table = jnp.zeros((4, 1), jnp.uint32)
    rows = jnp.array([[1], [2], [4], [8]], jnp.uint32)
    scatter = jax.jit(bs.or_scatter)
    out = scatter(table, jnp.array([3, 3, 3, 3]), rows, jnp.ones(4, bool))
    np.testing.assert_array_equal(np.asarray(out)[:, 0], [0, 0, 0, 15])
    out = scatter(table, jnp.array([3, 3, 3, 3]), rows, jnp.zeros(4, bool))
    np.testing.assert_array_equal(np.asarray(out), 0)


def test_memory_formula():
    # 256 goal cells -> 8 words of 4 bytes per (cell, action).
    assert bs.nbytes(768, 5, 256) == 768 * 5 * 8 * 4


@pytest.mark.parametrize("n_bits", [5, 32, 70, 256])
def test_or_scatter_bits_equals_the_loop_under_collisions(n_bits):
    # Singleton rows (the M engine's goal writes): many writes of the same bit to the same
    # row, bits already in the table, bits outside 0..n_bits-1 and inactive writes.
    rng = np.random.default_rng(n_bits)
    n_rows, batch = 12, 400
    w = bs.n_words(n_bits)
    table = bs.np_pack(rng.random((n_rows, n_bits)) < 0.1)
    idx = rng.choice([0, 3, 11], size=batch)
    bit = rng.integers(-2, n_bits, batch)
    bit[::50] = 32 * w + 3  # past the last word: ignored
    active = rng.random(batch) < 0.8
    got = np.asarray(jax.jit(bs.or_scatter_bits)(table, idx, bit, active))
    rows = np.asarray(bs.singleton(jnp.asarray(bit), w * 32))  # empty where out of range
    want = np_or_scatter(table, idx, rows, active)
    np.testing.assert_array_equal(got, want)
    assert (np.bincount(idx * 1000 + np.clip(bit, 0, None))[idx * 1000] > 1).any()
