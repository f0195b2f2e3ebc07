"""The four-link walker's push-recovery basin (ours, built on thesis §5.1's basin
read-out; issue 15, item 4b; recovery and its table-free reference: issue 25, item 1): the
four-link walker stands on flat ground in its PD-held stance (``FourLinkWalker.stance_q``)
and is pushed:

- a push is a point of the 2-D set (torso lean ``θ`` from upright, rad) × (horizontal hip
  velocity ``v``, m/s): the torso is turned about the hip by ``θ`` with the legs left in
  place (hip angles ``±stance_angle - θ``), and the whole body rotates rigidly about the
  front foot (``v > 0``; the rear foot for ``v < 0``) at ``ω = -v / y_hip``, so the pivot
  foot is at rest and the other lifts: a state consistent with the contacts
  (``pushed_state``);
- actions: the walker's torque patterns (both hips at ``(-2, -1, 0, 1, 2) × 60`` N m on top
  of the holding PD), held for a decision of ``PUSH_STEPS`` Moreau steps of ``PUSH_DT``
  (0.1 s). The *standing controller* is the holding PD alone (the zero pattern,
  ``standing_action``);
- *recovered* means recovered: within ``PUSH_HORIZON`` decisions (3 s) of the push the
  walker is inside the **standing set** (``StandingSet``: both feet within 1 mm of the
  ground, torso lean and the four joint angles within 0.05 rad of the stance, kinetic
  energy at most 0.7 J, no fall point down), and from there the standing controller alone
  holds it for ``HOLD_DECISIONS`` more decisions (3 s): no fall point touches the ground and
  the walker is in the standing set at the end (``hold_check``). Why these numbers: 0.05 rad
  is one cell of the lean axis (0.8 rad / 16); 0.7 J is a tenth of the 7.2 J it takes to tip
  the rigid stance over one foot (``tipping_energy``: the whole-body centre of mass raised
  from 1.040 m to its distance from the foot); 1 mm is far above the solver's resting
  penetration (< 1e-6 m) and far below a lifted foot. Under the standing controller alone,
  of the 256 push centres the 55 that enter this set never fall afterwards (4.5 s
  simulated), but they enter it slowly (half of them after 1.9 s), hence the 3 s window;
- learning task (``push_recovery_task``): FAIL when a fall point touches the ground, GOAL on
  entering the standing set (tested after every Moreau step, ``StandingOutcome``); the hold
  is not part of learning, it is checked afterwards (``hold_check``). The fall contacts are
  watched, not solved (``fall_contacts=False``, see
  ``jaxbasin.systems.multilink.dynamics``): the episode ends there;
- cells: the same two coordinates, read from any state: torso lean ``θ = q[2]`` and the hip's
  horizontal velocity (``push_features``). Why these: they are what a push sets, so the
  learned basin is drawn directly over the set of pushes; and under the holding PD the
  joints follow the stance closely, so lean and hip velocity (with the stance) fix most of
  the motion. They are not a Markov state (the 14-D state is not a function of them), which
  is why the basin is validated by direct simulation (``validate_push_basin``);
- the reference (``push_reference``) is computed without the table: every choice of the
  first ``first`` decisions (default 2: 5² = 25 sequences), each continued by the standing
  controller, plus a cross-entropy search over whole sequences (``cross_entropy_search``,
  default 3 rounds of 16) on the pushes those do not recover. Each recovered push has a
  witness sequence, so the reference lies inside the true basin; what it may miss is
  measured against a larger budget (``benchmarks/push_recovery.py --stage recall``: every
  choice of the first 3 decisions on the unrecovered neighbours of the recovered pushes).
"""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.grid import uniform_grid
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING, UNSOLVED, check_positive_int
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.qlearning import learn
from jaxbasin.mechanics import lagrangian
from jaxbasin.simulate import timestepping as ts
from jaxbasin.tasks.timestepped import TimeSteppedTask

from .dynamics import FourLinkWalker, SevenLinkWalker

#: Moreau step (s) and steps per decision (a decision: 0.1 s).
PUSH_DT = 5e-3


PUSH_STEPS = 20


#: Decisions within which a push must be back in the standing set (3 s; module docstring).
PUSH_HORIZON = 30


#: Decisions the standing controller must then hold it (3 s).
HOLD_DECISIONS = 30


#: The push window: torso lean (rad) and hip velocity (m/s).
LEAN_RANGE = (-0.4, 0.4)


VELOCITY_RANGE = (-1.2, 1.2)


PUSH_COUNTS = (16, 16)


#: The contact solver's accepted residual in the push task (m/s; ``multilink_settings``): the
#: time-stepper's default. (It was 1e-3 while the row-by-row sweeps cycled at foot landings.)
PUSH_TOLERANCE = 1e-5


