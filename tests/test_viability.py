"""vibly's kernel conventions (jaxbasin.transitions.viability) on small hand-made cases and
against a plain sequential transcription of vibly's algorithm written here (digitize, the
enclosing grid points with the out-of-range ones dropped, ndenumerate sweeps until S_V
stops changing); the batched grid map against a Python loop; the cell-table kernel
against a set-based fixed point. No system is involved."""

import itertools

import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.transitions.table import N_CODES, compress
from jaxbasin.transitions.viability import (
    Conventions,
    GridMap,
    bracket_points,
    grid_map,
    successor_bins,
    viability_kernel,
    viable_cells,
)


def _gmap(states, actions, s_next, failed):
    states = tuple(np.asarray(g, float) for g in states)
    actions = tuple(np.asarray(g, float) for g in actions)
    return GridMap(states, actions, np.asarray(s_next, float), np.asarray(failed, bool))


def _sequential_vibly(states, s_next, failed, start, exact_hit):
    """vibly's compute_Q_map binning + compute_QV, one pair at a time (1-D action axis)."""
    n = tuple(g.size for g in states)
    n_a = failed.shape[-1]
    q_map = np.zeros(failed.shape, int)
    on_grid = np.zeros(failed.shape, bool)
    for qdx in np.ndindex(failed.shape):
        if failed[qdx]:
            continue
        s = s_next[qdx]
        if exact_hit and all(s[k] in states[k] for k in range(len(n))):
            on_grid[qdx] = True
            q_map[qdx] = np.ravel_multi_index(
                [int(np.argmin(np.abs(states[k] - s[k]))) for k in range(len(n))], n)
        else:
            q_map[qdx] = np.ravel_multi_index(
                [int(np.digitize(s[k], states[k])) for k in range(len(n))],
                tuple(m + 1 for m in n))
    q_v = ~failed if start == "not_failed" else q_map.astype(bool)
    q_v = q_v.copy()

    def outside(qdx, s_v):
        if on_grid[qdx]:
            return not s_v[np.unravel_index(q_map[qdx], n)]
        b = np.unravel_index(q_map[qdx], tuple(m + 1 for m in n))
        pts = [c for c in itertools.product(*[(x - 1, x) for x in b])
               if all(0 <= c[k] < n[k] for k in range(len(n)))]
        return not pts or any(not s_v[c] for c in pts)

    s_v = q_v.any(axis=-1)
    s_old = np.zeros_like(s_v)
    while not np.array_equal(s_v, s_old):
        for qdx, viable in np.ndenumerate(q_v):
            if viable and outside(qdx, s_v):
                q_v[qdx] = False
        s_old, s_v = s_v, q_v.any(axis=-1)
    assert q_v.shape[-1] == n_a
    return q_map, q_v, s_v


def test_bins_count_the_grid_points_at_or_below():
    grid = (np.array([0.0, 0.5, 1.0]),)
    s = np.array([[-0.1], [0.0], [0.2], [0.5], [0.99], [1.0], [7.0]])
    assert successor_bins(s, grid)[:, 0].tolist() == [0, 1, 1, 2, 2, 3, 3]


def test_bracketing_points_clamp_edge_bins_and_cover_the_corners():
    grid = (np.arange(3.0), np.arange(4.0))
    pts = bracket_points(np.array([[1, 2], [0, 0], [3, 4], [0, 2]]), grid)
    as_sets = [set(np.unravel_index(p, (3, 4))[0].tolist()) for p in pts]  # rows only
    assert as_sets[0] == {0, 1}
    full = [{tuple(int(v) for v in np.unravel_index(p, (3, 4))) for p in row} for row in pts]
    assert full[0] == {(0, 1), (0, 2), (1, 1), (1, 2)}  # vibly's unit-test case
    assert full[1] == {(0, 0)}  # below both first points: the corner alone
    assert full[2] == {(2, 3)}  # beyond both last points
    assert full[3] == {(0, 1), (0, 2)}


