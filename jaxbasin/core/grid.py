"""Tensor grids of cells over a state space (thesis §5.1.1, §5.2.1; vibly-style grids).

A ``Grid`` holds per-dimension cell edges (uniform or non-uniform) and maps states to flat
cell indices. States outside the grid are assigned to the nearest boundary cell (the *clip*
rule): the systems' own terminal sets (falls, sinks) decide what is out of bounds, the grid
only has to give every state a cell. Grids are pytrees (their edges are leaves), so they can
be passed through ``jit`` and swept.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass


@pytree_dataclass
class Grid:
    """Cells given by edges: ``edges[i]`` has shape ``(n_i + 1,)``, strictly increasing."""

    edges: tuple

    def __post_init__(self):
        if len(self.edges) < 1:
            raise ValueError("a grid needs at least one dimension")
        for i, e in enumerate(self.edges):
            e = np.asarray(e)
            if e.ndim != 1 or e.shape[0] < 2:
                raise ValueError(f"edges[{i}] must hold at least 2 values, got shape {e.shape}")
            if not np.all(np.isfinite(e)) or not np.all(np.diff(e) > 0):
                raise ValueError(f"edges[{i}] must be finite and strictly increasing")

    @property
    def shape(self) -> tuple[int, ...]:
        """Cells per dimension."""
        return tuple(int(e.shape[0]) - 1 for e in self.edges)

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape)

    @property
    def ndim(self) -> int:
        return len(self.edges)

    def multi_index(self, x):
        """Per-dimension cell indices of state(s) ``x`` (..., d) -> (..., d) int32 (clipped)."""
        x = jnp.asarray(x)
        points = math.prod(x.shape[:-1])
        idx = []
        for i, e in enumerate(self.edges):
            inner = jnp.asarray(e)[1:-1].astype(x.dtype)
            # Count the interior edges at or below x: 0 .. n-1, i.e. clipped by construction.
            if points * inner.shape[0] <= _COMPARE_ALL_LIMIT:
                # every point against every edge: what the learning steps compile to
                idx.append(jnp.sum(x[..., i, None] >= inner, axis=-1).astype(jnp.int32))
            else:  # large read-outs: the same count by binary search, O(log n) per point
                idx.append(_count_at_or_below(x[..., i], inner))
        return jnp.stack(idx, axis=-1)

    def cell_index(self, x):
        """Flat (C-order) cell index of state(s) ``x`` (..., d) -> (...) int32."""
        m = self.multi_index(x)
        flat = m[..., 0]
        for i, n in enumerate(self.shape[1:], start=1):
            flat = flat * n + m[..., i]
        return flat

    def centres(self) -> np.ndarray:
        """Cell centres, shape (n_cells, d), in flat-index order (NumPy, not traced)."""
        mids = [0.5 * (np.asarray(e)[1:] + np.asarray(e)[:-1]) for e in self.edges]
        mesh = np.meshgrid(*mids, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=-1)

    def describe(self) -> dict:
        return {
            "shape": list(self.shape),
            "cells": self.n_cells,
            "edges": [np.asarray(e).tolist() for e in self.edges],
        }


#: Above this many point-edge pairs per axis (16 MB of booleans) ``multi_index`` counts by
#: binary search instead of comparing every point with every edge at once.
_COMPARE_ALL_LIMIT = 1 << 24


def _count_at_or_below(x, inner):
    """``sum(x[..., None] >= inner, -1)`` (int32) for increasing ``inner`` by binary search:
    the same ``>=`` comparisons, so NaN counts 0 and -0.0 equals 0.0 exactly as there."""
    n = int(inner.shape[0])
    count = jnp.zeros(x.shape, jnp.int32)
    step = 1 << max(n.bit_length() - 1, 0)
    while step and n:
        cand = count + step  # x >= inner[k] holds exactly for k < count (a true prefix)
        ok = (cand <= n) & (x >= inner[jnp.minimum(cand, n) - 1])
        count = jnp.where(ok, cand, count)
        step >>= 1
    return count


def cell_centres(low: float, high: float, n: int) -> np.ndarray:
    """Centres of ``n`` equal cells on [low, high] (rasters for reading and drawing basins)."""
    return low + (high - low) / n * (np.arange(n) + 0.5)


def uniform_grid(lows: Sequence[float], highs: Sequence[float], counts: Sequence[int]) -> Grid:
    """Uniform cells: ``counts[i]`` cells on ``[lows[i], highs[i]]``."""
    _check_counts(counts, len(lows), len(highs))
    return Grid(tuple(np.linspace(lo, hi, n + 1) for lo, hi, n in
                      zip(lows, highs, counts, strict=True)))


def graded_grid(half_widths: Sequence[float], counts: Sequence[int],
                grading: float = 1.5) -> Grid:
    """Symmetric cells on ``[-w, w]``, finer near 0: edges ``w sinh(k u) / sinh(k)`` for ``u``
    uniform on [-1, 1] (``k = grading``; the outermost cells are ``cosh(k)`` times wider than
    the central ones, 2.35 for k = 1.5).

    This is our reading of the thesis's "non-linear distribution, finer near collisions"
    (§5.2.1), which gives the ranges and counts but not the spacing: the compass walker's
    collisions happen at small angles and speeds."""
    _check_counts(counts, len(half_widths), len(half_widths))
    if not grading > 0:
        raise ValueError(f"grading must be > 0, got {grading}")
    edges = []
    for w, n in zip(half_widths, counts, strict=True):
        u = np.linspace(-1.0, 1.0, n + 1)
        edges.append(w * np.sinh(grading * u) / np.sinh(grading))
    return Grid(tuple(edges))






def _check_counts(counts, n_lows, n_highs):
    if not (len(counts) == n_lows == n_highs):
        raise ValueError(f"grid needs one count per dimension, got {len(counts)} counts for "
                         f"{n_lows} dimensions")
    for c in counts:
        if not isinstance(c, int | np.integer) or c < 1:
            raise ValueError(f"grid cell counts must be positive integers, got {list(counts)}")