def multilink_settings(walker, dt: float = PUSH_DT, tolerance: float = 1e-5
                    ) -> ts.TimeStepSettings:
    """The time-stepper's settings for a walker: the Gauss–Seidel sweeps it needs.

    Measured with the contact-by-contact solve (``jaxbasin.mechanics.contacts
    .coulomb_contact_solve``; docs/multilink.md, "Time-stepper settings"):

    - four-link: the two-foot stance from a cold start reaches 1.2e-8 m/s in 50 sweeps
      (float64), but during pushes both feet can be closed with nearly dependent normal
      rows (Delassus eigenvalues 4e-4 and 0.57); there 50 sweeps left 7 of the 4,864
      validation rollouts at 2e-5 to 4e-5 m/s and 100 bring those steps to 2e-6 or below:
      100 sweeps;
    - seven-link: heel and toe of a rigid foot are nearly dependent, and the four sole
      contacts of the stance converge slowly from a cold start: 3.6e-5 m/s after 200
      sweeps, 6e-6 after 300 (float32): 300 sweeps. Over-relaxation (``α = 1.5``) converges
      faster but leaves the heel-toe load split loose enough that a heel opens for a step
      now and then and the feet rock (1.8e-3 rad in 2 s), so it is not used.

    ``tolerance`` (m/s): the step's accepted residual."""
    sweeps = 300 if isinstance(walker, SevenLinkWalker) else 100
    return ts.TimeStepSettings(dt=dt, iterations=sweeps, tolerance=tolerance)


@dataclasses.dataclass(frozen=True)
class StandingSet:
    """The standing set (module docstring): ``posture`` (rad): the largest allowed
    ``|q[2:] - stance_q[2:]|`` (torso lean and every joint); ``energy`` (J): the largest
    kinetic energy; ``gap`` (m): the largest height of a support point above the ground.
    Defaults: 0.05 rad, 0.7 J, 1 mm (why: module docstring)."""

    posture: float = 0.05
    energy: float = 0.7
    gap: float = 1e-3

    def __post_init__(self):
        for name, value, hi in (("posture", self.posture, 1.0), ("energy", self.energy, 1e3),
                                ("gap", self.gap, 0.1)):
            if not 0.0 < float(value) <= hi:
                raise ValueError(f"{name} must be in (0, {hi}], got {value}")


STANDING = StandingSet()


def kinetic_energy(walker, q, v):
    """``½ vᵀ M(q) v`` (J) of a walker's state ``q, v`` (n,)."""
    return lagrangian.kinetic_energy(walker.kinematics, walker.body_mass_diagonal(q.dtype), q,
                                     v)


def in_standing_set(walker, q, v, stand: StandingSet = STANDING):
    """``()`` bool: ``(q, v)`` (n,) is in the standing set ``stand`` (``StandingSet``): both
    (all) support points within ``stand.gap`` of the ground, ``q[2:]`` within
    ``stand.posture`` of ``walker.stance_q``, kinetic energy at most ``stand.energy``, no fall
    point down. Traceable; the horizontal position is free."""
    ref = walker.stance_q(q.dtype)
    posture = jnp.all(jnp.abs(q[2:] - ref[2:]) <= stand.posture)
    feet = jnp.all(walker.contact_points(q)[:walker.n_support, 1] <= stand.gap)
    calm = kinetic_energy(walker, q, v) <= stand.energy
    return posture & feet & calm & ~walker.fallen(q)


def tipping_energy(walker) -> float:
    """The energy (J) that tips the rigid stance over one foot: ``m g (|c - p| - c_y)`` with
    ``c`` the whole-body centre of mass of ``stance_q`` and ``p`` the front foot (the
    standing set's energy bound is a tenth of it; module docstring)."""
    q = walker.stance_q(jnp.float32)
    c = np.asarray(walker.centre_of_mass(q), float)
    p = np.asarray(walker.contact_points(q)[0], float)
    return float(walker.total_mass() * 9.81 * (np.hypot(*(c - p)) - c[1]))


def standing_action(walker) -> int:
    """Index of the zero torque pattern: the standing controller (the holding PD alone)."""
    zero = np.flatnonzero(~np.asarray(walker.torque_patterns()).any(axis=1))
    if zero.size == 0:
        raise ValueError("the walker's torque_patterns have no zero pattern (no standing "
                         "controller)")
    return int(zero[0])


