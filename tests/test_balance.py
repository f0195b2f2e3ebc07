"""Balance as contact modes (thesis §6.3; jaxbasin.balance): configurations, the stacked
subtask task, queries (Algorithm 6.1 on the subtasks), eq. 6.9, eq. 6.10, trajectory
verification and disturbance recovery, each against a plain sequential implementation."""

from __future__ import annotations

import dataclasses
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.balance import evidence as ev
from jaxbasin.balance import policies
from jaxbasin.balance.evidence import Search, realise, sample_states
from jaxbasin.balance.modes import ModeSpace
from jaxbasin.balance.queries import check_configurations, subtask_basins
from jaxbasin.balance.subtasks import learn_subtasks
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.learn import bitset
from jaxbasin.systems.balance_toy.dynamics import toy_task


@pytest.fixture(scope="module")
def tables():
    """Toy M-tables learned at a small size; the Q-tables are random (the functions that
    read them are tested, not Q-learning, which has its own tests)."""
    task = toy_task(counts=(4, 2, 2, 2), keep_decisions=3)
    out = learn_subtasks(task, 6000, 10, batch=512)
    out.q = np.random.default_rng(5).random((task.n_cells, task.n_actions)).astype(np.float32)
    return out


# -- configurations ----------------------------------------------------------------------


@pytest.mark.parametrize("c, fall", [(3, (2,)), (2, (1,)), (4, (0, 3))])
def test_mode_space_matches_brute_force(c, fall):
    space = ModeSpace(c, fall=fall)
    strings = ["".join(s) for s in itertools.product("ox", repeat=c)]
    non_fall = sorted(space.parse(s) for s in strings if all(s[f] == "o" for f in fall))
    assert list(space.non_fall) == non_fall
    assert len(space.falls) == 2 ** c - len(non_fall)
    assert len(space.transitions) == len(non_fall) ** 2
    for s in strings:
        assert space.label(space.parse(s)) == s
        assert space.is_fall(space.parse(s)) == any(s[f] == "x" for f in fall)


def test_mode_space_order_and_errors():
    space = ModeSpace(3, fall=(2,), order=(1, 0, 2))
    assert space.label(0b001) == "oxo"  # contact 0 closed is the second letter
    assert len(space.transitions) == 16
    with pytest.raises(ValueError, match="fall"):
        ModeSpace(3, fall=(3,))
    with pytest.raises(ValueError, match="order"):
        ModeSpace(3, order=(0, 0, 1))
    with pytest.raises(ValueError, match="fall contact"):
        space.parse_sequence("xxo,xxx")
    with pytest.raises(ValueError, match="letters"):
        space.parse("xx")


# -- the stacked task against a sequential reference ------------------------------------


def _reference_episode(task, inner, k, actions):
    """The subtask rule of jaxbasin.balance.subtasks written out one time step at a time."""
    adv = jax.jit(task.modes.advance)
    i, j = task.pairs[k]
    status = RUNNING if int(task.modes.config(inner)) == i else FAIL
    kept, out = 0, []
    offsets = np.cumsum([0] + [task.keep_decisions if a == b else 1 for a, b in task.pairs])
    for a in actions:
        was = status
        for _ in range(task.steps):
            if status != RUNNING:
                break
            inner = adv(inner, np.int32(a))
            c = int(task.modes.config(inner))
            status = RUNNING if c == i else (GOAL if c == j and i != j else FAIL)
        if was == RUNNING:
            kept += 1
        if i == j and status == RUNNING and kept >= task.keep_decisions:
            status = GOAL
        n_blocks = task.keep_decisions if i == j else 1
        base = int(task.base_grid.cell_index(task.modes.features(inner)))
        out.append((status, kept, (offsets[k] + min(kept, n_blocks - 1)) * task.n_base + base))
    return out


