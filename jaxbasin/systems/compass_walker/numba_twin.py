"""The compass walker in numba (``jaxbasin.baselines.numba_q.NumbaTwin``): the decision of
``CompassWalker`` as the JAX engine takes it (``jaxbasin.simulate.hybrid``; thesis §2.3.1,
eqs. 2.30-2.35; docs/systems.md), written for speed, for the numba Q baseline
(``numba_baseline``, the walker's ``BenchPlan.numba``).

The same work as the engine, in the same float32 operation order:

- terminal sets tested on the start state (fall |θ| > π/2, over-reach |φ| > π, lift-off
  cos(θ - γ) < θ'² with ``lift_off``), then ``substeps`` RK4 steps with k1 carried over;
- per substep, the heel-strike guard g = 2θ - φ modelled by its Hermite cubic over the step
  (values and time derivatives at both ends), its first downward piece found at the cubic's
  critical points (``jaxbasin.simulate.events.downward_bracket``), the crossing estimated by
  the secant refined by one Newton step on the cubic (``hybrid._crossing_estimate``), and
  θ < 0 tested on the Hermite state there (``guard_enabled``); a step with a hit freezes the
  episode at the step's start, otherwise the step is taken and the terminal sets tested at
  its end;
- for the frozen episodes only (the engine pays this for every slot), the root on the
  cubic (quadratic-model start, two Newton steps, ``root_in_bracket``), the RK4 partial
  step to it, one Newton correction of g along the flow, and the heel-strike reset unless
  the located state is already in a terminal set (the stance foot lifted off first).

The substep loop runs over a tile's episodes with no branch (selects only), so LLVM
vectorizes it; sin and cos are ``numba_sincos`` (``jaxbasin.core.fastmath``'s). numba is
imported when the twin is first built (``walker_numba_twin``).
``tests/test_numba_twin.py`` checks the decision against
``jaxbasin.simulate.decision.decision_step`` and the learner against the engine.
"""

from __future__ import annotations

import numpy as np

from jaxbasin.baselines.numba_q import FASTMATH, NumbaTwin, numba_learn, numba_sincos
from jaxbasin.baselines.problem import F32, FAIL, GOAL, RUNNING

PENDING = -1  # frozen at a heel strike's step, located after the substeps
_KERNELS = {}


