"""Time-stepped runs of the two carts (thesis §2.4.1): the Moreau midpoint rule in chunks
of steps, as plain arrays, the thesis's figure data and the convergence of the errors
against the exact solution as dt shrinks."""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.numerics import loglog_slope
from jaxbasin.core.system import check_range
from jaxbasin.simulate import timestepping as ts

from .dynamics import THESIS_INITIAL_Q, THESIS_INITIAL_V, TwoCarts
from .exact import (
    ExactSolution,
    errors_against_exact,
    exact_solution,
    with_exact,
)

DTYPES = ("float32", "float64")


#: Steps per jitted ``lax.scan`` call of ``simulate_two_carts`` (its compile-time shape).
CHUNK_STEPS = 2000


def n_steps_for(dt: float, t_final: float) -> int:
    """Number of steps of size ``dt`` that reach ``t_final`` (rounded to the nearest)."""
    return max(1, int(round(t_final / dt)))


def simulate_two_carts(dt: float = 1e-3, t_final: float = 60.0, *,
                       carts: TwoCarts | None = None, q0=THESIS_INITIAL_Q,
                       v0=THESIS_INITIAL_V, dtype: str = "float32",
                       iterations: int = 50) -> dict:
    """Time-step the two carts with Moreau's midpoint rule (thesis §2.4.1, Fig. 2.8–2.10).

    Args:
      dt: step (s), in (0, 1].
      t_final: end time (s), in (0, 1e4]; ``n = round(t_final / dt)`` steps are taken.
      carts: parameters (default: thesis Fig. 2.6).
      q0, v0: initial positions / velocities (m, m/s), default thesis Fig. 2.7.
      dtype: 'float32' (JAX's default) or 'float64' (runs under ``jax.enable_x64``).
      iterations: prox-solver sweeps per step.

    Returns:
      dict of NumPy arrays: ``t`` (n+1,) s, ``q`` (n+1, 2) m (x1, x2), ``v`` (n+1, 2) m/s,
      ``impulse`` (n+1,) N s (the wall impulse Λ_N of the step ending at ``t[k]``; 0 at
      ``t[0]``), ``closed`` (n+1,) int32 contact bitmask, ``residual`` (n+1,) m/s,
      ``status`` (n+1,) int32, and ``dt`` ().
    """
    check_range("dt", dt, 0.0, 1.0, low_open=True)
    check_range("t_final", t_final, 0.0, 1e4, low_open=True)
    if dtype not in DTYPES:
        raise ValueError(f"dtype must be one of {DTYPES}, got {dtype!r}")
    carts = TwoCarts() if carts is None else carts
    settings = ts.TimeStepSettings(dt=dt, iterations=iterations)
    n = n_steps_for(dt, t_final)
    with jax.enable_x64(dtype == "float64"):
        jdt = jnp.float64 if dtype == "float64" else jnp.float32
        s0 = ts.initial_state(carts, jnp.asarray(q0, jdt), jnp.asarray(v0, jdt))
        # fixed-length chunks: one compilation serves every dt and t_final
        state, chunks = s0, []
        for _ in range(-(-n // CHUNK_STEPS)):
            state, traj = ts.simulate(carts, settings, state, CHUNK_STEPS)
            chunks.append(jax.tree_util.tree_map(np.asarray, traj))
        traj = jax.tree_util.tree_map(lambda *a: np.concatenate(a)[:n], *chunks)
        s0 = jax.tree_util.tree_map(np.asarray, s0)

    def stack(first, rest):
        return np.concatenate([first[None], rest], axis=0)

    return {
        "t": np.arange(n + 1) * float(dt),
        "q": stack(s0.q, traj.q),
        "v": stack(s0.v, traj.v),
        "impulse": stack(s0.impulse_n[0], traj.impulse_n[:, 0]),
        "closed": stack(s0.closed, traj.closed),
        "residual": stack(s0.residual, traj.residual),
        "status": stack(s0.status, traj.status),
        "dt": np.asarray(float(dt)),
    }


def convergence_study(dts: Sequence[float] = (4e-3, 2e-3, 1e-3, 5e-4), t_final: float = 60.0,
                      *, dtype: str = "float64", carts: TwoCarts | None = None,
                      exact: ExactSolution | None = None) -> dict:
    """Errors of ``simulate_two_carts`` against ``exact_solution`` for each step ``dt``.

    Returns: dict with ``dt`` (k,), ``q_max``, ``q_mean``, ``v_l1``, ``impulse_l1``,
    ``impulse_total``, ``penetration`` (k,)
    arrays (``errors_against_exact``), their log-log slopes ``slope_q_max`` etc., ``t_final``
    and ``dtype``.
    """
    carts = TwoCarts() if carts is None else carts
    exact = exact_solution(carts, t_final=t_final) if exact is None else exact
    rows = [errors_against_exact(simulate_two_carts(dt, t_final, carts=carts, dtype=dtype),
                                 exact) for dt in dts]
    out = {"dt": np.asarray(dts, np.float64), "t_final": t_final, "dtype": dtype}
    for key in ("q_max", "q_mean", "v_l1", "impulse_l1", "impulse_total", "penetration"):
        out[key] = np.array([r[key] for r in rows])
    for key in ("q_max", "q_mean", "v_l1", "impulse_l1"):
        out["slope_" + key] = loglog_slope(out["dt"], out[key])
    return out


def thesis_figures_data(dt: float = 1e-3, t_final: float = 60.0, *, dtype: str = "float32",
                        exact: ExactSolution | None = None) -> dict:
    """Everything the thesis's Fig. 2.8–2.10 show: the time-stepped run (thesis parameters)
    with the exact solution at the same times (``with_exact``)."""
    run = simulate_two_carts(dt, t_final, dtype=dtype)
    exact = exact_solution(t_final=t_final) if exact is None else exact
    return with_exact(run, exact)
