import json

from jaxbasin.cli import main
from jaxbasin.systems import SYSTEMS


def test_systems_lists_every_system_with_defaults(capsys):
    assert main(["systems", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["system"] for r in rows] == list(SYSTEMS)
    walker = next(r for r in rows if r["system"] == "compass-walker")
    assert walker["parameters"]["slope"] == 0.009
    assert walker["actions"] == 19
    assert main(["systems"]) == 0
    assert "multi-surface-ball" in capsys.readouterr().out
