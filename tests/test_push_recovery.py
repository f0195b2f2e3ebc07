"""Push recovery of the four-link walker (issue 25, item 1): the standing set on hand-made
states, the reference's independence of the table, and the batched search against a plain
sequential loop.

References: the kinetic energy of a rigid rotation about the pivot foot computed by hand
from the segment table (parallel axes, NumPy); the standing set's clauses on states built
by hand; the search (prefix tree, compaction, hold) against a Python loop over every
sequence, one state at a time, through the same compiled decision (the simulation itself
is tested in tests/test_multilink.py and tests/test_timestepping.py).
"""

from __future__ import annotations

import inspect
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.core.system import GOAL, RUNNING
from jaxbasin.systems.multilink import push_recovery as pr
from jaxbasin.systems.multilink.dynamics import FourLinkWalker

WALKER = FourLinkWalker(fall_contacts=False)


def _rotation_energy_by_hand(w, hip_velocity):
    """KE (J) of the upright stance rotating rigidly about its front foot so that the hip
    moves at ``hip_velocity`` (m/s): ½ ω² Σ (I_i + m_i |r_i − p|²), segments by hand."""
    s = w.segments()
    a, leg = w.stance_angle, s["thigh"].length + s["shank"].length
    hip = np.array([0.0, leg * np.cos(a)])
    foot = np.array([leg * np.sin(a), 0.0])
    omega = hip_velocity / hip[1]
    parts = [(s["torso"], hip + np.array([0.0, s["torso"].com]))]
    for sign in (1.0, -1.0):
        d = np.array([np.sin(sign * a), -np.cos(sign * a)])
        parts.append((s["thigh"], hip + s["thigh"].com * d))
        parts.append((s["shank"], hip + (s["thigh"].length + s["shank"].com) * d))
    return 0.5 * omega ** 2 * sum(g.inertia + g.mass * np.sum((r - foot) ** 2) for g, r in parts)


def _standing(q, v, stand=pr.STANDING):
    return bool(pr.in_standing_set(WALKER, jnp.asarray(q, jnp.float32),
                                   jnp.asarray(v, jnp.float32), stand))


def test_standing_set_on_hand_made_states():
    """At rest in the stance: in; a rigid rotation about the front foot: in below 0.7 J,
    out above (the energy against the hand computation); leaning past 0.05 rad, a foot
    2 mm up, lowered through the ground until the knees touch, or lying on the ground:
    out."""
    q0 = np.asarray(WALKER.stance_q(jnp.float32))
    zero = np.zeros(7)
    assert _standing(q0, zero)
    for hip_velocity in (0.05, 0.1, 0.2, 0.3):
        q, v = pr.pushed_state(WALKER, 0.0, hip_velocity)
        ke = float(pr.kinetic_energy(WALKER, q, v))
        np.testing.assert_allclose(ke, _rotation_energy_by_hand(WALKER, hip_velocity),
                                   rtol=1e-4)
        assert _standing(q, v) == (ke <= 0.7)
    energies = [_rotation_energy_by_hand(WALKER, u) for u in (0.05, 0.3)]
    assert energies[0] < 0.7 < energies[1]  # both sides of the bound were tried
    for lean, inside in ((0.04, True), (0.06, False)):
        q, v = pr.pushed_state(WALKER, lean, 0.0)  # torso turned about the hip, at rest
        assert _standing(q, v) == inside
    lifted = q0.copy()
    lifted[1] += 2e-3
    assert not _standing(lifted, zero)
    assert _standing(lifted, zero, pr.StandingSet(gap=3e-3))
    sunk = q0.copy()
    sunk[1] -= 0.6  # knees 0.5 m above the feet: now below the ground
    assert bool(WALKER.fallen(jnp.asarray(sunk, jnp.float32)))
    assert not _standing(sunk, zero, pr.StandingSet(posture=1.0))
    lying = q0.copy()
    lying[1], lying[2] = 0.0, 1.5  # torso lying back, the hip on the ground
    assert not _standing(lying, zero, pr.StandingSet(posture=1.0, gap=0.1))
    with pytest.raises(ValueError, match="energy"):
        pr.StandingSet(energy=0.0)


