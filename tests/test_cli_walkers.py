"""``jaxbasin simulate`` for the walkers and ``jaxbasin gait`` (issue 15 item 5).

The gait commands are checked against an independent scipy computation of the ODE walker
(solve_ivp at rtol = atol = 1e-12 with the heel strike located as an event, and a root
solve of P(z) = z), not against numbers from the library itself.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import root
from walker_oracle import passive_step_map

from jaxbasin.cli.main import main

GAMMA = 0.009


def scipy_step(z, gamma=GAMMA):
    """The ODE walker's step map written independently of the library
    (``walker_oracle.passive_step_map``, as tests/test_compass_walker.py's, at
    rtol = atol = 1e-12): post-strike (θ, θ') to the next one, and the step's period."""
    return passive_step_map(z, gamma, rtol=1e-12, max_step=0.05)


@pytest.fixture(scope="module")
def scipy_gait():
    """(z*, period, eigenvalues of a central-difference Jacobian, step 1e-5) by scipy."""
    sol = root(lambda z: scipy_step(z)[0] - z, [0.2, -0.2], tol=1e-13)
    assert sol.success
    z = sol.x
    d = 1e-5
    jac = np.column_stack([(scipy_step(z + d * e)[0] - scipy_step(z - d * e)[0]) / (2 * d)
                           for e in np.eye(2)])
    return z, scipy_step(z)[1], np.sort_complex(np.linalg.eigvals(jac))


def _gait_json(capsys, *argv):
    assert main(["gait", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_four_link_stands_at_rest(tmp_path, capsys):
    from jaxbasin.systems.multilink.dynamics import FourLinkWalker

    out = tmp_path / "four"
    assert main(["simulate", "four-link", "--t-final", "0.1", "--out", str(out)]) == 0
    d = np.load(out / "trajectory.npz")
    w = FourLinkWalker()
    n = int(round(0.1 / 5e-3)) + 1
    assert d["t"].shape == (n,)
    assert d["q"].shape == d["v"].shape == (n, w.n_dof)
    assert d["contacts"].shape == (n, len(w.contact_names)) and d["contacts"].dtype == bool
    assert d["residual"].shape == d["status"].shape == (n,) and float(d["dt"]) == 5e-3
    np.testing.assert_allclose(d["q"][0], np.asarray(w.stance_q()), atol=0)
    assert not d["v"][0].any()
    feet = [w.contact_names.index("foot1"), w.contact_names.index("foot2")]
    assert d["contacts"][1:, feet].all()  # both feet closed at every step
    assert not d["contacts"][1:, 2:].any()  # no knee, hip or shoulder contact
    assert (d["status"] == 0).all()
    # standing: the joints sag by ~2e-3 rad into the holding PD, the torso stays upright
    assert np.abs(d["q"] - d["q"][0]).max() < 1e-2 and np.abs(d["q"][:, 2]).max() < 1e-4
    assert (out / "walk.png").stat().st_size > 0
    settings = json.loads((out / "summary.json").read_text())  # as every simulate
    assert settings["system"] == "four-link" and settings["steps"] == n - 1
    assert settings["unsolved_steps"] == 0 and len(settings["state"]) == 2 * w.n_dof


def test_simulate_rejects_a_bad_state_and_dt(tmp_path, capsys):
    out = str(tmp_path / "x")
    assert main(["simulate", "four-link", "--state", "1,2,3", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "--state" in err and "14" in err and "hip1" in err
    assert main(["simulate", "compass-contact", "--state", ",".join(["nan"] * 8),
                 "--out", out]) == 2
    assert "--state" in capsys.readouterr().err
    assert main(["simulate", "seven-link", "--dt", "0.5", "--out", out]) == 2
    assert "--dt" in capsys.readouterr().err
    assert main(["gait", "compass-walker", "--slope", "-0.1"]) == 2
    assert "--slope" in capsys.readouterr().err
    assert not (tmp_path / "x" / "trajectory.npz").exists()


def test_gait_compass_walker_matches_scipy(capsys, scipy_gait):
    """The issue's done-when: the ODE walker's gait to 1e-6 of the scipy computation."""
    z, period, ev = scipy_gait
    g = _gait_json(capsys, "compass-walker")
    assert g["system"] == "compass-walker" and g["slope"] == GAMMA
    assert abs(g["theta"] - z[0]) < 1e-6 and abs(g["dtheta"] - z[1]) < 1e-6
    assert abs(g["period"] - period) < 1e-6
    got = np.sort_complex([complex(e["real"], e["imag"]) for e in g["eigenvalues"]])
    np.testing.assert_allclose(got, ev, atol=1e-4)


def test_gait_compass_contact_near_the_ode_gait(capsys, scipy_gait):
    """The time-stepped walker's gait (default dt 1e-3 τ) within 1e-2 of the ODE walker's,
    found from a guess 3e-2 away from it (the averaged iteration contracts by ~0.5 per
    step, so 8 iterations end within ~1e-4 of the fixed point; the map is compiled once for
    the iteration and the finite differences)."""
    z, period, ev = scipy_gait
    guess = (0.23, -0.23)
    assert abs(guess[0] - z[0]) > 2e-2 and abs(guess[1] - z[1]) > 2e-2
    g = _gait_json(capsys, "compass-contact", "--guess", "0.23,-0.23", "--max-iter", "8")
    assert g["dt"] == 1e-3
    assert abs(g["theta"] - z[0]) < 1e-2 and abs(g["dtheta"] - z[1]) < 1e-2
    assert abs(g["period"] - period) < 5e-2
    assert "finite-difference" in g["eigenvalues_method"]
    got = np.array([complex(e["real"], e["imag"]) for e in g["eigenvalues"]])
    # An estimate (docs/compass_contact.md): a stable gait, modulus near the ODE walker's.
    assert np.abs(got).max() < 1 and abs(np.abs(got).max() - np.abs(ev).max()) < 0.15


def test_gait_report_and_record_format(capsys):
    """The printed report and the ``--json`` record of ``jaxbasin gait`` (the generic part,
    ``problems.gait``), line by line, for a stub ``find``."""
    from types import SimpleNamespace

    from jaxbasin.problems.gait import run_gait

    gait = {"theta": 0.2, "dtheta": -0.2, "period": 3.8, "iterations": 3, "change": 1e-4,
            "eigenvalues": [complex(-0.2, 0.5), complex(-0.2, -0.5)],
            "eigenvalues_method": "stub"}
    args = SimpleNamespace(slope=0.009, dt=1e-3, tol=1e-6, max_iter=25, guess=None,
                           json=False)
    run = dict(find=lambda *a: gait, default_guess=lambda slope: (0.25, -0.25))
    assert run_gait(SimpleNamespace(name="sys"), args, **run) == 0
    assert capsys.readouterr().out == (
        "sys, slope 0.009 rad, dt 0.001 τ: period-one gait just after a heel strike\n"
        "  theta   0.2000000000 rad\n"
        "  dtheta  -0.2000000000 rad/τ\n"
        "  period  3.8000000000 τ\n"
        "  eigenvalues  -0.20000 - 0.50000i, -0.20000 + 0.50000i  (modulus 0.53852; stub)\n"
        "  iterations 3, last |P(z) - z| 0.0001\n")
    args.json = True
    assert run_gait(SimpleNamespace(name="sys"), args, **run) == 0
    record = json.loads(capsys.readouterr().out)
    assert list(record) == ["system", "slope", "dt", "theta", "dtheta", "period",
                            "eigenvalues", "eigenvalues_method", "iterations", "change",
                            "guess", "tol", "max_iter"]
    assert record["eigenvalues"] == [{"real": -0.2, "imag": -0.5}, {"real": -0.2, "imag": 0.5}]
    assert record["guess"] == [0.25, -0.25] and record["max_iter"] == 25
