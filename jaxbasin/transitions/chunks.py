"""A transition table built in cell ranges and merged (docs/cluster.md): the ranges are
independent tasks (``jaxbasin.cluster``), so a table too large or too slow for one
machine, e.g. the compass walker's 48 × 48 × 34 × 34 grid, spreads over a cluster.

Every range starts at a multiple of ``table.chunk_cells`` cells, so its sampling makes the
very compiled calls (same cell ids, same padding) the one-shot ``build_table`` makes, and
each (cell, action) row is compressed on its own: ``merge_parts`` of the ranges' CSR parts
is the one-shot table, bit for bit (``indptr``, ``keys``, ``counts``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jaxbasin.transitions.table import (
    TransitionTable,
    chunk_cells,
    compress,
    sample_keys,
)

#: The file a range task writes into its result folder.
PART_FILE = "part.npz"


@dataclass(frozen=True)
class TablePart:
    """The CSR rows of cells ``lo .. hi - 1``: ``indptr`` ((hi - lo)·A + 1,) int64 from 0,
    ``keys`` (E,) int32, ``counts`` (E,) uint16 (``TransitionTable``'s layout)."""

    lo: int
    hi: int
    indptr: np.ndarray
    keys: np.ndarray
    counts: np.ndarray


def cell_ranges(n_cells: int, step: int, parts: int) -> list[tuple[int, int]]:
    """About ``parts`` ranges (lo, hi) covering cells 0 .. n_cells - 1, each starting at a
    multiple of ``step`` (the cells of one compiled call, ``table.chunk_cells``); fewer
    when there are fewer than ``parts`` calls."""
    if not isinstance(parts, int) or isinstance(parts, bool) or parts < 1:
        raise ValueError(f"parts (--chunks) must be a positive integer, got {parts!r}")
    calls = math.ceil(n_cells / step)
    per = math.ceil(calls / min(parts, calls))
    return [(lo * step, min((lo + per) * step, n_cells)) for lo in range(0, calls, per)]


def range_part(task, cells, samples: int, seed: int, lo: int, hi: int, hold: int = 1,
               chunk_decisions: int = 1 << 18) -> TablePart:
    """The rows of cells ``lo .. hi - 1`` (``lo`` a multiple of ``chunk_cells``): K =
    ``samples`` points per cell, one decision (``hold``) per action (``sample_keys``)."""
    step = chunk_cells(task, samples, chunk_decisions)
    if lo % step:
        raise ValueError(f"a range must start at a multiple of {step} cells (one compiled "
                         f"call), got {lo}")
    raw = sample_keys(task, cells, samples, seed, chunk_decisions, hold, lo, hi)
    part = compress(raw, task.n_cells, 1, samples)
    return TablePart(lo, hi, part.indptr, part.keys, part.counts)


def save_part(folder, part: TablePart) -> Path:
    """Write ``part`` to ``folder/part.npz``; returns the path."""
    path = Path(folder) / PART_FILE
    np.savez(path, lo=part.lo, hi=part.hi, indptr=part.indptr, keys=part.keys,
             counts=part.counts)
    return path


def load_part(folder) -> TablePart:
    """The part ``save_part`` wrote into ``folder``."""
    with np.load(Path(folder) / PART_FILE) as z:
        return TablePart(int(z["lo"]), int(z["hi"]), z["indptr"], z["keys"], z["counts"])


def merge_parts(parts, n_cells: int, n_actions: int, n_goal: int, samples: int,
                seconds: float = 0.0, info: dict | None = None) -> TransitionTable:
    """The table of the parts (cell ranges covering 0 .. n_cells - 1 once, any order):
    their rows one after the other (ValueError for a gap or an overlap)."""
    parts = sorted(parts, key=lambda p: p.lo)
    at = 0
    for p in parts:
        if p.lo != at or p.indptr.shape != ((p.hi - p.lo) * n_actions + 1,):
            raise ValueError(f"parts must cover cells 0..{n_cells - 1} once in whole rows; "
                             f"got a part of cells {p.lo}..{p.hi - 1} after cell {at - 1}")
        at = p.hi
    if at != n_cells:
        raise ValueError(f"parts cover cells 0..{at - 1}, the table has {n_cells}")
    sizes = np.cumsum([0] + [int(p.keys.size) for p in parts])
    indptr = np.concatenate([np.zeros(1, np.int64)] + [
        p.indptr[1:].astype(np.int64) + off for p, off in zip(parts, sizes[:-1], strict=True)])
    keys = np.concatenate([p.keys for p in parts]).astype(np.int32, copy=False)
    counts = np.concatenate([p.counts for p in parts]).astype(np.uint16, copy=False)
    return TransitionTable(n_cells, n_actions, n_goal, samples, indptr, keys, counts,
                           seconds, info or {})


__all__ = ["PART_FILE", "TablePart", "cell_ranges", "load_part", "merge_parts",
           "range_part", "save_part"]
