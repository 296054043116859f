"""Planar geometry of a network's drawing: segment crossings and the angles between springs.

Used by the growth (a spring may not cross another) and by the statistics of a network."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def _orient(p: NDArray, q: NDArray, r: NDArray) -> NDArray:
    """Twice the signed area of triangles (p, q, r); broadcasting over leading axes."""
    return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0]
    )


def crosses(p: NDArray, q: NDArray, a: NDArray, b: NDArray) -> NDArray[np.bool_]:
    """Whether segment p–q properly crosses each segment a[i]–b[i].

    Args:
        p, q: the segment's ends, shape (2,).
        a, b: the other segments' ends, shape (s, 2).

    Returns:
        shape (s,): True where the interiors cross at one point. Segments that only touch (an end
        on the other segment) or are collinear do not count; callers exclude segments that share
        a mass.
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    o1 = _orient(p, q, a)
    o2 = _orient(p, q, b)
    o3 = _orient(a, b, p[None, :])
    o4 = _orient(a, b, q[None, :])
    return (o1 * o2 < 0) & (o3 * o4 < 0)


def crossing_tests(springs: int) -> int:
    """Pairs of springs :func:`count_crossings` tests: ``s·(s − 1)/2``."""
    return springs * (springs - 1) // 2


def count_crossings(positions: NDArray, springs: NDArray) -> int:
    """Number of pairs of springs (s, 2 indices) that cross, excluding pairs sharing a mass
    (every pair is tested: :func:`crossing_tests`)."""
    pos = np.asarray(positions, dtype=np.float64)
    sp = np.asarray(springs, dtype=np.int64).reshape(-1, 2)
    total = 0
    for j in range(len(sp) - 1):
        rest = sp[j + 1 :]
        share = np.any(rest[:, :, None] == sp[j][None, None, :], axis=(1, 2))
        hit = crosses(pos[sp[j, 0]], pos[sp[j, 1]], pos[rest[:, 0]], pos[rest[:, 1]])
        total += int(np.count_nonzero(hit & ~share))
    return total


def angles_at_masses(positions: NDArray, springs: NDArray) -> list[NDArray[np.float64]]:
    """For each mass, the angular gaps (degrees) between consecutive springs around it.

    A mass with k >= 2 springs has k gaps summing to 360; with fewer, an empty array.
    O(s log s): the spring ends are sorted once by mass and angle.
    """
    pos = np.asarray(positions, dtype=np.float64)
    sp = np.asarray(springs, dtype=np.int64).reshape(-1, 2)
    n = len(pos)
    centre = np.concatenate([sp[:, 0], sp[:, 1]])
    other = np.concatenate([sp[:, 1], sp[:, 0]])
    d = pos[other] - pos[centre]
    th = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    order = np.lexsort((th, centre))
    centre, th = centre[order], th[order]
    starts = np.searchsorted(centre, np.arange(n + 1))
    out: list[NDArray[np.float64]] = []
    for i in range(n):
        a, b = starts[i], starts[i + 1]
        if b - a < 2:
            out.append(np.zeros(0))
            continue
        t = th[a:b]
        out.append(np.diff(np.concatenate([t, [t[0] + 360.0]])))
    return out
