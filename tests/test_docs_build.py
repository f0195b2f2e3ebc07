"""The documentation site and its API reference build in strict mode (issue 17).

``mkdocs build --strict`` renders docs/ and the API reference (docs/api/, mkdocstrings from
the docstrings); any warning fails it: a cross-reference to an object that does not exist,
a module that cannot be found, a malformed docstring section. Skipped only where the docs
tools are not installed (they are in the ``dev`` extra, so CI runs it).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings")
pytest.importorskip("mkdocstrings_handlers.python")
yaml = pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parent.parent


def _build(config: Path, site: Path, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "-f", str(config), "--site-dir", str(site)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_site_and_api_reference_build_strict(tmp_path):
    run = _build(ROOT / "mkdocs.yml", tmp_path / "site", ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    page = (tmp_path / "site" / "api" / "learn" / "index.html").read_text()
    # the reference is generated from the docstrings: a function's own words appear
    assert 'id="jaxbasin.learn.qlearning.learn"' in page
    assert "Run <code>episodes</code> episodes of batched Q-learning" in page


def test_every_subpackage_has_an_api_page():
    pages = "\n".join(p.read_text() for p in (ROOT / "docs" / "api").glob("*.md"))
    packages = sorted(p.parent.name for p in (ROOT / "jaxbasin").glob("*/__init__.py"))
    missing = [name for name in packages if f"::: jaxbasin.{name}\n" not in pages + "\n"]
    assert not missing, f"docs/api/ has no page for jaxbasin.{missing}"


def test_a_broken_docstring_reference_fails_the_build(tmp_path):
    """The same handler settings on a module whose docstring cross-references an object
    that does not exist: the strict build must fail and name it."""
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "index.md").write_text("# broken\n\n::: broken_module\n")
    (tmp_path / "broken_module.py").write_text(
        '"""A module."""\n\n\ndef f(x):\n    """Uses [g][broken_module.no_such_function].\n\n'
        '    Args:\n      x: a number.\n    """\n    return x\n')
    config.update(docs_dir="docs", nav=["index.md"])
    handler = config["plugins"][1]["mkdocstrings"]["handlers"]["python"]
    handler["paths"] = [str(tmp_path)]
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config))
    run = _build(tmp_path / "mkdocs.yml", tmp_path / "site", tmp_path)
    assert run.returncode != 0
    assert "no_such_function" in run.stdout + run.stderr
