"""The hand-vectorized NumPy twin of the three-contact compass walker's Moreau step, and the
throughput measurement of ``jaxbasin bench compass-contact`` (JAX against it, same run).

The twin does over a batch, in NumPy, what ``jaxbasin.systems.compass_contact.stepper.walker_step``
(``swap=False``, the one-step task's step) does per instance under ``vmap``:

- midpoint ``q_M = q_A + ½Δt v_A``; at ``q_M`` the closed-form mass matrix ``M(q)`` and
  ``h(q, v) = u - H`` (derived by hand below; ``tests/test_bench_walkers.py`` checks them
  against the model's AD ones), and the contact directions ``W_N``, ``W_T`` in the model's
  contact frames ('leg': foot impulses along and across the leg, the hip in the slope
  frame; or 'slope');
- the gaps with the swing foot's enabling rule (armed latch, ``θ_st < 0 < θ_sw``, else
  ``SCUFF_GAP``) and the gap margin;
- ``M⁻¹ [Δt h, W]`` by an unrolled Cholesky factorization, the Delassus matrix and offset;
- the same contact-by-contact Gauss–Seidel sweeps (``coulomb_contact_solve``: open, stick,
  slide; relaxation and projection on the friction cone), warm-started from the previous
  step's impulses, the same fixed sweep count, the prox residual, ``UNSOLVED`` and the
  freeze of a trajectory that is not running;
- the latch update ``armed |= swing foot clear in front``.

``decision=True`` adds what ``ContactWalkerTask.step`` adds per Moreau step (the one-step
outcome, ``walker_outcome``: FAIL at a fall or a lift-off (``lifted_off``: the stance
contact open, or closed with no normal impulse), GOAL at a heel strike; a terminal state is frozen,
latch included). The mass matrix of the model (point masses 1 at the hip and β at each
foot; coordinates ``q = (x, y, θ_st, θ_sw)`` with the base at the stance foot):

    M = [[m, 0, -(1+β) cos a, β cos b],
         [0, m, -(1+β) sin a, β sin b],
         [.., .., 1 + β, -β cos(a - b)],
         [.., .., .., β]]                      (m = 1 + 2β, a = θ_st, b = θ_sw)

and ``H`` = centrifugal terms ``Σ m_i J_iᵀ J̇_i q̇`` + ``∂P/∂q`` with gravity
``(sin γ, -cos γ)`` in the slope frame.

The figure of ``measure`` is decisions per second (``batch × decisions / s``; a decision is
``steps`` Moreau steps) and instance-steps per second, the median of ``repeats`` runs
after a warm-up, the NumPy run made right after each JAX run (``paired_ratios``: JAX/NumPy
per pair, so a change of machine load hits both sides of a pair alike). The JAX side is
``jax.jit`` of a ``fori_loop`` over decisions of ``vmap(ContactWalkerTask.step)`` (the
learning task's decision, exactly), the task a ``jit`` argument, keeping only the final
state. float32 on both sides.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from jaxbasin.core.system import FAIL, GOAL, RUNNING, UNSOLVED

from .dynamics import ARM_CLEARANCE, SCUFF_GAP


class NumpyCompassContact:
    """Moreau steps of a batch of three-contact compass walkers, NumPy over the batch
    (module docstring). Computes in the dtype of the ``q``, ``v`` it is given."""

    def __init__(self, walker, settings, decision: bool = False):
        self.slope = float(walker.slope)
        self.beta = float(walker.leg_mass)
        self.mu = float(walker.friction)
        self.frame = walker.contact_frame
        self.dt = float(settings.dt)
        self.iterations = int(settings.iterations)
        self.tolerance = float(settings.tolerance)
        self.relaxation = float(settings.relaxation)
        self.gap_tolerance = float(settings.gap_tolerance)
        self.warm_start = bool(settings.warm_start)
        law = walker.law
        self.e_n, self.e_t = float(law.restitution_n), float(law.restitution_t)
        self.decision = decision

    # -- the model -------------------------------------------------------------------------
    def mass_matrix(self, q):
        """``M(q)`` as a (4, 4, n) array."""
        dt = q.dtype
        b = dt.type(self.beta)
        one = dt.type(1.0)
        a_, b_ = q[2], q[3]
        ca, sa, cb, sb = np.cos(a_), np.sin(a_), np.cos(b_), np.sin(b_)
        n = q.shape[1]
        m = np.empty((4, 4, n), dt)
        m[0, 0] = m[1, 1] = one + 2 * b
        m[0, 1] = m[1, 0] = 0.0
        m[0, 2] = m[2, 0] = -(one + b) * ca
        m[1, 2] = m[2, 1] = -(one + b) * sa
        m[0, 3] = m[3, 0] = b * cb
        m[1, 3] = m[3, 1] = b * sb
        m[2, 2] = one + b
        m[2, 3] = m[3, 2] = -b * (ca * cb + sa * sb)
        m[3, 3] = b
        return m

    def forces(self, q, v, torque):
        """``h = u - H(q, v)`` as a (4, n) array; ``torque`` (n,) the hip torque in the ODE
        walker's units (``CompassContact.hip_torque``: ``+T β`` on θ_st, ``-T β`` on θ_sw)."""
        dt = q.dtype
        b = dt.type(self.beta)
        one = dt.type(1.0)
        gx, gy = -np.sin(dt.type(self.slope)), np.cos(dt.type(self.slope))
        a_, b_ = q[2], q[3]
        ca, sa, cb, sb = np.cos(a_), np.sin(a_), np.cos(b_), np.sin(b_)
        wa2, wb2 = v[2] * v[2], v[3] * v[3]
        s_ba = sb * ca - cb * sa  # sin(b - a)
        m = one + 2 * b
        h = np.empty((4,) + q.shape[1:], dt)
        h[0] = -((one + b) * sa * wa2 - b * sb * wb2) - m * gx
        h[1] = -(-(one + b) * ca * wa2 + b * cb * wb2) - m * gy
        h[2] = -(b * s_ba * wb2) - (one + b) * (-ca * gx - sa * gy)
        h[3] = -(-b * s_ba * wa2) - b * (cb * gx + sb * gy)
        tq = torque.astype(dt) * b
        h[2] += tq
        h[3] -= tq
        return h

    def directions(self, q):
        """``W = [W_N W_T]`` as a (4, 6, n) array (columns: N stance, swing, hip; T ...)."""
        dt = q.dtype
        n = q.shape[1]
        a_, b_ = q[2], q[3]
        ca, sa, cb, sb = np.cos(a_), np.sin(a_), np.cos(b_), np.sin(b_)
        w = np.zeros((4, 6, n), dt)
        if self.frame == "leg":
            w[0, 0], w[1, 0] = -sa, ca                       # stance N: (-sa, ca) at the base
            w[0, 1], w[1, 1], w[2, 1] = -sb, cb, sb * ca - cb * sa  # swing N, sin(b - a)
            w[1, 2], w[2, 2] = 1.0, -sa                      # hip N: slope normal
            w[0, 3], w[1, 3] = ca, sa                        # stance T
            w[0, 4], w[1, 4] = cb, sb                        # swing T
            w[2, 4], w[3, 4] = -(ca * cb + sa * sb), cb * cb + sb * sb
            w[0, 5], w[2, 5] = 1.0, -ca                      # hip T
        else:
            w[1, 0] = 1.0
            w[1, 1], w[2, 1], w[3, 1] = 1.0, -sa, sb
            w[1, 2], w[2, 2] = 1.0, -sa
            w[0, 3] = 1.0
            w[0, 4], w[2, 4], w[3, 4] = 1.0, -ca, cb
            w[0, 5], w[2, 5] = 1.0, -ca
        return w

    def heights(self, q):
        """Heights of stance foot, swing foot, hip above the slope, (3, n)."""
        ca, cb = np.cos(q[2]), np.cos(q[3])
        y = q[1]
        return y, y + ca - cb, y + ca

    def clear_in_front(self, q):
        return (q[3] > q[2]) & (self.heights(q)[1] > q.dtype.type(ARM_CLEARANCE))

    # -- the step ------------------------------------------------------------------------
    def initial(self, q, v):
        """The state dict of ``walker_state`` for ``q``, ``v`` (n, 4)."""
        q = np.ascontiguousarray(np.asarray(q).T)
        v = np.ascontiguousarray(np.asarray(v, q.dtype).T)
        n = q.shape[1]
        zeros3 = np.zeros((3, n), q.dtype)
        return {"q": q, "v": v, "t": np.zeros(n, q.dtype), "status": np.zeros(n, np.int32),
                "impulse_n": zeros3, "impulse_t": zeros3.copy(),
                "closed": np.zeros(n, np.int32), "residual": np.zeros(n, q.dtype),
                "armed": self.clear_in_front(q)}

    def step(self, s, torque):
        """One step (``walker_step`` with ``swap=False``; with ``decision``, also the task's
        outcome and freeze). ``s``: state dict (arrays (4, n), (3, n), (n,)); returns the
        next one."""
        q_a, v_a = s["q"], s["v"]
        f = q_a.dtype.type
        dt = f(self.dt)
        half = f(0.5) * dt
        q_m = q_a + half * v_a
        mass = self.mass_matrix(q_m)
        force = self.forces(q_m, v_a, torque)
        w = self.directions(q_m)
        # M⁻¹ [Δt h, W]: unrolled Cholesky, the 7 right-hand sides together
        rhs = np.concatenate([(dt * force)[:, None], w], axis=1)  # (4, 7, n)
        low = [[None] * 4 for _ in range(4)]
        for j in range(4):
            d = mass[j, j] - sum(low[j][k] * low[j][k] for k in range(j))
            low[j][j] = np.sqrt(d)
            for i in range(j + 1, 4):
                low[i][j] = (mass[i, j] - sum(low[i][k] * low[j][k] for k in range(j))) \
                    / low[j][j]
        y = [None] * 4
        for i in range(4):
            y[i] = (rhs[i] - sum(low[i][k] * y[k] for k in range(i))) / low[i][i]
        x = [None] * 4
        for i in reversed(range(4)):
            x[i] = (y[i] - sum(low[k][i] * x[k] for k in range(i + 1, 4))) / low[i][i]
        sol = np.stack(x)                       # (4, 7, n)
        v_free = v_a + sol[:, 0]
        minv_w = sol[:, 1:]                     # (4, 6, n)
        g = np.einsum("kin,kjn->ijn", w, minv_w, optimize=False)  # (6, 6, n)
        wt_vf = np.einsum("kin,kn->in", w, v_free)
        wt_va = np.einsum("kin,kn->in", w, v_a)
        rest = np.array([self.e_n] * 3 + [self.e_t] * 3, q_a.dtype)[:, None]
        c = wt_vf + rest * wt_va                # (6, n)

        # gaps at the midpoint, the swing foot's enabling rule
        h_st, h_sw, h_hip = self.heights(q_m)
        enabled = s["armed"] & (q_m[2] < 0) & (q_m[3] > 0)
        h_sw = np.where(enabled, h_sw, f(SCUFF_GAP))
        gtol = f(self.gap_tolerance)
        closed = np.stack([h_st - gtol <= 0, h_sw - gtol <= 0, h_hip - gtol <= 0])  # (3, n)

        lam_n, lam_t, residual = self.solve(g, c, closed, s["impulse_n"], s["impulse_t"])
        lam = np.concatenate([lam_n, lam_t])    # (6, n)
        v_e = v_free + np.einsum("kin,in->kn", minv_w, lam)
        q_e = q_m + half * v_e
        status = np.where(residual <= f(self.tolerance), RUNNING, UNSOLVED).astype(np.int32)
        bits = (closed[0].astype(np.int32) | (closed[1].astype(np.int32) << 1)
                | (closed[2].astype(np.int32) << 2))
        running = s["status"] == RUNNING
        if self.decision:
            lifted = ((bits & 1) == 0) | (lam_n[0] <= 0)  # open, or closed carrying nothing
            struck = ((bits & 2) != 0) & (lam_n[1] > 0)
            fell = (bits & 4) != 0
            outcome = np.where(lifted, FAIL, RUNNING)
            outcome = np.where(struck, GOAL, outcome)
            outcome = np.where(fell, FAIL, outcome)
            status = np.where(status == RUNNING, outcome, status).astype(np.int32)
        new = {"q": np.where(running, q_e, q_a), "v": np.where(running, v_e, v_a),
               "t": np.where(running, s["t"] + dt, s["t"]),
               "status": np.where(running, status, s["status"]),
               "impulse_n": np.where(running, lam_n, s["impulse_n"]),
               "impulse_t": np.where(running, lam_t, s["impulse_t"]),
               "closed": np.where(running, bits, s["closed"]),
               "residual": np.where(running, residual, s["residual"])}
        armed = s["armed"] | self.clear_in_front(new["q"])
        new["armed"] = np.where(running, armed, s["armed"]) if self.decision else armed
        return new

    def solve(self, g, c, closed, lam_n0, lam_t0):
        """The contact-by-contact Gauss–Seidel sweeps (``solve_contact_impulses``) on
        ``G`` (6, 6, n), ``c`` (6, n), ``closed`` (3, n); returns ``(Λ_N, Λ_T, residual)``."""
        f = c.dtype.type
        mu = f(self.mu)
        alpha = f(self.relaxation)
        tiny = np.finfo(c.dtype).tiny
        zero = f(0.0)
        if self.warm_start:
            lam = np.concatenate([np.where(closed, lam_n0, zero), np.where(closed, lam_t0, zero)])
        else:
            lam = np.zeros((6,) + c.shape[1:], c.dtype)
        gd = [g[i, i] for i in range(6)]
        for _ in range(self.iterations):
            for i in range(3):
                j = 3 + i
                g_nn, g_nt, g_tt = gd[i], g[i, j], gd[j]
                li, lj = lam[i], lam[j]
                c_n = (np.einsum("kn,kn->n", g[i], lam) + c[i]) - g_nn * li - g_nt * lj
                c_t = (np.einsum("kn,kn->n", g[j], lam) + c[j]) - g_nt * li - g_tt * lj
                ln, lt = coulomb_contact_solve(g_nn, g_nt, g_tt, c_n, c_t, mu, tiny)
                ln, lt = project_friction_cone(li + alpha * (ln - li), lj + alpha * (lt - lj),
                                               mu)
                lam[i] = np.where(closed[i], ln, zero)
                lam[j] = np.where(closed[i], lt, zero)
        diag = np.stack(gd)
        r = f(1.0) / np.maximum(diag, tiny)
        xi = np.einsum("ikn,kn->in", g, lam) + c
        lam_n, lam_t = lam[:3], lam[3:]
        res = np.abs(lam_n - np.maximum(lam_n - r[:3] * xi[:3], zero)) / r[:3]
        bound = mu * lam_n
        res_t = np.abs(lam_t - np.clip(lam_t - r[3:] * xi[3:], -bound, bound)) / r[3:]
        res = np.maximum(res, np.where(diag[3:] > 0, res_t, zero))
        residual = np.max(np.where(closed, res, zero), axis=0)
        return lam_n.copy(), lam_t.copy(), residual

    def run(self, s, torque, n_steps: int):
        """``n_steps`` steps from state dict ``s`` with hip torques ``torque`` (n,)."""
        for _ in range(n_steps):
            s = self.step(s, torque)
        return s