def test_tipping_energy_by_hand():
    """The standing set's energy bound is a tenth of the tipping energy: m g (|c − p| − c_y)
    with the centre of mass by hand."""
    s = WALKER.segments()
    a, leg = WALKER.stance_angle, s["thigh"].length + s["shank"].length
    hip_y = leg * np.cos(a)
    m_leg = s["thigh"].mass + s["shank"].mass
    y = (s["torso"].mass * (hip_y + s["torso"].com) + 2 * (
        s["thigh"].mass * (hip_y - s["thigh"].com * np.cos(a))
        + s["shank"].mass * (hip_y - (s["thigh"].length + s["shank"].com) * np.cos(a))))
    y /= s["torso"].mass + 2 * m_leg
    want = 75.0 * 9.81 * (np.hypot(y, leg * np.sin(a)) - y)
    np.testing.assert_allclose(pr.tipping_energy(WALKER), want, rtol=1e-5)
    assert 0.09 < pr.STANDING.energy / want < 0.11


def test_the_reference_takes_no_table():
    """Structural: the reference and the searches it runs take no table (no parameter of
    that kind, every parameter named) and never read a cell, a value or a greedy action."""
    allowed = {"task", "points", "first", "ce_length", "ce_iterations", "ce_population",
               "seed", "horizon", "hold", "chunk", "runner", "states", "actions", "done",
               "length", "iterations", "population", "elite", "smoothing"}
    for fn in (pr.push_reference, pr.exhaustive_search, pr.cross_entropy_search,
               pr.run_sequences, pr.hold_check):
        names = set(inspect.signature(fn).parameters)
        assert names <= allowed, (fn.__name__, names - allowed)
        src = inspect.getsource(fn)
        for word in ("greedy", "cells(", "q0", "table_rollouts", ".cell(", "basin_from_q"):
            assert word not in src, (fn.__name__, word)


def _plain_recovery(runner, x, seq, horizon, hold):
    """One push ``x`` (14,), one sequence: a plain loop of single-state decisions through
    ``runner.step`` (then the standing controller; the hold from the arrival state)."""
    st = runner.start(x[None])
    for k in range(horizon):
        if st.status[0] != RUNNING:
            break
        a = seq[k] if k < len(seq) else runner.stand_action
        st = runner.step(st, np.asarray([a], np.int32))
    if st.status[0] != GOAL:
        return False
    st = jax.tree.map(np.array, st)
    st.status[0] = RUNNING
    for _ in range(hold):
        st = runner.step(st, np.asarray([runner.stand_action], np.int32), hold=True)
        if st.status[0] != RUNNING:
            return False
    return bool(runner.standing(st)[0])


@pytest.mark.slow
def test_batched_search_equals_a_plain_sequential_loop():
    """Every choice of the first two decisions (25 sequences) on three pushes, short
    horizon and hold and a wider standing set (so that some sequences recover and some do
    not): the batched search's verdicts equal the plain loop's, sequence by sequence; the
    cross-entropy search's witnesses recover in the plain loop too; a standing walker at
    rest is held."""
    task = pr.push_recovery_task(steps=10, stand=pr.StandingSet(posture=0.08, energy=3.0))
    runner = pr.DecisionRunner(task, chunk=1)
    # measured with this setting: 15, 10 and 0 of the 25 sequences recover
    pts = pr.push_points(task, np.array([0.1, -0.15, 0.3]), np.array([0.0, 0.1, 1.1]))
    horizon, hold = 8, 4
    ex = pr.exhaustive_search(runner, pts, first=2, horizon=horizon, hold=hold)
    want = np.array([[_plain_recovery(runner, x, seq, horizon, hold)
                      for seq in itertools.product(range(5), repeat=2)] for x in pts])
    np.testing.assert_array_equal(ex["recovered"], want)
    np.testing.assert_array_equal(ex["count"], want.sum(1))
    assert 0 < want.sum() < want.size  # both verdicts occur
    ce = pr.cross_entropy_search(runner, pts, length=3, iterations=2, population=4,
                                 horizon=horizon, hold=hold)
    assert ce["found"].any()
    for x, ok, seq in zip(pts, ce["found"], ce["witness"], strict=True):
        if ok:
            assert _plain_recovery(runner, x, list(seq), horizon, hold)
    q0 = np.asarray(WALKER.stance_q(jnp.float32))
    at_rest = runner.start(np.concatenate([q0, np.zeros(7)])[None].astype(np.float32))
    assert pr.hold_check(runner, at_rest, hold)[0]


