"""Tracking metrics of a run: per-cycle errors, drift, loss of control, recovery after blows.

Time is the exploitation clock of the paper: t = 0 when the fade-over starts, the guided cycle(s)
before it (t < 0), the fade over [0, t1), the free run after. Definitions (``scale`` = the path's
size, a circle's radius; relative values are divided by it):

- shape error e(t): distance from the end effector to the nearest point of the target path;
- phase error: distance to the time-aligned target ``p(t / period)`` (phase 0 at the start of
  the guided cycle);
- cycles ``[k·T, (k+1)·T)``; phase ``guided`` (ends by t = 0), ``fade`` (overlaps [0, t1)) or
  ``free``; per cycle RMSE and maximum of both errors, absolute and relative; the last cycle may
  be partial (``complete: false``);
- drift: distance between the effector's mean position over the cycle and the target's mean
  position over the same times (the path's centroid for a complete cycle);
- lost control: a cycle after the fade whose shape RMSE exceeds ``lost_threshold·scale``, or in
  which the effector travelled less than ``stop_fraction`` of the path length it should have (the
  arm stopped off the path, the failure the paper reports), or a simulation that diverged;
- recovery time after a blow (from the blow's start): the first time after the blow's end from
  which the shape error stays within the pre-blow band for ``hold`` seconds (not crossing the next
  blow's start or the end of the run); null when never. Band = ``max e`` over the cycle before
  the blow (after the fade) × (1 + ``band_rel``) + ``band_abs``·scale.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lmorph.control.trajectory import Trajectory


@dataclass(frozen=True)
class MetricOptions:
    """Thresholds of the metrics (see the module docstring); relative ones are × scale."""

    lost_threshold: float = 0.5
    stop_fraction: float = 0.2
    hold: float = 0.5  # cycles the error must stay in band to count as recovered
    band_rel: float = 0.1
    band_abs: float = 0.02
    success_recovery: float = 1.5  # cycles: a run succeeds when every blow recovers within it


@dataclass(frozen=True)
class Blow:
    """A blow for the metrics: start (s, exploitation clock), duration (s), force (N)."""

    start: float
    duration: float
    force: tuple[float, float]


class Jsonable:
    """Mixin of the result dataclasses: ``to_json()`` gives the fields as a JSON-ready dict, in
    declaration order (tuples become lists)."""

    def to_json(self) -> dict[str, Any]:
        return _plain(asdict(self))  # type: ignore[call-overload]


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj


@dataclass(frozen=True)
class PathInfo(Jsonable):
    """The target path: kind, scale (a circle's radius), period (s), centroid, perimeter."""

    kind: str
    scale: float
    period: float
    centroid: tuple[float, float]
    perimeter: float


@dataclass(frozen=True)
class CycleMetrics(Jsonable):
    """One cycle ``[k·T, (k+1)·T)`` of the exploitation clock (see the module docstring).

    ``rmse``/``max_error``: shape error; ``phase_*``: time-aligned error; ``rel_*``: / scale;
    ``drift``: centroid shift, ``drift_vector`` its (dx, dy); ``travelled``: path length
    travelled / expected (None when nothing was expected).
    """

    index: int
    phase: str
    start: float
    complete: bool
    rmse: float
    max_error: float
    rel_rmse: float
    rel_max_error: float
    phase_rmse: float
    phase_max_error: float
    rel_phase_rmse: float
    drift: float
    drift_vector: tuple[float, float]
    travelled: float | None


@dataclass(frozen=True)
class BlowMetrics(Jsonable):
    """One blow and the recovery from it (recovery_time from the blow's start, s; None: never;
    band: the pre-blow error band; peak_error: largest shape error within a cycle)."""

    start: float
    duration: float
    force: tuple[float, float]
    recovery_time: float | None
    band: float | None
    peak_error: float | None


@dataclass(frozen=True)
class ErrorSummary(Jsonable):
    """An error over the free run: RMSE, maximum, RMSE / scale (None without a free run)."""

    rmse: float | None
    max: float | None
    rel_rmse: float | None


@dataclass(frozen=True)
class FreeRun(Jsonable):
    """The free run after the fade: shape and phase errors, largest and final drift of its
    complete cycles, and how many complete cycles it had."""

    shape_error: ErrorSummary
    phase_error: ErrorSummary
    max_drift: float | None
    final_drift: float | None
    cycles: int


@dataclass(frozen=True)
class Tracking(Jsonable):
    """What :func:`control_metrics` measures of an exploitation run."""

    trajectory: PathInfo
    cycles: tuple[CycleMetrics, ...]
    blows: tuple[BlowMetrics, ...]
    lost_control: bool
    lost_control_reason: str | None
    lost_control_time: float | None
    success: bool
    free_run: FreeRun

    @property
    def worst_recovery(self) -> float | None:
        """The longest recovery time (0 without blows; None when a blow never recovered)."""
        times = [b.recovery_time for b in self.blows]
        if any(t is None for t in times):
            return None
        return max((t for t in times if t is not None), default=0.0)


def control_metrics(
    time: ArrayLike,
    effector: ArrayLike,
    traj: Trajectory,
    *,
    fade_time: float,
    path_t0: float,
    blows: Sequence[Blow] = (),
    options: MetricOptions = MetricOptions(),
    diverged: tuple[float, str] | None = None,
    shape_error: ArrayLike | None = None,
    target: ArrayLike | None = None,
) -> Tracking:
    """Metrics of an exploitation run.

    Args:
        time: (rows,) s, exploitation clock (t = 0 at the start of the fade).
        effector: (rows, 2) end-effector positions.
        fade_time: t1, s.
        path_t0: time of the path's phase 0 (the guided cycle's start), s.
        diverged: (time, message) when the simulation stopped early on an instability; the run
            then counts as lost control and never as a success.
        shape_error: (rows,) ``traj.distance(effector)`` when the caller has it already.
        target: (rows, 2) ``traj.at_time(time, t0=path_t0)`` when the caller has it already.

    Returns:
        the :class:`Tracking` metrics (``to_json()`` gives their JSON form).
    """
    from lmorph.control import passes

    t = np.ascontiguousarray(time, dtype=np.float64)
    p = np.asarray(effector, dtype=np.float64)  # a recording's columns: read in place
    T = traj.period
    scale = traj.scale
    perim = traj.perimeter
    e_shape = np.ascontiguousarray(traj.distance(p) if shape_error is None else shape_error)
    target = np.ascontiguousarray(
        traj.at_time(t, t0=path_t0) if target is None else target, dtype=np.float64
    )
    e_phase = passes.phase_error(p, target)
    end = float(t[-1]) if t.size else 0.0
    cycles: list[CycleMetrics] = []
    # cycles start with the path (the approach before it is not a cycle)
    k0 = math.floor((max(float(t[0]), path_t0) + 1e-9) / T) if t.size else 0
    lost_reason, lost_time = None, None
    k = k0
    while t.size and k * T < end - 1e-9:
        a, b = k * T, (k + 1) * T
        # the rows max(a, path_t0) <= t < b (t is sorted: a slice, not a mask)
        sel = slice(
            int(np.searchsorted(t, max(a, path_t0) - 1e-9, side="left")),
            int(np.searchsorted(t, b - 1e-9, side="left")),
        )
        if sel.stop - sel.start < 2:
            k += 1
            continue
        t_first, t_second, t_last = t[sel.start], t[sel.start + 1], t[sel.stop - 1]
        complete = bool(t_first <= a + 1e-9 and t_last >= b - 2 * (t_second - t_first))
        phase = "guided" if b <= 1e-9 else ("fade" if a < fade_time - 1e-9 else "free")
        rows = sel.stop - sel.start
        s_es, max_es, s_ep, max_ep, px, py, tx, ty, travelled = passes.cycle_sums(
            e_shape, e_phase, p, target, sel.start, sel.stop
        )
        dx, dy = px / rows - tx / rows, py / rows - ty / rows
        expected = perim * (t_last - t_first) / T
        rmse = math.sqrt(s_es / rows)
        prmse = math.sqrt(s_ep / rows)
        cyc = CycleMetrics(
            index=k - k0,
            phase=phase,
            start=float(a),
            complete=complete,
            rmse=rmse,
            max_error=float(max_es),
            rel_rmse=rmse / scale,
            rel_max_error=float(max_es) / scale,
            phase_rmse=prmse,
            phase_max_error=float(max_ep),
            rel_phase_rmse=prmse / scale,
            drift=math.hypot(dx, dy),
            drift_vector=(dx, dy),
            travelled=travelled / expected if expected > 0 else None,
        )
        cycles.append(cyc)
        if a >= fade_time - 1e-9 and lost_reason is None:
            if rmse > options.lost_threshold * scale:
                lost_reason = (
                    f"cycle {cyc.index}: shape RMSE {rmse:.3g} > "
                    f"{options.lost_threshold:g} × scale {scale:.3g}"
                )
                lost_time = float(a)
            elif expected > 0 and travelled < options.stop_fraction * expected:
                lost_reason = (
                    f"cycle {cyc.index}: the arm stopped off the path (travelled "
                    f"{travelled / expected:.2f} of the path length)"
                )
                lost_time = float(a)
        k += 1
    if diverged is not None and lost_reason is None:
        lost_time, lost_reason = float(diverged[0]), f"simulation diverged: {diverged[1]}"

    starts = sorted(float(bw.start) for bw in blows)
    blow_out = tuple(
        _recovery(t, e_shape, bw, starts, fade_time, T, scale, options) for bw in blows
    )
    free = slice(int(np.searchsorted(t, fade_time, side="left")), None)  # t >= fade_time
    recovered = all(
        bw.recovery_time is not None and bw.recovery_time <= options.success_recovery * T
        for bw in blow_out
    )
    summary = {}
    for name, err in (("shape_error", e_shape), ("phase_error", e_phase)):
        if err[free].size:
            r = float(np.sqrt(np.mean(err[free] ** 2)))
            summary[name] = ErrorSummary(rmse=r, max=float(err[free].max()), rel_rmse=r / scale)
        else:
            summary[name] = ErrorSummary(rmse=None, max=None, rel_rmse=None)
    free_cycles = [c for c in cycles if c.phase == "free" and c.complete]
    centroid = traj.centroid
    return Tracking(
        trajectory=PathInfo(
            kind=traj.kind,
            scale=scale,
            period=T,
            centroid=(float(centroid[0]), float(centroid[1])),
            perimeter=perim,
        ),
        cycles=tuple(cycles),
        blows=blow_out,
        lost_control=lost_reason is not None,
        lost_control_reason=lost_reason,
        lost_control_time=lost_time,
        success=lost_reason is None and recovered and diverged is None,
        free_run=FreeRun(
            shape_error=summary["shape_error"],
            phase_error=summary["phase_error"],
            max_drift=max((c.drift for c in free_cycles), default=None),
            final_drift=free_cycles[-1].drift if free_cycles else None,
            cycles=len(free_cycles),
        ),
    )


def _recovery(
    t: np.ndarray,
    e: np.ndarray,
    bw: Blow,
    starts: list[float],
    fade_time: float,
    T: float,
    scale: float,
    opt: MetricOptions,
) -> BlowMetrics:
    from lmorph.control import passes

    out: dict[str, Any] = {
        "start": float(bw.start),
        "duration": float(bw.duration),
        "force": (float(bw.force[0]), float(bw.force[1])),
        "recovery_time": None,
        "band": None,
        "peak_error": None,
    }
    # t is ascending: every row set below is a slice, found by bisection
    lo = max(bw.start - T, fade_time) if bw.start - fade_time >= 0.25 * T else bw.start - T
    i_lo, i_start = np.searchsorted(t, (lo, bw.start), side="left")
    if i_start <= i_lo or i_start >= t.size:  # no row before the blow, or none after it
        return BlowMetrics(**out)
    band = float(e[i_lo:i_start].max()) * (1 + opt.band_rel) + opt.band_abs * scale
    out["band"] = band
    nxt = min((s for s in starts if s > bw.start + 1e-12), default=math.inf)
    i_next, i_cycle = np.searchsorted(t, (nxt, bw.start + T), side="left")
    i_peak = min(i_next, i_cycle)
    out["peak_error"] = float(e[i_start:i_peak].max()) if i_peak > i_start else None
    tw = t[i_start:i_next]
    i = passes.first_held(tw, e[i_start:i_next] <= band, bw.start + bw.duration, opt.hold * T)
    if i >= 0:
        out["recovery_time"] = float(tw[i] - bw.start)
    return BlowMetrics(**out)
