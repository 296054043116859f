"""The network with the arm, as in the paper's Figure 2."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from lmorph.arm import attachment_points, joint_positions
from lmorph.errors import GrowthError
from lmorph.network import ANCHOR, FREE, INPUT, Network

ColorBy = Literal["k1", "k3", "d1", "d3", "strain", "none"]


def plot_network(
    network: Network,
    path: str | Path | None = None,
    ax: Any = None,
    *,
    color_by: ColorBy = "k1",
    angles: ArrayLike | None = None,
    positions: ArrayLike | None = None,
    title: str | None = None,
    show_ids: bool = False,
    dpi: int = 150,
) -> Any:
    """Draw the network and the arm; return the matplotlib ``Figure``.

    Args:
        network: the network.
        path: write a PNG there (Agg backend, no screen needed).
        ax: draw into this Axes instead of a new figure.
        color_by: shade springs by a stiffness/damping field, by ``"strain"`` (length / rest
            length − 1 at ``positions``, diverging colours) or ``"none"``.
        angles: arm angles (2,), radians (default: the arm's initial angles).
        positions: mass positions (n, 2) to draw (default: positions at creation); input masses
            are placed on the arm at ``angles``.
        title: axes title (default: counts of masses and springs).
        show_ids: label masses with their ids.
        dpi: PNG resolution.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    pos = network.positions if positions is None else np.asarray(positions, dtype=np.float64)
    if pos.shape != network.positions.shape:
        raise GrowthError(
            f"plot_network: positions must have shape {network.positions.shape}, got {pos.shape}"
        )
    arm = network.arm
    joints = None
    if arm is not None:
        q = arm.angles if angles is None else np.asarray(angles, dtype=np.float64)
        inp = network.indices(INPUT)
        if inp.size and angles is not None:
            pos = pos.copy()
            pos[inp] = attachment_points(
                arm, q, network.segment[inp], network.at[inp], network.offset[inp]
            )
        joints = joint_positions(arm, q)
    if ax is None:
        fig = Figure(figsize=(6.0, 7.0))
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure

    segs = np.stack([pos[network.springs[:, 0]], pos[network.springs[:, 1]]], axis=1)
    if network.n_springs:
        if color_by == "none":
            lc = LineCollection(segs, colors="0.45", linewidths=1.0, zorder=2)  # type: ignore[arg-type]
        elif color_by == "strain":
            d = segs[:, 1] - segs[:, 0]
            strain = np.hypot(d[:, 0], d[:, 1]) / network.rest_length - 1.0
            lim = max(float(np.max(np.abs(strain))), 1e-9)
            lc = LineCollection(segs, cmap="coolwarm", linewidths=1.2, zorder=2)  # type: ignore[arg-type]
            lc.set_array(strain)
            lc.set_clim(-lim, lim)
        else:
            vals = np.asarray(getattr(network, color_by))
            lc = LineCollection(segs, cmap="viridis_r", linewidths=1.2, zorder=2)  # type: ignore[arg-type]
            lc.set_array(vals)
        ax.add_collection(lc)
        if color_by != "none":
            label = "strain" if color_by == "strain" else f"spring {color_by}"
            fig.colorbar(lc, ax=ax, shrink=0.7, label=label)

    if joints is not None:
        j = joints
        ax.plot(
            j[:, 0], j[:, 1], "-", color="0.15", lw=6, solid_capstyle="round", zorder=3, label="arm"
        )
        ax.plot(j[:2, 0], j[:2, 1], "o", color="0.15", ms=10, zorder=4)
        ax.plot(j[2, 0], j[2, 1], "s", color="0.15", ms=8, zorder=4)
    styles = (
        (FREE, dict(marker="o", color="tab:blue", ms=6, label="free mass")),
        (INPUT, dict(marker="o", color="tab:green", ms=9, mec="k", label="input node")),
        (ANCHOR, dict(marker="^", color="tab:red", ms=11, mec="k", label="anchor")),
    )
    for kind, st in styles:
        idx = network.indices(kind)
        if idx.size:
            ax.plot(pos[idx, 0], pos[idx, 1], ls="none", zorder=5, **st)
    if show_ids:
        for i in range(network.n_masses):
            ax.annotate(
                str(int(network.ids[i])),
                pos[i],
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
                zorder=6,
            )
    pts = [pos] + ([joints] if joints is not None else [])
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.08 * max(float(np.max(hi - lo)), 1.0)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (length units)")
    ax.set_ylabel("y (length units)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(
        title if title is not None else f"{network.n_masses} masses, {network.n_springs} springs"
    )
    ax.legend(loc="best", fontsize=7, framealpha=0.8)
    if path is not None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        from lmorph.io.fileio import atomic_path

        FigureCanvasAgg(fig)
        with atomic_path(path) as tmp:  # OutputError naming the path when it cannot be written
            fig.savefig(str(tmp), dpi=dpi, format="png", bbox_inches="tight")
    return fig