def test_basin_figure_shows_the_reference_and_both_read_outs():
    """Three panels: the reference's counts (cross-entropy-only pushes marked), max Q > eps
    and the verified read-out, each titled with its own numbers."""
    from jaxbasin.systems.multilink.plots import plot_push_basin

    rng = np.random.default_rng(0)
    ref = rng.random((4, 5)) < 0.5
    count = np.where(ref, rng.integers(0, 25, (4, 5)), 0)
    val = {"lean": np.linspace(-0.3, 0.3, 4), "velocity": np.linspace(-1, 1, 5),
           "reference": ref, "count": count, "ce_found": ref & (count == 0),
           "learned": np.ones((4, 5), bool), "verified": ref & (count > 10),
           "greedy": np.zeros((4, 5), bool), "precision": 0.25, "recall": 1.0,
           "verified_precision": 1.0, "verified_recall": 0.5, "sequences_per_push": 25}
    fig = plot_push_basin(val)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles[0].startswith(f"reference (no table): {int(ref.sum())} pushes")
    assert titles[1] == "max Q > eps: 20 pushes, precision 0.25, recall 1.00"
    assert titles[2].startswith(f"verified (3 s hold): {int(val['verified'].sum())} pushes")
    assert "3 s" in fig._suptitle.get_text()


def test_quoted_numbers_are_the_results_files():
    """docs/multilink.md, benchmarks/RESULTS.md and the README's figure caption quote
    ``docs/results/push_recovery.json`` (``benchmarks/push_recovery.py --stage report``) and
    ``push_recovery_recall.json``."""
    import json
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    rec = json.loads((root / "docs/results/push_recovery.json").read_text())
    recall = json.loads((root / "docs/results/push_recovery_recall.json").read_text())
    docs = re.sub(r"\s+", " ", (root / "docs/multilink.md").read_text())
    results = re.sub(r"\s+", " ", (root / "benchmarks/RESULTS.md").read_text())
    n_ref, n_known = rec["reference_cells"], recall["summary"]["known_recoverable"]
    assert f"recovers **{n_ref} of {rec['cells']}**" in docs
    assert (f"marks {rec['learned_cells']} of {rec['cells']} cells: precision "
            f"{rec['precision']:.3f}, recall {rec['recall']:.3f}") in docs
    assert (f"leaves {rec['verified_cells']} verified pushes: precision "
            f"{rec['verified_precision']:.3f}, recall {rec['verified_recall']:.3f}") in docs
    ratio = f"{n_ref} / {n_known} = {n_ref / n_known:.3f}"
    assert ratio in docs and ratio in results
    assert f"| pushes recovered (reference) | {n_ref} / {rec['cells']} |" in results
    assert (f"| verified precision / recall / IoU | {rec['verified_precision']:.3f} / "
            f"{rec['verified_recall']:.3f} / {rec['verified_iou']:.3f} |") in results
    readme = re.sub(r"\s+", " ", (root / "README.md").read_text())
    assert (f"left the table-free reference ({n_ref} pushes recovered), middle max Q > eps "
            f"(precision {rec['precision']:.2f}, recall {rec['recall']:.2f}), right the "
            f"verified read-out with its witnesses re-checked (precision "
            f"{rec['verified_precision']:.2f}, recall {rec['verified_recall']:.2f})") in readme
    found = sum(p["found"] for k, p in recall["parts"].items() if "ce_" in k)
    assert n_known == n_ref + found  # the cross-entropy parts found every new push
