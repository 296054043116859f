"""Physics settings: :class:`PhysicsConfig`, the ``[physics]`` table of experiment files.

One schema, one set of defaults: the defaults are the paper experiment's ``[physics]`` table
(``examples/paper/experiment.toml``, embedded as ``lmorph/data/paper.toml``; a test keeps them
equal). Units: time in seconds, lengths in the network's length units, masses in mass units (the
networks use 1 per node), forces in N (mass·length/s²), torques in N·length, angles in radians
unless a name ends in ``_deg``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from lmorph.errors import ConfigError
from lmorph.io.validation import format_validation_error

ArmMode = Literal["kinematic", "dynamic"]
Integrator = Literal["semi-implicit", "adaptive"]

#: The adaptive integrator keeps every substep at most this fraction of the stability bound
#: (docs/physics.md, "The adaptive integrator": chosen by measurement).
SAFETY = 0.8


class _ConfigErrors(type(BaseModel)):  # type: ignore[misc]
    """Constructing the model directly raises ConfigError (validation inside a larger model, or
    through :meth:`PhysicsConfig.from_mapping`, reports pydantic's errors with their file)."""

    def __call__(cls, *args: Any, **kwargs: Any) -> Any:
        try:
            return super().__call__(*args, **kwargs)
        except ValidationError as exc:
            raise ConfigError(format_validation_error(exc, cls.__name__, "physics")) from None


class PhysicsConfig(BaseModel, metaclass=_ConfigErrors):
    """How to integrate a network and its arm (see docs/physics.md); the ``[physics]`` table.

    Immutable. Constructing one with a bad value raises :class:`~lmorph.errors.ConfigError`
    naming the key; :meth:`from_mapping` validates a TOML table and names its file. A
    pair-valued key (``gravity``, ``link_masses``, ``motor_gain``, ``torque_limit``,
    ``link_inertias``) also accepts one number for both joints.

    Attributes:
        dt: control and record step, s.
        integrator: ``"adaptive"`` (default): each step in as many equal substeps as the
            stability bound of the current state asks for (at least ``substeps``, at most
            ``max_substeps``; more is an instability error). ``"semi-implicit"``: exactly
            ``substeps`` substeps per step (the integrator of earlier lmorph versions, for
            reproducing their results).
        substeps: semi-implicit: substeps per step (each dt/substeps long); adaptive: the
            fewest substeps per step.
        max_substeps: adaptive: the most substeps per step; a state whose bound asks for more
            stops the run with a SimulationError.
        arm: ``"kinematic"`` (ideal velocity servo, the network does not push the arm) or
            ``"dynamic"`` (links with mass, torque-limited motors, spring forces act back).
        gravity: acceleration (gx, gy), length/s²; applied to free masses and, in dynamic
            mode, to the arm links and input masses. Off by default (horizontal plane).
        max_stretch: a spring longer than ``max_stretch`` times its rest length (or the
            network's median rest length where that is larger, so that very short springs
            get the same absolute room) counts as runaway extension and stops the run.
        link_masses: dynamic mode, mass of each link (a uniform rod), > 0.
        link_inertias: dynamic mode, rotational inertia of each link about its centre of mass,
            mass·length²; None gives a uniform rod's ``m·L²/12``.
        motor_gain: dynamic mode. None (default): ideal velocity motors, which apply the
            torques that bring the joint velocities to the command within one substep,
            clipped to the torque limits (like PyBullet's VELOCITY_CONTROL). A pair: a
            proportional motor with this torque per unit velocity error, N·length·s/rad,
            ``tau = clip(gain·(command − omega), −torque_limit, torque_limit)``.
        torque_limit: dynamic mode, largest motor torque of each joint, N·length, >= 0.
        joint_limits_deg: optional ((lo1, hi1), (lo2, hi2)) in degrees; a joint that reaches
            a limit stops there (its velocity away from the range is set to zero).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    dt: float = Field(default=1e-3, gt=0, le=1.0, allow_inf_nan=False)
    integrator: Integrator = "adaptive"
    substeps: int = Field(default=1, ge=1, le=1000)
    max_substeps: int = Field(default=200, ge=1, le=100_000)
    arm: ArmMode = "kinematic"
    gravity: tuple[float, float] = (0.0, 0.0)
    max_stretch: float = Field(default=10.0, gt=1, allow_inf_nan=False)
    link_masses: tuple[float, float] = (1.0, 1.0)
    link_inertias: tuple[float, float] | None = None
    motor_gain: tuple[float, float] | None = None
    torque_limit: tuple[float, float] = (1000.0, 1000.0)
    joint_limits_deg: tuple[tuple[float, float], tuple[float, float]] | None = None

    @field_validator("dt")
    @classmethod
    def _not_too_short(cls, v: float) -> float:
        from lmorph.limits import MIN_DT

        if v < MIN_DT:
            raise ValueError(f"{v:g} s is shorter than lmorph.limits.MIN_DT = {MIN_DT:g} s")
        return v

    @field_validator(
        "gravity", "link_masses", "link_inertias", "motor_gain", "torque_limit", mode="before"
    )
    @classmethod
    def _scalar_to_pair(cls, v: Any) -> Any:
        if isinstance(v, int | float) and not isinstance(v, bool):
            return (v, v)
        return v

    @field_validator("gravity")
    @classmethod
    def _finite(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not all(math.isfinite(x) for x in v):
            raise ValueError("values must be finite")
        return v

    @field_validator("link_masses")
    @classmethod
    def _positive(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not all(math.isfinite(x) and x > 0 for x in v):
            raise ValueError("values must be finite and > 0")
        return v

    @field_validator("link_inertias", "motor_gain", "torque_limit")
    @classmethod
    def _non_negative(cls, v: tuple[float, float] | None) -> tuple[float, float] | None:
        if v is not None and not all(math.isfinite(x) and x >= 0 for x in v):
            raise ValueError("values must be finite and >= 0")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> PhysicsConfig:
        if self.joint_limits_deg is not None:
            for lo, hi in self.joint_limits_deg:
                if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                    raise ValueError("joint_limits_deg: each pair must be finite with lo < hi")
        if self.integrator == "adaptive" and self.max_substeps < self.substeps:
            raise ValueError(
                f"max_substeps ({self.max_substeps}) must be >= substeps ({self.substeps})"
            )
        return self

    @property
    def h(self) -> float:
        """The semi-implicit substep dt/substeps, s (adaptive: the longest substep)."""
        return self.dt / self.substeps

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "<physics>") -> PhysicsConfig:
        """Validate a ``[physics]`` table (e.g. from TOML); errors name ``source`` and the key."""
        try:
            return cls.model_validate(dict(data))
        except ValidationError as exc:
            raise ConfigError(format_validation_error(exc, source, prefix="physics")) from None
