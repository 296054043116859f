"""The exact nearest vertex of a closed polyline for a stream of points (Numba).

The metrics measure every recorded effector position's distance to the target path: tens of
thousands of points per run, one after another in time. A k-d tree answers each query from
scratch; here consecutive points share their work, as a molecular-dynamics neighbour list
(a Verlet list with a skin) does. The vertices are cut into chunks of :data:`CHUNK`
consecutive vertices, each cut again into sub-chunks of :data:`SUB`; a chunk and a sub-chunk
are bounded by a *capsule* (the segment from their first to their last vertex, widened by the
largest distance of a vertex from it), and so are groups of :data:`GROUP` chunks. On a
smooth path a capsule hugs its vertices, so that far from the path, where the distance varies
little along it, only the capsules at the nearest place come within reach. Per point p:

1. walk along the polyline from the previous answer while the distance falls: an upper bound
   ``d`` of the distance (usually the answer itself);
2. if p lies within ``skin / 2`` of the point P where the list was made, examine the listed
   chunks only: every chunk, then sub-chunk, whose capsule comes within ``d`` of p, vertex by
   vertex, tightening ``d`` as it goes. The list is sorted by each capsule's distance from P,
   a lower bound ``b`` of its vertices' distances from P, so the scan stops at the first chunk
   with ``b − |p − P| > d`` (no vertex of it or of any later chunk is within ``d`` of p);
3. otherwise first make a new list at P = p: every chunk of a group whose capsule comes
   within ``d + skin`` of p, whose own capsule does too (``d`` the walk's bound, at least the
   distance), then examine it as in 2.

Why the list suffices: with ``d0`` the distance at P and ``δ = |p − P| <= skin / 2``, a
vertex v at most as far from p as p's nearest vertex has ``|P − v| <= d0 + 2δ <= d0 + skin``
(triangle inequality, twice), so its chunk is listed. The comparisons carry a tolerance of
1e-9 of the coordinates' size, far above their rounding. The answer is exact (every vertex
that could be as near is examined) and equals ``scipy.spatial.cKDTree(poly).query(points)[1]``
except for vertices at exactly the same distance, where the lowest index wins (tested against
the tree and against a brute-force search). It is faster than a search from scratch for every
point, near the path and far from it (docs/physics.md, "Speed").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

#: Vertices per chunk and per sub-chunk, chunks per group (each with a capsule).
CHUNK = 32
SUB = 8
GROUP = 8
#: The neighbour list's skin, as a share of the polyline's bounding-box diagonal. SUB and SKIN
#: change the work only, not the answer: on the standard suite's exploitation runs (67,000
#: points, 8,192 vertices) 8 and 0.01 took 8 % less time than 4 and 0.02.
SKIN = 0.01


@njit(cache=True, error_model="numpy")
def _capsules(poly: np.ndarray, size: int, tol: float) -> np.ndarray:
    """Capsules (count, 6) of consecutive chunks of ``size`` vertices: the segment from the
    first to the last vertex (start x, y, direction x, y, 1/|direction|², 0 for a point) and
    its radius, the largest distance of a vertex from it, widened by ``tol``."""
    m = poly.shape[0]
    count = (m + size - 1) // size
    out = np.empty((count, 6))
    for c in range(count):
        a = c * size
        b = min(a + size, m) - 1
        ax = poly[a, 0]
        ay = poly[a, 1]
        abx = poly[b, 0] - ax
        aby = poly[b, 1] - ay
        l2 = abx * abx + aby * aby
        inv = 1.0 / l2 if l2 > 0.0 else 0.0
        r = 0.0
        for k in range(a, b + 1):
            qx = poly[k, 0] - ax
            qy = poly[k, 1] - ay
            t = min(max((qx * abx + qy * aby) * inv, 0.0), 1.0)
            ex = qx - t * abx
            ey = qy - t * aby
            r = max(r, math.sqrt(ex * ex + ey * ey))
        out[c, 0] = ax
        out[c, 1] = ay
        out[c, 2] = abx
        out[c, 3] = aby
        out[c, 4] = inv
        out[c, 5] = r + tol
    return out


@njit(cache=True, error_model="numpy", inline="always")
def _outside(cap: np.ndarray, c: int, px: float, py: float, reach: float) -> bool:
    """Whether (px, py) is farther than ``reach`` + capsule c's radius from its segment (then
    no vertex of the capsule is within ``reach``)."""
    qx = px - cap[c, 0]
    qy = py - cap[c, 1]
    t = min(max((qx * cap[c, 2] + qy * cap[c, 3]) * cap[c, 4], 0.0), 1.0)
    ex = qx - t * cap[c, 2]
    ey = qy - t * cap[c, 3]
    r = reach + cap[c, 5]
    return ex * ex + ey * ey > r * r


@njit(cache=True, error_model="numpy", inline="always")
def _capsule_distance(cap: np.ndarray, c: int, px: float, py: float) -> float:
    """Distance of (px, py) from capsule c's segment."""
    qx = px - cap[c, 0]
    qy = py - cap[c, 1]
    t = min(max((qx * cap[c, 2] + qy * cap[c, 3]) * cap[c, 4], 0.0), 1.0)
    ex = qx - t * cap[c, 2]
    ey = qy - t * cap[c, 3]
    return math.sqrt(ex * ex + ey * ey)


