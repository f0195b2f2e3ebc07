"""``jaxbasin systems``: every registered system, the commands its plans offer (a systems x
commands table), its state layout, actions and default parameters (``--json``: the rows)."""

from __future__ import annotations

import json

from jaxbasin.core.system import system_parameters
from jaxbasin.problems import registry
from jaxbasin.problems.problem import PLAN_COMMANDS


def state_layout(system) -> list[str]:
    """The names of the state's entries. A mechanical system (``n_dof`` generalized
    coordinates) that names only its coordinates q has the state (q, q'): the rates are
    added as ``name'``."""
    names = list(system.state_names)
    if getattr(system, "n_dof", None) == len(names):
        names += [f"{n}'" for n in names]
    return names


def action_count(problem, system) -> int:
    """The actions a learning run chooses from: the system's ``actions``, else those of the
    problem's learning task at its default grid (``Problem.footprint``, nothing built); 0
    where the system is only simulated."""
    if hasattr(system, "actions"):
        return int(system.actions.shape[0])
    if problem.engine == "q" and problem.footprint is not None:
        return int(problem.footprint(problem.default_grid, False)[1])
    return 0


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
            "state": state_layout(system),
            "actions": action_count(problem, system),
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
        actions = f"{row['actions']} action(s)" if row["actions"] else "no actions (simulated)"
        print(f"  state ({', '.join(row['state'])}), {actions}")
        for k, v in row["parameters"].items():
            print(f"    {k:<18} {_format_value(v)}")
        print()
    return 0


def add_systems_parser(sub) -> None:
    """Register ``jaxbasin systems`` on the main parser's ``add_subparsers()`` object."""
    p = sub.add_parser("systems", help="list the systems with their parameters and defaults")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.set_defaults(func=cmd_systems)
