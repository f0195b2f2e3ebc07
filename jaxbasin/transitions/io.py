"""Transition tables on disk, with the settings that made them (docs/transitions.md).

A table folder holds

- ``table.npz``: the CSR arrays (``indptr``, ``keys``, ``counts``), the reverse index
  (``rev_rows``: rows in key order, so a query needs no sort) and the sizes;
- ``readout.npz`` (optional): the read-out slice (``axis_<name>`` arrays, ``slice_cells``
  (P,) the cell of each slice point, ``point_keys`` (P, A) the successor keys of each
  slice point's exact first decision by every action, ``reference`` (axes' shape) and
  ``cell_centres`` (S, d) for goals given as boxes);
- ``settings.json``: everything that made the table (system, grid, samples, seed, hold,
  outer limits, the default horizon, timings, memory).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from jaxbasin.transitions.reach import ReverseIndex
from jaxbasin.transitions.table import TransitionTable

TABLE_FILE = "table.npz"
READOUT_FILE = "readout.npz"
SETTINGS_FILE = "settings.json"


def save_table(folder, table: TransitionTable, settings: dict, readout: dict | None = None
               ) -> Path:
    """Write ``table`` with ``settings`` (JSON-able) and an optional ``readout`` dict
    (``axes``: {name: array}, ``slice_cells``, ``reference``, ``cell_centres``) to
    ``folder``; returns the folder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    graph = ReverseIndex(table)
    np.savez(folder / TABLE_FILE, indptr=table.indptr, keys=table.keys, counts=table.counts,
             rev_rows=graph.rows.astype(np.int32),
             sizes=np.asarray([table.n_cells, table.n_actions, table.n_goal, table.samples]))
    if readout is not None:
        arrays = {f"axis_{k}": np.asarray(v) for k, v in readout.get("axes", {}).items()}
        for name in ("slice_cells", "point_keys", "reference", "cell_centres"):
            if readout.get(name) is not None:
                arrays[name] = np.asarray(readout[name])
        np.savez(folder / READOUT_FILE, **arrays)
    (folder / SETTINGS_FILE).write_text(json.dumps(settings, indent=2, default=_jsonable))
    return folder


def _jsonable(value):
    if isinstance(value, np.integer | np.floating | np.bool_):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-serializable: {type(value).__name__}")


def load_table(folder) -> tuple[TransitionTable, dict, dict | None, ReverseIndex]:
    """(table, settings, readout or None, query index) from a folder ``save_table`` wrote.
    ValueError naming the folder if it holds no table."""
    folder = Path(folder)
    path = folder / TABLE_FILE
    if not path.is_file():
        raise ValueError(f"--from {folder}: no {TABLE_FILE} there (write one with "
                         "jaxbasin transitions SYSTEM --out DIR)")
    with np.load(path) as z:
        s, a, n_goal, samples = (int(v) for v in z["sizes"])
        table = TransitionTable(s, a, n_goal, samples, z["indptr"], z["keys"], z["counts"])
        rev = z["rev_rows"]
    settings = json.loads((folder / SETTINGS_FILE).read_text()) \
        if (folder / SETTINGS_FILE).is_file() else {}
    readout = None
    if (folder / READOUT_FILE).is_file():
        with np.load(folder / READOUT_FILE) as z:
            readout = {"axes": {k[5:]: z[k] for k in z.files if k.startswith("axis_")},
                       **{k: z[k] for k in z.files if not k.startswith("axis_")}}
    return table, settings, readout, ReverseIndex(table, rows=rev)
