"""Transition tables (jaxbasin.transitions): sampling against direct simulation, CSR against
the raw keys, backward reachability and the point read-out against plain sequential Python
oracles, the bracket around the analytic cubic basin, M-tables against M-learning and an
exact reachability fixed point, a stored table's query time and the CLI.

Compiled shapes are shared: every cubic table is the 12 x 12 grid with K = 4 and hold 40
(the CLI's table too) except the refinement's 24 x 24 one."""

import json
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.basins.basin import cells_at, compare_masks
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.learn import bitset
from jaxbasin.learn.mtable import MConfig, learn_mtable
from jaxbasin.systems.cubic.problem import cubic_setup
from jaxbasin.transitions import (
    Goal,
    GridCells,
    basins,
    build_table,
    mtable_fixed_point,
    point_basins,
    point_keys,
)
from jaxbasin.transitions.io import load_table, save_table
from jaxbasin.transitions.reach import backward_reach, reach_policy
from jaxbasin.transitions.table import N_CODES, bitset_rows, compress, sample_keys

GRID, K, HOLD = (12, 12), 4, 40


@pytest.fixture(scope="module")
def cubic():
    setup = cubic_setup(passive=False, counts=GRID)
    return setup, build_table(setup.task, samples=K, hold=HOLD)


def _member(table, k, inside, terminal, out):
    s = table.n_cells
    if k < s:
        return k in inside
    if k < 2 * s:
        return {"clip": (k - s) in inside, "fail": False, "goal": True}[out]
    return bool(terminal[k - 2 * s])


def _oracle(table, goal_cells, terminal, mode, horizon, out):
    """Sequential reference: per cell, per action, per stored key, Python sets."""
    s = table.n_cells
    inside = set(np.flatnonzero(goal_cells).tolist())
    steps = s + 1 if horizon is None else horizon
    for _ in range(steps):
        new = set(inside)
        for c in range(s):
            for a in range(table.n_actions):
                ok = [_member(table, k, inside, terminal, out) for k in table.successors(c, a)]
                if (any(ok) if mode == "optimistic" else all(ok)):
                    new.add(c)
        if new == inside:
            break
        inside = new
    mask = np.zeros(s, bool)
    mask[list(inside)] = True
    return mask


_step = jax.jit(lambda task, st, a: task.step(st, a))
_cell = jax.jit(lambda task, st: task.cell(st))


def _resimulate(task, x, a, hold):
    """The key of one held decision from point x, in a plain Python loop of jitted steps."""
    st = task.at(jnp.asarray(x, jnp.float32))
    first = int(_cell(task, st))
    for _ in range(hold):
        st = _step(task, st, jnp.int32(a))
        if int(st.status) != RUNNING or int(_cell(task, st)) != first:
            break
    s, status, c = task.n_cells, int(st.status), int(_cell(task, st))
    if status == RUNNING:
        return c
    return 2 * s + N_CODES + c if status == GOAL else 2 * s + status


def test_keys_match_direct_simulation(cubic):
    setup, table = cubic
    task = setup.task
    cells = GridCells(task)
    raw = sample_keys(task, cells, K, 0, hold=HOLD)
    # CSR holds exactly the raw keys with their counts
    for c in (0, 37, 100, 143):
        for a in range(task.n_actions):
            u, n = np.unique(raw[c, a], return_counts=True)
            assert table.successors(c, a) == dict(zip(u.tolist(), n.tolist(), strict=True))
    # one sample re-simulated step by step (its own point and loop)
    from jaxbasin.learn.rng import stream_uniform
    c, a, k = 77, 4, 3
    u = np.asarray(stream_uniform(jnp.uint32(0), jnp.asarray([c]), jnp.arange(2 * K)[None]))
    lo, hi = (np.asarray(v) for v in cells.box(jnp.int32(c)))
    assert raw[c, a, k] == _resimulate(task, lo + u[0, 2 * k: 2 * k + 2] * (hi - lo), a, HOLD)
    # the read-out's exact first decisions, re-simulated the same way
    keys = point_keys(task, cells, setup.slice_states, HOLD)
    assert keys.shape == (len(setup.slice_states), task.n_actions)
    for p, a in ((0, 0), (301, 2), (575, 4)):
        assert keys[p, a] == _resimulate(task, setup.slice_states[p], a, HOLD)