@njit(cache=True, error_model="numpy", inline="always")
def _segment_distance(poly: np.ndarray, seg: np.ndarray, px: float, py: float, k: int) -> float:
    """Distance of (px, py) to the nearer of the two segments at vertex ``k``: the square root
    of the smaller squared offset from the two feet (``sqrt(dx² + dy²)``, a tenth of
    ``hypot``'s cost; a square root is monotonic and rounded exactly, so this is bit for bit
    the smaller of both distances so computed)."""
    m = poly.shape[0]
    ex0, ey0 = _foot(poly, seg, px, py, k - 1 if k > 0 else m - 1)
    ex1, ey1 = _foot(poly, seg, px, py, k)
    # in the order and with the NaN handling of taking the minimum from infinity
    return math.sqrt(min(min(np.inf, ex0 * ex0 + ey0 * ey0), ex1 * ex1 + ey1 * ey1))


@njit(cache=True, error_model="numpy", inline="always")
def _foot(poly: np.ndarray, seg: np.ndarray, px: float, py: float, a: int) -> tuple[float, float]:
    """(px, py) less its nearest point on segment a (from vertex a to the next; ``seg``: each
    segment's direction and the inverse of its squared length)."""
    ax = poly[a, 0]
    ay = poly[a, 1]
    abx = seg[a, 0]
    aby = seg[a, 1]
    u = ((px - ax) * abx + (py - ay) * aby) * seg[a, 2]
    u = min(max(u, 0.0), 1.0)
    return px - ax - u * abx, py - ay - u * aby


