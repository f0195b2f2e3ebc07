"""A new system is two files outside the package (issue 11): the damped pendulum of
``examples/damped_pendulum`` is registered, learned and swept through the public API and the
CLI, and the README's "Adding a system" shows exactly those files."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from jaxbasin.problems.registry import get, load_problem_files, names
from jaxbasin.problems.setup import run_experiment
from jaxbasin.problems.sweep import sweep

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "damped_pendulum"
PROBLEM_FILE = EXAMPLE / "problem.py"


def test_the_package_does_not_know_the_pendulum():
    """No file of the package names it: everything it needs came from its two files."""
    hits = [p for p in (ROOT / "jaxbasin").rglob("*.py")
            if "DampedPendulum" in p.read_text() or "damped-pendulum" in p.read_text()]
    assert hits == []


def test_learned_and_swept_through_the_public_api():
    load_problem_files([str(PROBLEM_FILE)])
    assert "damped-pendulum" in names("q")
    setup = get("damped-pendulum").make_setup(grid=(12, 12), episodes=20_000)
    exp = run_experiment(setup)
    # The reference (bang-bang energy pumping, 120 decisions) is a lower bound of the
    # basin: the learned mask, optimistic on coarse cells, contains it (recall 1); the
    # points the greedy policy verifiably pumps up are ones energy pumping pumps up too
    # (precision near 1), and many more than the goal set itself.
    theta, dtheta = setup.slice_states.T
    goal = (np.cos(theta) < -0.95) & (np.abs(dtheta) < 1.0)
    assert 0 < setup.reference.sum() < setup.reference.size  # neither empty nor everything
    assert exp.comparison.recall == 1.0
    assert exp.verified_comparison.precision >= 0.95
    assert exp.verified.sum() > 5 * goal.sum()
    rows = sweep("damped-pendulum", grids=(6, 10), episodes_per_cell=50)
    assert [r.grid for r in rows] == [[6, 6], [10, 10]]


def test_learned_and_swept_through_the_cli(tmp_path):
    env_cmd = [sys.executable, "-m", "jaxbasin.cli.main", "--problems", str(PROBLEM_FILE)]
    run = lambda *a: subprocess.run([*env_cmd, *a], capture_output=True, text=True,  # noqa: E731
                                    cwd=tmp_path, timeout=600)
    res = run("learn", "damped-pendulum", "--grid", "10,10", "--episodes", "20000", "--json",
              "--out", str(tmp_path / "learn"))
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["system"] == "damped-pendulum" and summary["recall"] == 1.0
    assert summary["verified"]["precision"] >= 0.95
    assert (tmp_path / "learn" / "basin.png").exists()
    res = run("sweep", "damped-pendulum", "--grids", "6,8", "--episodes-per-cell", "20",
              "--json", "--out", str(tmp_path / "sweep"))
    assert res.returncode == 0, res.stderr
    assert len(json.loads(res.stdout)["rows"]) == 2
    res = run("systems")
    assert res.returncode == 0 and "damped-pendulum" in res.stdout


def test_problem_files_from_the_environment(tmp_path):
    res = subprocess.run([sys.executable, "-m", "jaxbasin.cli.main", "systems", "--json"],
                         capture_output=True, text=True, timeout=300,
                         env={**os.environ, "JAXBASIN_PROBLEMS": str(PROBLEM_FILE)})
    assert res.returncode == 0, res.stderr
    assert "damped-pendulum" in [r["system"] for r in json.loads(res.stdout)]


def test_readme_example_is_the_two_files():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Adding a system", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert blocks == [(EXAMPLE / "pendulum.py").read_text(), PROBLEM_FILE.read_text()]
    assert len(section.splitlines()) < 125  # the two files and a few lines around them


# -- a built-in system package, copied out of the package and loaded with --problems DIR --

#: How the copied-package test runs each command a plan offers, at a small size (the
#: command line after ``jaxbasin --problems DIR``; {name} is the copy's name, {out} a
#: folder). A plan the copy offers that is missing here fails the test.
SMALL_RUNS = {
    "simulate": ["simulate", "{name}", "--t-final", "2", "--no-exact", "--out", "{out}"],
    "bench": ["bench", "{name}", "--batches", "64", "--episodes", "20", "--repeats", "1",
              "--json"],
    "reproduce": ["reproduce", "{name}", "--quick", "--jobs", "1", "--out", "{out}"],
}


def _copy_system(tmp_path, package: str, old: str, new: str) -> Path:
    """The system package ``package`` copied to ``tmp_path`` with its problem renamed."""
    import shutil

    src = ROOT / "jaxbasin" / "systems" / package
    dst = tmp_path / f"{package}_copy"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
    import ast

    for f in dst.glob("*.py"):
        text = f.read_text()
        own = [n.module for n in ast.walk(ast.parse(text)) if isinstance(n, ast.ImportFrom)
               and (n.module or "").startswith(f"jaxbasin.systems.{package}")]
        assert not own, (f"{f.name} imports its own package by absolute path ({own}): a "
                         "copy would run the built-in modules, not its own")
        f.write_text(text.replace(f'"{old}"', f'"{new}"'))
    return dst


def test_a_copied_system_package_runs_every_command_of_its_plans(tmp_path):
    """The two carts' package, copied to a folder outside jaxbasin and loaded with
    ``--problems DIR``, is a system of its own: every command its plans offer runs through
    the CLI, and what it computes equals the built-in's."""
    import numpy as np

    from jaxbasin.problems.problem import PLAN_COMMANDS

    copy = _copy_system(tmp_path, "two_carts", "two-carts", "two-carts-copy")
    base = [sys.executable, "-m", "jaxbasin.cli.main", "--problems", str(copy)]

    def run(*args):
        res = subprocess.run([*base, *args], capture_output=True, text=True, cwd=tmp_path,
                             timeout=900)
        assert res.returncode == 0, (args, res.stderr[-3000:])
        return res

    listed = json.loads(run("systems", "--json").stdout)
    rows = {r["system"]: r for r in listed}
    assert "two-carts-copy" in rows and "two-carts" in rows
    offered = {c for c in PLAN_COMMANDS if c in rows["two-carts-copy"]["commands"]}
    assert offered == {c for c in PLAN_COMMANDS if c in rows["two-carts"]["commands"]}
    assert offered <= set(SMALL_RUNS), f"no small run for {offered - set(SMALL_RUNS)}"
    assert offered, "the copy offers no command"
    for command in sorted(offered):
        outs = {}
        for name in ("two-carts", "two-carts-copy"):
            out = tmp_path / f"{command}-{name}"
            res = run(*[a.format(name=name, out=out) for a in SMALL_RUNS[command]])
            outs[name] = (out, res)
        (a, ra), (b, rb) = outs["two-carts"], outs["two-carts-copy"]
        if command == "simulate":
            ta, tb = np.load(a / "trajectory.npz"), np.load(b / "trajectory.npz")
            assert sorted(ta.files) == sorted(tb.files)
            for k in ta.files:
                assert np.array_equal(ta[k], tb[k]), k
        elif command == "bench":
            ja, jb = json.loads(ra.stdout), json.loads(rb.stdout)
            ja, jb = (ja[0] if isinstance(ja, list) else ja), (jb[0] if isinstance(jb, list)
                                                               else jb)
            assert jb["system"] == "two-carts-copy"
            assert sorted(ja) == sorted(jb) and ja["batch"] == jb["batch"]
        elif command == "reproduce":
            ra_, rb_ = (json.loads((d / "reproduce.json").read_text()) for d in (a, b))
            na = [e["numbers"] for e in ra_["experiments"]]
            nb = [e["numbers"] for e in rb_["experiments"]]
            assert na and na == nb
