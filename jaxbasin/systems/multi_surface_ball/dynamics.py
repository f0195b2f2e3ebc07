"""Multi-surface bouncing ball (thesis §6.2.2; docs/systems.md).

Multi-surface ball: three surfaces with restitutions ``restitutions`` (default 0.8, 1, 1/0.8)
lie at the same height; the mode is the surface beneath the ball (0-based: mode 0 is the
thesis's S = 1). At an apex (x' = 0, x > 0) a controller may shift the surface by u. The
allowed shifts depend on the apex height: u = 0 below L1, u in {-1, 0, 1} for L1 <= x < L2,
u in {-2, ..., 2} from L2 up; the surface must stay in 1..3. Between apexes the ball falls,
bounces once (apex height scales by ε² — velocity restitution), and rises to the next apex.
For the integrator the apex is a second guard, ``x'`` crossing zero downwards with x > 0,
that halts integration (status HALT) so that a decision can be taken there.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, HALT, RUNNING, check_positive_int, check_range
from jaxbasin.systems.bouncing_ball.dynamics import ballistic_field


@pytree_dataclass
class MultiSurfaceBall:
    """Ball over three switchable surfaces (thesis §6.2.2, Fig. 6.6, eqs. 6.5–6.8; docs/systems.md).

    Args:
      restitutions: ε of surfaces S = 1, 2, 3 (static tuple, each >= 0).
      levels: (L1, L2), apex heights that unlock shifts of 1 and 2 surfaces; 0 < L1 <= L2.
      gravity: g > 0 (m/s²).
      max_shift: the largest |u| (static, 2 in the thesis).
    """

    restitutions: tuple[float, ...] = static_field((0.8, 1.0, 1.0 / 0.8))
    levels: tuple[float, float] = static_field((3.0, 6.0))
    gravity: float = 9.81
    max_shift: int = static_field(2)

    n_state = 2
    state_names = ("x", "dx")
    terminal_events = (False, True)
    #: The floor is a contact (a ball on it moving down bounces at once); the apex only marks
    #: where decisions are taken, and flights start on it (``hybrid.contact_guards``).
    contact_guards = (True, False)

    def __post_init__(self):
        if len(self.restitutions) < 1:
            raise ValueError("restitutions must name at least one surface")
        for e in self.restitutions:
            check_range("restitutions", e, 0.0, 10.0)
        if len(self.levels) != 2:
            raise ValueError(f"levels must be (L1, L2), got {self.levels!r}")
        l1, l2 = self.levels
        check_range("levels[0] (L1)", l1, 0.0, 1e6, low_open=True)
        check_range("levels[1] (L2)", l2, 0.0, 1e6, low_open=True)
        if l1 > l2:
            raise ValueError(f"levels must satisfy L1 <= L2, got L1={l1}, L2={l2}")
        check_range("gravity", self.gravity, 0.0, 1e6, low_open=True)
        check_positive_int("max_shift", self.max_shift)

    @property
    def n_surfaces(self) -> int:
        return len(self.restitutions)

    @property
    def actions(self):
        """Surface shifts u = -max_shift..max_shift, shape (2 max_shift + 1,)."""
        return jnp.arange(-self.max_shift, self.max_shift + 1)

    def allowed_shifts(self, height, surface):
        """Bool mask over ``actions``: which shifts are allowed at an apex of this height on
        this surface (0-based). u = 0 is always allowed."""
        u = self.actions
        l1, l2 = self.levels
        reach = jnp.where(height >= l2, 2, jnp.where(height >= l1, 1, 0))
        target = surface + u
        return (jnp.abs(u) <= reach) & (target >= 0) & (target < self.n_surfaces)

    def vector_field(self, x, u, mode):
        return ballistic_field(x, self.gravity)

    def guards(self, x, mode):
        """Impact (x crosses 0 downwards) and apex (x' crosses 0 downwards)."""
        return jnp.stack([x[0], x[1]])

    def guard_enabled(self, x, mode):
        # Impacts need no condition (see BouncingBall); an apex (x' crossing 0 downwards)
        # only happens in flight, x >= 0, so it needs none either (conditions are tested at
        # the crossing, ``hybrid._crossing``).
        return jnp.ones((2,), bool)

    def reset(self, x, mode, event):
        eps = jnp.asarray(self.restitutions)[mode]
        bounced = jnp.stack([jnp.zeros_like(x[0]), -eps * x[1]])
        apex = jnp.stack([x[0], jnp.zeros_like(x[1])])
        x_plus = jnp.where(event == 0, bounced, apex)
        stuck = (event == 0) & (bounced[1] <= 0)
        status = jnp.where(event == 1, HALT, jnp.where(stuck, FAIL, RUNNING))
        return x_plus, mode, status.astype(jnp.int32)

    def terminal(self, x, mode):
        return jnp.asarray(RUNNING, jnp.int32)

    def next_apex_height(self, height, surface):
        """Closed form of one apex-to-apex flight: height ε_S² h (the independent oracle)."""
        eps = jnp.asarray(self.restitutions)[surface]
        return eps * eps * height
