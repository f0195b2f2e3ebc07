"""Simulation: the hybrid RK4 with in-step event location (``hybrid``), fixed-interval
decisions (``decision``) and Moreau time-stepping for contact systems (``timestepping``,
imported from its module: ``jaxbasin.simulate.timestepping``)."""

from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import (
    IntegratorSettings,
    SimState,
    initial_state,
    integrate,
    integrate_until_stop,
    rk4_step,
)

__all__ = [
    "IntegratorSettings", "SimState", "decision_step", "initial_state", "integrate",
    "integrate_until_stop", "rk4_step",
]
