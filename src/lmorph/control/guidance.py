"""Guided joint velocities ``v_pre`` along a trajectory, by inverse kinematics.

The guided motion over ``n`` steps of ``dt``: an optional *approach* from the arm's initial pose
to the path start (joint-space smoothstep over ``approach`` s; skipped when the effector already
is at the start), then the path itself, cycle after cycle. Joint angles are computed by
:func:`lmorph.arm.inverse` at every step (``elbow`` up or down) and unwrapped in time, so they are
continuous across cycles (a path around the shoulder adds 2π to θ1 per cycle). The velocity table
is the forward difference ``v_pre[i] = (θ[i+1] − θ[i]) / dt``, so a velocity-servo arm
(``θ += dt·v``) lands exactly on the IK angles at every step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lmorph.arm import ArmGeometry, forward, inverse
from lmorph.control.trajectory import Trajectory
from lmorph.errors import TrajectoryError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Guidance:
    """Guided joint angles and velocities on the step grid.

    Attributes:
        time: (n + 1,) s, the step grid ``t0 + i·dt`` (row 0 = the initial pose).
        angles: (n + 1, 2) rad, the guided angles at each grid time.
        v_pre: (n, 2) rad/s, the guided velocities of each step.
        target: (n + 1, 2) the guided effector positions (= the path after the approach).
        approach_steps: steps spent on the approach (0 when none).
        path_t0: simulation time of the path's phase 0 (the end of the approach).
    """

    time: FloatArray
    angles: FloatArray
    v_pre: FloatArray
    target: FloatArray
    approach_steps: int
    path_t0: float

    def head(self, steps: int) -> Guidance:
        """The first ``steps`` steps: exactly :func:`guidance` with ``steps`` (the motion does
        not depend on how long it goes on)."""
        if not 1 <= steps <= len(self.v_pre):
            raise ValueError(f"head({steps}) of a guidance of {len(self.v_pre)} steps")
        return Guidance(
            time=self.time[: steps + 1],
            angles=self.angles[: steps + 1],
            v_pre=self.v_pre[:steps],
            target=self.target[: steps + 1],
            approach_steps=self.approach_steps,
            path_t0=self.path_t0,
        )


def path_angles(
    arm: ArmGeometry, traj: Trajectory, phases: FloatArray, elbow: str, singularity: float
) -> FloatArray:
    """IK angles (n, 2) at the given phases, unwrapped; checks reach and singularities.

    Raises:
        TrajectoryError: a point is out of reach, or ``|sin θ2| < singularity`` there.
    """
    pts = traj.at_phase(phases)
    try:
        q = inverse(arm, pts, elbow)  # type: ignore[arg-type]
    except TrajectoryError as exc:
        raise TrajectoryError(f"trajectory ({traj.kind}): {exc}") from None
    s2 = np.abs(np.sin(q[:, 1]))
    if np.any(s2 < singularity):
        k = int(np.argmin(s2))
        raise TrajectoryError(
            f"trajectory ({traj.kind}) passes near a singularity of the arm at "
            f"({pts[k, 0]:.4g}, {pts[k, 1]:.4g}): |sin(theta2)| = {s2[k]:.3g} < "
            f"trajectory.singularity = {singularity:g} (arm stretched out or folded back)"
        )
    return np.unwrap(q, axis=0)


_MEMO: dict[tuple[Any, ...], Guidance] = {}
#: The memo's budget, bytes: about 30 guided motions of the paper's run (67,000 steps, 3.7 MB
#: each), so that a suite's paths (each task's, for each arm of a study) all stay in it; at
#: most an eighth of :func:`lmorph.limits.max_memory`.
MEMO_BYTES = 128 * 2**20


def _nbytes(g: Guidance) -> int:
    return g.time.nbytes + g.angles.nbytes + g.v_pre.nbytes + g.target.nbytes


def guidance_memo(
    arm: ArmGeometry,
    traj: Trajectory,
    steps: int,
    dt: float,
    *,
    elbow: str = "up",
    approach: float = 2.0,
    singularity: float = 0.05,
) -> Guidance:
    """:func:`guidance`, remembered for the last (arm, path, dt, options) within
    :data:`MEMO_BYTES`: every network of a study or an evolution is guided along the same
    motions (values are read-only, so they are shared safely). One motion is kept per key, the
    longest asked for; a shorter one is its :meth:`Guidance.head` (the same numbers)."""
    if steps < 1:
        # refused there
        return guidance(
            arm, traj, steps, dt, elbow=elbow, approach=approach, singularity=singularity
        )
    key = (arm, traj.key, float(dt), elbow, float(approach), float(singularity))
    hit = _MEMO.pop(key, None)
    if hit is None or len(hit.v_pre) < steps:
        hit = guidance(
            arm, traj, steps, dt, elbow=elbow, approach=approach, singularity=singularity
        )
    _MEMO[key] = hit  # the most recently used last
    from lmorph.limits import max_memory

    budget = min(MEMO_BYTES, max_memory() // 8)
    total = sum(_nbytes(g) for g in _MEMO.values())
    while len(_MEMO) > 1 and total > budget:
        total -= _nbytes(_MEMO.pop(next(iter(_MEMO))))
    return hit if len(hit.v_pre) == steps else hit.head(steps)


def guidance(
    arm: ArmGeometry,
    traj: Trajectory,
    steps: int,
    dt: float,
    *,
    elbow: str = "up",
    approach: float = 2.0,
    singularity: float = 0.05,
    t0: float = 0.0,
) -> Guidance:
    """The guided motion for ``steps`` steps of ``dt`` s starting from the arm's initial pose.

    Args:
        approach: seconds for the joint-space approach to the path start (when the initial
            effector position is more than 1e-9 from the path start). 0 with a distant start
            raises :class:`TrajectoryError`.
        t0: simulation time of row 0.
    """
    if steps < 1:
        raise TrajectoryError(f"need at least one step, got {steps}")
    q0 = arm.angles
    start = traj.start
    gap = float(np.hypot(*(forward(arm, q0) - start)))
    n_app = 0
    if gap > 1e-9:
        n_app = round(approach / dt)
        if n_app < 1:
            raise TrajectoryError(
                f"the arm starts with its effector at distance {gap:.4g} from the path start "
                f"({start[0]:.4g}, {start[1]:.4g}); set trajectory.approach > 0 s"
            )
    n_path = max(steps + 1 - n_app, 1)
    # reach and singularities over one whole cycle, whatever the run's length
    path_angles(arm, traj, np.arange(2048) / 2048, elbow, singularity)
    phases = np.arange(n_path, dtype=np.float64) * dt / traj.period
    q_path = path_angles(arm, traj, phases, elbow, singularity)
    if n_app:
        # the path's start angles nearest (mod 2π) to the initial pose
        shift = 2 * np.pi * np.round((q0 - q_path[0]) / (2 * np.pi))
        q_path = q_path + shift
        u = np.arange(n_app) / n_app
        w = u * u * (3.0 - 2.0 * u)
        q_app = q0 + w[:, None] * (q_path[0] - q0)
        q = np.vstack([q_app, q_path])[: steps + 1]
    else:
        q = q_path[: steps + 1]
    v = np.diff(q, axis=0) / dt
    time = t0 + np.arange(steps + 1, dtype=np.float64) * dt
    target = forward(arm, q)
    for a in (time, q, v, target):
        a.setflags(write=False)
    return Guidance(
        time=time, angles=q, v_pre=v, target=target, approach_steps=n_app, path_t0=t0 + n_app * dt
    )
