"""``jaxbasin systems``: every registered system, the commands its plans offer (a systems x
commands table), its state layout, actions and default parameters (``--json``: the rows)."""

from __future__ import annotations

import json

from jaxbasin.core.system import system_parameters
from jaxbasin.problems import registry
from jaxbasin.problems.problem import PLAN_COMMANDS


def systems_table() -> list[dict]:
    """One row per system: name, description, the commands its plans offer
    (``Problem.plan``), default parameters, state layout, actions."""
    rows = []
    for problem in registry.problems():
        system = problem.system()
        rows.append({
            "system": problem.name,
            "description": problem.description,
            "commands": [c for c in PLAN_COMMANDS if problem.plan(c) is not None],
            "learned_by": {"q": "jaxbasin learn", "m": "jaxbasin connect",
                           "simulate": "-"}[problem.engine],
            "state": list(system.state_names),
            "actions": int(system.actions.shape[0]) if hasattr(system, "actions") else 0,
            "parameters": system_parameters(system),
        })
    return rows


def _format_value(v) -> str:
    if isinstance(v, list):
        if len(v) > 4:
            return f"{len(v)} values in [{min(v):g}, {max(v):g}]"
        return "(" + ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def commands_matrix(rows: list[dict]) -> str:
    """The systems x commands table: ``x`` where the system's problem has the command's
    plan."""
    width = max(len(r["system"]) for r in rows)
    head = " " * width + "  " + "  ".join(PLAN_COMMANDS)
    lines = [head]
    for r in rows:
        cells = "  ".join(("x" if c in r["commands"] else ".").center(len(c))
                          for c in PLAN_COMMANDS)
        lines.append(f"{r['system']:<{width}}  {cells}".rstrip())
    return "\n".join(lines)


def cmd_systems(args) -> int:
    rows = systems_table()
    if args.json:
        print(json.dumps(rows, indent=2, default=str))
        return 0
    print("Commands each system offers (x: its problem has the command's plan):\n")
    print(commands_matrix(rows))
    print()
    for row in rows:
        print(f"{row['system']}: {row['description']}")
        print(f"  state ({', '.join(row['state'])}), {row['actions']} action(s)")
        for k, v in row["parameters"].items():
            print(f"    {k:<18} {_format_value(v)}")
        print()
    return 0


def add_systems_parser(sub) -> None:
    """Register ``jaxbasin systems`` on the main parser's ``add_subparsers()`` object."""
    p = sub.add_parser("systems", help="list the systems with their parameters and defaults")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.set_defaults(func=cmd_systems)
