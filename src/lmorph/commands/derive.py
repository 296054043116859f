"""``lmorph derive GRAMMAR.toml [-n N] [--seed S] [--json]``: derive an L-system and print it.

Prints the final word in rule notation; ``--json`` prints ``{"words": [w0, ..., wN]}`` instead
(w0 the axiom, wi the word after i iterations). ``-n`` and ``--seed`` override the file.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``derive`` sub-command."""
    p = subparsers.add_parser(
        "derive",
        help="derive an L-system grammar and print the word",
        description="Derive the [lsystem] table of a TOML file and print the final word in rule "
        "notation (or every word with --json).",
    )
    p.add_argument("grammar", metavar="GRAMMAR.toml", help="TOML file with an [lsystem] table")
    p.add_argument(
        "-n",
        "--iterations",
        dest="n",
        type=int,
        default=None,
        metavar="N",
        help="number of derivation steps (overrides lsystem.iterations)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="S",
        help="seed of the derivation's random stream (overrides lsystem.seed)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help='print {"words": [w0, ..., wN]} instead of the final word',
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load, derive, print; user errors raise :class:`~lmorph.errors.GrammarError`."""
    from lmorph.lsystem import derive_text, load_grammar

    grammar = load_grammar(args.grammar)
    words = derive_text(grammar, n=args.n, seed=args.seed)
    out = sys.stdout
    if args.json:
        json.dump({"words": words}, out, separators=(", ", ": "))
        out.write("\n")
    else:
        out.write(words[-1] + "\n")
    return 0
