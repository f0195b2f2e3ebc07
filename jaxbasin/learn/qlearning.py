"""Batched tabular Q-learning with the reward restriction (thesis §4.3, §5.1; SPEC §3).

Q-learning (eq. 4.2) with epsilon-greedy action selection (eq. 4.3) on a grid of cells:

    Q(s, a) <- Q(s, a) + α [r + γ max_a' Q(s', a') - Q(s, a)]

Tables start with random values in [0, init_max) and only transitions into the goal earn a
reward r > eps >= init_max (Def. 5.1). Then every value above ``eps`` is owed to a reward,
and the basin estimate is B = {s : max_a Q(s, a) > eps} (Conjecture 5.1,
``jaxbasin.basins.basin_from_q``). With discount γ < 1 a reward k decisions away is worth
γ^k r; the configuration refuses settings where a reward one horizon away would fall below
``eps``.

Batching. ``batch`` *slots* advance together, one decision per step: each decision of every
slot's episode is simulated by one vmapped ``decision_step`` inside a compiled loop. A slot
whose episode ends (goal, fail, or ``horizon`` decisions) starts the next unstarted episode
at the next step, so no work is spent integrating finished episodes (a compass-walker
episode lasts 3.5 of its 10 decisions on average). New episodes are handed to the ending
slots in slot order (a prefix sum), so which episode runs where is fixed by the batch size
alone. All slots read the table as it was at the start of the step, then all their updates
are applied at once. **Duplicate rule**: when several slots update the same (s, a) in the
same step, the entry moves by α times the *mean* of their TD errors, summed in slot order
(``apply_updates``). With ``batch = 1`` this is exactly sequential Q-learning (tested
against ``jaxbasin.learn.sequential``).

Randomness. Every random number is a counter-based hash of (run seed, episode id, stream):
an episode's start and its exploration at decision t do not depend on the slot or device it
runs in, and cost a few integer operations instead of a threefry key per episode.

Several tables (one per reward scheme, §5.1.1) can learn from the same transitions: table k
is rewarded when the episode ends with a status in ``reward_schemes[k]`` (e.g. one table for
the goal, one for the sink); actions are chosen greedily on table 0. Heuristic seeding
(§5.1.1: learning is slow until the goal is first found): the first ``seed_episodes`` episodes
follow ``Task.seed_policy`` instead of epsilon-greedy.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.fusion import apart
from jaxbasin.learn.grid import Grid
from jaxbasin.pytree import pytree_dataclass, static_field
from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import IntegratorSettings, SimState, initial_state
from jaxbasin.systems.base import GOAL, RUNNING, check_range


@pytree_dataclass
class QConfig:
    """Learning parameters (a pytree: numbers are leaves, counts and schemes are static).

    Args:
      alpha: step size α in (0, 1].
      gamma: discount γ in (0, 1]; γ = 1 is allowed for these episodic tasks (§4.2).
      explore: ε of epsilon-greedy (eq. 4.3), the probability of a random action, in [0, 1].
      reward: r, earned on reaching the goal; must exceed ``eps`` (Def. 5.1).
      eps: basin threshold (Conjecture 5.1); must be >= ``init_max``.
      init_max: initial values are uniform on [0, init_max).
      horizon: decisions per episode (static).
      batch: episodes advanced together (static).
      reward_schemes: per table, the end statuses that earn the reward (static).
      seed_episodes: how many leading episodes follow the heuristic policy (static).
      update_rule: how colliding TD errors are summed, "scatter" or "sorted" (static; see
        ``apply_updates``).
    """

    alpha: float = 0.5
    gamma: float = 1.0
    explore: float = 0.2
    reward: float = 1.0
    eps: float = 0.01
    init_max: float = 0.01
    horizon: int = static_field(10)
    batch: int = static_field(4096)
    reward_schemes: tuple[tuple[int, ...], ...] = static_field(((GOAL,),))
    seed_episodes: int = static_field(0)
    update_rule: str = static_field("scatter")

    def __post_init__(self):
        if self.update_rule not in UPDATE_RULES:
            raise ValueError(f"update_rule must be one of {UPDATE_RULES}, got "
                             f"{self.update_rule!r}")
        check_range("alpha", self.alpha, 0.0, 1.0, low_open=True)
        check_range("gamma", self.gamma, 0.0, 1.0, low_open=True)
        check_range("explore", self.explore, 0.0, 1.0)
        check_range("init_max", self.init_max, 0.0, 1e30, low_open=True)
        if not float(self.eps) >= float(self.init_max):
            raise ValueError(
                f"eps must be >= init_max (values above eps must come from rewards, Def. 5.1),"
                f" got eps={self.eps} below the initial values' bound init_max={self.init_max}")
        if not float(self.reward) > float(self.eps):
            raise ValueError(f"reward must exceed eps (Def. 5.1), got reward={self.reward}, "
                             f"eps={self.eps}")
        for name in ("horizon", "batch"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        worth = float(self.reward) * float(self.gamma) ** self.horizon
        if worth <= float(self.eps):
            raise ValueError(
                f"with gamma={self.gamma} a reward {self.horizon} decisions away is worth "
                f"{worth:.3g} <= eps={self.eps}: raise gamma or reward, or lower eps")
        if len(self.reward_schemes) < 1:
            raise ValueError("reward_schemes must name at least one table")
        if not isinstance(self.seed_episodes, int) or self.seed_episodes < 0:
            raise ValueError(f"seed_episodes must be an integer >= 0, got {self.seed_episodes}")

    @property
    def n_tables(self) -> int:
        return len(self.reward_schemes)


@pytree_dataclass
class Task:
    """What is learned: a system, the grid its table lives on, where episodes start, and
    optionally a heuristic policy ``seed_policy(x) -> action index`` for seeding."""

    system: Any
    grid: Grid
    sampler: Any
    seed_policy: Callable | None = static_field(None)
    settings: IntegratorSettings = static_field(IntegratorSettings())

    @property
    def n_actions(self) -> int:
        return int(self.system.actions.shape[0])


def init_tables(key, cfg: QConfig, n_cells: int, n_actions: int):
    """Random initial tables, shape (n_tables, n_cells, n_actions), uniform [0, init_max)."""
    shape = (cfg.n_tables, n_cells, n_actions)
    return jax.random.uniform(key, shape, jnp.float32, 0.0, cfg.init_max)


def _mix32(x):
    """A bijective 32-bit integer hash (lowbias32, C. Wellons)."""
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x7FEB352D)
    x = x ^ (x >> 15)
    x = x * jnp.uint32(0x846CA68B)
    return x ^ (x >> 16)


def stream_uniform(seed, episode, stream):
    """Uniform [0, 1) float32 for (run seed, episode id, stream index): a counter-based
    hash, so any episode's numbers can be computed anywhere, in any order."""
    e = jnp.asarray(episode).astype(jnp.uint32)
    h = _mix32(_mix32(jnp.asarray(seed, jnp.uint32) ^ _mix32(e * jnp.uint32(0x9E3779B9)))
               + jnp.asarray(stream).astype(jnp.uint32))
    return (h >> 8).astype(jnp.float32) * jnp.float32(1.0 / (1 << 24))


