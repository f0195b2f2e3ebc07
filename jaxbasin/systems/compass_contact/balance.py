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

Configurations are read from impulses (``carrying``: closed = on the ground *and* carrying
normal impulse; a start state's from its geometry), the feet's impulses act along the
slope's normal (``compass_task``'s ``contact_frame``), and the cells are over
(θ, φ, ρ, φ') with ρ the stance rate between the lift-off and vault-over thresholds
(``stance_margin_coordinate``; issue 25, docs/balance.md).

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
#: Where the cells are read: θ, φ, θ' (or ρ, ``stance_margin_coordinate``; its range
#: [-2, 1] in 6 cells puts faces at ρ = -1 and 0), φ' (rad, rad/τ) and the default counts.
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


def carrying(state) -> jax.Array:
    """The configuration after a time step: the contacts closed at the step's midpoint
    that carry a positive normal impulse, as a bitmask (``TimeStepState`` ``state``). A
    contact inside the gap margin with ``Λ_N = 0`` is leaving (or grazing) and counts as
    open: a stance foot at lift-off, in flight from the first step, is not single stance
    (issue 25: from (θ, θ') = (0.2, -1.05) the gap test called it closed).

    One exception, in ``compass_modes``' ``advance``: at a heel strike after single stance
    (the stance foot carried the walker in the step before) the trailing foot counts as
    closed if it is on the ground at the strike step's midpoint. The strike instant is the
    double stance ``xxo`` of the thesis's step (Fig. 6.14): in the plastic strike of the
    simplest walker the trailing foot leaves with no impulse, and whether the Moreau step
    that spans the strike gives it some (the finite forces before the impact) is a matter
    of where the strike falls in the step. A strike from flight is a landing,
    ``ooo -> oxo``."""
    return state.closed & contact_bitmask(state.impulse_n > 0)


#: The third cell axis (``compass_task``'s ``stance_axis``): 'margins' (the stance rate
#: measured between the lift-off and the vault-over thresholds,
#: ``stance_margin_coordinate``) or 'rate' (θ' itself).
STANCE_AXES = ("margins", "rate")


def stance_margin_coordinate(theta, dtheta, slope):
    """The stance rate θ' (rad/τ) measured between the two thresholds that decide a
    single stance, at the stance angle θ (rad) on a slope γ (rad): ``ρ = (θ' - s) / (s - f)``
    with the vault-over rate ``s = -2 sin((θ - γ)/2)`` and the lift-off rate
    ``f = -sqrt(cos γ / cos θ)``. Array-valued, any matching shapes.

    ``ρ = 0`` is the separatrix of the stance leg's inverted pendulum (single-stance energy
    ``½θ'² + cos(θ - γ) = 1``, the top of the arc: with ``ρ < 0`` and θ > γ the walker
    vaults over the stance foot, with ``ρ > 0`` it falls back); ``ρ = -1`` is the free
    foot's lift-off (``θ'² cos θ = cos γ``: faster, the free foot's acceleration across the
    slope is upward, so the first step is flight). ``ρ`` is increasing in θ' at every θ, and
    ``ρ ≈ θ'`` near θ = γ. Uniform cells in θ' put both thresholds inside cells (issue 25:
    at θ = 0.2 the lift-off is θ' = -1.010, inside the cell [-1.5, -1.0), and the vault
    is the diagonal ``θ' ≈ -(θ - γ)`` across the cells); uniform cells in ρ with faces at
    0 and -1 have both on cell faces, at every θ. The hip torques shift the vault by
    ~β |T| (1.5 % at β = 1e-3, |T| = 15). Beyond |θ| = 1.5 rad (a fall) ``cos θ`` is held
    at ``cos 1.5``, so ρ stays finite. Thesis §6.3: the cells are the designer's choice."""
    s = -2.0 * jnp.sin(0.5 * (theta - slope))
    f = -jnp.sqrt(jnp.cos(slope) / jnp.maximum(jnp.cos(theta), jnp.cos(1.5)))
    return (dtheta - s) / (s - f)


def compass_modes(walker: CompassContact, settings, torques=COMPASS_TORQUES,
                  stance_axis: str = "margins") -> ContactModes:
    """``ContactModes`` of the walker (module docstring): one ``walker_step`` (with the leg
    swap at a strike) per time step; configuration = the contacts that carry impulse in
    it (``carrying``; a start state's is its geometry, ``_start``); features = the
    reduced ``(θ, φ, θ', φ')`` with θ' replaced by ``stance_margin_coordinate`` when
    ``stance_axis`` is 'margins'; the state is a ``WalkerState``."""
    if stance_axis not in STANCE_AXES:
        raise ValueError(f"stance_axis must be one of {STANCE_AXES}, got {stance_axis!r}")
    controls = jnp.stack([walker.hip_torque(t) for t in torques])
    tol = float(settings.gap_tolerance)

    def advance(state, a):
        nxt, strike = walker_step(walker, settings, state, controls[a])
        closed = carrying(nxt.ts)
        # the strike instant is double stance: the trailing foot (bit 1 after the swap)
        # carried the walker until the strike and is on the ground at it, whatever share
        # of the step's impulse it got (``carrying_at_strike``)
        trailing = strike & ((state.ts.closed & STANCE_BIT) != 0) & (
            (nxt.ts.closed & SWING_BIT) != 0)
        closed = jnp.where(trailing, closed | SWING_BIT, closed)
        return WalkerState(dataclasses.replace(nxt.ts, closed=closed.astype(jnp.int32)),
                           nxt.armed)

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
        z = walker.reduced(state.ts.q, state.ts.v)
        if stance_axis == "rate":
            return z
        return z.at[2].set(stance_margin_coordinate(z[0], z[2], walker.slope))

    return ContactModes(advance=advance, config=lambda s: s.ts.closed, features=features,
                        sample=sample, n_uniforms=6, n_actions=len(torques),
                        solver_status=lambda s: s.ts.status)


def compass_task(counts=COMPASS_COUNTS, dt: float = 0.02, steps: int = 10,
                 keep_decisions: int = 4, iterations: int = 20, slope: float = 0.009,
                 leg_mass: float = 1e-3, torques=COMPASS_TORQUES,
                 contact_frame: str = "slope", stance_axis: str = "margins") -> ModeTask:
    """The walker's 16 subtasks as one ``ModeTask``: decisions of ``steps`` Moreau steps of
    ``dt`` (τ), keeps of ``keep_decisions`` decisions, cells ``counts`` over (θ, φ, θ', φ')
    on ``COMPASS_LOW/HIGH``; ``iterations`` solver sweeps per step.

    ``contact_frame`` (``CompassContact``): 'slope' (default) keeps a foot's normal impulse
    on the slope's normal, so a foot that carries nothing cannot move into the slope. In
    the 'leg' frame the normal is the leg: a stance leg that would pull gets ``Λ_N = 0``
    and its free foot moves on its own, into the slope where its acceleration across it,
    ``θ'² cos θ - cos γ``, is negative (issue 25: from (0.2, -1.0005) it sank 1.1e-4 l in
    6 steps of 0.02 τ, reported closed throughout). Between the two lift-off tests,
    ``cos(θ - γ) < θ'² < cos γ / cos θ``, the leg pulls but the free foot would sink: in
    the slope frame the foot slides on the slope with a small normal impulse (a closed,
    carrying contact), which is what a foot of mass β does there.

    ``stance_axis`` (``STANCE_AXES``): the third cell axis, 'margins' (default:
    ``stance_margin_coordinate``, cells of width 0.5 with faces at the vault, ρ = 0, and
    the lift-off, ρ = -1) or 'rate' (θ', the earlier uniform cells)."""
    walker = CompassContact(slope=slope, leg_mass=leg_mass, contact_frame=contact_frame)
    settings = contact_walker_settings(dt=dt, iterations=iterations)
    grid = uniform_grid(COMPASS_LOW, COMPASS_HIGH, tuple(int(c) for c in counts))
    return ModeTask(compass_modes(walker, settings, torques, stance_axis), grid,
                    compass_space(),
                    steps=steps, keep_decisions=keep_decisions)


__all__ = ["COMPASS_COUNTS", "COMPASS_TORQUES", "NAMED_SEQUENCES", "STANCE", "carrying",
           "compass_modes", "compass_space", "compass_task"]
