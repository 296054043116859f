"""Shared helpers of the test suite, imported as ``from tests.helpers import ...`` (the tests
folder is a package; nothing is imported through the rootdir).

- The tolerance policy (docs/architecture.md, "Tests"): :func:`assert_sums_close` and
  :func:`assert_close_conditioned` compare two implementations of the same arithmetic within a
  bound derived from the problem's conditioning, never a bare ``rtol``.
- Test networks for the physics tests (:func:`random_network`, :func:`one_spring`,
  :func:`smooth_velocity`).
- The files of a complete run directory (:data:`RUN_FILES`) and a literal NARMA-10
  (:func:`narma10_literal`), the tests' own truth.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import Delaunay

from lmorph.arm import ArmGeometry, attachment_points, default_inputs
from lmorph.network import ANCHOR, FREE, INPUT, Network

#: the unit roundoff of float64 doubled (machine epsilon, 2.2e-16)
EPS = float(np.finfo(np.float64).eps)


# ---- the tolerance policy


def rounding_bound(scale: Any, n: float) -> np.ndarray:
    """The largest difference two correct float64 evaluations of the same result may show:
    ``n · eps · scale``.

    ``scale`` is the size of the numbers the evaluation passes through (for a sum
    ``Σ_i a_i``: the sum of the absolute terms ``Σ_i |a_i|``, e.g. ``|X|ᵀ|y|`` for ``Xᵀy``),
    ``n`` the rounded operations on the longest chain (for a sum of n products: n). Each
    evaluation is within ``γ_n · scale ≈ n · (eps/2) · scale`` of the exact value, whatever its
    order of summation (row order, pairwise, BLAS blocks, FMA or not), so two of them are
    within ``n · eps · scale`` of each other: a bound that holds on every CPU and BLAS build,
    and that a wrong formula (off by a term) misses by many orders of magnitude.
    """
    return n * EPS * np.asarray(scale, dtype=np.float64)


def assert_close_conditioned(
    actual: Any, expected: Any, scale: Any, n: float, *, err_msg: str = ""
) -> None:
    """``|actual − expected| <= n · eps · scale`` elementwise (:func:`rounding_bound`); ``scale``
    broadcasts against the arrays. Use it for results of two implementations of the same
    arithmetic (compiled vs NumPy, BLAS or LAPACK; batched vs one at a time; SciPy)."""
    a = np.asarray(actual, dtype=np.float64)
    e = np.asarray(expected, dtype=np.float64)
    bound = np.broadcast_to(rounding_bound(scale, n), np.broadcast_shapes(a.shape, e.shape))
    diff = np.abs(a - e)
    bad = ~(diff <= bound)
    if bad.any():
        k = np.unravel_index(
            int(np.argmax(np.where(bad, diff / np.maximum(bound, 1e-300), 0))), bad.shape
        )
        raise AssertionError(
            f"{err_msg + ': ' if err_msg else ''}{int(bad.sum())} of {bad.size} elements differ "
            f"by more than {n:g}·eps·scale; the worst at {tuple(int(i) for i in k)}: "
            f"{a[k]!r} vs {e[k]!r}, difference {diff[k]:.3g}, bound {bound[k]:.3g}"
        )


def assert_sums_close(
    actual: Any, expected: Any, abs_terms: Any, n_terms: float, *, err_msg: str = ""
) -> None:
    """Two evaluations of the same sums agree within ``n_terms · eps · abs_terms``:
    ``abs_terms`` is the sum of the absolute terms of each sum (``|X|ᵀ|y|`` for ``Xᵀy``), so an
    entry that almost cancels gets the absolute bound its terms give it, not a relative one
    that cannot hold."""
    assert_close_conditioned(actual, expected, abs_terms, n_terms, err_msg=err_msg)


def sum_rtol(n_terms: float) -> float:
    """The relative tolerance of a sum of ``n_terms`` terms of one sign (no cancellation, so the
    sum of the absolute terms is the sum itself): ``n_terms · eps``."""
    return n_terms * EPS


# ---- test networks for the physics tests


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


# ---- the tests' own truth


#: The files of a complete run directory (`lmorph run`), written out here as the tests' own
#: truth rather than read from lmorph.io.rundir (a test of the writer must not take its list).
RUN_FILES = (
    "config.toml",
    "meta.json",
    "network.json",
    "recording.npz",
    "readout.json",
    "metrics.json",
    "report.html",
    "animation.gif",
    "figures/network.png",
    "figures/trajectory.png",
    "figures/velocities.png",
    "figures/error.png",
)


def narma10_literal(u: Any) -> tuple[np.ndarray, np.ndarray]:
    """NARMA-10 written out from its definition, one step at a time in plain Python:
    y(k) = 0.3·y(k−1) + 0.05·y(k−1)·Σ_{i=1..10} y(k−i) + 1.5·u(k−10)·u(k−1) + 0.1, every term
    of negative index 0. Returns (y, scale): scale (k,) is the sum of the absolute terms of
    each step, the size the step's rounding follows."""
    u = [float(x) for x in u]
    y: list[float] = []
    scale: list[float] = []

    def yy(k: int) -> float:
        return y[k] if k >= 0 else 0.0

    def uu(k: int) -> float:
        return u[k] if k >= 0 else 0.0

    for k in range(len(u)):
        s = sum(yy(k - i) for i in range(1, 11))
        terms = (0.3 * yy(k - 1), 0.05 * yy(k - 1) * s, 1.5 * uu(k - 10) * uu(k - 1), 0.1)
        y.append(terms[0] + terms[1] + terms[2] + terms[3])
        scale.append(
            abs(terms[0])
            + 0.05 * abs(yy(k - 1)) * sum(abs(yy(k - i)) for i in range(1, 11))
            + abs(terms[2])
            + 0.1
        )
    return np.array(y), np.array(scale)