def episode_randomness(seed, episode_id, n_uniforms: int, horizon: int, n_actions: int):
    """An episode's random numbers: start uniforms (n_uniforms,), exploration uniforms
    (horizon,), random actions (horizon,). Streams: t for exploration at decision t,
    horizon + t for the random action, 2 horizon + i for the start."""
    t = jnp.arange(horizon)
    explore = stream_uniform(seed, episode_id, t)
    action = _uniform_action(stream_uniform(seed, episode_id, horizon + t), n_actions)
    start = stream_uniform(seed, episode_id, 2 * horizon + jnp.arange(n_uniforms))
    return start, explore, action


def _uniform_action(u, n_actions: int):
    return jnp.minimum((u * n_actions).astype(jnp.int32), n_actions - 1)


def seed_key(seed: int):
    """The PRNG key of a run seed in [0, 2^63). ``jax.random.PRNGKey`` keeps only the low 32
    bits (without x64), so seeds 2^32 apart would alias; the high bits are folded in. Seeds
    below 2^32 give ``PRNGKey(seed)`` itself, so their tables are unchanged."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or \
            not 0 <= int(seed) < 1 << 63:
        raise ValueError(f"seed must be an integer in [0, 2^63), got {seed!r}")
    seed = int(seed)
    key = jax.random.PRNGKey(seed & 0xFFFFFFFF)
    if seed >> 32:
        key = jax.random.fold_in(key, seed >> 32)
    return key


def run_keys(seed: int):
    """The table-initialisation key and the 32-bit stream seed of a run with ``seed``."""
    key_init, key_run = jax.random.split(seed_key(seed))
    return key_init, jax.random.bits(key_run, (), jnp.uint32)


UPDATE_RULES = ("scatter", "sorted")

# Table indices come from ``Grid.cell_index`` (clipped to the grid) and action indices below
# the action count, so gathers and scatters skip XLA's bounds handling.
_IN_BOUNDS = "promise_in_bounds"


def apply_updates(q, flat, delta, active, alpha, rule: str = "scatter"):
    """Move q (T, S, A) at flat indices s*A + a (B,) by α × the mean TD error (T, B) of the
    active slots writing each entry (the duplicate rule of the module docstring).

    ``rule`` says how the colliding errors are summed (the mean is the same up to rounding):
    "scatter" (default) scatter-adds errors and counts; XLA's CPU scatter applies the writes
    one after another in slot order, so the sums are the same on every run and, because
    every device applies the same gathered writes, on any device split (tested). On
    accelerators, where scatter-adds race, use "sorted", whose order is fixed by
    construction; on this CPU it was 2.4× slower overall (``benchmarks/update_rule.py``).
    """
    if rule == "scatter":
        return _apply_updates_scatter(q, flat, delta, active, alpha, _empty_tally(q, flat))[0]
    return _apply_updates_sorted(q, flat, delta, active, alpha)


@pytree_dataclass
class Tally:
    """The scatter rule's count array ``counts`` (S·A,), holding the counts of the writes
    ``flat`` (W,) with weights ``w`` (W,) of the previous step (zeros elsewhere). Kept across
    the steps of a compiled loop, it is cleared by subtracting those writes in the same
    scatter that adds the new ones (exact small integers) instead of filling a table-sized
    array every step (measured 1.4 ms of a ~18 ms compass-walker step)."""

    counts: jax.Array
    flat: jax.Array
    w: jax.Array


def _empty_tally(q, flat) -> Tally:
    return Tally(jnp.zeros((q.shape[1] * q.shape[2],), q.dtype), jnp.zeros_like(flat),
                 jnp.zeros(flat.shape, q.dtype))


def _apply_updates_scatter(q, flat, delta, active, alpha, tally: Tally):
    """The "scatter" rule; returns (q, the tally of this step's writes)."""
    n_tables = q.shape[0]
    w = active.astype(q.dtype)
    counts = tally.counts.at[jnp.concatenate([tally.flat, flat])].add(
        jnp.concatenate([-tally.w, w]), mode=_IN_BOUNDS)
    c = counts.at[flat].get(mode=_IN_BOUNDS)  # exact integers
    upd = alpha * delta * w / jnp.where(c > 0, c, 1.0)
    idx = flat
    if flat.shape[0] == 1:
        # One write would become a dynamic-update-slice that XLA fuses with the table reads,
        # copying the whole table every step (1.5 ms at batch 1 on the thesis table); a
        # second write of +0.0 to entry 0 keeps it an in-place scatter and changes nothing.
        idx = jnp.concatenate([flat, jnp.zeros((1,), flat.dtype)])
        upd = jnp.concatenate([upd, jnp.zeros((n_tables, 1), upd.dtype)], axis=1)
    q = q.reshape(n_tables, -1).at[:, idx].add(upd, mode=_IN_BOUNDS).reshape(q.shape)
    return q, Tally(counts, flat, w)


def _apply_updates_sorted(q, flat, delta, active, alpha):
    """The "sorted" rule. The sums are formed in a fixed order that does not depend on how
    the batch is laid out:
    the writes are sorted by (entry, episode position) with a stable sort, summed per entry
    by a segmented ``associative_scan``, and each entry is written once. Scatter-adds of
    colliding floats would instead sum in an order the compiler and the device split choose,
    so a two-device run could differ from a one-device run in the last bit (and then in an
    argmax). This also avoids a table-sized count array per decision.
    """
    n_tables, n_cells, n_actions = q.shape
    n = n_cells * n_actions
    key = jnp.where(active, flat, n)  # inactive writes sort last and are dropped
    order = jnp.argsort(key, stable=True)
    k = key[order]
    values = jnp.concatenate([delta[:, order], jnp.ones((1, k.shape[0]), delta.dtype)])
    new_run = jnp.concatenate([jnp.ones((1,), bool), k[1:] != k[:-1]])
    last_of_run = jnp.concatenate([k[1:] != k[:-1], jnp.ones((1,), bool)])

    def segmented_sum(a, b):  # (start flag, partial sum); b follows a
        fa, va = a
        fb, vb = b
        return fa | fb, jnp.where(fb, vb, va + vb)

    _, sums = jax.lax.associative_scan(segmented_sum, (new_run[None, :], values), axis=1)
    mean = sums[:-1] / sums[-1:]
    target = jnp.where(last_of_run & (k < n), k, n)  # one write per entry; n is dropped
    qf = q.reshape(n_tables, n).at[:, target].add(alpha * mean, mode="drop")
    return qf.reshape(q.shape)


def rewards_for(cfg: QConfig, status):
    """Reward per table (T, B) for end statuses ``status`` (B,)."""
    return jnp.stack([
        jnp.where(jnp.isin(status, jnp.asarray(scheme)), cfg.reward, 0.0).astype(jnp.float32)
        for scheme in cfg.reward_schemes
    ])


def batch_sharding(devices: int):
    """Sharding of the episode axis over the first ``devices`` local devices (None for 1).

    On a CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=2`` (set before JAX starts)
    gives two devices, one per core."""
    if devices == 1:
        return None
    available = jax.devices()
    if devices < 1 or devices > len(available):
        raise ValueError(
            f"devices must be in 1..{len(available)} (the devices JAX sees), got {devices}; "
            "on a CPU set XLA_FLAGS=--xla_force_host_platform_device_count=N before JAX starts")
    mesh = jax.sharding.Mesh(np.asarray(available[:devices]), ("batch",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))


@pytree_dataclass
class Slots:
    """The episodes in flight: one per slot (arrays of shape (batch,)).

    state: the slot's current ``SimState``; episode: its episode id (-1: idle, no episodes
    left); t: decisions taken in that episode; ret: return so far (table 0); next_episode:
    the first episode not yet started; finished: episodes ended so far."""

    state: SimState
    episode: jax.Array
    t: jax.Array
    ret: jax.Array
    next_episode: jax.Array
    finished: jax.Array


def _pin_slots(slots: Slots, sharding) -> Slots:
    """Pin the layout the chunks expect: per-slot arrays split along the batch, scalars
    replicated."""
    if sharding is None:
        return slots
    replicated = jax.sharding.NamedSharding(sharding.mesh, jax.sharding.PartitionSpec())

    def pin(x):
        return jax.lax.with_sharding_constraint(x, sharding if x.ndim else replicated)

    return jax.tree.map(pin, slots)


def _start_uniforms(task: Task, cfg: QConfig, seed, episode):
    """The start uniforms (B, n_uniforms) of episodes ``episode`` (B,)."""
    return stream_uniform(seed, episode[:, None],
                          2 * cfg.horizon + jnp.arange(task.sampler.n_uniforms)[None, :])


def _states_from(task: Task, u):
    """Start states (a batched ``SimState``) from start uniforms (B, n_uniforms)."""
    return jax.vmap(initial_state)(jax.vmap(task.sampler.sample)(u))


def _start_states(task: Task, cfg: QConfig, seed, episode):
    return _states_from(task, _start_uniforms(task, cfg, seed, episode))


def init_slots(task: Task, cfg: QConfig, seed, first_episode, total_episodes, sharding=None):
    """Slots holding episodes first_episode, first_episode + 1, ... (idle past the total)."""
    episode = first_episode + jnp.arange(cfg.batch, dtype=jnp.int32)
    if sharding is not None:
        episode = jax.lax.with_sharding_constraint(episode, sharding)
    episode = jnp.where(episode < total_episodes, episode, -1)
    zeros = jnp.zeros((cfg.batch,), jnp.int32)
    slots = Slots(_start_states(task, cfg, seed, jnp.maximum(episode, 0)), episode, zeros,
                  jnp.zeros((cfg.batch,), jnp.float32),
                  jnp.asarray(first_episode + cfg.batch, jnp.int32),
                  jnp.asarray(first_episode, jnp.int32))
    return _pin_slots(slots, sharding)


def learn_step(task: Task, cfg: QConfig, q, slots: Slots, seed, total_episodes,
               axis_name: str | None = None, tally: Tally | None = None):
    """One decision of every slot, the table update, and restarts of the ended slots.

    Returns (q, slots, number of episodes that ended, sum of their returns, tally): pass
    ``tally`` back into the next step (the scatter rule's count array, see ``Tally``; None
    starts a fresh one, and it is None for the sorted rule).

    Under ``shard_map`` with ``axis_name``, ``slots`` are this device's share (device d
    holds slots d·B/D .. (d+1)·B/D - 1) and ``q`` a full replica: the writes of all devices
    are gathered in slot order and every device applies the same update, and new episodes are
    numbered by a prefix sum across devices, so the run is the one-device run exactly."""
    n_actions = task.n_actions
    st = slots.state
    busy = slots.episode >= 0
    alive = busy & (st.status == RUNNING)
    s = task.grid.cell_index(st.x)
    greedy = jnp.argmax(q[0].at[s].get(mode=_IN_BOUNDS), axis=-1).astype(jnp.int32)
    explore = stream_uniform(seed, slots.episode, slots.t) < cfg.explore
    random_action = _uniform_action(stream_uniform(seed, slots.episode, cfg.horizon + slots.t),
                                    n_actions)
    a = jnp.where(explore, random_action, greedy)
    if task.seed_policy is not None and cfg.seed_episodes > 0:
        seeding = slots.episode < cfg.seed_episodes
        a = jnp.where(seeding, jax.vmap(task.seed_policy)(st.x).astype(jnp.int32), a)
    st2 = jax.vmap(lambda s_, a_: decision_step(task.system, s_, a_, task.settings))(st, a)
    # Apart from the gather below, which recomputed it per table value read (jaxbasin.fusion).
    s2 = apart(jnp.any(alive), task.grid.cell_index, st2.x, skip=True)
    stopped = st2.status != RUNNING
    r = rewards_for(cfg, st2.status)
    q_next = jnp.max(q.at[:, s2].get(mode=_IN_BOUNDS), axis=-1)
    target = r + cfg.gamma * jnp.where(stopped, 0.0, q_next)
    delta = target - q.at[:, s, a].get(mode=_IN_BOUNDS)
    flat = s * n_actions + a
    writes = (flat, delta, alive)
    if axis_name is not None:  # every device applies all devices' writes, in slot order
        gather = lambda x, axis=0: jax.lax.all_gather(x, axis_name, axis=axis, tiled=True)  # noqa: E731
        writes = (gather(flat), gather(delta, 1), gather(alive))
    if cfg.update_rule == "scatter":
        tally = _empty_tally(q, writes[0]) if tally is None else tally
        q, tally = _apply_updates_scatter(q, *writes, cfg.alpha, tally)
    else:
        q = _apply_updates_sorted(q, *writes, cfg.alpha)

    ret = slots.ret + jnp.where(alive, r[0], 0.0)
    t = slots.t + alive.astype(jnp.int32)
    ended = busy & (stopped | (t >= cfg.horizon))
    rank = jnp.cumsum(ended.astype(jnp.int32)) - 1
    n_ended = jnp.sum(ended.astype(jnp.int32))
    ended_return = jnp.sum(jnp.where(ended, ret, 0.0))
    if axis_name is not None:
        per_device = jax.lax.all_gather(n_ended, axis_name)
        me = jax.lax.axis_index(axis_name)
        rank = rank + jnp.sum(jnp.where(jnp.arange(per_device.shape[0]) < me, per_device, 0))
        n_ended = jnp.sum(per_device)
        ended_return = jax.lax.psum(ended_return, axis_name)
    new_episode = slots.next_episode + rank
    restart = ended & (new_episode < total_episodes)
    # Apart from the select below, which recomputed the hashes per state component.
    fresh = _states_from(task, apart(jnp.any(restart), _start_uniforms, task, cfg, seed,
                                     jnp.where(restart, new_episode, 0), skip=True))
    state = jax.tree.map(
        lambda a_, b_: jnp.where(restart.reshape(restart.shape + (1,) * (a_.ndim - 1)), a_, b_),
        fresh, st2)
    slots = Slots(
        state=state,
        episode=jnp.where(restart, new_episode, jnp.where(ended, -1, slots.episode)),
        t=jnp.where(ended, 0, t),
        ret=jnp.where(ended, 0.0, ret),
        next_episode=slots.next_episode + n_ended,
        finished=slots.finished + n_ended,
    )
    return q, slots, n_ended, ended_return, tally


def _run_steps(task, cfg, q, slots, seed, total_episodes, steps: int, sharding=None):
    """``steps`` learning steps (see ``_run_steps_local``); with ``sharding`` the slots are
    split across its devices by ``shard_map``, each device running its share."""
    if sharding is None:
        return _run_steps_local(task, cfg, q, slots, seed, total_episodes, steps)
    P = jax.sharding.PartitionSpec
    slot_spec = jax.tree.map(lambda x: P("batch") if x.ndim else P(), slots)
    f = jax.shard_map(
        lambda q, slots, seed, total: _run_steps_local(task, cfg, q, slots, seed, total, steps,
                                                       axis_name="batch"),
        mesh=sharding.mesh, in_specs=(P(), slot_spec, P(), P()),
        out_specs=(P(), slot_spec, P(), P(), P()), check_vma=False)
    return f(q, slots, seed, jnp.asarray(total_episodes, jnp.int32))


def _run_steps_local(task, cfg, q, slots, seed, total_episodes, steps: int,
                     axis_name: str | None = None):
    """Up to ``steps`` learning steps in one compiled loop, stopping early once every
    episode has finished. Returns q, slots, and per step the number of ended episodes and the
    sum of their returns (steps,), and the number of steps taken."""

    def cond(c):
        i, _, slots, _, _, _ = c
        return (i < steps) & (slots.finished < total_episodes)

    def body(c):
        i, q, slots, n, g, tally = c
        q, slots, n_i, g_i, tally = learn_step(task, cfg, q, slots, seed, total_episodes,
                                               axis_name, tally)
        return i + 1, q, slots, n.at[i].set(n_i), g.at[i].set(g_i), tally

    tally = None
    if cfg.update_rule == "scatter":
        devices = 1 if axis_name is None else jax.lax.axis_size(axis_name)
        tally = _empty_tally(q, jnp.zeros((slots.episode.shape[0] * devices,), jnp.int32))
    init = (jnp.asarray(0, jnp.int32), q, slots, jnp.zeros((steps,), jnp.int32),
            jnp.zeros((steps,), jnp.float32), tally)
    i, q, slots, n, g, _ = jax.lax.while_loop(cond, body, init)
    return q, slots, n, g, i


# Not donating q: an interrupted call then leaves the previous chunk's tables intact.
_run_steps_jit = jax.jit(_run_steps, static_argnames=("steps", "sharding"))
_init_slots_jit = jax.jit(init_slots, static_argnames=("sharding",))


def basin_size(q, eps) -> int:
    """Cells with max_a Q > eps in table 0."""
    return int(jnp.sum(jnp.max(q[0], axis=-1) > eps))


@dataclass
class LearnResult:
    """Outcome of ``learn``: tables, learning curve (mean return per ``batch`` consecutive
    finished episodes), timings, and the state to resume from."""

    q: np.ndarray
    curve: np.ndarray
    episodes: int
    seconds: float
    compile_seconds: float
    interrupted: bool = False
    state: dict = field(default_factory=dict)
    steps: int = 0  # learning steps taken in this call (each: one decision of every slot)
    episodes_this_call: int = 0  # episodes finished in this call (less than ``episodes`` when
    # resumed)

    @property
    def episodes_per_s(self) -> float:
        """Episodes finished per second of learning in this call."""
        return self.episodes_this_call / self.seconds if self.seconds > 0 else float("nan")


def _to_global(x, sharding):
    """A host value as an array with ``sharding``, also when the sharding spans devices of
    several processes (``jax.distributed``): each process supplies its own shards."""
    x = np.asarray(x)
    return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])


