"""Algorithms 6.1 / 6.2 on hand-made M-tables (answers worked out by hand) and on random
tables against a Python-set implementation of the same intent."""

import numpy as np
import pytest

from jaxbasin.basins import mbasin
from jaxbasin.basins.connectivity import (
    Subtask,
    check,
    check_cycle,
    check_one_round,
    check_sequence,
    simple_connectivity,
)
from jaxbasin.learn import bitset

LEVELS = 10


def ladder(loss: int, lowest_goal: int = 1):
    """A hand-made subtask on 10 height levels (state cells = goal cells = levels, one
    action): from level s the switch lands on level s - loss, which counts as a goal only
    from ``lowest_goal`` up. The goal-cell map is the identity."""
    bits = np.zeros((LEVELS, 1, LEVELS), bool)
    for s in range(LEVELS):
        g = s - loss
        if lowest_goal <= g < LEVELS:
            bits[s, 0, g] = True
    return Subtask(bitset.np_pack(bits), LEVELS)


IDENTITY = np.arange(LEVELS)


def levels_of(mask):
    return set(np.flatnonzero(mask).tolist())


def test_single_connections_possible_but_lossy_cycle_is_not():
    subs = [ladder(1), ladder(1), ladder(1)]
    # Every single connection (a two-subtask sequence) is possible ...
    for a, b in [(0, 1), (1, 2), (2, 0)]:
        r = check_sequence([subs[a], subs[b]], [IDENTITY])
        assert r.possible
        assert levels_of(r.goal_red[0]) == set(range(2, 9))  # G = 1..8 loses level 1
    # ... but not Def. 6.1 (G_n = 1..8 is not inside P(G_{n+1}) = 2..9),
    assert simple_connectivity(subs, [IDENTITY] * 3, cyclic=True) == [False] * 3
    # and round the cycle every connection loses a level: by hand, pass 1 leaves
    # {2..8}, {3..8}, {4..8} (n = 2, 1, 0), pass 2 {5..8}, {6..8}, {7..8}, pass 3 {8} at
    # n = 2 and the empty set at n = 1.
    r = check_cycle(subs, [IDENTITY] * 3)
    assert r.possible is False and r.passes == 3 and r.empty_at == 1
    assert all(not g.any() for g in r.goal_red) and all(not b.any() for b in r.basin_red)
    # The unreduced basins are what one subtask alone can do: levels 2..9.
    assert levels_of(r.basin[0]) == set(range(2, 10))


def test_lossy_chain_runs_out_after_eight_connections():
    # Backwards from the last subtask: G^red_{N-1-k} = {1 + k .. 8}, empty once k = 8.
    r = check_sequence([ladder(1)] * 8, [IDENTITY] * 7)
    assert r.possible
    assert [levels_of(g) for g in r.goal_red] == [set(range(8 - n, 9)) for n in range(8)]
    # Reduced basin of subtask n: levels one above its reduced goal.
    assert levels_of(r.basin_red[0]) == {9}
    r = check_sequence([ladder(1)] * 9, [IDENTITY] * 8)
    assert r.possible is False and r.empty_at == 0


def test_conserving_cycle_and_one_reduction_pass():
    subs = [ladder(0)] * 3
    r = check_cycle(subs, [IDENTITY] * 3)
    assert r.possible and r.passes == 1  # nothing changes in the first pass
    assert simple_connectivity(subs, [IDENTITY] * 3, cyclic=True) == [True] * 3
    # Subtask 0 only reaches levels >= 5: pass 1 cuts the others to 5..9, pass 2 confirms.
    subs = [ladder(0, lowest_goal=5), ladder(0), ladder(0)]
    r = check(subs, [IDENTITY] * 3, cyclic=True)
    assert r.possible and r.passes == 2
    assert [levels_of(g) for g in r.goal_red] == [set(range(5, 10))] * 3
    assert [levels_of(b) for b in r.basin_red] == [set(range(5, 10))] * 3
    # An explicit bound too small to decide gives None, not a verdict.
    r = check_cycle([ladder(1)] * 3, [IDENTITY] * 3, max_passes=1)
    assert r.possible is None and r.passes == 1


# ---- random tables against a set-based implementation of the same intent ----------------


def random_subtask(rng, n_cells, n_actions, n_goal, density):
    bits = rng.random((n_cells, n_actions, n_goal)) < density
    return Subtask(bitset.np_pack(bits), n_goal), bits