def test_mode_task_matches_sequential_rule(tables):
    task = tables.task
    rng = np.random.default_rng(3)
    u = jnp.asarray(rng.random((12, task.n_uniforms)), jnp.float32)
    u = u.at[:, 0].set((jnp.arange(12) % task.n_subtasks + 0.5) / task.n_subtasks)
    acts = rng.integers(0, task.n_actions, (12, 5)).astype(np.int32)
    start = jax.jit(jax.vmap(task.start))(u)

    def run(st, a):
        def body(s, ai):
            s2 = task.step(s, ai)
            return s2, (s2.status, s2.kept, task.cell(s2))
        return jax.lax.scan(body, st, a)[1]

    status, kept, cell = (np.asarray(x) for x in jax.jit(jax.vmap(run))(start, acts))
    seen = set()
    for b in range(12):
        inner = jax.tree.map(lambda x, b=b: x[b], start.inner)
        ref = _reference_episode(task, inner, int(start.k[b]), acts[b])
        seen |= {r[0] for r in ref}
        assert [tuple(int(v) for v in r) for r in ref] == list(
            zip(status[b].tolist(), kept[b].tolist(), cell[b].tolist(), strict=True))
    assert GOAL in seen and RUNNING in seen


# -- queries: Algorithm 6.1 on the subtasks ---------------------------------------------


def _bits(words, n):
    return np.asarray(bitset.unpack(jnp.asarray(words), n))


@pytest.mark.parametrize("sequence", ["xo,oo,xo", "xo,xo", "oo,xo,xo", "oo,oo,xo"])
def test_sequence_answer_matches_numpy_algorithm(tables, sequence):
    task = tables.task
    ans = check_configurations(tables, sequence)
    ms = [_bits(tables.m_of(k), task.n_goal) for k in ans.subtasks]   # (S, A, N) bool
    goal = [m.any(axis=(0, 1)) for m in ms]
    red = goal[-1]
    reds = [red]
    for n in range(len(ms) - 2, -1, -1):
        basin_next = (ms[n + 1] & red[None, None, :]).any(axis=(1, 2))
        red = goal[n] & basin_next  # identity goal-cell map
        reds.insert(0, red)
        if not red.any():
            break
    possible = bool(reds[0].any()) and len(reds) == len(ms)
    assert ans.possible == possible
    cells = np.flatnonzero((ms[0] & reds[0][None, None, :]).any(axis=(1, 2))) if possible \
        else np.zeros(0, int)
    np.testing.assert_array_equal(ans.cells, cells)


# -- §6.3.1: eq. 6.9, eq. 6.10, trajectories, recovery -----------------------------------


def test_eq_6_9_matches_sequential():
    rng = np.random.default_rng(0)
    q = rng.random((400, 6)).astype(np.float32)
    nonempty = rng.random((400, 6)) < 0.3
    nonempty[:50] = False  # no balanced action: plain greedy
    p, u = rng.random(400).astype(np.float32), rng.random(400).astype(np.float32)
    for eps in (0.0, 0.2, 1.0):
        got = np.asarray(policies.constrained_epsilon_greedy(q, nonempty, p, eps, u))
        np.testing.assert_array_equal(got, policies.constrained_epsilon_greedy_np(
            q, nonempty, p, eps, u))
    greedy = np.asarray(policies.constrained_epsilon_greedy(q, nonempty, p, 0.0, u))
    has = nonempty.any(axis=1)
    assert nonempty[np.flatnonzero(has), greedy[has]].all()
    np.testing.assert_array_equal(greedy[~has], q[~has].argmax(axis=1))


def test_eq_6_10_and_balance_tables_match_loops(tables):
    task = tables.task
    rng = np.random.default_rng(1)
    configs = rng.choice(task.space.non_fall, 64).astype(np.int32)
    cells = rng.integers(0, task.n_base, 64).astype(np.int32)
    mask = np.asarray(policies.balance_mask(tables, configs, cells))
    qb = np.asarray(policies.balance_q(tables, configs, cells))
    for b in range(64):
        rows = [k for k, (i, _) in enumerate(task.pairs) if i == configs[b]]
        m_ref = np.zeros(task.n_actions, bool)
        q_ref = np.full(task.n_actions, -np.inf)
        for k in rows:
            m_ref |= (tables.m_of(k)[cells[b]] != 0).any(axis=-1)
            q_ref = np.maximum(q_ref, tables.q_of(k)[cells[b]])
        np.testing.assert_array_equal(mask[b], m_ref)
        np.testing.assert_array_equal(qb[b], q_ref)
    other = rng.random(qb.shape).astype(np.float32)
    tot = np.asarray(policies.compound_q(qb, other))
    p, u = rng.random(64), rng.random(64)
    got = np.asarray(policies.epsilon_greedy(tot, p, 0.1, u))
    ref = [int(np.argmax(qb[b] + other[b])) if p[b] > 0.1 else min(int(np.float32(u[b]) * 6), 5)
           for b in range(64)]
    np.testing.assert_array_equal(got, ref)


