"""The four-link walker's push-recovery basin (ours, built on thesis §5.1's basin
read-out; issue 15, item 4b): the four-link walker stands on flat ground in its PD-held
stance (``FourLinkWalker.stance_q``) and is pushed:

- a push is a point of the 2-D set (torso lean ``θ`` from upright, rad) × (horizontal hip
  velocity ``v``, m/s): the torso is turned about the hip by ``θ`` with the legs left in
  place (hip angles ``±stance_angle - θ``), and the whole body rotates rigidly about the
  front foot (``v > 0``; the rear foot for ``v < 0``) at ``ω = -v / y_hip``, so the pivot
  foot is at rest and the other lifts: a state consistent with the contacts
  (``pushed_state``);
- actions: the walker's torque patterns (both hips at ``(-2, -1, 0, 1, 2) × 60`` N m on top
  of the holding PD), held for a decision of ``PUSH_STEPS`` Moreau steps of ``PUSH_DT``
  (0.1 s);
- goal: no fall contact (knees, hip, shoulder) closes for ``PUSH_HORIZON`` decisions
  (2 s); a fall contact closing is FAIL. The fall contacts are watched, not solved
  (``fall_contacts=False``, see ``jaxbasin.systems.multilink.dynamics``): the episode ends there;
- cells: the same two coordinates, read from any state: torso lean ``θ = q[2]`` and the hip's
  horizontal velocity (``push_features``). Why these: they are what a push sets, so the
  learned basin is drawn directly over the set of pushes; and under the holding PD the
  joints follow the stance closely, so lean and hip velocity (with the stance) fix most of
  the motion. They are not a Markov state (the 14-D state is not a function of them), which
  is why the basin is validated by direct simulation (``validate_push_basin``).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.grid import uniform_grid
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING, UNSOLVED, check_positive_int
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.qlearning import learn
from jaxbasin.simulate import timestepping as ts
from jaxbasin.tasks.timestepped import TimeSteppedTask

from .dynamics import FourLinkWalker, SevenLinkWalker

#: Moreau step (s), steps per decision, decisions to survive (ours).
PUSH_DT = 5e-3


PUSH_STEPS = 20


PUSH_HORIZON = 15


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
    """FAIL when a fall point touches the ground, GOAL at ``t >= t_goal`` (s)."""

    walker: FourLinkWalker
    t_goal: float = static_field(PUSH_DT * PUSH_STEPS * PUSH_HORIZON)
    dt: float = static_field(PUSH_DT)

    def __call__(self, state):
        fail = self.walker.fallen(state.q)
        goal = state.t >= self.t_goal - 0.5 * self.dt
        return jnp.where(fail, FAIL, jnp.where(goal, GOAL, RUNNING)).astype(jnp.int32)


def push_recovery_task(walker: FourLinkWalker | None = None, counts=PUSH_COUNTS,
                       lean_range=LEAN_RANGE, velocity_range=VELOCITY_RANGE,
                       dt: float = PUSH_DT, steps: int = PUSH_STEPS,
                       horizon: int = PUSH_HORIZON,
                       tolerance: float = PUSH_TOLERANCE) -> TimeSteppedTask:
    """The push-recovery decision task (module docstring).

    Args:
      walker: a ``FourLinkWalker`` (default: defaults with ``fall_contacts=False``).
      counts: cells along (lean, hip velocity); table size ``prod(counts) × 5``.
      lean_range (rad), velocity_range (m/s): the window of pushes and of the cells.
      dt (s), steps: Moreau step and steps per decision; horizon: decisions to survive.
      tolerance: the contact solver's accepted residual (m/s); a step above it is
        UNSOLVED and ends the episode unrewarded.
    """
    check_positive_int("horizon", horizon)
    check_positive_int("steps", steps)
    walker = FourLinkWalker(fall_contacts=False) if walker is None else walker
    lo = jnp.asarray([lean_range[0], velocity_range[0]], jnp.float32)
    hi = jnp.asarray([lean_range[1], velocity_range[1]], jnp.float32)
    grid = uniform_grid([float(lo[0]), float(lo[1])], [float(hi[0]), float(hi[1])],
                        list(counts))
    controls = jnp.asarray(walker.torque_patterns(), jnp.float32)
    return TimeSteppedTask(walker, multilink_settings(walker, dt, tolerance), controls, grid,
                           PushSampler(walker, lo, hi),
                           PushOutcome(walker, t_goal=dt * steps * horizon, dt=dt),
                           steps=steps, features=PushFeatures(walker))


def push_points(task, lean, velocity) -> np.ndarray:
    """States (P, 14) of the pushes at the given (P,) leans and velocities."""
    f = jax.jit(jax.vmap(lambda a, b: jnp.concatenate(pushed_state(task.system, a, b))))
    return np.asarray(f(jnp.asarray(lean, jnp.float32), jnp.asarray(velocity, jnp.float32)))


def _episodes(task, horizon: int):
    """jit(vmap): statuses (P,) of episodes from states (P, 14) under a policy: actions
    (P, horizon) open loop, or None with a table ``q0`` (S, A) followed greedily."""

    def one(x, seq, q0, greedy):
        st = task.at(x)

        def body(k, st):
            a = jnp.where(greedy, jnp.argmax(q0[task.cell(st)]).astype(jnp.int32), seq[k])
            return task.step(st, a)

        return jax.lax.fori_loop(0, horizon, body, st).status

    return jax.jit(jax.vmap(one, in_axes=(0, 0, None, None)))


def validate_push_basin(task, q, eps: float, horizon: int = PUSH_HORIZON,
                        n_random: int = 16, seed: int = 0, chunk: int = 4096) -> dict:
    """The learned basin on the cell centres against direct simulation.

    For each cell centre (a push): the greedy policy of ``q`` (table 0) from there, the five
    constant patterns, and ``n_random`` uniformly random open-loop pattern sequences (the
    random-search witness). A push is *recoverable* (reference) if any of these reaches the
    goal; every such push has a witness trajectory, so the reference lies inside the true
    basin (it may miss pushes only a cleverer sequence recovers).

    Two read-outs of the table are compared with the reference: ``learned``, the thesis's
    ``max_a Q > eps`` (§5.1, Conjecture 5.1), and ``verified``
    (``jaxbasin.basins.verified``: from the push, every first action, then the greedy
    policy, in simulation; in if some rollout reaches the goal). Every verified push has a
    witness trajectory; the reference search does not include these rollouts, so a
    verified push outside the reference is one the reference's search missed.

    Returns: dict with ``lean`` (n0,), ``velocity`` (n1,), ``learned``, ``verified``,
    ``greedy``, ``witness`` (any sequence), ``reference`` (n0, n1) bool, ``unsolved``
    (count of rollouts that stopped UNSOLVED), ``precision``, ``recall``, ``iou`` (of
    ``learned``), ``verified_precision``, ``verified_recall``, ``verified_iou``,
    ``rollouts`` (reference and verified together), ``seconds``.
    """
    from jaxbasin.basins.basin import basin_from_q, compare_masks
    from jaxbasin.basins.verified import verified_basin

    t0 = time.perf_counter()
    grid = task.grid
    lean = 0.5 * (np.asarray(grid.edges[0])[1:] + np.asarray(grid.edges[0])[:-1])
    vel = 0.5 * (np.asarray(grid.edges[1])[1:] + np.asarray(grid.edges[1])[:-1])
    ll, vv = np.meshgrid(lean, vel, indexing="ij")
    pts = push_points(task, ll.ravel(), vv.ravel())
    cells = np.asarray(jax.jit(jax.vmap(lambda p: task.cell(task.at(p))))(jnp.asarray(pts)))
    learned = basin_from_q(q, eps)[cells]
    q0 = jnp.asarray(np.asarray(q)[0] if np.ndim(q) == 3 else q, jnp.float32)
    run = _episodes(task, horizon)
    n_pts = pts.shape[0]
    rng = np.random.default_rng(seed)
    seqs = [None] + [np.full((n_pts, horizon), a, np.int32) for a in range(task.n_actions)]
    seqs += [rng.integers(0, task.n_actions, (n_pts, horizon)).astype(np.int32)
             for _ in range(n_random)]
    statuses = []
    for seq in seqs:
        greedy = seq is None
        s = np.zeros((n_pts, horizon), np.int32) if greedy else seq
        out = []
        for i in range(0, n_pts, chunk):
            out.append(np.asarray(run(jnp.asarray(pts[i:i + chunk]), jnp.asarray(s[i:i + chunk]),
                                      q0, greedy)))
        statuses.append(np.concatenate(out))
    statuses = np.stack(statuses)
    ok = statuses == GOAL
    shape = ll.shape
    greedy_ok = ok[0].reshape(shape)
    witness = ok[1:].any(axis=0).reshape(shape)
    reference = greedy_ok | witness
    cmp = compare_masks(learned.reshape(shape), reference)
    verified = verified_basin(task, q, pts, horizon).reshape(shape)
    vcmp = compare_masks(verified, reference)
    return {"lean": lean, "velocity": vel, "learned": learned.reshape(shape),
            "verified": verified, "greedy": greedy_ok, "witness": witness,
            "reference": reference, "unsolved": int(np.sum(statuses == UNSOLVED)),
            "precision": cmp.precision, "recall": cmp.recall, "iou": cmp.iou,
            "verified_precision": vcmp.precision, "verified_recall": vcmp.recall,
            "verified_iou": vcmp.iou,
            "rollouts": int(statuses.size) + n_pts * task.n_actions,
            "seconds": time.perf_counter() - t0}


def push_recovery_config(batch: int = 512, horizon: int = PUSH_HORIZON) -> QConfig:
    """Q-learning settings of the push-recovery run (ours): α 0.5, γ 0.98, ε 0.2, one
    decision of slack over the survival horizon."""
    return QConfig(alpha=0.5, gamma=0.98, explore=0.2, horizon=horizon + 1, batch=batch)


def learn_push_basin(episodes: int = 16384, batch: int = 512, seed: int = 0,
                     counts=PUSH_COUNTS, validate: bool = True, n_random: int = 16,
                     tolerance: float = PUSH_TOLERANCE) -> dict:
    """Learn the push-recovery basin with ``jaxbasin.learn.qlearning`` and validate it.

    Returns: dict with ``q`` (1, S, A), ``curve``, ``episodes``, ``seconds``,
    ``compile_seconds``, ``episodes_per_s``, ``eps``, ``counts``, the settings, and (with
    ``validate``) ``validation`` (``validate_push_basin``)."""
    task = push_recovery_task(counts=counts, tolerance=tolerance)
    cfg = push_recovery_config(batch)
    res = learn(task, cfg, episodes, seed=seed)
    out = {"q": res.q, "curve": res.curve, "episodes": res.episodes, "seconds": res.seconds,
           "compile_seconds": res.compile_seconds, "episodes_per_s": res.episodes_per_s,
           "eps": float(cfg.eps), "counts": tuple(counts), "batch": batch,
           "settings": {"dt": PUSH_DT, "steps_per_decision": PUSH_STEPS,
                        "horizon_decisions": PUSH_HORIZON, "lean_range": LEAN_RANGE,
                        "velocity_range": VELOCITY_RANGE, "sweeps": task.settings.iterations,
                        "actions": task.n_actions, "tolerance": tolerance,
                        "alpha": float(cfg.alpha),
                        "gamma": float(cfg.gamma), "explore": float(cfg.explore)}}
    if validate:
        out["validation"] = validate_push_basin(task, res.q, cfg.eps, n_random=n_random,
                                                seed=seed)
    return out
