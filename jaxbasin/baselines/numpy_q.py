"""The hand-vectorized NumPy Q learner, the strongest "no JAX" baseline we could write quickly.

``numpy_vectorized`` learns the problem of a ``jaxbasin.problems.setup.Setup``
(``jaxbasin.baselines.problem``) by NumPy over the whole batch: the same fixed-step float32
RK4 (with k1 carried over, 4 vector-field evaluations per substep), arrays of shape (B,) per
state component, episodes that have ended are *dropped* from the arrays (compaction,
something a vmapped JAX program cannot do), epsilon-greedy on the whole batch and the
mean-of-TD-errors duplicate rule of ``jaxbasin.learn.qlearning.apply_updates`` with
``np.add.at`` (``numpy_apply_updates``).

The loop is the same for every system; the system's dynamics (vector field, terminal sets,
events and their resets, the map of the start box to states) come as a ``NumpyTwin``
written in its package (``jaxbasin/systems/<name>/numpy_twin.py``, e.g. the compass
walker's heel strike), which the system's ``BenchPlan.numpy`` passes in.

``tests/test_baselines.py`` checks ``numpy_decision`` against ``decision_step`` and
``numpy_apply_updates`` against ``apply_updates``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from jaxbasin.baselines.problem import (
    F32,
    FAIL,
    RUNNING,
    TwinProblem,
    problem_from_setup,
    sample_starts,
)


def cell_index(problem: TwinProblem, x) -> np.ndarray:
    """Flat C-order cell index of states x (d, n), the clip rule of jaxbasin.core.grid."""
    flat = np.zeros(x.shape[1], np.int64)
    for i, (inner, n) in enumerate(zip(problem.inner_edges, problem.shape, strict=True)):
        flat = flat * n + np.searchsorted(inner, x[i], side="right")
    return flat


def rk4(f, x, h, k1):
    """One classical RK4 step of the field ``f`` (x (d, n) -> (d, n)) from x with the
    field at x given (``k1``), in the operation order of jaxbasin.simulate.hybrid.rk4_step;
    ``h`` is a float32 scalar or an (n,) array. Four field evaluations per step with k1
    carried over from the previous step's end."""
    k2 = f(x + (F32(0.5) * h) * k1)
    k3 = f(x + (F32(0.5) * h) * k2)
    k4 = f(x + h * k3)
    return x + (h / F32(6.0)) * (k1 + F32(2.0) * (k2 + k3) + k4)


@dataclass(frozen=True)
class NumpyTwin:
    """A system's dynamics in NumPy float32 on component arrays (d, n), written in its
    package (e.g. ``jaxbasin.systems.cubic.numpy_twin``) for ``numpy_decision``.

    field(x (d, n), u (n,)) -> ẋ (d, n): the vector field under controls u;
    terminal(x (d, n)) -> status (n,) int32: RUNNING, or GOAL / FAIL for states in a
      terminal set (tested on the start state and after every substep);
    crossed(x0, x1 (d, n)) -> (n,) bool: an event (a guard crossing) over the substep from
      x0 to x1 (None: the system has no events); it takes precedence over ``terminal``;
    jump(x0 (d, k), f0 (d, k), x1 (d, k), u (k,), h) -> (x_after (d, k), status): for the
      k crossing episodes (field f0 at x0, substep h), locate the event and apply its reset;
      the episode ends there with ``status`` (scalar or (k,));
    start(z (k, n)) -> x (d, n): the start box's points as states (None: the same).
    """

    field: Callable
    terminal: Callable
    crossed: Callable | None = None
    jump: Callable | None = None
    start: Callable | None = None


def numpy_decision(problem: TwinProblem, twin: NumpyTwin, x, u):
    """One decision of ``problem.substeps`` RK4 substeps of the twin's field for states
    x (d, n) float32 under controls u (n,) float32.

    Returns (x_after (d, n), status (n,) int32). Every episode given is taken as running.
    Episodes that stop inside the decision (a terminal set, an event) are dropped from the
    working arrays."""
    n = x.shape[1]
    h = F32(problem.interval) / F32(problem.substeps)
    out_x = x.copy()
    status = np.zeros(n, np.int32)
    live = np.arange(n)
    field = twin.field

    # Terminal sets are tested on the starting state too (as jaxbasin.simulate.integrate does).
    start = twin.terminal(x)
    xl, ul = x, u
    if start.any():
        status[:] = start
        keep = start == RUNNING
        live, xl, ul = live[keep], x[:, keep], u[keep]
    fl = field(xl, ul)
    for _ in range(problem.substeps):
        if live.size == 0:
            break
        f = lambda xx, uu=ul: field(xx, uu)  # noqa: E731
        x1 = rk4(f, xl, h, fl)
        stop_status = twin.terminal(x1)
        stop = stop_status != RUNNING
        done = stop
        if twin.crossed is not None:
            ev = twin.crossed(xl, x1)
            if ev.any():
                e = np.nonzero(ev)[0]
                x_after, ev_status = twin.jump(xl[:, e], fl[:, e], x1[:, e], ul[e], h)
                out_x[:, live[e]] = x_after
                status[live[e]] = ev_status
                done = stop & ~ev
                stop = stop | ev
        if stop.any():
            out_x[:, live[done]] = x1[:, done]
            status[live[done]] = stop_status[done]
            keep = ~stop
            live, xl, ul = live[keep], x1[:, keep], ul[keep]
        else:
            xl = x1
        fl = field(xl, ul)
    out_x[:, live] = xl
    return out_x, status


