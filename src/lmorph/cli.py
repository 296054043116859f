"""The ``lmorph`` command line: parses arguments, calls the API, prints, exits with a code.

User errors (:class:`lmorph.errors.LmorphError`) are printed in one or a few lines without a
traceback and give exit code 2; Ctrl-C gives 130.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from lmorph import __version__
from lmorph.errors import LmorphError

# One module per sub-command under lmorph.commands, in the order --help lists them.
_COMMAND_MODULES: tuple[str, ...] = (
    "derive",
    "grow",
    "random_cmd",
    "show",
    "simulate",
    "run",
    "study",
    "evolve",
    "studio",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="lmorph",
        description=(
            "Grow mass-spring networks with L-systems, attach them to a two-link robot arm, "
            "and let them control it (morphological computation)."
        ),
        epilog="Run 'lmorph COMMAND --help' for the options of one command.",
    )
    parser.add_argument("--version", action="version", version=f"lmorph {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in _COMMAND_MODULES:
        importlib.import_module(f"lmorph.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except LmorphError as exc:
        print(f"lmorph: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lmorph: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
