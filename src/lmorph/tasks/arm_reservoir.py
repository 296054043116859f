"""Tasks ``arm_narma10`` and ``arm_volterra``: the reservoir benchmarks driven through the arm.

The input is the arm's own motion, not a force on chosen masses. The benchmark's input
sequence u_k and target y_k (:func:`lmorph.tasks.benchmarks.task_signals` on the signal clock
``speed·step``) are played one sample every ``step`` s of the arm's time: the shoulder's angle
is ``θ1(0) + amplitude·(u − u_0)/std(u)``, linear between samples, the elbow holds its start
angle, and the arm (kinematic: an ideal servo; dynamic: torque-limited motors) carries the
network with it. With the defaults the signal's sines (2.11, 3.73, 4.33 Hz of signal time)
turn at 0.21–0.43 Hz, NARMA-10's ten samples span 0.5 s and the Volterra filter's 0.2 s of
signal time 2 s. A length readout (centred, with a bias), sampled at the sample instants and
fitted on the training span, predicts y on the test span: the body must remember the arm's
motion and respond to it nonlinearly. The "no body" baseline is the same readout on u alone
(:func:`lmorph.tasks.benchmarks.no_body`; the angle is affine in u).

Fields: ``success`` (test NMSE below ``beat_ratio`` × the no-body NMSE and below ``threshold``),
``nmse``,
``train_nmse``, ``no_body_nmse``, ``error`` (why there is no score).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import Field

from lmorph.errors import SimulationError
from lmorph.tasks.registry import MetricSpec, TaskConfig, TaskContext, finite, register

if TYPE_CHECKING:
    from lmorph.config import Experiment
    from lmorph.network import Network


class ArmBenchmark(TaskConfig):
    """Schedule and drive of an arm-driven benchmark."""

    washout: float = Field(10.0, ge=0, le=3600, allow_inf_nan=False, description="s dropped")
    train: float = Field(60.0, gt=0, le=3600, allow_inf_nan=False, description="s fitted")
    test: float = Field(20.0, gt=0, le=3600, allow_inf_nan=False, description="s scored")
    step: float = Field(0.05, gt=0, le=10, allow_inf_nan=False, description="s per sample")
    speed: float = Field(
        0.1, gt=0, le=10, allow_inf_nan=False, description="signal time per arm time"
    )
    amplitude: float = Field(
        0.05, gt=0, le=1.0, allow_inf_nan=False, description="rad, std of the joint's angle"
    )
    joint: Literal["shoulder", "elbow"] = Field("shoulder", description="the driven joint")
    beat_ratio: float = Field(
        0.9, gt=0, le=1, allow_inf_nan=False, description="success: NMSE < ratio × no body"
    )
    threshold: float | None = Field(
        None,
        gt=0,
        allow_inf_nan=False,
        description="success also needs test NMSE below this (default: the task's, "
        "NARMA-10 0.2, Volterra 0.5)",
    )

    def samples(self) -> tuple[int, int, int]:
        """(washout, train, test) in samples."""
        return (
            round(self.washout / self.step),
            round(self.train / self.step),
            round(self.test / self.step),
        )


def drive(
    signal: np.ndarray, start: float, amplitude: float, every: int, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """(angles (steps + 1,), velocities (steps,)) of a joint following ``signal`` (samples,)
    one sample every ``every`` steps of ``dt``: angle at step k·every is ``start +
    amplitude·(signal[k] − signal[0])/std(signal)``, linear in between, steps = (samples − 1)·
    every; velocity i = (angle i+1 − angle i)/dt, so that a kinematic arm is at angle i at
    row i."""
    sig = np.asarray(signal, dtype=np.float64)
    sd = float(np.std(sig))
    knots = start + amplitude * (sig - sig[0]) / (sd if sd > 0 else 1.0)
    steps = (sig.shape[0] - 1) * every
    angle = np.interp(np.arange(steps + 1) / every, np.arange(sig.shape[0]), knots)
    return angle, np.diff(angle) / dt


#: The default success thresholds (test NMSE), set on small samples so that the bodies of
#: docs/tasks.md are neither all at 0 nor all at 1.
THRESHOLDS = {"narma10": 0.2, "volterra": 0.5}


def _run(name: str) -> Any:
    def run(
        network: Network,
        experiment: Experiment,
        seed: int,
        config: ArmBenchmark,
        context: TaskContext,
    ) -> dict[str, Any]:
        from lmorph.physics import simulate, thread_buffers
        from lmorph.tasks.benchmarks import Schedule, fit_readouts, no_body, task_signals

        physics = experiment.physics
        dt = float(physics.dt)
        every = max(1, round(config.step / dt))
        sched = Schedule(*config.samples())
        signal_dt = config.speed * config.step
        inp, target = task_signals(name, sched.steps, signal_dt)
        if network.arm is None:
            return _failed("the network has no arm to drive")
        j = 0 if config.joint == "shoulder" else 1
        start = math.radians(float(network.arm.angles_deg[j]))
        _, vel = drive(np.asarray(inp), start, config.amplitude, every, dt)
        v_pre = np.zeros((vel.shape[0], 2))
        v_pre[:, j] = vel
        try:
            rec = simulate(
                network,
                vel.shape[0],
                config=physics,
                v_pre=v_pre,
                buffers=thread_buffers("reservoir"),
            )
        except SimulationError as exc:
            return _failed(str(exc))
        lengths = np.asarray(rec.lengths)[::every][: sched.steps]
        score = fit_readouts(lengths, target, *sched.spans, readout="centred", noise=())
        base = no_body(name, sched, signal_dt, "centred")
        nmse = finite(score.nmse)
        limit = THRESHOLDS[name] if config.threshold is None else config.threshold
        return {
            "success": nmse is not None and nmse < min(limit, config.beat_ratio * base),
            "nmse": nmse,
            "train_nmse": finite(score.train_nmse),
            "no_body_nmse": finite(base),
            "error": None,
        }

    return run


def _failed(reason: str) -> dict[str, Any]:
    return {
        "success": False,
        "nmse": None,
        "train_nmse": None,
        "no_body_nmse": None,
        "error": reason,
    }


def _steps(config: ArmBenchmark, experiment: Experiment) -> int:
    every = max(1, round(config.step / float(experiment.physics.dt)))
    return (sum(config.samples()) - 1) * every


for _name, _label in (("narma10", "NARMA-10"), ("volterra", "Volterra")):
    register(
        f"arm_{_name}",
        description=f"{_label} of the arm's own shoulder motion, read from the spring "
        "lengths: the body's memory and nonlinearity",
        config=ArmBenchmark,
        run=_run(_name),
        metrics=(
            MetricSpec(
                "success", f"{_label} NMSE below the threshold and the no-body's", "rate", "max"
            ),
            MetricSpec("nmse", f"{_label} test NMSE", "error", "min"),
            MetricSpec("train_nmse", f"{_label} train NMSE", "error", "min", False),
        ),
        failed=_failed,
        steps=_steps,
    )
