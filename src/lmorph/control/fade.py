"""Fade-over functions λ(t): the share of the guided velocity in ``λ·v_pre + (1 − λ)·v_morph``.

Every function is monotone non-increasing with λ(t ≤ 0) = 1 and λ(t ≥ t1) = 0 (paper, 2.3); with
``x = t / t1`` clipped to [0, 1]:

- ``linear``: ``1 − x`` (the default);
- ``cosine``: ``(1 + cos(π·x)) / 2`` (zero slope at both ends);
- ``smoothstep``: ``1 − (3x² − 2x³)`` (zero slope at both ends);
- ``smootherstep``: ``1 − (6x⁵ − 15x⁴ + 10x³)`` (zero slope and curvature at both ends);
- ``step``: 0 from t = 0 on (an abrupt switch, for comparison; ``t1`` unused).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FadeKind = Literal["linear", "cosine", "smoothstep", "smootherstep", "step"]
FADES: tuple[str, ...] = ("linear", "cosine", "smoothstep", "smootherstep", "step")


def fade(t: ArrayLike, t1: float, kind: FadeKind = "linear") -> NDArray[np.float64]:
    """λ at times ``t`` (s, any shape) for a fade over ``t1`` s starting at t = 0."""
    tt = np.asarray(t, dtype=np.float64)
    if kind == "step":
        return np.where(tt < 0, 1.0, 0.0)
    if not t1 > 0:
        raise ValueError(f"fade time t1 must be > 0, got {t1}")
    x = np.clip(tt / t1, 0.0, 1.0)
    if kind == "linear":
        up = x
    elif kind == "cosine":
        up = (1.0 - np.cos(np.pi * x)) / 2.0
    elif kind == "smoothstep":
        up = x * x * (3.0 - 2.0 * x)
    elif kind == "smootherstep":
        up = x * x * x * (x * (6.0 * x - 15.0) + 10.0)
    else:
        raise ValueError(f"unknown fade kind {kind!r}; expected one of {FADES}")
    return np.clip(1.0 - up, 0.0, 1.0)


def fade_series(
    t: NDArray[np.float64], t1: float, kind: FadeKind = "linear"
) -> NDArray[np.float64]:
    """:func:`fade` of increasing times ``t`` (s, 1-D), the same numbers: computed only where
    0 < t < t1 (outside, every kind's λ is exactly 1 before and 0 after; ``step`` is 1 before
    t = 0 and 0 from it, as :func:`fade` gives it)."""
    tt = np.asarray(t, dtype=np.float64)
    if kind == "step" or tt.ndim != 1:
        return fade(tt, t1, kind)
    if not t1 > 0:
        raise ValueError(f"fade time t1 must be > 0, got {t1}")
    i0 = int(np.searchsorted(tt, 0.0, side="right"))  # the first t > 0
    i1 = int(np.searchsorted(tt, t1, side="left"))  # the first t >= t1
    out = np.empty(tt.shape)
    out[:i0] = 1.0
    out[i0:i1] = fade(tt[i0:i1], t1, kind)
    out[max(i1, i0) :] = 0.0
    return out
