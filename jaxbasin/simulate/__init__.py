"""Simulation engine: hybrid RK4 with in-step event location, decisions, time-stepping."""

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
