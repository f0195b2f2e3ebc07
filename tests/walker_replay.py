"""Actuated compass-walker episodes replayed in jaxbasin and in the scipy oracle
(``walker_oracle``), for the replay test and ``benchmarks/replay_walker.py`` (issue 10).

Quantized PD swing-leg control: torque K(φ_ref - φ) - 2√K φ' rounded to the nearest of the
walker's 19 levels on ±15 (gains K in [10, 200], so it often saturates: the strong torques
where heel strikes were lost), from random double-stance slice points, at learning settings
(decisions of 0.3132 τ, four RK4 steps each, float32).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import walker_oracle as oracle

from jaxbasin.core.system import RUNNING
from jaxbasin.simulate import decision_step, initial_state
from jaxbasin.systems.compass_walker.dynamics import CompassWalker


def pd_indices(x, gain, ref, levels, xp):
    """Indices (...,) of the levels nearest to the PD torque at states x (..., 4)."""
    torque = gain * (ref - x[..., 1]) - 2.0 * xp.sqrt(gain) * x[..., 3]
    return xp.clip(xp.round((torque - levels[0]) / (levels[1] - levels[0])), 0,
                   len(levels) - 1).astype(xp.int32)


def replay(n: int, seed: int = 2, horizon: int = 10) -> dict:
    """Outcomes of ``n`` episodes both ways: ``got``/``want`` (n,) statuses and
    ``t_got``/``t_want`` (n,) end times (jaxbasin / scipy), with the episodes' ``theta``,
    ``dtheta``, ``gain`` and ``ref``."""
    walker = CompassWalker()
    levels = np.asarray(walker.torques)
    rng = np.random.default_rng(seed)
    theta, dtheta = rng.uniform(0.05, 0.8, n), rng.uniform(-1.2, 0.0, n)
    gain, ref = rng.uniform(10.0, 200.0, n), rng.uniform(-0.7, -0.2, n)
    x0 = np.asarray(walker.slice_to_state(jnp.asarray(theta, jnp.float32),
                                          jnp.asarray(dtheta, jnp.float32)))

    @jax.jit
    def run(x0, gain, ref):
        def one(x, k, r):
            def body(st, _):
                return decision_step(walker, st, pd_indices(st.x, k, r, levels, jnp)), None
            st = jax.lax.scan(body, initial_state(x), None, length=horizon)[0]
            return st.status, st.t
        return jax.vmap(one)(x0, gain, ref)

    got, t_got = map(np.asarray, run(jnp.asarray(x0), jnp.asarray(gain, jnp.float32),
                                     jnp.asarray(ref, jnp.float32)))
    want, t_want = np.zeros(n, int), np.zeros(n)
    for i in range(n):
        y, t, status = x0[i].astype(float), 0.0, RUNNING
        for _ in range(horizon):
            status, y, dt = oracle.decision(y, levels[pd_indices(y, gain[i], ref[i], levels, np)],
                                            float(walker.interval))
            t += dt
            if status != RUNNING:
                break
        want[i], t_want[i] = status, t
    return {"got": got, "want": want, "t_got": t_got, "t_want": t_want, "theta": theta,
            "dtheta": dtheta, "gain": gain, "ref": ref}