def _toy_trajectory(task, n=6, action=2):
    """n states, one per decision, of the toy pushed right on the floor (compiled)."""
    def run():
        inner = task.modes.sample(jnp.asarray([0.3, 0.0, 0.55, 0.5], jnp.float32),
                                  jnp.int32(1))

        def body(s, _):
            s2 = jax.lax.fori_loop(0, task.steps,
                                   lambda _, x: task.modes.advance(x, jnp.int32(action)), s)
            return s2, s2

        _, rest = jax.lax.scan(body, inner, None, length=n - 1)
        return jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), inner, rest)

    return jax.jit(run)()


def test_verify_trajectory_matches_loop(tables):
    traj = _toy_trajectory(tables.task)
    got = policies.verify_trajectory(tables, traj)
    ref = policies.verify_trajectory_np(tables, traj)
    for key in ("cells", "configs", "in_basin", "reachable", "action"):
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
    assert got["balanced"] == ref["balanced"]
    assert got["reachable"].all()  # simulated with an action of the set


def test_recovery_matches_loop(tables):
    task = tables.task
    traj = _toy_trajectory(task, n=7)
    feats = np.asarray(jax.vmap(task.modes.features)(traj))[:-1]
    start = jax.tree.map(lambda x: x[0], traj)
    pushed = dataclasses.replace(start, v=start.v.at[0].add(0.8))
    acts = np.full(6, 2, np.int32)
    for bound in (np.inf, 0.2):
        got = policies.recovery_rollout(tables, pushed, feats, acts, bound)
        ref = policies.recovery_rollout_np(tables, pushed, feats, acts, bound)
        for key in ("action", "switched", "config", "fell"):
            np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
        np.testing.assert_allclose(got["error"], ref["error"], rtol=1e-5, atol=1e-6)
    assert not policies.recovery_rollout(tables, pushed, feats, acts, np.inf)["switched"].any()


#: One family for the evidence tests (one compiled search): every prefix of 2 decisions
#: followed by holding its last action, by action 0, or by the tables' guidance.
_FAMILY = Search.exhaustive(2, ("hold", 0, "guided"))


def test_realise_refuses_states_of_another_configuration(tables):
    ans = check_configurations(tables, "xo,xo")
    flight, _ = sample_states(tables, 0, 3)   # 'oo' states cannot start 'xo,xo'
    assert (realise(tables, ans, flight, horizon=5, search=_FAMILY) == 0).all()


def test_search_family_enumerates_every_prefix():
    fam = Search.exhaustive(3, ("hold", 2))
    codes = fam.codes(4)
    assert len(codes) == fam.size(4) == 2 * 4 ** 3
    seqs = [tuple(int(ev.prefix_action(p, t, 3, 4)) for t in range(3)) for p, c in codes
            if c == ev.HOLD]
    assert seqs == list(itertools.product(range(4), repeat=3))
    assert [c for _, c in codes] == [ev.HOLD] * 64 + [2] * 64
    assert Search.randomized(4).codes(6) == ((0, ev.RANDOM), (0, ev.GUIDED)) * 2
    d = fam.describe(4, 7)
    assert (d["kind"], d["depth"], d["prefixes"], d["sequences_per_state"]) == (
        "exhaustive", 3, 64, 128)
    with pytest.raises(ValueError, match="hold"):
        Search(0, ("hold",))
    with pytest.raises(ValueError, match="continuation"):
        Search(1, ("greedy",)).codes(3)


@pytest.mark.parametrize("sequence", ["xo,oo,xo", "xo,xo"])
def test_exhaustive_search_matches_python_loops(tables, sequence):
    """The vmapped search against plain loops over states, members and decisions."""
    ans = check_configurations(tables, sequence)
    inners, _ = sample_states(tables, ans.sequence[0] == "xo" and 1 or 0, 3, seed=2)
    got = ev.realise_members(tables, ans, inners, 5, _FAMILY, seed=3)
    ref = ev.realise_members_np(tables, ans, inners, 5, _FAMILY, seed=3)
    np.testing.assert_array_equal(got, ref)
    assert got.shape == (3, _FAMILY.size(tables.task.n_actions))
    assert got.any() and not got.all()   # the family tells states and sequences apart
    oc = ev.realise_outcomes(tables, ans, inners, 5, _FAMILY, seed=3)
    np.testing.assert_array_equal(oc["reason"] == 1, got)
    assert set(np.unique(oc["reason"])) <= {1, -1, -2}
    assert (oc["stage"][got] == len(ans.subtasks) - 1).all()


