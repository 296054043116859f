"""The ``lmorph`` command line: parses arguments, calls the API, prints, exits with a code.

User errors (:class:`lmorph.errors.LmorphError`) are printed in one or a few lines without a
traceback and give exit code 2; so are an ``OSError`` (a file system that refuses) and a
``MemoryError`` that no limit foresaw. Ctrl-C gives 130, SIGTERM 143 (both end the command's
work cleanly: a run directory is marked incomplete, worker processes are stopped).
"""

from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys
from collections.abc import Sequence

from lmorph import __version__
from lmorph.errors import LmorphError

#: What argparse reads as a value, not an option, although it starts with "-": a negative
#: number, or a comma list of numbers starting with one (``--arm-velocity -0.5,0``,
#: ``--box -5,-5,5,5``); ``--option=value`` works too.
_NUMBER = r"-?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
NEGATIVE_VALUE = re.compile(rf"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,{_NUMBER})*$")

# One module per sub-command under lmorph.commands, in the order --help lists them.
_COMMAND_MODULES: tuple[str, ...] = (
    "derive",
    "grow",
    "random_cmd",
    "show",
    "simulate",
    "run",
    "study",
    "tasks",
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
    parser.add_argument(
        "--max-memory",
        metavar="SIZE",
        default=None,
        help="memory a job may plan to use, e.g. 512M, 8G (default 4GiB or $LMORPH_MAX_MEMORY); "
        "larger jobs are refused before they start (docs/limits.md)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in _COMMAND_MODULES:
        importlib.import_module(f"lmorph.commands.{name}").register(sub)
    for p in (parser, *sub.choices.values()):
        # argparse's own matcher knows "-3" and "-.5", not "-0.5,0" (no option looks like one)
        p._negative_number_matcher = NEGATIVE_VALUE
    return parser


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that the command stops like on Ctrl-C."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    import os

    previous = None
    memory_env = os.environ.get("LMORPH_MAX_MEMORY")
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (an embedding program): leave SIGTERM alone
        pass
    try:
        if args.max_memory is not None:
            from lmorph.limits import set_max_memory

            try:
                set_max_memory(args.max_memory)
            except LmorphError as exc:
                raise LmorphError(f"--max-memory: {exc}") from None
        return int(args.func(args) or 0)
    except LmorphError as exc:
        print(f"lmorph: error: {exc}", file=sys.stderr)
        return 2
    except _Terminated:
        print("lmorph: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("lmorph: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except MemoryError:
        print(
            "lmorph: error: out of memory (the job needed more than this machine could give; "
            "make it smaller, or lower --max-memory so that lmorph refuses such jobs at once)",
            file=sys.stderr,
        )
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"lmorph: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if memory_env is None:
            os.environ.pop("LMORPH_MAX_MEMORY", None)
        else:
            os.environ["LMORPH_MAX_MEMORY"] = memory_env


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
