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
from dataclasses import dataclass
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


def _f(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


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
) -> dict[str, Any]:
    """Metrics of an exploitation run.

    Args:
        time: (rows,) s, exploitation clock (t = 0 at the start of the fade).
        effector: (rows, 2) end-effector positions.
        fade_time: t1, s.
        path_t0: time of the path's phase 0 (the guided cycle's start), s.
        diverged: (time, message) when the simulation stopped early on an instability.

    Returns:
        a JSON-ready dict: ``trajectory``, ``cycles``, ``blows``, ``lost_control`` (+ reason,
        time), ``success``, ``shape_error`` / ``phase_error`` summaries of the free run.
    """
    t = np.asarray(time, dtype=np.float64)
    p = np.asarray(effector, dtype=np.float64)
    T = traj.period
    scale = traj.scale
    perim = traj.perimeter
    e_shape = traj.distance(p)
    target = traj.at_time(t, t0=path_t0)
    e_phase = np.hypot(*(p - target).T)
    end = float(t[-1]) if t.size else 0.0
    cycles = []
    # cycles start with the path (the approach before it is not a cycle)
    k0 = math.floor((max(float(t[0]), path_t0) + 1e-9) / T) if t.size else 0
    lost_reason, lost_time = None, None
    k = k0
    while t.size and k * T < end - 1e-9:
        a, b = k * T, (k + 1) * T
        sel = (t >= max(a, path_t0) - 1e-9) & (t < b - 1e-9)
        if np.count_nonzero(sel) < 2:
            k += 1
            continue
        tt = t[sel]
        complete = bool(tt[0] <= a + 1e-9 and tt[-1] >= b - 2 * (tt[1] - tt[0]))
        phase = "guided" if b <= 1e-9 else ("fade" if a < fade_time - 1e-9 else "free")
        es, ep = e_shape[sel], e_phase[sel]
        centroid = p[sel].mean(axis=0)
        tc = target[sel].mean(axis=0)
        travelled = float(np.sum(np.hypot(*np.diff(p[sel], axis=0).T)))
        expected = perim * (tt[-1] - tt[0]) / T
        rmse = float(np.sqrt(np.mean(es**2)))
        cyc = {
            "index": k - k0,
            "phase": phase,
            "start": float(a),
            "complete": complete,
            "rmse": rmse,
            "max_error": float(es.max()),
            "rel_rmse": rmse / scale,
            "rel_max_error": float(es.max()) / scale,
            "phase_rmse": float(np.sqrt(np.mean(ep**2))),
            "phase_max_error": float(ep.max()),
            "rel_phase_rmse": float(np.sqrt(np.mean(ep**2))) / scale,
            "drift": float(np.hypot(*(centroid - tc))),
            "drift_vector": [float(v) for v in centroid - tc],
            "travelled": travelled / expected if expected > 0 else None,
        }
        cycles.append(cyc)
        if a >= fade_time - 1e-9 and lost_reason is None:
            if rmse > options.lost_threshold * scale:
                lost_reason = (
                    f"cycle {cyc['index']}: shape RMSE {rmse:.3g} > "
                    f"{options.lost_threshold:g} × scale {scale:.3g}"
                )
                lost_time = float(a)
            elif expected > 0 and travelled < options.stop_fraction * expected:
                lost_reason = (
                    f"cycle {cyc['index']}: the arm stopped off the path (travelled "
                    f"{travelled / expected:.2f} of the path length)"
                )
                lost_time = float(a)
        k += 1
    if diverged is not None and lost_reason is None:
        lost_time, lost_reason = float(diverged[0]), f"simulation diverged: {diverged[1]}"

    starts = sorted(float(bw.start) for bw in blows)
    blow_out = []
    for bw in blows:
        blow_out.append(_recovery(t, e_shape, bw, starts, fade_time, T, scale, options))
    free = t >= fade_time
    recovered = all(
        bw["recovery_time"] is not None and bw["recovery_time"] <= options.success_recovery * T
        for bw in blow_out
    )
    summary = {}
    for name, err in (("shape_error", e_shape), ("phase_error", e_phase)):
        if np.any(free):
            r = float(np.sqrt(np.mean(err[free] ** 2)))
            summary[name] = {"rmse": r, "max": float(err[free].max()), "rel_rmse": r / scale}
        else:
            summary[name] = {"rmse": None, "max": None, "rel_rmse": None}
    free_cycles = [c for c in cycles if c["phase"] == "free" and c["complete"]]
    return {
        "trajectory": {
            "kind": traj.kind,
            "scale": scale,
            "period": T,
            "centroid": [float(v) for v in traj.centroid],
            "perimeter": perim,
        },
        "cycles": cycles,
        "blows": blow_out,
        "lost_control": lost_reason is not None,
        "lost_control_reason": lost_reason,
        "lost_control_time": lost_time,
        "success": lost_reason is None and recovered,
        "free_run": {
            **summary,
            "max_drift": max((c["drift"] for c in free_cycles), default=None),
            "final_drift": free_cycles[-1]["drift"] if free_cycles else None,
            "cycles": len(free_cycles),
        },
    }


def _recovery(
    t: np.ndarray,
    e: np.ndarray,
    bw: Blow,
    starts: list[float],
    fade_time: float,
    T: float,
    scale: float,
    opt: MetricOptions,
) -> dict[str, Any]:
    out: dict[str, Any] = {
        "start": float(bw.start),
        "duration": float(bw.duration),
        "force": [float(v) for v in bw.force],
        "recovery_time": None,
        "band": None,
        "peak_error": None,
    }
    lo = max(bw.start - T, fade_time) if bw.start - fade_time >= 0.25 * T else bw.start - T
    pre = (t >= lo) & (t < bw.start)
    after = t >= bw.start
    if not np.any(pre) or not np.any(after):
        return out
    band = float(e[pre].max()) * (1 + opt.band_rel) + opt.band_abs * scale
    out["band"] = band
    nxt = min((s for s in starts if s > bw.start + 1e-12), default=math.inf)
    win = after & (t < nxt)
    out["peak_error"] = (
        float(e[win & (t < bw.start + T)].max()) if np.any(win & (t < bw.start + T)) else None
    )
    idx = np.flatnonzero(win)
    ok = e[idx] <= band
    tw = t[idx]
    bad_cum = np.concatenate([[0], np.cumsum(~ok)])
    hold = opt.hold * T
    j_end = np.searchsorted(tw, tw + hold - 1e-9, side="left")  # first index at/after t + hold
    cand = np.flatnonzero((tw >= bw.start + bw.duration - 1e-9) & (j_end < tw.size) & ok)
    good = cand[bad_cum[j_end[cand] + 1] - bad_cum[cand] == 0]
    if good.size:
        out["recovery_time"] = float(tw[good[0]] - bw.start)
    return out
