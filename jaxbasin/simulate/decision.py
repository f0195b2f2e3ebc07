"""One decision of a controlled continuous system: hold action ``a`` for one decision
interval (``system.interval``, ``system.substeps`` RK4 steps; ``jaxbasin.simulate.hybrid``).
``jaxbasin.tasks.HybridTask`` takes its fixed-interval decisions with it. Pure; works under
jit/vmap.
"""

from __future__ import annotations

from jaxbasin.simulate.hybrid import IntegratorSettings, SimState, integrate


def decision_step(system, state: SimState, action, settings: IntegratorSettings | None = None):
    """State after holding action index ``action`` (int32 scalar) for one decision."""
    u = system.actions[action]
    return integrate(system, state, u, system.interval, system.substeps, settings)
