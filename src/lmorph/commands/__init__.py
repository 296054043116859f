"""Sub-commands of the ``lmorph`` command line.

Each module here defines ``register(subparsers)``, which adds its parser and sets
``func=run``; ``run(args) -> int`` calls the public API, prints, and returns the exit code.
"""


def warn_incomplete(path: object) -> None:
    """Print a warning when ``path`` lies in a run directory that is not complete (a run
    still writing, killed, or failed): its files are whole, but the run is not."""
    import sys

    from lmorph.io.rundir import incomplete_note

    note = incomplete_note(str(path))
    if note:
        print(f"lmorph: warning: {note}", file=sys.stderr)
