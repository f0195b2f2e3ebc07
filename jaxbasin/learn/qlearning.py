"""Batched tabular Q-learning with the reward restriction (thesis §4.3, §5.1; SPEC §3).

Q-learning (eq. 4.2) with epsilon-greedy action selection (eq. 4.3) on a grid of cells:

    Q(s, a) <- Q(s, a) + α [r + γ max_a' Q(s', a') - Q(s, a)]

Tables start with random values in [0, init_max) and only transitions into the goal earn a
reward r > eps >= init_max (Def. 5.1). Then every value above ``eps`` is owed to a reward,
and the basin estimate is B = {s : max_a Q(s, a) > eps} (Conjecture 5.1,
``jaxbasin.basins.basin_from_q``). With discount γ < 1 a reward k decisions away is worth
γ^k r; the configuration refuses settings where a reward one horizon away would fall below
``eps``.

Batching. ``batch`` episodes advance together: each decision of every episode is simulated
by one vmapped ``decision_step``, inside a ``lax.scan`` over the horizon, inside one ``jit``.
All episodes read the table as it was at the start of the decision, then all their updates
are applied at once. **Duplicate rule**: when several episodes update the same (s, a) in the
same decision, the entry moves by α times the *mean* of their TD errors (a segment sum of the
errors divided by a segment count, both scatter-adds). With ``batch = 1`` this is exactly
sequential Q-learning (tested against ``jaxbasin.learn.sequential``).

Randomness. Every episode draws its start and its exploration from
``fold_in(key, episode_id)``, so an episode does the same thing whatever batch or device it
runs in.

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

from jaxbasin.learn.grid import Grid
from jaxbasin.pytree import pytree_dataclass, static_field
from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import IntegratorSettings, SimState, initial_state
from jaxbasin.systems.base import FAIL, GOAL, RUNNING, check_range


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

    def __post_init__(self):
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


def episode_randomness(key, episode_id, n_uniforms: int, horizon: int, n_actions: int):
    """Per-episode random numbers: start uniforms (n_uniforms,), exploration uniforms
    (horizon,), random actions (horizon,). Depends only on ``key`` and ``episode_id``."""
    k = jax.random.fold_in(key, episode_id)
    k_start, k_explore, k_action = jax.random.split(k, 3)
    return (
        jax.random.uniform(k_start, (n_uniforms,)),
        jax.random.uniform(k_explore, (horizon,)),
        jax.random.randint(k_action, (horizon,), 0, n_actions, dtype=jnp.int32),
    )


def apply_updates(q, flat, delta, active, alpha):
    """Move q (T, S, A) at flat indices s*A + a (B,) by α × the mean TD error (T, B) of the
    active episodes writing each entry (the duplicate rule of the module docstring).

    The sums are formed in a fixed order that does not depend on how the batch is laid out:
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


def run_batch(task: Task, cfg: QConfig, q, key, first_episode, total_episodes, sharding=None):
    """Learn from episodes ``first_episode .. first_episode + batch - 1`` (those at or past
    ``total_episodes`` are inactive). Returns (q, returns of table 0 per episode (B,)).

    With ``sharding`` (from ``batch_sharding``) the episodes are split across devices; the
    table stays replicated and every device applies the same, order-fixed update
    (``apply_updates``), so the tables equal those of a one-device run bit for bit."""
    n_actions = task.n_actions
    ids = first_episode + jnp.arange(cfg.batch, dtype=jnp.int32)
    if sharding is not None:
        ids = jax.lax.with_sharding_constraint(ids, sharding)
    valid = ids < total_episodes
    u0, u_explore, a_random = jax.vmap(
        lambda i: episode_randomness(key, i, task.sampler.n_uniforms, cfg.horizon, n_actions)
    )(ids)
    x0 = jax.vmap(task.sampler.sample)(u0)
    st = jax.vmap(initial_state)(x0)
    st = SimState(st.x, st.mode, jnp.where(valid, st.status, FAIL), st.t, st.events)
    seeding = ids < cfg.seed_episodes

    def decide(carry, t):
        q, st = carry
        s = task.grid.cell_index(st.x)
        alive = st.status == RUNNING
        greedy = jnp.argmax(q[0, s], axis=-1).astype(jnp.int32)
        a = jnp.where(u_explore[:, t] < cfg.explore, a_random[:, t], greedy)
        if task.seed_policy is not None and cfg.seed_episodes > 0:
            a = jnp.where(seeding, jax.vmap(task.seed_policy)(st.x).astype(jnp.int32), a)
        st2 = jax.vmap(lambda s_, a_: decision_step(task.system, s_, a_, task.settings))(st, a)
        s2 = task.grid.cell_index(st2.x)
        ended = st2.status != RUNNING
        r = rewards_for(cfg, st2.status)
        q_next = jnp.max(q[:, s2], axis=-1)
        target = r + cfg.gamma * jnp.where(ended, 0.0, q_next)
        delta = target - q[:, s, a]
        q = apply_updates(q, s * n_actions + a, delta, alive, cfg.alpha)
        return (q, st2), r[0] * alive

    (q, _), rewards = jax.lax.scan(decide, (q, st), jnp.arange(cfg.horizon))
    return q, rewards.sum(axis=0)