def test_the_unit_case_of_vibly_all_states_viable():
    # states 0, 1, 2; actions -1, +1; s' = s + a, failing outside [0, 2]
    states, actions = (np.array([0.0, 1.0, 2.0]),), (np.array([-1.0, 1.0]),)
    s = states[0][:, None] + actions[0][None, :]
    gm = _gmap(states, actions, s[..., None], (s < 0) | (s > 2))
    k = viability_kernel(gm)
    assert k.kernel.tolist() == [True, True, True]
    assert k.Q_F.tolist() == [[True, False], [False, False], [False, True]]
    assert k.measure.tolist() == [0.5, 1.0, 0.5]
    # the successor 1.0 of (0, +1) is in bin 2, between grid points 1 and 2
    assert k.Q_map[0, 1] == 2


def test_a_sinking_chain_drops_out_from_the_bottom():
    # every state sinks by half a grid step; the bottom one fails: nothing is viable,
    # and it takes one sweep per grid point to find out
    states, actions = (np.arange(5.0),), (np.array([0.0]),)
    s = states[0][:, None] - 0.5
    gm = _gmap(states, actions, s[..., None], s < 0)
    k = viability_kernel(gm)
    assert not k.kernel.any()
    assert k.iterations == 5
    # rising instead: all viable except the top, whose successor lies beyond the grid ...
    up = _gmap(states, actions, (states[0][:, None] + 0.5)[..., None], np.zeros((5, 1)))
    assert viability_kernel(up).kernel.all()  # ... which vibly's clamped edge bin allows
    ours = viability_kernel(up, Conventions(outside="fail")).kernel
    assert ours.tolist() == [False] * 5  # with ours it fails, and so does the chain below


def test_exact_hits_are_judged_by_their_grid_point_alone():
    # state 1 stays exactly at 1 (on the grid): with the rule it needs only itself, without
    # it bin 2 needs points 1 and 2, and 2 fails
    states, actions = (np.array([0.0, 1.0, 2.0]),), (np.array([0.0]),)
    s = np.array([[[-1.0]], [[1.0]], [[3.0]]])
    failed = np.array([[True], [False], [True]])
    gm = _gmap(states, actions, s, failed)
    assert viability_kernel(gm, Conventions(exact_hit=True)).kernel.tolist() == \
        [False, True, False]
    assert viability_kernel(gm).kernel.tolist() == [False, False, False]
    near = viability_kernel(gm, Conventions(bins="nearest")).kernel
    assert near.tolist() == [False, True, False]


@pytest.mark.parametrize("dims,start,exact_hit", [(1, "not_failed", False),
                                                  (1, "nonzero_bin", False),
                                                  (1, "not_failed", True),
                                                  (2, "not_failed", False),
                                                  (2, "nonzero_bin", True)])
def test_kernel_equals_the_sequential_transcription_of_vibly(dims, start, exact_hit):
    rng = np.random.default_rng(dims * 10 + exact_hit)
    n = (9,) if dims == 1 else (6, 5)
    states = tuple(np.sort(rng.uniform(0, 1, m)) for m in n)
    n_a = 2
    shape = n + (n_a,)
    s_next = np.stack([rng.uniform(-0.1, 1.1, shape) for _ in range(dims)], axis=-1)
    # a mostly-viable map: small moves from each state (so the kernel is neither empty nor
    # full), some exact hits of grid points, some failures
    mesh = np.stack(np.meshgrid(*states, indexing="ij"), -1)[..., None, :]
    s_next = mesh + 0.4 * (s_next - 0.5)
    hits = rng.random(shape) < 0.2
    idx = [rng.integers(0, m, shape) for m in n]
    for k in range(dims):
        s_next[..., k] = np.where(hits, states[k][idx[k]], s_next[..., k])
    failed = rng.random(shape) < 0.45
    q_map, q_v, s_v = _sequential_vibly(states, s_next, failed, start, exact_hit)
    k = viability_kernel(_gmap(states, (np.arange(n_a, dtype=float),), s_next, failed),
                         Conventions(start=start, exact_hit=exact_hit))
    assert 0 < s_v.sum() < s_v.size
    np.testing.assert_array_equal(k.Q_map, q_map)
    np.testing.assert_array_equal(k.Q_V, q_v)
    np.testing.assert_array_equal(k.kernel, s_v)
    np.testing.assert_allclose(k.measure, q_v.mean(axis=-1))


