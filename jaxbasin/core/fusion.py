"""Keeping XLA from recomputing a value inside the fusions that use it.

XLA's CPU fusion evaluates a fused producer once for every element its consumers read.
Profiled per fusion (``benchmarks/probes/fusion_profile.py``) this cost the learners most of their
time in three places: the next state's cell index fused into the gather of its 19-wide
table rows and recomputed for each value (2.4 ms of a 12 ms compass-walker step); the
start hashes of restarted slots fused into a select that interleaves the state components,
in a loop that is not vectorized (1.1 ms); and the integrator step's tests, recomputed by
each of the step's outputs (state, vector field, time, status), or a bouncing ball's Newton
root and event location, by each of a segment's outputs.

The branches of a ``lax.cond`` whose predicate is unknown at compile time (and unbatched)
are compiled apart from the code around them, so their results are materialized once.
``optimization_barrier`` does not do this: XLA's CPU pipeline removes it before fusion.
With a compile-time-constant predicate XLA inlines the branch and fuses as before: the
result is the same, only slower.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def apart(pred, f, *args, skip: bool = False):
    """``f(*args)``, compiled apart from the code that uses it (module docstring).

    ``pred``: a scalar bool. Without ``skip`` both branches are ``f``, so the result never
    depends on ``pred``; with ``skip`` the branch taken where ``pred`` is False returns zeros
    of ``f``'s output shapes instead, for results that are not read then."""
    if not skip:
        return jax.lax.cond(pred, f, f, *args)
    out = jax.eval_shape(f, *args)
    return jax.lax.cond(pred, f,
                        lambda *_: jax.tree.map(lambda o: jnp.zeros(o.shape, o.dtype), out),
                        *args)
