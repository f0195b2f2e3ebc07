"""Vectorizable float32 sine and cosine for the systems' vector fields.

On XLA's CPU backend ``jnp.sin`` and ``jnp.cos`` compile to a call of a scalar library
function per element, which XLA does not vectorize: on this project's 2-core machine a
(sin, cos) pair ran about 9x slower than this module's (``python benchmarks/probes/trig.py``,
``benchmarks/RESULTS.md``). The compass walker evaluates
three of them per vector-field call, twelve per RK4 step, so they were the largest single
cost of a learning step. The functions here do the same computation in plain arithmetic,
which XLA fuses into the surrounding loop and vectorizes:

1. Cody–Waite reduction: k = round(x · 2/π), r = x - k·π/2 with π/2 split into three parts,
   so r in [-π/4, π/4] is exact to float32 rounding for |x| up to about 10^4;
2. the minimax polynomials of Cephes' ``sinf``/``cosf`` on [-π/4, π/4] (error below one
   float32 ulp there);
3. the quadrant k mod 4 picks ±sin(r) or ±cos(r).

Accuracy (tested against float64 NumPy in ``tests/test_fastmath.py``): absolute error below
1.2e-7 (one float32 ulp of 1; 9.2e-8 measured) for |x| <= 100, growing with |x| beyond
because the reduction's π/2 has float32 parts. The systems' angles are bounded by their
failure sets (the compass walker's |θ| <= π/2, |φ| <= π). Non-finite input gives NaN, as
``jnp.sin`` does.

float64 (and any other non-float32) input goes to ``jnp.sin``/``jnp.cos`` unchanged, so the
float64 reference computations of the tests keep full double accuracy.
"""

from __future__ import annotations

import jax.numpy as jnp

# pi/2 = _PIO2_1 + _PIO2_2 + _PIO2_3; _PIO2_1 and _PIO2_2 have few significant bits, so k times
# them is exact in float32 for the k that occur.
_PIO2_1 = 1.5703125
_PIO2_2 = 4.837512969970703125e-4
_PIO2_3 = 7.54978995489188216e-8
_TWO_OVER_PI = 0.6366197723675814

# Cephes sinf / cosf minimax coefficients on [-pi/4, pi/4].
_S1, _S2, _S3 = -1.6666654611e-1, 8.3321608736e-3, -1.9515295891e-4
_C1, _C2, _C3 = 4.166664568298827e-2, -1.388731625493765e-3, 2.443315711809948e-5

#: The constants of the computation, for the same sin/cos written outside JAX (the numba
#: twin, ``jaxbasin.baselines.numba_q.numba_sincos``): 2/π, π/2 in three parts, the sine's
#: and the cosine's polynomial coefficients.
CONSTANTS = {"two_over_pi": _TWO_OVER_PI, "pio2": (_PIO2_1, _PIO2_2, _PIO2_3),
             "sin": (_S1, _S2, _S3), "cos": (_C1, _C2, _C3)}


def _reduce(x):
    k = jnp.round(x * jnp.float32(_TWO_OVER_PI))
    r = ((x - k * jnp.float32(_PIO2_1)) - k * jnp.float32(_PIO2_2)) - k * jnp.float32(_PIO2_3)
    return r, k


def _polynomials(r):
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * _S3))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * _C3))
    return s, c


def _quadrant(k):
    # k mod 4 as int32 (k is a float32 integer; the & works for negative k in two's complement)
    return k.astype(jnp.int32) & 3


def sincos(x):
    """(sin x, cos x) of a float32 array, elementwise, sharing one range reduction.

    Other dtypes are passed to ``jnp.sin``/``jnp.cos``."""
    x = jnp.asarray(x)
    if x.dtype != jnp.float32:
        return jnp.sin(x), jnp.cos(x)
    r, k = _reduce(x)
    s, c = _polynomials(r)
    q = _quadrant(k)
    swap = (q & 1) == 1
    sin_x = jnp.where(swap, c, s)
    cos_x = jnp.where(swap, s, c)
    sin_x = jnp.where((q & 2) == 2, -sin_x, sin_x)
    cos_x = jnp.where(((q + 1) & 2) == 2, -cos_x, cos_x)
    return sin_x, cos_x


def sin(x):
    """sin x, elementwise (float32: the polynomial of this module; else ``jnp.sin``)."""
    return sincos(x)[0]


def cos(x):
    """cos x, elementwise (float32: the polynomial of this module; else ``jnp.cos``)."""
    return sincos(x)[1]