def test_grid_map_is_the_pairwise_map_and_excludes_compilation():
    def transition(s, a):
        return jnp.stack([s[0] * a[0] + s[1], s[1]]), s[0] + a[0] > 1.5

    states = (np.linspace(0, 1, 4), np.array([0.0, 0.25]))
    actions = (np.linspace(0, 1, 3),)
    gm = grid_map(transition, states, actions, chunk=5)  # several chunks, one padded
    assert gm.s_next.shape == (4, 2, 3, 2) and gm.failed.shape == (4, 2, 3)
    for i, j, k in np.ndindex(4, 2, 3):
        s0, s1, a = states[0][i], states[1][j], actions[0][k]
        assert gm.s_next[i, j, k, 0] == pytest.approx(s0 * a + s1, abs=1e-15)
        assert gm.failed[i, j, k] == (s0 + a > 1.5)
    assert gm.compile_s > 0 and gm.map_s > 0 and gm.pairs == 24


def test_bad_conventions_and_grids_name_the_parameter():
    with pytest.raises(ValueError, match="outside must be one of"):
        Conventions(outside="wrap")
    with pytest.raises(ValueError, match="start must be one of"):
        Conventions(start="all")
    with pytest.raises(ValueError, match=r"states\[0\] must be"):
        grid_map(lambda s, a: (s, False), (np.array([0.0, 0.0]),), (np.array([0.0]),))


def _set_kernel(succ, mode):
    """Greatest K: cells with an action whose successors (cells, or -1 for a failure) are
    all / some in K (plain sets)."""
    k = set(range(len(succ)))
    while True:
        new = set()
        for c in k:
            for row in succ[c]:
                inside = [x in k for x in row]
                if (all(inside) if mode == "pessimistic" else any(inside)):
                    new.add(c)
                    break
        if new == k:
            return k
        k = new


@pytest.mark.parametrize("mode", ["pessimistic", "optimistic"])
def test_cell_table_kernel_equals_a_set_fixed_point(mode):
    rng = np.random.default_rng(3)
    s, a, samples = 12, 3, 4
    raw = rng.integers(0, s, (s, a, samples))
    fail = rng.random((s, a, samples)) < 0.12
    raw = np.where(fail, 2 * s + 2, raw)  # status FAIL
    table = compress(raw.astype(np.int32), s, 1, samples)
    succ = [[[int(x) if x < s else -1 for x in raw[c, b]] for b in range(a)]
            for c in range(s)]
    kernel, _ = viable_cells(table, mode)
    assert set(np.flatnonzero(kernel).tolist()) == _set_kernel(succ, mode)
    assert N_CODES == 8


def test_cell_table_keys_cells_outside_and_failures():
    # cells [0,1), [1,2), [2,3) of the grid 0, 1, 2, 3; s' = s + a moves every sample of a
    # cell into the same cell (a integer); below 0 fails, beyond 3 is outside the grid
    from jaxbasin.transitions.viability import cell_table

    def transition(s, a):
        return s + a, (s + a)[0] < 0

    table = cell_table(transition, (np.arange(4.0),), (np.array([-1.0, 0.0, 1.0]),),
                       samples=5)
    s, fail = 3, 2 * 3 + 2
    expected = {(0, 0): fail, (0, 1): 0, (0, 2): 1, (1, 0): 0, (1, 1): 1, (1, 2): 2,
                (2, 0): 1, (2, 1): 2, (2, 2): s + 2}
    for (c, a), key in expected.items():
        assert table.successors(c, a) == {key: 5}
    pes, _ = viable_cells(table, "pessimistic")
    assert pes.tolist() == [True, True, True]  # a = 0 stays put in every cell
