"""The verified basin: slice points from which the learned table's controller *is seen* to
reach the goal in simulation (issue 10; a read-out beside the thesis's Conjecture 5.1).

The thesis reads the basin as the cells with ``max_a Q(s, a) > eps`` (§5.1, Conjecture 5.1).
That estimate is optimistic at the edge: a cell is credited as soon as *some* point of it
reached the goal, and credit diffuses through cells that are not Markov states (§5.2.1,
"crossing the boundaries"). The verified read-out asks the table a question it can answer
exactly: from a point ``x``, try every first action ``a``, then follow the table's greedy
policy (``argmax_a Q(cell(x'), a)``) in direct simulation, with the learning's own dynamics
and decision interval, for the rest of the task's horizon. ``x`` is in the verified basin if
some first action reaches the goal. Every verified point has a witness trajectory, so the
verified basin lies inside the true basin of the task as posed (same dynamics, horizon and
actions): it errs only by missing points where the greedy policy is not good enough.

Cost: P points × A first actions rollouts of ``horizon`` decisions, vmapped in one jit (the
thesis compass walker's 96² raster: 175,104 rollouts, about as many as that many learning
episodes).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.system import GOAL, RUNNING


def _rollouts(task, q0, x0, first, horizon: int):
    """Status (P,) after taking ``first`` (P,) from the states at ``x0`` (P, n), then the
    greedy actions of table ``q0`` (S, A) (among the allowed ones) for up to ``horizon - 1``
    more decisions."""

    def one(x, a0):
        st = task.step(task.at(x), a0)

        def body(_, st):
            values = q0[task.cell(st)]
            if task.allowed is not None:
                values = jnp.where(task.allowed(st), values, -jnp.inf)
            a = jnp.argmax(values).astype(jnp.int32)
            nxt = task.step(st, a)
            return jax.tree.map(lambda n, o: jnp.where(task.status(st) == RUNNING, n, o), nxt,
                                st)

        return task.status(jax.lax.fori_loop(0, horizon - 1, body, st))

    return jax.vmap(one)(x0, first)


_rollouts_jit = jax.jit(_rollouts, static_argnums=(4,))


def verified_basin(task, q, states, horizon: int, table: int = 0, chunk: int = 1 << 16
                   ) -> np.ndarray:
    """Verified basin membership of points ``states`` (P, n) under ``q`` (T, S, A) or (S, A).

    Returns (P,) bool: True where some first action followed by ``table``'s greedy policy
    reaches GOAL within ``horizon`` decisions (module docstring). ``task`` is the learning
    task (``jaxbasin.tasks``; ``task.at(point)`` gives the state at a point); rollouts run
    in chunks of ``chunk``. A first action the task does not allow at the point counts as
    not reaching the goal."""
    if horizon < 1:
        raise ValueError(f"horizon must be a positive integer, got {horizon}")
    q = np.asarray(q)
    q0 = jnp.asarray(q[table] if q.ndim == 3 else q)
    states = np.asarray(states, np.float32)
    n_points, n_actions = states.shape[0], int(q0.shape[-1])
    x0 = np.repeat(states, n_actions, axis=0)
    first = np.tile(np.arange(n_actions, dtype=np.int32), n_points)
    status = np.empty(x0.shape[0], np.int32)
    for lo in range(0, x0.shape[0], chunk):
        hi = min(lo + chunk, x0.shape[0])
        pad = chunk - (hi - lo) if x0.shape[0] > chunk else 0  # one compiled shape
        xs = np.concatenate([x0[lo:hi], np.repeat(x0[:1], pad, 0)])
        fs = np.concatenate([first[lo:hi], np.zeros(pad, np.int32)])
        out = np.asarray(_rollouts_jit(task, q0, jnp.asarray(xs), jnp.asarray(fs), horizon))
        status[lo:hi] = out[: hi - lo]
    reached = status.reshape(n_points, n_actions) == GOAL
    if task.allowed is not None:
        allowed = np.asarray(jax.jit(jax.vmap(lambda x: task.allowed(task.at(x))))(
            jnp.asarray(states)))
        reached &= allowed
    return reached.any(axis=1)
