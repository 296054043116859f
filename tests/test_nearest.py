"""The exact nearest-vertex search of the shape error against scipy's k-d tree."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lmorph.control import TrajectorySection, make_trajectory
from lmorph.control.nearest import PolylineIndex
from tests.helpers import assert_close_conditioned


def _queries(traj, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(20_000) * 1e-3
    c = traj.centroid
    return np.vstack(
        [
            traj.at_time(t * 1.01) * 1.03 - 0.03 * c,  # a smooth run near the path
            traj.at_time(t[:3000]) + 0.05 * rng.normal(size=(3000, 2)),  # noisy
            c + 30 * rng.normal(size=(500, 2)),  # far and in no order
            c + np.cumsum(0.05 * rng.normal(size=(2000, 2)), axis=0) + [10.0, 0.0],  # lost
            c + 0.01 * rng.normal(size=(500, 2)),  # near the centre: nearly equidistant
        ]
    )


@pytest.mark.parametrize("kind", ["circle", "ellipse", "figure-eight", "lissajous"])
def test_nearest_vertex_equals_the_kd_tree(kind: str) -> None:
    traj = make_trajectory(TrajectorySection(kind=kind))
    poly = traj.dense(8192)
    q = _queries(traj, np.random.default_rng(len(kind)))
    got = PolylineIndex(poly).nearest(q)
    _, ref = cKDTree(poly).query(q)
    # the same vertex, or one as near within rounding (a tie the tree, which compares squared
    # distances, breaks its own way): the distances' rounding follows the coordinates' size
    scale = np.abs(q).sum(axis=1) + np.abs(poly[ref]).sum(axis=1)
    assert_close_conditioned(np.hypot(*(poly[got] - q).T), np.hypot(*(poly[ref] - q).T), scale, 8)
    assert np.mean(got == ref) > 0.999


def test_distance_is_the_polyline_distance() -> None:
    traj = make_trajectory(TrajectorySection(radius=3.0))
    rng = np.random.default_rng(4)
    phi = rng.uniform(0, 2 * np.pi, 2000)
    rho = rng.uniform(0.0, 8.0, 2000)
    p = np.array([0.0, 15.0]) + rho[:, None] * np.column_stack([np.cos(phi), np.sin(phi)])
    np.testing.assert_allclose(traj.distance(p), np.abs(rho - 3.0), atol=1e-6)
    assert traj.distance(np.zeros((0, 2))).shape == (0,)
    # two columns of a wider record (a recording's effector) are read in place, the same
    wide = np.column_stack([rho, p, phi])
    assert not wide[:, 1:3].flags.c_contiguous
    np.testing.assert_array_equal(traj.distance(wide[:, 1:3]), traj.distance(p))


def _brute_force(poly: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The nearest vertex by trying every one (lowest index on ties), squared distances
    computed as the search computes them."""
    dx = poly[None, :, 0] - q[:, None, 0]
    dy = poly[None, :, 1] - q[:, None, 1]
    return np.argmin(dx * dx + dy * dy, axis=1)


@pytest.mark.parametrize("kind", ["circle", "figure-eight", "lissajous"])
def test_the_neighbour_list_finds_what_trying_every_vertex_finds(kind: str) -> None:
    # streams that stay near, wander off, jump and sit on vertices (exact ties included),
    # on polylines of every size from one vertex up: the list's skin is then tested at many
    # scales against the brute-force answer, index for index
    traj = make_trajectory(TrajectorySection(kind=kind))
    rng = np.random.default_rng(len(kind) + 7)
    for m in (1, 2, 3, 17, 100, 257, 1000, 3001):
        poly = traj.dense(m)
        walk = np.cumsum(rng.normal(scale=rng.choice([1e-3, 0.05, 1.0]), size=(1500, 2)), axis=0)
        q = np.vstack(
            [
                traj.centroid + walk,
                poly[rng.integers(0, m, 200)],
                traj.at_time(np.arange(1500) * 7e-3) * 1.01,
                traj.centroid + 20 * rng.normal(size=(100, 2)),
            ]
        )
        np.testing.assert_array_equal(PolylineIndex(poly).nearest(q), _brute_force(poly, q))


def _segment_distance(poly: np.ndarray, q: np.ndarray, k: np.ndarray) -> np.ndarray:
    """The smaller ``sqrt(dx² + dy²)`` of q's offsets from its feet on the two segments at
    vertex k, each computed as the search computes it (NumPy, both always)."""
    m = len(poly)
    best = np.full(len(q), np.inf)
    for a, b in (((k - 1) % m, k), (k, (k + 1) % m)):
        ab = poly[b] - poly[a]
        inv = 1.0 / np.maximum(ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1], 1e-300)
        u = ((q[:, 0] - poly[a, 0]) * ab[:, 0] + (q[:, 1] - poly[a, 1]) * ab[:, 1]) * inv
        u = np.minimum(np.maximum(u, 0.0), 1.0)
        ex = q[:, 0] - poly[a, 0] - u * ab[:, 0]
        ey = q[:, 1] - poly[a, 1] - u * ab[:, 1]
        best = np.minimum(best, np.sqrt(ex * ex + ey * ey))
    return best


def test_the_distance_is_the_smaller_of_both_segments_bit_for_bit() -> None:
    # the search takes the square root of the smaller squared offset: the same number as
    # the smaller of both distances, on random streams and on points equidistant from both
    # segments (on a vertex's bisector, and on the vertices themselves)
    traj = make_trajectory(TrajectorySection(kind="figure-eight"))
    rng = np.random.default_rng(11)
    for m in (3, 64, 1000):
        poly = traj.dense(m)
        k = rng.integers(0, m, 300)
        prev, nxt = poly[(k - 1) % m], poly[(k + 1) % m]
        mid = 0.5 * (prev + nxt)
        q = np.vstack(
            [
                traj.centroid + np.cumsum(rng.normal(scale=0.05, size=(2000, 2)), axis=0),
                poly[k],
                poly[k] + rng.uniform(-3, 3, (300, 1)) * (poly[k] - mid),  # on the bisector
            ]
        )
        index = PolylineIndex(poly)
        got = index.distance(q)
        # exact: the same NumPy arithmetic on the same numbers (one code path, written out)
        np.testing.assert_array_equal(got, _segment_distance(poly, q, index.nearest(q)))
