"""Sub-commands of the ``lmorph`` command line.

Each module here defines ``register(subparsers)``, which adds its parser and sets
``func=run``; ``run(args) -> int`` calls the public API, prints, and returns the exit code.
"""
