"""vibly's hovership: the one-dimensional template of its viability tutorial (Heim &
Spröwitz, IEEE T-RO 2019; github:sheim/vibly ``models/hovership.py`` and
``demos/computeQ_hovership.py``), reimplemented on our fixed-step RK4 (docs/viability.md).

The state is the height x above the ground; the action is a thrust a, capped at
``max_thrust``. Over one control interval T = 1 / ``control_frequency`` the ship obeys

    x' = -g0 - g · max(0, tanh(0.75 (c - x))) + min(a, a_max)

with base gravity g0, the surface's extra pull g (strongest far below the ceiling c, zero
above it) and a ceiling c that the ship cannot pass: reaching it ends the interval there
(an event, x = c exactly, as vibly caps it). The ship has failed when its height at the
end of the interval is negative (vibly checks only there, and so do we), or when it starts
below ground.

Equilibrium of full thrust: g0 + g tanh(0.75 (c - x*)) = a_max, x* = c - atanh((a_max -
g0) / g) / 0.75 (= 2 - atanh(0.7)/0.75 ≈ 0.8436 with vibly's defaults). Above x* full
thrust climbs to the ceiling, below it every thrust sinks, so the viability kernel is
exactly {x >= x*} (``kernel_edge``), up to the grid.

vibly's defaults: g0 = 0.1, g = 1, a_max = 0.8, c = 2, control frequency 1 Hz; its demo
grids: 201 heights on [0, 2], 161 thrusts on [0, 0.8].
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, HALT, RUNNING, check_positive_int, check_range
from jaxbasin.simulate.hybrid import initial_state, integrate


@pytree_dataclass
class Hovership:
    """vibly's hovership parameters (a pytree; module docstring for the model).

    Args:
      base_gravity: g0, the pull everywhere, >= 0.
      gravity: g, the extra pull below the ceiling, >= 0.
      max_thrust: a_max, the thrust cap, >= 0.
      ceiling: c, the height the ship cannot pass, > 0.
      control_frequency: 1 / T, decisions per time unit, > 0.
      substeps: RK4 steps per control interval (static).
    """

    base_gravity: float = 0.1
    gravity: float = 1.0
    max_thrust: float = 0.8
    ceiling: float = 2.0
    control_frequency: float = 1.0
    substeps: int = static_field(20)

    n_state = 1
    state_names = ("height",)
    terminal_events = (True,)

    def __post_init__(self):
        check_range("base_gravity", self.base_gravity, 0.0)
        check_range("gravity", self.gravity, 0.0)
        check_range("max_thrust", self.max_thrust, 0.0)
        check_range("ceiling", self.ceiling, 0.0, low_open=True)
        check_range("control_frequency", self.control_frequency, 0.0, low_open=True)
        check_positive_int("substeps", self.substeps)

    @property
    def interval(self) -> float:
        return 1.0 / self.control_frequency

    # the hybrid-system interface (jaxbasin.core.system): one mode, one guard (the ceiling)
    def vector_field(self, x, u, mode):
        pull = jnp.maximum(0.0, jnp.tanh(0.75 * (self.ceiling - x[0]))) * self.gravity
        return jnp.stack([-self.base_gravity - pull + jnp.minimum(u, self.max_thrust)])

    def guards(self, x, mode):
        return jnp.stack([self.ceiling - x[0]])  # crosses downward when the ship rises past c

    def guard_enabled(self, x, mode):
        return jnp.ones((1,), bool)

    def reset(self, x, mode, event):
        return jnp.full_like(x, self.ceiling), mode, jnp.asarray(HALT, jnp.int32)

    def terminal(self, x, mode):
        return jnp.asarray(RUNNING, jnp.int32)

    def step(self, s, a):
        """vibly's ``p_map`` for one height ``s`` (1,) and thrust ``a`` (1,): the height
        (1,) after one control interval (capped at the ceiling) and whether it failed."""
        dtype = s.dtype
        st = integrate(self, initial_state(s.astype(dtype)), a[0].astype(dtype),
                       jnp.asarray(self.interval, dtype), self.substeps)
        x = jnp.minimum(st.x, jnp.asarray(self.ceiling, dtype))
        failed = (s[0] < 0) | (x[0] < 0) | (st.status == FAIL)
        return jnp.where(s[0] < 0, s, x), failed

    def kernel_edge(self) -> float:
        """x* = c - atanh((a_max - g0) / g) / 0.75: the lowest height full thrust holds
        (module docstring); ``-inf`` when full thrust beats the pull everywhere, ``inf``
        when it never beats the base gravity."""
        margin = self.max_thrust - self.base_gravity
        if margin <= 0:
            return math.inf
        if self.gravity <= 0 or margin >= self.gravity:
            return -math.inf
        return self.ceiling - math.atanh(margin / self.gravity) / 0.75


def vibly_grids(n_states: int | None = None, n_actions: int | None = None,
                system: Hovership | None = None):
    """vibly's demo grids (``demos/computeQ_hovership.py``): ``n_states`` heights on
    [0, c] (default 201) and ``n_actions`` thrusts on [0, a_max] (default 161), as
    (states, actions) tuples of one float64 axis each."""
    system = Hovership() if system is None else system
    n_s = 201 if n_states is None else n_states
    n_a = 161 if n_actions is None else n_actions
    return ((np.linspace(-0.0, system.ceiling, n_s),),
            (np.linspace(0.0, system.max_thrust, n_a),))
