"""The ``[arm]`` and ``[growth]`` tables of a growth (or experiment) file, as pydantic models.

Every key has a documented default (see ``docs/growth.md``); unknown keys are errors. The models
are plain values: :func:`lmorph.growth.grow` reads them, and a larger experiment schema can embed
them as fields.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Annotated, Any, ClassVar, Literal, get_args

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from lmorph.arm import ArmGeometry, attachment_points, default_inputs
from lmorph.growth.fields import STRICT as _STRICT
from lmorph.growth.fields import Finite
from lmorph.growth.fields import pair as _pair
from lmorph.growth.instructions import OP_NAMES, Instruction
from lmorph.io import validation


# ------------------------------------------------------------------------------------------ arm
class InputSpec(BaseModel):
    """One input node, rigidly attached to an arm segment (see :mod:`lmorph.arm`)."""

    model_config = _STRICT
    segment: Literal[0, 1]
    at: Finite = Field(ge=0.0, le=1.0)
    offset: Finite = 0.0


class ArmSection(BaseModel):
    """The ``[arm]`` table: the arm's geometry, its input nodes and the world anchors.

    Defaults are the paper's arm: segments 10 and 10, shoulder (0, 1), angles (90°, 0°), the four
    inputs of :func:`lmorph.arm.default_inputs` and one anchor at (-6, 1).
    """

    model_config = _STRICT
    segments: tuple[Finite, Finite] = (10.0, 10.0)
    shoulder: tuple[Finite, Finite] = (0.0, 1.0)
    angles_deg: tuple[Finite, Finite] = (90.0, 0.0)
    inputs: tuple[InputSpec, ...] = Field(
        default_factory=lambda: tuple(InputSpec(**d) for d in default_inputs())
    )
    anchors: tuple[tuple[Finite, Finite], ...] = ((-6.0, 1.0),)

    _pairs = field_validator("segments", "shoulder", "angles_deg", mode="before")(_pair)

    @field_validator("anchors", mode="before")
    @classmethod
    def _anchor_pairs(cls, v: Any) -> Any:
        return tuple(_pair(a) for a in v) if isinstance(v, list) else v

    @field_validator("segments")
    @classmethod
    def _positive(cls, v: tuple[float, float]) -> tuple[float, float]:
        if min(v) <= 0:
            raise ValueError("segment lengths must be > 0")
        return v

    @model_validator(mode="after")
    def _something_to_attach(self) -> ArmSection:
        if not self.inputs and not self.anchors:
            raise ValueError("the arm needs at least one input or anchor to attach a network to")
        return self

    def geometry(self) -> ArmGeometry:
        """The :class:`~lmorph.arm.ArmGeometry` of this table."""
        return ArmGeometry(self.segments, self.shoulder, self.angles_deg)

    def input_positions(self) -> NDArray[np.float64]:
        """Positions (k, 2) of the input nodes at the initial angles, length units."""
        if not self.inputs:
            return np.zeros((0, 2))
        g = self.geometry()
        return attachment_points(
            g,
            g.angles,
            [i.segment for i in self.inputs],
            [i.at for i in self.inputs],
            [i.offset for i in self.inputs],
        )

    def anchor_positions(self) -> NDArray[np.float64]:
        """Positions (a, 2) of the anchors, length units."""
        return np.array(self.anchors, dtype=np.float64).reshape(-1, 2)


# ------------------------------------------------------------------------------ constraints
class DiscRegion(BaseModel):
    """A disc: every mass must lie within ``radius`` of ``center`` (boundary included)."""

    model_config = _STRICT
    shape: Literal["disc"]
    center: tuple[Finite, Finite]
    radius: Finite = Field(gt=0)
    _pairs = field_validator("center", mode="before")(_pair)

    def contains(self, p: NDArray[np.float64], tol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether points (..., 2) lie in the disc."""
        d = np.asarray(p, dtype=np.float64) - np.asarray(self.center)
        return np.hypot(d[..., 0], d[..., 1]) <= self.radius + tol

    def sample(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        """``n`` points uniform by area in the disc, shape (n, 2)."""
        r = self.radius * np.sqrt(rng.random(n))
        phi = rng.uniform(0.0, 2.0 * np.pi, n)
        return np.asarray(self.center) + np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)

    def describe(self) -> str:
        return f"disc of radius {self.radius:g} around ({self.center[0]:g}, {self.center[1]:g})"

    @property
    def area(self) -> float:
        return math.pi * self.radius * self.radius


