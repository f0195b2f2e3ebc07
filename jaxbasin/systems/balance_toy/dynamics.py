"""A small contact system for the balance machinery: a point mass on a floor next to a wall
whose touch is a fall (thesis §6.3 in miniature; docs/balance.md).

The mass moves in the plane, ``q = (x, y)`` (m), under gravity ``g`` (m/s²) and a thrust
``(f_x, f_y)`` per action (N for a unit mass). Two frictionless contacts with Newton
restitution 0, integrated by Moreau time-stepping (``jaxbasin.simulate.timestepping``):

====  =======  ============================  =====
bit   contact  gap ``g_N`` (m)               fall
====  =======  ============================  =====
0     floor    ``y``                          no
1     wall     ``wall - x``                   yes
====  =======  ============================  =====

So there are 4 configurations: ``oo`` (flight), ``xo`` (on the floor) and the two falls
``ox``, ``xx``; 4 balance subtasks: stay on the floor, take off, land, stay airborne. Every
answer can be checked by hand: on the floor the mass slides at constant speed plus thrust,
in flight it is a parabola, so which transitions are possible from where follows from
kinematics, and the tests compare the learned tables with direct simulation.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from jaxbasin.balance.modes import ModeSpace
from jaxbasin.balance.subtasks import ContactModes, ModeTask
from jaxbasin.core.grid import uniform_grid
from jaxbasin.mechanics import ContactLaw, ContactSystem
from jaxbasin.simulate.timestepping import TimeStepSettings, initial_state, moreau_step

FLOOR, WALL = 0, 1
#: Thrusts (f_x, f_y) of the actions: no thrust, push left/right, jump straight / left /
#: right (f_y above g lifts off).
TOY_THRUSTS = ((0.0, 0.0), (-1.0, 0.0), (1.0, 0.0), (0.0, 3.0), (-1.0, 3.0), (1.0, 3.0))
#: Where states start and cells are read: x, y, x', y' (m, m/s).
TOY_LOW = (-1.0, 0.0, -2.0, -2.0)
TOY_HIGH = (1.0, 1.0, 2.0, 2.0)


def toy_space() -> ModeSpace:
    """Floor (bit 0) and wall (bit 1, the fall contact)."""
    return ModeSpace(2, fall=(WALL,), names=("floor", "wall"))


def toy_system(wall: float = 1.0, gravity: float = 1.0) -> ContactSystem:
    """The point mass (unit mass) with the floor and the wall at ``x = wall``; ``gravity``
    (m/s², downwards; ``ContactSystem`` takes the potential's gradient per unit mass,
    ``P = g y``)."""
    return ContactSystem(
        kinematics=lambda q: q, normal_gaps=lambda q: jnp.stack([q[1], wall - q[0]]),
        n_dof=2, n_contacts=2, body_mass=jnp.ones(2, jnp.float32),
        gravity=jnp.asarray([0.0, gravity], jnp.float32), law=ContactLaw())


def toy_modes(system: ContactSystem, settings: TimeStepSettings,
              thrusts=TOY_THRUSTS) -> ContactModes:
    """``ContactModes`` of the point mass: one Moreau step per time step, the
    configuration is the step's closed-contact bitmask; starts on the floor (y = y' = 0) or
    in flight (y in (0.05, 1], any y') with x, x' uniform on the box ``TOY_LOW/HIGH``."""
    controls = jnp.asarray(thrusts, jnp.float32)
    low, high = jnp.asarray(TOY_LOW, jnp.float32), jnp.asarray(TOY_HIGH, jnp.float32)

    def advance(state, a):
        return moreau_step(system, settings, state, controls[a])

    def sample(u, config):
        z = low + u * (high - low)
        on_floor = (config & (1 << FLOOR)) != 0
        y = jnp.where(on_floor, 0.0, 0.05 + 0.95 * u[1])
        vy = jnp.where(on_floor, 0.0, z[3])
        st = initial_state(system, jnp.stack([z[0], y]), jnp.stack([z[2], vy]))
        return dataclasses.replace(st, closed=jnp.asarray(config, jnp.int32))

    return ContactModes(advance=advance, config=lambda s: s.closed,
                        features=lambda s: jnp.concatenate([s.q, s.v]), sample=sample,
                        n_uniforms=4, n_actions=int(controls.shape[0]))


def toy_task(counts=(8, 4, 8, 4), dt: float = 0.02, steps: int = 5,
             keep_decisions: int = 5, wall: float = 1.0, gravity: float = 1.0) -> ModeTask:
    """The toy's 4 subtasks as one ``ModeTask``: decisions of ``steps`` Moreau steps of
    ``dt`` (s), keeps of ``keep_decisions`` decisions, cells ``counts`` over
    (x, y, x', y') on ``TOY_LOW/HIGH``; the wall at ``x = wall`` (m), ``gravity`` (m/s²)."""
    system = toy_system(wall, gravity)
    settings = TimeStepSettings(dt=dt, iterations=4)
    grid = uniform_grid(TOY_LOW, TOY_HIGH, tuple(int(c) for c in counts))
    return ModeTask(toy_modes(system, settings), grid, toy_space(), steps=steps,
                    keep_decisions=keep_decisions)


@dataclass(frozen=True)
class BalanceToy:
    """The toy's parameters, as ``jaxbasin systems`` lists them (the defaults of
    ``toy_task``): the wall at ``x = wall`` (m), ``gravity`` (m/s²), decisions of ``steps``
    Moreau steps of ``dt`` (s), keeps of ``keep_decisions`` decisions, ``counts`` cells over
    (x, y, x', y'). The actions are the thrusts ``TOY_THRUSTS`` (N per unit mass).

    Example::

        task = BalanceToy().task()         # toy_task() at these parameters
        task.n_subtasks                    # 4
    """

    wall: float = 1.0
    gravity: float = 1.0
    dt: float = 0.02
    steps: int = 5
    keep_decisions: int = 5
    counts: tuple[int, ...] = (8, 4, 8, 4)

    #: The state: position and velocity of the mass (m, m/s).
    state_names = ("x", "y", "dx", "dy")

    @property
    def actions(self) -> np.ndarray:
        """(6, 2) thrusts (f_x, f_y) of the actions."""
        return np.asarray(TOY_THRUSTS, np.float32)

    def task(self, counts=None) -> ModeTask:
        """``toy_task`` at these parameters (``counts`` None: ``self.counts``)."""
        return toy_task(self.counts if counts is None else counts, self.dt, self.steps,
                        self.keep_decisions, self.wall, self.gravity)
