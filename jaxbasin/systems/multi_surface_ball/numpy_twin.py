"""The NumPy M-table learner (multi-surface ball subtask), packed uint32 bitsets.

For the M-tables (``jaxbasin.learn.mtable``), ``numpy_mtable`` takes a
``jaxbasin.systems.multi_surface_ball.connect.MultiSurfaceSetup`` and a subtask (start, target) and
learns the table of ``learn_subtask`` by hand-vectorized NumPy over the batch: the same
start sampler, apex-to-apex flight (``numpy_flight``: jaxbasin's fixed-step RK4 and event
location specialised to one ballistic arc, or the closed form), L1/L2 rule, uniform choice
among allowed shifts, cells and goal cells, and the same packed uint32 bitsets and lockstep
rule (read M at the start of the decision, then OR every row in with ``np.bitwise_or.at``).
Given jaxbasin's per-episode uniforms (``draws=``) it learns the JAX table bit for bit
(``tests/test_baselines.py``); by default it draws its own.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from jaxbasin.baselines.problem import F32

WORD_BITS = 32


@dataclass(frozen=True)
class SwitchProblem:
    """A multi-surface-ball subtask (``jaxbasin.systems.multi_surface_ball.task.SwitchTask``) as
    plain NumPy/Python values."""

    restitutions: np.ndarray  # (n_surfaces,) float32, the integrator's ε (law applied)
    levels: tuple  # (L1, L2) float32
    max_shift: int
    gravity: float
    dt: float
    max_steps: int
    h_max: float
    inner_edges: np.ndarray  # (n_heights - 1,) float32, interior height-cell edges
    horizon: int
    start: int
    target: int
    transition: str  # "integrator" or "closed_form"

    @property
    def n_heights(self) -> int:
        return int(self.inner_edges.shape[0]) + 1

    @property
    def n_surfaces(self) -> int:
        return int(self.restitutions.shape[0])

    @property
    def n_cells(self) -> int:
        return self.horizon * self.n_surfaces * self.n_heights

    @property
    def n_actions(self) -> int:
        return 2 * self.max_shift + 1

    @property
    def n_words(self) -> int:
        return max(1, -(-self.n_heights // WORD_BITS))


def switch_problem_from_setup(setup, start: int, target: int) -> SwitchProblem:
    """Extract subtask ``start -> target`` (0-based surfaces) of a ``MultiSurfaceSetup``,
    reading the values off the very ``SwitchTask`` the JAX learner runs."""
    task = setup.task(start, target)
    ball = task.ball
    return SwitchProblem(
        restitutions=np.asarray(ball.restitutions, F32),
        levels=tuple(F32(v) for v in ball.levels),
        max_shift=int(ball.max_shift),
        gravity=float(ball.gravity),
        dt=float(task.dt),
        max_steps=int(task.max_steps),
        h_max=float(task.h_max),
        inner_edges=np.asarray(task.edges, F32)[1:-1],
        horizon=int(task.horizon),
        start=int(task.origin),
        target=int(task.target),
        transition=str(task.transition),
    )


def _ballistic_rk4(x, v, h, g):
    """One RK4 step of x'' = -g for (x, v) arrays, in the operation order of
    ``jaxbasin.simulate.hybrid.rk4_step`` with k1 = (v, -g) (``h`` scalar or (n,))."""
    half = F32(0.5) * h
    v2 = v + half * -g
    v3 = v + half * -g
    v4 = v + h * -g
    x1 = x + (h / F32(6.0)) * (v + F32(2.0) * (v2 + v3) + v4)
    v1 = v + (h / F32(6.0)) * (-g + F32(2.0) * (-g + -g) + -g)
    return x1, v1


def _locate(x, v, tau, guard_is_x: bool, g):
    """``hybrid.locate_event`` for the ball: RK4 partial step to ``tau``, then one Newton
    correction of the guard (x for an impact, x' for an apex) along the flow.
    Returns (x_e, v_e, tau_e)."""
    xe, ve = _ballistic_rk4(x, v, tau, g)
    ge, de = (xe, ve) if guard_is_x else (ve, np.full_like(ve, -g))
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = -ge / np.where(de == 0, F32(1.0), de)
    dt = np.where(np.isfinite(dt), dt, F32(0.0)).astype(F32)
    return xe + dt * ve, ve + dt * -g, tau + dt


def numpy_flight(prob: SwitchProblem, h, surface) -> np.ndarray:
    """Next apex heights (n,) float32 of balls at rest at heights ``h`` (n,) over surfaces
    ``surface`` (n,): ``multi_surface.flight`` (or the closed form ε_S² h where
    ``prob.transition`` says so) in NumPy; +inf where no apex came within ``max_steps``.

    The integrator is jaxbasin's, specialised to one ballistic arc: fixed steps of ``dt``
    with RK4 as in ``hybrid.rk4_step``; the impact (guard x) and the apex (guard x') are
    found by a sign change of the guard over a step. That is exactly the crossing the
    Hermite cubic finds here: before the apex x falls monotonically, and x' is linear in t.
    The root in the step is the exact one of the step's quadratic (x) or line (x'), which is
    what the cubic reproduces for them; then, as in jaxbasin, the partial step is
    re-integrated with one RK4 step and one Newton correction on the guard, the bounce
    x'+ = -ε x'- is applied and the rest of the step integrated (an apex in it counts).
    Balls that have reached their apex are dropped from the working arrays."""
    h = np.asarray(h, F32)
    surface = np.asarray(surface, np.int64)
    eps = prob.restitutions[surface]
    if prob.transition == "closed_form":
        return eps * eps * h
    g, dt = F32(prob.gravity), F32(prob.dt)
    out = np.full(h.shape, np.inf, F32)
    live = np.arange(h.shape[0])
    x, v = h.copy(), np.zeros_like(h)
    for _ in range(prob.max_steps):
        if live.size == 0:
            break
        x1, v1 = _ballistic_rk4(x, v, dt, g)
        apex = (v > 0) & (v1 <= 0)  # the earlier event wins: an apex precedes a new impact
        impact = (x > 0) & (x1 <= 0) & ~apex
        stop = apex
        if apex.any():
            tau = dt * (v[apex] / (v[apex] - v1[apex]))
            out[live[apex]] = _locate(x[apex], v[apex], tau, False, g)[0]
        if impact.any():
            e = np.flatnonzero(impact)
            x0, v0 = x[e], v[e]
            # Root of x0 + v0 t - g t²/2 (v0 <= 0) in the cancellation-free form.
            tau = F32(2.0) * x0 / (np.sqrt(v0 * v0 + F32(2.0) * g * x0) - v0)
            _, ve, tau_e = _locate(x0, v0, tau, True, g)
            vp = -eps[e] * ve
            stuck = vp <= 0  # FAIL: no apex, the height stays +inf
            rest = np.maximum(dt - tau_e, F32(0.0))
            xr, vr = _ballistic_rk4(np.zeros_like(vp), vp, rest, g)
            apex2 = (vp > 0) & (vr <= 0)  # a small bounce: its apex within the same step
            if apex2.any():
                tau2 = rest[apex2] * (vp[apex2] / (vp[apex2] - vr[apex2]))
                out[live[e[apex2]]] = _locate(np.zeros_like(tau2), vp[apex2], tau2, False,
                                              g)[0]
            x1[e], v1[e] = xr, vr
            stop[e] |= stuck | apex2
        keep = ~stop
        live, x, v, eps = live[keep], x1[keep], v1[keep], eps[keep]
    return out


def switch_allowed(prob: SwitchProblem, h_next, surface) -> np.ndarray:
    """``SwitchTask.allowed``: (n, n_actions) bool, the shifts u = -max_shift..max_shift the
    L1/L2 rule permits at apex height ``h_next`` over ``surface``, none outside the window."""
    u = np.arange(-prob.max_shift, prob.max_shift + 1)
    l1, l2 = prob.levels
    reach = np.where(h_next >= l2, 2, np.where(h_next >= l1, 1, 0))
    to = surface[:, None] + u
    inside = np.isfinite(h_next) & (h_next < F32(prob.h_max))
    return ((np.abs(u) <= reach[:, None]) & (to >= 0) & (to < prob.n_surfaces)
            & inside[:, None])


def numpy_pick_allowed(mask, u) -> np.ndarray:
    """``mtable.pick_allowed`` over a batch: the floor(u · n)-th allowed action of each row
    of ``mask`` (n, A) (n = the row's allowed count, u (n,) float32 in [0, 1)); -1 if none."""
    count = mask.sum(axis=1)
    k = np.minimum((u * count.astype(F32)).astype(np.int64), np.maximum(count - 1, 0))
    rank = np.cumsum(mask, axis=1) - 1
    hit = mask & (rank == k[:, None])
    return np.where(count > 0, np.argmax(hit, axis=1), -1)


def numpy_mtable(setup, start: int, target: int, episodes: int, batch: int | None = None,
                 seed: int = 0, draws=None, m=None) -> dict:
    """Batched M-table learning in NumPy for subtask ``start -> target`` (0-based surfaces)
    of a ``MultiSurfaceSetup``: the problem of ``multi_surface.learn_subtask``.

    Same task as the JAX ``SwitchTask`` (start sampler, apex-to-apex flight, L1/L2 rule,
    cells, goal cells; ``numpy_flight``), same table ``(n_cells, n_actions, n_words)``
    uint32 (bit g of a set is bit g % 32 of word g // 32) and the same rule as
    ``jaxbasin.learn.mtable``: ``batch`` episodes in lockstep; at each decision every
    episode picks uniformly among its allowed actions (``numpy_pick_allowed``) and reads M
    as it was at the start of the decision; then all rows are OR-ed in at once with
    ``np.bitwise_or.at``, exact under colliding (s, a) (OR is idempotent and commutative).
    A goal writes the singleton {goal cell}, one word per episode; a wait (``horizon > 1``)
    writes ∪_a' M(s', a'). Episodes that ended are dropped from the arrays (as in
    ``numpy_vectorized``), and the next flight is only simulated for waiting episodes.

    Args:
      setup: a ``jaxbasin.systems.multi_surface_ball.connect.MultiSurfaceSetup``.
      episodes: episodes to learn from; ``batch``: per lockstep batch (default the setup's
        ``mconfig().batch``).
      seed: NumPy generator seed (the default source of the uniforms).
      draws: optional per-episode uniforms ``(start (episodes, 1), action (episodes,
        horizon))`` float32 in [0, 1), e.g. jaxbasin's ``mtable.episode_uniforms``, to
        learn from exactly the episodes the JAX learner draws (tests).
      m: table to continue (default empty).

    Returns a dict with ``m`` (the table), ``episodes``, ``goal_hits``, ``seconds`` (the
    learning loop, random draws included), ``episodes_per_s`` and ``batch``."""
    prob = switch_problem_from_setup(setup, start, target)
    batch = int(batch or setup.mconfig().batch)
    n_h, n_s, n_a, n_w = prob.n_heights, prob.n_surfaces, prob.n_actions, prob.n_words
    shape = (prob.n_cells, n_a, n_w)
    m = np.zeros(shape, np.uint32) if m is None else np.array(m, np.uint32)
    if m.shape != shape:
        raise ValueError(f"M-table has shape {m.shape}, the task needs {shape}")
    flat = m.reshape(-1, n_w)  # a view: rows s * n_actions + a
    words = m.reshape(-1)  # a view: words (s * n_actions + a) * n_words + w
    rng = np.random.default_rng(seed)
    h_max, floor = F32(prob.h_max), F32(1e-6) * F32(prob.h_max)
    inner = prob.inner_edges
    hits = 0
    t0 = time.perf_counter()
    for first in range(0, episodes, batch):
        b = min(batch, episodes - first)
        if draws is None:
            u0 = rng.random(b, dtype=F32)
            u_act = rng.random((b, prob.horizon), dtype=F32)
        else:
            u0 = np.asarray(draws[0][first:first + b, 0], F32)
            u_act = np.asarray(draws[1][first:first + b], F32)
        h = np.maximum(u0 * h_max, floor)
        surf = np.full(b, prob.start, np.int64)
        h_next = numpy_flight(prob, h, surf)
        live = np.arange(b)
        for t in range(prob.horizon):  # k = t for every live episode
            if live.size == 0:
                break
            s = (t * n_s + surf) * n_h + np.searchsorted(inner, h, side="right")
            a = numpy_pick_allowed(switch_allowed(prob, h_next, surf), u_act[live, t])
            ok = a >= 0  # no allowed action: the episode ends without an update
            s, a, surf, h_next, live = s[ok], a[ok], surf[ok], h_next[ok], live[ok]
            s2 = surf + a - prob.max_shift
            goal = s2 == prob.target
            wait = ~goal & (t + 1 < prob.horizon)
            g = np.searchsorted(inner, h_next[goal], side="right")
            row = s * n_a + a
            onward = None
            if wait.any():  # read M before this decision writes anything (lockstep rule)
                nxt = ((t + 1) * n_s + s2[wait]) * n_h + np.searchsorted(
                    inner, h_next[wait], side="right")
                onward = np.bitwise_or.reduce(m[nxt], axis=1)  # (n_wait, W)
            np.bitwise_or.at(words, row[goal] * n_w + g // WORD_BITS,
                             np.left_shift(np.uint32(1), (g % WORD_BITS).astype(np.uint32)))
            if onward is not None:
                np.bitwise_or.at(flat, row[wait], onward)
                surf, h = s2[wait], h_next[wait]
                h_next = numpy_flight(prob, h, surf)
                live = live[wait]
            else:
                live = live[:0]
            hits += int(goal.sum())
    seconds = time.perf_counter() - t0
    return {"m": m, "episodes": episodes, "goal_hits": hits, "seconds": seconds,
            "episodes_per_s": episodes / seconds, "batch": batch,
            "transition": prob.transition}