def pushed_state(walker: FourLinkWalker, lean, hip_velocity):
    """The state ``(q (7,), v (7,))`` of a push (module docstring); traceable."""
    q = walker.stance_q(jnp.result_type(lean, jnp.float32))
    lean = jnp.asarray(lean, q.dtype)
    seg = walker.segments()["torso"]
    hip = walker.contact_points(q)[4]
    sl, cl = jnp.sin(lean), jnp.cos(lean)
    q = q.at[0].set(hip[0] - seg.com * sl).at[1].set(hip[1] + seg.com * cl).at[2].set(lean)
    q = q.at[3].add(-lean).at[4].add(-lean)
    feet = walker.contact_points(q)[:2]
    pivot_x = jnp.where(hip_velocity >= 0, jnp.max(feet[:, 0]), jnp.min(feet[:, 0]))
    omega = -jnp.asarray(hip_velocity, q.dtype) / hip[1]
    v = jnp.zeros_like(q).at[0].set(-omega * q[1]).at[1].set(omega * (q[0] - pivot_x))
    return q, v.at[2].set(omega)


@pytree_dataclass
class PushSampler:
    """Uniform pushes over ``[lean_range] × [velocity_range]`` -> the state (q, v) (14,)."""

    walker: FourLinkWalker
    low: jax.Array
    high: jax.Array

    @property
    def n_uniforms(self) -> int:
        return 2

    def sample(self, u):
        z = jnp.asarray(self.low, u.dtype) + u * (jnp.asarray(self.high, u.dtype)
                                                   - jnp.asarray(self.low, u.dtype))
        q, v = pushed_state(self.walker, z[0], z[1])
        return jnp.concatenate([q, v]).astype(u.dtype)


@pytree_dataclass
class PushFeatures:
    """``(torso lean, hip horizontal velocity)`` of a ``TimeStepState`` (the cells' axes)."""

    walker: FourLinkWalker

    def __call__(self, state):
        hip_velocity = jax.jvp(lambda q: self.walker.contact_points(q)[4, 0], (state.q,),
                               (state.v,))[1]
        return jnp.stack([state.q[2], hip_velocity])


@pytree_dataclass
class PushOutcome:
    """Survival: FAIL when a fall point touches the ground, GOAL at ``t >= t_goal`` (s). The
    walkers' throughput benchmark uses it (``bench.multilink_task``); the push-recovery task
    uses ``StandingOutcome``."""

    walker: FourLinkWalker
    t_goal: float = static_field(PUSH_DT * PUSH_STEPS * 15)
    dt: float = static_field(PUSH_DT)

    def __call__(self, state):
        fail = self.walker.fallen(state.q)
        goal = state.t >= self.t_goal - 0.5 * self.dt
        return jnp.where(fail, FAIL, jnp.where(goal, GOAL, RUNNING)).astype(jnp.int32)


@pytree_dataclass
class StandingOutcome:
    """FAIL when a fall point touches the ground, GOAL in the standing set ``stand``
    (``in_standing_set``), RUNNING otherwise; with ``goal=False`` never GOAL (the hold)."""

    walker: FourLinkWalker
    stand: StandingSet = static_field(STANDING)
    goal: bool = static_field(True)

    def __call__(self, state):
        fail = self.walker.fallen(state.q)
        standing = in_standing_set(self.walker, state.q, state.v, self.stand) & self.goal
        return jnp.where(fail, FAIL, jnp.where(standing, GOAL, RUNNING)).astype(jnp.int32)


def push_recovery_task(walker: FourLinkWalker | None = None, counts=PUSH_COUNTS,
                       lean_range=LEAN_RANGE, velocity_range=VELOCITY_RANGE,
                       dt: float = PUSH_DT, steps: int = PUSH_STEPS,
                       tolerance: float = PUSH_TOLERANCE,
                       stand: StandingSet = STANDING) -> TimeSteppedTask:
    """The push-recovery decision task (module docstring): GOAL on entering the standing
    set, FAIL on a fall; the episode length is the learner's (``push_recovery_config``).

    Args:
      walker: a ``FourLinkWalker`` (default: defaults with ``fall_contacts=False``).
      counts: cells along (lean, hip velocity); table size ``prod(counts) × 5``.
      lean_range (rad), velocity_range (m/s): the window of pushes and of the cells.
      dt (s), steps: Moreau step and steps per decision.
      tolerance: the contact solver's accepted residual (m/s); a step above it is
        UNSOLVED and ends the episode unrewarded.
      stand: the standing set (``StandingSet``).
    """
    check_positive_int("steps", steps)
    walker = FourLinkWalker(fall_contacts=False) if walker is None else walker
    lo = jnp.asarray([lean_range[0], velocity_range[0]], jnp.float32)
    hi = jnp.asarray([lean_range[1], velocity_range[1]], jnp.float32)
    grid = uniform_grid([float(lo[0]), float(lo[1])], [float(hi[0]), float(hi[1])],
                        list(counts))
    controls = jnp.asarray(walker.torque_patterns(), jnp.float32)
    return TimeSteppedTask(walker, multilink_settings(walker, dt, tolerance), controls, grid,
                           PushSampler(walker, lo, hi), StandingOutcome(walker, stand),
                           steps=steps, features=PushFeatures(walker))