def _to_host(x) -> np.ndarray:
    """An array's value on the host of this process (gathered across processes if needed)."""
    if getattr(x, "is_fully_addressable", True):
        return np.asarray(x)
    if x.sharding.is_fully_replicated:
        return np.asarray(x.addressable_data(0))
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))


_SLOT_FIELDS = ("episode", "t", "ret", "next_episode", "finished")
_STATE_FIELDS = ("x", "mode", "status", "t", "events")


def state_to_arrays(state: dict) -> dict:
    """A resumable ``LearnResult.state`` as flat named arrays (for ``np.savez``)."""
    slots = state["slots"]
    out = {"q": state["q"], "counts": state["counts"], "sums": state["sums"],
           "episodes": np.asarray(state["episodes"])}
    out.update({f"slot_{k}": np.asarray(getattr(slots, k)) for k in _SLOT_FIELDS})
    out.update({f"sim_{k}": np.asarray(getattr(slots.state, k)) for k in _STATE_FIELDS})
    return out


def state_from_arrays(arrays) -> dict:
    """Inverse of ``state_to_arrays``."""
    sim = SimState(**{k: np.asarray(arrays[f"sim_{k}"]) for k in _STATE_FIELDS})
    slots = Slots(state=sim, **{k: np.asarray(arrays[f"slot_{k}"]) for k in _SLOT_FIELDS})
    return {"q": np.asarray(arrays["q"]), "slots": slots, "counts": np.asarray(arrays["counts"]),
            "sums": np.asarray(arrays["sums"]), "episodes": int(arrays["episodes"])}


