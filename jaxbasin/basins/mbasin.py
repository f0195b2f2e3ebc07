"""Basins read from M-tables (thesis §6.1.2, Fig. 6.13; docs/mtables.md).

For a goal subset R (a packed bitset over the subtask's goal cells),

    B(R) = {s : some a has M(s, a) ∩ R ≠ ∅}

the cells from which some controller reaches R. With R = all goal cells this is the
subtask's basin B; with a reduced goal G^red it is the reduced basin B^red. All functions are
pure bitset arithmetic (``jaxbasin.learn.bitset``) and work under ``jit``.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxbasin.learn import bitset


def full_region(n_goal: int):
    """All ``n_goal`` goal cells as a bitset (n_words,)."""
    return bitset.pack(jnp.ones((n_goal,), bool))


def basin(m, region):
    """B(R): (n_cells,) bool for an M-table (n_cells, n_actions, W) and R (W,)."""
    return jnp.any(bitset.intersects(m, region), axis=-1)


def mtable_basin_size(m, region, cells=None) -> int:
    """|B(R)|, counted over the cells where the bool mask ``cells`` holds (all if None)."""
    b = basin(m, region)
    if cells is not None:
        b = b & jnp.asarray(cells, bool)
    return int(jnp.sum(b))


def reached_goals(m, cells=None):
    """Goal cells that appear in M at all (over the cells where ``cells`` holds): the
    learned goal region G, a bitset (W,)."""
    m = jnp.asarray(m, jnp.uint32)
    if cells is not None:
        m = jnp.where(jnp.asarray(cells, bool)[:, None, None], m, jnp.uint32(0))
    return bitset.union_reduce(bitset.union_reduce(m, axis=1), axis=0)


def region_from_mask(mask):
    """A bool mask over goal cells (N,) as a bitset (n_words(N),)."""
    return bitset.pack(jnp.asarray(mask, bool))


def region_size(region) -> int:
    """Number of goal cells in R."""
    return int(bitset.popcount(region))