def hold_task(task: TimeSteppedTask) -> TimeSteppedTask:
    """``task`` with the outcome of the hold: FAIL on a fall, never GOAL."""
    return dataclasses.replace(task, outcome=StandingOutcome(task.system, task.outcome.stand,
                                                             goal=False))


def push_points(task, lean, velocity) -> np.ndarray:
    """States (P, 14) of the pushes at the given (P,) leans and velocities."""
    f = jax.jit(jax.vmap(lambda a, b: jnp.concatenate(pushed_state(task.system, a, b))))
    return np.asarray(f(jnp.asarray(lean, jnp.float32), jnp.asarray(velocity, jnp.float32)))


def cell_centres(task) -> tuple[np.ndarray, np.ndarray]:
    """The centres (n0,), (n1,) of the task's cells along lean (rad) and velocity (m/s)."""
    e0, e1 = (np.asarray(e, float) for e in task.grid.edges)
    return 0.5 * (e0[1:] + e0[:-1]), 0.5 * (e1[1:] + e1[:-1])


# -- batched simulation on the host: only the running states are simulated ----------------

class DecisionRunner:
    """One decision of ``task`` and the standing-set test, jit(vmap)ped over a fixed chunk
    of ``chunk`` states (one compiled shape; the last chunk is padded), applied on the host
    to a batch of states (a ``TimeStepState`` of NumPy arrays, leading axis N). ``advance``
    simulates only the members still RUNNING, so fallen and arrived sequences cost nothing.
    """

    def __init__(self, task, chunk: int = 256):
        check_positive_int("chunk", chunk)
        self.task, self.hold, self.chunk = task, hold_task(task), chunk
        self._step = jax.jit(jax.vmap(task.step))
        self._hold_step = jax.jit(jax.vmap(self.hold.step))
        walker, stand = task.system, task.outcome.stand
        self._standing = jax.jit(jax.vmap(lambda s: in_standing_set(walker, s.q, s.v, stand)))
        self._start = jax.jit(jax.vmap(task.at))
        self._cell = jax.jit(jax.vmap(task.cell))
        self.stand_action = standing_action(walker)

    def _chunks(self, idx):
        for lo in range(0, idx.size, self.chunk):
            part = idx[lo:lo + self.chunk]
            yield part, np.concatenate([part, np.repeat(part[:1], self.chunk - part.size)])

    def _map(self, fn, states, idx, *args):
        """Run ``fn(states[idx], *args[idx])`` chunk by chunk; a list of (part, output)."""
        out = []
        for part, padded in self._chunks(idx):
            sub = jax.tree.map(lambda a, i=padded: jnp.asarray(a[i]), states)
            res = fn(sub, *(jnp.asarray(a[padded]) for a in args))
            out.append((part, jax.tree.map(lambda a, n=part.size: np.asarray(a)[:n], res)))
        return out

    def start(self, points) -> ts.TimeStepState:
        """States (N,) at ``points`` (N, 2n)."""
        points = np.asarray(points, np.float32)
        parts = []
        for lo in range(0, points.shape[0], self.chunk):
            blk = points[lo:lo + self.chunk]
            pad = np.concatenate([blk, np.repeat(blk[:1], self.chunk - blk.shape[0], 0)])
            st = self._start(jnp.asarray(pad))
            parts.append(jax.tree.map(lambda a, n=blk.shape[0]: np.asarray(a)[:n], st))
        return jax.tree.map(lambda *a: np.concatenate(a), *parts)

    def advance(self, states, actions, hold: bool = False):
        """One decision of ``actions`` (N,) int from the RUNNING members of ``states``; the
        others are left unchanged. Returns a new batch."""
        states = jax.tree.map(np.array, states)
        idx = np.flatnonzero(states.status == RUNNING)
        actions = np.broadcast_to(np.asarray(actions, np.int32), states.status.shape)
        step = self._hold_step if hold else self._step
        for part, res in self._map(step, states, idx, actions):
            for dst, src in zip(jax.tree.leaves(states), jax.tree.leaves(res), strict=True):
                dst[part] = src
        return states

    def step(self, states, actions, hold: bool = False):
        """One decision of ``actions`` (N,) int from every member of ``states`` (the
        task's step leaves a stopped state as it is): the compiled decision itself."""
        states = jax.tree.map(np.array, states)
        actions = np.broadcast_to(np.asarray(actions, np.int32), states.status.shape)
        step = self._hold_step if hold else self._step
        for part, res in self._map(step, states, np.arange(actions.size), actions):
            for dst, src in zip(jax.tree.leaves(states), jax.tree.leaves(res), strict=True):
                dst[part] = src
        return states

    def standing(self, states) -> np.ndarray:
        """(N,) bool: in the standing set."""
        out = np.zeros(states.status.shape, bool)
        for part, res in self._map(self._standing, states, np.arange(out.size)):
            out[part] = res
        return out

    def cells(self, states) -> np.ndarray:
        """(N,) int: the table cells of the states."""
        out = np.zeros(states.status.shape, np.int64)
        for part, res in self._map(self._cell, states, np.arange(out.size)):
            out[part] = res
        return out


