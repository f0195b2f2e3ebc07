"""Walking runs of the three-contact walker as plain arrays (thesis §2.3.1, §6.3 Fig.
6.14): states, contact configuration of every step, strikes, residuals."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.system import check_range
from jaxbasin.simulate import timestepping as ts

from .dynamics import CompassContact
from .stepper import (
    contact_walker_settings,
    walker_state,
    walker_step,
)


def simulate_contact_walker(theta: float = 0.2, dtheta: float = -0.2, t_final: float = 12.0, *,
                    walker: CompassContact | None = None,
                    settings: ts.TimeStepSettings | None = None, torque: float = 0.0,
                    dtype: str = "float32", state=None) -> dict:
    """A walking run from a double-stance state, step after step (``walk_step``: the legs
    are relabelled at every strike, so contact 0 is always the stance foot).

    ``state``: ``(q, v)`` (4,) each, a start anywhere (``theta``, ``dtheta`` are then
    ignored; the swing-foot latch is armed if that foot is clear in front, ``walker_state``).

    Returns:
      dict of NumPy arrays: ``t`` (n+1,) τ, ``q``, ``v`` (n+1, 4), ``contacts`` (n+1, 3)
      bool (stance foot, swing foot, hip closed at each step's midpoint; False at t = 0),
      ``modes`` (n+1,) the int32 bitmask, ``strikes`` (n+1,) bool (the step was a heel
      strike, the legs swapped after it), ``status`` (n+1,), ``residual`` (n+1,) the
      contact solver's (0 at t = 0), ``reduced`` (n+1, 4)
      the ODE walker's (θ, φ, θ', φ'), ``hip`` (n+1, 2), ``swing_foot`` (n+1, 2) in the
      slope frame.
    """
    walker = CompassContact() if walker is None else walker
    settings = contact_walker_settings() if settings is None else settings
    check_range("t_final", t_final, 0.0, 1e4, low_open=True)
    n = max(1, int(round(t_final / float(settings.dt))))
    with jax.enable_x64(dtype == "float64"):
        jdt = jnp.float64 if dtype == "float64" else jnp.float32
        if state is None:
            q, v = walker.slice_to_state(jnp.asarray(theta, jdt), jnp.asarray(dtheta, jdt))
        else:
            q, v = (jnp.asarray(np.reshape(a, (4,)), jdt) for a in state)
        u = walker.hip_torque(torque, jdt)

        @jax.jit
        def run(s0):
            def body(s, _):
                nxt, strike = walker_step(walker, settings, s, u)
                return nxt, (nxt.ts, strike)

            return jax.lax.scan(body, s0, None, length=n)

        _, (traj, strikes) = run(walker_state(walker, q, v))
        s0 = ts.initial_state(walker, q, v)
        traj = jax.tree.map(np.asarray, traj)
        s0 = jax.tree.map(np.asarray, s0)
        pts = jax.vmap(walker.points)(jnp.asarray(np.concatenate([s0.q[None], traj.q])))
        red = jax.vmap(walker.reduced)(jnp.asarray(np.concatenate([s0.q[None], traj.q])),
                                       jnp.asarray(np.concatenate([s0.v[None], traj.v])))

    def stack(a, b):
        return np.concatenate([np.asarray(a)[None], np.asarray(b)], axis=0)

    modes = stack(np.int32(0), traj.closed)
    contacts = (modes[:, None] >> np.arange(3)) & 1 == 1
    return {"t": np.arange(n + 1) * float(settings.dt), "q": stack(s0.q, traj.q),
            "v": stack(s0.v, traj.v), "contacts": contacts, "modes": modes,
            "strikes": stack(False, np.asarray(strikes)), "status": stack(s0.status,
                                                                          traj.status),
            "residual": stack(np.zeros((), np.asarray(traj.residual).dtype), traj.residual),
            "reduced": np.asarray(red), "hip": np.asarray(pts[0]),
            "swing_foot": np.asarray(pts[2]), "dt": float(settings.dt)}
