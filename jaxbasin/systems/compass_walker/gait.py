"""Passive gaits of the compass walker: the step-to-step map, its fixed points and stability.

The step map P takes a post-heel-strike state on the double-stance slice, (θ, θ'), to the
next one (Garcia et al. 1998). A period-one gait is a fixed point of P, found by Newton's
method with the Jacobian from ``jax.jacfwd`` through the hybrid integrator; its stability is
given by the eigenvalues of that Jacobian (Garcia's -0.1912 ± 0.5563i came from finite
differences; the exact values at γ = 0.009 are -0.19010 ± 0.55760i, docs/systems.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.system import GOAL
from jaxbasin.simulate.hybrid import initial_state, integrate_until_stop

from .dynamics import CompassWalker


def step_map(walker: CompassWalker, z, h: float = 0.01, max_time: float = 20.0):
    """One passive step: z = (θ, θ') on the slice -> (next (θ, θ'), step period τ, status).

    ``walker`` must have ``heel_strike_ends=True`` (the default). ``h`` is the RK4 step (τ).
    """
    x0 = walker.slice_to_state(z[0], z[1])
    st = integrate_until_stop(walker, initial_state(x0), 0.0, h, int(np.ceil(max_time / h)))
    return jnp.stack([st.x[0], st.x[2]]), st.t, st.status


@dataclass(frozen=True)
class Gait:
    """A period-one gait: post-impact slice state, full state, period (τ), eigenvalues."""

    theta: float
    dtheta: float
    state: np.ndarray
    period: float
    eigenvalues: np.ndarray
    newton_iterations: int


def find_period_one_gait(walker: CompassWalker, guess=(0.2, -0.2), h: float = 0.01,
                         tol: float = 1e-11, max_iter: int = 20) -> Gait:
    """Newton iteration for P(z) = z on the double-stance slice (use float64 for tight tol).

    Raises ``RuntimeError`` if the iteration leaves the basin or does not converge.
    """
    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32

    # One compilation: the map's Jacobian with the map itself (next z, period, status) as
    # auxiliary output, for the Newton steps and for the eigenvalues at the end.
    @jax.jit
    def jacobian_and_map(z):
        def next_z(z):
            out = step_map(walker, z, h)
            return out[0], out

        return jax.jacfwd(next_z, has_aux=True)(z)

    z = jnp.asarray(guess, dtype)
    eye = jnp.eye(2, dtype=dtype)
    for it in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        jac, (z_next, _, _) = jacobian_and_map(z)
        dz = jnp.linalg.solve(jac - eye, z - z_next)
        z = z + dz
        if float(jnp.max(jnp.abs(dz))) < tol:
            break
    else:
        raise RuntimeError(f"gait Newton iteration did not converge in {max_iter} steps")
    jac, (z_next, period, status) = jacobian_and_map(z)
    if int(status) != GOAL:
        raise RuntimeError("the gait candidate does not complete a step")
    return Gait(
        theta=float(z[0]),
        dtheta=float(z[1]),
        state=np.asarray(walker.slice_to_state(z[0], z[1])),
        period=float(period),
        eigenvalues=np.linalg.eigvals(np.asarray(jac)),
        newton_iterations=it,
    )
