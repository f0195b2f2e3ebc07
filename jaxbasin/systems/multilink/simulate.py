"""Time-stepped runs of the four- and seven-link walkers as plain arrays (thesis
§2.3.2-2.3.3): states, contacts, residuals and the stick-figure points of every step."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.simulate import timestepping as ts

from .push_recovery import PUSH_DT, multilink_settings


def simulate_multilink(walker, q0=None, v0=None, t_final: float = 1.0, dt: float = PUSH_DT,
                    u=None) -> dict:
    """Time-step a walker (default: standing at rest in its stance) as plain arrays.

    Returns: dict with ``t`` (n+1,), ``q``, ``v`` (n+1, dof), ``contacts`` (n+1, nc) bool
    (closed at each step's midpoint), ``points`` (n+1, len(contact_names), 2),
    ``residual``, ``status`` (n+1,)."""
    settings = multilink_settings(walker, dt)
    q0 = walker.stance_q(jnp.float32) if q0 is None else jnp.asarray(q0, jnp.float32)
    v0 = jnp.zeros_like(q0) if v0 is None else jnp.asarray(v0, jnp.float32)
    s0 = ts.initial_state(walker, q0, v0)
    n = max(1, int(round(t_final / dt)))
    _, tr = ts.simulate(walker, settings, s0, n, None if u is None else jnp.asarray(u))
    bits = np.asarray(tr.closed)[:, None] >> np.arange(walker.n_contacts)
    closed = np.concatenate([np.zeros((1, walker.n_contacts), bool), (bits & 1).astype(bool)])
    q = np.concatenate([np.asarray(q0)[None], np.asarray(tr.q)])
    v = np.concatenate([np.asarray(v0)[None], np.asarray(tr.v)])
    points = np.asarray(jax.jit(jax.vmap(walker.contact_points))(jnp.asarray(q)))
    return {"t": np.arange(n + 1) * dt, "q": q, "v": v, "contacts": closed,
            "points": points, "residual": np.concatenate([[0.0], np.asarray(tr.residual)]),
            "status": np.concatenate([[0], np.asarray(tr.status)])}
