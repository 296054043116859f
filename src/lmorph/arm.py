"""The planar two-link robot arm: geometry, forward and inverse kinematics, Jacobian, attachments.

Conventions (all lengths in length units, angles in radians unless a name ends in ``_deg``):

- ``angles = (theta1, theta2)``: ``theta1`` is the upper arm's angle from the +x axis at the
  shoulder, ``theta2`` the lower arm's angle relative to the upper arm at the elbow.
  The lower arm's absolute angle is ``theta1 + theta2``.
- The paper's arm: segments 10 and 10, shoulder (0, 1), angles (90°, 0°), so the elbow is at
  (0, 11) and the end effector at (0, 21).
- A point attached to segment ``s`` at fraction ``at`` (0 at the segment's proximal joint, 1 at its
  distal end) with perpendicular ``offset`` (positive to the segment's left, i.e. along the segment
  direction rotated by +90°) moves rigidly with that segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmorph.errors import ConfigError, TrajectoryError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ArmGeometry:
    """Geometry of the two-link arm.

    Attributes:
        segments: lengths of the upper and lower arm, length units, both > 0.
        shoulder: shoulder position (x, y), length units.
        angles_deg: initial joint angles (theta1, theta2), degrees.

    Raises:
        ConfigError: a value that is not two finite numbers, or a segment length <= 0.
    """

    segments: tuple[float, float] = (10.0, 10.0)
    shoulder: tuple[float, float] = (0.0, 1.0)
    angles_deg: tuple[float, float] = (90.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("segments", "shoulder", "angles_deg"):
            value = getattr(self, name)
            try:
                pair = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                pair = ()
            if len(pair) != 2 or not all(math.isfinite(v) for v in pair):
                raise ConfigError(f"arm: {name} must be two finite numbers, got {value!r}")
            object.__setattr__(self, name, pair)
        if min(self.segments) <= 0:
            raise ConfigError(f"arm: segment lengths must be > 0, got {self.segments}")

    @property
    def angles(self) -> FloatArray:
        """Initial joint angles (theta1, theta2), radians, shape (2,)."""
        return np.deg2rad(np.asarray(self.angles_deg, dtype=np.float64))

    @property
    def reach(self) -> tuple[float, float]:
        """Inner and outer radius of the reachable annulus around the shoulder."""
        l1, l2 = self.segments
        return abs(l1 - l2), l1 + l2

    def to_json(self) -> dict:
        """The ``arm`` object of the network JSON format."""
        return {
            "segments": list(self.segments),
            "shoulder": list(self.shoulder),
            "angles_deg": list(self.angles_deg),
        }


def joint_positions(geom: ArmGeometry, angles: ArrayLike) -> FloatArray:
    """Shoulder, elbow and end-effector positions.

    Args:
        angles: joint angles, shape (..., 2), radians.

    Returns:
        positions, shape (..., 3, 2).
    """
    q = np.asarray(angles, dtype=np.float64)
    l1, l2 = geom.segments
    t1 = q[..., 0]
    t12 = q[..., 0] + q[..., 1]
    out = np.empty((*q.shape[:-1], 3, 2))
    out[..., 0, 0] = geom.shoulder[0]
    out[..., 0, 1] = geom.shoulder[1]
    out[..., 1, 0] = geom.shoulder[0] + l1 * np.cos(t1)
    out[..., 1, 1] = geom.shoulder[1] + l1 * np.sin(t1)
    out[..., 2, 0] = out[..., 1, 0] + l2 * np.cos(t12)
    out[..., 2, 1] = out[..., 1, 1] + l2 * np.sin(t12)
    return out


def forward(geom: ArmGeometry, angles: ArrayLike) -> FloatArray:
    """End-effector position for joint angles of shape (..., 2); returns shape (..., 2)."""
    return joint_positions(geom, angles)[..., 2, :]


def jacobian(geom: ArmGeometry, angles: ArrayLike) -> FloatArray:
    """Jacobian d(effector)/d(angles), shape (..., 2, 2): rows x, y; columns theta1, theta2."""
    q = np.asarray(angles, dtype=np.float64)
    l1, l2 = geom.segments
    t1 = q[..., 0]
    t12 = q[..., 0] + q[..., 1]
    jac = np.empty((*q.shape[:-1], 2, 2))
    jac[..., 0, 1] = -l2 * np.sin(t12)
    jac[..., 1, 1] = l2 * np.cos(t12)
    jac[..., 0, 0] = -l1 * np.sin(t1) + jac[..., 0, 1]
    jac[..., 1, 0] = l1 * np.cos(t1) + jac[..., 1, 1]
    return jac


def inverse(
    geom: ArmGeometry,
    points: ArrayLike,
    elbow: Literal["up", "down"] = "up",
    *,
    margin: float = 1e-9,
) -> FloatArray:
    """Joint angles that put the end effector at ``points``.

    Args:
        points: target positions, shape (..., 2), length units.
        elbow: ``"up"`` gives theta2 <= 0: the elbow lies to the left of (counter-clockwise
            from) the line from shoulder to effector; ``"down"`` gives theta2 >= 0, the mirror.
        margin: how close to the workspace boundary a point may be, length units.

    Returns:
        angles, shape (..., 2), radians; theta1 in (-pi, pi].

    Raises:
        TrajectoryError: a point lies outside the reachable annulus.
    """
    if elbow not in ("up", "down"):
        raise ValueError(f"elbow must be 'up' or 'down', got {elbow!r}")
    p = np.asarray(points, dtype=np.float64)
    l1, l2 = geom.segments
    dx = p[..., 0] - geom.shoulder[0]
    dy = p[..., 1] - geom.shoulder[1]
    r2 = dx * dx + dy * dy
    r = np.sqrt(r2)
    lo, hi = geom.reach
    bad = (r > hi - margin) | (r < lo + margin)
    if np.any(bad):
        pt = p.reshape(-1, 2)[int(np.argmax(np.ravel(bad)))]
        dist = float(np.hypot(*(pt - np.asarray(geom.shoulder))))
        raise TrajectoryError(
            f"point ({pt[0]:.4g}, {pt[1]:.4g}) is at distance {dist:.4g} "
            f"from the shoulder, outside the arm's reach ({lo:.4g}, {hi:.4g}) exclusive"
        )
    c2 = np.clip((r2 - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    s2 = np.sqrt(1.0 - c2 * c2)
    if elbow == "up":
        s2 = -s2
    t2 = np.arctan2(s2, c2)
    t1 = np.arctan2(dy, dx) - np.arctan2(l2 * s2, l1 + l2 * c2)
    t1 = (t1 + np.pi) % (2 * np.pi) - np.pi
    return np.stack([t1, t2], axis=-1)


def attachment_points(
    geom: ArmGeometry,
    angles: ArrayLike,
    segment: ArrayLike,
    at: ArrayLike,
    offset: ArrayLike,
) -> FloatArray:
    """World positions of points fixed to arm segments.

    Args:
        angles: joint angles, shape (2,), or (..., 2) for several poses, radians.
        segment: segment index per point (0 upper arm, 1 lower arm), shape (k,).
        at: fraction along the segment, shape (k,).
        offset: perpendicular offset (positive to the segment's left), shape (k,), length units.

    Returns:
        positions, shape (k, 2), or (..., k, 2) (each pose's the same as alone, bit for bit).
    """
    q = np.asarray(angles, dtype=np.float64)
    seg = np.asarray(segment, dtype=np.int64)
    at = np.asarray(at, dtype=np.float64)
    off = np.asarray(offset, dtype=np.float64)
    joints = joint_positions(geom, q)  # (..., 3, 2)
    phi = np.where(seg == 0, q[..., 0, None], q[..., 0, None] + q[..., 1, None])
    length = np.where(seg == 0, geom.segments[0], geom.segments[1])
    base = joints[..., seg, :]
    u = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    n = np.stack([-np.sin(phi), np.cos(phi)], axis=-1)
    return base + (at * length)[:, None] * u + off[:, None] * n


def attachment_velocities(
    geom: ArmGeometry,
    angles: ArrayLike,
    omega: ArrayLike,
    segment: ArrayLike,
    at: ArrayLike,
    offset: ArrayLike,
) -> FloatArray:
    """Velocities of points fixed to arm segments, shape (k, 2), for joint velocities ``omega``.

    ``omega`` is (d theta1/dt, d theta2/dt), shape (2,), rad per time unit; or several, shape
    (m, 2), for velocities (m, k, 2) (``numpy.eye(2)``: the Jacobian's two columns).
    ``angles`` (2,), or (..., 2) for several poses: velocities (..., k, 2) or (..., m, k, 2),
    each pose's the same as alone, bit for bit.
    """
    q = np.asarray(angles, dtype=np.float64)
    w = np.asarray(omega, dtype=np.float64)
    seg = np.asarray(segment, dtype=np.int64)
    at = np.asarray(at, dtype=np.float64)
    off = np.asarray(offset, dtype=np.float64)
    l1, l2 = geom.segments
    poses = q.shape[:-1]
    rates = (1,) * (w.ndim - 1)  # a broadcast axis for the rates when there are several
    t1, t12 = q[..., 0], q[..., 0] + q[..., 1]
    n1 = np.stack([-np.sin(t1), np.cos(t1)], axis=-1).reshape((*poses, *rates, 2))
    w1, w2 = w[..., 0, None], w[..., 1, None]  # (..., 1)
    elbow_vel = l1 * w1 * n1  # (poses..., rates..., 2)
    phi = np.where(seg == 0, t1[..., None], t12[..., None])  # (poses..., k)
    rate = np.where(seg == 0, w1, w1 + w2)  # (rates..., k)
    length = np.where(seg == 0, l1, l2)
    k = seg.shape[0]
    u = np.stack([np.cos(phi), np.sin(phi)], axis=-1).reshape((*poses, *rates, k, 2))
    n = np.stack([-np.sin(phi), np.cos(phi)], axis=-1).reshape((*poses, *rates, k, 2))
    base_vel = np.where((seg == 1)[:, None], elbow_vel[..., None, :], 0.0)
    return base_vel + rate[..., None] * ((at * length)[:, None] * n - off[:, None] * u)


def default_inputs() -> list[dict]:
    """The four default input nodes, "located next to the joints" (paper, Fig. 1).

    One tenth of a segment away from each joint, on the segment's axis: just past the shoulder
    and just before the elbow on the upper arm, just past the elbow and just before the end
    effector on the lower arm.
    """
    return [
        {"segment": 0, "at": 0.1, "offset": 0.0},
        {"segment": 0, "at": 0.9, "offset": 0.0},
        {"segment": 1, "at": 0.1, "offset": 0.0},
        {"segment": 1, "at": 0.9, "offset": 0.0},
    ]
