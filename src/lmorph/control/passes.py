"""Compiled passes over a run's rows (Numba): the readout's normal equations and fit errors, and
the tracking metrics.

A control run records tens of thousands of rows; NumPy spends more on the calls, temporaries
and strided reductions along rows of (rows, 2) arrays than on the arithmetic, and BLAS reads a
50,000 × 43 length matrix once per product (``Xᵀy`` by columns, ``X·w``, ``Xᵀe``: each a pass
bound by memory). These loops read each row once and do all of a row's work there. Sums run
in row order (NumPy sums pairwise, BLAS in blocks), so the numbers they give differ from
NumPy's in the last bits only. Imported when a run is measured (``lmorph --help`` and the
commands that only read files load no Numba).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def _dot(x: np.ndarray, r: int, w: np.ndarray, j: int) -> float:
    """``Σ_i x[r, i]·w[j, i]`` in four interleaved partial sums (a fixed order: four
    independent chains instead of one, about four times faster for 43 terms)."""
    c = x.shape[1]
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    i = 0
    while i + 4 <= c:
        s0 += x[r, i] * w[j, i]
        s1 += x[r, i + 1] * w[j, i + 1]
        s2 += x[r, i + 2] * w[j, i + 2]
        s3 += x[r, i + 3] * w[j, i + 3]
        i += 4
    while i < c:
        s0 += x[r, i] * w[j, i]
        i += 1
    return (s0 + s1) + (s2 + s3)


@njit(cache=True, error_model="numpy", inline="always")
def _dot_pair(x: np.ndarray, r: int, w: np.ndarray) -> tuple[float, float]:
    """``(_dot(x, r, w, 0), _dot(x, r, w, 1))`` in one loop over row r (each with its own four
    partial sums in :func:`_dot`'s order: the same numbers; each x read once, and eight
    independent chains instead of four, about 15 % faster)."""
    c = x.shape[1]
    p0 = 0.0
    p1 = 0.0
    p2 = 0.0
    p3 = 0.0
    q0 = 0.0
    q1 = 0.0
    q2 = 0.0
    q3 = 0.0
    i = 0
    while i + 4 <= c:
        x0 = x[r, i]
        x1 = x[r, i + 1]
        x2 = x[r, i + 2]
        x3 = x[r, i + 3]
        p0 += x0 * w[0, i]
        p1 += x1 * w[0, i + 1]
        p2 += x2 * w[0, i + 2]
        p3 += x3 * w[0, i + 3]
        q0 += x0 * w[1, i]
        q1 += x1 * w[1, i + 1]
        q2 += x2 * w[1, i + 2]
        q3 += x3 * w[1, i + 3]
        i += 4
    while i < c:
        p0 += x[r, i] * w[0, i]
        q0 += x[r, i] * w[1, i]
        i += 1
    return (p0 + p1) + (p2 + p3), (q0 + q1) + (q2 + q3)


@njit(cache=True, error_model="numpy")
def xt_y(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``xᵀ·y`` (c, k) of x (rows, c) and y (rows, k), both C-contiguous, in one pass over the
    rows (each element summed in row order)."""
    c = x.shape[1]
    k = y.shape[1]
    out = np.zeros((k, c))
    for r in range(x.shape[0]):
        for j in range(k):
            yj = y[r, j]
            for i in range(c):
                out[j, i] += x[r, i] * yj
    return out.T.copy()


