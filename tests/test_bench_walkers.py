"""The walkers' throughput benchmark (``jaxbasin bench compass-contact four-link
seven-link``) and the hand-vectorized NumPy twin of the three-contact walker's step."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.systems.compass_contact import numpy_twin as nc
from jaxbasin.systems.compass_contact.dynamics import CompassContact
from jaxbasin.systems.compass_contact.stepper import (
    contact_walker_settings,
    walker_state,
    walker_step,
)


def _random_states(walker, n, seed):
    rng = np.random.default_rng(seed)
    q = np.stack([rng.uniform(-0.5, 0.5, n), rng.uniform(0.0, 0.05, n),
                  rng.uniform(-1.0, 1.0, n), rng.uniform(-1.0, 1.0, n)], 1)
    v = rng.uniform(-2.0, 2.0, (n, 4))
    return q, v, rng.uniform(-15.0, 15.0, n)


@pytest.mark.parametrize("frame", ["leg", "slope"])
def test_closed_form_model_equals_the_ad_model(x64, frame):
    """The twin's hand-derived M(q), h(q, v) with hip torque, W_N, W_T equal the model's
    (AD) ones."""
    walker = CompassContact(slope=0.05, leg_mass=0.1, contact_frame=frame)
    twin = nc.NumpyCompassContact(walker, contact_walker_settings())
    q, v, torque = _random_states(walker, 64, 0)

    @jax.jit
    def model(q, v, torque):
        u = jax.vmap(lambda t: walker.hip_torque(t, jnp.float64))(torque)
        w = jnp.concatenate([jax.vmap(walker.normal_directions)(q),
                             jax.vmap(walker.tangent_directions)(q)], axis=2)
        return jax.vmap(walker.mass_matrix)(q), jax.vmap(walker.forces)(q, v, u), w

    mass, force, w = model(jnp.asarray(q), jnp.asarray(v), jnp.asarray(torque))
    np.testing.assert_allclose(twin.mass_matrix(q.T).transpose(2, 0, 1), mass, atol=1e-13)
    np.testing.assert_allclose(twin.forces(q.T, v.T, torque).T, force, atol=1e-12)
    np.testing.assert_allclose(twin.directions(q.T).transpose(2, 0, 1), w, atol=1e-14)


@jax.jit
def _jax_steps(walker, settings, state, u):
    step = jax.vmap(lambda s, u: walker_step(walker, settings, s, u, swap=False)[0])

    def body(s, _):
        s = step(s, u)
        return s, (s.ts.closed, s.ts.status, s.armed, s.ts.impulse_n, s.ts.impulse_t)

    return jax.lax.scan(body, state, None, length=300)


@pytest.mark.parametrize("friction", [2.0, 0.15])
def test_numpy_twin_equals_the_jax_stepper(x64, friction):
    """300 steps (dt = 1e-2 τ, 20 sweeps) from slice states and random states, with hip
    torques up to ±15: the same contact modes, statuses and latch at every step, the same
    states at the end; the runs include heel strikes, falls (hip contact), sliding feet
    (μ = 0.15) and UNSOLVED steps."""
    walker = CompassContact(friction=friction)
    settings = contact_walker_settings(dt=1e-2)
    rng = np.random.default_rng(1)
    n = 96
    qs, vs = walker.slice_to_state(jnp.asarray(rng.uniform(0.05, 0.6, n)),
                                   jnp.asarray(rng.uniform(-1.2, -0.1, n)))
    qr, vr, _ = _random_states(walker, n, 2)
    q = np.concatenate([np.asarray(qs), qr])
    v = np.concatenate([np.asarray(vs), vr])
    torque = np.concatenate([rng.uniform(-15.0, 15.0, n), np.zeros(n // 2),
                             rng.choice([-15.0, 15.0], n - n // 2)])
    u = jax.vmap(lambda t: walker.hip_torque(t, jnp.float64))(jnp.asarray(torque))
    s0 = jax.vmap(lambda q, v: walker_state(walker, q, v))(jnp.asarray(q), jnp.asarray(v))
    final, (closed, status, armed, lam_n, lam_t) = _jax_steps(walker, settings, s0, u)

    twin = nc.NumpyCompassContact(walker, settings)
    s = twin.initial(q, v)
    np.testing.assert_array_equal(s["armed"], np.asarray(s0.armed))
    slid = 0
    for k in range(300):
        s = twin.step(s, torque)
        np.testing.assert_array_equal(s["closed"], np.asarray(closed[k]), err_msg=f"step {k}")
        np.testing.assert_array_equal(s["status"], np.asarray(status[k]), err_msg=f"step {k}")
        np.testing.assert_array_equal(s["armed"], np.asarray(armed[k]), err_msg=f"step {k}")
        ln, lt = np.asarray(lam_n[k]), np.asarray(lam_t[k])
        slid += int(np.sum((ln > 1e-6) & np.isclose(np.abs(lt), friction * ln, rtol=1e-9)))
    scale = 1.0 + np.abs(np.asarray(final.ts.v))
    np.testing.assert_allclose(s["q"].T, final.ts.q, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(s["v"].T / scale, np.asarray(final.ts.v) / scale, atol=1e-7)
    np.testing.assert_allclose(s["impulse_n"].T, final.ts.impulse_n, atol=1e-6)
    bits = np.bitwise_or.reduce(np.asarray(closed), axis=None)
    assert bits == 7  # stance, swing (heel strikes) and hip (falls) all closed somewhere
    assert np.any((np.asarray(closed) & 6) == 6)  # the hip closing with the swing foot down
    if friction < 1.0:
        assert slid > 0  # sliding contacts were solved


def test_compass_contact_bench_end_to_end(capsys):
    """``jaxbasin bench compass-contact`` at a tiny size reports JAX and twin figures."""
    from jaxbasin.cli.main import main

    assert main(["bench", "compass-contact", "--batch", "64", "--episodes", "1",
                 "--repeats", "1", "--json"]) == 0
    import json

    (rec,) = json.loads(capsys.readouterr().out)
    assert rec["system"] == "compass-contact" and rec["kind"] == "decisions"
    assert rec["decisions_per_s"] > 0 and rec["baselines"]["numpy_twin"] > 0
    assert rec["ratios"]["jax/numpy_twin"] > 0
    assert rec["steps_per_decision"] == 31 and rec["sweeps"] == 20
    r = rec["per_batch"][0]
    assert r["numpy_instance_steps_per_s"] == pytest.approx(31 * r["numpy_decisions_per_s"])


def test_twin_decision_equals_the_task_step():
    """With ``decision=True`` the twin is the learning task's decision (outcome and freeze
    included): float32, 64 walkers, 2 decisions, the bench's own JAX runner."""
    task = nc.bench_task(64)
    run, _ = nc.jax_runner(task, 64, 2)
    points, actions = nc.initial_batch(task, 64, seed=3)
    final = run(task, jnp.asarray(points), jnp.asarray(actions))
    twin = nc.NumpyCompassContact(task.system, task.settings, decision=True)
    s = twin.run(twin.initial(points[:, :4], points[:, 4:]), nc.task_torques(task, actions),
                 2 * task.steps)
    assert np.mean(s["status"] == np.asarray(final.ts.status)) >= 0.95
    same = s["status"] == np.asarray(final.ts.status)
    np.testing.assert_allclose(s["q"].T[same], np.asarray(final.ts.q)[same], atol=1e-3)


def test_multilink_benches_end_to_end(capsys):
    """``jaxbasin bench four-link`` at a tiny size (JAX only, no twin); seven-link runs the
    same code on another walker (``multilink_task``) and is listed."""
    from jaxbasin.cli.main import main
    from jaxbasin.problems.bench import bench_systems

    assert {"compass-contact", "four-link", "seven-link"} <= set(bench_systems())
    assert main(["bench", "four-link", "--batch", "4", "--episodes", "1",
                 "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert "four-link: 1 decisions of 20 Moreau steps, 100 sweeps" in out
