"""Evidence for the tables' answers by direct simulation (issue item 4; docs/balance.md).

For a configuration sequence, sample states of its first configuration; the tables call a
state *possible* when its cell lies in the sequence's first reduced basin
(``queries.check_configurations``), else *impossible*. From each sampled state a family of
action sequences is simulated (vmapped over states and sequences); a sequence *realises*
the configuration sequence when it runs through every transition in order, each within
``horizon`` decisions (the subtasks' own semantics: ``ModeTask.step``; a keep lasts
``keep_decisions`` decisions).

The family (``Search``). Decisions are counted over the whole configuration sequence, from
its first decision (a decision that ends at a transition is cut there, and the next
subtask's first decision is the next one). Each member is a *prefix* and a
*continuation*:

- prefix: with ``depth`` d > 0, all A^d action sequences of the first d decisions
  (exhaustive; A = the task's actions); with d = 0 none;
- continuation, from decision d on: ``"hold"`` (the prefix's last action, held), an action
  index (that action, held), ``"guided"`` (uniform among the actions whose M entry meets
  the current subtask's reduced goal, uniform among all where none does; seeded), or
  ``"random"`` (uniform among all actions; seeded).

``Search.exhaustive(d, continuations)`` is the bounded family: A^d × len(continuations)
members; with deterministic continuations ("hold", actions) "not realised" means *no
member of the family realises the sequence*. ``Search.randomized(tries)`` is the earlier
budgeted search (no prefix; tries alternately random and guided). Either way the result is
a lower bound on realisability: a state no member realises may need a sequence outside the
family, and the family is part of the report (``Search.describe``).

Precision of "possible": realised_possible / checked_possible; the rate at which
"impossible" states are realised anyway: realised_impossible / checked_impossible.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.balance.queries import SequenceAnswer
from jaxbasin.balance.subtasks import SubtaskTables
from jaxbasin.core.system import GOAL, RUNNING
from jaxbasin.learn import bitset

_RUNNERS: dict = {}

#: Sequences are padded to this many subtasks, so that one compiled search serves them all.
MAX_SUBTASKS = 4
#: Continuation codes (non-negative codes are action indices, held).
HOLD, GUIDED, RANDOM = -1, -2, -3
_NAMES = {"hold": HOLD, "guided": GUIDED, "random": RANDOM}


def _code(c) -> int:
    if isinstance(c, str):
        if c not in _NAMES:
            raise ValueError(f"continuation must be 'hold', 'guided', 'random' or an action "
                             f"index, got {c!r}")
        return _NAMES[c]
    return int(c)


@dataclass(frozen=True)
class Search:
    """A family of action sequences (module docstring): all ``n_actions ** depth``
    prefixes of the first ``depth`` decisions, each followed by every continuation in
    ``continuations`` ("hold", "guided", "random" or an action index)."""

    depth: int = 3
    continuations: tuple = ("hold", "guided")

    def __post_init__(self):
        if self.depth < 0:
            raise ValueError(f"depth must be >= 0, got {self.depth}")
        if not self.continuations:
            raise ValueError("continuations must not be empty")
        codes = [_code(c) for c in self.continuations]
        if self.depth == 0 and HOLD in codes:
            raise ValueError("'hold' needs a prefix (depth >= 1)")

    @classmethod
    def exhaustive(cls, depth: int, continuations=("hold",)) -> Search:
        return cls(int(depth), tuple(continuations))

    @classmethod
    def randomized(cls, tries: int, guided: bool = True) -> Search:
        """The budgeted random search: ``tries`` sequences, the odd-numbered ones guided by
        the tables when ``guided``, the others uniformly random."""
        conts = tuple("guided" if (guided and t % 2 == 1) else "random" for t in range(tries))
        return cls(0, conts)

    def size(self, n_actions: int) -> int:
        return n_actions ** self.depth * len(self.continuations)

    def codes(self, n_actions: int) -> tuple:
        """(prefix index, continuation code) of every member, prefix-major within each
        continuation: member ``c * A^d + p``."""
        n_pre = n_actions ** self.depth
        return tuple((p, _code(c)) for c in self.continuations for p in range(n_pre))

    def describe(self, n_actions: int, horizon: int) -> dict:
        conts = [c if isinstance(c, str) else int(c) for c in self.continuations]
        kind = "exhaustive" if self.depth > 0 else "randomized"
        return {"kind": kind, "depth": self.depth, "actions": int(n_actions),
                "prefixes": int(n_actions ** self.depth),
                "continuations": sorted(set(map(str, conts))) if kind == "randomized"
                else conts,
                "sequences_per_state": self.size(n_actions), "horizon": int(horizon),
                "decisions": "counted over the whole configuration sequence from its first "
                             "decision; the prefix fixes the first `depth`, the continuation "
                             "the rest; each transition within `horizon` decisions"}


def prefix_action(p, t, depth: int, n_actions: int):
    """Action of decision ``t`` (< depth) of prefix ``p``: digit t of p in base A, most
    significant first (NumPy or jax ints)."""
    return (p // n_actions ** (depth - 1 - t)) % n_actions


def _runner(task, length: int, n_tries: int, horizon: int, depth: int):
    """The compiled search of ``realise`` (cached per task, padded length, family size,
    horizon, depth): the sequence's subtasks ``ks_arr`` (length,), their number ``n_sub``
    and the members' prefixes / continuation codes are arguments. A while loop stops once
    every member of the batch has ended."""
    key = (id(task), length, n_tries, horizon, depth)
    if key in _RUNNERS and _RUNNERS[key][0] is task:
        return _RUNNERS[key][1]
    n_actions = task.n_actions
    max_t = length * horizon

    def one(m, goals, ks_arr, n_sub, inner, rkey, prefix, cont):
        state = task.begin(inner, ks_arr[0])
        if depth:
            pre = jnp.stack([prefix_action(prefix, t, depth, n_actions) for t in
                             range(depth)]).astype(jnp.int32)
            last = pre[-1]
        else:
            pre, last = jnp.zeros((1,), jnp.int32), jnp.zeros((), jnp.int32)

        def choose(st, n, t):
            u = jax.random.uniform(jax.random.fold_in(rkey, t), (n_actions,))
            hits = bitset.intersects(m[task.cell(st)], goals[n])                    # (A,)
            guided = jnp.argmax(jnp.where(jnp.any(hits), jnp.where(hits, u, -1.0), u))
            rand = jnp.argmax(u)
            a = jnp.where(cont == GUIDED, guided, jnp.where(
                cont == RANDOM, rand, jnp.where(cont == HOLD, last, cont)))
            if depth:
                a = jnp.where(t < depth, pre[jnp.minimum(t, depth - 1)], a)
            return a.astype(jnp.int32)

        def body(carry):
            st, n, d, done, t = carry
            a = choose(st, n, t)
            live = (st.status == RUNNING) & (done == 0)
            st2 = task.step(st, a)
            st2 = jax.tree.map(lambda x, y: jnp.where(live, x, y), st2, st)
            d = d + live.astype(jnp.int32)
            goal = live & (st2.status == GOAL)
            final = n == n_sub - 1
            done = jnp.where(goal & final, 1, done)
            bad = live & (st2.status != RUNNING) & (st2.status != GOAL)
            timeout = live & (st2.status == RUNNING) & (d >= horizon)
            done = jnp.where(bad | timeout, -1, done)
            handed = task.begin(st2.inner, ks_arr[jnp.minimum(n + 1, n_sub - 1)])
            go_on = goal & ~final
            st2 = jax.tree.map(lambda x, y: jnp.where(go_on, x, y), handed, st2)
            n = jnp.where(go_on, n + 1, n)
            d = jnp.where(go_on, 0, d)
            return st2, n, d, done, t + 1

        def cond(carry):
            return (carry[3] == 0) & (carry[4] < max_t)

        init = (state, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32),
                jnp.where(state.status == RUNNING, 0, -1).astype(jnp.int32),
                jnp.zeros((), jnp.int32))
        st, n, d, done, _ = jax.lax.while_loop(cond, body, init)
        timeout = (done == -1) & (st.status == RUNNING)
        reason = jnp.where(done == 1, 1, jnp.where(timeout, -2, -1)).astype(jnp.int32)
        return reason, n, task.modes.config(st.inner).astype(jnp.int32)

    def run(m, goals, ks_arr, n_sub, inners, keys, prefixes, conts):
        def per_state(s, kk):
            return jax.vmap(lambda k1, p, c: one(m, goals, ks_arr, n_sub, s, k1, p, c))(
                kk, prefixes, conts)

        return jax.vmap(per_state)(inners, keys)

    fn = jax.jit(run)
    _RUNNERS[key] = (task, fn)
    return fn


def _padded_sequence(answer: SequenceAnswer):
    n_sub = len(answer.subtasks)
    length = max(MAX_SUBTASKS, n_sub)
    goals = [jnp.asarray(answer.goal_red(n)) for n in range(n_sub)]
    goals = jnp.stack(goals + [goals[-1]] * (length - n_sub))                  # (L, W)
    ks = list(answer.subtasks) + [answer.subtasks[-1]] * (length - n_sub)
    return n_sub, length, goals, ks


def realise_outcomes(tables: SubtaskTables, answer: SequenceAnswer, inners, horizon: int,
                     search: Search | None = None, seed: int = 0) -> dict:
    """How each member r of the ``search`` family (default ``Search()``) ends from each
    system state p of the batched ``inners`` (module docstring): (P, R) int arrays
    ``reason`` (1 realised, -1 ended by another configuration or the solver, -2 ran out of
    decisions), ``stage`` (the index in the sequence of the subtask it ended in) and
    ``config`` (the configuration it ended in)."""
    task = tables.task
    search = Search() if search is None else search
    n_sub, length, goals, ks = _padded_sequence(answer)
    codes = np.asarray(search.codes(task.n_actions), np.int32).reshape(-1, 2)
    n_tries = codes.shape[0]
    p = int(jax.tree.leaves(inners)[0].shape[0])
    keys = jax.random.split(jax.random.PRNGKey(seed), p * n_tries).reshape(p, n_tries, -1)
    fn = _runner(task, length, n_tries, int(horizon), search.depth)
    reason, stage, config = fn(jnp.asarray(tables.m), goals, jnp.asarray(ks, jnp.int32),
                               jnp.asarray(n_sub, jnp.int32), inners, keys,
                               jnp.asarray(codes[:, 0]), jnp.asarray(codes[:, 1]))
    return {"reason": np.asarray(reason), "stage": np.asarray(stage),
            "config": np.asarray(config)}


def realise_members(tables: SubtaskTables, answer: SequenceAnswer, inners, horizon: int,
                    search: Search | None = None, seed: int = 0) -> np.ndarray:
    """(P, R) bool: whether member r of the ``search`` family (default ``Search()``)
    realises the sequence from system state p of the batched ``inners`` (module
    docstring)."""
    return realise_outcomes(tables, answer, inners, horizon, search, seed)["reason"] == 1


def realise(tables: SubtaskTables, answer: SequenceAnswer, inners, tries: int | None = None,
            horizon: int = 16, seed: int = 0, guided: bool = True,
            search: Search | None = None) -> np.ndarray:
    """(P,) int: how many members of the search family realise the sequence from each of
    the P system states ``inners``. ``search`` (a ``Search``) names the family; without it,
    ``tries`` gives the randomized search (``Search.randomized(tries, guided)``)."""
    if search is None:
        if tries is None:
            raise ValueError("give a search family (search=) or a number of tries")
        search = Search.randomized(int(tries), guided)
    return realise_members(tables, answer, inners, horizon, search, seed).sum(axis=1)


def realise_members_np(tables: SubtaskTables, answer: SequenceAnswer, inners, horizon: int,
                       search: Search, seed: int = 0) -> np.ndarray:
    """Plain-Python twin of ``realise_members`` (loops over states, members, decisions;
    one jitted ``task.step`` per decision): the reference the tests compare with."""
    task = tables.task
    n_sub = len(answer.subtasks)
    length = max(MAX_SUBTASKS, n_sub)
    step = jax.jit(task.step)
    begin = jax.jit(task.begin)
    cell = jax.jit(task.cell)
    a_n = task.n_actions
    codes = search.codes(a_n)
    m = np.asarray(tables.m)
    goals = [np.asarray(answer.goal_red(n)) for n in range(n_sub)]
    p = int(jax.tree.leaves(inners)[0].shape[0])
    keys = jax.random.split(jax.random.PRNGKey(seed), p * len(codes)).reshape(
        p, len(codes), -1)
    out = np.zeros((p, len(codes)), bool)
    for s in range(p):
        inner = jax.tree.map(lambda x, s=s: x[s], inners)
        for r, (pre, cont) in enumerate(codes):
            st = begin(inner, np.int32(answer.subtasks[0]))
            if int(st.status) != RUNNING:
                continue
            n, d = 0, 0
            for t in range(length * horizon):
                if t < search.depth:
                    a = int(prefix_action(pre, t, search.depth, a_n))
                elif cont == HOLD:
                    a = int(prefix_action(pre, search.depth - 1, search.depth, a_n))
                elif cont >= 0:
                    a = cont
                else:
                    u = np.asarray(jax.random.uniform(jax.random.fold_in(keys[s, r], t),
                                                      (a_n,)))
                    hits = (m[int(cell(st))] & goals[n][None, :]).any(axis=1)
                    if cont == GUIDED and hits.any():
                        u = np.where(hits, u, -1.0)
                    a = int(np.argmax(u))
                st = step(st, np.int32(a))
                d += 1
                status = int(st.status)
                if status == GOAL:
                    if n == n_sub - 1:
                        out[s, r] = True
                        break
                    n, d = n + 1, 0
                    st = begin(st.inner, np.int32(answer.subtasks[n]))
                    if int(st.status) != RUNNING:
                        break
                elif status != RUNNING or d >= horizon:
                    break
    return out


_SAMPLERS: dict = {}


def sample_states(tables: SubtaskTables, config: int, n: int, seed: int = 0):
    """``n`` system states of configuration ``config`` from the subtasks' start sampler,
    and their base cells (n,) (NumPy)."""
    task = tables.task
    if id(task) not in _SAMPLERS or _SAMPLERS[id(task)][0] is not task:
        def draw(u, config):
            inners = jax.vmap(lambda uu: task.modes.sample(uu, config))(u)
            cells = jax.vmap(lambda s: task.base_grid.cell_index(task.modes.features(s)))(
                inners)
            return inners, cells

        _SAMPLERS[id(task)] = (task, jax.jit(draw))
    u = jax.random.uniform(jax.random.PRNGKey(seed), (n, task.modes.n_uniforms))
    inners, cells = _SAMPLERS[id(task)][1](u, jnp.int32(config))
    return inners, np.asarray(cells)


def sequence_evidence(tables: SubtaskTables, answer: SequenceAnswer, n_states: int,
                      tries: int | None = None, horizon: int = 16, seed: int = 0,
                      pool: int | None = None, search: Search | None = None,
                      details: bool = True) -> dict:
    """Sample up to ``n_states`` states the tables call possible and as many they call
    impossible (from ``pool`` draws of the first configuration, default 8 × n_states),
    search each with the ``search`` family (or ``Search.randomized(tries)``); returns the
    issue's ``evidence`` dict: ``checked_possible``, ``realised_possible``,
    ``checked_impossible``, ``realised_impossible``, the rates, the family (``search``:
    ``Search.describe``) and, for compatibility, ``tries`` (members per state), ``horizon``
    and ``pool``; ``pool_possible`` / ``pool_impossible`` (the pool's states per verdict),
    ``precision``, ``recall``, ``false_impossible`` (``precision_recall``) and
    ``misses_possible`` (``miss_summary``). The states are padded to ``n_states`` so that
    every verdict and sequence runs the same compiled search. With ``details`` also, per
    verdict, the sampled states' ``features_*``, ``cells_*``, ``members_*`` (members
    realising, per state) and ``furthest_*`` (``furthest``)."""
    task = tables.task
    if search is None:
        if tries is None:
            raise ValueError("give a search family (search=) or a number of tries")
        search = Search.randomized(int(tries))
    first = task.space.parse(answer.sequence[0])
    pool = 8 * n_states if pool is None else pool
    inners, cells = sample_states(tables, first, pool, seed)
    possible_cell = np.zeros(task.n_base, bool)
    possible_cell[answer.cells] = True
    says = possible_cell[cells]
    out = {"search": search.describe(task.n_actions, horizon),
           "tries": search.size(task.n_actions), "horizon": int(horizon), "pool": int(pool)}
    for name, sel in (("possible", says), ("impossible", ~says)):
        idx = np.flatnonzero(sel)[:n_states]
        if idx.size:
            padded = np.concatenate([idx, np.full(n_states - idx.size, idx[0])])
            chosen = jax.tree.map(lambda x, i=padded: x[jnp.asarray(i)], inners)
            oc = realise_outcomes(tables, answer, chosen, horizon, search, seed + 1)
            oc = {k: v[: idx.size] for k, v in oc.items()}
            hits = (oc["reason"] == 1).sum(axis=1)
            realised = int(np.sum(hits > 0))
            if name == "possible":
                out["misses_possible"] = miss_summary(task, answer, oc)
            if details:
                feats = np.asarray(jax.vmap(task.modes.features)(
                    jax.tree.map(lambda x, i=idx: x[jnp.asarray(i)], inners)))
                out[f"features_{name}"] = feats.round(5).tolist()
                out[f"cells_{name}"] = cells[idx].tolist()
                out[f"members_{name}"] = hits.tolist()
                out[f"furthest_{name}"] = [furthest(task, answer, oc, s) for s in
                                           range(idx.size)]
        else:
            realised = 0
        out[f"checked_{name}"] = int(idx.size)
        out[f"realised_{name}"] = realised
        out[f"rate_{name}"] = realised / idx.size if idx.size else None
        out[f"pool_{name}"] = int(sel.sum())
    out.update(precision_recall(out))
    return out


def precision_recall(e: dict) -> dict:
    """The tables' answers scored against the search ("realised" taken as the truth, a
    lower bound): ``precision`` = realised_possible / checked_possible; ``recall`` = the
    share of the realisable states (estimated over the pool: each verdict's rate weighted
    by its share of the pool) that the tables call possible; ``false_impossible`` =
    realised_impossible / checked_impossible. None where undefined."""
    rp, ri = e.get("rate_possible"), e.get("rate_impossible")
    tp = e["pool_possible"] * (rp or 0.0)
    fn = e["pool_impossible"] * (ri or 0.0)
    return {"precision": rp, "false_impossible": ri,
            "recall": tp / (tp + fn) if tp + fn > 0 else None}


def furthest(task, answer: SequenceAnswer, outcomes: dict, s: int) -> str:
    """How the members from state ``s`` that got furthest in the sequence ended, the most
    common ending among them: 'realised', or 'i->j: ended in c' / 'i->j: out of decisions'
    (``i->j`` the subtask they ended in)."""
    reason, stage, config = (outcomes[k][s] for k in ("reason", "stage", "config"))
    if (reason == 1).any():
        return "realised"
    best = stage == stage.max()
    ends = [(int(r), int(c)) for r, c in zip(reason[best], config[best], strict=True)]
    r, c = max(set(ends), key=ends.count)
    label = task.space.transition_label(answer.subtasks[int(stage.max())])
    return f"{label}: out of decisions" if r == -2 else \
        f"{label}: ended in {task.space.label(c)}"


def miss_summary(task, answer: SequenceAnswer, outcomes: dict) -> dict:
    """{ending: states}: ``furthest`` of every state that no member realised."""
    out: dict = {}
    for s in range(outcomes["reason"].shape[0]):
        f = furthest(task, answer, outcomes, s)
        if f != "realised":
            out[f] = out.get(f, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))
