"""The three-contact compass walker's balance subtasks (thesis §6.3, Fig. 6.14–6.15;
docs/balance.md): the walker of ``jaxbasin.systems.compass_contact.dynamics`` as ``ContactModes``.

Contacts and labels. The walker's bitmask (``TimeStepState.closed``) has bit 0 = stance
foot, bit 1 = swing foot, bit 2 = hip (the fall contact), labelled by *role*: at a heel
strike ``walk_step`` relabels, so the foot the walker stands on is always bit 0. The
thesis's strings (Fig. 6.14) name contact 1, 2, 3 in order; its step "xxo -> oxo -> xxo"
opens contact 1 (the trailing foot lifts) while contact 2 carries the walker, and closes it
again at the strike. In role labels that is swing, stance, hip, so the labels here are
written in the order (swing, stance, hip) (``ModeSpace.order = (1, 0, 2)``): "oxo" is
single stance, "xxo" the heel-strike (double-stance) instant, "ooo" flight, "xoo" standing
on the swing foot alone.

Model consequences (``jaxbasin.systems.compass_contact.dynamics``, "Scuffing"): the swing foot's
contact exists only in front of the stance foot and the hip, so the trailing foot of a
double stance carries nothing and "xxo" lasts one time step; "keep xxo" (standing on both
feet) and standing on the trailing foot (a backward step) are not in the model.

Starts per configuration (``compass_modes``): "oxo" stance foot at the origin at rest,
legs and rates uniform; "xxo" the double-stance slice just after a strike
(``slice_to_state``, both feet reported closed as at a strike); "ooo" the single-stance
states lifted by up to 0.05 l with a small base velocity; "xoo" the swing foot on the ground,
the stance foot above it. Each is drawn for both signs of the stance angle and the first
whose geometry (gaps with the swing latch, ``CompassContact.gaps``) is the wanted
configuration is used; where none is, the subtask's episode ends at once
(``ModeTask.begin``).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxbasin.balance.modes import ModeSpace
from jaxbasin.balance.subtasks import ContactModes, ModeTask
from jaxbasin.core.grid import uniform_grid
from jaxbasin.mechanics.contacts import contact_bitmask

from .dynamics import (
    HIP,
    STANCE,
    STANCE_BIT,
    SWING,
    SWING_BIT,
    CompassContact,
)
from .stepper import (
    WalkerState,
    contact_walker_settings,
    walker_state,
    walker_step,
)

#: Hip torques of the actions (the ODE walker's units, ``CompassContact.hip_torque``).
COMPASS_TORQUES = (-15.0, -7.5, 0.0, 7.5, 15.0)
#: Where the cells are read: θ, φ, θ', φ' (rad, rad/τ) and the default counts.
COMPASS_LOW = (-0.8, -1.6, -2.0, -3.0)
COMPASS_HIGH = (0.8, 1.6, 1.0, 3.0)
COMPASS_COUNTS = (8, 6, 6, 6)
#: The thesis's named sequences (§6.3), in this module's labels. The printed run ends in
#: "oxx", which closes contact 3 (a fall), read as a slip for landing on the other foot.
NAMED_SEQUENCES = {
    "step": "xxo,oxo,xxo",
    "run": "xxo,oxo,ooo,oxo",
    "backward-step": "xxo,xoo,xxo",
    "standing": "xxo,xxo",
    "single-stance": "oxo,oxo",
}


def compass_space() -> ModeSpace:
    """Three contacts, the hip the fall contact, labels in the order (swing, stance, hip)."""
    return ModeSpace(3, fall=(HIP,), order=(SWING, STANCE, HIP),
                     names=("stance foot", "swing foot", "hip"))


def _config_of(walker: CompassContact, state: WalkerState, tol: float):
    """The bitmask of the contacts whose gap (with the state's swing latch) is at most
    ``tol``: the configuration a state's geometry is in."""
    gaps = walker.with_armed(state.armed).gaps(state.ts.q)
    return contact_bitmask(gaps <= tol)


def _start(walker, q, v, tol, closed=None, armed=None) -> WalkerState:
    st = walker_state(walker, q.astype(jnp.float32), v.astype(jnp.float32))
    if armed is not None:  # a foot placed on the ground has armed its contact
        st = WalkerState(st.ts, jnp.asarray(armed, bool))
    c = _config_of(walker, st, tol) if closed is None else jnp.asarray(closed, jnp.int32)
    return WalkerState(dataclasses.replace(st.ts, closed=c.astype(jnp.int32)), st.armed)


def _pick(candidates, config):
    """The first of the candidate states whose geometric configuration is ``config``
    (else the first: its episode then ends at once, ``ModeTask.begin``)."""
    out = candidates[-1]
    for cand in reversed(candidates[:-1]):
        ok = cand.ts.closed == config
        out = jax.tree.map(lambda a, b, ok=ok: jnp.where(ok, a, b), cand, out)
    return out


def compass_modes(walker: CompassContact, settings, torques=COMPASS_TORQUES) -> ContactModes:
    """``ContactModes`` of the walker (module docstring): one ``walker_step`` (with the leg
    swap at a strike) per time step, configuration = the time-stepper's ``closed``,
    features = the reduced ``(θ, φ, θ', φ')``; the state is a ``WalkerState``."""
    controls = jnp.stack([walker.hip_torque(t) for t in torques])
    tol = float(settings.gap_tolerance)

    def advance(state, a):
        return walker_step(walker, settings, state, controls[a])[0]

    def sample(u, config):
        a_st = 0.05 + 0.45 * u[0]                 # |θ_st|
        phi = -1.2 + 2.4 * u[1]
        dth = -1.5 + 2.0 * u[2]
        dsw = -2.5 + 5.0 * u[3]
        lift = 0.002 + 0.048 * u[4]
        dbase = -0.2 + 0.4 * u[5]
        zero = jnp.zeros(())
        cands = []
        for sign in (1.0, -1.0):
            th = sign * a_st
            q1 = jnp.stack([zero, zero, th, th - phi])           # stance foot at the origin
            v1 = jnp.stack([zero, zero, dth, dsw])
            cands.append(("single", q1, v1))
            cands.append(("flight", q1.at[1].set(lift), v1.at[0].set(dbase).at[1].set(dbase)))
            tw = -sign * (0.05 + 0.9 * u[1]) * a_st             # |θ_sw| < |θ_st|
            q2 = jnp.stack([zero, jnp.cos(tw) - jnp.cos(th), th, tw])   # swing foot down
            cands.append(("swing", q2, jnp.stack([zero, zero, dth, zero])))
        qs, vs = walker.slice_to_state(a_st, -1.2 * u[2])
        states = [_start(walker, q, v, tol, armed=True if kind == "swing" else None)
                  for kind, q, v in cands]
        states.append(_start(walker, qs, vs, tol, closed=STANCE_BIT | SWING_BIT))
        double = states[-1]
        single = _pick(states[:-1], config)
        return jax.tree.map(lambda a, b: jnp.where(config == (STANCE_BIT | SWING_BIT), a, b),
                            double, single)

    def features(state):
        return walker.reduced(state.ts.q, state.ts.v)

    return ContactModes(advance=advance, config=lambda s: s.ts.closed, features=features,
                        sample=sample, n_uniforms=6, n_actions=len(torques),
                        solver_status=lambda s: s.ts.status)


def compass_task(counts=COMPASS_COUNTS, dt: float = 0.02, steps: int = 10,
                 keep_decisions: int = 4, iterations: int = 20, slope: float = 0.009,
                 leg_mass: float = 1e-3, torques=COMPASS_TORQUES) -> ModeTask:
    """The walker's 16 subtasks as one ``ModeTask``: decisions of ``steps`` Moreau steps of
    ``dt`` (τ), keeps of ``keep_decisions`` decisions, cells ``counts`` over (θ, φ, θ', φ')
    on ``COMPASS_LOW/HIGH``; ``iterations`` solver sweeps per step."""
    walker = CompassContact(slope=slope, leg_mass=leg_mass)
    settings = contact_walker_settings(dt=dt, iterations=iterations)
    grid = uniform_grid(COMPASS_LOW, COMPASS_HIGH, tuple(int(c) for c in counts))
    return ModeTask(compass_modes(walker, settings, torques), grid, compass_space(),
                    steps=steps, keep_decisions=keep_decisions)


__all__ = ["COMPASS_COUNTS", "COMPASS_TORQUES", "NAMED_SEQUENCES", "STANCE",
           "compass_modes", "compass_space", "compass_task"]
