"""The spring-loaded inverted pendulum (SLIP) runner of vibly (Heim & Spröwitz, "Beyond
basins of attraction", IEEE T-RO 2019; github:sheim/vibly ``models/slip.py`` and
``demos/computeQ_slip.py``), reimplemented with stance on our fixed-step RK4 with in-step
events (``jaxbasin.simulate.hybrid``) and flight in closed form (docs/viability.md).

A point mass m on a massless spring leg (stiffness k, rest length L0; vibly's actuator
offset ``leg_offset`` lengthens the leg without changing the spring: the spring's length is
|body - foot| - offset). One **step** goes from apex to apex:

1. *flight to touchdown*: from the apex (height y, forward speed vx, vy = 0) the leg is set
   at the angle of attack a (from the vertical, positive with the foot ahead), the foot at
   (sin a, -cos a) · (L0 + offset) from the body. The body falls to touchdown, where the
   foot reaches the ground: y_td = cos(a) (L0 + offset), vy_td = -sqrt(2 g (y - y_td)).
   If the body reaches the ground no later than the foot (cos a <= 0) the step fails there
   (vibly's flight "fall" event; on a tie the fall counts);
2. *stance*, integrated (state: the body relative to the foot, and its velocity):
   r'' = (k / m) (L0 - (|r| - offset)) r / |r| - g e_y, until the first of three events:
   lift-off (the spring back at rest length, |r| - offset = L0, lengthening), fall (the
   body at the ground, y = 0) and forward-speed reversal (vx = -1e-5, vibly's threshold,
   which allows a step straight up). Fall and reversal fail the step; with no event within
   5 s (vibly's MAX_TIME) the stance ends there as if lifted off;
3. *flight to apex*: from lift-off (y, vx, vy) the apex is at y + vy² / (2 g) with the
   same vx. A lift-off with vy < 0 has no apex ahead: the body falls (fail).

**Failure rules** (vibly's ``p_map`` and ``check_failure``): the starting state is
infeasible (foot below ground at the apex, y < cos(a)(L0 + offset), or y < 0); a fall in
flight or stance; a reversal in stance; and at the next apex y <= 0 (or |y| <= 1e-8,
NumPy's ``isclose``) or vx <= 0.

**States** (vibly's ``xp2s`` / ``s2x``): on the energy level E the apex is described by
its normalized height s = m g y / (m g y + m vx² / 2) in (0, 1]: y = E s / (m g),
vx = sqrt(2 E (1 - s) / m). vibly's demo fixes E by the state y = 0.85, vx = 5.5
(E = 1877.08 J with its parameters: m = 80 kg, k = 8200 N/m, L0 = 1 m, g = 9.81 m/s²,
offset 0) and grids s on 180 points of [0.1, 0.995] and a on 161 points of [-10°, 70°].
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, HALT, RUNNING, check_positive_int, check_range
from jaxbasin.simulate.hybrid import initial_state, integrate_until_stop

#: vibly's forward-speed reversal threshold: the stance fails when vx falls to -1e-5.
REVERSAL_SPEED = 1e-5
#: vibly's time limit of one phase, s.
MAX_PHASE_TIME = 5.0
#: NumPy's ``isclose(y, 0)`` absolute tolerance, vibly's apex-height failure test.
APEX_ATOL = 1e-8


@pytree_dataclass
class Slip:
    """vibly's SLIP parameters (a pytree; module docstring for the model).

    Args:
      mass: m, kg, > 0.
      stiffness: k, N/m, > 0.
      resting_length: L0, m, > 0.
      gravity: g, m/s², > 0.
      leg_offset: vibly's ``actuator_resting_length``, m, >= 0.
      apex_height, apex_speed: the apex (m, m/s) whose total energy fixes the energy
        level E (vibly's demo: 0.85 m, 5.5 m/s).
      stance_step: RK4 step of the stance integration, s (static).
    """

    mass: float = 80.0
    stiffness: float = 8200.0
    resting_length: float = 1.0
    gravity: float = 9.81
    leg_offset: float = 0.0
    apex_height: float = 0.85
    apex_speed: float = 5.5
    stance_step: float = static_field(1e-2)

    n_state = 4
    state_names = ("x_rel", "y", "vx", "vy")  # body relative to the foot (on the ground)
    terminal_events = (True, True, True)  # lift-off, fall, reversal

    def __post_init__(self):
        for name in ("mass", "stiffness", "resting_length", "gravity"):
            check_range(name, getattr(self, name), 0.0, low_open=True)
        check_range("leg_offset", self.leg_offset, 0.0)
        check_range("apex_height", self.apex_height, 0.0)
        check_range("apex_speed", self.apex_speed, 0.0)
        check_range("stance_step", self.stance_step, 0.0, MAX_PHASE_TIME, low_open=True)
        check_positive_int("stance steps", math.ceil(MAX_PHASE_TIME / self.stance_step))

    @property
    def leg_length(self) -> float:
        """L0 + offset: the body-to-foot distance of an unloaded leg."""
        return self.resting_length + self.leg_offset

    @property
    def energy(self) -> float:
        """E = m g y + m vx² / 2 of the reference apex (the spring at rest), J."""
        return self.mass * (self.gravity * self.apex_height + 0.5 * self.apex_speed ** 2)

    # the hybrid-system interface of the stance phase (jaxbasin.core.system)
    def vector_field(self, x, u, mode):
        xr, yr, vx, vy = x[0], x[1], x[2], x[3]
        length = jnp.hypot(xr, yr)
        force = self.stiffness / self.mass * (self.resting_length - (length -
                                                                     self.leg_offset))
        return jnp.stack([vx, vy, force * xr / length, force * yr / length - self.gravity])

    def guards(self, x, mode):
        # downward crossings: the leg back at rest length (lengthening), the body at the
        # ground, the forward speed at -1e-5
        return jnp.stack([self.leg_length - jnp.hypot(x[0], x[1]), x[1],
                          x[2] + REVERSAL_SPEED])

    def guard_enabled(self, x, mode):
        return jnp.ones((3,), bool)

    def reset(self, x, mode, event):
        return x, mode, jnp.where(event == 0, HALT, FAIL).astype(jnp.int32)

    def terminal(self, x, mode):
        return jnp.asarray(RUNNING, jnp.int32)

    # the apex map
    def apex_state(self, s):
        """(y, vx) of normalized apex height ``s`` on the energy level (vibly's ``s2x``)."""
        e = jnp.asarray(self.energy, s.dtype)
        y = e * s / (self.mass * self.gravity)
        vx = jnp.sqrt(jnp.maximum(e * (1.0 - s) / self.mass * 2.0, 0.0))
        return y, vx

    def normalized_height(self, y, vx):
        """s = m g y / (m g y + m vx² / 2) (vibly's ``xp2s``)."""
        pe = self.mass * self.gravity * y
        return pe / (pe + 0.5 * self.mass * vx ** 2)

    def touchdown(self, y, vx, a):
        """Stance's start from the apex (y, vx) with angle of attack ``a``: the state
        (x_rel, y, vx, vy) at touchdown and whether the body falls first."""
        ll = self.leg_length
        foot_height = y - jnp.cos(a) * ll  # of the foot above ground at the apex
        falls = y <= foot_height
        vy = -jnp.sqrt(2.0 * self.gravity * jnp.maximum(foot_height, 0.0))
        return jnp.stack([-jnp.sin(a) * ll, jnp.cos(a) * ll, vx, vy]), falls

    def stance(self, x):
        """The stance from touchdown state ``x`` (4,) to its first event (module
        docstring): the end state and its status (HALT: lift-off; FAIL: fall or
        reversal; RUNNING: no event within 5 s)."""
        steps = math.ceil(MAX_PHASE_TIME / self.stance_step)
        st = integrate_until_stop(self, initial_state(x), jnp.zeros((), x.dtype),
                                  jnp.asarray(self.stance_step, x.dtype), steps)
        return st.x, st.status

    def step(self, s, a):
        """vibly's ``p_map`` for one normalized apex height ``s`` (1,) and angle of attack
        ``a`` (1,) in radians: the next apex's normalized height (1,) and whether the step
        failed (module docstring). For a failed step the height is that of the state
        where it failed (the starting apex for an infeasible start)."""
        s0, a0 = s[0], a[0]
        y, vx = self.apex_state(s0)
        ll = self.leg_length
        infeasible = (y - jnp.cos(a0) * ll < 0) | (y < 0)
        x_td, falls = self.touchdown(y, vx, a0)
        x_lo, status = self.stance(x_td)
        y_lo, vx_lo, vy_lo = x_lo[1], x_lo[2], x_lo[3]
        no_apex = vy_lo < 0  # vibly's flight finds no apex ahead: the body falls
        y_apex = y_lo + jnp.maximum(vy_lo, 0.0) ** 2 / (2.0 * self.gravity)
        bad_apex = (y_apex <= 0) | (jnp.abs(y_apex) <= APEX_ATOL) | (vx_lo <= 0)
        failed = infeasible | falls | (status == FAIL) | no_apex | bad_apex
        s_apex = self.normalized_height(y_apex, vx_lo)
        s_fail = jnp.where(infeasible, s0,
                           jnp.where(falls | no_apex, 0.0,
                                     self.normalized_height(y_lo, vx_lo)))
        s_next = jnp.where(failed, s_fail, s_apex)
        return jnp.stack([s_next]), failed


def vibly_grids(n_states: int | None = None, n_actions: int | None = None):
    """vibly's demo grids (``demos/computeQ_slip.py``): ``n_states`` normalized heights,
    ``np.linspace(0.1, 1, n_states + 1)[:-1]`` (default 180: 0.1 .. 0.995), and
    ``n_actions`` angles of attack on [-10°, 70°] in radians (default 161)."""
    n_s = 180 if n_states is None else n_states
    n_a = 161 if n_actions is None else n_actions
    return ((np.linspace(0.1, 1, n_s + 1)[:-1],),
            (np.linspace(-10 / 180 * np.pi, 70 / 180 * np.pi, n_a),))