def _kernels():
    """(decide, start), compiled on first use."""
    if _KERNELS:
        return _KERNELS["decide"], _KERNELS["start"]
    import numba

    sincos32 = numba_sincos()
    njit = numba.njit
    zero, half, one, two, three, six = (F32(v) for v in (0.0, 0.5, 1.0, 2.0, 3.0, 6.0))
    half_pi, pi = F32(0.5 * np.pi), F32(np.pi)

    @njit(fastmath=FASTMATH)
    def field(th, ph, dth, dph, u, slope):
        s, c = sincos32(th - slope)
        sp = sincos32(ph)[0]
        return dth, dph, s, s + sp * (dth * dth - c) + u

    @njit(fastmath=FASTMATH)
    def terminal(th, ph, dth, slope, lift_off):
        fail = (abs(th) > half_pi) | (abs(ph) > pi)
        if lift_off:
            fail = fail | (sincos32(th - slope)[1] - dth * dth < zero)
        return np.int32(FAIL) if fail else np.int32(RUNNING)

    @njit(inline="always", fastmath=FASTMATH)
    def rk4(x0, x1, x2, x3, k1a, k1b, k1c, k1d, u, h, slope):
        hh = half * h
        k2a, k2b, k2c, k2d = field(x0 + hh * k1a, x1 + hh * k1b, x2 + hh * k1c, x3 + hh * k1d,
                                   u, slope)
        k3a, k3b, k3c, k3d = field(x0 + hh * k2a, x1 + hh * k2b, x2 + hh * k2c, x3 + hh * k2d,
                                   u, slope)
        k4a, k4b, k4c, k4d = field(x0 + h * k3a, x1 + h * k3b, x2 + h * k3c, x3 + h * k3d,
                                   u, slope)
        w = h / six
        return (x0 + w * (k1a + two * (k2a + k3a) + k4a),
                x1 + w * (k1b + two * (k2b + k3b) + k4b),
                x2 + w * (k1c + two * (k2c + k3c) + k4c),
                x3 + w * (k1d + two * (k2d + k3d) + k4d))

    @njit(fastmath=FASTMATH)
    def cubic(g0, d0, g1, d1, h):
        hd0, hd1 = h * d0, h * d1
        c2 = -three * g0 - two * hd0 + three * g1 - hd1
        c3 = two * g0 + hd0 - two * g1 + hd1
        return g0, hd0, c2, c3

    @njit(fastmath=FASTMATH)
    def horner(c0, c1, c2, c3, s):
        return ((c3 * s + c2) * s + c1) * s + c0

    @njit(fastmath=FASTMATH)
    def slope_at(c1, c2, c3, s):
        return (three * c3 * s + two * c2) * s + c1

    @njit(inline="always", fastmath=FASTMATH)
    def bracket(c0, c1, c2, c3):
        # jaxbasin.simulate.events.downward_bracket with on_guard
        a, b, c = three * c3, two * c2, c1
        disc = b * b - F32(4.0) * a * c
        sq = np.sqrt(max(disc, zero))
        qq = -half * (b + (sq if b >= zero else -sq))
        safe_q = one if qq == zero else qq
        safe_a = one if a == zero else a
        safe_b = one if b == zero else b
        r1 = qq / safe_a if a != zero else (-c / safe_b if b != zero else two)
        r2 = c / safe_q if (a != zero) & (qq != zero) else two
        real = disc >= zero
        r1 = r1 if real else two
        r2 = r2 if real else two
        lo_c = min(max(min(r1, r2), zero), one)
        hi_c = min(max(max(r1, r2), zero), one)
        v0 = c0
        v1 = horner(c0, c1, c2, c3, lo_c)
        v2 = horner(c0, c1, c2, c3, hi_c)
        v3 = horner(c0, c1, c2, c3, one)
        found = False
        lo, hi = zero, one
        piece = (v2 > zero) & (v3 <= zero)
        found = found | piece
        lo = hi_c if piece else lo
        hi = one if piece else hi
        piece = (v1 > zero) & (v2 <= zero)
        found = found | piece
        lo = lo_c if piece else lo
        hi = hi_c if piece else hi
        piece = (v0 > zero) & (v1 <= zero)
        found = found | piece
        lo = zero if piece else lo
        hi = lo_c if piece else hi
        at_start = (c0 == zero) & ((c1 < zero) | ((c1 == zero) & (
            (c2 < zero) | ((c2 == zero) & (c3 < zero)))))
        found = found | at_start
        lo = zero if at_start else lo
        hi = zero if at_start else hi
        return found, lo, hi

    @njit(fastmath=FASTMATH)
    def root(c0, c1, c2, c3, lo, hi):
        # jaxbasin.simulate.events.root_in_bracket, 2 iterations
        plo, phi = horner(c0, c1, c2, c3, lo), horner(c0, c1, c2, c3, hi)
        denom = one if plo - phi == zero else plo - phi
        secant = lo + (hi - lo) * plo / denom
        a, b = three * c3 * lo + c2, slope_at(c1, c2, c3, lo)
        disc = b * b - F32(4.0) * a * plo
        qq = -b + np.sqrt(max(disc, zero))
        ok = (disc >= zero) & (qq > zero)
        taylor = lo + two * plo / (qq if ok else one)
        s = min(max(taylor if ok else secant, lo), hi)
        for _ in range(2):
            ps = horner(c0, c1, c2, c3, s)
            lo = s if ps > zero else lo
            hi = hi if ps > zero else s
            sl = slope_at(c1, c2, c3, s)
            newton = s - ps / (one if sl == zero else sl)
            inside = (newton >= lo) & (newton <= hi) & (sl != zero)
            s = newton if inside else half * (lo + hi)
        return s

    @njit(fastmath=FASTMATH)
    def decide(x, u, status, h, substeps, params):
        slope, lift_off = params[0], params[1] > zero
        n = x.shape[1]
        th, ph, dth, dph = x[0].copy(), x[1].copy(), x[2].copy(), x[3].copy()
        fa, fb = np.empty(n, np.float32), np.empty(n, np.float32)
        fc, fd = np.empty(n, np.float32), np.empty(n, np.float32)
        cg0, cd0 = np.zeros(n, np.float32), np.zeros(n, np.float32)
        cg1, cd1 = np.zeros(n, np.float32), np.zeros(n, np.float32)
        st = np.empty(n, np.int32)
        for j in range(n):
            st[j] = terminal(th[j], ph[j], dth[j], slope, lift_off)
            fa[j], fb[j], fc[j], fd[j] = field(th[j], ph[j], dth[j], dph[j], u[j], slope)
        for _ in range(substeps):
            for j in range(n):  # no branch: LLVM vectorizes this loop
                x0, x1, x2, x3 = th[j], ph[j], dth[j], dph[j]
                f0, f1, f2, f3 = fa[j], fb[j], fc[j], fd[j]
                y0, y1, y2, y3 = rk4(x0, x1, x2, x3, f0, f1, f2, f3, u[j], h, slope)
                e0, e1, e2, e3 = field(y0, y1, y2, y3, u[j], slope)
                end = terminal(y0, y1, y2, slope, lift_off)
                g0, d0 = two * x0 - x1, two * f0 - f1
                g1, d1 = two * y0 - y1, two * e0 - e1
                c0, c1, c2, c3 = cubic(g0, d0, g1, d1, h)
                found = bracket(c0, c1, c2, c3)[0]
                # the crossing estimate (hybrid._crossing_estimate) and θ there
                den = one if g0 - g1 == zero else g0 - g1
                s = g0 / den if g1 < zero else half
                sl = slope_at(c1, c2, c3, s)
                s = min(max(s - horner(c0, c1, c2, c3, s) / (one if sl == zero else sl),
                            zero), one)
                s2 = s * s
                s3 = s2 * s
                theta_s = ((two * s3 - three * s2 + one) * x0 + (h * (s3 - two * s2 + s)) * f0
                           + (three * s2 - two * s3) * y0 + (h * (s3 - s2)) * e0)
                hit = found & (theta_s < zero)
                run = st[j] == RUNNING
                move = run & ~hit
                freeze = run & hit
                th[j] = y0 if move else x0
                ph[j] = y1 if move else x1
                dth[j] = y2 if move else x2
                dph[j] = y3 if move else x3
                fa[j] = e0 if move else f0
                fb[j] = e1 if move else f1
                fc[j] = e2 if move else f2
                fd[j] = e3 if move else f3
                st[j] = end if move else (np.int32(PENDING) if freeze else st[j])
                cg0[j] = g0 if freeze else cg0[j]
                cd0[j] = d0 if freeze else cd0[j]
                cg1[j] = g1 if freeze else cg1[j]
                cd1[j] = d1 if freeze else cd1[j]
        for j in range(n):
            if st[j] == PENDING:  # locate and apply the heel strike (rare: a branch)
                c0, c1, c2, c3 = cubic(cg0[j], cd0[j], cg1[j], cd1[j], h)
                found, lo, hi = bracket(c0, c1, c2, c3)
                s = root(c0, c1, c2, c3, lo, hi)
                s = s if s < np.inf else zero  # as hybrid._first_event
                tau = s * h
                x0, x1, x2, x3 = th[j], ph[j], dth[j], dph[j]
                y0, y1, y2, y3 = rk4(x0, x1, x2, x3, fa[j], fb[j], fc[j], fd[j], u[j], tau,
                                     slope)
                e0, e1, e2, e3 = field(y0, y1, y2, y3, u[j], slope)
                ge, de = two * y0 - y1, two * e0 - e1
                dt = -ge / (one if de == zero else de)
                dt = dt if np.isfinite(dt) else zero
                before = terminal(y0, y1, y2, slope, lift_off)
                y0, y1, y2, y3 = y0 + dt * e0, y1 + dt * e1, y2 + dt * e2, y3 + dt * e3
                if before != RUNNING:
                    th[j], ph[j], dth[j], dph[j] = y0, y1, y2, y3
                    st[j] = before
                else:
                    c2t = sincos32(two * y0)[1]
                    th[j], ph[j] = -y0, -two * y0
                    dth[j], dph[j] = c2t * y2, c2t * (one - c2t) * y2
                    st[j] = np.int32(GOAL)
            status[j] = st[j]
        x[0, :] = th
        x[1, :] = ph
        x[2, :] = dth
        x[3, :] = dph

    @njit(fastmath=FASTMATH)
    def start(z, x, params):
        # CompassWalker.slice_to_state: (θ, 2θ, θ', (1 - cos 2θ) θ')
        th, dth = z[0], z[1]
        x[0], x[1], x[2] = th, two * th, dth
        x[3] = (one - sincos32(two * th)[1]) * dth

    _KERNELS.update(decide=decide, start=start)
    return decide, start