class BoxRegion(BaseModel):
    """An axis-aligned box ``min <= (x, y) <= max`` (boundary included)."""

    model_config = _STRICT
    shape: Literal["box"]
    min: tuple[Finite, Finite]
    max: tuple[Finite, Finite]
    _pairs = field_validator("min", "max", mode="before")(_pair)

    @model_validator(mode="after")
    def _ordered(self) -> BoxRegion:
        if not (self.min[0] < self.max[0] and self.min[1] < self.max[1]):
            raise ValueError("the box needs min < max in both x and y")
        return self

    def contains(self, p: NDArray[np.float64], tol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether points (..., 2) lie in the box."""
        q = np.asarray(p, dtype=np.float64)
        lo, hi = np.asarray(self.min) - tol, np.asarray(self.max) + tol
        return np.all((q >= lo) & (q <= hi), axis=-1)

    def sample(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        """``n`` points uniform in the box, shape (n, 2)."""
        return rng.uniform(np.asarray(self.min), np.asarray(self.max), size=(n, 2))

    def describe(self) -> str:
        return f"box ({self.min[0]:g}, {self.min[1]:g})..({self.max[0]:g}, {self.max[1]:g})"

    @property
    def area(self) -> float:
        return (self.max[0] - self.min[0]) * (self.max[1] - self.min[1])


Region = Annotated[DiscRegion | BoxRegion, Field(discriminator="shape")]


def _range(lo_gt: float | None = None) -> Callable[[tuple[float, float]], tuple[float, float]]:
    """A validator for ``[lo, hi]`` pairs: finite (hi may be inf), lo <= hi, lo > lo_gt."""

    def check(v: tuple[float, float]) -> tuple[float, float]:
        lo, hi = v
        if math.isnan(lo) or math.isnan(hi) or math.isinf(lo):
            raise ValueError("the range must hold numbers (the upper end may be inf)")
        if lo_gt is not None and lo <= lo_gt:
            raise ValueError(f"the lower end must be > {lo_gt:g}, got {lo:g}")
        if hi < lo:
            raise ValueError(f"the upper end {hi:g} is below the lower end {lo:g}")
        return v

    return check


class Constraints(BaseModel):
    """``[growth.constraints]``: what every instruction must respect (and the baselines' region).

    Attributes:
        spring_length: allowed spring length at creation ``[lo, hi]``, lo > 0.
        min_mass_distance: smallest allowed distance between two masses.
        max_springs_per_mass: most springs at one mass (0: unlimited); inputs and anchors count too.
        min_angle_deg: smallest angle between two springs that meet at a mass.
        region: where masses may lie; absent: a disc around the shoulder with radius
            1.25 × (l1 + l2) (25 for the paper's arm). It must contain every input and anchor.
        no_crossings: refuse a spring that crosses an existing one (springs sharing a mass never
            count as crossing).
    """

    model_config = _STRICT
    # the defaults are the paper experiment's (the embedded default file)
    spring_length: tuple[float, float] = (0.5, 20.0)
    min_mass_distance: Finite = Field(default=0.5, ge=0.0)
    max_springs_per_mass: int = Field(default=0, ge=0)
    min_angle_deg: Finite = Field(default=5.0, ge=0.0, lt=180.0)
    region: Region | None = None
    no_crossings: bool = False

    _pairs = field_validator("spring_length", mode="before")(_pair)
    _len = field_validator("spring_length")(_range(lo_gt=0.0))

    def region_for(self, arm: ArmSection) -> DiscRegion | BoxRegion:
        """The region, or the default disc around the arm's shoulder."""
        if self.region is not None:
            return self.region
        return DiscRegion(shape="disc", center=arm.shoulder, radius=1.25 * sum(arm.segments))


class SpringRanges(BaseModel):
    """``[growth.springs]``: per-spring parameter ranges ``[lo, hi]``, drawn log-uniformly.

    Defaults are those of Hauser et al.'s toolbox: k1, d1 in [1, 10], k3, d3 in [100, 200].
    ``lo == hi`` gives that value exactly.
    """

    model_config = _STRICT
    k1: tuple[Finite, Finite] = (1.0, 10.0)
    k3: tuple[Finite, Finite] = (100.0, 200.0)
    d1: tuple[Finite, Finite] = (1.0, 10.0)
    d3: tuple[Finite, Finite] = (100.0, 200.0)
    _pairs = field_validator("k1", "k3", "d1", "d3", mode="before")(_pair)
    _ranges = field_validator("k1", "k3", "d1", "d3")(_range(lo_gt=0.0))

    FIELDS: ClassVar[tuple[str, ...]] = ("k1", "k3", "d1", "d3")

    def draw(self, rng: np.random.Generator, n: int) -> dict[str, NDArray[np.float64]]:
        """Draw ``n`` springs' parameters: ``{name: (n,)}``, log-uniform in each range.

        One call draws an (n, 4) block row by row (k1, k3, d1, d3 per spring).
        """
        lo = np.log(np.array([getattr(self, f)[0] for f in self.FIELDS]))
        hi = np.log(np.array([getattr(self, f)[1] for f in self.FIELDS]))
        u = rng.random((n, 4))
        vals = np.exp(lo + u * (hi - lo))
        out = {}
        for j, f in enumerate(self.FIELDS):
            a, b = getattr(self, f)
            out[f] = np.full(n, a) if a == b else np.clip(vals[:, j], a, b)
        return out


def _check_start(v: Any) -> Any:
    if isinstance(v, str):
        if not re.match(r"^(input|anchor):\d+$", v):
            raise ValueError(f"{v!r} is not a start: use 'input:K', 'anchor:K' or a point [x, y]")
        return v
    return _pair(v)


class GrowthSection(BaseModel):
    """The ``[growth]`` table: the start, the instruction of each symbol, spring ranges, limits.

    Attributes:
        start: ``"input:K"``, ``"anchor:K"`` or a point ``[x, y]`` (then the current mass is the
            input or anchor nearest to it, the interpreter sits at the point).
        heading_deg: the interpreter's initial heading, degrees from +x.
        seed: the growth seed used when the caller passes none.
        mass: mass of each new mass (a ``mass`` op may override it with ``m``).
        max_tries: random placements a ``mass`` instruction tries before it is skipped.
        unmapped: what a word symbol with no entry in ``symbols`` does: ``"error"`` or ``"ignore"``.
        symbols: symbol -> instruction.
        springs: spring parameter ranges.
        constraints: the constraints.
    """

    model_config = _STRICT
    start: tuple[Finite, Finite] | str = "input:0"
    heading_deg: Finite = 0.0
    seed: int = Field(default=0, ge=0)
    mass: Finite = Field(default=1.0, gt=0.0)
    max_tries: int = Field(default=100, ge=1, le=100_000)
    unmapped: Literal["error", "ignore"] = "error"
    symbols: dict[str, Instruction] = Field(default_factory=dict)
    springs: SpringRanges = Field(default_factory=SpringRanges)
    constraints: Constraints = Field(default_factory=Constraints)

    _start = field_validator("start", mode="before")(_check_start)


_TAGS = {
    "symbols": set(OP_NAMES),
    "region": {get_args(m.model_fields["shape"].annotation)[0] for m in (DiscRegion, BoxRegion)},
}


def _clean_loc(loc: tuple) -> tuple:
    """Drop the discriminator tags pydantic puts in locations (``symbols.a.mass.r1``)."""
    out: list = []
    for i, part in enumerate(loc):
        if i >= 2 and loc[i - 2] == "symbols" and part in _TAGS["symbols"]:
            continue
        if i >= 1 and loc[i - 1] == "region" and part in _TAGS["region"]:
            continue
        out.append(part)
    return tuple(out)


def clean_validation_error(exc: ValidationError) -> ValidationError:
    """The same errors with tag-free locations and op-specific messages."""
    line_errors: list[InitErrorDetails] = []
    for err in exc.errors(include_url=False):
        loc = _clean_loc(tuple(err["loc"]))
        kind, msg = err["type"], err["msg"]
        if kind == "union_tag_invalid" and loc and loc[-1] != "region":
            ops = ", ".join(OP_NAMES)
            loc, msg = (*loc, "op"), f"unknown op {err['ctx']['tag']!r} (one of {ops})"
        elif kind == "union_tag_not_found":
            loc, msg = (*loc, "op" if "region" not in loc[-1:] else "shape"), "missing key"
        elif kind != "extra_forbidden":
            pass
        else:
            line_errors.append({"type": kind, "loc": loc, "input": err.get("input")})
            continue
        line_errors.append(
            {
                "type": PydanticCustomError(kind, msg.replace("{", "(").replace("}", ")")),
                "loc": loc,
                "input": err.get("input"),
            }
        )
    return ValidationError.from_exception_data(exc.title, line_errors)


def parse_section(model: type[BaseModel], table: Any, source: str, prefix: str) -> Any:
    """Validate a growth-file table as ``model``; errors read ``source: prefix.key: what``."""
    return validation.parse_section(model, table, source, prefix, clean=clean_validation_error)
