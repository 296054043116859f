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
   distance), then examine it as in 2; and mark the listed chunks on which the squared
   distance is *convex* for every point within ``skin / 2`` of P (below), in runs of
   consecutive chunks. In 2, the run that holds the walk's vertex is not examined: the walk
   already found its nearest vertex.

Why a convex run needs no search: along the vertices v_k the squared distance f(k) = |v_k −
p|² has the second difference Δ²f(k) = |e_k|² + |e_{k−1}|² + 2(v_k − p)·w_k (e_k = v_{k+1} −
v_k, w_k = e_k − e_{k−1}), linear in p; per chunk, a lower bound of it over a disc of points
takes six numbers (:func:`_convexity`). On a smooth path it is positive for every point nearer
than the radius of curvature and for every point on the outer side, far ones included. Where
Δ²f >= μ on a run of consecutive vertices, a local minimum there (the walk's vertex, no
farther than either neighbour) is the run's minimum: a vertex two or more steps away is
farther by at least μ less the rounding of three squared distances, and μ is 1e-10 of the
coordinates' size squared, thousands of times that rounding. A neighbour exactly as far and
of a lower index takes the walk's place (the lowest index wins ties, as below).

Why the list suffices: with ``d0`` the distance at P and ``δ = |p − P| <= skin / 2``, a
vertex v at most as far from p as p's nearest vertex has ``|P − v| <= d0 + 2δ <= d0 + skin``
(triangle inequality, twice), so its chunk is listed. The comparisons carry a tolerance of
1e-9 of the coordinates' size, far above their rounding. The answer is exact (every vertex
that could be as near is examined) and equals ``scipy.spatial.cKDTree(poly).query(points)[1]``
except for vertices at exactly the same distance, where the lowest index wins (tested against
the tree and against a brute-force search). On 96 exploitation runs of the standard suite
(31,000–132,000 points each, near the path and far from it) it took 0.02 of the tree's query
time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

#: Vertices per chunk and per sub-chunk, chunks per group (each with a capsule).
CHUNK = 128
SUB = 16
GROUP = 8
#: The neighbour list's skin, as a share of the polyline's bounding-box diagonal. These four
#: change the work only, not the answer. With convex runs skipped, a point costs little and a
#: new list much: on 96 exploitation runs of the standard suite (31,000–132,000 points, 8,192
#: vertices), chunks of 128, sub-chunks of 16 and a skin of 0.03 took 0.59 of the time of 32,
#: 8 and 0.01 (chunks of 64 or 256, skins of 0.02 or 0.04: 0.60–0.69).
SKIN = 0.03
#: The convexity margin μ of a run, as a share of the squared size of the coordinates (the
#: rounding of a squared distance is below 1e-14 of it).
MU = 1e-10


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


@njit(cache=True, error_model="numpy")
def _convexity(poly: np.ndarray, size: int) -> np.ndarray:
    """Per chunk of ``size`` consecutive vertices, the numbers (count, 6) of a lower bound of
    the second difference Δ²f(k) of f(k) = |v_k − p|² over its vertices k (module docstring):
    its first vertex a (x, y), the mean w̄ (x, y) of its w_k = e_k − e_{k−1}, the largest
    distance ρ of a w_k from w̄, and Γ = min_k |e_k|² + |e_{k−1}|² + 2(v_k − a)·w_k. Then
    Δ²f(k) >= Γ − 2(p − a)·w̄ − 2ρ·|p − a|₁ for every p (|x|₂ <= |x|₁, Cauchy–Schwarz)."""
    m = poly.shape[0]
    count = (m + size - 1) // size
    out = np.empty((count, 6))
    for c in range(count):
        a = c * size
        b = min(a + size, m)
        sx = 0.0
        sy = 0.0
        for k in range(a, b):
            kp = k + 1 if k + 1 < m else 0
            km = k - 1 if k > 0 else m - 1
            sx += (poly[kp, 0] - poly[k, 0]) - (poly[k, 0] - poly[km, 0])
            sy += (poly[kp, 1] - poly[k, 1]) - (poly[k, 1] - poly[km, 1])
        wx = sx / (b - a)
        wy = sy / (b - a)
        rho = 0.0
        gamma = np.inf
        for k in range(a, b):
            kp = k + 1 if k + 1 < m else 0
            km = k - 1 if k > 0 else m - 1
            e1x = poly[kp, 0] - poly[k, 0]
            e1y = poly[kp, 1] - poly[k, 1]
            e0x = poly[k, 0] - poly[km, 0]
            e0y = poly[k, 1] - poly[km, 1]
            ux = e1x - e0x
            uy = e1y - e0y
            rho = max(rho, math.sqrt((ux - wx) * (ux - wx) + (uy - wy) * (uy - wy)))
            g = e1x * e1x + e1y * e1y + e0x * e0x + e0y * e0y
            g += 2.0 * ((poly[k, 0] - poly[a, 0]) * ux + (poly[k, 1] - poly[a, 1]) * uy)
            gamma = min(gamma, g)
        out[c, 0] = poly[a, 0]
        out[c, 1] = poly[a, 1]
        out[c, 2] = wx
        out[c, 3] = wy
        out[c, 4] = rho
        out[c, 5] = gamma
    return out


