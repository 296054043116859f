"""Random test networks for the physics tests (Delaunay triangulations beside the arm)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from lmorph.arm import ArmGeometry, attachment_points, default_inputs
from lmorph.network import ANCHOR, FREE, INPUT, Network


def random_network(
    seed: int, n_free: int = 20, *, arm: bool = True, anchors: int = 2, damping: bool = True
) -> Network:
    """Free masses in a box beside the arm, the 4 default inputs, the extreme masses anchored,
    springs from a Delaunay triangulation with the toolbox's parameter ranges."""
    rng = np.random.default_rng(seed)
    geom = ArmGeometry()
    pts = rng.uniform([-6.0, 3.0], [6.0, 19.0], size=(n_free, 2))
    kinds = [FREE] * n_free
    seg, at, off = [-1] * n_free, [0.0] * n_free, [0.0] * n_free
    if arm:
        inputs = default_inputs()
        s_, a_, o_ = ([d[k] for d in inputs] for k in ("segment", "at", "offset"))
        pts = np.vstack([pts, attachment_points(geom, geom.angles, s_, a_, o_)])
        kinds += [INPUT] * len(inputs)
        seg, at, off = seg + s_, at + a_, off + o_
    kinds_a = np.array(kinds)
    order = np.argsort(pts[:n_free, 0])
    if anchors:
        kinds_a[order[: anchors // 2]] = ANCHOR
        kinds_a[order[n_free - (anchors - anchors // 2) :]] = ANCHOR
    edges = set()
    for simp in Delaunay(pts).simplices if n_free else ():
        for k in range(3):
            i, j = sorted((int(simp[k]), int(simp[(k + 1) % 3])))
            if kinds_a[i] == FREE or kinds_a[j] == FREE:
                edges.add((i, j))
    e = np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)
    s = len(e)

    def lu(lo: float, hi: float) -> np.ndarray:
        return 10 ** rng.uniform(np.log10(lo), np.log10(hi), s)

    d1, d3 = (lu(1, 10), lu(100, 200)) if damping else (np.zeros(s), np.zeros(s))
    return Network(
        positions=pts,
        masses=np.ones(len(pts)),
        kinds=kinds_a,
        springs=e,
        rest_length=np.hypot(*(pts[e[:, 1]] - pts[e[:, 0]]).T),
        k1=lu(1, 10),
        k3=lu(100, 200),
        d1=d1,
        d3=d3,
        segment=seg,
        at=at,
        offset=off,
        arm=geom if arm else None,
    )


def smooth_velocity(steps: int, dt: float = 1e-3, amp: float = 0.05) -> np.ndarray:
    """Slow sinusoidal joint velocities starting at 0, (steps, 2) rad/s."""
    t = np.arange(steps) * dt
    return np.stack([amp * np.sin(2 * np.pi * 0.5 * t), -amp * np.sin(2 * np.pi * 0.7 * t)], 1)


def one_spring(
    k1: float = 4.0,
    k3: float = 0.0,
    d1: float = 0.0,
    d3: float = 0.0,
    mass: float = 1.0,
    rest: float = 2.0,
    x0: float = 2.1,
    v0: float = 0.0,
) -> Network:
    """An anchor at the origin and one free mass at (x0, 0) with velocity (v0, 0)."""
    return Network(
        positions=[(0.0, 0.0), (x0, 0.0)],
        velocities=[(0.0, 0.0), (v0, 0.0)],
        masses=[1.0, mass],
        kinds=[ANCHOR, FREE],
        springs=[(0, 1)],
        rest_length=[rest],
        k1=[k1],
        k3=[k3],
        d1=[d1],
        d3=[d3],
    )
