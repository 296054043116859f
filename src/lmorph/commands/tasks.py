"""``lmorph tasks [--json]``: the registered tasks, their descriptions and metrics
(docs/tasks.md)."""

from __future__ import annotations

import argparse
import json
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``tasks`` sub-command."""
    p = subparsers.add_parser(
        "tasks",
        help="list the registered tasks and their metrics",
        description=(
            "List every task a study can run (the package's and those of installed "
            "distributions' 'lmorph.tasks' entry points): its name, a one-line description "
            "and its metrics (name, kind, direction: max = higher is better). See "
            "docs/tasks.md."
        ),
        epilog="Example: lmorph tasks --json",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help='print a JSON list of {"name", "description", "metrics": [{"name", "kind", '
        '"direction", ...}], "config"}',
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lmorph import tasks

    found = tasks.tasks()
    if args.json:
        print(json.dumps([t.to_json() for t in found], indent=1))
        return 0
    for t in found:
        print(f"{t.name}: {t.description}")
        for m in t.metrics:
            tested = "" if m.tested else ", described"
            print(f"    {m.name:22s} {m.kind:7s} {m.direction}{tested}  {m.label}")
    return 0