def coulomb_contact_solve(g_nn, g_nt, g_tt, c_n, c_t, mu, tiny):
    """NumPy of ``jaxbasin.mechanics.contacts.coulomb_contact_solve`` (same branches)."""
    f = c_n.dtype.type
    inv_nn = f(1.0) / np.maximum(g_nn, tiny)
    schur = g_tt - g_nt * g_nt * inv_nn
    stick_t = (g_nt * c_n * inv_nn - c_t) / np.where(schur > 0, schur, f(1.0))
    stick_n = -(c_n + g_nt * stick_t) * inv_nn
    stick_ok = (schur > 0) & (stick_n >= 0) & (np.abs(stick_t) <= mu * stick_n)
    den_p = g_nn + mu * g_nt
    den_m = g_nn - mu * g_nt
    slide_p = -c_n / np.maximum(den_p, tiny)
    slide_m = -c_n / np.maximum(den_m, tiny)
    xi_tp = (g_nt + mu * g_tt) * slide_p + c_t
    xi_tm = (g_nt - mu * g_tt) * slide_m + c_t
    ok_p = (den_p > 0) & (xi_tp <= 0)
    ok_m = (den_m > 0) & (xi_tm >= 0)
    prefer_p = ok_p | (~ok_m & (np.abs(xi_tp) <= np.abs(xi_tm)) & (den_p > 0))
    prefer_p = prefer_p | (den_m <= 0)
    slide_n = np.where(prefer_p, slide_p, slide_m)
    slide_t = np.where(prefer_p, mu, -mu) * slide_n
    lam_n = np.where(stick_ok, stick_n, slide_n)
    lam_t = np.where(stick_ok, stick_t, slide_t)
    null_t = g_tt <= 0
    lam_n = np.where(null_t, -c_n * inv_nn, lam_n)
    lam_t = np.where(null_t, f(0.0), lam_t)
    open_ = c_n >= 0
    return np.where(open_, f(0.0), lam_n), np.where(open_, f(0.0), lam_t)


