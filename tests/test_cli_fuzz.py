"""Random option values (types, signs, NaN, inf, huge, empty) for every sub-command: each
command line either is refused with status 2 and one ``jaxbasin: error:`` line, or reaches
the point where it would start computing; never a traceback (issue 12).

``main`` runs in-process (a subprocess costs seconds of JAX import per case). The functions
that would learn, sweep, benchmark or connect are replaced by a stub that stops the command
there, so that every accepted command line costs nothing; a few accepted ones then really
run, at tiny sizes. Fixed seed, bounded number of cases.
"""

from __future__ import annotations

import random

import pytest

VALUES = ["0", "-1", "1", "2", "3", "16", "64", "nan", "inf", "-inf", "1e3", "1.5", "",
          "abc", "9" * 25, str(2**31), str(2**63), str(2**63 - 1), "2,3", "0,0", ",",
          "thesis", "-0", " 5", "1e-300", "2,3,1,2", "4,4", "1,1,1,1", "3,6", "0.8,1,1.25"]
CASES = 400


class Reached(BaseException):
    """Raised by the stubs: the command line was accepted and would compute now."""


def _stop(*args, **kwargs):
    raise Reached


def _value(rng):
    return rng.choice(VALUES)


def _learn(rng):
    argv = ["learn", rng.choice(["gridworld", "cubic", "compass-walker", "pogo", ""])]
    for opt in ("--episodes", "--batch", "--grid", "--horizon", "--seed", "--devices",
                "--num-processes", "--process-id"):
        if rng.random() < 0.35:
            argv += [opt, _value(rng)]
    for flag in ("--passive", "--no-pd", "--resume", "--force", "--json"):
        if rng.random() < 0.2:
            argv.append(flag)
    return argv


def _sweep(rng):
    argv = ["sweep", rng.choice(["cubic", "compass-walker", "gridworld"])]
    for opt in ("--grids", "--episodes-per-cell", "--seed"):
        if rng.random() < 0.5:
            argv += [opt, _value(rng)]
    return argv


def _bench(rng):
    argv = ["bench", *rng.sample(["compass-walker", "cubic", "gridworld",
                                  "multi-surface-ball", "pogo"], rng.randint(0, 2))]
    for opt in ("--batch", "--devices", "--repeats", "--episodes", "--scipy-episodes",
                "--slope", "--interval", "--substeps", "--horizon", "--flight"):
        if rng.random() < 0.3:
            argv += [opt, rng.choice(VALUES + ["closed_form", "closed-form", "integrator"])]
    if rng.random() < 0.2:
        argv.append("--no-baselines")
    return argv


def _connect(rng):
    argv = ["connect", "multi-surface-ball"]
    if rng.random() < 0.9:
        argv += ["--sequence", rng.choice(VALUES + ["2,3", "1,2,3,1", "2,2", "3,1"])]
    for opt in ("--restitution", "--levels", "--horizon", "--grid", "--episodes", "--seed",
                "--transition", "--restitution-law"):
        if rng.random() < 0.3:
            argv += [opt, rng.choice(VALUES + ["closed_form", "height", "velocity"])]
    if rng.random() < 0.3:
        argv.append("--cyclic")
    return argv


def _systems(rng):
    return ["systems"] + (["--json"] if rng.random() < 0.5 else []) + (
        [_value(rng)] if rng.random() < 0.3 else [])


@pytest.fixture
def cli(monkeypatch, tmp_path, capsys):
    """``run(argv) -> (status, stderr)`` with the compute entry points stubbed."""
    import jaxbasin.cli.learn as cli_mod
    import jaxbasin.problems.bench
    import jaxbasin.problems.sweep
    import jaxbasin.systems.multi_surface_ball.connect_run
    from jaxbasin.cli.main import main
    from jaxbasin.problems.registry import names

    real_setup = cli_mod.make_setup

    def make_setup(system, **kw):
        if system not in names("q"):
            return real_setup(system, **kw)  # the unknown-system error
        raise Reached

    monkeypatch.setattr(cli_mod, "make_setup", make_setup)
    monkeypatch.setattr(jaxbasin.problems.sweep, "sweep", _stop)
    monkeypatch.setattr(jaxbasin.problems.bench, "bench_system", _stop)
    monkeypatch.setattr(jaxbasin.systems.multi_surface_ball.connect_run, "load_or_learn", _stop)
    monkeypatch.chdir(tmp_path)  # default output folders land here
    import os

    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", ""))  # --devices sets it

    def run(argv):
        try:
            status = main(argv)
        except SystemExit as e:
            status = e.code
        except Reached:
            status = "reached"
        captured = capsys.readouterr()
        return status, captured.err
    return run


def test_random_option_values_never_end_in_a_traceback(cli):
    rng = random.Random(12)
    makers = [_learn, _sweep, _bench, _connect, _systems]
    seen = {0: 0, 2: 0, "reached": 0}
    for i in range(CASES):
        argv = makers[i % len(makers)](rng)
        status, err = cli(argv)  # any other exception fails the test here
        assert "Traceback" not in err, (argv, err)
        assert status in seen, (argv, status, err)
        seen[status] += 1
        if status == 2:
            errors = [ln for ln in err.splitlines() if ln.startswith("jaxbasin: error:")]
            assert len(errors) == 1, (argv, err)
    # the fuzz exercised both sides of the checks
    assert seen[2] > CASES // 4 and seen["reached"] > CASES // 40, seen


def test_accepted_random_values_run(tmp_path, capsys):
    """A few accepted random values really run (tiny gridworld runs, seeds up to 2^63-1)."""
    from jaxbasin.cli.main import main

    rng = random.Random(3)
    for k, seed in enumerate([0, 2**32, 2**63 - 1, rng.randrange(2**63)]):
        argv = ["learn", "gridworld", "--episodes", "64", "--batch", "16", "--seed",
                str(seed), "--out", str(tmp_path / f"r{k}"), "--json"]
        assert main(argv) == 0, capsys.readouterr().err
        err = capsys.readouterr().err
        assert "Traceback" not in err and "error" not in err
