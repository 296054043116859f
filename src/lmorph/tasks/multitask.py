"""Task ``multitask``: one body, two readouts of the same spring lengths at once.

The closed loop of ``closed_loop`` (the same config: the path, blows, physics) drives the arm;
at the same time a second linear readout of the same lengths emulates NARMA-10 of the
shoulder's angle. NARMA-10 runs on a coarser clock (``step`` s, default 0.1: ten steps are one
second of the arm's motion) on ``u = 0.25·(θ1 − lo)/(hi − lo)`` clipped to [0, 0.25] (lo, hi:
the shoulder's range in the training run; NARMA-10 has no fixed point for a constant input
above ≈ 0.31, and the angle changes slowly), its output held between steps. The second
readout (centred, with a bias) is fitted on the training run after the washout and scored, as
test NMSE, on the exploitation's rows under full network control (λ = 0), against NARMA-10 of
the angle the arm actually took there; both at the NARMA clock's samples. The control run is
the one ``closed_loop`` makes with the same experiment (shared within an evaluation: made
once).

Fields: ``success`` (control succeeded and ``narma_nmse`` < ``threshold``),
``control_success``, ``free_rel_rmse``, ``narma_nmse``, ``narma_train_nmse``,
``narma_no_body_nmse`` (the same readout on the shoulder angle alone).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from lmorph.tasks.closed_loop import (
    ClosedLoop,
    ControlTask,
    check,
    closed_loop_result,
    control_run,
    shares,
    task_experiment,
)
from lmorph.tasks.registry import MetricSpec, TaskContext, finite, register

if TYPE_CHECKING:
    from lmorph.config import Experiment
    from lmorph.network import Network


class Multitask(ControlTask):
    """The closed loop's overrides, and the second readout's clock and threshold."""

    step: float = Field(0.1, gt=0, le=10, allow_inf_nan=False, description="s per NARMA step")
    threshold: float = Field(
        0.15, gt=0, allow_inf_nan=False, description="success: NARMA-10 test NMSE below this"
    )


def narma_of_angle(angle: NDArray[np.float64], lo: float, hi: float, every: int) -> np.ndarray:
    """NARMA-10 of a joint angle (rows,) on a clock of ``every`` rows, held: (rows,)."""
    from lmorph.tasks.benchmarks import narma10

    u = 0.25 * (np.asarray(angle, dtype=np.float64) - lo) / (hi - lo if hi > lo else 1.0)
    coarse = narma10(np.clip(u[::every], 0.0, 0.25))
    return np.repeat(coarse, every)[: u.shape[0]]


def _fields(
    loop: ClosedLoop, narma: tuple[float | None, float | None, float | None], t: float
) -> dict[str, Any]:
    nmse, train, base = narma
    return {
        "success": bool(loop.success and nmse is not None and nmse < t),
        "control_success": loop.success,
        "free_rel_rmse": loop.free_rel_rmse,
        "narma_nmse": nmse,
        "narma_train_nmse": train,
        "narma_no_body_nmse": base,
    }


def run(
    network: Network,
    experiment: Experiment,
    seed: int,
    config: Multitask,
    context: TaskContext,
) -> dict[str, Any]:
    from lmorph.tasks.benchmarks import fit_readouts

    exp = task_experiment(experiment, config)
    loop = closed_loop_result(network, exp, context)
    res = control_run(network, exp, context)  # shared with the line above
    if isinstance(res, ClosedLoop):
        return _fields(loop, (None, None, None), config.threshold)
    dt = float(exp.physics.dt)
    every = max(1, round(config.step / dt))
    tr = res.training
    rows = tr.lengths.shape[0] - 1
    first = min(res.train_guidance.approach_steps + exp.control.learning.washout, rows)
    ang_t = np.asarray(tr.angles)[first:rows, 0]
    ex = res.exploitation
    n_ex = min(ex.lengths.shape[0] - 1, res.lam.shape[0])
    free = np.flatnonzero(res.lam[:n_ex] == 0.0)
    if ang_t.size < 10 * every or free.size < 10 * every:
        return _fields(loop, (None, None, None), config.threshold)
    free = np.arange(free[0], n_ex)  # from the hand-over on (λ stays 0)
    lo, hi = float(ang_t.min()), float(ang_t.max())
    # the readouts are fitted and scored at the NARMA clock's samples (the target is held
    # between them): rows first, first + every, ...
    y_t = narma_of_angle(ang_t, lo, hi, every)[::every]
    ang_e = np.asarray(ex.angles)[free, 0]
    y_e = narma_of_angle(ang_e, lo, hi, every)[::every]
    x = np.vstack([np.asarray(tr.lengths)[first:rows:every], np.asarray(ex.lengths)[free[::every]]])
    y = np.concatenate([y_t, y_e])
    train, test = slice(0, y_t.size), slice(y_t.size, y.size)
    score = fit_readouts(x, y, train, test, readout="centred", noise=())
    angle = np.concatenate([ang_t[::every], ang_e[::every]])[:, None]
    base = fit_readouts(angle, y, train, test, readout="centred", noise=())
    return _fields(
        loop,
        (finite(score.nmse), finite(score.train_nmse), finite(base.nmse)),
        config.threshold,
    )


def _failed(reason: str) -> dict[str, Any]:
    return _fields(ClosedLoop.failed(reason, None), (None, None, None), 1.0)


register(
    "multitask",
    description="one body, two readouts at once: drive the arm along its path and emulate "
    "NARMA-10 of the shoulder's angle from the same spring lengths",
    config=Multitask,
    run=run,
    metrics=(
        MetricSpec("success", "control succeeded and NARMA-10 NMSE < threshold", "rate", "max"),
        MetricSpec("control_success", "closed-loop success", "rate", "max"),
        MetricSpec("narma_nmse", "NARMA-10 of the shoulder angle, test NMSE", "error", "min"),
        MetricSpec("free_rel_rmse", "free-run shape RMSE / radius", "error", "min", False),
        MetricSpec(
            "narma_no_body_nmse", "NARMA-10 from the angle alone, test NMSE", "error", "min", False
        ),
    ),
    failed=_failed,
    check=check,
    shares=shares,
)