def numpy_apply_updates(q, flat, delta, active, alpha, counts=None):
    """NumPy twin of ``jaxbasin.learn.qlearning.apply_updates``: q (T, S, A) float32 moves at
    flat indices s*A + a (n,) by α × the mean TD error (T, n) of the active episodes writing
    each entry. ``counts`` (S*A,) float32 zeros may be given as scratch (returned zeroed)."""
    n_tables = q.shape[0]
    qf = q.reshape(n_tables, -1)
    if counts is None:
        counts = np.zeros(qf.shape[1], q.dtype)
    w = active.astype(q.dtype)
    np.add.at(counts, flat, w)
    c = counts[flat]
    counts[flat] = 0  # leave the scratch zeroed without touching the other 3e6 entries
    upd = F32(alpha) * delta * w / np.where(c > 0, c, F32(1.0))
    for k in range(n_tables):
        np.add.at(qf[k], flat, upd[k])
    return q


def numpy_vectorized(setup, twin: NumpyTwin, episodes: int, batch: int | None = None,
                     seed: int = 0, q=None, compact: bool = True) -> dict:
    """Batched Q-learning in NumPy on the setup's problem with the system's dynamics
    ``twin`` (module docstring).

    ``compact=False`` keeps finished episodes in the arrays and simulates every episode for
    the whole horizon (masked, as the vmapped JAX engine does): the same work as jaxbasin.

    Returns a dict with ``q`` (T, S, A), ``episodes``, ``seconds`` (the learning loop only),
    ``episodes_per_s``, ``decisions`` (simulated episode-decisions; the JAX engine simulates
    batch × horizon of them, finished or not) and ``batch``."""
    prob = problem_from_setup(setup)
    batch = batch or int(setup.cfg.batch)
    rng = np.random.default_rng(seed)
    n_tables, n_actions = len(prob.reward_schemes), prob.n_actions
    if q is None:
        q = rng.random((n_tables, prob.n_cells, n_actions), dtype=F32) * F32(prob.init_max)
    q = np.asarray(q, F32)
    counts = np.zeros(prob.n_cells * n_actions, F32)
    schemes = [np.asarray(s) for s in prob.reward_schemes]
    gamma, explore, reward = F32(prob.gamma), F32(prob.explore), F32(prob.reward)
    done, decisions = 0, 0
    t0 = time.perf_counter()
    while done < episodes:
        b = min(batch, episodes - done)
        x = sample_starts(prob, rng, b, twin.start)
        alive = np.ones(b, bool)
        for _ in range(prob.horizon):
            if x.shape[1] == 0:
                break
            n = x.shape[1]
            decisions += n
            s = cell_index(prob, x)
            greedy = np.argmax(q[0, s], axis=-1)
            explore_mask = rng.random(n, dtype=F32) < explore
            a = np.where(explore_mask, rng.integers(0, n_actions, n), greedy)
            x2, status = numpy_decision(prob, twin, x, prob.actions[a])
            if not compact:  # finished episodes stay frozen and inactive, as in jaxbasin
                x2 = np.where(alive, x2, x)
                status = np.where(alive, status, FAIL)
            s2 = cell_index(prob, x2)
            ended = status != RUNNING
            r = np.stack([np.where(np.isin(status, sch), reward, F32(0.0)) for sch in schemes])
            q_next = q[:, s2].max(axis=-1)
            target = r + gamma * np.where(ended, F32(0.0), q_next)
            flat = s * n_actions + a
            delta = target - q.reshape(n_tables, -1)[:, flat]
            numpy_apply_updates(q, flat, delta.astype(F32), alive if not compact
                                else np.ones(n, bool), prob.alpha, counts)
            if compact:
                x = x2[:, ~ended]
            else:
                x, alive = x2, alive & ~ended
        done += b
    seconds = time.perf_counter() - t0
    return {"q": q, "episodes": done, "seconds": seconds, "episodes_per_s": done / seconds,
            "decisions": decisions, "batch": batch, "compact": compact}