@njit(cache=True, error_model="numpy")
def xt_residual(x: np.ndarray, wt: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(xᵀ·e (c, k), Σ_rows e² (k,))`` of the residual ``e = y − x·wtᵀ``, in one pass:
    x (rows, c), wt (k, c), y (rows, k), all C-contiguous. Two rows at a time for k = 2 (the
    readout's two joints): their four dot products are independent, which is 20–35 % faster
    (and each row's two in one loop, :func:`_dot_pair`, 15 % more); every sum still runs in row
    order, so the result is the same bit for bit."""
    c = x.shape[1]
    k = y.shape[1]
    out = np.zeros((k, c))
    sq = np.zeros(k)
    r = 0
    if k == 2:
        while r + 2 <= x.shape[0]:
            d0, d1 = _dot_pair(x, r, wt)
            e0, e1 = _dot_pair(x, r + 1, wt)
            a0 = y[r, 0] - d0
            a1 = y[r, 1] - d1
            b0 = y[r + 1, 0] - e0
            b1 = y[r + 1, 1] - e1
            sq[0] += a0 * a0
            sq[1] += a1 * a1
            sq[0] += b0 * b0
            sq[1] += b1 * b1
            for i in range(c):
                out[0, i] = (out[0, i] + x[r, i] * a0) + x[r + 1, i] * b0
                out[1, i] = (out[1, i] + x[r, i] * a1) + x[r + 1, i] * b1
            r += 2
    while r < x.shape[0]:
        for j in range(k):
            e = y[r, j] - _dot(x, r, wt, j)
            sq[j] += e * e
            for i in range(c):
                out[j, i] += x[r, i] * e
        r += 1
    return out.T.copy(), sq


@njit(cache=True, error_model="numpy")
def residual_sums(x: np.ndarray, wt: np.ndarray, b: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``Σ_rows (x·wtᵀ + b − y)²`` (k,) of x (rows, c), wt (k, c), b (k,), y (rows, k), in one
    pass (all C-contiguous)."""
    k = y.shape[1]
    sq = np.zeros(k)
    if k == 2:  # the readout's two joints: both dot products in one loop (the same numbers)
        s0 = 0.0
        s1 = 0.0
        for r in range(x.shape[0]):
            d0, d1 = _dot_pair(x, r, wt)
            e0 = d0 + b[0] - y[r, 0]
            e1 = d1 + b[1] - y[r, 1]
            s0 += e0 * e0
            s1 += e1 * e1
        sq[0] = s0
        sq[1] = s1
        return sq
    for r in range(x.shape[0]):
        for j in range(k):
            e = _dot(x, r, wt, j) + b[j] - y[r, j]
            sq[j] += e * e
    return sq


@njit(cache=True, error_model="numpy")
def centred_sums(y: np.ndarray) -> np.ndarray:
    """``Σ_rows (y − mean y)²`` (k,) of y (rows, k), the mean taken first (two passes)."""
    k = y.shape[1]
    mean = np.zeros(k)
    var = np.zeros(k)
    rows = y.shape[0]
    if k == 2:  # the readout's two joints: the sums in registers (the same order)
        m0 = 0.0
        m1 = 0.0
        for r in range(rows):
            m0 += y[r, 0]
            m1 += y[r, 1]
        m0 /= max(rows, 1)
        m1 /= max(rows, 1)
        v0 = 0.0
        v1 = 0.0
        for r in range(rows):
            d0 = y[r, 0] - m0
            d1 = y[r, 1] - m1
            v0 += d0 * d0
            v1 += d1 * d1
        var[0] = v0
        var[1] = v1
        return var
    for r in range(rows):
        for j in range(k):
            mean[j] += y[r, j]
    mean /= max(rows, 1)
    for r in range(rows):
        for j in range(k):
            d = y[r, j] - mean[j]
            var[j] += d * d
    return var


@njit(cache=True, error_model="numpy")
def phase_error(p: np.ndarray, target: np.ndarray) -> np.ndarray:
    """|p − target| per row (rows,), of p and target (rows, 2), as ``sqrt(dx² + dy²)`` (a
    tenth of ``hypot``'s cost; the distances of a run are far from over- and underflow)."""
    out = np.empty(p.shape[0])
    for r in range(p.shape[0]):
        dx = p[r, 0] - target[r, 0]
        dy = p[r, 1] - target[r, 1]
        out[r] = math.sqrt(dx * dx + dy * dy)
    return out


@njit(cache=True, error_model="numpy")
def cycle_sums(
    es: np.ndarray, ep: np.ndarray, p: np.ndarray, target: np.ndarray, lo: int, hi: int
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Of rows lo..hi−1: (Σ es², max es, Σ ep², max ep, Σ p x, Σ p y, Σ target x, Σ target y,
    path length travelled Σ |p[r+1] − p[r]|); es, ep (rows,) the shape and phase errors."""
    s_es = 0.0
    m_es = -np.inf
    s_ep = 0.0
    m_ep = -np.inf
    px = 0.0
    py = 0.0
    tx = 0.0
    ty = 0.0
    travelled = 0.0
    for r in range(lo, hi):
        s_es += es[r] * es[r]
        m_es = max(m_es, es[r])
        s_ep += ep[r] * ep[r]
        m_ep = max(m_ep, ep[r])
        px += p[r, 0]
        py += p[r, 1]
        tx += target[r, 0]
        ty += target[r, 1]
        if r > lo:
            dx = p[r, 0] - p[r - 1, 0]
            dy = p[r, 1] - p[r - 1, 1]
            travelled += math.sqrt(dx * dx + dy * dy)
    return s_es, m_es, s_ep, m_ep, px, py, tx, ty, travelled


@njit(cache=True, error_model="numpy")
def first_held(tw: np.ndarray, ok: np.ndarray, after: float, hold: float) -> int:
    """The first row i with ``tw[i] >= after − 1e-9`` from which every row up to and including
    the first row j with ``tw[j] >= tw[i] + hold − 1e-9`` is ``ok`` (j must exist); −1 if none.
    ``tw`` (rows,) ascending times, s; ``ok`` (rows,) bool."""
    n = tw.shape[0]
    j = 0
    bad_until = -1  # the last row that is not ok among those seen (rows < j)
    for i in range(n):
        while j < n and tw[j] < tw[i] + hold - 1e-9:
            if not ok[j]:
                bad_until = j
            j += 1
        if j >= n:
            return -1
        if tw[i] >= after - 1e-9 and ok[i] and ok[j] and bad_until < i:
            return i
    return -1


@njit(cache=True, error_model="numpy")
def narma10_series(u: np.ndarray) -> np.ndarray:
    """NARMA-10 ``y(k) = 0.3·y(k−1) + 0.05·y(k−1)·Σ_{i=1..10} y(k−i) + 1.5·u(k−10)·u(k−1) +
    0.1`` of u (steps,), terms of negative index 0: (steps,). The ten-term sum in NumPy's
    pairwise order for ten values (eight partial sums combined pairwise, then the last two), so
    the series is that of the same recurrence written with ``numpy.sum``, bit for bit."""
    n = u.shape[0]
    y = np.zeros(n + 10)  # y[k + 10] = y(k); y[0:10] are the zero history
    up = np.zeros(n + 10)
    up[10:] = u
    for k in range(n):
        j = k + 10
        w = y[j - 10 : j]
        s = ((w[0] + w[1]) + (w[2] + w[3])) + ((w[4] + w[5]) + (w[6] + w[7]))
        s += w[8]
        s += w[9]
        prev = y[j - 1]
        y[j] = 0.3 * prev + 0.05 * prev * s + 1.5 * up[j - 10] * up[j - 1] + 0.1
    return y[10:].copy()
