"""A new system is two files outside the package (issue 11): the damped pendulum of
``examples/damped_pendulum`` is registered, learned and swept through the public API and the
CLI, and the README's "Adding a system" shows exactly those files."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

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
    # The goal set is in the basin (recall 1), and learning finds more than it: states
    # from which the weak motor pumps the pendulum up.
    assert exp.comparison.recall == 1.0
    assert exp.mask.sum() > 2 * setup.reference.sum()
    assert exp.verified.sum() > setup.reference.sum()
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
    assert len(section.splitlines()) < 90