def hold_check(runner: DecisionRunner, states, hold: int = HOLD_DECISIONS) -> np.ndarray:
    """(N,) bool: from each state (its status is ignored) the standing controller alone, for
    ``hold`` decisions, keeps every fall point off the ground (no UNSOLVED step) and ends in
    the standing set: the "held" half of recovery (module docstring)."""
    states = jax.tree.map(np.array, states)
    states.status[:] = RUNNING
    for _ in range(hold):
        states = runner.advance(states, runner.stand_action, hold=True)
    return (states.status == RUNNING) & runner.standing(states)


def run_sequences(runner: DecisionRunner, states, actions, horizon: int = PUSH_HORIZON,
                  hold: int = HOLD_DECISIONS, done: int = 0) -> dict:
    """Recovery of open-loop sequences (module docstring), batched.

    Args:
      runner: a ``DecisionRunner``; states: (N,) states after ``done`` decisions;
      actions: (N, L) int, the decisions ``done .. done + L - 1``; after them, up to
        decision ``horizon``, the standing controller acts.
      horizon: decisions within which the standing set must be reached; hold: decisions
        the standing controller must then hold it.

    Returns: dict of (N,) arrays: ``entered`` (reached the standing set within
    ``horizon``), ``recovered`` (entered and held), ``fell``, ``unsolved``, ``survived``
    (decisions completed before the run stopped: at arrival, a fall, UNSOLVED or
    ``horizon``)."""
    actions = np.asarray(actions, np.int32).reshape(states.status.shape[0], -1)
    survived = np.full(actions.shape[0], horizon, np.int32)
    for k in range(done, horizon):
        j = k - done
        a = actions[:, j] if j < actions.shape[1] else runner.stand_action
        before = states.status == RUNNING
        states = runner.advance(states, a)
        survived[before & (states.status != RUNNING)] = k + 1
    return _finish(runner, states, survived, hold)


def _finish(runner, states, survived, hold):
    entered = states.status == GOAL
    recovered = np.zeros_like(entered)
    if entered.any():
        sub = jax.tree.map(lambda a: a[entered], states)
        recovered[entered] = hold_check(runner, sub, hold)
    return {"entered": entered, "recovered": recovered, "fell": states.status == FAIL,
            "unsolved": states.status == UNSOLVED, "survived": survived}


