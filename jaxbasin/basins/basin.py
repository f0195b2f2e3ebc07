"""Basins read out of learned tables, and their comparison with references (thesis §5.1).

Conjecture 5.1: s is in the basin of G if max_a Q(s, a) > eps, when only G is rewarded and
eps bounds the initial values (Def. 5.1).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import jax
import jax.numpy as jnp
import numpy as np


def basin_from_q(q, eps: float, table: int = 0) -> np.ndarray:
    """Basin mask over cells: max_a Q(s, a) > eps. ``q``: (n_tables, S, A) or (S, A)."""
    q = np.asarray(q)
    if q.ndim == 3:
        q = q[table]
    return q.max(axis=-1) > eps


def cells_at(task, points) -> np.ndarray:
    """The cells (P,) int of the task's states at ``points`` (P, n) (``task.at``, then
    ``task.cell``; ``jaxbasin.tasks``)."""
    cell = jax.jit(jax.vmap(lambda p: task.cell(task.at(p))))
    return np.asarray(cell(jnp.asarray(points, jnp.float32)))


def basin_at_points(q, eps: float, task, points, table: int = 0) -> np.ndarray:
    """Basin membership of the cells containing the states at ``points`` (P, n) -> (P,)
    bool. For a plotting slice, pass the slice points mapped to full states."""
    return basin_from_q(q, eps, table)[cells_at(task, points)]


@dataclass(frozen=True)
class BasinComparison:
    """Learned mask vs reference mask on the same points.

    iou: |L ∩ R| / |L ∪ R|; precision: |L ∩ R| / |L| (learned points that are truly in the
    basin); recall: |L ∩ R| / |R| (true basin points that were found)."""

    iou: float
    precision: float
    recall: float
    learned_points: int
    reference_points: int
    points: int

    def as_dict(self) -> dict:
        return asdict(self)


def compare_masks(learned, reference) -> BasinComparison:
    """IoU, precision and recall of boolean masks of equal shape (empty sets count as 1.0
    where the ratio is 0/0, so two empty masks agree perfectly)."""
    learned = np.asarray(learned, bool)
    reference = np.asarray(reference, bool)
    if learned.shape != reference.shape:
        raise ValueError(f"masks differ in shape: {learned.shape} vs {reference.shape}")
    inter = int(np.sum(learned & reference))
    union = int(np.sum(learned | reference))
    n_l, n_r = int(learned.sum()), int(reference.sum())
    ratio = lambda a, b: 1.0 if b == 0 else a / b  # noqa: E731
    return BasinComparison(ratio(inter, union), ratio(inter, n_l), ratio(inter, n_r), n_l, n_r,
                           int(learned.size))
