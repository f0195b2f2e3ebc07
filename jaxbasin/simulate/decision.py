"""One decision of a controlled system: hold action ``a`` for one decision interval.

The learners treat every system alike through ``decision_step``: a continuous system is
integrated with its own ``interval`` and ``substeps`` (``jaxbasin.simulate.hybrid``); a
discrete system (the gridworld) supplies ``transition``. Pure; works under jit/vmap.
"""

from __future__ import annotations

from jaxbasin.simulate.hybrid import IntegratorSettings, SimState, integrate


def decision_step(system, state: SimState, action, settings: IntegratorSettings | None = None):
    """State after holding action index ``action`` (int32 scalar) for one decision."""
    transition = getattr(system, "transition", None)
    if transition is not None:
        return transition(state, action)
    u = system.actions[action]
    return integrate(system, state, u, system.interval, system.substeps, settings)