def project_friction_cone(lam_n, lam_t, mu):
    """NumPy of ``jaxbasin.mechanics.contacts.project_friction_cone``."""
    f = lam_n.dtype.type
    inside = np.abs(lam_t) <= mu * lam_n
    s = np.where(lam_t >= 0, f(1.0), f(-1.0))
    along = np.maximum(lam_n + mu * np.abs(lam_t), f(0.0)) / (f(1.0) + mu * mu)
    return np.where(inside, lam_n, along), np.where(inside, lam_t, s * mu * along)


def bench_task(batch: int):
    """The benchmarked decision task: ``contact_walker_setup``'s (``jaxbasin learn
    compass-contact``: dt = 1e-2 τ, 31 Moreau steps per decision, 20 sweeps, 19 torques)."""
    from .problem import contact_walker_setup

    return contact_walker_setup(batch=batch).task


def initial_batch(task, batch: int, seed: int = 0):
    """``(starts (batch, 8) float32, actions (batch,) int32)``: the task's starts (uniform on
    the double-stance slice) and a random action per instance, held over the run."""
    import jax
    import jax.numpy as jnp

    rng = np.random.default_rng(seed)
    u = jnp.asarray(rng.uniform(size=(batch, task.sampler.n_uniforms)), jnp.float32)
    points = np.asarray(jax.vmap(task.sampler.sample)(u), np.float32)
    return points, rng.integers(0, task.n_actions, batch).astype(np.int32)


