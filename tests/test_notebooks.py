"""The notebooks run headless and show figures (issue 17).

Each notebook in ``notebooks/`` is executed with nbclient in a kernel of this interpreter
(a kernel spec written for the test, so a ``python3`` kernel registered elsewhere on the
machine cannot stand in for the venv), and must leave at least one ``image/png`` output:
a figure that was drawn but not shown (e.g. a backend switched to Agg at import) fails.
The notebooks are committed without outputs; that is checked too.

Each notebook also asserts the facts it teaches (plain ``assert`` statements in its code
cells, issue 27), so a notebook that computes nonsense fails here; the last test shows it,
by running one with the start point of an earlier version, a point from which the compass
walker falls.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
KERNEL = "jaxbasin-test"


@pytest.fixture(scope="module")
def kernel_name(tmp_path_factory):
    """A kernel spec that runs this interpreter, first on the Jupyter path."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "jaxbasin test", "language": "python"}))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JUPYTER_PATH", str(root))
        mp.delenv("MPLBACKEND", raising=False)  # the kernel picks its inline backend
        yield KERNEL


def test_there_are_chapter_notebooks():
    names = {p.name for p in NOTEBOOKS}
    assert "quickstart.ipynb" in names and len(names) >= 5, names
    assert "deep_rl_vs_tabular.ipynb" in names  # issue 29: PPO's basin over the tabular one


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and
             (c.outputs or c.execution_count is not None)]
    assert not dirty, f"{path.name}: cells {dirty} carry outputs; clear them before committing"


def execute(nb, path: Path, kernel_name: str) -> float:
    """Run every cell of ``nb`` (read from ``path``) in the test kernel, in the notebook's
    folder, as Jupyter would; returns the seconds it took. A failing cell (an assertion
    included) raises ``nbclient.exceptions.CellExecutionError``."""
    t0 = time.perf_counter()
    nbclient.NotebookClient(nb, kernel_name=kernel_name, timeout=300,
                            resources={"metadata": {"path": str(path.parent)}}).execute()
    return time.perf_counter() - t0


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_shows_figures(path, kernel_name):
    nb = nbformat.read(path, as_version=4)
    seconds = execute(nb, path, kernel_name)
    images = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"
              for o in c.outputs if "image/png" in o.get("data", {})]
    assert images, f"{path.name} drew no figure that a reader would see ({seconds:.1f} s)"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors


def test_a_notebook_whose_fact_is_false_fails(kernel_name):
    """The check can fail: ch2_3 started from (0.21, -0.20) until issue 27, a point from
    which the walker falls at the first step (also in float64), and printed a nonsense gait.
    With that start its status assertion must stop the run, naming the step that fell; it
    stops in the first computing cell, so this costs one step-map compilation (~10 s)."""
    path = NOTEBOOKS[0].parent / "ch2_3_hybrid_simulation.ipynb"
    nb = nbformat.read(path, as_version=4)
    good = "start = (0.21, -0.21)"
    cells = [c for c in nb.cells if c.cell_type == "code" and good in c.source]
    assert len(cells) == 1, f"{path.name} no longer sets `{good}`; update this test"
    cells[0].source = cells[0].source.replace(good, "start = (0.21, -0.20)")
    with pytest.raises(nbclient.exceptions.CellExecutionError) as failed:
        execute(nb, path, kernel_name)
    message = str(failed.value)
    assert "AssertionError" in message and "step 0 from" in message and "fell" in message, \
        message[-2000:]