def _run_rounds(task, cfg, q, key, first_episode, total_episodes, rounds: int, sharding=None):
    """``rounds`` consecutive batches in one compiled loop; returns q and the mean return of
    each round (rounds,)."""

    def body(i, carry):
        q, curve = carry
        q, ret = run_batch(task, cfg, q, key, first_episode + i * cfg.batch, total_episodes,
                           sharding)
        n_valid = jnp.clip(total_episodes - (first_episode + i * cfg.batch), 0, cfg.batch)
        curve = curve.at[i].set(jnp.sum(ret) / jnp.maximum(n_valid, 1))
        return q, curve

    return jax.lax.fori_loop(0, rounds, body, (q, jnp.zeros((rounds,), jnp.float32)))


# Not donating q: an interrupted call then leaves the previous chunk's tables intact.
_run_rounds_jit = jax.jit(_run_rounds, static_argnames=("rounds", "sharding"))


def basin_size(q, eps) -> int:
    """Cells with max_a Q > eps in table 0."""
    return int(jnp.sum(jnp.max(q[0], axis=-1) > eps))


@dataclass
class LearnResult:
    """Outcome of ``learn``: tables, learning curve (mean return per batch), timings."""

    q: np.ndarray
    curve: np.ndarray
    episodes: int
    seconds: float
    compile_seconds: float
    interrupted: bool = False
    history: list = field(default_factory=list)

    @property
    def episodes_per_s(self) -> float:
        return self.episodes / self.seconds if self.seconds > 0 else float("nan")


def learn(task: Task, cfg: QConfig, episodes: int, seed: int = 0, q=None,
          start_episode: int = 0, curve=None, rounds_per_chunk: int | None = None,
          on_chunk: Callable | None = None, devices: int = 1) -> LearnResult:
    """Run ``episodes`` episodes of batched Q-learning.

    Args:
      task, cfg: what and how to learn.
      episodes: total episodes of the run (including ``start_episode`` already done).
      seed: the run's seed; tables and episodes follow from it alone.
      q: tables to continue from (resume), else fresh random tables from the seed.
      start_episode: episodes already learned into ``q`` (resume).
      curve: learning curve so far (resume).
      rounds_per_chunk: batches per compiled call (progress and checkpoints come between).
      on_chunk: ``on_chunk(q, episodes_done, seconds, curve)`` after each chunk, e.g. a
        progress bar or a checkpoint writer.
      devices: local devices to split each batch across (``batch`` must be divisible);
        the tables are the same as with one device.

    On KeyboardInterrupt the tables of the last finished chunk are returned with
    ``interrupted=True`` (nothing learned in finished chunks is lost).

    Example::

        task = Task(CubicLinear(controls=(0.0,)), uniform_grid([-2, -2], [2, 2], [40, 40]),
                    BoxSampler(jnp.array([-2., -2.]), jnp.array([2., 2.])))
        result = learn(task, QConfig(batch=1024, horizon=20), 50_000)
    """
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if start_episode > episodes:
        raise ValueError(f"start_episode {start_episode} exceeds episodes {episodes}")
    key = jax.random.PRNGKey(seed)
    key_init, key_run = jax.random.split(key)
    if q is None:
        q = init_tables(key_init, cfg, task.grid.n_cells, task.n_actions)
    sharding = batch_sharding(devices)
    if cfg.batch % devices:
        raise ValueError(f"batch ({cfg.batch}) must be divisible by devices ({devices})")
    q = jnp.asarray(q, jnp.float32)
    if sharding is not None:
        replicated = jax.sharding.NamedSharding(sharding.mesh, jax.sharding.PartitionSpec())
        q = jax.device_put(q, replicated)
        key_run = jax.device_put(key_run, replicated)
    expected = (cfg.n_tables, task.grid.n_cells, task.n_actions)
    if q.shape != expected:
        raise ValueError(f"tables have shape {q.shape}, the task needs {expected}")
    if rounds_per_chunk is None:  # about 2^20 episodes per compiled call
        rounds_per_chunk = max(1, min(64, (1 << 20) // cfg.batch))
    rounds_total = -(-(episodes - start_episode) // cfg.batch)
    curve_parts = [np.asarray(curve, np.float32)] if curve is not None else []
    done, seconds, compile_seconds = start_episode, 0.0, 0.0
    interrupted = False
    first = True
    try:
        while done < episodes:
            rounds = min(rounds_per_chunk, -(-(episodes - done) // cfg.batch))
            t0 = time.perf_counter()
            if first or rounds != rounds_per_chunk:
                # Compile (and time it separately) before the timed run.
                compiled = _run_rounds_jit.lower(task, cfg, q, key_run, done, episodes,
                                                 rounds=rounds, sharding=sharding).compile()
                compile_seconds += time.perf_counter() - t0
                t0 = time.perf_counter()
                first = False
            q, c = compiled(task, cfg, q, key_run, done, episodes)
            q.block_until_ready()
            seconds += time.perf_counter() - t0
            done = min(episodes, done + rounds * cfg.batch)
            n_rounds_valid = min(rounds, rounds_total)
            curve_parts.append(np.asarray(c)[:n_rounds_valid])
            if on_chunk is not None:
                on_chunk(q, done, seconds, np.concatenate(curve_parts))
    except KeyboardInterrupt:
        interrupted = True
    return LearnResult(
        q=np.asarray(q),
        curve=np.concatenate(curve_parts) if curve_parts else np.zeros(0, np.float32),
        episodes=done,
        seconds=seconds,
        compile_seconds=compile_seconds,
        interrupted=interrupted,
    )
