"""Physics settings: :class:`PhysicsConfig` and the ``[physics]`` table of experiment files.

Units: time in seconds, lengths in the network's length units, masses in mass units (the
networks use 1 per node), forces in N (mass·length/s²), torques in N·length, angles in radians
unless a name ends in ``_deg``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from lmorph.errors import ConfigError
from lmorph.validation import format_validation_error

ArmMode = Literal["kinematic", "dynamic"]


def _pair(value: Any, name: str) -> tuple[float, float]:
    if isinstance(value, int | float):
        value = (value, value)
    out = tuple(float(v) for v in value)
    if len(out) != 2:
        raise ValueError(f"{name} must have two values, got {len(out)}")
    return out  # type: ignore[return-value]


@dataclass(frozen=True)
class PhysicsConfig:
    """How to integrate a network and its arm (see docs/physics.md).

    Attributes:
        dt: control and record step, s.
        substeps: integration substeps per step (each dt/substeps long); the command and the
            external forces are evaluated per substep only where noted in docs/physics.md.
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
            torques that bring the joint velocities to the command within one (sub)step,
            clipped to the torque limits (like PyBullet's VELOCITY_CONTROL). A pair: a
            proportional motor with this torque per unit velocity error, N·length·s/rad,
            ``tau = clip(gain·(command − omega), −torque_limit, torque_limit)``.
        torque_limit: dynamic mode, largest motor torque of each joint, N·length, >= 0.
        joint_limits_deg: optional ((lo1, hi1), (lo2, hi2)) in degrees; a joint that reaches
            a limit stops there (its velocity away from the range is set to zero).
    """

    dt: float = 1e-3
    substeps: int = 1
    arm: ArmMode = "kinematic"
    gravity: tuple[float, float] = (0.0, 0.0)
    max_stretch: float = 10.0
    link_masses: tuple[float, float] = (1.0, 1.0)
    link_inertias: tuple[float, float] | None = None
    motor_gain: tuple[float, float] | None = None
    torque_limit: tuple[float, float] = (1000.0, 1000.0)
    joint_limits_deg: tuple[tuple[float, float], tuple[float, float]] | None = None

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        try:
            set_("dt", float(self.dt))
            set_("substeps", int(self.substeps))
            set_("max_stretch", float(self.max_stretch))
            for name in ("gravity", "link_masses", "torque_limit"):
                set_(name, _pair(getattr(self, name), name))
            for name in ("link_inertias", "motor_gain"):
                if getattr(self, name) is not None:
                    set_(name, _pair(getattr(self, name), name))
            if self.joint_limits_deg is not None:
                lim = tuple(_pair(p, "joint_limits_deg entry") for p in self.joint_limits_deg)
                if len(lim) != 2:
                    raise ValueError("joint_limits_deg must have two (lo, hi) pairs")
                set_("joint_limits_deg", lim)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"physics: {exc}") from None
        problems = []
        if not (math.isfinite(self.dt) and self.dt > 0):
            problems.append(f"dt must be finite and > 0, got {self.dt}")
        if self.substeps < 1:
            problems.append(f"substeps must be >= 1, got {self.substeps}")
        if self.arm not in ("kinematic", "dynamic"):
            problems.append(f"arm must be 'kinematic' or 'dynamic', got {self.arm!r}")
        if not (math.isfinite(self.max_stretch) and self.max_stretch > 1):
            problems.append(f"max_stretch must be finite and > 1, got {self.max_stretch}")
        if not all(math.isfinite(v) for v in self.gravity):
            problems.append("gravity must be finite")
        if not all(math.isfinite(v) and v > 0 for v in self.link_masses):
            problems.append(f"link_masses must be finite and > 0, got {self.link_masses}")
        if self.link_inertias is not None and not all(
            math.isfinite(v) and v >= 0 for v in self.link_inertias
        ):
            problems.append(f"link_inertias must be finite and >= 0, got {self.link_inertias}")
        if self.motor_gain is not None and not all(
            math.isfinite(v) and v >= 0 for v in self.motor_gain
        ):
            problems.append(f"motor_gain must be finite and >= 0, got {self.motor_gain}")
        if not all(math.isfinite(v) and v >= 0 for v in self.torque_limit):
            problems.append(f"torque_limit must be finite and >= 0, got {self.torque_limit}")
        if self.joint_limits_deg is not None:
            for j, (lo, hi) in enumerate(self.joint_limits_deg):
                if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                    problems.append(f"joint_limits_deg[{j}] must be finite with lo < hi")
        if problems:
            raise ConfigError("physics: " + "; ".join(problems))

    @property
    def h(self) -> float:
        """The integration step dt/substeps, s."""
        return self.dt / self.substeps

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "<physics>") -> PhysicsConfig:
        """Validate a ``[physics]`` table (e.g. from TOML); errors name ``source`` and the key."""
        try:
            section = PhysicsSection.model_validate(dict(data))
        except ValidationError as exc:
            raise ConfigError(format_validation_error(exc, source, prefix="physics")) from None
        try:
            return section.to_config()
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None


_Pos = Field(gt=0, allow_inf_nan=False)


class PhysicsSection(BaseModel):
    """The ``[physics]`` table of an experiment file; :meth:`to_config` gives a PhysicsConfig.

    A pair-valued key (``gravity``, ``link_masses``, ``motor_gain``, ``torque_limit``,
    ``link_inertias``) also accepts one number for both joints.
    """

    model_config = ConfigDict(extra="forbid")

    dt: float = Field(default=1e-3, gt=0, le=1.0, allow_inf_nan=False)
    substeps: int = Field(default=1, ge=1, le=1000)
    arm: ArmMode = "kinematic"
    gravity: tuple[float, float] = (0.0, 0.0)
    max_stretch: float = Field(default=10.0, gt=1, allow_inf_nan=False)
    link_masses: tuple[float, float] = (1.0, 1.0)
    link_inertias: tuple[float, float] | None = None
    motor_gain: tuple[float, float] | None = None
    torque_limit: tuple[float, float] = (1000.0, 1000.0)
    joint_limits_deg: tuple[tuple[float, float], tuple[float, float]] | None = None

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
    def _limits(self) -> PhysicsSection:
        if self.joint_limits_deg is not None:
            for lo, hi in self.joint_limits_deg:
                if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                    raise ValueError("joint_limits_deg: each pair must be finite with lo < hi")
        return self

    def to_config(self) -> PhysicsConfig:
        """The equivalent :class:`PhysicsConfig`."""
        return PhysicsConfig(**self.model_dump())