def walker_numba_twin(walker) -> NumbaTwin:
    """The ``NumbaTwin`` of a ``CompassWalker`` (its slope and lift-off test; heel strike
    ends the episode, as in the learning task)."""
    if not walker.heel_strike_ends:
        raise ValueError("the numba twin learns one-step tasks: heel_strike_ends must be "
                         "True, got False")
    decide, start = _kernels()
    params = np.asarray([float(walker.slope), 1.0 if walker.lift_off else 0.0], F32)
    return NumbaTwin(decide=decide, start=start, params=params, n_state=4)


def numba_decision(walker, x, u):
    """One decision of the twin for states x (4, n) float32 under torques u (n,): (x_after
    (4, n), status (n,) int32), for tests."""
    decide, _ = _kernels()
    x = np.array(x, F32, copy=True)
    status = np.empty(x.shape[1], np.int32)
    params = np.asarray([float(walker.slope), 1.0 if walker.lift_off else 0.0], F32)
    h = F32(float(walker.interval)) / F32(walker.substeps)
    decide(x, np.asarray(u, F32), status, h, int(walker.substeps), params)
    return x, status


def numba_baseline(setup, episodes: int, seed: int = 0, **kw) -> dict:
    """The walker's ``BenchPlan.numba``: ``numba_learn`` on ``setup`` with the twin of its
    walker (keywords: batch, q, stream_seed)."""
    return numba_learn(setup, walker_numba_twin(setup.task.system), episodes, seed=seed, **kw)