def set_oracle(tables, maps, cyclic):
    """The intent of Alg. 6.1 / 6.2 in Python sets; returns (possible, passes, red sets)."""
    n = len(tables)
    goals = [{g for g in range(t.shape[2]) if t[:, :, g].any()} for t in tables]

    def basin(k, region):
        t = tables[k]
        return {s for s in range(t.shape[0]) for a in range(t.shape[1])
                if region & set(np.flatnonzero(t[s, a]).tolist())}

    def pull(k, region_next):
        b = basin((k + 1) % n, region_next)
        return {g for g in range(tables[k].shape[2]) if maps[k][g] >= 0 and maps[k][g] in b}

    red = [set(g) for g in goals]
    if not cyclic:
        for k in range(n - 2, -1, -1):
            red[k] &= pull(k, red[k + 1])
            if not red[k]:
                return False, 1, None
        return bool(red[-1]), 1, red
    passes = 0
    while True:
        passes += 1
        before = [set(r) for r in red]
        for k in range(n - 1, -1, -1):
            red[k] &= pull(k, red[(k + 1) % n])
            if not red[k]:
                return False, passes, None
        if red == before:
            return True, passes, red


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("cyclic", [False, True])
def test_random_tables_match_set_oracle(seed, cyclic):
    rng = np.random.default_rng(seed)
    n_sub = 3
    # Fixed shapes (one jit compilation for all seeds), multi-word goal sets, 1..3 actions.
    shapes = [(37, 2, 40), (25, 3, 66), (44, 1, 33)]
    density = [0.01, 0.03, 0.08][seed % 3]
    made = [random_subtask(rng, *s, density) for s in shapes]
    subs, tables = [m[0] for m in made], [m[1] for m in made]
    n_maps = n_sub if cyclic else n_sub - 1
    maps = []
    for k in range(n_maps):
        nxt_cells = shapes[(k + 1) % n_sub][0]
        mp = rng.integers(0, nxt_cells, size=shapes[k][2])
        mp[rng.random(shapes[k][2]) < 0.2] = -1  # goal cells with no state in the next task
        maps.append(mp)
    possible, passes, red = set_oracle(tables, maps, cyclic)
    r = check(subs, maps, cyclic=cyclic)
    assert r.possible == possible
    assert r.passes == passes
    if possible:
        assert [levels_of(g) for g in r.goal_red] == red
        for k in range(n_sub):  # B^red from the sets, cell by cell
            want = np.array([any(tables[k][s, a][sorted(red[k])].any()
                                 for a in range(tables[k].shape[1]))
                             for s in range(tables[k].shape[0])])
            np.testing.assert_array_equal(r.basin_red[k], want)


def test_mbasin_against_loops():
    rng = np.random.default_rng(9)
    sub, bits = random_subtask(rng, 30, 4, 50, 0.05)
    region = rng.random(50) < 0.3
    b = np.asarray(mbasin.basin(sub.m, mbasin.region_from_mask(region)))
    want = np.array([(bits[s] & region).any() for s in range(30)])
    np.testing.assert_array_equal(b, want)
    assert mbasin.mtable_basin_size(sub.m, mbasin.region_from_mask(region)) == want.sum()
    entry = np.arange(30) < 10
    region_m = mbasin.region_from_mask(region)
    assert mbasin.mtable_basin_size(sub.m, region_m, entry) == want[:10].sum()
    np.testing.assert_array_equal(np.asarray(bitset.unpack(mbasin.reached_goals(sub.m), 50)),
                                  bits.any(axis=(0, 1)))
    assert mbasin.region_size(mbasin.full_region(50)) == 50


def test_input_validation():
    with pytest.raises(ValueError, match="maps"):
        check_sequence([ladder(1)] * 3, [IDENTITY])
    with pytest.raises(ValueError, match="shape"):
        check_sequence([ladder(1)] * 2, [np.arange(3)])
    with pytest.raises(ValueError, match="outside"):
        check_sequence([ladder(1)] * 2, [IDENTITY + 5])
    with pytest.raises(ValueError, match="words"):
        Subtask(np.zeros((3, 1, 2), np.uint32), 10)


def test_one_round_sets_of_a_climbing_cycle_by_hand():
    # Each subtask lands one level up (loss -1): round the cycle of three the level climbs
    # by 3 and leaves the 10 levels, so Alg. 6.2 empties the sets ...
    subs = [ladder(-1)] * 3
    assert check_cycle(subs, [IDENTITY] * 3).possible is False
    # ... but one round can be made: from goal level g of subtask n the next three subtasks
    # land on g + 1, g + 2, g + 3, a goal (< 10) for g <= 6; G = levels 1..9.
    r = check_one_round(subs, [IDENTITY] * 3)
    assert r.possible is True and r.passes == 1
    assert [levels_of(g) for g in r.goal_red] == [set(range(1, 7))] * 3
    assert [levels_of(b) for b in r.basin_red] == [set(range(0, 6))] * 3
    # Levels +1, +1, +5 (seven a round): from goal g of subtask 0 the round lands on g + 1,
    # g + 6, g + 7 (<= 9: g <= 2), likewise from subtask 1; subtask 2's goals are 5..9
    # (s + 5 for s <= 4), and from those the round lands on g + 7 > 9: empty in the window
    # although the others are not.
    r = check_one_round([ladder(-1), ladder(-1), ladder(-5)], [IDENTITY] * 3)
    assert r.possible is True
    assert [levels_of(g) for g in r.goal_red] == [{1, 2}, {1, 2}, set()]


@pytest.mark.parametrize("seed", range(4))
def test_one_round_matches_unrolled_set_oracle(seed):
    rng = np.random.default_rng(100 + seed)
    shapes = [(37, 2, 40), (25, 3, 66), (44, 1, 33)]
    made = [random_subtask(rng, *s, 0.05) for s in shapes]
    subs, tables = [m[0] for m in made], [m[1] for m in made]
    maps = [rng.integers(0, shapes[(k + 1) % 3][0], size=shapes[k][2]) for k in range(3)]
    r = check_one_round(subs, maps)
    for n in range(3):
        order = [(n + k) % 3 for k in range(4)]
        ok, _, red = set_oracle([tables[k] for k in order], [maps[k] for k in order[:3]],
                                False)
        assert levels_of(r.goal_red[n]) == (red[0] if ok else set())