def test_basins_read_from_start_rows(tables):
    b = subtask_basins(tables)
    task = tables.task
    assert b.shape == (task.n_subtasks, task.n_base)
    for k in range(task.n_subtasks):
        np.testing.assert_array_equal(b[k], (tables.m_of(k) != 0).any(axis=(1, 2)))


def test_next_configurations_read_the_basins(tables):
    from jaxbasin.balance.queries import next_configurations

    task = tables.task
    b = subtask_basins(tables)
    for config in task.space.non_fall:
        for cell in range(task.n_base):
            want = tuple(j for k, (i, j) in enumerate(task.pairs) if i == config and b[k, cell])
            assert next_configurations(tables, config, cell, b) == want


def test_cli_refuses_a_fall_sequence_before_learning(capsys):
    from jaxbasin.cli.main import main

    assert main(["balance", "balance-toy", "--sequence", "xo,xx", "--no-figures"]) == 2
    assert "fall contact" in capsys.readouterr().err
    assert main(["balance", "gridworld"]) == 2  # a system without a balance plan
    assert "gridworld has no balance plan" in capsys.readouterr().err


# -- the command: plans on the problems, the pipeline callable from Python ---------------


def test_balance_command_offers_the_systems_with_a_plan_and_translates_options():
    from jaxbasin.cli.balance import balance_keywords
    from jaxbasin.cli.main import build_parser
    from jaxbasin.problems import registry
    from jaxbasin.problems.balance import BalancePlan, evidence_search, parse_counts

    having = registry.with_plan("balance")
    assert {"compass-contact", "balance-toy"} <= {p.name for p in having}
    assert all(isinstance(p.balance, BalancePlan) for p in having)
    args = build_parser().parse_args(["balance", "balance-toy", "--grid", "4,2,2,2",
                                      "--continuations", "hold, 1", "--no-demos"])
    assert args.system == "balance-toy"
    kw = balance_keywords(args)
    assert kw["grid"] == (4, 2, 2, 2) and kw["demos"] is False and kw["figures"] is True
    assert (kw["states"], kw["search"], kw["depth"], kw["tries"], kw["seed"]) == (
        64, "exhaustive", 3, 16, 0)
    assert evidence_search("exhaustive", 2, kw["continuations"]) == \
        Search.exhaustive(2, ("hold", 1)) == evidence_search("exhaustive", 2, ["hold", 1])
    assert evidence_search("random", tries=5) == Search.randomized(5)
    with pytest.raises(ValueError, match="comma-separated"):
        parse_counts("4,x")
    with pytest.raises(ValueError, match="positive"):
        parse_counts("4,0")


@pytest.mark.slow
def test_run_balance_from_python(tmp_path):
    """``run_balance`` is the command without argparse: learn, answer, evidence, JSON."""
    import json

    from jaxbasin.problems import registry
    from jaxbasin.problems.balance import run_balance

    toy = registry.get_with_plan("balance-toy", "balance")
    with pytest.raises(ValueError, match="counts"):
        run_balance(toy, grid=(4, 2), out=tmp_path)
    out = run_balance(toy, sequence="xo,xo", grid=(4, 2, 2, 2), episodes=2000, q_episodes=0,
                      states=2, depth=1, continuations=("hold",), figures=False,
                      demos=False, out=tmp_path)
    assert out["system"] == "balance-toy" and len(out["subtasks"]) == 4
    assert [s["name"] for s in out["sequences"]] == ["requested"]
    assert out["sequence"] == "xo,xo" and out["figures"] == [] and "uses" not in out
    assert out["sizes"]["m_episodes"] >= 2000 and out["sizes"]["q_episodes"] == 0
    saved = json.loads((tmp_path / "balance.json").read_text())
    assert saved["subtasks"] == out["subtasks"] and out["json"] == str(tmp_path / "balance.json")


# -- the walker's configurations: read from impulses, no penetration (issue 25) ----------