def test_compress_and_bitsets_roundtrip():
    rng = np.random.default_rng(0)
    raw = rng.integers(0, 2 * 5 + N_CODES + 5, size=(5, 3, 7)).astype(np.int32)
    t = compress(raw, 5, 5, 7)
    bits = bitset_rows(t)
    for r in range(15):
        want = np.zeros(t.n_keys, bool)
        want[raw.reshape(15, 7)[r]] = True
        got = np.asarray(bitset.unpack(jnp.asarray(bits[r]), t.n_keys))
        np.testing.assert_array_equal(got, want)
    assert int(t.counts.sum()) == raw.size


@pytest.mark.parametrize("horizon,out", [(None, "clip"), (3, "fail"), (None, "goal")])
def test_reach_and_point_readout_match_sequential_oracle(cubic, horizon, out):
    setup, table = cubic
    rng = np.random.default_rng(1)
    keys = rng.integers(0, table.n_keys, size=(40, table.n_actions))
    own = rng.integers(0, table.n_cells, size=40)
    for goal in (Goal(), Goal(rng.random(table.n_cells) < 0.05, (FAIL,), name="mixed")):
        term = goal.terminal_members(table)
        pts = point_basins(table, keys, goal, horizon, own, out, out)
        for mode in ("optimistic", "pessimistic"):
            got, _ = backward_reach(table, goal, mode, horizon, out)
            want = _oracle(table, goal.cell_mask(table), term, mode, horizon, out)
            np.testing.assert_array_equal(got, want)
            # a point: its cell in the goal, or some exact successor in the goal or in
            # the cells' basin one decision shorter
            rest = _oracle(table, goal.cell_mask(table), term, mode,
                           None if horizon is None else horizon - 1, out)
            inside = set(np.flatnonzero(rest).tolist())
            gcells = goal.cell_mask(table)
            want_p = [bool(gcells[own[p]]) or any(_member(table, int(k), inside, term, out)
                                                  for k in keys[p]) for p in range(40)]
            np.testing.assert_array_equal(getattr(pts, mode), want_p)


def test_reach_policy_leads_every_sample_down_a_level(cubic):
    """Each pessimistic cell's action takes every stored successor into the goal or a cell
    of a lower level, and the levels are the basin's (checked row by row in Python)."""
    _, table = cubic
    goal = Goal()
    level, action = reach_policy(table, goal, "pessimistic")
    basin, _ = backward_reach(table, goal, "pessimistic")
    np.testing.assert_array_equal(level >= 0, basin)
    term = goal.terminal_members(table)
    s = table.n_cells
    assert (level >= 1).sum() > 10
    for c in np.flatnonzero(level >= 1):
        for k in table.successors(int(c), int(action[c])):
            assert (k < s and 0 <= level[k] < level[c]) or (k >= 2 * s and term[k - 2 * s])
    assert (action[level < 1] == -1).all()


def test_cubic_bracket_and_refinement(cubic):
    """Pessimistic inside, optimistic around the closed-form basin, for the cell and the
    point read-outs, and the gap (slice points in the optimistic basin only) shrinks on the
    finer grid."""
    gaps = []
    for counts in (GRID, (2 * GRID[0], 2 * GRID[1])):
        setup = cubic_setup(passive=False, counts=counts)
        table = cubic[1] if counts == GRID else build_table(setup.task, samples=K, hold=HOLD)
        b = basins(table)
        cells = cells_at(setup.task, setup.slice_states)
        ref = setup.reference.ravel()
        opt = compare_masks(b.optimistic[cells], ref)
        pes = compare_masks(b.pessimistic[cells], ref)
        assert pes.precision == 1.0 and opt.recall == 1.0
        assert np.all(b.pessimistic <= b.optimistic)
        assert pes.recall > 0.3  # the lower estimate has content
        gaps.append(np.mean(b.optimistic[cells] & ~b.pessimistic[cells]))
        if counts == GRID:
            keys = point_keys(setup.task, GridCells(setup.task), setup.slice_states, HOLD)
            pb = point_basins(table, keys, point_cells=cells)
            assert compare_masks(pb.pessimistic, ref).precision == 1.0
            assert compare_masks(pb.optimistic, ref).recall == 1.0
            assert compare_masks(pb.pessimistic, ref).recall >= pes.recall
    assert gaps[1] < gaps[0]


def test_stored_table_answers_a_new_goal_fast(cubic, tmp_path):
    setup, table = cubic
    save_table(tmp_path, table, {"horizon": None})
    t2, settings, _, graph = load_table(tmp_path)
    assert settings == {"horizon": None}
    box = (np.abs(setup.task.grid.centres() - [0.0, 1.0]) < 0.4).all(axis=1)
    t0 = time.perf_counter()
    res = basins(t2, Goal(box, (), name="box"), graph=graph)
    assert time.perf_counter() - t0 < 0.5
    ref = basins(table, Goal(box, (), name="box"))
    np.testing.assert_array_equal(res.optimistic, ref.optimistic)
    np.testing.assert_array_equal(res.pessimistic, ref.pessimistic)
    assert res.optimistic[box].all() and res.pessimistic[box].all()


