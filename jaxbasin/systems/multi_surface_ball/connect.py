"""Connecting subtasks of the multi-surface ball (thesis §6.2.3, Fig. 6.9): the setup of a
run (``MultiSurfaceSetup``), a sequence of surfaces as subtasks, learning one subtask and
the verdict of a sequence on the unbounded height axis (``connect``;
docs/multi_surface_ball.md, "Verdicts beyond the window")."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from jaxbasin.basins.connectivity import ConnectivityResult, Subtask, check, check_one_round
from jaxbasin.core.grid import uniform_grid
from jaxbasin.core.system import check_range
from jaxbasin.learn import bitset
from jaxbasin.learn.mtable import MConfig, MResult, learn_mtable

from .dynamics import MultiSurfaceBall
from .flight import (
    effective_ball,
    height_ratio,
    max_flight_steps,
)
from .task import TRANSITIONS, SwitchTask


@dataclass(frozen=True)
class MultiSurfaceSetup:
    """Everything that fixes the learned tables (the cache key of ``jaxbasin connect``).

    Defaults: the thesis's ε = (0.8, 1, 1/0.8), L = (3, 6); ours: window h_max = 10 (the
    range of the thesis's figures), 256 height cells, g = 9.81, integrator step 0.05 s
    (ballistic flight is a quadratic, which RK4 and the event location reproduce exactly, so
    a large step loses nothing), 16384 episodes per subtask in batches of 4096."""

    restitutions: tuple[float, ...] = (0.8, 1.0, 1.25)
    levels: tuple[float, float] = (3.0, 6.0)
    law: str = "velocity"
    n_cells: int = 256
    h_max: float = 10.0
    horizon: int = 1
    episodes: int = 16384
    batch: int = 4096
    seed: int = 0
    dt: float = 0.05
    gravity: float = 9.81
    transition: str = "integrator"

    def __post_init__(self):
        height_ratio(1.0, self.law)
        if self.transition not in TRANSITIONS:
            raise ValueError(f"transition must be one of {TRANSITIONS}, got "
                             f"{self.transition!r}")
        if len(self.restitutions) != 3:
            raise ValueError(f"the multi-surface ball has 3 surfaces: give 3 restitutions, got "
                             f"{len(self.restitutions)}")
        for e in self.restitutions:
            check_range("restitution", e, 0.0, 10.0, low_open=True)
        if len(self.levels) != 2 or not 0 < self.levels[0] <= self.levels[1]:
            raise ValueError(f"levels must be L1,L2 with 0 < L1 <= L2, got {self.levels}")
        check_range("h_max", self.h_max, 0.0, 1e6, low_open=True)
        if self.levels[1] >= self.h_max:
            raise ValueError(f"L2 = {self.levels[1]} must lie below the window h_max = "
                             f"{self.h_max}")
        for name in ("n_cells", "horizon", "episodes", "batch"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        check_range("dt", self.dt, 0.0, 1.0, low_open=True)

    def as_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    @property
    def ball(self) -> MultiSurfaceBall:
        return effective_ball(self.restitutions, self.levels, self.law, self.gravity)

    @property
    def edges(self) -> np.ndarray:
        return np.asarray(uniform_grid([0.0], [self.h_max], [self.n_cells]).edges[0])

    def task(self, start: int, target: int) -> SwitchTask:
        """Subtask M_{start+1 -> target+1} (arguments 0-based)."""
        ball = self.ball
        return SwitchTask(ball, jnp.asarray(self.edges, jnp.float32), float(self.h_max),
                          float(self.dt), origin=jnp.asarray(start, jnp.int32),
                          target=jnp.asarray(target, jnp.int32),
                          horizon=self.horizon, transition=self.transition,
                          # static; the closed form takes no steps (one compilation for
                          # every window)
                          max_steps=(max_flight_steps(ball, self.h_max, self.dt)
                                     if self.transition == "integrator" else 1))

    def mconfig(self) -> MConfig:
        return MConfig(horizon=self.horizon, batch=min(self.batch, self.episodes))


def parse_sequence(sequence, cyclic: bool) -> list[tuple[int, int]]:
    """Surfaces 1..3 (1-based, as in the thesis) -> 0-based subtasks (i, j). A cyclic
    sequence must end where it starts (2,3,1,2)."""
    seq = [int(s) for s in sequence]
    if len(seq) < 2:
        raise ValueError(f"a sequence needs at least two surfaces, got {seq}")
    bad = [s for s in seq if not 1 <= s <= 3]
    if bad:
        raise ValueError(f"surfaces are numbered 1..3, got {bad} in {seq}")
    if cyclic and seq[0] != seq[-1]:
        raise ValueError(f"a cyclic sequence must end on the surface it starts from (e.g. "
                         f"2,3,1,2), got {seq}")
    return [(a - 1, b - 1) for a, b in zip(seq[:-1], seq[1:], strict=True)]


def learn_subtask(setup: MultiSurfaceSetup, start: int, target: int) -> MResult:
    """M-table of M_{start -> target} (0-based) by batched simulation; seed per subtask."""
    seed = setup.seed * 9 + start * 3 + target
    return learn_mtable(setup.task(start, target), setup.mconfig(), setup.episodes, seed=seed)


def round_height_ratios(setup: MultiSurfaceSetup, pairs) -> tuple[float, float]:
    """Bounds (R_min, R_max) on the factor by which one round of the cycle ``pairs``
    (0-based) multiplies the apex height, whatever the actions: subtask a -> b bounces first
    on a (ratio r_a = ε_a² or ε_a, ``height_ratio``) and then up to horizon - 1 times more on
    any surface, so R = Π r_a · Π (extra bounces) lies in
    [Π r_a · min(1, r_min)^(N (H-1)), Π r_a · max(1, r_max)^(N (H-1))]. Horizon 1:
    R_min = R_max = Π r_a, the per-cycle height ratio."""
    r = [height_ratio(float(e), setup.law) for e in setup.restitutions]
    base = math.prod(r[a] for a, _ in pairs)
    extra = len(pairs) * (setup.horizon - 1)
    return base * min(1.0, min(r)) ** extra, base * max(1.0, max(r)) ** extra


def _decide(setup: MultiSurfaceSetup, pairs, subs, maps, cyclic: bool):
    """The verdict on the unbounded height axis from the tables of the window [0, h_max)
    (``docs/multi_surface_ball.md``, "Verdicts beyond the window"). Returns
    (ConnectivityResult, verdict, reason, method)."""
    res: ConnectivityResult = check(subs, maps, cyclic=cyclic)
    window = f"the window [0, {setup.h_max:g})"
    above = (f"the answer depends on heights above h_max = {setup.h_max:g}; rerun with a "
             f"larger --h-max")
    if cyclic:
        r_min, r_max = round_height_ratios(setup, pairs)
        if r_max < 1.0 and any(a != b for a, b in pairs):
            # Decided without the window; the tables' cells can suggest a cycle where R is
            # within a few cell widths of 1 (rounding), which this overrides.
            none = [np.zeros_like(g) for g in res.goal]
            lost = dataclasses.replace(res, possible=False, goal_red=none,
                                       basin_red=[np.zeros_like(b) for b in res.basin])
            return lost, "impossible", (
                f"height-losing cycle (height ratio per round <= {r_max:.4g}): every round "
                f"lowers the apex by that factor at least, from any height, so a shift's "
                f"threshold is missed after finitely many rounds"), "height-ratio"
    if res.possible is True:
        return res, "possible", None, "alg-6.2" if cyclic else "alg-6.1"
    if not cyclic:
        # Every subtask succeeds from a high enough apex and heights scale linearly, so a
        # start above the window may do what none inside it can.
        k = res.empty_at
        return res, "undecided", (
            f"no start height in {window} gets through (the reduced goal of "
            f"M{pairs[k][0] + 1}->{pairs[k][1] + 1} is empty there), but a higher apex "
            f"unlocks every shift: {above}"), "alg-6.1"
    if r_min >= 1.0:
        once = check_one_round(subs, maps)
        if once.possible:
            return once, "possible", (
                f"height-gaining cycle (height ratio per round >= {r_min:.4g}): one round "
                f"made from {window} can be repeated forever, since heights never fall "
                f"round the cycle and the shift thresholds are monotone in height (later "
                f"rounds run above the window)"), "one-round"
        return once, "undecided", (
            f"height-gaining cycle (height ratio per round >= {r_min:.4g}) but no round "
            f"fits in {window}: {above}"), "one-round"
    if res.possible is None:
        return res, "undecided", (f"Algorithm 6.2 stopped at its bound of {res.passes} "
                                  "passes without a verdict"), "alg-6.2"
    return res, "undecided", (
        f"no cycle within {window}, but with waiting a round may gain height (ratio per "
        f"round between {r_min:.4g} and {r_max:.4g}): {above}"), "alg-6.2"


def connect(setup: MultiSurfaceSetup, pairs, tables: dict, cyclic: bool) -> dict:
    """Connectivity of the subtasks ``pairs`` [(i, j)] (0-based) from learned tables
    (dict (i, j) -> (n_cells, A, W) uint32), on the unbounded height axis.

    Returns ``verdict`` ("possible", "impossible" or "undecided"), ``reason`` (why, where
    the verdict is not Algorithm 6.1/6.2 within the window alone; None otherwise),
    ``method`` ("alg-6.1", "alg-6.2", "one-round" or "height-ratio"), ``possible``
    (True / False / None for undecided), and per subtask the minimum switch heights
    (lower edge of the lowest goal cell; None if empty in the window) of G (the
    disconnected case) and G^red (connected; the one-round sets for a height-gaining
    cycle), and the basin sizes over the entry cells. A verdict is never drawn from the
    window where heights above it could change it (``_decide``)."""
    tasks = [setup.task(i, j) for i, j in pairs]
    subs = [Subtask(np.asarray(tables[p], np.uint32), t.n_goal, name=f"M{p[0]+1}->{p[1]+1}")
            for p, t in zip(pairs, tasks, strict=True)]
    n = len(pairs)
    maps = [tasks[k].goal_map_to(tasks[(k + 1) % n]) for k in range(n if cyclic else n - 1)]
    res, verdict, reason, method = _decide(setup, pairs, subs, maps, cyclic)
    edges = setup.edges
    rows = []
    for k, (i, j) in enumerate(pairs):
        entry = tasks[k].entry_cells()
        g, gr = res.goal[k], res.goal_red[k]
        rows.append({
            "from": i + 1, "to": j + 1,
            "min_switch_height": float(edges[np.flatnonzero(gr)[0]]) if gr.any() else None,
            "min_switch_height_disconnected":
                float(edges[np.flatnonzero(g)[0]]) if g.any() else None,
            "goal_cells": int(g.sum()), "reduced_goal_cells": int(gr.sum()),
            "basin_cells": int((res.basin[k] & entry).sum()),
            "reduced_basin_cells": int((res.basin_red[k] & entry).sum()),
        })
    possible = {"possible": True, "impossible": False, "undecided": None}[verdict]
    return {"possible": possible, "verdict": verdict, "reason": reason, "method": method,
            "passes": res.passes, "simple": res.simple, "cyclic": bool(cyclic),
            "subtasks": rows, "result": res, "tasks": tasks}


def mtable_bytes(n_cells_per_axis: int = 256, horizon: int = 1, n_surfaces: int = 3,
                 n_actions: int = 5) -> int:
    """Bytes of one subtask's M-table: (horizon · surfaces · n) cells × actions ×
    ceil(n / 32) words × 4 bytes, for n height cells (the goal cells)."""
    n = n_cells_per_axis
    return bitset.nbytes(horizon * n_surfaces * n, n_actions, n)
