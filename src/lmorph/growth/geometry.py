"""Geometry of growth: ring sampling; the crossings and angles of :mod:`lmorph.planar`."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lmorph.planar import angles_at_masses, count_crossings, crosses, crossing_tests

__all__ = ["angles_at_masses", "count_crossings", "crosses", "crossing_tests", "ring_radius"]


def ring_radius(u: NDArray[np.float64] | float, r1: float, r2: float) -> NDArray[np.float64]:
    """Radius uniform by area in the ring r1..r2 for uniforms ``u`` in [0, 1):
    ``r = sqrt(u·(r2² − r1²) + r1²)`` (r1 = 0: a disc)."""
    return np.sqrt(np.asarray(u) * (r2 * r2 - r1 * r1) + r1 * r1)
