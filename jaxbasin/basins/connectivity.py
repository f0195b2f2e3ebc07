"""Connectivity of learned subtasks (thesis §6.1, Def. 6.1, Algorithms 6.1–6.2; docs/mtables.md).

A sequence of subtasks n = 0 .. N-1 is given by, per subtask, its M-table
``m[n]`` (n_cells_n, n_actions_n, W_n), its goal region ``goal[n]`` (a bitset over its N_n goal
cells; by default the goal cells the table reached at all) and a **goal-cell map**
``to_next[n]``: an int array (N_n,) giving, for each goal cell of subtask n, the state cell of
subtask n+1 in which the system is when it hands over there (-1: no state of n+1, never
connectable). For a cycle the last map leads back onto subtask 0. The rule that fills the
map is the experiment's (multi-surface ball: a post-switch apex at height cell c on surface j
*is* the entry state (surface j, height cell c, no apex waited) of the next subtask, on the
same height grid: identity on the height index).

Pulled back through the map, a basin of subtask n+1 becomes a set of goal cells of subtask n:

    P_n(R) = {g in goal cells of n : to_next[n][g] in B_{n+1}(R)}.

- Simple connectivity (Def. 6.1): G_n ⊆ P_n(G_{n+1}) for every connection.
- Algorithm 6.1 (acyclic): G^red_{N-1} = G_{N-1}; for n = N-2 down to 0,
  G^red_n = G_n ∩ P_n(G^red_{n+1}); an empty G^red_n makes the sequence impossible.
- Algorithm 6.2 (cyclic): start with G^red_n = G_n and repeat backward passes round the cycle,
  G^red_n <- G^red_n ∩ P_n(G^red_{n+1 mod N}) (each update is used at once by the next
  one), until a full pass changes nothing (possible) or a set empties (impossible).

Reduced basins: B^red_n = B_n(G^red_n).

- One round (``check_one_round``, for cycles whose answer lies partly outside the tables'
  window): G^1_n = the goal cells of n from which one full round n+1, ..., n+N (mod N) can
  be made, i.e. Alg. 6.1 on the unrolled chain (n, n+1, ..., n+N-1, n). It is not a verdict
  by itself: a round that can be made once can be made forever only for systems where a
  round never loses "height" and success is monotone in it (the multi-surface ball with a
  per-cycle height ratio >= 1, ``jaxbasin.systems.multi_surface_ball.problem``).

Deviations from the printed pseudo-code (it has loop-control slips; the intent, from the
text of §6.1.2, is implemented):

- Alg. 6.1 intersects G_n with B_{n+1}, the *unreduced* basin; the text says that reducing
  G_{n+1} shrinks B_{n+1} and that this affects earlier connections, so the reduced basin
  B_{n+1}(G^red_{n+1}) is used. Its loop also tests ``n <= 0`` before the emptiness of the
  set just computed (so an empty first set was reported "possible"), and with 1-based
  subtasks it computes a non-existent G_0 (and can print both verdicts): here the loop runs
  over the N-1 real connections and stops at the first empty set.
- Alg. 6.2's inner ``while ¬popout`` loop never ends at the first subtask and does not wrap
  round from subtask 1 to subtask N; it compares G^red_n with the *original* G_n (so once a
  set was reduced in some pass the "all connections unchanged" vector can never fill and
  the program runs into its bound K without a verdict); and reaching K prints nothing.
  Here a pass is one backward sweep n = N-1 .. 0 with the wrap-around successor, "changed"
  compares with the value before the pass, and the bound is ``max_passes``; by default
  ``1 + Σ_n |G_n|``, which always suffices because the sets only shrink and every pass that
  does not end the loop removes at least one goal cell. Stopping at the bound without a
  verdict gives ``possible = None``.

Sets are packed bitsets; the per-connection reduction is jit-compiled.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.basins import mbasin
from jaxbasin.learn import bitset


@dataclass(frozen=True)
class Subtask:
    """One learned subtask: table (n_cells, A, W), number of goal cells, goal region
    (bitset (W,), default: the goal cells reached in ``m``), and ``entry``: bool (n_cells,)
    mask of the cells where the subtask starts (basin sizes are counted there; default all)."""

    m: np.ndarray
    n_goal: int
    goal: np.ndarray | None = None
    entry: np.ndarray | None = None
    name: str = ""

    def __post_init__(self):
        m = np.asarray(self.m)
        if m.ndim != 3 or m.dtype != np.uint32:
            raise ValueError(f"M-table must be (n_cells, n_actions, n_words) uint32, got "
                             f"{m.shape} {m.dtype}")
        if m.shape[-1] != bitset.n_words(self.n_goal):
            raise ValueError(f"M-table has {m.shape[-1]} words per set, {self.n_goal} goal "
                             f"cells need {bitset.n_words(self.n_goal)}")

    @property
    def goal_region(self) -> jax.Array:
        if self.goal is not None:
            return jnp.asarray(self.goal, jnp.uint32)
        return mbasin.reached_goals(self.m)

    @property
    def n_cells(self) -> int:
        return int(np.shape(self.m)[0])


@dataclass
class ConnectivityResult:
    """possible: True / False (None: undecided within ``max_passes``); passes: backward
    passes made (1 for Alg. 6.1); goal / goal_red: per subtask G_n and G^red_n (bool over
    goal cells); basin / basin_red: B_n and B^red_n (bool over state cells); simple:
    per connection, whether Def. 6.1 holds unreduced; empty_at: the subtask whose reduced
    goal emptied (None if none)."""

    possible: bool | None
    passes: int
    goal: list
    goal_red: list
    basin: list
    basin_red: list
    simple: list
    empty_at: int | None = None


@jax.jit
def _pull_back(m_next, region_next, to_next):
    b = mbasin.basin(m_next, region_next)
    return jnp.where(to_next >= 0, b[jnp.maximum(to_next, 0)], False)


def pull_back(m_next, region_next, to_next, n_goal: int):
    """P_n(R): the goal cells of subtask n whose handover state lies in B_{n+1}(R), as a
    bitset over ``n_goal`` cells."""
    mask = _pull_back(jnp.asarray(m_next, jnp.uint32), jnp.asarray(region_next, jnp.uint32),
                      jnp.asarray(to_next, jnp.int32))
    return bitset.pack(mask[:n_goal])


def _check_inputs(subtasks: Sequence[Subtask], maps: Sequence, cyclic: bool):
    n = len(subtasks)
    if n < 1:
        raise ValueError("a sequence needs at least one subtask")
    need = n if cyclic else n - 1
    if len(maps) != need:
        raise ValueError(f"{'cyclic' if cyclic else 'acyclic'} sequence of {n} subtasks needs "
                         f"{need} goal-cell maps, got {len(maps)}")
    for k, mp in enumerate(maps):
        mp = np.asarray(mp)
        nxt = subtasks[(k + 1) % n]
        if mp.shape != (subtasks[k].n_goal,):
            raise ValueError(f"map {k} must have shape ({subtasks[k].n_goal},), got {mp.shape}")
        if mp.size and (mp.max() >= nxt.n_cells or mp.min() < -1):
            raise ValueError(f"map {k} names state cells outside 0..{nxt.n_cells - 1}")


def simple_connectivity(subtasks: Sequence[Subtask], maps: Sequence,
                        cyclic: bool = False) -> list[bool]:
    """Def. 6.1 per connection: G_n ⊆ P_n(G_{n+1}) (unreduced sets)."""
    _check_inputs(subtasks, maps, cyclic)
    out = []
    for k, mp in enumerate(maps):
        nxt = subtasks[(k + 1) % len(subtasks)]
        p = pull_back(nxt.m, nxt.goal_region, mp, subtasks[k].n_goal)
        out.append(bool(bitset.is_subset(subtasks[k].goal_region, p)))
    return out


def _result(subtasks, goal_red, passes, possible, simple, empty_at):
    goal, basin, basin_red, red = [], [], [], []
    for st, gr in zip(subtasks, goal_red, strict=True):
        g = st.goal_region
        goal.append(np.asarray(bitset.unpack(g, st.n_goal)))
        red.append(np.asarray(bitset.unpack(gr, st.n_goal)))
        basin.append(np.asarray(mbasin.basin(st.m, g)))
        basin_red.append(np.asarray(mbasin.basin(st.m, gr)))
    return ConnectivityResult(possible, passes, goal, red, basin, basin_red, simple, empty_at)


def check_sequence(subtasks: Sequence[Subtask], maps: Sequence) -> ConnectivityResult:
    """Algorithm 6.1 (acyclic): backwards from the last subtask (module docstring)."""
    _check_inputs(subtasks, maps, False)
    simple = simple_connectivity(subtasks, maps)
    red = [st.goal_region for st in subtasks]
    empty_at = None
    for n in range(len(subtasks) - 2, -1, -1):
        nxt = subtasks[n + 1]
        p = pull_back(nxt.m, red[n + 1], maps[n], subtasks[n].n_goal)
        red[n] = bitset.intersect(red[n], p)
        if not bool(bitset.any_bits(red[n])):
            empty_at = n
            break
    if empty_at is not None:  # earlier subtasks have no goal to hand over to
        red = [jnp.zeros_like(r) if k <= empty_at else r for k, r in enumerate(red)]
    if not bool(bitset.any_bits(red[-1])):
        empty_at = len(subtasks) - 1 if empty_at is None else empty_at
    return _result(subtasks, red, 1, empty_at is None, simple, empty_at)


def check_cycle(subtasks: Sequence[Subtask], maps: Sequence,
                max_passes: int | None = None) -> ConnectivityResult:
    """Algorithm 6.2 (cyclic): backward passes round the cycle until nothing changes
    (possible) or a reduced goal empties (impossible); see the module docstring."""
    _check_inputs(subtasks, maps, True)
    simple = simple_connectivity(subtasks, maps, cyclic=True)
    n_sub = len(subtasks)
    red = [st.goal_region for st in subtasks]
    if max_passes is None:
        max_passes = 1 + sum(int(bitset.popcount(r)) for r in red)
    if any(not bool(bitset.any_bits(r)) for r in red):
        k = next(i for i, r in enumerate(red) if not bool(bitset.any_bits(r)))
        return _result(subtasks, [jnp.zeros_like(r) for r in red], 0, False, simple, k)
    for p in range(1, max_passes + 1):
        changed = False
        for n in range(n_sub - 1, -1, -1):
            nxt = subtasks[(n + 1) % n_sub]
            new = bitset.intersect(red[n], pull_back(nxt.m, red[(n + 1) % n_sub], maps[n],
                                                     subtasks[n].n_goal))
            changed = changed or not bool(jnp.all(new == red[n]))
            red[n] = new
            if not bool(bitset.any_bits(new)):
                return _result(subtasks, [jnp.zeros_like(r) for r in red], p, False, simple,
                               n)
        if not changed:
            return _result(subtasks, red, p, True, simple, None)
    return _result(subtasks, red, max_passes, None, simple, None)


def check_one_round(subtasks: Sequence[Subtask], maps: Sequence) -> ConnectivityResult:
    """One-round sets of a cycle (module docstring): per subtask n, Alg. 6.1 on the chain
    (n, n+1, ..., n+N-1, n) (indices mod N, N + 1 subtasks, the cycle's maps in order);
    ``goal_red[n]`` is that chain's first reduced goal G^1_n and ``basin_red[n]`` = B_n(G^1_n).
    ``possible``: some G^1_n is non-empty (a round can be made from somewhere in the tables);
    ``passes`` = 1; ``empty_at`` None. What that proves is the caller's argument."""
    _check_inputs(subtasks, maps, True)
    simple = simple_connectivity(subtasks, maps, cyclic=True)
    n_sub = len(subtasks)
    goal = [st.goal_region for st in subtasks]
    red = []
    for n in range(n_sub):
        # Alg. 6.1 backwards along (n, n+1, ..., n+N-1, n): its last subtask keeps G_n.
        r = goal[n]
        for i in range(n_sub - 1, -1, -1):
            k = (n + i) % n_sub
            nxt = subtasks[(k + 1) % n_sub]
            r = bitset.intersect(goal[k], pull_back(nxt.m, r, maps[k], subtasks[k].n_goal))
            if not bool(bitset.any_bits(r)):
                break
        red.append(r)
    possible = any(bool(bitset.any_bits(r)) for r in red)
    return _result(subtasks, red, 1, possible, simple, None)


def check(subtasks: Sequence[Subtask], maps: Sequence, cyclic: bool = False,
          max_passes: int | None = None) -> ConnectivityResult:
    """Algorithm 6.2 if ``cyclic`` else Algorithm 6.1."""
    if cyclic:
        return check_cycle(subtasks, maps, max_passes)
    return check_sequence(subtasks, maps)
