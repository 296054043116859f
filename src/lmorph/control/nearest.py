"""The exact nearest vertex of a closed polyline for a stream of points (Numba).

The metrics measure every recorded effector position's distance to the target path: tens of
thousands of points per run, one after another in time. A k-d tree answers each query from
scratch; here the previous answer is a good first guess. Per point:

1. walk along the polyline from the previous answer while the distance falls: an upper bound
   ``d`` of the distance (usually the answer itself);
2. check every group of :data:`GROUP` chunks, then every chunk of :data:`CHUNK` consecutive
   vertices, whose bounding circle comes within ``d`` of the point (the others cannot hold a
   closer vertex), vertex by vertex, tightening ``d`` as it goes.

The answer is exact (every vertex that could be closer is examined) and equals
``scipy.spatial.cKDTree(poly).query(points)[1]`` except for vertices at exactly the same
distance, where the lowest index wins (tested against the tree). On a run of the default
experiment it is several times faster than the tree.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

#: Vertices per chunk, and chunks per group (each with a bounding circle).
CHUNK = 16
GROUP = 16


@njit(cache=True, error_model="numpy")
def _chunks(poly: np.ndarray, size: int) -> np.ndarray:
    """Bounding circles (centre x, centre y, radius) of consecutive chunks of ``size`` vertices
    (the radius a little inflated, so that rounding never drops a vertex at the bound)."""
    m = poly.shape[0]
    count = (m + size - 1) // size
    out = np.empty((count, 3))
    for c in range(count):
        a = c * size
        b = min(a + size, m)
        cx = 0.0
        cy = 0.0
        for k in range(a, b):
            cx += poly[k, 0]
            cy += poly[k, 1]
        cx /= b - a
        cy /= b - a
        r = 0.0
        for k in range(a, b):
            r = max(r, math.hypot(poly[k, 0] - cx, poly[k, 1] - cy))
        out[c, 0] = cx
        out[c, 1] = cy
        out[c, 2] = r * (1.0 + 1e-12) + 1e-300
    return out


@njit(cache=True, error_model="numpy")
def _nearest(
    poly: np.ndarray,
    chunks: np.ndarray,
    size: int,
    supers: np.ndarray,
    group: int,
    points: np.ndarray,
) -> np.ndarray:
    m = poly.shape[0]
    n = points.shape[0]
    out = np.empty(n, dtype=np.int64)
    best = 0
    for q in range(n):
        px = points[q, 0]
        py = points[q, 1]
        dx = poly[best, 0] - px
        dy = poly[best, 1] - py
        bd = dx * dx + dy * dy
        for step in (1, m - 1):  # forwards, then backwards (modulo m)
            k = best
            for _ in range(m):
                k2 = (k + step) % m
                dx = poly[k2, 0] - px
                dy = poly[k2, 1] - py
                d2 = dx * dx + dy * dy
                if d2 < bd:
                    bd = d2
                    best = k2
                    k = k2
                else:
                    break
        bound = math.sqrt(bd)
        for s in range(supers.shape[0]):
            # a chunk (or group of chunks) can hold a closer vertex only if its bounding circle
            # comes within the bound: |p − centre| <= bound + radius, compared squared
            dx = supers[s, 0] - px
            dy = supers[s, 1] - py
            reach = bound + supers[s, 2]
            if dx * dx + dy * dy > reach * reach:
                continue
            for c in range(s * group, min((s + 1) * group, chunks.shape[0])):
                dx = chunks[c, 0] - px
                dy = chunks[c, 1] - py
                reach = bound + chunks[c, 2]
                if dx * dx + dy * dy > reach * reach:
                    continue
                a = c * size
                b = min(a + size, m)
                for k in range(a, b):
                    dx = poly[k, 0] - px
                    dy = poly[k, 1] - py
                    d2 = dx * dx + dy * dy
                    if d2 < bd or (d2 == bd and k < best):
                        bd = d2
                        best = k
                bound = math.sqrt(bd)
        out[q] = best
    return out


@njit(cache=True, error_model="numpy")
def _segment_distances(poly: np.ndarray, points: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearer of the two segments at its nearest vertex."""
    m = poly.shape[0]
    out = np.empty(points.shape[0])
    for q in range(points.shape[0]):
        px = points[q, 0]
        py = points[q, 1]
        best = np.inf
        for shift in (m - 1, 0):
            a = (idx[q] + shift) % m
            b = (a + 1) % m
            ax = poly[a, 0]
            ay = poly[a, 1]
            abx = poly[b, 0] - ax
            aby = poly[b, 1] - ay
            u = ((px - ax) * abx + (py - ay) * aby) / max(abx * abx + aby * aby, 1e-300)
            u = min(max(u, 0.0), 1.0)
            best = min(best, math.hypot(px - ax - u * abx, py - ay - u * aby))
        out[q] = best
    return out


class PolylineIndex:
    """A closed polyline's vertices (m, 2) and their chunks, built once, for :meth:`nearest`."""

    def __init__(self, poly: NDArray[np.float64]) -> None:
        self.poly = np.ascontiguousarray(poly, dtype=np.float64)
        if self.poly.ndim != 2 or self.poly.shape[1] != 2 or self.poly.shape[0] < 1:
            raise ValueError(f"a polyline needs (m, 2) vertices, got {self.poly.shape}")
        self.chunks = _chunks(self.poly, CHUNK)
        self.supers = _chunks(self.poly, CHUNK * GROUP)

    def nearest(self, points: NDArray[np.float64]) -> NDArray[np.int64]:
        """Index (n,) of the nearest vertex to each point of ``points`` (n, 2)."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            return np.zeros(0, dtype=np.int64)
        return _nearest(self.poly, self.chunks, CHUNK, self.supers, GROUP, pts)

    def distance(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance (n,) of each point (n, 2) to the polyline: to the two segments at its
        nearest vertex."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            return np.zeros(0)
        return _segment_distances(self.poly, pts, self.nearest(pts))
