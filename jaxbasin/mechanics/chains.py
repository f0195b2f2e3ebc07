"""Planar kinematic chains in Denavit–Hartenberg form (thesis §2.3.2, Fig. 2.3): joint
frames, body points and their Jacobians from a table of (origin, angle, joint, length)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxbasin.core import fastmath


def planar_dh(origin, angle, joint, length, sin_cos=fastmath.sincos):
    """One planar Denavit–Hartenberg link: the frame ``(origin (2,), angle ())`` turned by
    ``joint`` and moved ``length`` along its new x-axis.

    Returns ``(new_origin (2,), new_angle ())``: ``angle + joint`` and
    ``origin + length (cos, sin)(angle + joint)``."""
    a = angle + joint
    s, c = sin_cos(a)
    return origin + length * jnp.stack([c, s]), a


def chain_tables(bodies, points, n_dof: int):
    """Constant tables of a planar tree of links whose absolute angles are linear in ``q``
    (every joint is a revolute DH joint), so that every body point is

        p(q) = q[:2] + Σ_k (U_pk cos φ_k - V_pk sin φ_k,  U_pk sin φ_k + V_pk cos φ_k),
        φ = A q + b

    with ``(U_pk, V_pk)`` the point's offsets along body k's DH axes. One ``sincos`` of the
    body angles then gives every point: the compact form the mechanics differentiate
    (nested AD of a chain of 2x2 transforms gave an XLA graph that took a minute to
    compile; this one takes seconds). ``frames`` keeps the transform-by-transform DH chain
    as the readable definition, and the tests check the two agree.

    Args:
      bodies: list of ``(name, parent, joint, offset, attach)``: ``parent`` a body name or
        None (the base, whose angle is ``offset + q[joint]``), ``joint`` the index in q,
        ``offset`` the constant angle added, ``attach`` the child's frame origin in the
        parent's frame ``(a, b)`` (for the base: its origin relative to ``q[:2]``, in its
        own frame).
      points: list of ``(name, body, (a, b))``: a point fixed in ``body``'s frame.
      n_dof: n.

    Returns:
      ``(A (nb, n), b (nb,), U (np, nb), V (np, nb), body_names, point_names)`` NumPy."""
    names = [b[0] for b in bodies]
    nb = len(bodies)
    a_mat = np.zeros((nb, n_dof))
    b_vec = np.zeros(nb)
    origin = {}
    for k, (name, parent, joint, offset, attach) in enumerate(bodies):
        u, v = np.zeros(nb), np.zeros(nb)
        if parent is None:
            a_mat[k, joint] = 1.0
            b_vec[k] = offset
            u[k], v[k] = attach
        else:
            kp = names.index(parent)
            a_mat[k] = a_mat[kp]
            a_mat[k, joint] += 1.0
            b_vec[k] = b_vec[kp] + offset
            pu, pv = origin[parent]
            u, v = pu.copy(), pv.copy()
            u[kp] += attach[0]
            v[kp] += attach[1]
        origin[name] = (u, v)
    us, vs = [], []
    for _, body, (a, b) in points:
        k = names.index(body)
        u, v = origin[body][0].copy(), origin[body][1].copy()
        u[k] += a
        v[k] += b
        us.append(u)
        vs.append(v)
    return a_mat, b_vec, np.stack(us), np.stack(vs), tuple(names), tuple(p[0] for p in points)


def chain_points(tables, q):
    """Every point of ``chain_tables`` at ``q``: ``(np, 2)`` (m), and the body angles
    ``(nb,)``. Products with the constant tables are written as broadcast sums, which XLA
    fuses (a dot of a small constant matrix with a batched vector is a library call)."""
    a_mat, b_vec, u, v = (jnp.asarray(t, q.dtype) for t in tables[:4])
    phi = b_vec + jnp.sum(a_mat * q[None, :], axis=1)
    s, c = fastmath.sincos(phi)
    x = q[0] + jnp.sum(u * c - v * s, axis=1)
    y = q[1] + jnp.sum(u * s + v * c, axis=1)
    return jnp.stack([x, y], axis=1), phi
