"""Reservoir benchmarks with force inputs (Hauser et al. 2011): NARMA-10 and a second-order
Volterra filter, scored as test NMSE beside the "no body" linear baseline.

Setting: the arm is held still (zero joint velocity, so its input nodes act as anchors); the
input is a horizontal force ``w_m·u(t)`` on ⌈fraction·masses⌉ random free masses,
``w_m ~ U[−1, 1]``; the readout is all spring lengths, fitted by plain least squares (no bias,
no ridge) on the training span after the washout and scored on the test span that follows.
``NMSE = mean((ŷ − y)²) / var(y)`` on the test span. The "no body" baseline is the same least
squares fit on the raw input alone (one column): ≈ 1 for NARMA-10 (zero-mean target),
≈ 2 for the Volterra filter (its target has a mean ≈ its standard deviation).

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
import threading
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from lmorph.errors import SimulationError
from lmorph.network import FREE, Network

FloatArray = NDArray[np.float64]
BENCHMARKS: tuple[str, ...] = ("narma10", "volterra")


def product_of_sines(steps: int, dt: float) -> FloatArray:
    """``s(t_k)``, (steps,)."""
    t = np.arange(steps) * dt
    return (
        np.sin(2 * np.pi * 2.11 * t) * np.sin(2 * np.pi * 3.73 * t) * np.sin(2 * np.pi * 4.33 * t)
    )


def narma10(u: FloatArray) -> FloatArray:
    """The NARMA-10 output for input ``u`` (steps,), terms of negative index 0."""
    u = np.asarray(u, dtype=np.float64)
    n = u.shape[0]
    y = np.zeros(n + 10)  # y[k + 10] = y(k); y[0:10] are the zero history
    up = np.concatenate([np.zeros(10), u])
    for k in range(n):
        j = k + 10
        prev = y[j - 1]
        y[j] = 0.3 * prev + 0.05 * prev * np.sum(y[j - 10 : j]) + 1.5 * up[j - 10] * up[j - 1] + 0.1
    return y[10:]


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
        raise ValueError(f"unknown benchmark {name!r} (one of {', '.join(BENCHMARKS)})")
    for a in (inp, target):
        a.setflags(write=False)
    return inp, target


def nmse(y: FloatArray, y_hat: FloatArray) -> float:
    """``mean((ŷ − y)²) / var(y)``."""
    var = float(np.var(y))
    return float(np.mean((y_hat - y) ** 2) / var) if var > 0 else math.inf


def _fit_score(x: FloatArray, y: FloatArray, train: slice, test: slice) -> tuple[float, float]:
    """Least squares on the train rows (one BLAS thread, see fit_readout); (train, test NMSE)."""
    with threadpool_limits(limits=1, user_api="blas"):
        w, *_ = np.linalg.lstsq(x[train], y[train], rcond=None)
    return nmse(y[train], x[train] @ w), nmse(y[test], x[test] @ w)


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


def no_body(name: str, schedule: Schedule, dt: float) -> float:
    """Test NMSE of the linear model on the raw input alone (the "no body" baseline)."""
    inp, target = task_signals(name, schedule.steps, dt)
    return _fit_score(inp[:, None], target, *schedule.spans)[1]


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


_LOCAL = threading.local()  # recording buffers per thread (Dask runs tasks in threads)


def reservoir_benchmark(
    network: Network, name: str, schedule: Schedule, *, physics: Any, weights: FloatArray
) -> dict[str, Any]:
    """Drive the still-held network with the benchmark's input and score a length readout.

    Returns ``{"nmse": test NMSE, "train_nmse": ..., "error": None}``; an unstable run gives
    ``nmse = None`` and the error message.
    """
    from lmorph.physics import RecordingBuffers, simulate

    buffers = getattr(_LOCAL, "buffers", None)
    if buffers is None:
        buffers = _LOCAL.buffers = RecordingBuffers()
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
            buffers=buffers,
        )
    except SimulationError as exc:
        return {"nmse": None, "train_nmse": None, "error": str(exc)}
    lengths = rec.lengths[: schedule.steps]
    train_e, test_e = _fit_score(lengths, target, *schedule.spans)
    return {"nmse": test_e, "train_nmse": train_e, "error": None}
