"""Discretization sweeps: does the reconstructed basin converge as cells shrink? (SPEC §6,
the thesis's first open conjecture, §7.2).

For each grid size N the experiment is rerun with N cells on the first axis and the other
axes scaled by the thesis's proportions (compass walker: θ, φ: N; θ', φ': round(17 N / 24),
kept odd so that 0 stays inside a cell like in the thesis grid; cubic: N × N), with a number
of episodes proportional to the cells of the start region (``episodes_per_cell`` per cell of
the sampled slice), and compared with the same reference.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from jaxbasin.experiments.basins import cubic_setup, run_experiment, walker_setup
from jaxbasin.learn.grid import THESIS_WALKER_HALF_WIDTHS


@dataclass(frozen=True)
class SweepRow:
    grid: list[int]
    cells: int
    cell_size: float  # mean width of a cell along the first axis
    episodes: int
    seconds: float
    iou: float
    precision: float
    recall: float

    def as_dict(self) -> dict:
        return asdict(self)


def walker_counts(n: int) -> tuple[int, int, int, int]:
    v = max(1, round(17 * n / 24))
    v += (v + 1) % 2  # odd
    return (n, n, v, v)


def sweep_plan(system: str, n: int, episodes_per_cell: int) -> tuple[tuple[int, ...], int,
                                                                     float]:
    """The grid (cells per axis), the episodes and the cell size along the first axis of
    the sweep's run with ``n`` cells on the first axis (module docstring)."""
    if system == "cubic":
        return (n, n), episodes_per_cell * n * n, 4.0 / n
    counts = walker_counts(n)
    # cells of the sampled slice window θ in [0, 1], θ' in [-1.5, 0] (about)
    start_cells = max(1, int(n * 1.0 / (2 * THESIS_WALKER_HALF_WIDTHS[0]) * n)) * \
        max(1, counts[2] // 2)
    return counts, episodes_per_cell * start_cells, 2 * THESIS_WALKER_HALF_WIDTHS[0] / n


def sweep(system: str, grids=(12, 24, 48, 96), episodes_per_cell: int = 2000, seed: int = 0,
          batch: int | None = None, on_row=None) -> list[SweepRow]:
    """Learn and compare on each grid; returns one row per grid (see module docstring)."""
    if system not in ("cubic", "compass-walker"):
        raise ValueError(f"sweep supports cubic and compass-walker, got {system!r}")
    if not grids or min(grids) < 2:
        raise ValueError(f"grids must be cell counts >= 2, got {list(grids)}")
    if episodes_per_cell < 1:
        raise ValueError(f"episodes_per_cell must be >= 1, got {episodes_per_cell}")
    rows = []
    for n in grids:
        counts, episodes, size = sweep_plan(system, n, episodes_per_cell)
        if system == "cubic":
            setup = cubic_setup(passive=False, counts=counts, umax=0.3,
                                **({"batch": batch} if batch is not None else {}))
        else:
            setup = walker_setup(counts=counts, **({"batch": batch} if batch is not None else {}))
        # The rows score the max-Q read-out only, so the verified one is not computed.
        exp = run_experiment(setup, episodes=episodes, seed=seed, verify=False)
        c = exp.comparison
        row = SweepRow(list(counts), exp.setup.task.grid.n_cells, size, episodes,
                       exp.result.seconds, c.iou, c.precision, c.recall)
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return rows


def plot_sweep(rows: list[SweepRow], system: str):
    """IoU, precision and recall against cell size (log axis)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    size = np.array([r.cell_size for r in rows])
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for key, marker in (("iou", "o"), ("precision", "s"), ("recall", "^")):
        ax.plot(size, [getattr(r, key) for r in rows], marker=marker, label=key)
    ax.set_xscale("log")
    ax.invert_xaxis()
    ax.set_xlabel("cell size along the first axis (smaller →)")
    ax.set_ylabel("agreement with the reference")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"{system}: reconstructed basin vs cell size", fontsize=9)
    fig.tight_layout()
    return fig