@njit(cache=True, error_model="numpy", inline="always")
def _scan_chunk(
    poly: np.ndarray, subs: np.ndarray, c: int, px: float, py: float, bd: float, best: int
) -> tuple[float, int]:
    """Examine chunk c's sub-chunks whose capsule comes within the bound sqrt(bd), vertex by
    vertex: the new (squared distance, index) of the nearest so far (lowest index on ties)."""
    m = poly.shape[0]
    rb = math.sqrt(bd)
    for u in range(c * (CHUNK // SUB), min((c + 1) * (CHUNK // SUB), subs.shape[0])):
        if _outside(subs, u, px, py, rb):
            continue
        for k in range(u * SUB, min((u + 1) * SUB, m)):
            dx = poly[k, 0] - px
            dy = poly[k, 1] - py
            d2 = dx * dx + dy * dy
            if d2 < bd or (d2 == bd and k < best):
                bd = d2
                best = k
        rb = math.sqrt(bd)
    return bd, best


@njit(cache=True, error_model="numpy")
def _nearest(
    poly: np.ndarray,
    seg: np.ndarray,
    subs: np.ndarray,
    chunks: np.ndarray,
    groups: np.ndarray,
    points: np.ndarray,
    skin: float,
    tol: float,
    dist: np.ndarray,
) -> np.ndarray:
    """Index (n,) of the nearest vertex to each point (n, 2) (module docstring); ``subs`` and
    ``chunks`` and ``groups`` capsules; with ``dist`` of length n,
    also each point's :func:`_segment_distance` at that vertex into ``dist``."""
    m = poly.shape[0]
    nc = chunks.shape[0]
    n = points.shape[0]
    out = np.empty(n, dtype=np.int64)
    listed = np.empty(nc, dtype=np.int64)
    lower = np.empty(nc)  # each listed chunk's capsule's distance from P (0 within it)
    nl = 0
    x0 = np.inf  # where the list was made: none yet
    y0 = np.inf
    half = 0.5 * (skin - tol)
    best = 0
    for q in range(n):
        px = points[q, 0]
        py = points[q, 1]
        dx = poly[best, 0] - px
        dy = poly[best, 1] - py
        bd = dx * dx + dy * dy
        for fwd in (True, False):  # walk forwards, then backwards (modulo m)
            k = best
            for _ in range(m):
                k2 = k + 1 if fwd else k - 1
                if k2 == m:
                    k2 = 0
                elif k2 < 0:
                    k2 = m - 1
                dx = poly[k2, 0] - px
                dy = poly[k2, 1] - py
                d2 = dx * dx + dy * dy
                if d2 < bd:
                    bd = d2
                    best = k2
                    k = k2
                else:
                    break
        dx = px - x0
        dy = py - y0
        if dx * dx + dy * dy > half * half:
            # a new list at P = p: every chunk whose capsule comes within the walk's bound +
            # skin of p (the walk's bound is at least the answer's distance, so the list holds
            # every chunk within the answer's + skin), in ascending lower bound at P
            x0 = px
            y0 = py
            dx = 0.0
            dy = 0.0
            nl = 0
            r0 = math.sqrt(bd) + skin + tol
            for g in range(groups.shape[0]):
                if _outside(groups, g, px, py, r0):
                    continue
                for c in range(g * GROUP, min((g + 1) * GROUP, nc)):
                    if not _outside(chunks, c, px, py, r0):
                        lb = max(_capsule_distance(chunks, c, px, py) - chunks[c, 5], 0.0)
                        # insertion in ascending order of lb (stable: ties keep chunk order)
                        i = nl
                        while i > 0 and lower[i - 1] > lb:
                            lower[i] = lower[i - 1]
                            listed[i] = listed[i - 1]
                            i -= 1
                        lower[i] = lb
                        listed[i] = c
                        nl += 1
        rb = math.sqrt(bd)
        # the listed chunks in ascending lower bound at P: none after the first whose bound,
        # less the distance moved, exceeds the bound here can come within it
        lim = math.sqrt(dx * dx + dy * dy) + tol
        for i in range(nl):
            if lower[i] - lim > rb:
                break
            c = listed[i]
            if not _outside(chunks, c, px, py, rb):
                b0 = bd
                bd, best = _scan_chunk(poly, subs, c, px, py, bd, best)
                if bd != b0:
                    rb = math.sqrt(bd)
        out[q] = best
        if dist.shape[0] == n:
            dist[q] = _segment_distance(poly, seg, px, py, best)
    return out


class PolylineIndex:
    """A closed polyline's vertices (m, 2), its segments (direction and inverse squared
    length) and capsules, built once, for :meth:`nearest` and :meth:`distance`."""

    def __init__(self, poly: NDArray[np.float64]) -> None:
        self.poly = np.ascontiguousarray(poly, dtype=np.float64)
        if self.poly.ndim != 2 or self.poly.shape[1] != 2 or self.poly.shape[0] < 1:
            raise ValueError(f"a polyline needs (m, 2) vertices, got {self.poly.shape}")
        span = self.poly.max(axis=0) - self.poly.min(axis=0)
        self.tol = 1e-9 * (1.0 + float(np.abs(self.poly).max()))
        # radii widened by the tolerance: a vertex exactly at the bound (a tie) is examined
        ab = np.roll(self.poly, -1, axis=0) - self.poly  # segment k: vertex k to k + 1
        inv = 1.0 / np.maximum(ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1], 1e-300)
        self.seg = np.ascontiguousarray(np.column_stack([ab, inv]))
        self.subs = _capsules(self.poly, SUB, self.tol)
        self.chunks = _capsules(self.poly, CHUNK, self.tol)
        self.groups = _capsules(self.poly, CHUNK * GROUP, self.tol)
        self.skin = max(SKIN * float(np.hypot(*span)), 4.0 * self.tol)

    def _run(self, points: NDArray[np.float64], dist: NDArray[np.float64]) -> NDArray[np.int64]:
        return _nearest(
            self.poly,
            self.seg,
            self.subs,
            self.chunks,
            self.groups,
            points,
            self.skin,
            self.tol,
            dist,
        )

    def nearest(self, points: NDArray[np.float64]) -> NDArray[np.int64]:
        """Index (n,) of the nearest vertex to each point of ``points`` (n, 2)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)  # any strides: no copy
        if pts.shape[0] == 0:
            return np.zeros(0, dtype=np.int64)
        return self._run(pts, np.empty(0))

    def distance(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance (n,) of each point (n, 2) to the polyline: to the two segments at its
        nearest vertex."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)  # any strides: no copy
        dist = np.empty(pts.shape[0])
        if pts.shape[0]:
            self._run(pts, dist)
        return dist
