"""Figures of a control run (reads a :class:`lmorph.control.ControlResult`; never simulates).

- :func:`trajectory_figure`: the paper's Figure 3, the target path dashed, the end-effector path
  (guided cycle grey, free run coloured), the blow periods drawn thick black with force arrows;
- :func:`velocities_figure`: joint velocities, guided ``v_pre`` against the network's
  ``W·l + b`` (the command actually applied is drawn too);
- :func:`error_figure`: shape and phase error over time, the guided / fade / free phases shaded,
  the blows marked.

Matplotlib's object API (no pyplot state), Agg.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from lmorph.control import BlowMetrics, ControlResult

_PHASE_COLORS = {"guided": "#dddddd", "fade": "#ffe9b3", "free": "#ffffff"}


def _blows(result: ControlResult) -> tuple[BlowMetrics, ...]:
    return result.metrics.tracking.blows


def envelope(x: np.ndarray, y: np.ndarray, buckets: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """A curve thinned for drawing: per bucket of consecutive points its lowest and highest
    point, in order (so spikes stay), when the curve has more than ``2·buckets`` points; the
    last point is always kept."""
    n = len(x)
    if n <= 2 * buckets:
        return x, y
    b = n // buckets
    blocks = np.asarray(y[: b * buckets]).reshape(buckets, b)
    base = np.arange(buckets) * b
    idx = np.unique(
        np.concatenate(
            [
                base + blocks.argmin(axis=1),
                base + blocks.argmax(axis=1),
                np.arange(b * buckets, n),
                [n - 1],
            ]
        )
    )
    return x[idx], y[idx]


def trajectory_figure(result: ControlResult, *, size: tuple[float, float] = (5.5, 5.5)) -> Figure:
    """The paper's Figure 3 for ``result``."""
    fig = Figure(figsize=size)
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.1, top=0.93)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    path = result.trajectory.dense(1024)
    closed = np.vstack([path, path[:1]])
    t = np.asarray(result.time)
    eff = _effector(result)
    guided = t < 0.0  # t = 0 starts the fade
    for sel, color, label in (
        (guided, "0.6", "guided"),
        (~guided, "tab:blue", "network (fade, free)"),
    ):
        pts = eff[sel]
        pts = (
            pts[np.unique(np.r_[np.arange(0, len(pts), max(1, len(pts) // 8000)), len(pts) - 1])]
            if len(pts)
            else pts
        )
        ax.plot(pts[:, 0], pts[:, 1], color=color, lw=1.0, label=label)
    ax.plot(closed[:, 0], closed[:, 1], "k--", lw=1.2, label="target")
    span = float(np.ptp(closed, axis=0).max())
    for k, (p, d) in enumerate(blow_arrows(t, eff, _blows(result), span), start=1):
        b = _blows(result)[k - 1]
        sel = (t >= b.start) & (t < b.start + b.duration)
        ax.plot(eff[sel, 0], eff[sel, 1], color="k", lw=4, solid_capstyle="butt")
        if p is None or d is None:  # both None for a blow outside the run
            continue
        ax.annotate(
            "",
            xy=p,  # type: ignore[arg-type]  # the stub wants a tuple; an array (2,) works
            xytext=p - d,
            arrowprops={"arrowstyle": "->", "lw": 1.5, "color": "k"},
        )
        label_x, label_y = p - 1.15 * d
        ax.text(label_x, label_y, f"$F_{k}$", ha="center", va="center")
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    lost = result.metrics.lost_control
    ax.set_title("end-effector path" + (" (control lost)" if lost else ""))
    ax.legend(loc="upper right", fontsize="small")
    return fig


def blow_arrows(
    t: np.ndarray, eff: np.ndarray, blows: Sequence[BlowMetrics], span: float
) -> list[tuple[np.ndarray | None, np.ndarray | None]]:
    """Arrow head and vector (each (2,)) per blow, (None, None) for a blow outside the run.

    The head sits at the effector's position when the blow starts, the arrow (length
    0.25·span) points along the force. Blows at (nearly) the same place of the path, e.g. at
    the same phase of later cycles, would draw on top of each other: the k-th such blow's
    arrow is moved sideways (perpendicular to its force) by 0.15·span per earlier blow within
    0.1·span, alternating sides, so arrows and labels stay apart.
    """
    out: list[tuple[np.ndarray | None, np.ndarray | None]] = []
    placed: list[np.ndarray] = []
    for b in blows:
        sel = (t >= b.start) & (t < b.start + b.duration)
        if not np.any(sel):
            out.append((None, None))
            continue
        p0 = eff[sel][0]
        f = np.asarray(b.force, dtype=float)
        u = f / (np.hypot(*f) or 1.0)
        d = u * 0.25 * span
        near = sum(1 for q in placed if np.hypot(*(q - p0)) < 0.1 * span)
        side = 1.0 if near % 2 else -1.0
        shift = np.array([-u[1], u[0]]) * 0.15 * span * ((near + 1) // 2) * side
        placed.append(p0)
        out.append((p0 + shift, d))
    return out


def _effector(result: ControlResult) -> np.ndarray:
    return np.asarray(result.exploitation.effector)


def _shade(ax: Any, result: ControlResult) -> None:
    t = np.asarray(result.time)
    if t.size == 0:
        return
    t1 = result.metrics.schedule.fade_time
    for a, b, ph in ((t[0], 0.0, "guided"), (0.0, t1, "fade"), (t1, t[-1], "free")):
        if b > a:
            ax.axvspan(a, b, color=_PHASE_COLORS[ph], zorder=0, lw=0)
            ax.text(
                (a + b) / 2,
                1.0,
                ph,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize="x-small",
            )
    for b in _blows(result):
        ax.axvspan(b.start, b.start + b.duration, color="k", alpha=0.6, lw=0)


def velocities_figure(result: ControlResult, *, size: tuple[float, float] = (8.0, 5.0)) -> Figure:
    """Guided joint velocities against the network's output, per joint."""
    fig = Figure(figsize=size)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.1, top=0.95, hspace=0.12)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True)
    t = np.asarray(result.time)
    n = min(len(t) - 1, len(result.guidance.v_pre))
    v_pre = np.asarray(result.guidance.v_pre)[:n]
    rec = result.exploitation
    for j, ax in enumerate(axes):
        _shade(ax, result)
        ax.plot(*envelope(t[:n], v_pre[:, j]), "k--", lw=1.0, label="guided $v^{pre}$")
        L = np.asarray(rec.lengths)[:n]
        v_morph = L @ np.asarray(result.readout.weights)[j] + result.readout.bias[j]
        ax.plot(*envelope(t[:n], v_morph), color="tab:orange", lw=0.8, label="network $W l + b$")
        ax.plot(
            *envelope(t[:n], np.asarray(rec.command)[:n, j]),
            color="tab:blue",
            lw=0.8,
            label="applied",
        )
        ax.set_ylabel(f"$\\dot\\theta_{j + 1}$ (rad/s)")
    axes[0].legend(loc="upper right", fontsize="x-small", ncols=3)
    axes[-1].set_xlabel("t (s), 0 = start of the fade")
    return fig


def error_figure(result: ControlResult, *, size: tuple[float, float] = (8.0, 3.5)) -> Figure:
    """Shape and phase error over time, phases shaded, blows marked."""
    fig = Figure(figsize=size)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.15, top=0.9)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _shade(ax, result)
    t = np.asarray(result.time)
    eff = _effector(result)
    ax.plot(
        *envelope(t, np.asarray(result.shape_error)),
        color="tab:red",
        lw=1.0,
        label="shape error (to nearest path point)",
    )
    ax.plot(
        *envelope(t, np.hypot(*(eff - np.asarray(result.target)).T)),
        color="tab:purple",
        lw=0.8,
        alpha=0.7,
        label="phase error (to time-aligned target)",
    )
    ax.set_xlabel("t (s), 0 = start of the fade")
    ax.set_ylabel("error (length units)")
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.legend(loc="upper left", fontsize="x-small")
    return fig
