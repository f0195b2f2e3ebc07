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


def _gait_run(capsys, *argv):
    """``(exit status, record)`` of ``jaxbasin gait ... --json``."""
    rc = main(["gait", *argv, "--json"])
    return rc, json.loads(capsys.readouterr().out)


def test_gait_compass_contact_near_the_ode_gait(capsys, scipy_gait):
    """``jaxbasin gait compass-contact`` (Newton on the step map with located strikes)
    converges from its default start and from the ODE gait (scipy) to the same point
    within the uncertainties it states; its Richardson estimate of the dt -> 0 gait is the
    ODE walker's within its stated uncertainty plus the model's O(β) difference (the feet
    weigh β = 1e-5 of the hip; the ODE walker is β = 0; a bound of 1 × β per quantity:
    docs/compass_contact.md measures ~0.15 β on θ and ~0.5 β on the period); the
    eigenvalues are the ODE walker's within the finite-difference method's error."""
    z, period, ev = scipy_gait
    rc, g = _gait_run(capsys, "compass-contact", "--richardson-levels", "0")
    assert rc == 0 and g["converged"] is True and g["dt"] == 1e-3
    assert "dt_limit" not in g
    ode_start = f"{z[0]:.12f},{z[1]:.12f}"
    rc, h = _gait_run(capsys, "compass-contact", "--guess", ode_start,
                      "--richardson-levels", "0")
    assert rc == 0 and h["converged"] is True
    assert g["uncertainty"] <= g["tol"] and h["uncertainty"] <= h["tol"]
    both = g["uncertainty"] + h["uncertainty"]
    assert abs(g["theta"] - h["theta"]) <= both and abs(g["dtheta"] - h["dtheta"]) <= both
    # the plain time-stepped map's gait is 3e-4 off (issue 25); this one, by O(β) only
    beta = 1e-5
    assert abs(g["theta"] - z[0]) < 2 * beta and abs(g["dtheta"] - z[1]) < 2 * beta
    got = np.sort_complex([complex(e["real"], e["imag"]) for e in g["eigenvalues"]])
    # the method's own error on the exact ODE map is 1.1e-3 (gait.step_map_eigenvalues)
    np.testing.assert_allclose(got, ev, atol=1e-2)
    # dt -> 0 from dt = 4e-3, 2e-3, 1e-3 (cheaper than the default's 1e-3 to 2.5e-4)
    rc, r = _gait_run(capsys, "compass-contact", "--dt", "4e-3", "--guess", ode_start)
    lim = r["dt_limit"]
    assert rc == 0 and r["converged"] is True and lim["converged"] is True
    assert [x["dt"] for x in lim["levels"]] == [4e-3, 2e-3, 1e-3]
    assert abs(lim["theta"] - z[0]) <= lim["uncertainty"] + beta
    assert abs(lim["dtheta"] - z[1]) <= lim["uncertainty"] + beta
    assert abs(lim["period"] - period) <= lim["period_uncertainty"] + beta
    # the gait at the default dt lies within the limit's error bars of the finer levels
    assert abs(lim["levels"][-1]["theta"] - g["theta"]) <= both + 1e-12


def test_gait_compass_contact_unconverged_says_so(capsys):
    """An iteration stopped before it converged is reported as such: ``"converged":
    false`` and exit status 1; ``--allow-unconverged`` exits 0 with the same record."""
    argv = ("compass-contact", "--dt", "4e-3", "--max-iter", "1", "--richardson-levels", "0")
    rc, g = _gait_run(capsys, *argv)
    assert rc == 1 and g["converged"] is False and g["iterations"] == 1
    assert g["uncertainty"] > g["tol"]
    rc, h = _gait_run(capsys, *argv, "--allow-unconverged")
    assert rc == 0 and h["converged"] is False and h["theta"] == g["theta"]
    assert main(["gait", "compass-contact", "--richardson-levels", "1"]) == 2


def test_gait_report_and_record_format(capsys):
    """The printed report and the ``--json`` record of ``jaxbasin gait`` (the generic part,
    ``problems.gait``), line by line, for a stub ``find``."""
    from types import SimpleNamespace

    from jaxbasin.problems.gait import run_gait

    gait = {"theta": 0.2, "dtheta": -0.2, "period": 3.8, "iterations": 3, "change": 1e-4,
            "eigenvalues": [complex(-0.2, 0.5), complex(-0.2, -0.5)],
            "eigenvalues_method": "stub", "converged": True, "uncertainty": 2e-5}
    args = SimpleNamespace(slope=0.009, dt=1e-3, tol=1e-6, max_iter=25, guess=None,
                           json=False, allow_unconverged=False)
    run = dict(find=lambda *a: gait, default_guess=lambda slope: (0.25, -0.25))
    assert run_gait(SimpleNamespace(name="sys"), args, **run) == 0
    assert capsys.readouterr().out == (
        "sys, slope 0.009 rad, dt 0.001 τ: period-one gait just after a heel strike\n"
        "  theta   0.2000000000 rad\n"
        "  dtheta  -0.2000000000 rad/τ\n"
        "  period  3.8000000000 τ\n"
        "  uncertainty  2e-05 (theta, dtheta)\n"
        "  eigenvalues  -0.20000 - 0.50000i, -0.20000 + 0.50000i  (modulus 0.53852; stub)\n"
        "  iterations 3, last |P(z) - z| 0.0001\n")
    args.json = True
    assert run_gait(SimpleNamespace(name="sys"), args, **run) == 0
    record = json.loads(capsys.readouterr().out)
    assert list(record) == ["system", "slope", "dt", "theta", "dtheta", "period",
                            "converged", "uncertainty", "eigenvalues", "eigenvalues_method",
                            "iterations", "change", "guess", "tol", "max_iter"]
    assert record["eigenvalues"] == [{"real": -0.2, "imag": -0.5}, {"real": -0.2, "imag": 0.5}]
    assert record["guess"] == [0.25, -0.25] and record["max_iter"] == 25
    # not converged: said in the report and the record, exit 1 unless allowed
    gait.update(converged=False, extra={"note": 1})
    assert run_gait(SimpleNamespace(name="sys"), args, **run) == 1
    out = capsys.readouterr()
    record = json.loads(out.out)
    assert record["converged"] is False and record["note"] == 1
    assert "did not converge" in out.err and "--allow-unconverged" in out.err
    args.json = False
    assert run_gait(SimpleNamespace(name="sys"), args, **run) == 1
    assert capsys.readouterr().out.splitlines()[-1].endswith("NOT CONVERGED (not a gait)")
    args.allow_unconverged = True
    assert run_gait(SimpleNamespace(name="sys"), args, **run) == 0
