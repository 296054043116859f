"""Sub-commands of the ``lmorph`` command line.

Each module here defines ``register(subparsers)``, which adds its parser and sets
``func=run``; ``run(args) -> int`` calls the public API, prints, and returns the exit code.
"""


def warn_incomplete(path: object) -> None:
    """Print a warning when ``path`` lies in a run directory that is not complete (a run
    still writing, killed, or failed): its files are whole, but the run is not."""
    import sys

    from lmorph.rundir import incomplete_note

    note = incomplete_note(str(path))
    if note:
        print(f"lmorph: warning: {note}", file=sys.stderr)


def seed_arg(text: str) -> int:
    """``--seed S``: an integer 0 <= S <= 2**63 - 1 (:data:`lmorph.seeds.MAX_SEED`), else an
    argparse error naming the option."""
    import argparse

    from lmorph.seeds import MAX_SEED

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer from 0 to 2**63 - 1, got {text}")
    return value