def extend_state(state: dict, task: Task, cfg: QConfig, seed: int, episodes: int) -> dict:
    """``state`` (``LearnResult.state`` of a run of N episodes) made the state of a run of
    ``episodes`` >= N episodes, to pass to ``learn(..., episodes, state=...)``.

    If no slot has gone idle yet (an interrupted run whose every slot still holds an
    episode), the total only decides future restarts, so the continued run is exactly the
    uninterrupted run of ``episodes`` episodes. A finished run (all N episodes done) is
    continued by a second phase: the slots start episodes N, N+1, ... afresh (each episode's
    random numbers are those of its id under ``seed``, as always) from the finished run's
    tables and curve. That is exactly the uninterrupted longer run at ``batch = 1``; with
    more slots it differs from it, because the last rounds of the first phase ran with
    draining slots (the longer run would have refilled them), but it is deterministic and
    resumable like any run. A run interrupted while its last episodes were finishing (some
    slots idle, not all done) cannot be extended: finish it first."""
    old = int(state["episodes"])
    if episodes == old:
        return state
    if episodes < old:
        raise ValueError(f"episodes ({episodes:,}) must be at least the {old:,} of the run to "
                         "continue (a run cannot be shortened)")
    slots = state["slots"]
    if np.all(np.asarray(slots.episode) >= 0):
        return {**state, "episodes": episodes}
    finished = int(np.asarray(slots.finished))
    if finished < old:
        raise ValueError(f"the run was interrupted while its last episodes finished "
                         f"({finished:,} of {old:,} done): continue it to {old:,} episodes "
                         "first, then extend it")
    _, seed32 = run_keys(seed)
    fresh = init_slots(task, cfg, seed32, old, episodes)
    return {**state, "slots": jax.tree.map(np.asarray, fresh), "episodes": episodes}