@njit(cache=True, error_model="numpy")
def _label_runs(
    conv: np.ndarray,
    listed: np.ndarray,
    nl: int,
    run: np.ndarray,
    px: float,
    py: float,
    half: float,
    mu: float,
) -> None:
    """Label the listed chunks (their first ``nl`` in ``listed``) on which Δ²f >= ``mu`` for
    every p within ``half`` of (px, py) (:func:`_convexity`, the bound's least over the disc)
    in ``run`` (per chunk): each the first chunk of its run of consecutive such chunks, -1
    for the others (and for all, were every chunk of the polyline such a one, which a closed
    path cannot have: its Δ²f sum to 0)."""
    nc = conv.shape[0]
    for i in range(nl):
        c = listed[i]
        zx = px - conv[c, 0]
        zy = py - conv[c, 1]
        slack = conv[c, 5] - 2.0 * (zx * conv[c, 2] + zy * conv[c, 3])
        slack -= 2.0 * half * math.sqrt(conv[c, 2] * conv[c, 2] + conv[c, 3] * conv[c, 3])
        slack -= 2.0 * conv[c, 4] * (abs(zx) + abs(zy) + 1.5 * half)  # |t|₁ <= √2·|t|₂
        run[c] = c if slack >= mu else -2  # -2: listed, not convex
    for i in range(nl):
        c = listed[i]
        if run[c] == -2:
            continue
        k = c  # walk back to the run's first chunk
        for _ in range(nc):
            k1 = k - 1 if k > 0 else nc - 1
            if run[k1] < 0:
                break
            if k1 == c:  # the whole polyline: no run (see above)
                for j in range(nl):
                    run[listed[j]] = -1
                return
            k = k1
        run[c] = k
    for i in range(nl):
        if run[listed[i]] == -2:
            run[listed[i]] = -1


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
def _walk(
    poly: np.ndarray, px: float, py: float, k: int, bd: float, forward: bool
) -> tuple[int, float, bool, bool]:
    """From vertex k at squared distance bd, step to the next (``forward``) or the previous
    vertex (modulo m) while the squared distance falls: (the vertex reached, its squared
    distance, whether it moved, whether the vertex that stopped it is exactly as near)."""
    m = poly.shape[0]
    moved = False
    for _ in range(m):
        if forward:
            k2 = k + 1 if k + 1 < m else 0
        else:
            k2 = k - 1 if k > 0 else m - 1
        dx = poly[k2, 0] - px
        dy = poly[k2, 1] - py
        d2 = dx * dx + dy * dy
        if d2 < bd:
            bd = d2
            k = k2
            moved = True
        else:
            return k, bd, moved, d2 == bd
    return k, bd, moved, False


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
    conv: np.ndarray,
    points: np.ndarray,
    skin: float,
    tol: float,
    size: float,
    dist: np.ndarray,
) -> np.ndarray:
    """Index (n,) of the nearest vertex to each point (n, 2) (module docstring); ``subs`` and
    ``chunks`` and ``groups`` capsules, ``conv`` the chunks' :func:`_convexity`, ``size`` 1
    plus the largest vertex coordinate's magnitude; with ``dist`` of length n, also each
    point's :func:`_segment_distance` at that vertex into ``dist``."""
    m = poly.shape[0]
    nc = chunks.shape[0]
    n = points.shape[0]
    out = np.empty(n, dtype=np.int64)
    listed = np.empty(nc, dtype=np.int64)
    lower = np.empty(nc)  # each listed chunk's capsule's distance from P (0 within it)
    run = np.full(nc, -1, dtype=np.int64)  # per chunk, its convex run's label (-1: none)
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
        # walk forwards, then backwards; whether the neighbour that stopped a walk is exactly
        # as near (a tie, for a convex run below)
        k, bd, _, tie_next = _walk(poly, px, py, best, bd, True)
        k, bd, moved, tie_prev = _walk(poly, px, py, k, bd, False)
        if moved:
            tie_next = False  # the next vertex is the one it left, farther
        best = k
        dx = px - x0
        dy = py - y0
        if dx * dx + dy * dy > half * half:
            # a new list at P = p: every chunk whose capsule comes within the walk's bound +
            # skin of p (the walk's bound is at least the answer's distance, so the list holds
            # every chunk within the answer's + skin), in ascending lower bound at P
            for i in range(nl):
                run[listed[i]] = -1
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
            mu = MU * (size + abs(px) + abs(py) + 1.5 * half) ** 2  # the largest within half
            _label_runs(conv, listed, nl, run, px, py, half, mu)
        # the walk's vertex in a convex run: the run's nearest vertex (a neighbour as near and
        # of a lower index wins); none of the run's chunks is examined
        own = run[best // CHUNK]
        if own >= 0:
            if tie_next and best == m - 1:  # the next vertex is vertex 0
                best = 0
            elif tie_prev and best > 0:
                best -= 1
        rb = math.sqrt(bd)
        # the listed chunks in ascending lower bound at P: none after the first whose bound,
        # less the distance moved, exceeds the bound here can come within it
        lim = math.sqrt(dx * dx + dy * dy) + tol
        for i in range(nl):
            if lower[i] - lim > rb:
                break
            c = listed[i]
            if own >= 0 and run[c] == own:
                continue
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
        self.conv = _convexity(self.poly, CHUNK)
        self.size = 1.0 + float(np.abs(self.poly).max())
        self.skin = max(SKIN * float(np.hypot(*span)), 4.0 * self.tol)

    def _run(self, points: NDArray[np.float64], dist: NDArray[np.float64]) -> NDArray[np.int64]:
        return _nearest(
            self.poly,
            self.seg,
            self.subs,
            self.chunks,
            self.groups,
            self.conv,
            points,
            self.skin,
            self.tol,
            self.size,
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
