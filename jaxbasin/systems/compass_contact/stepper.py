"""The three-contact walker stepped with its swing-foot latch (thesis §2.3.1): the
time-stepper's settings for it, the contact tests of a step (heel strike, fall, lift-off),
the ``WalkerState`` that carries the latch, one latched Moreau step, and the
``LatchedWalkerStepper`` that makes ``jaxbasin.tasks.timestepped.TimeSteppedTask`` step it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.simulate.timestepping import (
    TimeStepSettings,
    TimeStepState,
    initial_state,
    moreau_step,
)

from .dynamics import (
    HIP_BIT,
    STANCE,
    STANCE_BIT,
    SWING,
    SWING_BIT,
    CompassContact,
)

#: Defaults of the time-stepper for this walker (``dynamics`` docstring, "The contact
#: frames").
DEFAULT_DT = 1e-3
DEFAULT_ITERATIONS = 20
DEFAULT_RELAXATION = 1.0


def contact_walker_settings(dt: float = DEFAULT_DT, iterations: int = DEFAULT_ITERATIONS,
                    relaxation: float = DEFAULT_RELAXATION, **kw) -> TimeStepSettings:
    """Time-stepper settings for the walker: step ``dt`` (τ), ``iterations`` sweeps,
    over-relaxation ``relaxation`` (others as ``TimeStepSettings``)."""
    return TimeStepSettings(dt=dt, iterations=iterations, relaxation=relaxation, **kw)


def heel_struck(state: TimeStepState):
    """Whether the step ending in ``state`` struck the ground with the swing foot: its
    (enabled) contact closed with a positive normal impulse. () bool."""
    return ((state.closed & SWING_BIT) != 0) & (state.impulse_n[SWING] > 0)


def fallen(state: TimeStepState):
    """Whether the hip contact closed (a fall, thesis §6.3). () bool."""
    return (state.closed & HIP_BIT) != 0


def lifted_off(state: TimeStepState):
    """Whether the stance foot lifted off in the step ending in ``state`` (running): its
    contact was open at the step's midpoint, or closed but carrying no normal impulse.
    () bool.

    The second case is the one that matters: it is Garcia's lift-off, the stance leg going
    into tension (``θ'² > cos(θ - γ)`` at zero torque). In the leg contact frame the normal
    impulse is the leg's compression; when the leg would pull, the solver's answer is
    ``Λ_N = 0``, and the free foot, swinging about the hip, can move along or into the slope
    (its acceleration across the slope is ``θ'² cos θ - cos γ``, negative for θ > 0.55 at
    θ' = -1.1), so the gap stays closed while the foot carries nothing. A test of the gap
    alone called those states standing, and the learned basin of the contact walker had a
    patch beyond the lift-off edge (θ > 0.55, θ' < -1) that the ODE walker does not have
    (docs/compass_contact.md, "Lift-off"). With the base at the stance foot a resting
    stance contact never opens by itself (module docstring), so an open bit 0 is a real
    lift-off too."""
    open_ = (state.closed & STANCE_BIT) == 0
    return open_ | (state.impulse_n[STANCE] <= 0)


@pytree_dataclass
class WalkerState:
    """The walker's state between Moreau steps: the time-stepper's state (q, v, impulses,
    the ``closed`` bitmask of contacts (stance foot, swing foot, hip), ...) and the latch
    ``armed`` () bool of the swing foot's contact (``CompassContact.swing_enabled``)."""

    ts: TimeStepState
    armed: jax.Array


def walker_state(walker: CompassContact, q, v, t=0.0) -> WalkerState:
    """A running ``WalkerState`` at ``(q, v)`` (4,) each; armed if the swing foot is already
    clear in front (not on the double-stance slice, where it is behind)."""
    state = initial_state(walker, q, v, t)
    return WalkerState(state, walker.swing_clear_in_front(state.q))


def walker_step(walker: CompassContact, settings: TimeStepSettings, state: WalkerState,
                u=None, swap: bool = True) -> tuple[WalkerState, jax.Array]:
    """One Moreau step of the walker with its swing-foot latch; returns ``(state, strike)``.

    The step runs with the contact armed or not as ``state.armed`` says; after it the latch
    arms if the swing foot is clear in front. At a heel strike (``heel_struck``) with
    ``swap`` the legs are relabelled (``swap_legs``) and the latch is cleared: the walker
    walks on, step after step, and bit 0 of ``closed`` is always the stance foot (at the
    strike step both feet: ``STANCE_BIT | SWING_BIT``). Pure; jit and vmap (``swap`` is
    static)."""
    nxt = moreau_step(walker.with_armed(state.armed), settings, state.ts, u)
    strike = heel_struck(nxt) & (state.ts.status == RUNNING)
    armed = state.armed | walker.swing_clear_in_front(nxt.q)
    if swap:
        swapped = walker.swap_legs(nxt)
        nxt = jax.tree.map(lambda a, b: jnp.where(strike, a, b), swapped, nxt)
        armed = armed & ~strike
    return WalkerState(nxt, armed), strike


def walker_outcome(walker: CompassContact | None = None):
    """``outcome(state) -> status`` of a one-step task: FAIL when the hip contact closed (a
    fall), GOAL at a heel strike, FAIL when the stance foot lifted off before (at the strike
    step the old stance foot leaves the ground: that is the step's end, not a lift-off),
    RUNNING otherwise. ``walker`` is unused (the tests read the contacts only)."""

    def outcome(state):
        status = jnp.where(lifted_off(state), FAIL, RUNNING)
        status = jnp.where(heel_struck(state), GOAL, status)
        return jnp.where(fallen(state), FAIL, status).astype(jnp.int32)

    return outcome


@dataclass(frozen=True)
class LatchedWalkerStepper:
    """``TimeSteppedTask``'s stepper for the walker (``jaxbasin.tasks.timestepped.Stepper``):
    the state is a ``WalkerState``; a step is ``walker_step`` without relabelling the legs
    (a one-step task ends at the strike); the outcome is ``walker_outcome``'s; cells are
    over the ODE walker's reduced coordinates ``(θ, φ, θ', φ')``
    (``CompassContact.reduced``)."""

    def start(self, system: CompassContact, q, v) -> WalkerState:
        return walker_state(system, q, v)

    def step(self, system, settings, state: WalkerState, u) -> WalkerState:
        return walker_step(system, settings, state, u, swap=False)[0]

    def contact(self, state: WalkerState) -> TimeStepState:
        return state.ts

    def with_status(self, state: WalkerState, status) -> WalkerState:
        return WalkerState(dataclasses.replace(state.ts, status=status), state.armed)

    def features(self, system: CompassContact, state: WalkerState):
        return system.reduced(state.ts.q, state.ts.v)

    def outcome(self, system, state: TimeStepState):
        return walker_outcome(system)(state)
