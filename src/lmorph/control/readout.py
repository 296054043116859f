"""Fitting the linear readout ``v_morph = W·l + b`` from spring lengths to joint velocities.

Paper, section 2.2: record the spring lengths ``L`` (steps × springs) while guiding the arm,
superimpose white noise (σ, length units), drop the washout rows, and solve ``L·w = v_pre`` per
actuator in the least-squares sense. Options: ridge regularisation (``ridge > 0``: minimise
``|L·w − v|² + ridge·|w|²``, the bias is not penalised) and a bias column.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field

from lmorph.errors import SimulationError
from lmorph.threads import one_blas_thread

FloatArray = NDArray[np.float64]


class LearningSection(BaseModel):
    """The ``[learning]`` table of an experiment file (every key has a default)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    cycles: float = Field(
        5.0,
        gt=0,
        allow_inf_nan=False,
        description="training cycles of the trajectory after the approach",
    )
    noise: float = Field(
        0.0, ge=0, allow_inf_nan=False, description="σ of the white noise added to recorded lengths"
    )
    washout: int = Field(300, ge=0, description="steps dropped at the start of the training run")
    ridge: float = Field(
        0.0,
        ge=0,
        allow_inf_nan=False,
        description="ridge penalty; 0 = plain least squares (the paper)",
    )
    bias: bool = Field(False, description="fit a bias term b (the paper: none)")
    target: Literal["velocity", "corrective", "attractor"] = Field(
        "velocity",
        description="'velocity': v_pre (the paper); 'corrective': v_pre + "
        "gain·(θ_guided − θ), the guided velocity plus a pull back to the guided pose of the "
        "same time; 'attractor': v_pre(θ*) + gain·(θ* − θ) with θ* the nearest point of the "
        "guided cycle in joint space (a vector field that depends on the pose only)",
    )
    gain: float = Field(
        1.0, ge=0, allow_inf_nan=False, description="1/s, the pull of target = 'corrective'"
    )
    drive_noise: float = Field(
        0.0,
        ge=0,
        allow_inf_nan=False,
        description="rad, σ of the smooth deviations added to the "
        "training drive (teacher forcing noise; the arm leaves the path "
        "a little)",
    )
    drive_tau: float = Field(
        0.5, gt=0, allow_inf_nan=False, description="s, correlation time of the drive noise"
    )


@dataclass(frozen=True, eq=False)
class Fit:
    """A fitted readout and its fit quality.

    Attributes:
        weights: (2, springs); bias: (2,) (zeros without a bias term).
        nrmse: (2,) per actuator, on the rows used for the fit (noisy lengths):
            ``rms(L·w + b − v) / std(v)``.
        nrmse_clean: (2,) the same on the noise-free lengths.
        rows: number of rows used (after the washout).
    """

    weights: FloatArray
    bias: FloatArray
    nrmse: FloatArray
    nrmse_clean: FloatArray
    rows: int


def nrmse(y_true: ArrayLike, y_pred: ArrayLike) -> FloatArray:
    """Per-column RMSE normalised by the standard deviation of ``y_true``; (rows, k) → (k,)."""
    yt = np.asarray(y_true, dtype=np.float64)
    yp = np.asarray(y_pred, dtype=np.float64)
    return _normalised(np.sqrt(np.mean((yp - yt) ** 2, axis=0)), np.std(yt, axis=0))


def _normalised(err: FloatArray, sd: FloatArray) -> FloatArray:
    """err / sd per column; where sd = 0, inf for a nonzero error and 0 for none."""
    return np.where(sd > 0, err / np.where(sd > 0, sd, 1.0), np.where(err > 0, np.inf, 0.0))


class NonFiniteError(ValueError):
    """A least-squares problem with a non-finite number in it (:func:`least_squares`)."""


#: Largest condition number of the (column-scaled) regressors for which :func:`least_squares`
#: solves the normal equations; above it, the SVD solution of ``numpy.linalg.lstsq``.
NORMAL_COND_MAX = 1e7


