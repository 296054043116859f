"""The values that go into and come out of a simulation: forces, readout, state, recording."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmorph.errors import SimulationError

FloatArray = NDArray[np.float64]


def _ro(a: ArrayLike, shape: tuple[int, ...] | None = None) -> FloatArray:
    arr = np.array(a, dtype=np.float64, copy=True)
    if shape is not None:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class ForceWindow:
    """An external force on masses during a time window (the paper's "blow").

    Attributes:
        start: s, simulation time (t = step · dt, plus the initial state's time).
        duration: s; the force acts on every (sub)step whose start time t satisfies
            ``start <= t < start + duration`` (with a 1e-9 step tolerance against rounding).
        force: (fx, fy), N, on each chosen mass.
        masses: mass indices (rows of the network arrays); None = all free masses.
            Forces on anchors are ignored; on input masses they act on the arm in dynamic
            mode and are ignored in kinematic mode.
    """

    start: float
    duration: float
    force: tuple[float, float]
    masses: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", float(self.start))
        object.__setattr__(self, "duration", float(self.duration))
        f = tuple(float(v) for v in self.force)
        if len(f) != 2:
            raise SimulationError(f"ForceWindow.force must have two values, got {len(f)}")
        object.__setattr__(self, "force", f)
        if self.masses is not None:
            object.__setattr__(self, "masses", tuple(int(m) for m in self.masses))
        if not all(math.isfinite(v) for v in (self.start, self.duration, *f)):
            raise SimulationError("ForceWindow start, duration and force must be finite")
        if self.duration < 0:
            raise SimulationError(f"ForceWindow.duration must be >= 0, got {self.duration}")


@dataclass(frozen=True, eq=False)
class Readout:
    """Linear readout of spring lengths to joint-velocity commands: ``W @ l + b``.

    Attributes:
        weights: (2, springs), rad/s per length unit.
        bias: (2,), rad/s.
    """

    weights: FloatArray
    bias: FloatArray

    def __post_init__(self) -> None:
        w = _ro(self.weights)
        b = _ro(self.bias)
        if w.ndim != 2 or w.shape[0] != 2 or b.shape != (2,):
            raise SimulationError(
                f"readout weights must be (2, springs) and bias (2,), got {w.shape}, {b.shape}"
            )
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
            raise SimulationError("readout weights and bias must be finite")
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "bias", b)


@dataclass(frozen=True, eq=False)
class State:
    """A full simulation state, to continue a run.

    Attributes:
        positions: (masses, 2); velocities: (masses, 2); angles: (2,) rad;
        omega: (2,) joint velocities, rad/s; time: s.
    """

    positions: FloatArray
    velocities: FloatArray
    angles: FloatArray
    omega: FloatArray
    time: float

    def __post_init__(self) -> None:
        p = _ro(self.positions)
        v = _ro(self.velocities)
        if p.ndim != 2 or p.shape[1:] != (2,) or v.shape != p.shape:
            raise SimulationError(
                f"state positions and velocities must be (masses, 2), got {p.shape}, {v.shape}"
            )
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "velocities", v)
        object.__setattr__(self, "angles", _ro(self.angles, (2,)))
        object.__setattr__(self, "omega", _ro(self.omega, (2,)))
        object.__setattr__(self, "time", float(self.time))


@dataclass(frozen=True, eq=False)
class Recording:
    """What a run recorded. Row 0 is the initial state, row i the state after i·record_every
    steps (``steps // record_every + 1`` rows).

    Attributes:
        time: (rows,) s.
        lengths: (rows, springs) spring lengths (without sensor noise).
        effector: (rows, 2) end-effector position (zeros without an arm).
        angles: (rows, 2) joint angles, rad.
        omega: (rows, 2) joint velocities, rad/s.
        command: (rows, 2) joint-velocity command computed from row i's state, applied during
            the step after row i (last row: from the final state with the last table entries).
        positions: (rows, masses, 2) mass positions, when record_positions=True, else None.
        torque: (rows, 2) dynamic mode: motor torques applied during the step after row i
            (mean over substeps; last row: the torque the final state would get); else None.
        final: the state after the last step.
        substeps: (rows,) int, the substeps of the step after row i (0 on the last row).
        substeps_total: substeps taken over all steps of the run (their mean is
            ``substeps_total / steps``).

    Arrays are read-only. A recording made with :class:`RecordingBuffers` holds views into
    them, valid until those buffers are used again (copy what you keep).
    """

    time: FloatArray
    lengths: FloatArray
    effector: FloatArray
    angles: FloatArray
    omega: FloatArray
    command: FloatArray
    positions: FloatArray | None
    final: State
    torque: FloatArray | None = None
    substeps: NDArray[np.int64] | None = None
    substeps_total: int = 0

    @property
    def rows(self) -> int:
        return int(self.time.shape[0])
