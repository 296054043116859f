"""Closed target paths for the end effector, sampled in time.

A :class:`Trajectory` is a closed planar curve ``p(s)``, ``s`` in [0, 1) the phase, traversed once
per ``period`` seconds: the target at time ``t`` is ``p((t / period) mod 1)``. Kinds:

- ``circle``: ``center + radius·(cos φ, sin φ)``, ``φ = start + 2π·s`` (``direction`` ccw/cw).
- ``ellipse``: semi-axes ``radii = (a, b)``, rotated by ``rotation_deg``.
- ``figure-eight``: ``(a·sin φ, b·sin φ·cos φ)`` rotated, a lemniscate of Gerono (crosses itself at
  the center).
- ``lissajous``: ``(a·sin(fx·φ + phase), b·sin(fy·φ))`` with integer ``frequencies = (fx, fy)``.
- ``csv``: points from a file (columns ``x, y`` or ``t, x, y``), closed by joining the last point to
  the first, through a periodic cubic spline, resampled by arc length (constant speed) or by time.

``scale`` is the path's size: the RMS distance of the path (uniform in phase) from its centroid,
which is exactly the radius for a circle.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, model_serializer, model_validator

from lmorph.errors import TrajectoryError

if TYPE_CHECKING:
    from lmorph.control.nearest import PolylineIndex

FloatArray = NDArray[np.float64]
Kind = Literal["circle", "ellipse", "figure-eight", "lissajous", "csv"]

# keys each kind uses (besides kind, period, elbow, approach, singularity)
_KIND_KEYS: dict[str, set[str]] = {
    "circle": {"center", "radius", "start_deg", "direction"},
    "ellipse": {"center", "radii", "rotation_deg", "start_deg", "direction"},
    "figure-eight": {"center", "radii", "rotation_deg", "start_deg", "direction"},
    "lissajous": {
        "center",
        "radii",
        "rotation_deg",
        "frequencies",
        "phase_deg",
        "start_deg",
        "direction",
    },
    "csv": {"file", "resample"},
}
_COMMON = {"kind", "period", "elbow", "approach", "singularity"}
TRAJECTORY_KINDS: tuple[str, ...] = tuple(_KIND_KEYS)


class TrajectorySection(BaseModel):
    """The ``[trajectory]`` table of an experiment file (every key has a default)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    kind: Kind = "circle"
    period: float = Field(10.0, gt=0, allow_inf_nan=False, description="s per cycle")
    center: tuple[float, float] = (0.0, 15.0)
    radius: float = Field(4.0, gt=0, allow_inf_nan=False)
    radii: tuple[float, float] = (4.0, 2.5)
    rotation_deg: float = Field(0.0, allow_inf_nan=False)
    start_deg: float = Field(90.0, allow_inf_nan=False)
    direction: Literal["ccw", "cw"] = "ccw"
    frequencies: tuple[int, int] = (1, 2)
    phase_deg: float = Field(90.0, allow_inf_nan=False)
    file: str | None = None
    resample: Literal["arclength", "time"] = "arclength"
    elbow: Literal["up", "down"] = "up"
    approach: float = Field(
        2.0,
        ge=0,
        allow_inf_nan=False,
        description="s to move from the arm's initial pose to the path start",
    )
    singularity: float = Field(0.05, gt=0, lt=1, description="smallest |sin theta2| allowed")

    @staticmethod
    def used_keys(kind: str) -> frozenset[str]:
        """The keys a trajectory of ``kind`` uses (the common ones included)."""
        return frozenset(_KIND_KEYS[kind] | _COMMON)

    @model_serializer(mode="wrap")
    def _only_used_keys(self, handler: Any) -> dict[str, Any]:
        # a resolved configuration lists only the keys its kind uses, so it reads back
        data = handler(self)
        return {k: v for k, v in data.items() if k in _KIND_KEYS[self.kind] | _COMMON}

    @model_validator(mode="after")
    def _keys_for_kind(self) -> TrajectorySection:
        unused = self.model_fields_set - _KIND_KEYS[self.kind] - _COMMON
        if unused:
            raise ValueError(f"keys {sorted(unused)} are not used by kind '{self.kind}'")
        if self.kind == "csv" and self.file is None:
            raise ValueError("kind 'csv' needs 'file'")
        if self.kind != "circle" and min(self.radii) <= 0:
            raise ValueError("radii must be > 0")
        if self.kind == "lissajous" and min(self.frequencies) < 1:
            raise ValueError("frequencies must be >= 1")
        return self


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A closed path traversed once per ``period`` seconds.

    Attributes:
        kind: the path's kind (for reports).
        period: seconds per cycle.
        knots: (m, 2) the path sampled uniformly in phase, ``knots[k] = p(k / m)``; positions at
            other phases come from a periodic cubic spline through the knots (exact for the
            analytic kinds up to the spline error, which is below 1e-9 of the scale at m = 4096).
    """

    kind: str
    period: float
    knots: FloatArray
    _spline: Any = field(repr=False, default=None)  # the CubicSpline, made by __post_init__
    _index: PolylineIndex | None = field(repr=False, default=None)
    _key: str = field(repr=False, default="")

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicSpline

        k = np.array(self.knots, dtype=np.float64, copy=True)
        if k.ndim != 2 or k.shape[1] != 2 or k.shape[0] < 4:
            raise TrajectoryError("a trajectory needs at least 4 points of shape (m, 2)")
        if not np.all(np.isfinite(k)):
            raise TrajectoryError("trajectory points must be finite")
        if not (math.isfinite(self.period) and self.period > 0):
            raise TrajectoryError(f"trajectory period must be > 0, got {self.period}")
        k.setflags(write=False)
        object.__setattr__(self, "knots", k)
        s = np.arange(k.shape[0] + 1) / k.shape[0]
        closed = np.vstack([k, k[:1]])
        object.__setattr__(self, "_spline", CubicSpline(s, closed, bc_type="periodic"))

    @property
    def key(self) -> str:
        """A content hash (kind, period, knots): equal paths have equal keys."""
        if not self._key:
            import hashlib

            h = hashlib.sha1(f"{self.kind}|{self.period!r}|".encode())
            h.update(self.knots.tobytes())
            object.__setattr__(self, "_key", h.hexdigest())
        return self._key

    def at_phase(self, phase: ArrayLike) -> FloatArray:
        """Positions (..., 2) at phases (...,) (any real; taken modulo 1)."""
        return np.asarray(self._spline(np.mod(np.asarray(phase, dtype=np.float64), 1.0)))

    def at_time(self, t: ArrayLike, t0: float = 0.0) -> FloatArray:
        """Target positions (..., 2) at times ``t`` (s), phase 0 at ``t0``."""
        return self.at_phase((np.asarray(t, dtype=np.float64) - t0) / self.period)

    def dense(self, m: int = 4096) -> FloatArray:
        """The path as a closed polyline of ``m`` points (m, 2), uniform in phase."""
        return self.at_phase(np.arange(m) / m)

    @property
    def start(self) -> FloatArray:
        """The point at phase 0, shape (2,)."""
        return self.at_phase(0.0)

    # centroid, scale and perimeter: computed once per path (each samples it densely; the
    # metrics of every run ask for them)
    @cached_property
    def centroid(self) -> FloatArray:
        """Time-averaged position over one cycle, shape (2,) (read-only)."""
        c = self.dense().mean(axis=0)
        c.setflags(write=False)
        return c

    @cached_property
    def scale(self) -> float:
        """RMS distance of the path from its centroid (the radius for a circle)."""
        d = self.dense()
        return float(np.sqrt(np.mean(np.sum((d - d.mean(axis=0)) ** 2, axis=1))))

    @cached_property
    def perimeter(self) -> float:
        """Length of the closed path."""
        d = self.dense()
        return float(np.sum(np.hypot(*(np.roll(d, -1, axis=0) - d).T)))

    def distance(self, points: ArrayLike) -> FloatArray:
        """Distance (...,) from each point (..., 2) to the nearest point of the path: to the
        two segments at the nearest vertex of the path as a polyline of 8192 points (exact,
        :mod:`lmorph.control.nearest`; points given in time order are the fast case)."""
        from lmorph.control.nearest import PolylineIndex

        index = self._index
        if index is None:
            index = PolylineIndex(self.dense(8192))
            object.__setattr__(self, "_index", index)
        p = np.asarray(points, dtype=np.float64)
        return index.distance(p.reshape(-1, 2)).reshape(p.shape[:-1])


def _rot(xy: FloatArray, deg: float) -> FloatArray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return xy @ np.array([[c, s], [-s, c]])


def make_trajectory(
    section: TrajectorySection, base: Path | None = None, m: int = 4096
) -> Trajectory:
    """Build the :class:`Trajectory` of a ``[trajectory]`` table; an equal path made before in
    this process (the same kind, period and knots) is returned instead, with what it has
    computed already (:func:`_shared`).

    Args:
        base: folder that a relative ``file`` is resolved against (the experiment file's folder).
        m: knots per cycle.
    """
    sec = section
    s = np.arange(m) / m
    sign = 1.0 if sec.direction == "ccw" else -1.0
    phi = math.radians(sec.start_deg) + sign * 2 * np.pi * s
    c = np.asarray(sec.center, dtype=np.float64)
    if sec.kind == "circle":
        xy = c + sec.radius * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    elif sec.kind == "ellipse":
        a, b = sec.radii
        xy = c + _rot(np.stack([a * np.cos(phi), b * np.sin(phi)], axis=1), sec.rotation_deg)
    elif sec.kind == "figure-eight":
        a, b = sec.radii
        xy = c + _rot(
            np.stack([a * np.sin(phi), b * np.sin(phi) * np.cos(phi)], axis=1), sec.rotation_deg
        )
    elif sec.kind == "lissajous":
        a, b = sec.radii
        fx, fy = sec.frequencies
        ph = math.radians(sec.phase_deg)
        xy = c + _rot(
            np.stack([a * np.sin(fx * phi + ph), b * np.sin(fy * phi)], axis=1), sec.rotation_deg
        )
    else:
        path = Path(sec.file)  # type: ignore[arg-type]
        if base is not None and not path.is_absolute():
            path = base / path
        xy = _csv_path(path, sec.resample, m)
    return _shared(sec.kind, float(sec.period), np.ascontiguousarray(xy, np.float64).tobytes())


@lru_cache(maxsize=8)
def _shared(kind: str, period: float, knots: bytes) -> Trajectory:
    """The path of these knots (float64 x, y pairs as bytes), made once per process for the
    last few: every experiment of a study or an evolution (one per seed) makes the same path,
    whose spline, nearest-point index, scale and perimeter (≈ 4 ms) are then made once. A
    Trajectory is immutable and what it computes lazily depends on its kind, period and knots
    alone, so sharing it changes no number."""
    return Trajectory(kind=kind, period=period, knots=np.frombuffer(knots).reshape(-1, 2))


def _csv_path(path: Path, resample: str, m: int) -> FloatArray:
    from scipy.interpolate import CubicSpline

    from lmorph.io.fileio import read_text
    from lmorph.limits import MAX_CSV_ROWS

    text = read_text(path, "CSV file", TrajectoryError, key="trajectory.file")
    try:
        rows = [
            [v.strip() for v in r]
            for r in csv.reader(text.splitlines())
            if r and "".join(r).strip() and not r[0].lstrip().startswith("#")
        ]
    except csv.Error as exc:
        raise TrajectoryError(f"{path}: not a CSV table: {exc}") from None
    if len(rows) > MAX_CSV_ROWS + 1:
        raise TrajectoryError(
            f"{path}: {len(rows):,} rows, more than lmorph.limits.MAX_CSV_ROWS = {MAX_CSV_ROWS:,}"
        )
    header = None
    if rows and not _is_number(rows[0][0]):
        header = [h.lower() for h in rows[0]]
        rows = rows[1:]
    widths = {len(r) for r in rows}
    if len(widths) > 1:
        first = next(i for i, r in enumerate(rows) if len(r) != len(rows[0]))
        raise TrajectoryError(
            f"{path}: row {first + 1 + (header is not None)} has {len(rows[first])} values, the "
            f"first row {len(rows[0])}"
        )
    data = np.zeros((len(rows), widths.pop() if widths else 0))
    for i, r in enumerate(rows):
        for k, v in enumerate(r):
            try:
                data[i, k] = float(v)
            except ValueError:
                raise TrajectoryError(
                    f"{path}: row {i + 1 + (header is not None)}, column {k + 1}: {v!r} is not "
                    "a number"
                ) from None
    if data.shape[1] not in (2, 3) or data.shape[0] < 4:
        raise TrajectoryError(
            f"{path}: need at least 4 rows of 'x, y' or 't, x, y' (got {data.shape[0]} rows of "
            f"{data.shape[1]} values)"
        )
    if not np.all(np.isfinite(data)):
        raise TrajectoryError(f"{path}: values must be finite")
    if header is not None and data.shape[1] == 3 and header[0] not in ("t", "time"):
        raise TrajectoryError(f"{path}: with three columns the first must be 't'")
    if header is not None and len(header) != data.shape[1]:
        raise TrajectoryError(
            f"{path}: the header has {len(header)} names, the rows {data.shape[1]} values"
        )
    if data.shape[1] == 3 and np.any(np.diff(data[:, 0]) <= 0):
        k = int(np.argmax(np.diff(data[:, 0]) <= 0))
        raise TrajectoryError(
            f"{path}: the times (column 't') must increase, row {k + 2 + (header is not None)} "
            f"has t = {data[k + 1, 0]:g} after {data[k, 0]:g}"
        )
    pts = data[:, -2:]
    if np.hypot(*(pts[-1] - pts[0])) < 1e-12:
        pts = pts[:-1]  # the file repeated its first point to close the path
        data = data[:-1]
    if pts.shape[0] < 4:
        raise TrajectoryError(f"{path}: need at least 4 different points")
    closed = np.vstack([pts, pts[:1]])
    if resample == "time":
        if data.shape[1] != 3:
            raise TrajectoryError(f"{path}: resample = 'time' needs a 't' column")
        t = data[:, 0]
        if np.any(np.diff(t) <= 0):
            raise TrajectoryError(f"{path}: times must increase")
        dt_close = np.median(np.diff(t))
        u = np.append(t - t[0], t[-1] - t[0] + dt_close)
        u = u / u[-1]
        return CubicSpline(u, closed, bc_type="periodic")(np.arange(m) / m)
    chord = np.hypot(*np.diff(closed, axis=0).T)
    if np.any(chord <= 0):
        raise TrajectoryError(f"{path}: two consecutive points coincide")
    u = np.append(0.0, np.cumsum(chord))
    spl = CubicSpline(u / u[-1], closed, bc_type="periodic")
    fine = np.linspace(0.0, 1.0, 16 * m + 1)
    fp = spl(fine)
    arc = np.append(0.0, np.cumsum(np.hypot(*np.diff(fp, axis=0).T)))
    return spl(np.interp(np.arange(m) / m * arc[-1], arc, fine))


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True
