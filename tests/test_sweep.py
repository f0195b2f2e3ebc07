import json

import pytest

from jaxbasin.problems.sweep import sweep
from jaxbasin.systems.compass_walker.problem import sweep_counts as walker_counts


def test_cubic_sweep_converges_towards_the_analytic_basin():
    """Controlled cubic system (umax = 0.3 < 0.385: the basin edge x_c ≈ -0.38 lies inside
    the window): finer grids straddle the edge with relatively fewer cells."""
    rows = sweep("cubic", grids=(8, 32), episodes_per_cell=100)
    assert [r.grid for r in rows] == [[8, 8], [32, 32]]
    assert rows[1].iou > rows[0].iou
    assert rows[1].iou > 0.9
    assert all(r.recall > 0.95 for r in rows)


def test_walker_counts_follow_the_thesis_proportions():
    assert walker_counts(24) == (24, 24, 17, 17)
    assert walker_counts(48)[2] % 2 == 1


def test_sweep_rejects_bad_input():
    with pytest.raises(ValueError, match="grids"):
        sweep("cubic", grids=(1,))
    with pytest.raises(ValueError, match="sweep knows"):
        sweep("gridworld")


def test_cli_sweep_json(tmp_path, capsys):
    from jaxbasin.cli.main import main

    assert main(["sweep", "cubic", "--grids", "8,16", "--episodes-per-cell", "20",
                 "--out", str(tmp_path), "--json"]) == 0
    table = json.loads(capsys.readouterr().out)
    assert len(table["rows"]) == 2 and (tmp_path / "sweep.png").exists()
