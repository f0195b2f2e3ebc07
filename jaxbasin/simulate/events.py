"""Events inside an integrator step (docs/hybrid_systems.md, "Event location"): a guard's
cubic Hermite interpolant over the step from its values and slopes at both ends, the
bracket of its first downward crossing, the root in that bracket, and the Hermite state
there. Shared by the hybrid RK4 (``jaxbasin.simulate.hybrid``) and any closed-form flight
that locates its own events."""

from __future__ import annotations

import jax.numpy as jnp

PENDING = -1  # a terminal event found but not yet located (end of decision)


def hermite_coefficients(g0, d0, g1, d1, h):
    """Coefficients (c0..c3) of p(s) = Σ c_k s^k on s in [0, 1] (s = t/h)."""
    hd0, hd1 = h * d0, h * d1
    c2 = -3.0 * g0 - 2.0 * hd0 + 3.0 * g1 - hd1
    c3 = 2.0 * g0 + hd0 - 2.0 * g1 + hd1
    return g0, hd0, c2, c3


def hermite_value(c0, c1, c2, c3, s):
    """p(s) = Σ c_k s^k (Horner)."""
    return ((c3 * s + c2) * s + c1) * s + c0


def hermite_slope(c0, c1, c2, c3, s):
    """p'(s)."""
    return (3.0 * c3 * s + 2.0 * c2) * s + c1


def downward_bracket(c0, c1, c2, c3, on_guard: bool = True):
    """(found, lo, hi): the first monotone piece [lo, hi] of p(s) = Σ c_k s^k on [0, 1] that
    starts positive and ends non-positive (the pieces are split at p's critical points), or
    with ``on_guard``, [0, 0] where p(0) = 0 and p turns negative at once (a state on the
    guard, moving or accelerating inward)."""

    def p(s):
        return hermite_value(c0, c1, c2, c3, s)

    # Critical points: 3 c3 s^2 + 2 c2 s + c1 = 0 (numerically stable quadratic formula).
    a, b, c = 3.0 * c3, 2.0 * c2, c1
    disc = b * b - 4.0 * a * c
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    q = -0.5 * (b + jnp.where(b >= 0, sq, -sq))
    safe_q = jnp.where(q == 0, 1.0, q)
    safe_a = jnp.where(a == 0, 1.0, a)
    r1 = jnp.where(a != 0, q / safe_a, jnp.where(b != 0, -c / jnp.where(b == 0, 1.0, b), 2.0))
    r2 = jnp.where((a != 0) & (q != 0), c / safe_q, 2.0)
    real = disc >= 0
    r1 = jnp.where(real, r1, 2.0)
    r2 = jnp.where(real, r2, 2.0)
    lo_c = jnp.clip(jnp.minimum(r1, r2), 0.0, 1.0)
    hi_c = jnp.clip(jnp.maximum(r1, r2), 0.0, 1.0)
    zero = jnp.zeros_like(lo_c)
    one = jnp.ones_like(lo_c)
    breaks = (zero, lo_c, hi_c, one)
    values = tuple(p(s) for s in breaks)

    found = jnp.zeros(jnp.shape(lo_c), bool)
    lo, hi = zero, one
    for i in (2, 1, 0):  # the earliest qualifying piece wins: iterate from the last
        piece = (values[i] > 0) & (values[i + 1] <= 0)
        found = found | piece
        lo = jnp.where(piece, breaks[i], lo)
        hi = jnp.where(piece, breaks[i + 1], hi)
    # A state exactly on the guard and moving inward crosses at s = 0 (a ball at x = 0 with
    # x' <= 0 under gravity bounces instead of falling through the floor): p(0) = 0 and p < 0
    # just after, i.e. the first non-zero coefficient is negative.
    if on_guard:
        at_start = (c0 == 0) & ((c1 < 0) | ((c1 == 0) & ((c2 < 0) | ((c2 == 0) & (c3 < 0)))))
        found = found | at_start
        lo = jnp.where(at_start, zero, lo)
        hi = jnp.where(at_start, zero, hi)
    return found, lo, hi


def root_in_bracket(c0, c1, c2, c3, lo, hi, iterations: int):
    """The root of the cubic in its bracket [lo, hi] (p(lo) > 0 >= p(hi)).

    Start: the first root after ``lo`` of p's quadratic Taylor model at ``lo`` (the secant
    where that model has none). A secant start is poor when the root lies close to a flat
    ``lo`` — a ball dropped from rest just above the floor, whose impact is in the first
    few % of the step: Newton then only halves the distance per iteration, and two
    iterations left the bounce 20× too high from 1e-5 m (tests/test_hybrid.py). The
    quadratic model is exact for such ballistic guards. Then Newton steps kept inside the
    shrinking bracket (bisection when Newton leaves it)."""

    def p(s):
        return hermite_value(c0, c1, c2, c3, s)

    def dp(s):
        return hermite_slope(c0, c1, c2, c3, s)

    plo, phi = p(lo), p(hi)
    denom = jnp.where(plo - phi == 0, 1.0, plo - phi)
    secant = lo + (hi - lo) * plo / denom
    # a d^2 + b d + c = 0 with c = p(lo) > 0, b = p'(lo) <= 0: d = 2c / (-b + sqrt(b^2 - 4ac))
    a, b = 3.0 * c3 * lo + c2, dp(lo)
    disc = b * b - 4.0 * a * plo
    q = -b + jnp.sqrt(jnp.maximum(disc, 0.0))
    ok = (disc >= 0) & (q > 0)
    taylor = lo + 2.0 * plo / jnp.where(ok, q, 1.0)
    s = jnp.clip(jnp.where(ok, taylor, secant), lo, hi)
    for _ in range(iterations):
        ps = p(s)
        lo = jnp.where(ps > 0, s, lo)
        hi = jnp.where(ps > 0, hi, s)
        slope = dp(s)
        newton = s - ps / jnp.where(slope == 0, 1.0, slope)
        inside = (newton >= lo) & (newton <= hi) & (slope != 0)
        s = jnp.where(inside, newton, 0.5 * (lo + hi))
    return s


def first_downward_root(g0, d0, g1, d1, h, iterations: int = 8, on_guard: bool = True):
    """First s in [0, 1] where the Hermite cubic of a guard crosses from > 0 to <= 0.

    Arguments are guard values and time derivatives at both ends of a step of size ``h``
    (any matching shapes). Returns ``(found, s)``; ``s`` is meaningless where not found.
    The cubic is split at its critical points into monotone pieces; the first piece that
    starts positive and ends non-positive holds the root, found by Newton steps kept inside
    the bracket (bisection when Newton leaves it). With ``on_guard`` (static), a guard that
    is exactly 0 at the step's start and decreasing crosses at s = 0.
    """
    c = hermite_coefficients(g0, d0, g1, d1, h)
    found, lo, hi = downward_bracket(*c, on_guard=on_guard)
    return found, root_in_bracket(*c, lo, hi, iterations)


def hermite_state(x0, f0, x1, f1, h, s):
    """State at fraction ``s`` of a step ``x0 -> x1`` of size ``h`` by cubic Hermite
    interpolation (``f`` the vector field at both ends): exact for cubic motion, error
    O(h^4) otherwise. Used to test a guard's enabling conditions at its crossing."""
    s2, s3 = s * s, s * s * s
    return ((2.0 * s3 - 3.0 * s2 + 1.0) * x0 + (h * (s3 - 2.0 * s2 + s)) * f0
            + (3.0 * s2 - 2.0 * s3) * x1 + (h * (s3 - s2)) * f1)
