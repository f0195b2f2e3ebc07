"""Batched M-table learning (slot scheduler, counter-based random numbers) against a Python-set
oracle and an exact reachability fixed point, on a random deterministic graph whose 40 goal
cells need two words per set."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.learn import bitset
from jaxbasin.learn.mtable import (
    MConfig,
    init_mtable,
    learn_mtable,
    pick_allowed,
    sequential_mtable,
    sets_to_words,
)

N_CELLS, N_GOAL, N_FAIL, N_ACTIONS = 80, 40, 5, 3


def make_graph(seed=0):
    """Cells 0..39 are goal cells (goal index = cell), 40..44 sinks, 45..79 ordinary."""
    rng = np.random.default_rng(seed)
    nxt = rng.integers(0, N_CELLS, size=(N_CELLS, N_ACTIONS))
    # Ordinary cells lead mostly to ordinary cells, so that sets travel several steps back.
    ordinary = np.arange(N_GOAL + N_FAIL, N_CELLS)
    mostly = rng.random((N_CELLS, N_ACTIONS)) < 0.6
    nxt = np.where(mostly, rng.choice(ordinary, size=(N_CELLS, N_ACTIONS)), nxt)
    allow = rng.random((N_CELLS, N_ACTIONS)) < 0.8
    allow[np.arange(N_CELLS), rng.integers(0, N_ACTIONS, N_CELLS)] = True
    goal_of = np.where(np.arange(N_CELLS) < N_GOAL, np.arange(N_CELLS), -1)
    fail = (np.arange(N_CELLS) >= N_GOAL) & (np.arange(N_CELLS) < N_GOAL + N_FAIL)
    return nxt, allow, goal_of, fail, ordinary


@pytree_dataclass
class GraphTask:
    """The graph as a decision task (jaxbasin.tasks.contract): the state is (node, status)."""

    nxt: jnp.ndarray
    allow: jnp.ndarray
    goal_of: jnp.ndarray
    fail: jnp.ndarray
    starts: jnp.ndarray
    n_cells: int = static_field(N_CELLS)
    n_actions: int = static_field(N_ACTIONS)
    n_goal: int = static_field(N_GOAL)
    n_uniforms: int = static_field(1)

    def start(self, u):
        k = self.starts.shape[0]
        return (self.starts[jnp.minimum((u[0] * k).astype(jnp.int32), k - 1)],
                jnp.asarray(RUNNING, jnp.int32))

    def step(self, x, a):
        node, status = x
        x2 = self.nxt[node, a]
        new = jnp.where(self.goal_of[x2] >= 0, GOAL, jnp.where(self.fail[x2], FAIL, RUNNING))
        alive = status == RUNNING
        return jnp.where(alive, x2, node), jnp.where(alive, new, status).astype(jnp.int32)

    def status(self, x):
        return x[1]

    def cell(self, x):
        return x[0]

    def allowed(self, x):
        return self.allow[x[0]]

    def goal_cell(self, x):
        return self.goal_of[x[0]]


class GraphNumpy:
    """The same graph in plain NumPy/Python for the oracle (the same contract)."""

    n_cells, n_actions, n_goal, n_uniforms = N_CELLS, N_ACTIONS, N_GOAL, 1

    def __init__(self, nxt, allow, goal_of, fail, starts):
        self.nxt, self.allow_, self.goal_of, self.fail = nxt, allow, goal_of, fail
        self.starts = np.asarray(starts)

    def start(self, u):
        k = len(self.starts)
        return int(self.starts[min(int(np.float32(u[0]) * np.float32(k)), k - 1)]), RUNNING

    def step(self, x, a):
        node, status = x
        if status != RUNNING:
            return x
        x2 = int(self.nxt[node, a])
        return x2, GOAL if self.goal_of[x2] >= 0 else (FAIL if self.fail[x2] else RUNNING)

    def status(self, x):
        return x[1]

    def cell(self, x):
        return x[0]

    def allowed(self, x):
        return self.allow_[x[0]]

    def goal_cell(self, x):
        return int(self.goal_of[x[0]])


def tasks(starts, seed=0):
    nxt, allow, goal_of, fail, _ = make_graph(seed)
    jt = GraphTask(jnp.asarray(nxt, jnp.int32), jnp.asarray(allow), jnp.asarray(goal_of,
                   jnp.int32), jnp.asarray(fail), jnp.asarray(starts, jnp.int32))
    return jt, GraphNumpy(nxt, allow, goal_of, fail, starts)


def reachability(nxt, allow, goal_of, fail):
    """Exact least fixed point R(s, a) (bool (S, A, N)) by iteration to convergence."""
    r = np.zeros((N_CELLS, N_ACTIONS, N_GOAL), bool)
    while True:
        new = np.zeros_like(r)
        for s in range(N_CELLS):
            for a in range(N_ACTIONS):
                if not allow[s, a]:
                    continue
                s2 = nxt[s, a]
                if goal_of[s2] >= 0:
                    new[s, a, goal_of[s2]] = True
                elif not fail[s2]:
                    new[s, a] = r[s2].any(axis=0)
        if np.array_equal(new, r):
            return r
        r = new


def test_pick_allowed_matches_python():
    rng = np.random.default_rng(3)
    for _ in range(50):
        mask = rng.random(5) < 0.5
        u = np.float32(rng.random())
        allowed = np.flatnonzero(mask)
        want = -1 if len(allowed) == 0 else allowed[min(int(u * np.float32(len(allowed))),
                                                        len(allowed) - 1)]
        assert int(pick_allowed(jnp.asarray(mask), jnp.float32(u))) == want


def test_batch_one_equals_sequential_sets():
    _, _, _, _, ordinary = make_graph()
    jt, nt = tasks(ordinary)
    got = learn_mtable(jt, MConfig(horizon=6, batch=1), 300, seed=11).m
    want = sets_to_words(sequential_mtable(nt, 6, 11, 300), N_GOAL)
    assert got.shape == (N_CELLS, N_ACTIONS, 2)
    np.testing.assert_array_equal(got, want)
    assert int(np.asarray(bitset.popcount(got)).sum()) > 50  # the test learned something


def test_slot_batch_with_collisions_equals_literal_rule():
    # Two start cells, 64 slots, at most 3 actions: by pigeonhole at least 6 slots write one
    # (s, a) in the first step, and restarted slots keep colliding on the start cells.
    _, _, _, _, ordinary = make_graph()
    jt, nt = tasks(ordinary[:2])
    got = learn_mtable(jt, MConfig(horizon=6, batch=64), 256, seed=5).m
    want = sets_to_words(sequential_mtable(nt, 6, 5, 256, batch=64), N_GOAL)
    np.testing.assert_array_equal(got, want)
    # ... and the batch rule is really different from sequential reading here (else this
    # test would not exercise the stale-read part of the rule).
    seq = sets_to_words(sequential_mtable(nt, 6, 5, 256, batch=1), N_GOAL)
    assert not np.array_equal(seq, want)


def test_converges_to_exact_reachability_and_is_sound():
    nxt, allow, goal_of, fail, ordinary = make_graph()
    jt, _ = tasks(ordinary)
    want = reachability(nxt, allow, goal_of, fail)
    short = learn_mtable(jt, MConfig(horizon=8, batch=256), 256, seed=1).m
    bits_short = np.asarray(bitset.unpack(short, N_GOAL))
    assert not (bits_short & ~want).any()  # never a bit that no path justifies
    full = short
    for seed in range(2, 42):  # continue with fresh episodes (one compilation for all)
        full = learn_mtable(jt, MConfig(horizon=8, batch=256), 256, seed=seed, m=full).m
    bits = np.asarray(bitset.unpack(full, N_GOAL))
    np.testing.assert_array_equal(bits[ordinary], want[ordinary])
    assert want[ordinary].sum() > bits_short[ordinary].sum()  # the long run learned more
    w = want[ordinary]
    assert (w[..., :32].any(-1) & w[..., 32:].any(-1)).any()  # sets spanning both words


def test_config_and_shape_validation():
    with pytest.raises(ValueError, match="horizon"):
        MConfig(horizon=0)
    _, _, _, _, ordinary = make_graph()
    jt, _ = tasks(ordinary)
    with pytest.raises(ValueError, match="shape"):
        learn_mtable(jt, MConfig(batch=8), 8, m=np.zeros((3, 3, 2), np.uint32))
    assert init_mtable(jt).shape == (N_CELLS, N_ACTIONS, 2)


def test_contract_is_checked_at_the_boundary():
    _, _, _, _, ordinary = make_graph()
    jt, _ = tasks(ordinary)

    class NoGoalCell:  # the Q engine's contract without the M engine's goal_cell
        n_actions, n_cells, n_uniforms, n_goal, allowed = N_ACTIONS, N_CELLS, 1, N_GOAL, None
        start, step, status, cell = jt.start, jt.step, jt.status, jt.cell

    with pytest.raises(ValueError, match="goal_cell"):
        learn_mtable(NoGoalCell(), MConfig(batch=8), 8)


def test_every_episode_is_learned_once_and_counted():
    # The slots run exactly the requested episodes (an ended slot restarts at once, idle
    # past the total), and the goal count is the oracle's.
    _, _, _, _, ordinary = make_graph()
    jt, nt = tasks(ordinary)
    res = learn_mtable(jt, MConfig(horizon=8, batch=32), 100, seed=3)
    assert res.episodes == 100 and res.steps >= 100 // 32
    m = sequential_mtable(nt, 8, 3, 100, batch=32)
    np.testing.assert_array_equal(res.m, sets_to_words(m, N_GOAL))
