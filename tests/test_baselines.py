"""The NumPy baselines (``jaxbasin.baselines``) compute what the JAX engines compute."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.baselines import numpy_q, problem
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.learn import bitset
from jaxbasin.learn.mtable import episode_uniforms, learn_mtable, pick_allowed
from jaxbasin.learn.rng import run_keys
from jaxbasin.learn.updates import apply_updates
from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import initial_state
from jaxbasin.systems.compass_walker import numpy_twin as walker_numpy
from jaxbasin.systems.compass_walker import scipy_twin as walker_scipy
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.systems.compass_walker.problem import walker_setup
from jaxbasin.systems.cubic import numpy_twin as cubic_numpy
from jaxbasin.systems.cubic import scipy_twin as cubic_scipy
from jaxbasin.systems.cubic.problem import cubic_setup
from jaxbasin.systems.multi_surface_ball import numpy_twin as numpy_m
from jaxbasin.systems.multi_surface_ball.connect import MultiSurfaceSetup
from jaxbasin.systems.multi_surface_ball.flight import LAWS, flight_batch, height_ratio


@pytest.fixture(scope="module")
def setup():
    return walker_setup(batch=256, episodes=1024)


def _random_states(rng, n):
    """States all over the learning window, most of which end in no heel strike."""
    lo = np.array([-0.6, -1.2, -1.2, -1.5], np.float32)
    hi = np.array([0.8, 1.2, 1.2, 1.5], np.float32)
    return (lo + rng.random((n, 4), dtype=np.float32) * (hi - lo)).astype(np.float32)


def test_numpy_decision_matches_decision_step(setup):
    walker = setup.task.system
    prob = problem.problem_from_setup(setup)
    twin = walker_numpy.walker_numpy_twin(walker)
    rng = np.random.default_rng(1)
    x0 = _random_states(rng, 4096)
    a = rng.integers(0, prob.n_actions, 4096).astype(np.int32)
    step = jax.jit(jax.vmap(lambda x, a: decision_step(walker, initial_state(x), a)))
    st = step(jnp.asarray(x0), jnp.asarray(a))
    x_jax, status_jax = np.asarray(st.x), np.asarray(st.status)
    x_np, status_np = numpy_q.numpy_decision(prob, twin, x0.T.copy(), prob.actions[a])
    no_event = np.asarray(st.events) == 0
    # Events aside, the statuses agree everywhere except where the end state sits on a
    # terminal boundary at float32 rounding (none in this sample).
    np.testing.assert_array_equal(status_np[no_event], status_jax[no_event])
    assert (status_jax[no_event] == RUNNING).sum() > 1000
    assert (status_jax[no_event] == FAIL).sum() > 100
    # RK4 in the same operation order: float32 agreement (libm vs XLA sin/cos differ by ulps).
    np.testing.assert_allclose(x_np.T[no_event], x_jax[no_event], rtol=2e-5, atol=2e-5)


def test_numpy_heel_strike_close_to_jaxbasin(setup):
    # Linear-interpolation location + RK4 partial step + Newton: the post-impact states match
    # jaxbasin's Hermite location to well below a grid cell on the strikes both find.
    walker = setup.task.system
    prob = problem.problem_from_setup(setup)
    twin = walker_numpy.walker_numpy_twin(walker)
    th = np.linspace(-0.35, -0.15, 64, dtype=np.float32)
    x0 = np.stack([th, 2 * th - 0.03, np.full_like(th, -0.4), np.full_like(th, -0.6)], 1)
    zero = int(np.argmin(np.abs(np.asarray(walker.actions))))
    step = jax.jit(jax.vmap(lambda x: decision_step(walker, initial_state(x), zero)))
    st = step(jnp.asarray(x0))
    x_np, status_np = numpy_q.numpy_decision(prob, twin, x0.T.copy(),
                                             np.full(64, prob.actions[zero], np.float32))
    both = (np.asarray(st.status) == GOAL) & (status_np == GOAL)
    assert both.sum() > 32
    np.testing.assert_allclose(x_np.T[both], np.asarray(st.x)[both], atol=1e-4)


def test_numpy_update_equals_apply_updates():
    rng = np.random.default_rng(2)
    q = rng.random((2, 7, 3), dtype=np.float32)
    flat = np.array([0, 5, 5, 5, 20, 0, 11, 5, 20, 2], np.int64)  # colliding indices
    delta = rng.normal(size=(2, flat.size)).astype(np.float32)
    active = np.array([1, 1, 0, 1, 1, 1, 0, 1, 1, 1], bool)
    want = np.asarray(apply_updates(jnp.asarray(q), jnp.asarray(flat, jnp.int32),
                                    jnp.asarray(delta), jnp.asarray(active), 0.5))
    counts = np.zeros(21, np.float32)
    got = numpy_q.numpy_apply_updates(q.copy(), flat, delta, active, 0.5, counts)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)
    assert not counts.any()  # the scratch buffer is left zeroed


def test_baselines_learn_a_little(setup):
    res = walker_numpy.numpy_baseline(setup, 512, batch=256)
    assert res["episodes"] == 512 and res["q"].shape == (1, setup.task.grid.n_cells, 19)
    assert res["decisions"] >= 512
    res_full = walker_numpy.numpy_baseline(setup, 512, batch=256, compact=False)
    assert res_full["decisions"] == 512 * setup.cfg.horizon


def test_scipy_baseline_learns_a_little(setup):
    pytest.importorskip("scipy")  # an optional dependency of jaxbasin
    res = walker_scipy.scipy_baseline(setup, 3)
    assert res["episodes"] == 3 and np.isfinite(res["q"]).all()


def test_cubic_twins_learn_a_little():
    # The generic loops with the cubic system's twins (no events, two tables).
    cubic = cubic_setup(passive=False, batch=256)
    res = cubic_numpy.numpy_baseline(cubic, 512, batch=256)
    assert res["episodes"] == 512 and res["q"].shape == (2, cubic.task.grid.n_cells, 5)
    assert res["decisions"] >= 512
    prob = problem.problem_from_setup(cubic)
    twin = cubic_numpy.cubic_numpy_twin(cubic.task.system)
    a = float(cubic.task.system.a)
    x0 = np.array([[a, -a, 0.5], [0.0, 0.0, 1.0]], np.float32)  # in the goal, in the sink
    _, status = numpy_q.numpy_decision(prob, twin, x0, np.zeros(3, np.float32))
    assert status.tolist() == [GOAL, FAIL, RUNNING]
    if scipy_available():
        res = cubic_scipy.scipy_baseline(cubic, 2)
        assert res["episodes"] == 2 and np.isfinite(res["q"]).all()


def scipy_available() -> bool:
    from jaxbasin.baselines.scipy_episodes import have_scipy

    return have_scipy()


def test_walker_is_the_default_walker(setup):
    prob = problem.problem_from_setup(setup)
    walker = CompassWalker()
    assert float(setup.task.system.slope) == pytest.approx(walker.slope)
    assert prob.interval == pytest.approx(walker.interval) and prob.substeps == 4


# ---- NumPy M-table learner (multi-surface ball) -------------------------------------------


def _jax_draws(seed, episodes, horizon):
    """The per-episode uniforms jaxbasin's M-learner draws with this seed (start (E, 1),
    random action (E, horizon); ``jaxbasin.learn.rng`` streams)."""
    _, seed32 = run_keys(seed)
    return tuple(np.asarray(u) for u in episode_uniforms(seed32, jnp.arange(episodes), 1,
                                                          horizon))


@pytest.mark.parametrize("law", LAWS)
def test_numpy_flight_matches_integrator_and_closed_form(law):
    setup = MultiSurfaceSetup(law=law)
    prob = numpy_m.switch_problem_from_setup(setup, 1, 2)
    rng = np.random.default_rng(4)
    h = rng.uniform(0.01, 10.0, 2000).astype(np.float32)
    s = rng.integers(0, 3, 2000)
    got = numpy_m.numpy_flight(prob, h, s)
    want = np.array([height_ratio(setup.restitutions[k], law) for k in s]) * h
    x = jnp.stack([jnp.asarray(h), jnp.zeros_like(jnp.asarray(h))], -1)
    jax_flight = np.asarray(flight_batch(setup.ball, x, jnp.asarray(s, jnp.int32),
                                            setup.dt, prob.max_steps))
    # Free flight is a quadratic in t: only float32 round-off is left (measured max 7e-7
    # relative against the closed form, 6e-7 against jaxbasin's integrator).
    np.testing.assert_allclose(got, want, rtol=2e-6)
    np.testing.assert_allclose(got, jax_flight, rtol=2e-6)
    # Starts so low that the bounce and the apex fall in one 0.05 s step (jaxbasin's root
    # start for this case: tests/test_hybrid.py::test_bounce_and_apex_inside_the_first_step).
    tiny = np.geomspace(1e-6, 1e-2, 200).astype(np.float32)
    st = rng.integers(0, 3, 200)
    want = np.array([height_ratio(setup.restitutions[k], law) for k in st]) * tiny
    np.testing.assert_allclose(numpy_m.numpy_flight(prob, tiny, st), want, rtol=2e-6)
    xt = jnp.stack([jnp.asarray(tiny), jnp.zeros_like(jnp.asarray(tiny))], -1)
    jax_tiny = np.asarray(flight_batch(setup.ball, xt, jnp.asarray(st, jnp.int32),
                                          setup.dt, prob.max_steps))
    np.testing.assert_allclose(jax_tiny, want, rtol=1e-4)
    # Too few steps: no apex (+inf) for the same starts as jaxbasin's.
    short = dataclasses.replace(prob, max_steps=30)
    jax_short = np.asarray(flight_batch(setup.ball, x, jnp.asarray(s, jnp.int32),
                                           setup.dt, 30))
    no_apex = np.isinf(numpy_m.numpy_flight(short, h, s))
    np.testing.assert_array_equal(no_apex, np.isinf(jax_short))
    assert 0.2 < no_apex.mean() < 0.8


def test_numpy_pick_allowed_matches_jax():
    rng = np.random.default_rng(5)
    mask = rng.random((500, 5)) < 0.4
    u = rng.random(500, dtype=np.float32)
    want = np.asarray(jax.vmap(pick_allowed)(jnp.asarray(mask), jnp.asarray(u)))
    np.testing.assert_array_equal(numpy_m.numpy_pick_allowed(mask, u), want)
    assert (want == -1).any()


@pytest.mark.parametrize("transition, horizon, grid, episodes, batch", [
    # Waits (horizon 3) on 40 height cells (2 words per set): 1024 episodes on at most
    # 40 x 5 (s, a) in the first step, so colliding writes are certain. With waits the slot
    # scheduler refills ended slots at once, which the NumPy learner's lockstep batches do
    # not: one batch of all episodes runs the same steps in both.
    ("closed_form", 3, 40, 1024, 1024),
    # The hybrid integrator in both flights (start and after a wait), 64 x 5 < 1024.
    ("integrator", 2, 64, 1024, 1024),
    # Horizon 1: every slot ends and restarts at every step, i.e. lockstep batches.
    ("integrator", 1, 64, 2048, 512),
])
def test_numpy_mtable_equals_jax_learner(transition, horizon, grid, episodes, batch):
    # Fed jaxbasin's own per-episode uniforms, the NumPy learner must learn the JAX table
    # bit for bit: same starts, flights, allowed shifts, picks, cells, goal cells, read-then-OR
    # rule and word layout.
    # With waits a second run continues the first one's table (in a single batch the waits
    # only read rows that are written later in the same run).
    setup = MultiSurfaceSetup(transition=transition, horizon=horizon, n_cells=grid,
                                 episodes=episodes, batch=batch)
    want = got = None
    for seed in (7, 8) if horizon > 1 else (7,):
        want = learn_mtable(setup.task(1, 2), setup.mconfig(), episodes, seed=seed,
                            m=None if want is None else want.m)
        got = numpy_m.numpy_mtable(setup, 1, 2, episodes, m=None if got is None else got["m"],
                                   draws=_jax_draws(seed, episodes, horizon))
        assert got["m"].dtype == np.uint32 and got["m"].shape == want.m.shape
        np.testing.assert_array_equal(got["m"], want.m)
        assert got["goal_hits"] == want.goal_hits > 150
        assert got["batch"] == batch and got["episodes"] == episodes
    # The test learned sets of several goal cells, those of waits (shift -1 or 0 from
    # surface 2 at k = 0: ∪_a' M(s', a')) among them.
    # (Horizon 1 on surface 2, ε = 1: each start cell reaches one goal cell.)
    sizes = np.asarray(bitset.popcount(jnp.asarray(got["m"])))
    assert sizes.max() > (1 if horizon > 1 else 0)
    if horizon > 1:
        entry = slice(grid, 2 * grid)  # k = 0, S = 2 (0-based 1)
        assert sizes[entry, 1:3].sum() > 0


def test_numpy_mtable_own_randomness_learns_the_same_basin():
    # With NumPy's generator (the benchmark's path) the episodes differ, but enough of them
    # saturate the closed-form subtask M2->3: the same table as the JAX learner's.
    setup = MultiSurfaceSetup(transition="closed_form", n_cells=32, episodes=8192,
                                 batch=1024)
    want = learn_mtable(setup.task(1, 2), setup.mconfig(), 8192, seed=1).m
    got = numpy_m.numpy_mtable(setup, 1, 2, 8192, seed=3)
    np.testing.assert_array_equal(got["m"], want)
    assert got["episodes_per_s"] > 0 and np.asarray(bitset.any_bits(want)).sum() > 10
