"""The three-contact compass walker as a problem (thesis §2.3.1, §6.3 Fig. 6.14;
docs/compass_contact.md): its one-step basin learned with the Q engine on the
time-stepped task (``contact_walker_setup``; the latch is stepped by
``stepper.LatchedWalkerStepper``), benchmarked against its NumPy twin (``bench``). Its step
map and gait are ``gait``, walking runs ``simulate``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxbasin.learn.config import QConfig
from jaxbasin.learn.sampling import SliceSampler
from jaxbasin.problems.problem import BenchPlan, Problem, readout_point_bytes
from jaxbasin.problems.registry import register
from jaxbasin.problems.setup import Setup
from jaxbasin.systems.compass_walker.dynamics import THESIS_INTERVAL, THESIS_TORQUES, CompassWalker
from jaxbasin.systems.compass_walker.grid import THESIS_WALKER_COUNTS, thesis_walker_grid
from jaxbasin.systems.compass_walker.problem import LABELS, slice_reference
from jaxbasin.tasks.timestepped import TimeSteppedTask

from .balance_plan import BALANCE_PLAN
from .commands import GAIT_PLAN, SIMULATE_PLAN
from .dynamics import CompassContact
from .reproduce import REPRODUCTIONS
from .stepper import (
    LatchedWalkerStepper,
    contact_walker_settings,
)

# -- walking on ------------------------------------------------------------------------


def contact_walker_setup(counts=THESIS_WALKER_COUNTS, torques=THESIS_TORQUES,
                         passive: bool = False, dt: float = 1e-2, iterations: int = 20,
                         relaxation: float = 1.0, batch: int = 4096,
                         episodes: int = 200_000, horizon: int = 12, explore: float = 0.2,
                         points: int = 48, slope: float = 0.009,
                         leg_mass: float = 1e-5) -> Setup:
    """The one-step basin of the three-contact walker (issue 15, learning (a)): a decision
    holds a hip torque for 0.1 s (``THESIS_INTERVAL`` τ, ``round(interval/dt)`` Moreau
    steps); GOAL at a heel strike, FAIL at a fall (hip contact) or lift-off. Cells over the
    ODE walker's reduced coordinates ``(θ, φ, θ', φ')`` of the stance leg on the thesis
    grid (``reduced``), so the table is the ODE walker's. Episodes start uniformly on the
    double-stance slice θ in [0, 1], θ' in [-1.5, 0]. The reference is the ODE walker's
    actuated bound (``walker_actuated_bound``; passive: its simulated passive basin)."""
    walker = CompassContact(slope=slope, leg_mass=leg_mass)
    settings = contact_walker_settings(dt=dt, iterations=iterations, relaxation=relaxation)
    levels = (0.0,) if passive else tuple(torques)
    controls = jnp.stack([walker.hip_torque(t) for t in levels])
    steps = max(1, int(round(THESIS_INTERVAL / dt)))

    def to_point(theta, dtheta):
        q, v = walker.slice_to_state(theta, dtheta)
        return jnp.concatenate([q, v], axis=-1)

    sampler = SliceSampler(jnp.asarray([0.0, -1.5]), jnp.asarray([1.0, 0.0]), to_point)
    task = TimeSteppedTask(walker, settings, controls, thesis_walker_grid(tuple(counts)),
                           sampler, None, steps=steps, stepper=LatchedWalkerStepper())
    theta, dtheta, th, dth, reference, ref_name = slice_reference(
        CompassWalker(slope=slope), points, passive)
    ref_name = "ODE walker's " + ref_name
    qv = to_point(jnp.asarray(th.ravel(), jnp.float32), jnp.asarray(dth.ravel(), jnp.float32))
    cfg = QConfig(batch=min(batch, max(episodes, 1)), horizon=horizon, explore=explore)
    extras = {"slope": slope, "leg_mass": leg_mass, "dt": dt, "iterations": iterations,
              "relaxation": relaxation, "steps_per_decision": steps, "horizon": horizon,
              "passive": passive}
    return Setup("compass-contact", task, cfg, {"theta": theta, "dtheta": dtheta},
                 np.asarray(qv), reference, ref_name, episodes, extras, labels=LABELS)


def _setup(grid=None, passive=False, batch=None, horizon=None, episodes=None) -> Setup:
    kw = {k: v for k, v in (("counts", grid), ("batch", batch), ("horizon", horizon),
                            ("episodes", episodes)) if v is not None}
    return contact_walker_setup(passive=passive, **kw)


def _footprint(counts, passive):
    return 1, 1 if passive else len(THESIS_TORQUES), 48 ** 2, readout_point_bytes(8, 4)


def _bench(batches, devices, repeats, **kw):
    from .bench import bench_contact_walker

    return bench_contact_walker(batches, devices, repeats, **kw)


PROBLEM = register(Problem(
    name="compass-contact",
    order=70,
    simulate=SIMULATE_PLAN, gait=GAIT_PLAN,
    balance=BALANCE_PLAN,
    reproductions=REPRODUCTIONS,
    description="compass walker with three contacts (feet, hip), Moreau time-stepping "
                "(§2.3.1, §6.3 Fig. 6.14)",
    system=CompassContact,
    setup=_setup,
    grid_axes=("theta", "phi", "dtheta", "dphi"),
    default_grid=THESIS_WALKER_COUNTS,
    named_grids={"thesis": THESIS_WALKER_COUNTS},
    variants=("passive",),
    footprint=_footprint,
    labels=LABELS,
    bench=BenchPlan(runner=_bench, batches=(4096,), episodes=4),
))