# --- M-tables: a graph whose cells are not Markov states -------------------------------
S_M, A_M, GOALS_M, FAILS_M = 30, 3, 6, 3


def _split_graph(seed=2):
    """Cells 0..5 goal cells, 6..8 sinks, the rest ordinary; the successor of (cell, a)
    depends on which half of the cell the state is in, so a cell has up to two successors
    per action (what sampling and M-learning must both find)."""
    rng = np.random.default_rng(seed)
    ordinary = np.arange(GOALS_M + FAILS_M, S_M)
    nxt = np.where(rng.random((S_M, A_M, 2)) < 0.7, rng.choice(ordinary, (S_M, A_M, 2)),
                   rng.integers(0, S_M, (S_M, A_M, 2)))
    allow = rng.random((S_M, A_M)) < 0.8
    allow[np.arange(S_M), rng.integers(0, A_M, S_M)] = True
    goal_of = np.where(np.arange(S_M) < GOALS_M, np.arange(S_M), -1)
    fail = (np.arange(S_M) >= GOALS_M) & (np.arange(S_M) < GOALS_M + FAILS_M)
    return nxt, allow, goal_of, fail, ordinary


@pytree_dataclass
class SplitGraphTask:
    """The state is (x, status), x in [0, S): cell floor(x); a move goes to
    nxt[cell, a, x's half] at a position that depends on x and a."""

    nxt: jnp.ndarray
    allow: jnp.ndarray
    goal_of: jnp.ndarray
    fail: jnp.ndarray
    starts: jnp.ndarray
    n_cells: int = static_field(S_M)
    n_actions: int = static_field(A_M)
    n_goal: int = static_field(GOALS_M)
    n_uniforms: int = static_field(2)

    def start(self, u):
        k = self.starts.shape[0]
        c = self.starts[jnp.minimum((u[0] * k).astype(jnp.int32), k - 1)]
        return c + jnp.minimum(u[1], 0.999), jnp.asarray(RUNNING, jnp.int32)

    def step(self, state, a):
        x, status = state
        c = self.cell(state)
        c2 = self.nxt[c, a, ((x - c) >= 0.5).astype(jnp.int32)]
        frac = jnp.mod(x * 3.7 + 0.31 * a, 1.0)
        new = jnp.where(self.goal_of[c2] >= 0, GOAL, jnp.where(self.fail[c2], FAIL, RUNNING))
        alive = status == RUNNING
        return (jnp.where(alive, c2 + jnp.minimum(frac, 0.999), x),
                jnp.where(alive, new, status).astype(jnp.int32))

    def status(self, state):
        return state[1]

    def cell(self, state):
        return jnp.clip(jnp.floor(state[0]).astype(jnp.int32), 0, S_M - 1)

    def allowed(self, state):
        return self.allow[self.cell(state)]

    def goal_cell(self, state):
        return jnp.maximum(self.goal_of[self.cell(state)], 0)


@pytree_dataclass
class SplitCells:
    """Cell geometry of ``SplitGraphTask``: x uniform in [cell, cell + 1)."""

    @property
    def n_uniforms(self):
        return 1

    def state(self, cell, u):
        return cell + jnp.minimum(u[0], 0.999), jnp.asarray(RUNNING, jnp.int32)

    def outside(self, state):
        return jnp.asarray(False)


def _exact_mtable(nxt, allow, goal_of, fail):
    """Least fixed point (S, A, N) bool over the true successors (both halves), plain
    loops."""
    m = np.zeros((S_M, A_M, GOALS_M), bool)
    while True:
        new = np.zeros_like(m)
        for s in range(S_M):
            for a in range(A_M):
                if not allow[s, a]:
                    continue
                for s2 in set(nxt[s, a].tolist()):
                    if goal_of[s2] >= 0:
                        new[s, a, goal_of[s2]] = True
                    elif not fail[s2]:
                        new[s, a] |= m[s2].any(axis=0)
        if np.array_equal(new, m):
            return m
        m = new


def _unpack_words(words):
    """Bits (..., 32 W) of packed words (..., W): bit i of word w is goal cell 32 w + i."""
    words = np.asarray(words, np.uint32)
    bits = (words[..., None] >> np.arange(32, dtype=np.uint32)) & 1
    return bits.reshape(words.shape[:-1] + (-1,)).astype(bool)


