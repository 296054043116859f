"""GIF animation of a run: the arm and the network moving, springs coloured by strain.

Reads recorded data only (never simulates). Frames are drawn with matplotlib's Agg canvas by
blitting: the static parts (axes, ticks, colour bar, target, anchors) are rendered once and only
the moving artists are drawn per frame (about 8x faster than redrawing whole figures); Pillow
(a matplotlib dependency) writes the GIF. No external binary.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure
from numpy.typing import NDArray

from lmorph.arm import ArmGeometry, joint_positions
from lmorph.network import ANCHOR, INPUT, Network


def animate_run(
    path: str | Path,
    network: Network,
    geometry: ArmGeometry,
    time: NDArray[np.float64],
    angles: NDArray[np.float64],
    positions: NDArray[np.float64],
    target: NDArray[np.float64] | None = None,
    blows: Sequence[tuple[float, float, tuple[float, float]]] = (),
    phases: Sequence[tuple[float, float, str]] = (),
    *,
    frames: int = 120,
    fps: int = 15,
    dpi: int = 72,
    strain_limit: float = 0.3,
) -> int:
    """Write a GIF of the run and return the number of frames.

    Args:
        time: (rows,) s; angles: (rows, 2) rad; positions: (rows, masses, 2) length units.
        target: (k, 2) points of the target path, drawn dashed.
        blows: ``(start, duration, force)`` per blow; frames inside one show an arrow.
        phases: ``(start, end, name)`` intervals, the current one is named in the title.
        frames: number of frames, spread evenly over the recording.
        strain_limit: strain (length / rest − 1) at which the colour saturates.
    """
    rows = len(time)
    pick = np.unique(np.linspace(0, rows - 1, min(frames, rows)).round().astype(np.int64))
    springs = network.springs
    rest = network.rest_length

    fig = Figure(figsize=(5.0, 5.0), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_aspect("equal")
    everything = positions[pick].reshape(-1, 2)
    joints_all = joint_positions(geometry, angles[pick]).reshape(-1, 2)
    pts = np.vstack([everything, joints_all] + ([target] if target is not None else []))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * float(np.max(hi - lo)) + 1.0
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_xlabel("x (length units)")
    ax.set_ylabel("y (length units)")
    if target is not None:
        ax.plot(*np.vstack([target, target[:1]]).T, "--", color="0.4", lw=1.0, label="target")

    norm = TwoSlopeNorm(vcenter=0.0, vmin=-strain_limit, vmax=strain_limit)
    lines = LineCollection([], cmap="coolwarm", norm=norm, linewidths=1.0, zorder=2)
    ax.add_collection(lines)
    fig.colorbar(lines, ax=ax, shrink=0.7, label="spring strain")
    free = network.kinds == 0
    (free_dots,) = ax.plot([], [], "o", color="0.15", ms=3, zorder=3)
    (input_dots,) = ax.plot([], [], "o", color="tab:green", ms=5, zorder=4)
    anchor_pos = network.positions[network.kinds == ANCHOR]
    ax.plot(anchor_pos[:, 0], anchor_pos[:, 1], "s", color="black", ms=6, zorder=4)
    (arm_line,) = ax.plot([], [], "-", color="tab:orange", lw=4, solid_capstyle="round", zorder=5)
    (trail,) = ax.plot([], [], "-", color="tab:blue", lw=1.0, zorder=1)
    arrow = ax.annotate(
        "", xy=(0, 0), xytext=(0, 0), arrowprops={"arrowstyle": "->", "lw": 2, "color": "crimson"}
    )
    arrow.set_visible(False)
    title = ax.set_title("")
    inputs = network.kinds == INPUT
    effector = joint_positions(geometry, angles)[:, 2, :]

    def draw(k: int) -> tuple:
        i = int(pick[k])
        p = positions[i]
        seg = np.stack([p[springs[:, 0]], p[springs[:, 1]]], axis=1)
        length = np.hypot(*(seg[:, 1] - seg[:, 0]).T)
        lines.set_segments(seg)  # type: ignore[arg-type]  # the stub wants a sequence; (s, 2, 2) works
        lines.set_array(length / rest - 1.0)
        free_dots.set_data(p[free, 0], p[free, 1])
        input_dots.set_data(p[inputs, 0], p[inputs, 1])
        j = joint_positions(geometry, angles[i])
        arm_line.set_data(j[:, 0], j[:, 1])
        lo_row = max(0, i - rows // 6)
        trail.set_data(effector[lo_row : i + 1, 0], effector[lo_row : i + 1, 1])
        t = float(time[i])
        phase = next((name for a, b, name in phases if a <= t < b), "")
        active = [b for b in blows if b[0] <= t < b[0] + b[1]]
        if active:
            force = np.asarray(active[0][2], dtype=np.float64)
            unit = force / max(float(np.hypot(*force)), 1e-12)
            tip = p[free].mean(axis=0) if np.any(free) else j[2]
            arrow.xy = tuple(tip)
            arrow.set_position(tuple(tip - pad * unit))
            arrow.set_visible(True)
        else:
            arrow.set_visible(False)
        title.set_text(f"t = {t:6.2f} s  {phase}{'  blow' if active else ''}")
        return lines, free_dots, input_dots, arm_line, trail, arrow, title

    from PIL import Image

    moving = draw(0)
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in range(len(pick)):
        canvas.restore_region(background)
        for artist in draw(k):
            fig.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())
        # fast octree: 7x faster than the default median cut on these frames (flat colours,
        # thin lines), at about 1/255 mean colour error
        images.append(
            Image.fromarray(rgba[..., :3].copy()).quantize(
                colors=128, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE
            )
        )
    images[0].save(
        Path(path),
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000 / fps),
        loop=0,
        optimize=False,
    )
    return len(images)