def _bin_curve(counts, sums, batch: int) -> np.ndarray:
    """Mean return per ``batch`` consecutive finished episodes (the last bin may be short)."""
    ends = np.cumsum(counts)
    total = int(ends[-1]) if len(ends) else 0
    if total == 0:
        return np.zeros(0, np.float32)
    cum = np.concatenate([[0.0], np.cumsum(sums, dtype=np.float64)])
    edges = np.append(np.arange(batch, total, batch), total)
    # Episodes ending in the same step share that step's mean return.
    step_of = np.searchsorted(ends, edges, side="left")
    before = np.concatenate([[0], ends])[step_of]
    frac = (edges - before) / np.maximum(np.asarray(counts)[step_of], 1)
    at_edges = cum[step_of] + frac * np.asarray(sums)[step_of]
    return (np.diff(np.concatenate([[0.0], at_edges])) / np.diff(np.concatenate([[0], edges]))
            ).astype(np.float32)


def learn(task: Task, cfg: QConfig, episodes: int, seed: int = 0, state: dict | None = None,
          steps_per_chunk: int | None = None, on_chunk: Callable | None = None,
          devices: int = 1) -> LearnResult:
    """Run ``episodes`` episodes of batched Q-learning.

    Args:
      task, cfg: what and how to learn.
      episodes: total episodes of the run.
      seed: the run's seed; tables and episodes follow from it (and ``cfg.batch``) alone.
      state: ``LearnResult.state`` of an earlier, interrupted call with the same arguments,
        to continue it (resume); the result is the same as an uninterrupted run.
      steps_per_chunk: decisions per compiled call (progress and checkpoints come between).
      on_chunk: ``on_chunk(q, episodes_done, seconds, state)`` after each chunk, e.g. a
        progress bar or a checkpoint writer (``state`` as in ``LearnResult.state``).
      devices: local devices to split the slots across (``batch`` must be divisible);
        the tables are the same as with one device.

    On KeyboardInterrupt the result of the last finished chunk is returned with
    ``interrupted=True``; pass its ``state`` back to continue.

    Example::

        task = Task(CubicLinear(controls=(0.0,)), uniform_grid([-2, -2], [2, 2], [40, 40]),
                    BoxSampler(jnp.array([-2., -2.]), jnp.array([2., 2.])))
        result = learn(task, QConfig(batch=1024, horizon=20), 50_000)
    """
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    key_init, seed32 = run_keys(seed)
    sharding = batch_sharding(devices)
    if cfg.batch % devices:
        raise ValueError(f"batch ({cfg.batch}) must be divisible by devices ({devices})")
    if steps_per_chunk is None:  # about 2^21 slot-decisions per compiled call
        steps_per_chunk = max(16, min(4096, (1 << 21) // cfg.batch))
    expected = (cfg.n_tables, task.grid.n_cells, task.n_actions)
    if state:
        q = jnp.asarray(state["q"], jnp.float32)
        slots = jax.tree.map(jnp.asarray, state["slots"])
        counts, sums = list(state["counts"]), list(state["sums"])
        if int(state["episodes"]) != episodes:
            raise ValueError(f"the state to resume belongs to a run of {state['episodes']} "
                             f"episodes, not {episodes}")
    else:
        q = init_tables(key_init, cfg, task.grid.n_cells, task.n_actions)
        slots = None
        counts, sums = [], []
    if q.shape != expected:
        raise ValueError(f"tables have shape {q.shape}, the task needs {expected}")
    if sharding is not None:
        replicated = jax.sharding.NamedSharding(sharding.mesh, jax.sharding.PartitionSpec())
        q = _to_global(q, replicated)
        seed32 = _to_global(seed32, replicated)
    seconds, compile_seconds = 0.0, 0.0
    if slots is None:
        t0 = time.perf_counter()
        slots = _init_slots_jit(task, cfg, seed32, 0, episodes, sharding)
        compile_seconds += time.perf_counter() - t0
    elif sharding is not None:
        slots = jax.tree.map(lambda x: _to_global(x, sharding if np.ndim(x) else replicated),
                             slots)
    t0 = time.perf_counter()
    if int(_to_host(slots.finished)) < episodes:  # a finished run resumed: nothing to compile
        compiled = _run_steps_jit.lower(task, cfg, q, slots, seed32, episodes,
                                        steps=steps_per_chunk, sharding=sharding).compile()
    compile_seconds += time.perf_counter() - t0

    def snapshot(q, slots):
        return {"q": _to_host(q), "slots": jax.tree.map(_to_host, slots),
                "counts": np.asarray(counts, np.int64), "sums": np.asarray(sums, np.float64),
                "episodes": episodes}

    interrupted = False
    steps = 0
    done = done_at_start = int(_to_host(slots.finished))
    try:
        while done < episodes:
            t0 = time.perf_counter()
            q_new, slots_new, n, g, taken = compiled(task, cfg, q, slots, seed32, episodes)
            q_new.block_until_ready()
            seconds += time.perf_counter() - t0
            q, slots = q_new, slots_new
            steps += int(_to_host(taken))
            n, g = _to_host(n), _to_host(g)
            counts.extend(n.tolist())
            sums.extend(g.tolist())
            done = int(_to_host(slots.finished))
            if on_chunk is not None:
                on_chunk(q, done, seconds, snapshot(q, slots))
    except KeyboardInterrupt:
        interrupted = True
    return LearnResult(
        q=_to_host(q),
        curve=_bin_curve(np.asarray(counts, np.int64), np.asarray(sums, np.float64),
                         cfg.batch),
        episodes=done,
        seconds=seconds,
        compile_seconds=compile_seconds,
        interrupted=interrupted,
        state=snapshot(q, slots),
        steps=steps,
        episodes_this_call=done - done_at_start,
    )
