"""The project's exception types.

User errors (a bad file, an impossible constraint, an unreachable trajectory, an unstable
simulation) raise a subclass of :class:`LmorphError`. Its message names the file, key or rule and
what is wrong; the command line prints it without a traceback and exits with code 2. Bugs raise
ordinary Python exceptions.
"""

from __future__ import annotations

from typing import Any


class LmorphError(Exception):
    """Base class of all user-facing errors. ``str(err)`` is the complete message."""


class ConfigError(LmorphError):
    """A configuration file or value is malformed (bad TOML, unknown key, wrong type, range)."""


class GrammarError(ConfigError):
    """An L-system grammar is malformed, or a derivation would exceed its limits."""


class GrowthError(LmorphError):
    """A network cannot be grown or loaded as asked (impossible constraints, bad network file)."""


class SimulationError(LmorphError):
    """A simulation cannot run or became unstable (NaN, infinity, runaway extension).

    For a run that stopped, the fields say where and why (all None for bad arguments):

    Attributes:
        kind: ``"runaway"`` (a spring longer than its largest allowed length),
            ``"non-finite"`` (a length or a final mass state is NaN or infinite), ``"arm"``
            (the arm's angles or joint velocities are not finite) or ``"bound"`` (the adaptive
            integrator's stability bound asks for more than ``max_substeps`` substeps).
        step: the step in which the run stopped (0 = the first step of this run).
        time: the simulation time at which it stopped, s.
        spring: the offending spring's index, or None (arm, a mass).
        network: in a batch, the network's index.
        partial: the recording up to the failure: every recorded row whose state passed the
            checks, ``final`` being the state in which the run stopped (it may be non-finite).
    """

    def __init__(
        self,
        message: str,
        *,
        kind: str | None = None,
        step: int | None = None,
        time: float | None = None,
        spring: int | None = None,
        network: int | None = None,
        partial: Any = None,  # a lmorph.physics.Recording (errors knows no physics)
    ) -> None:
        super().__init__(message)
        self.kind = kind
        self.step = step
        self.time = time
        self.spring = spring
        self.network = network
        self.partial = partial

    def __reduce__(self) -> tuple[Any, ...]:
        # keyword fields survive pickling (process executors)
        fields = {
            "kind": self.kind,
            "step": self.step,
            "time": self.time,
            "spring": self.spring,
            "network": self.network,
            "partial": self.partial,
        }
        return (_rebuild_simulation_error, (str(self), fields))


def _rebuild_simulation_error(message: str, fields: dict[str, Any]) -> SimulationError:
    return SimulationError(message, **fields)


class OutputError(LmorphError):
    """An output cannot be written: an unwritable folder, a folder in use, a file in the way."""


class TrajectoryError(LmorphError):
    """A trajectory is out of reach, passes through a singularity or is otherwise unusable."""


class LimitError(LmorphError):
    """A job would exceed a documented limit (memory, steps, masses, ...; see lmorph.limits)."""