def _walker_steps(frame, theta, dtheta, n):
    """``n`` time steps of the balance task's walker (``compass_task(contact_frame=frame)``,
    zero hip torque) from the double-stance slice point (θ, θ'), both feet reported closed
    as at a strike: per step the configuration, the normal impulses and the stance foot's
    height (l)."""
    from jaxbasin.systems.compass_contact.balance import COMPASS_TORQUES, compass_task
    from jaxbasin.systems.compass_contact.dynamics import STANCE_BIT, SWING_BIT, CompassContact
    from jaxbasin.systems.compass_contact.stepper import walker_state

    modes = compass_task(contact_frame=frame).modes
    walker = CompassContact(slope=0.009, leg_mass=1e-3, contact_frame=frame)  # its walker
    q, v = walker.slice_to_state(jnp.float32(theta), jnp.float32(dtheta))
    st = walker_state(walker, q, v)
    st = dataclasses.replace(st, ts=dataclasses.replace(st.ts, closed=jnp.int32(
        STANCE_BIT | SWING_BIT)))
    adv = jax.jit(modes.advance)
    out = []
    for _ in range(n):
        st = adv(st, np.int32(COMPASS_TORQUES.index(0.0)))
        out.append((int(modes.config(st)), np.asarray(st.ts.impulse_n), float(st.ts.q[1])))
    return out


def test_walker_configuration_is_read_from_impulses():
    """The issue's two post-strike states at the balance task's dt = 0.02 τ. From
    (0.2, -1.05) the stance leg is in tension and the free foot rises
    (θ'² cos θ = 1.080 > cos γ): the first step is flight (ooo), not single stance with
    Λ_N = 0 as the gap test said. From (0.2, -1.0005), between the two lift-off tests
    (cos(θ - γ) = 0.982 < θ'² = 1.001 < cos γ / cos θ = 1.020), the foot stays on the slope:
    every step's configuration is exactly the contacts that carry normal impulse, and the
    foot never sinks below the gap margin (1e-6 l; the leg-frame law let it sink 1.1e-4 l)."""
    gamma = 0.009
    first = _walker_steps("slope", 0.2, -1.05, 3)
    assert 1.05**2 * np.cos(0.2) > np.cos(gamma)  # the analytic test: the free foot rises
    assert [c for c, _, _ in first] == [0, 0, 0]
    assert first[-1][2] > 1e-4  # in the air
    band = _walker_steps("slope", 0.2, -1.0005, 10)
    assert np.cos(0.2 - gamma) < 1.0005**2 < np.cos(gamma) / np.cos(0.2)
    for config, impulse, height in band:
        assert config == sum(1 << i for i in range(3) if impulse[i] > 0)
        assert height >= -1e-6
    # the leg-frame law sinks (the same steps, the other frame): the check above can fail
    assert min(h for _, _, h in _walker_steps("leg", 0.2, -1.0005, 10)) < -1e-5


def test_stance_axis_puts_vault_and_lift_off_on_cell_faces():
    """``stance_margin_coordinate``: where ρ = 0 the single-stance energy
    ½θ'² + cos(θ - γ) is 1 (the inverted pendulum's separatrix), where ρ = -1 the free
    foot's lift-off holds, θ'² cos θ = cos γ; ρ increases with θ'. The default cells have
    faces at both."""
    from jaxbasin.systems.compass_contact.balance import (
        COMPASS_COUNTS,
        COMPASS_HIGH,
        COMPASS_LOW,
        stance_margin_coordinate,
    )

    gamma = 0.009
    theta = np.linspace(0.05, 0.8, 16)
    with jax.enable_x64(True):
        # θ' where ρ = 0 and ρ = -1, by bisection on the coordinate itself
        def rate_at(level):
            lo, hi = np.full_like(theta, -3.0), np.zeros_like(theta)
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                above = np.asarray(stance_margin_coordinate(theta, mid, gamma)) > level
                lo, hi = np.where(above, lo, mid), np.where(above, mid, hi)
            return 0.5 * (lo + hi)

        vault, lift = rate_at(0.0), rate_at(-1.0)
        np.testing.assert_allclose(0.5 * vault**2 + np.cos(theta - gamma), 1.0, atol=1e-12)
        np.testing.assert_allclose(lift**2 * np.cos(theta), np.cos(gamma), atol=1e-12)
        rates = np.linspace(-2.0, 1.0, 50)
        rho = np.asarray(stance_margin_coordinate(theta[:, None], rates[None, :], gamma))
        assert np.all(np.diff(rho, axis=1) > 0)
    faces = np.linspace(COMPASS_LOW[2], COMPASS_HIGH[2], COMPASS_COUNTS[2] + 1)
    assert np.isclose(faces, 0.0).any() and np.isclose(faces, -1.0).any()
