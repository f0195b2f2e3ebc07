"""The vectorizable float32 sine and cosine against float64 NumPy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.core import fastmath

ULP_OF_ONE = float(np.finfo(np.float32).eps)  # 1.19e-7


def _errors(x32):
    s, c = jax.jit(fastmath.sincos)(jnp.asarray(x32))
    x = np.asarray(x32, np.float64)  # the float32 inputs, exactly
    return (np.abs(np.asarray(s, np.float64) - np.sin(x)),
            np.abs(np.asarray(c, np.float64) - np.cos(x)))


def test_sincos_within_one_ulp_on_a_dense_range():
    """4·10^6 points on [-100, 100], including every quadrant boundary region."""
    x = np.linspace(-100.0, 100.0, 4_000_001).astype(np.float32)
    es, ec = _errors(x)
    assert es.max() < ULP_OF_ONE and ec.max() < ULP_OF_ONE, (es.max(), ec.max())


def test_sincos_at_quadrant_boundaries_and_special_points():
    k = np.arange(-64, 65)
    pts = np.concatenate([k * np.pi / 4, k * np.pi / 2 + 1e-3, k * np.pi / 2 - 1e-3,
                          [0.0, -0.0, 1e-30, -1e-30, 0.5 * np.pi, np.pi, 2 * np.pi]])
    x = pts.astype(np.float32)
    es, ec = _errors(x)
    assert es.max() < ULP_OF_ONE and ec.max() < ULP_OF_ONE, (es.max(), ec.max())
    s, c = fastmath.sincos(jnp.asarray([0.0], jnp.float32))
    assert float(s[0]) == 0.0 and float(c[0]) == 1.0


def test_sin_and_cos_agree_with_sincos_and_keep_shape():
    x = jnp.asarray(np.random.default_rng(0).uniform(-4, 4, (3, 5)), jnp.float32)
    s, c = fastmath.sincos(x)
    assert s.shape == c.shape == (3, 5)
    np.testing.assert_array_equal(np.asarray(fastmath.sin(x)), np.asarray(s))
    np.testing.assert_array_equal(np.asarray(fastmath.cos(x)), np.asarray(c))


def test_non_finite_input_gives_nan():
    s, c = fastmath.sincos(jnp.asarray([np.inf, -np.inf, np.nan], jnp.float32))
    assert np.all(np.isnan(np.asarray(s))) and np.all(np.isnan(np.asarray(c)))


@pytest.mark.usefixtures("x64")
def test_float64_input_keeps_double_accuracy():
    x = np.linspace(-10, 10, 1001)
    s, c = fastmath.sincos(jnp.asarray(x))
    assert s.dtype == jnp.float64
    np.testing.assert_allclose(np.asarray(s), np.sin(x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.asarray(c), np.cos(x), rtol=0, atol=1e-15)


def test_traces_under_jit_and_vmap():
    """(Its speed is measured in benchmarks/probes/trig.py, not here.)"""
    f = jax.jit(jax.vmap(lambda v: jnp.stack(fastmath.sincos(v))))
    out = f(jnp.linspace(-1, 1, 8, dtype=jnp.float32))
    assert out.shape == (8, 2)
