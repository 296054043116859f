"""The exact nearest-vertex search of the shape error against scipy's k-d tree."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lmorph.control import TrajectorySection, make_trajectory
from lmorph.control.nearest import CHUNK, PolylineIndex, _convexity, _label_runs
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


def _second_differences(poly: np.ndarray, k: np.ndarray, p: np.ndarray) -> list[Fraction]:
    """Δ²f(k) = f(k+1) − 2f(k) + f(k−1) of f(k) = |v_k − p|², exactly (fractions of the
    floats), for each vertex k."""
    m = len(poly)
    px, py = Fraction(float(p[0])), Fraction(float(p[1]))

    def f(j: int) -> Fraction:
        x, y = Fraction(float(poly[j % m, 0])), Fraction(float(poly[j % m, 1]))
        return (x - px) ** 2 + (y - py) ** 2

    return [f(j + 1) - 2 * f(j) + f(j - 1) for j in k]


def test_the_convexity_bound_is_below_every_second_difference() -> None:
    # the chunks' bound against the exact second differences, for points near and far, on a
    # smooth path (where it is positive near the path) and a jagged one (where it is not)
    rng = np.random.default_rng(5)
    smooth = make_trajectory(TrajectorySection(kind="ellipse")).dense(512)
    jagged = smooth + 0.01 * rng.normal(size=smooth.shape)
    for poly in (smooth, jagged):
        conv = _convexity(poly, CHUNK)
        positive = 0
        for c in range(0, len(conv), 3):
            k = np.arange(c * CHUNK, min((c + 1) * CHUNK, len(poly)))
            near_and_far = [poly[k[0]] + rng.normal(scale=s, size=(4, 2)) for s in (0.1, 3, 30)]
            for p in np.vstack(near_and_far):
                z = p - conv[c, :2]
                bound = conv[c, 5] - 2 * z @ conv[c, 2:4] - 2 * conv[c, 4] * np.abs(z).sum()
                exact = min(_second_differences(poly, k, p))
                slack = abs(exact) * Fraction(1, 10**12) + Fraction(1, 10**20)  # its rounding
                assert Fraction(bound) <= exact + slack
                positive += bound > 0
        assert positive > 0 if poly is smooth else positive == 0


def test_a_far_point_sees_one_run_and_the_centre_none() -> None:
    poly = make_trajectory(TrajectorySection(radius=5.0)).dense(8192)  # centre (0, 15)
    index = PolylineIndex(poly)
    nc = len(index.chunks)
    listed = np.arange(nc)
    run = np.full(nc, -1)
    # from far outside, every chunk facing the point is convex (one run), the far side not
    _label_runs(index.conv, listed, nc, run, 0.0, 15.0 + 40.0, 0.05, 1e-8)
    assert 0 < np.sum(run >= 0) < nc
    facing = np.flatnonzero(run >= 0)
    assert len(set(run[facing])) == 1
    assert np.all(poly[facing * CHUNK, 1] > 15.0)
    # at the centre every squared distance is the same: no chunk is convex by a margin
    run[:] = -1
    _label_runs(index.conv, listed, nc, run, 0.0, 15.0, 0.05, 1e-8)
    assert np.all(run == -1)


def test_a_run_is_convex_over_the_whole_disc() -> None:
    # inside a circle, f is convex along the vertices on the point's side of the centre; over
    # a disc of radius 0.5 about a point 1 to 1.5 from the centre, only along those on the side
    # of every point of it: a labelled vertex's second difference, exact, at the disc's point
    # least favourable to it, is positive (the vertices of each run's end chunks, where the
    # margin is thinnest, and a sample of the others)
    m = 8192
    poly = make_trajectory(TrajectorySection(radius=5.0)).dense(m)
    index = PolylineIndex(poly)
    nc = len(index.chunks)
    run = np.full(nc, -1)
    centre = np.array([0.0, 15.0])
    rng = np.random.default_rng(2)
    for offset in ([1.0, 0.0], [0.0, -1.5], [0.8, 0.8]):
        P = centre + offset
        run[:] = -1
        _label_runs(index.conv, np.arange(nc), nc, run, *P, 0.5, 1e-12)
        chunks = np.flatnonzero(run >= 0)
        assert 0 < len(chunks) < nc // 2 and len(set(run[chunks])) == 1
        inside = run >= 0
        ends = [c for c in chunks if not (inside[c - 1] and inside[(c + 1) % nc])]
        assert len(ends) == 2
        k = np.concatenate([np.arange(c * CHUNK, (c + 1) * CHUNK) for c in ends])
        k = np.concatenate([k, rng.choice(chunks, 64) * CHUNK + rng.integers(0, CHUNK, 64)])
        for j in k:
            worst = P - 0.5 * (poly[j] - centre) / 5.0
            assert _second_differences(poly, [j], worst)[0] > 0


def test_ties_in_a_convex_run_go_to_the_lower_index() -> None:
    # a circle whose vertices 0 and m − 1, and m/2 − 1 and m/2, mirror each other across the
    # x-axis: a point on the axis is exactly as far from both (the squares of ±dy are equal);
    # streams along the axis, from far outside through the circle, along its tangent, and
    # onto the axis from below (the walk then comes to the higher index first)
    m = 4096
    phi = (np.arange(m // 2) + 0.5) * 2 * np.pi / m
    upper = 5.0 * np.column_stack([np.cos(phi), np.sin(phi)])
    poly = np.vstack([upper, upper[::-1] * [1.0, -1.0]])  # vertex m − 1 − j mirrors j
    x = np.linspace(-40.0, 40.0, 4001)
    up = np.linspace(-2.0, 0.0, 2001)  # ends on the axis, coming from the higher indices
    q = np.vstack(
        [
            np.column_stack([x, np.zeros_like(x)]),
            np.column_stack([np.full_like(x, 5.0), x / 8]),
            np.column_stack([np.full_like(up, -5.5), up]),
            np.column_stack([np.full_like(up, -4.5), up]),
        ]
    )
    got = PolylineIndex(poly).nearest(q)
    np.testing.assert_array_equal(got, _brute_force(poly, q))
    on_axis = got[: len(x)]
    assert set(on_axis[np.abs(x) > 0.01]) == {0, m // 2 - 1}
    assert got[2 * len(x) + len(up) - 1] == got[-1] == m // 2 - 1


@pytest.mark.parametrize("noise", [0.0, 1e-4, 0.01])
def test_the_search_is_exact_where_convexity_holds_and_where_it_fails(noise: float) -> None:
    # streams that cross the ellipse's centres of curvature (where the squared distance stops
    # being convex along the path), on smooth and jagged polylines, against trying every vertex
    rng = np.random.default_rng(int(noise * 1e4) + 3)
    traj = make_trajectory(TrajectorySection(kind="ellipse"))
    poly = traj.dense(2048) + noise * rng.normal(size=(2048, 2))
    t = np.linspace(0.0, 1.0, 4000)[:, None]
    c = traj.centroid
    q = np.vstack(
        [
            c + (1 - t) * (traj.at_time(np.array([0.0]))[0] - c) * 1.5,  # outside to centre
            c + t * [6.0, 0.0] + [0.0, 0.3],  # along the major axis, past the evolute
            traj.at_time(np.arange(4000) * 5e-3) * (0.6 + 0.8 * t),  # spiralling out
        ]
    )
    np.testing.assert_array_equal(PolylineIndex(poly).nearest(q), _brute_force(poly, q))