def exhaustive_search(runner: DecisionRunner, points, first: int = 2,
                      horizon: int = PUSH_HORIZON, hold: int = HOLD_DECISIONS) -> dict:
    """Every choice of the first ``first`` decisions (A^first sequences per push), each then
    continued by the standing controller; the tree shares prefixes (a decision is simulated
    once per distinct prefix).

    Args: points (P, 2n) pushes; first >= 0; horizon, hold: as ``run_sequences``.

    Returns: dict with ``recovered`` (P, A^first) bool (sequence ``s`` in base-A digits,
    first decision most significant), ``count`` (P,) recovering sequences per push,
    ``entered``, ``fell``, ``unsolved`` (P, A^first), ``survived`` (P, A^first)."""
    if not 0 <= first <= horizon:
        raise ValueError(f"first must be in [0, horizon={horizon}], got {first}")
    n_a = runner.task.n_actions
    states = runner.start(points)
    p = states.status.shape[0]
    survived = np.full(p, horizon, np.int32)
    for k in range(first):
        states = jax.tree.map(lambda a: np.repeat(a, n_a, axis=0), states)
        survived = np.repeat(survived, n_a)
        before = states.status == RUNNING
        states = runner.advance(states, np.tile(np.arange(n_a, dtype=np.int32),
                                                states.status.shape[0] // n_a))
        survived[before & (states.status != RUNNING)] = k + 1
    rest = run_sequences(runner, states, np.zeros((states.status.shape[0], 0), np.int32),
                         horizon, hold, done=first)
    rest["survived"] = np.where(survived < horizon, survived, rest["survived"])
    out = {k: v.reshape(p, n_a ** first) for k, v in rest.items()}
    out["count"] = out["recovered"].sum(axis=1)
    return out


def cross_entropy_search(runner: DecisionRunner, points, length: int = 15,
                         iterations: int = 3, population: int = 16, elite: float = 0.25,
                         smoothing: float = 0.7, seed: int = 0, horizon: int = PUSH_HORIZON,
                         hold: int = HOLD_DECISIONS) -> dict:
    """A cross-entropy search per push over open-loop sequences of ``length`` decisions (then
    the standing controller up to ``horizon``): each push keeps independent categorical
    distributions over the A actions of every decision (uniform at first); each iteration
    samples ``population`` sequences per push still unrecovered, ranks them by
    ``2 horizon`` if recovered, ``horizon + (horizon - arrival decision)`` if they entered the
    standing set but were not held, else the decisions survived, and moves the
    distributions ``smoothing`` of the way to the action frequencies of the best ``elite``
    fraction. A push leaves the search once a sequence recovers it.

    Budget: at most ``iterations × population`` sequences per push.

    Returns: dict with ``found`` (P,) bool, ``tried`` (P,) sequences simulated,
    ``recovered`` (P,) recovering sequences sampled, ``witness`` (P, length) int (a
    recovering sequence; -1 where none)."""
    for name, value in (("length", length), ("iterations", iterations),
                        ("population", population)):
        check_positive_int(name, value)
    if not 0.0 < elite <= 1.0:
        raise ValueError(f"elite must be in (0, 1], got {elite}")
    if not 0.0 < smoothing <= 1.0:
        raise ValueError(f"smoothing must be in (0, 1], got {smoothing}")
    n_a = runner.task.n_actions
    points = np.asarray(points, np.float32)
    p = points.shape[0]
    rng = np.random.default_rng(seed)
    probs = np.full((p, length, n_a), 1.0 / n_a)
    found = np.zeros(p, bool)
    tried = np.zeros(p, np.int64)
    n_rec = np.zeros(p, np.int64)
    witness = np.full((p, length), -1, np.int32)
    n_elite = max(1, int(round(elite * population)))
    for _ in range(iterations):
        active = np.flatnonzero(~found)
        if active.size == 0:
            break
        cum = np.cumsum(probs[active], axis=-1)  # (a, L, A)
        u = rng.random((active.size, population, length, 1))
        seqs = np.minimum((u > cum[:, None]).sum(-1), n_a - 1).astype(np.int32)
        starts = runner.start(np.repeat(points[active], population, axis=0))
        res = run_sequences(runner, starts, seqs.reshape(-1, length), horizon, hold)
        rec = res["recovered"].reshape(active.size, population)
        score = np.where(res["recovered"], 2 * horizon,
                         np.where(res["entered"], 2 * horizon - res["survived"],
                                  res["survived"])).reshape(active.size, population)
        tried[active] += population
        n_rec[active] += rec.sum(1)
        best = np.argsort(-score, axis=1, kind="stable")[:, :n_elite]
        elites = np.take_along_axis(seqs, best[:, :, None], axis=1)  # (a, e, L)
        freq = (elites[..., None] == np.arange(n_a)).mean(axis=1)  # (a, L, A)
        probs[active] = (1 - smoothing) * probs[active] + smoothing * freq
        hit = rec.any(1)
        witness[active[hit]] = seqs[hit, rec[hit].argmax(1)]
        found[active[hit]] = True
    return {"found": found, "tried": tried, "recovered": n_rec, "witness": witness}


def push_reference(task, points, first: int = 2, ce_length: int = 15,
                   ce_iterations: int = 3, ce_population: int = 16, seed: int = 0,
                   horizon: int = PUSH_HORIZON, hold: int = HOLD_DECISIONS,
                   chunk: int = 256, runner: DecisionRunner | None = None) -> dict:
    """The push-recovery reference, computed without any learned table: the exhaustive
    search over the first ``first`` decisions (``exhaustive_search``), then the cross-entropy
    search (``cross_entropy_search``) on the pushes it does not recover.

    Args: task: ``push_recovery_task``; points (P, 2n): pushes; the searches' settings
      (``ce_iterations = 0``: the exhaustive search alone);
      runner: a ``DecisionRunner`` of ``task`` to reuse (its compiled programs), or None.

    Returns: dict with ``recovered`` (P,) bool (some sequence recovers the push),
    ``exhaustive_count`` (P,) recovering sequences of the ``A^first``, ``exhaustive``
    (P,) bool, ``ce_found`` (P,) bool, ``ce_tried``, ``ce_recovered`` (P,), ``fell_all``
    (P,) bool (every exhaustive sequence fell), ``unsolved`` (rollouts that stopped
    UNSOLVED), ``sequences`` (simulated), ``seconds``, and the settings."""
    t0 = time.perf_counter()
    runner = DecisionRunner(task, chunk) if runner is None else runner
    ex = exhaustive_search(runner, points, first, horizon, hold)
    exhaustive = ex["count"] > 0
    todo = np.flatnonzero(~exhaustive) if ce_iterations > 0 else np.zeros(0, np.int64)
    p = exhaustive.size
    ce_found = np.zeros(p, bool)
    ce_tried = np.zeros(p, np.int64)
    ce_rec = np.zeros(p, np.int64)
    if todo.size:
        ce = cross_entropy_search(runner, np.asarray(points)[todo], ce_length, ce_iterations,
                                  ce_population, seed=seed, horizon=horizon, hold=hold)
        ce_found[todo], ce_tried[todo], ce_rec[todo] = (ce["found"], ce["tried"],
                                                        ce["recovered"])
    return {"recovered": exhaustive | ce_found, "exhaustive_count": ex["count"],
            "exhaustive": exhaustive, "ce_found": ce_found, "ce_tried": ce_tried,
            "ce_recovered": ce_rec, "fell_all": ex["fell"].all(axis=1),
            "entered_count": ex["entered"].sum(axis=1),
            "unsolved": int(ex["unsolved"].sum()),
            "sequences": int(ex["recovered"].size + ce_tried.sum()),
            "seconds": time.perf_counter() - t0,
            "settings": {"first": first, "ce_length": ce_length,
                         "ce_iterations": ce_iterations, "ce_population": ce_population,
                         "seed": seed, "horizon": horizon, "hold": hold}}


def table_rollouts(runner: DecisionRunner, q0, points, first=None,
                   horizon: int = PUSH_HORIZON, hold: int = HOLD_DECISIONS) -> dict:
    """Rollouts of a learned table ``q0`` (S, A) from ``points`` (P, 2n): the first action
    ``first`` (P,) int (None: greedy too), then greedy (``argmax_a q0[cell]``) for up to
    ``horizon`` decisions; arrivals in the standing set are then hold-checked.

    Returns: dict of (P,) bool ``entered`` (the task's GOAL: what ``jaxbasin.basins
    .verified`` counts) and ``recovered`` (entered and held)."""
    q0 = np.asarray(q0)
    states = runner.start(points)
    survived = np.full(states.status.shape[0], horizon, np.int32)
    for k in range(horizon):
        greedy = np.argmax(q0[runner.cells(states)], axis=1).astype(np.int32)
        a = first if (k == 0 and first is not None) else greedy
        before = states.status == RUNNING
        states = runner.advance(states, a)
        survived[before & (states.status != RUNNING)] = k + 1
    return _finish(runner, states, survived, hold)


def table_readouts(task, q, eps: float, horizon: int = PUSH_HORIZON,
                   hold: int = HOLD_DECISIONS, chunk: int = 256) -> dict:
    """The table's read-outs on the cell centres (no reference needed): ``learned`` (max Q >
    eps), ``verified_goal`` (some first action, then greedy, enters the standing set: the
    task's goal, as ``jaxbasin.basins.verified`` counts), ``verified`` (the same rollouts,
    an arrival then held ``hold`` decisions by the standing controller), ``greedy`` (the
    greedy policy alone recovers), each (n0, n1) bool; ``lean``, ``velocity``,
    ``rollouts``, ``seconds``."""
    from jaxbasin.basins.basin import basin_from_q

    t0 = time.perf_counter()
    lean, vel = cell_centres(task)
    ll, vv = np.meshgrid(lean, vel, indexing="ij")
    shape = ll.shape
    pts = push_points(task, ll.ravel(), vv.ravel())
    runner = DecisionRunner(task, chunk)
    cells = runner.cells(runner.start(pts))
    learned = basin_from_q(q, eps)[cells].reshape(shape)
    q0 = np.asarray(q)[0] if np.ndim(q) == 3 else np.asarray(q)
    n_pts, n_a = pts.shape[0], task.n_actions
    firsts = table_rollouts(runner, q0, np.repeat(pts, n_a, axis=0),
                            np.tile(np.arange(n_a, dtype=np.int32), n_pts), horizon, hold)
    greedy = table_rollouts(runner, q0, pts, None, horizon, hold)
    return {"lean": lean, "velocity": vel, "learned": learned,
            "verified_goal": firsts["entered"].reshape(n_pts, n_a).any(1).reshape(shape),
            "verified": firsts["recovered"].reshape(n_pts, n_a).any(1).reshape(shape),
            "greedy": greedy["recovered"].reshape(shape), "rollouts": n_pts * (n_a + 1),
            "seconds": time.perf_counter() - t0}


def score_push_basin(readouts: dict, reference: dict, n_actions: int = 5) -> dict:
    """``readouts`` (``table_readouts``) scored against ``reference`` (``push_reference``
    of the cell centres, flattened in cell order): adds ``reference``, ``count``,
    ``ce_found`` (n0, n1); ``precision``, ``recall``, ``iou`` (of ``learned``),
    ``verified_precision``, ``verified_recall``, ``verified_iou``, ``goal_precision``,
    ``goal_recall`` (of ``verified_goal``), ``goal_not_held``,
    ``verified_outside_reference``, ``reference_info``, ``sequences_per_push``."""
    from jaxbasin.basins.basin import compare_masks

    shape = readouts["learned"].shape
    ref = np.asarray(reference["recovered"]).reshape(shape)
    cmp, vcmp, gcmp = (compare_masks(readouts[k], ref)
                       for k in ("learned", "verified", "verified_goal"))
    goal, verified = readouts["verified_goal"], readouts["verified"]
    first = int(reference.get("settings", {}).get("first", 2))
    return dict(readouts, reference=ref,
                count=np.asarray(reference["exhaustive_count"]).reshape(shape),
                ce_found=np.asarray(reference["ce_found"]).reshape(shape),
                precision=cmp.precision, recall=cmp.recall, iou=cmp.iou,
                verified_precision=vcmp.precision, verified_recall=vcmp.recall,
                verified_iou=vcmp.iou, goal_precision=gcmp.precision,
                goal_recall=gcmp.recall, goal_not_held=int((goal & ~verified).sum()),
                verified_outside_reference=int((verified & ~ref).sum()),
                reference_info=reference, sequences_per_push=n_actions ** first)


def validate_push_basin(task, q, eps: float, reference: dict | None = None,
                        horizon: int = PUSH_HORIZON, hold: int = HOLD_DECISIONS,
                        chunk: int = 256, **search) -> dict:
    """The learned basin on the cell centres against the table-free reference.

    The reference (``push_reference``, computed here unless given for the same cell
    centres; ``search``: its settings) knows nothing of the table. Three read-outs of the
    table are compared with it (``table_readouts``): ``learned``, the thesis's
    ``max_a Q > eps`` (§5.1, Conjecture 5.1); ``verified_goal``, the verified read-out as
    ``jaxbasin.basins.verified`` defines it (from the push, every first action, then the
    greedy policy; in if some rollout reaches the task's goal, the standing set); and
    ``verified``, the same rollouts with their witnesses re-checked under the full
    definition (entered, then held for ``hold`` decisions by the standing controller).
    Every ``verified`` push has a witness, so a verified push outside the reference is a
    miss of the reference.

    Returns: ``score_push_basin`` of the read-outs; ``seconds`` covers both."""
    t0 = time.perf_counter()
    if reference is None:
        lean, vel = cell_centres(task)
        ll, vv = np.meshgrid(lean, vel, indexing="ij")
        pts = push_points(task, ll.ravel(), vv.ravel())
        reference = push_reference(task, pts, horizon=horizon, hold=hold, chunk=chunk,
                                   **search)
    out = score_push_basin(table_readouts(task, q, eps, horizon, hold, chunk), reference,
                           task.n_actions)
    out["seconds"] = time.perf_counter() - t0
    return out


def push_recovery_config(batch: int = 512, horizon: int = PUSH_HORIZON) -> QConfig:
    """Q-learning settings of the push-recovery run (ours): α 0.5, γ 0.98, ε 0.2, one
    decision of slack over the horizon within which the standing set must be reached."""
    return QConfig(alpha=0.5, gamma=0.98, explore=0.2, horizon=horizon + 1, batch=batch)


def learn_push_basin(episodes: int = 2048, batch: int = 512, seed: int = 0,
                     counts=PUSH_COUNTS, validate: bool = True, reference: dict | None = None,
                     tolerance: float = PUSH_TOLERANCE, **search) -> dict:
    """Learn the push-recovery basin with ``jaxbasin.learn.qlearning`` and validate it
    against the table-free reference (``validate_push_basin``; ``reference``: a
    ``push_reference`` of the cell centres computed before, or None; ``search``: its
    settings).

    Returns: dict with ``q`` (1, S, A), ``curve``, ``episodes``, ``seconds``,
    ``compile_seconds``, ``episodes_per_s``, ``eps``, ``counts``, the settings, and (with
    ``validate``) ``validation``."""
    task = push_recovery_task(counts=counts, tolerance=tolerance)
    cfg = push_recovery_config(batch)
    res = learn(task, cfg, episodes, seed=seed)
    stand = task.outcome.stand
    out = {"q": res.q, "curve": res.curve, "episodes": res.episodes, "seconds": res.seconds,
           "compile_seconds": res.compile_seconds, "episodes_per_s": res.episodes_per_s,
           "eps": float(cfg.eps), "counts": tuple(counts), "batch": batch,
           "settings": {"dt": PUSH_DT, "steps_per_decision": PUSH_STEPS,
                        "horizon_decisions": PUSH_HORIZON, "hold_decisions": HOLD_DECISIONS,
                        "stand_posture": stand.posture, "stand_energy": stand.energy,
                        "stand_gap": stand.gap, "lean_range": LEAN_RANGE,
                        "velocity_range": VELOCITY_RANGE, "sweeps": task.settings.iterations,
                        "actions": task.n_actions, "tolerance": tolerance,
                        "alpha": float(cfg.alpha),
                        "gamma": float(cfg.gamma), "explore": float(cfg.explore)}}
    if validate:
        out["validation"] = validate_push_basin(task, res.q, cfg.eps, reference=reference,
                                                **search)
    return out
