"""Where episodes start: samplers map uniform random numbers in [0, 1) to initial states.

Each sampler is a pytree with ``n_uniforms`` (how many uniforms it consumes) and
``sample(u) -> x``. The engines draw an episode's uniforms from the counter hash of
``jaxbasin.learn.rng`` (streams 2H + i), so every episode's start is independent of the
batch split.
"""

from __future__ import annotations

from collections.abc import Callable

import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass, static_field


@pytree_dataclass
class BoxSampler:
    """Uniform over the box [low, high] (arrays of shape (d,))."""

    low: jnp.ndarray
    high: jnp.ndarray

    def __post_init__(self):
        lo, hi = np.asarray(self.low, float), np.asarray(self.high, float)
        if lo.shape != hi.shape or lo.ndim != 1 or np.any(hi < lo):
            raise ValueError(f"box sampler needs low <= high of equal shape, got {lo}, {hi}")

    @property
    def n_uniforms(self) -> int:
        return int(np.shape(self.low)[0])

    def sample(self, u):
        low = jnp.asarray(self.low, u.dtype)
        return low + u * (jnp.asarray(self.high, u.dtype) - low)


@pytree_dataclass
class SliceSampler:
    """Uniform over a box of slice coordinates, mapped to full states by ``to_state``
    (e.g. the compass walker's double-stance slice (θ, θ') -> (θ, 2θ, θ', φ'))."""

    low: jnp.ndarray
    high: jnp.ndarray
    to_state: Callable = static_field()

    @property
    def n_uniforms(self) -> int:
        return int(np.shape(self.low)[0])

    def sample(self, u):
        low = jnp.asarray(self.low, u.dtype)
        z = low + u * (jnp.asarray(self.high, u.dtype) - low)
        return self.to_state(*[z[i] for i in range(z.shape[0])])


@pytree_dataclass
class ListSampler:
    """Uniform choice among given states (shape (N, d)), e.g. the gridworld's free cells."""

    states: jnp.ndarray

    def __post_init__(self):
        s = np.asarray(self.states)
        if s.ndim != 2 or s.shape[0] < 1:
            raise ValueError(f"list sampler needs states of shape (N, d), N >= 1, got {s.shape}")

    @property
    def n_uniforms(self) -> int:
        return 1

    def sample(self, u):
        states = jnp.asarray(self.states)
        n = states.shape[0]
        i = jnp.minimum((u[0] * n).astype(jnp.int32), n - 1)
        return states[i].astype(u.dtype)