def least_squares(
    X: NDArray[np.float64], y: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """``argmin |X·w − y|`` of X (rows, cols) and y (rows, k), both C-contiguous, as
    ``numpy.linalg.lstsq(X, y, rcond=None)`` gives it: (the solution (cols, k), and
    ``Σ_rows (X·w − y)²`` (k,) where the normal equations gave it, else None).

    For a well-conditioned X (condition number of the column-scaled X at most
    :data:`NORMAL_COND_MAX`) the normal equations of the column-scaled X with one step of
    iterative refinement, 3–5 times faster on a training run's 50,000 × 43 lengths and equal to
    the SVD solution to about 1e-12 relative (tests/test_control_units.py); otherwise (nearly
    dependent lengths) the SVD solution itself, whose cutoff then decides the weights. The
    normal equations read X three times: its Gram matrix (BLAS), then ``Xᵀy`` and the
    refinement's ``Xᵀ(y − X·w)`` (each one compiled pass, :mod:`lmorph.control.passes`); the
    refined residual's squares follow from the pass's: ``Σ(e − X·δ)² = Σe² − 2·δᵀXᵀe +
    δᵀ·XᵀX·δ`` for the refinement step δ.

    Raises:
        NonFiniteError: X has a non-finite entry (seen on its Gram matrix's diagonal, the sums
            of each column's squares, when rows >= cols: no pass of its own), or y has one.
    """
    from scipy.linalg import lapack

    from lmorph.control.passes import xt_residual, xt_y

    if not np.isfinite(y.sum()):
        raise NonFiniteError("y has a non-finite entry")
    if X.shape[0] >= X.shape[1]:
        gram = X.T @ X
        # a column with an inf or a nan has an inf or a nan among its squares, so in their sum
        if not np.all(np.isfinite(np.diag(gram))):
            raise NonFiniteError("X has a non-finite entry (or one beyond 1e154)")
        scale = np.sqrt(np.diag(gram))  # the column norms
        if np.all(scale > 0):
            scaled = gram / np.outer(scale, scale)  # the Gram matrix of the column-scaled X
            ev = np.linalg.eigvalsh(scaled)
            if ev[0] > 0 and ev[-1] / ev[0] <= NORMAL_COND_MAX**2:
                # LAPACK's Cholesky factor and solve (scipy's cho_factor and cho_solve call
                # the same two routines after checks these numbers need not: the same result)
                factor, info = lapack.dpotrf(scaled, lower=0, clean=0)
                if info == 0:  # else not positive definite after all: the SVD below
                    s = scale[:, None]
                    w = lapack.dpotrs(factor, xt_y(X, y) / s, lower=0)[0] / s
                    xe, sq = xt_residual(X, np.ascontiguousarray(w.T), y)
                    step = lapack.dpotrs(factor, xe / s, lower=0)[0] / s
                    w += step
                    sq = sq - 2.0 * np.sum(step * xe, axis=0)
                    sq = sq + np.sum(step * (gram @ step), axis=0)
                    return w, np.maximum(sq, 0.0)
    elif not np.isfinite(X.sum()):
        raise NonFiniteError("X has a non-finite entry")
    sol, *_ = np.linalg.lstsq(X, y, rcond=None)
    return np.asarray(sol), None


def fit_readout(
    lengths: ArrayLike,
    targets: ArrayLike,
    *,
    noise: float = 0.0,
    washout: int = 300,
    ridge: float = 0.0,
    bias: bool = False,
    rng: np.random.Generator | None = None,
) -> Fit:
    """Fit ``targets ≈ (lengths + noise)·Wᵀ + b`` after dropping ``washout`` rows.

    Args:
        lengths: (rows, springs) spring lengths, row i aligned with ``targets`` row i.
        targets: (rows, 2) the joint velocities to produce (rad/s).
        noise: σ of Gaussian white noise added to every length (needs ``rng`` when > 0).
        washout: leading rows dropped.

    Raises:
        SimulationError: too few springs or rows for a fit, or non-finite data.
    """
    L = np.asarray(lengths, dtype=np.float64)
    y = np.asarray(targets, dtype=np.float64)
    if L.ndim != 2 or y.ndim != 2 or L.shape[0] != y.shape[0]:
        raise ValueError(f"lengths {L.shape} and targets {y.shape} must be (rows, ·) alike")
    springs = L.shape[1]
    if springs < 1:
        raise SimulationError(
            "the network has no springs: a readout of spring lengths needs at least one"
        )
    L = np.ascontiguousarray(L[washout:])
    y = np.ascontiguousarray(y[washout:])
    cols = springs + int(bias)
    if L.shape[0] < cols:
        raise SimulationError(
            f"learning: {L.shape[0]} rows after the washout of {washout} steps for {cols} "
            "unknowns; train longer (learning.cycles) or shorten learning.washout"
        )
    not_finite = "learning: recorded lengths or targets are not finite"
    if ridge > 0 and not (np.isfinite(L.sum()) and np.isfinite(y.sum())):  # inf/nan propagate
        raise SimulationError(not_finite)  # (least squares finds them on its own way)
    if noise > 0:
        if rng is None:
            raise ValueError("noise > 0 needs an rng")
        # rng.normal(0, σ) draws 0 + σ·z of the same standard normals z; written into one
        # array, in place (the fill is faster than normal's per-element loop): the same noisy
        # lengths bit for bit (0 + σ·z differs from σ·z only at −0, which moves no length)
        Ln = rng.standard_normal(size=L.shape)
        np.multiply(Ln, noise, out=Ln)
        np.add(L, Ln, out=Ln)
    else:
        Ln = L
    # one BLAS thread: a multi-threaded BLAS sums in an order that depends on the thread count,
    # the last bits of the weights change with it, and the closed loop amplifies them; with one
    # thread `lmorph run`, a study's worker and any machine give the same weights
    with one_blas_thread():
        X = np.hstack([Ln, np.ones((Ln.shape[0], 1))]) if bias else Ln
        if ridge > 0:
            # centre for the bias so that it is not penalised
            if bias:
                mx, my = Ln.mean(axis=0), y.mean(axis=0)
                Xc, yc = Ln - mx, y - my
            else:
                Xc, yc = Ln, y
            A = Xc.T @ Xc + ridge * np.eye(springs)
            w = np.linalg.solve(A, Xc.T @ yc).T
            b = (my - w @ mx) if bias else np.zeros(y.shape[1])
            sq = None
        else:
            try:
                sol, sq = least_squares(X, y)  # (the noise is finite: so are L's entries)
            except NonFiniteError:
                raise SimulationError(not_finite) from None
            w = sol[:springs].T
            b = sol[springs] if bias else np.zeros(y.shape[1])
    from lmorph.control.passes import centred_sums, residual_sums

    w = np.ascontiguousarray(w)
    b = np.asarray(b, dtype=np.float64)
    rows = len(y)
    sd = np.sqrt(centred_sums(y) / rows)
    if sq is None:
        sq = residual_sums(Ln, w, b, y)
    err = _normalised(np.sqrt(sq / rows), sd)
    out = Fit(
        weights=w,
        bias=b,
        nrmse=err,
        nrmse_clean=(
            err.copy() if Ln is L else _normalised(np.sqrt(residual_sums(L, w, b, y) / rows), sd)
        ),
        rows=int(L.shape[0]),
    )
    for a in (out.weights, out.bias, out.nrmse, out.nrmse_clean):
        a.setflags(write=False)
    return out
