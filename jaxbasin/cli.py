"""Command line: a thin layer over the public API (everything here is callable from Python).

    jaxbasin systems            the systems with their parameters and defaults
"""

from __future__ import annotations

import argparse
import json
import sys

from jaxbasin.systems import DESCRIPTIONS, SYSTEMS, make_system, system_parameters


def systems_table() -> list[dict]:
    """One row per system: name, description, default parameters, state layout, actions."""
    rows = []
    for name, cls in SYSTEMS.items():
        system = cls()
        rows.append({
            "system": name,
            "description": DESCRIPTIONS[name],
            "state": list(system.state_names),
            "actions": int(system.actions.shape[0]),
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


def cmd_systems(args) -> int:
    rows = systems_table()
    if args.json:
        print(json.dumps(rows, indent=2, default=str))
        return 0
    for row in rows:
        print(f"{row['system']}: {row['description']}")
        print(f"  state ({', '.join(row['state'])}), {row['actions']} action(s)")
        for k, v in row["parameters"].items():
            print(f"    {k:<18} {_format_value(v)}")
        print()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxbasin",
        description="Basins of attraction and balance of hybrid systems by batched tabular RL.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("systems", help="list the systems with their parameters and defaults")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.set_defaults(func=cmd_systems)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as err:  # bad input: one clear line, no traceback
        print(f"jaxbasin: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["main", "make_system", "systems_table"]
