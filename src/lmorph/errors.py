"""The project's exception types.

User errors (a bad file, an impossible constraint, an unreachable trajectory, an unstable
simulation) raise a subclass of :class:`LmorphError`. Its message names the file, key or rule and
what is wrong; the command line prints it without a traceback and exits with code 2. Bugs raise
ordinary Python exceptions.
"""

from __future__ import annotations


class LmorphError(Exception):
    """Base class of all user-facing errors. ``str(err)`` is the complete message."""


class ConfigError(LmorphError):
    """A configuration file or value is malformed (bad TOML, unknown key, wrong type, range)."""


class GrammarError(ConfigError):
    """An L-system grammar is malformed, or a derivation would exceed its limits."""


class GrowthError(LmorphError):
    """A network cannot be grown or loaded as asked (impossible constraints, bad network file)."""


class SimulationError(LmorphError):
    """A simulation cannot run or became unstable (NaN, infinity, runaway extension)."""


class OutputError(LmorphError):
    """An output cannot be written: an unwritable folder, a folder in use, a file in the way."""


class TrajectoryError(LmorphError):
    """A trajectory is out of reach, passes through a singularity or is otherwise unusable."""


class LimitError(LmorphError):
    """A job would exceed a documented limit (memory, steps, masses, ...; see lmorph.limits)."""
