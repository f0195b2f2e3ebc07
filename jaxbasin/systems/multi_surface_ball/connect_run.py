"""``jaxbasin connect`` as an experiment: M-tables of the multi-surface ball's subtasks,
learned once per parameter set and cached, and the connectivity verdict of a sequence
(thesis §6.1–6.2, Algorithms 6.1/6.2; docs/mtables.md, docs/multi_surface_ball.md).

The cache: one folder per parameter set under ``out``, named by a hash of the parameters
(``cache_params``: the setup, the jaxbasin version and the M engine's revision), with
``params.json`` and one ``M{i}-{j}.npz`` per subtask, so that checking another sequence
with the same parameters needs no new simulation.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

import jaxbasin
from jaxbasin.core.jsonio import dumps, read_json
from jaxbasin.learn import bitset
from jaxbasin.learn.mtable import REVISION
from jaxbasin.problems.checks import prepare_out
from jaxbasin.systems.bouncing_ball.exact import bouncing_ball_basins

from .connect import (
    connect,
    learn_subtask,
    mtable_bytes,
    parse_sequence,
)
from .figures import switch_basins_xdx


def cache_params(setup) -> dict:
    """What names a cache folder: the setup's parameters, the jaxbasin version and the M
    engine's revision (``mtable.REVISION``: its episodes' random numbers), so that tables
    learned by other code are not reused."""
    return {**setup.as_dict(), "jaxbasin": jaxbasin.__version__, "m_engine": REVISION}


def cache_dir(out, setup) -> Path:
    params = json.dumps(cache_params(setup), sort_keys=True)
    return Path(out) / hashlib.sha1(params.encode()).hexdigest()[:12]


def load_or_learn(setup, pairs, out, log=None) -> tuple[dict, dict]:
    """Tables for ``pairs`` (0-based) from the cache, learning (and storing) missing ones.
    Returns (tables, info per pair: source and timings)."""
    prepare_out(out)
    folder = cache_dir(out, setup)
    folder.mkdir(parents=True, exist_ok=True)
    params = cache_params(setup)
    meta = folder / "params.json"
    if meta.exists() and read_json(meta, "connect cache file") != json.loads(dumps(params)):
        raise ValueError(f"cache {folder} holds other parameters ({meta}); remove it or use "
                         "another --out")
    if not meta.exists():
        meta.write_text(dumps(params))
    tables, info = {}, {}
    for i, j in dict.fromkeys(pairs):
        path = folder / f"M{i + 1}-{j + 1}.npz"
        if path.exists():
            task = setup.task(i, j)
            expected = (task.n_cells, task.n_actions, bitset.n_words(task.n_goal))
            tables[(i, j)] = _read_table(path, expected)
            info[(i, j)] = {"source": "cache"}
            continue
        if log:
            log(f"learning M{i + 1}->{j + 1}: {setup.episodes:,} episodes ...")
        res = learn_subtask(setup, i, j)
        tmp = folder / f"M{i + 1}-{j + 1}.tmp.npz"
        np.savez_compressed(tmp, m=res.m, episodes=res.episodes)
        tmp.replace(path)
        tables[(i, j)] = res.m
        info[(i, j)] = {"source": "learned", "seconds": res.seconds,
                        "compile_seconds": res.compile_seconds, "goal_hits": res.goal_hits}
    return tables, info


def _read_table(path: Path, expected: tuple) -> np.ndarray:
    """A cached M-table (ValueError naming the file if it cannot be read or has the wrong
    shape; the file is left as it is)."""
    hint = "it is left as it is: delete it to learn the table again"
    try:
        with np.load(path, allow_pickle=False) as z:
            m = z["m"]
    except Exception as err:  # truncated, empty or corrupted: zipfile, zlib, EOF, KeyError
        raise ValueError(f"cannot read the connect cache file {path} "
                         f"({type(err).__name__}: {err}); {hint}") from None
    if m.shape != tuple(expected) or m.dtype != np.uint32:
        raise ValueError(f"the connect cache file {path} holds a {m.dtype} table of shape "
                         f"{m.shape}, the subtask needs uint32 {tuple(expected)}; {hint}")
    return m


def save_connect_figures(setup, connected: dict, out_dir) -> list[str]:
    """Fig. 6.12/6.13 (learned switch basins, disconnected and connected, with the analytic
    boundaries) and Fig. 6.5 (bouncing ball B and G for ε < 1, = 1, > 1) as PNG files."""
    import matplotlib.pyplot as plt

    from jaxbasin.systems.bouncing_ball.plots import plot_bouncing_ball

    from .plots import plot_switch_basins

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in (("switch_basins.png", plot_switch_basins(switch_basins_xdx(setup,
                                                                                connected))),
                      ("bouncing_ball.png", plot_bouncing_ball(bouncing_ball_basins()))):
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        paths.append(str(out / name))
    return paths


def run_connect(setup, sequence, cyclic: bool, out, figures: bool = True,
                log=None) -> dict:
    """Check ``sequence`` (surfaces 1..3; ``cyclic``: it repeats) with the M-tables of
    ``setup`` (a ``MultiSurfaceSetup``), learning and caching missing tables under ``out``;
    everything ``jaxbasin connect`` prints, as a dict (its ``--json``)."""
    pairs = parse_sequence(list(sequence), cyclic)
    tables, info = load_or_learn(setup, pairs, out, log)
    res = connect(setup, pairs, tables, cyclic)
    m_bytes = int(next(iter(tables.values())).nbytes)
    import time

    t0 = time.perf_counter()
    if figures and log is not None:
        log("drawing the figures (the switch basins are simulated on a grid; "
            "--no-figures skips them) ...")
    paths = save_connect_figures(setup, res, out) if figures else []
    return {
        "figures": paths,
        "figure_seconds": time.perf_counter() - t0,
        "possible": bool(res["possible"]) if res["possible"] is not None else None,
        "verdict": res["verdict"],
        "reason": res["reason"],
        "method": res["method"],
        "passes": int(res["passes"]),
        "subtasks": res["subtasks"],
        "simple_connectivity": res["simple"],
        "sequence": list(sequence),
        "cyclic": bool(cyclic),
        "settings": setup.as_dict(),
        "cache_dir": str(cache_dir(out, setup)),
        "learned": {f"M{i + 1}->{j + 1}": v for (i, j), v in info.items()},
        "mtable_bytes": m_bytes,
        "mtable_bytes_256": mtable_bytes(256, setup.horizon),
        # The thesis's layout, M(x, x', u) on a 256 x 256 grid with 256 goal cells:
        "mtable_bytes_xdx_256": bitset.nbytes(256 * 256, 5, 256),
    }