def test_mtable_fixed_point_equals_m_learning_and_exact_reachability():
    """The fixed point of a 16-sample table equals the exact fixed point over the true
    successors and M-learning's table after 2^13 one-decision episodes from every ordinary
    cell (about 90 per cell and action: converged, checked against the exact table)."""
    nxt, allow, goal_of, fail, ordinary = _split_graph()
    task = SplitGraphTask(jnp.asarray(nxt, jnp.int32), jnp.asarray(allow),
                          jnp.asarray(goal_of, jnp.int32), jnp.asarray(fail),
                          jnp.asarray(ordinary, jnp.int32))
    exact = _exact_mtable(nxt, allow, goal_of, fail)
    fixed, _ = mtable_fixed_point(build_table(task, SplitCells(), samples=16))
    np.testing.assert_array_equal(_unpack_words(fixed)[..., :GOALS_M], exact)
    learned = np.asarray(learn_mtable(task, MConfig(batch=256), 1 << 13, seed=0).m)
    np.testing.assert_array_equal(fixed[ordinary], learned[ordinary])
    assert exact[ordinary].any() and not exact[ordinary].all()  # the check has content


def test_cli_transitions_and_basin(cubic, tmp_path):
    from jaxbasin.cli.main import main

    out = tmp_path / "table"
    assert main(["transitions", "cubic", "--grid", ",".join(map(str, GRID)), "--samples",
                 str(K), "--out", str(out), "--json"]) == 0
    t2, _, readout, _ = load_table(out)
    np.testing.assert_array_equal(t2.keys, cubic[1].keys)  # the same table as the API's
    assert main(["basin", "--from", str(out), "--json", "--out", str(tmp_path / "b")]) == 0
    z = np.load(tmp_path / "b" / "basin.npz")
    assert z["mask"].shape == z["lower"].shape == (2 * GRID[0], 2 * GRID[1])
    want = point_basins(t2, readout["point_keys"], point_cells=readout["slice_cells"])
    np.testing.assert_array_equal(z["lower"].ravel(), want.pessimistic)
    np.testing.assert_array_equal(z["mask"].ravel(), want.optimistic)
    assert not (z["lower"] & ~z["mask"]).any()
    assert (tmp_path / "b" / "basin.png").is_file()
    assert main(["basin", "--from", str(out), "--goal", "box:9:9,0:0"]) == 2
    assert main(["basin", "--from", str(tmp_path / "none")]) == 2
    settings = json.loads((out / "settings.json").read_text())
    assert settings["samples"] == K and settings["hold"] == HOLD


def test_cli_multi_surface_ball(tmp_path):
    """``transitions multi-surface-ball`` stores a subtask's table and its M-table; the
    table's optimistic basin of GOAL (backward reachability) and the cells whose M-table
    rows are not empty (the fixed point of M-learning's update) are two algorithms for the
    same set, and the connect verdict is drawn from the stored M-tables."""
    from jaxbasin.cli.main import main

    out = tmp_path / "ball"
    assert main(["transitions", "multi-surface-ball", "--grid", "32", "--samples", "8",
                 "--sequence", "2,3", "--out", str(out)]) == 0
    table, settings, _, graph = load_table(out / "M2-3")
    assert settings["height_cells"] == 32 and table.n_cells == 3 * 32
    m = np.load(out / "mtables.npz")["M2-3"]
    nonempty = _unpack_words(m).any(axis=(1, 2))
    b = basins(table, graph=graph)
    np.testing.assert_array_equal(b.optimistic, nonempty)
    assert 0 < nonempty.sum() < table.n_cells
    assert json.loads((out / "settings.json").read_text())["verdict"] in (
        "possible", "impossible", "undecided")
    assert main(["basin", "--from", str(out / "M2-3")]) == 0


def test_cli_transitions_of_the_default_table_plan(tmp_path):
    """A Q problem with the default plan (``LEARNING_TABLE_PLAN``: its learning task, one
    decision, the fixed point) through the CLI, and ``table_setup`` refusing a plan that
    builds no single grid table."""
    from jaxbasin.cli.main import main
    from jaxbasin.problems.transitions import table_setup

    out = tmp_path / "grid"
    assert main(["transitions", "gridworld", "--samples", "1", "--out", str(out)]) == 0
    settings = json.loads((out / "settings.json").read_text())
    assert settings["system"] == "gridworld" and settings["hold"] == 1
    assert settings["horizon"] is None and settings["outer"] is None
    assert main(["basin", "--from", str(out), "--json"]) == 0
    with pytest.raises(ValueError, match="not a TablePlan"):
        table_setup("multi-surface-ball")
