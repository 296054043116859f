"""Reservoir benchmarks with force inputs (Hauser et al. 2011): NARMA-10 and a second-order
Volterra filter, scored as test NMSE beside the "no body" linear baseline, over sensor noise.

Setting: the arm is held still (zero joint velocity, so its input nodes act as anchors); the
input is a horizontal force ``w_m·u(t)`` on ⌈fraction·masses⌉ random free masses,
``w_m ~ U[−1, 1]``; the readout is all spring lengths, fitted on the training span after the
washout and scored on the test span that follows, ``NMSE = mean((ŷ − y)²) / var(y)``.

Readouts (docs/study.md, "What the scores mean"):

- ``"centred"`` (the default): the lengths centred on their training means and scaled to unit
  standard deviation, with a bias; least squares by a QR factorisation of the training rows
  (singular values below ``eps·rows`` of the largest are dropped). The same linear model as
  the plain one plus a bias, but well conditioned: the lengths are a rest length of ≈ 2 plus
  variations, and the plain fit loses the small ones in rounding.
- ``"plain"``: Hauser's (and the published numbers'): plain least squares on the raw lengths,
  no bias, ``numpy.linalg.lstsq`` with its default cutoff. Every row also carries this score
  (``NAME_plain_nmse``).

Sensor noise: white noise of standard deviation σ = level × the network's median rest length
on every length, in training and test. The curve is the **expected** test NMSE under that
noise, computed exactly for the ridge equivalent of training with noise (Bishop 1995): the
readout ``w_σ = argmin |X·w − y|² + n·σ²·|w|²`` on the centred (for ``"plain"``: raw)
training lengths X of n rows, scored as ``(mean((ŷ − y)²) + σ²·|w_σ|²) / var(y)`` on the test
span. (Against realised noise draws on Hauser's networks it agrees within 1 %.) The noise
limit is where the curve crosses ``beat_ratio`` × the no-body NMSE (docs/study.md).

The "no body" baseline is the same readout fitted on the raw input alone (one column, and the
bias for ``"centred"``): ≈ 1 for both tasks with a bias; with ``"plain"`` ≈ 1 for NARMA-10
(zero-mean target) and ≈ 1.8 for the Volterra filter (its target has a mean ≈ its standard
deviation, which a fit without a bias cannot reach).

Signals (dt = the physics step, 1 ms by default; ``t_k = k·dt``):

- ``s(t) = sin(2π·2.11t)·sin(2π·3.73t)·sin(2π·4.33t)``;
- NARMA-10: ``u = 0.1·s``; ``y(k) = 0.3·y(k−1) + 0.05·y(k−1)·Σ_{i=1..10} y(k−i)
  + 1.5·u(k−10)·u(k−1) + 0.1`` with every term of negative index 0; the network input and the
  target are both standardised (zero mean, unit variance over the whole run);
- Volterra: ``y(k) = dt·(Σ_{j=0}^{J} g(j·dt)·s(k−j))²``, ``g(τ) = exp(−(τ − 0.1)²/(2·0.05²))``,
  ``J = round(0.2 / dt)``, s of negative index 0; network input ``0.2·s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from lmorph.errors import SimulationError
from lmorph.network import FREE, Network
from lmorph.tasks.reservoir import NOISE_LEVELS
from lmorph.threads import one_blas_thread

FloatArray = NDArray[np.float64]
#: The input/target signal pairs :func:`task_signals` makes (the tasks that use them: lmorph.tasks).
SIGNALS: tuple[str, ...] = ("narma10", "volterra")


def product_of_sines(steps: int, dt: float) -> FloatArray:
    """``s(t_k)``, (steps,)."""
    t = np.arange(steps) * dt
    return (
        np.sin(2 * np.pi * 2.11 * t) * np.sin(2 * np.pi * 3.73 * t) * np.sin(2 * np.pi * 4.33 * t)
    )


def narma10(u: FloatArray) -> FloatArray:
    """The NARMA-10 output for input ``u`` (steps,), terms of negative index 0 (compiled:
    :func:`lmorph.control.passes.narma10_series`)."""
    from lmorph.control.passes import narma10_series

    return narma10_series(np.ascontiguousarray(u, dtype=np.float64))


def volterra_kernel(dt: float) -> FloatArray:
    """The taps ``g(j·dt)``, j = 0..round(0.2/dt)."""
    tau = np.arange(round(0.2 / dt) + 1) * dt
    return np.exp(-((tau - 0.1) ** 2) / (2 * 0.05**2))


def volterra(s: FloatArray, dt: float) -> FloatArray:
    """The second-order Volterra output ``dt·(g ∗ s)²`` for input ``s`` (steps,)."""
    s = np.asarray(s, dtype=np.float64)
    conv = np.convolve(s, volterra_kernel(dt))[: s.shape[0]]
    return dt * conv * conv


def _standardise(x: FloatArray) -> FloatArray:
    sd = float(np.std(x))
    return (x - np.mean(x)) / (sd if sd > 0 else 1.0)


@lru_cache(maxsize=8)
def task_signals(name: str, steps: int, dt: float) -> tuple[FloatArray, FloatArray]:
    """``(network input, target)`` of a benchmark, both (steps,), read-only."""
    s = product_of_sines(steps, dt)
    if name == "narma10":
        u = 0.1 * s
        inp, target = _standardise(u), _standardise(narma10(u))
    elif name == "volterra":
        inp, target = 0.2 * s, volterra(s, dt)
    else:
        raise ValueError(f"unknown benchmark {name!r} (one of {', '.join(SIGNALS)})")
    for a in (inp, target):
        a.setflags(write=False)
    return inp, target


def nmse(y: FloatArray, y_hat: FloatArray) -> float:
    """``mean((ŷ − y)²) / var(y)``."""
    var = float(np.var(y))
    return float(np.mean((y_hat - y) ** 2) / var) if var > 0 else math.inf


READOUTS: tuple[str, ...] = ("centred", "plain")


def _fit_score(x: FloatArray, y: FloatArray, train: slice, test: slice) -> tuple[float, float]:
    """Plain least squares on the train rows (one BLAS thread, see fit_readout), no bias;
    (train, test NMSE). Hauser's readout and the published numbers'."""
    with one_blas_thread():
        w, *_ = np.linalg.lstsq(x[train], y[train], rcond=None)
    return nmse(y[train], x[train] @ w), nmse(y[test], x[test] @ w)


@dataclass(frozen=True)
class Score:
    """A benchmark's scores (NMSE: mean squared error / variance of the target).

    Attributes:
        nmse, train_nmse: test and train NMSE of the chosen readout, without noise.
        plain_nmse: test NMSE of the plain least-squares readout (the published setting).
        noise_nmse: (levels,) expected test NMSE of the chosen readout at each noise level.
    """

    nmse: float
    train_nmse: float
    plain_nmse: float
    noise_nmse: tuple[float, ...]


def fit_readouts(
    x: FloatArray,
    y: FloatArray,
    train: slice,
    test: slice,
    *,
    readout: str = "centred",
    noise: tuple[float, ...] = NOISE_LEVELS,
    scale: float = 1.0,
) -> Score:
    """Fit the readout of regressors ``x`` (rows, k) to ``y`` (rows,) on ``train``, score on
    ``test`` (module docstring): without noise, plain, and over ``noise`` (levels × ``scale``,
    absolute σ in the units of x). One BLAS thread throughout (bit-reproducible)."""
    if readout not in READOUTS:
        raise ValueError(f"unknown readout {readout!r} (one of {', '.join(READOUTS)})")
    plain_train, plain_test = _fit_score(x, y, train, test)
    xt, yt = x[train], y[train]
    n, k = xt.shape
    with one_blas_thread():
        if readout == "centred":
            mx, my = xt.mean(axis=0), float(yt.mean())
        else:
            mx, my = np.zeros(k), 0.0
        xc = xt - mx
        # numpy's stub types every qr as the (Q, R) pair; mode="r" returns R alone
        r = cast(NDArray[np.float64], np.linalg.qr(np.column_stack([xc, yt - my]), mode="r"))
        if r.shape[0] < k + 1:  # fewer rows than unknowns: R padded with zero rows
            r = np.vstack([r, np.zeros((k + 1 - r.shape[0], k + 1))])
        rx, z = r[:k, :k], r[:k, k]
        x_test = x[test] - mx
        y_test = y[test]
        if readout == "centred":
            d = np.sqrt(np.mean(xc * xc, axis=0))
            d[~(d > 0)] = 1.0
            ws, *_ = np.linalg.lstsq(rx / d, z, rcond=np.finfo(np.float64).eps * max(n, k))
            w0 = ws / d
            train_e = nmse(yt, xc @ w0 + my)
            test_e = nmse(y_test, x_test @ w0 + my)
        else:
            train_e, test_e = plain_train, plain_test
        curve = []
        if any(level != 0 for level in noise):  # the noisy readouts need the SVD of R
            u, sv, vt = np.linalg.svd(rx)
            uz = u.T @ z
            var = float(np.var(y_test))
        for level in noise:
            if level == 0:
                curve.append(test_e)
                continue
            sigma = float(level) * scale
            lam = n * sigma * sigma
            w = vt.T @ (sv / (sv * sv + lam) * uz)
            err = float(np.mean((y_test - (x_test @ w + my)) ** 2)) + sigma * sigma * float(w @ w)
            curve.append(err / var if var > 0 else math.inf)
    return Score(nmse=test_e, train_nmse=train_e, plain_nmse=plain_test, noise_nmse=tuple(curve))


def noise_limit(
    levels: tuple[float, ...], curve: tuple[float, ...], baseline: float, ratio: float
) -> float:
    """The noise level at which a curve stops beating ``ratio`` × ``baseline``.

    Levels ascend (the first may be 0); the crossing of ``ratio·baseline`` is interpolated
    linearly in log10(level) between the last level that beats it and the first that does
    not. 0: not even the first level beats it; the first positive level when the first level
    (0) beats it and that one does not; ``levels[-1]``: it beats it at every level (a lower
    bound).
    """
    thr = ratio * baseline
    beats = [math.isfinite(c) and c < thr for c in curve]
    if not beats or not beats[0]:
        return 0.0
    for j in range(1, len(levels)):
        if not beats[j]:
            lo, hi = float(levels[j - 1]), float(levels[j])
            if lo <= 0:
                return hi
            c0, c1 = curve[j - 1], curve[j]
            frac = 1.0 if not math.isfinite(c1) or c1 == c0 else (thr - c0) / (c1 - c0)
            frac = min(max(frac, 0.0), 1.0)
            return float(10 ** (math.log10(lo) + frac * (math.log10(hi) - math.log10(lo))))
    return float(levels[-1])


@dataclass(frozen=True)
class Schedule:
    """Steps of the washout, training and test spans."""

    washout: int
    train: int
    test: int

    @classmethod
    def from_seconds(cls, washout: float, train: float, test: float, dt: float) -> Schedule:
        return cls(round(washout / dt), round(train / dt), round(test / dt))

    @property
    def steps(self) -> int:
        return self.washout + self.train + self.test

    @property
    def spans(self) -> tuple[slice, slice]:
        a = self.washout
        b = a + self.train
        return slice(a, b), slice(b, b + self.test)


@lru_cache(maxsize=32)
def no_body(name: str, schedule: Schedule, dt: float, readout: str = "plain") -> float:
    """Test NMSE of the readout on the raw input alone (the "no body" baseline)."""
    inp, target = task_signals(name, schedule.steps, dt)
    score = fit_readouts(inp[:, None], target, *schedule.spans, readout=readout, noise=())
    return score.nmse


def input_weights(network: Network, fraction: float, rng: np.random.Generator) -> FloatArray:
    """(masses, 2): ``(w, 0)`` on ⌈fraction·masses⌉ random free masses, w ~ U[−1, 1]."""
    free = np.flatnonzero(network.kinds == FREE)
    k = min(math.ceil(fraction * network.n_masses), free.size)
    if k < 1:
        raise SimulationError("reservoir benchmark: the network has no free mass to drive")
    chosen = rng.choice(free, size=k, replace=False)
    w = np.zeros((network.n_masses, 2))
    w[chosen, 0] = rng.uniform(-1.0, 1.0, size=k)
    return w


def reservoir_benchmark(
    network: Network,
    name: str,
    schedule: Schedule,
    *,
    physics: Any,
    weights: FloatArray,
    readout: str = "centred",
    noise: tuple[float, ...] = NOISE_LEVELS,
) -> dict[str, Any]:
    """Drive the still-held network with the benchmark's input and score a length readout.

    Returns ``{"nmse", "train_nmse", "plain_nmse", "noise_nmse" (a list over ``noise``),
    "error": None}`` (:func:`fit_readouts`; noise relative to the median rest length); an
    unstable run gives None for each score and the error message.
    """
    from lmorph.physics import simulate, thread_buffers

    dt = float(physics.dt)
    inp, target = task_signals(name, schedule.steps, dt)
    try:
        rec = simulate(
            network,
            schedule.steps,
            config=physics,
            v_pre=(0.0, 0.0),
            input_signal=inp,
            input_weights=weights,
            buffers=thread_buffers("reservoir"),
        )
    except SimulationError as exc:
        return {
            "nmse": None,
            "train_nmse": None,
            "plain_nmse": None,
            "noise_nmse": None,
            "error": str(exc),
        }
    lengths = rec.lengths[: schedule.steps]
    scale = float(np.median(network.rest_length)) if network.n_springs else 1.0
    score = fit_readouts(
        lengths, target, *schedule.spans, readout=readout, noise=noise, scale=scale
    )
    return {
        "nmse": score.nmse,
        "train_nmse": score.train_nmse,
        "plain_nmse": score.plain_nmse,
        "noise_nmse": list(score.noise_nmse),
        "error": None,
    }