def jax_runner(task, batch: int, decisions: int):
    """A compiled ``f(task, points, actions) -> final WalkerState`` (``decisions`` decisions
    of ``vmap(task.step)`` in a ``fori_loop``) and its compile time (s)."""
    import jax
    import jax.numpy as jnp

    @jax.jit
    def run(task, points, actions):
        s = jax.vmap(task.at)(points)
        step = jax.vmap(task.step)
        return jax.lax.fori_loop(0, decisions, lambda _, s: step(s, actions), s)

    points, actions = initial_batch(task, batch)
    t0 = time.perf_counter()
    jax.block_until_ready(run(task, jnp.asarray(points), jnp.asarray(actions)))
    return run, time.perf_counter() - t0


def task_torques(task, actions) -> np.ndarray:
    """The hip torque (ODE walker's units) of each action, from the task's controls."""
    controls = np.asarray(task.controls, np.float32)  # (A, 4): (0, 0, T β, -T β)
    return (controls[:, 2] / np.float32(task.system.leg_mass))[actions]


def measure(batch: int, decisions: int, repeats: int = 3, seed: int = 0) -> dict:
    """JAX and NumPy decisions/s on ``batch`` walkers (module docstring)."""
    import jax
    import jax.numpy as jnp

    task = bench_task(batch)
    run, compile_s = jax_runner(task, batch, decisions)
    twin = NumpyCompassContact(task.system, task.settings, decision=True)
    points, actions = initial_batch(task, batch, seed)
    jp, ja = jnp.asarray(points), jnp.asarray(actions)
    torque = task_torques(task, actions)
    steps = int(task.steps)

    def numpy_run():
        s = twin.initial(points[:, :4], points[:, 4:])
        return twin.run(s, torque, decisions * steps)

    s0 = twin.initial(points[:, :4], points[:, 4:])
    twin.run(s0, torque, 2)  # warm-up
    jax_s, np_s = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(run(task, jp, ja))
        jax_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        numpy_run()
        np_s.append(time.perf_counter() - t0)
    work = batch * decisions
    ratios = [n / j for j, n in zip(jax_s, np_s, strict=True)]
    return {
        "batch": batch, "decisions": decisions, "steps_per_decision": steps,
        "sweeps": int(task.settings.iterations),
        "jax_compile_s": round(compile_s, 2),
        "jax_decisions_per_s": work / statistics.median(jax_s),
        "numpy_decisions_per_s": work / statistics.median(np_s),
        "jax_instance_steps_per_s": work * steps / statistics.median(jax_s),
        "numpy_instance_steps_per_s": work * steps / statistics.median(np_s),
        "paired_ratios": [round(r, 2) for r in ratios],
        "median_ratio": round(statistics.median(ratios), 2),
    }
