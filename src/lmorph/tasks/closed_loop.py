"""Task ``closed_loop``: the paper's experiment on a network — learn a readout of the spring
lengths along the path, fade control over to it, run freely, recover from blows.

Its config overrides the experiment's tables that do not change the network (the network is
grown once per seed and shared by every task): ``trajectory``, ``learning``, ``exploitation``,
``physics`` and the blows ``perturbation``; a ``[tasks.NAME]`` table of a study gives them, e.g.
``trajectory = {kind = "figure-eight", radii = [4.0, 2.5]}`` or ``physics = {arm = "dynamic",
torque_limit = 40.0}``. A trajectory of another kind keeps only the base path's period, elbow,
approach and singularity.

With ``physics.arm = "dynamic"`` the row also carries the motors' mechanical work and peak
torque over the exploitation run (:func:`motor_load`), so that a body that loads its arm
shows it; ``physics.torque_limit`` caps each motor's torque (docs/tasks.md).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from lmorph.control.metrics import Jsonable
from lmorph.errors import LmorphError
from lmorph.tasks.registry import MetricSpec, TaskConfig, TaskContext, finite, register

if TYPE_CHECKING:
    from lmorph.config import Experiment
    from lmorph.control import ControlResult
    from lmorph.network import Network

#: The common keys of every trajectory kind, kept when a task changes the path's kind.
_COMMON_TRAJECTORY_KEYS = ("period", "elbow", "approach", "singularity")


class ControlTask(TaskConfig):
    """Overrides of the experiment's control tables (merged key by key over the study's
    experiment; ``perturbation`` replaces the blows whole)."""

    trajectory: dict[str, Any] | None = Field(None, description="[trajectory] keys")
    learning: dict[str, Any] | None = Field(None, description="[learning] keys")
    exploitation: dict[str, Any] | None = Field(None, description="[exploitation] keys")
    physics: dict[str, Any] | None = Field(None, description="[physics] keys")
    perturbation: tuple[dict[str, Any], ...] | None = Field(
        None, description="the blows ([[perturbation]] tables), replacing the experiment's"
    )

    def overrides(self) -> dict[str, Any]:
        """The experiment tables this config changes (JSON-ready; a subclass's own keys are
        not experiment tables)."""
        return self.model_dump(
            mode="json", exclude_none=True, include=set(ControlTask.model_fields)
        )


def task_table(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """The raw experiment table of a task: ``overrides`` over ``base`` (a trajectory of
    another kind replaces the base path, keeping its common keys)."""
    from lmorph.config import merge

    if not overrides:
        return base
    top = dict(overrides)
    out = dict(base)
    traj = top.get("trajectory")
    old = base.get("trajectory") or {}
    if isinstance(traj, dict) and traj.get("kind", old.get("kind", "circle")) != old.get(
        "kind", "circle"
    ):
        out["trajectory"] = {k: old[k] for k in _COMMON_TRAJECTORY_KEYS if k in old}
    return merge(out, top)


@lru_cache(maxsize=64)
def _task_experiment(base_json: str, overrides_json: str, source: str) -> Experiment:
    """The validated experiment of :func:`task_table` of JSON texts (sorted keys), made once
    per (base table, overrides) in a process: a suite's task experiments are then copies with
    each network's seed, not validated again for every network."""
    from lmorph.config import canonical_experiment

    return canonical_experiment(
        task_table(json.loads(base_json), json.loads(overrides_json)), source
    )


def task_experiment(experiment: Experiment, config: ControlTask) -> Experiment:
    """``experiment`` with ``config``'s overrides (the same object when there are none)."""
    over = config.overrides()
    if not over:
        return experiment
    made = _task_experiment(
        experiment.seedless_json(), json.dumps(over, sort_keys=True), experiment.source
    )
    return made.with_seed(experiment.config.seed)


@dataclass(frozen=True)
class ClosedLoop(Jsonable):
    """The closed-loop control result of one network (the paper's experiment).

    ``trained`` is False when the network could not be trained (no network, a training run
    that diverged, an unreachable trajectory: ``stage`` and ``closed_loop_error`` say which);
    ``success``: held control and every blow recovered in time; ``held_control``: never lost
    control; ``train_nrmse``: mean training NRMSE; ``free_rel_rmse``: free-run shape RMSE /
    scale; ``max_drift``; ``worst_recovery`` (s; None when a blow never recovered);
    ``recovery_times`` per blow. Diagnostics (:mod:`lmorph.control.diagnostics`, None when
    untrained): ``pose_sensitivity`` (‖∂L/∂θ1‖, ‖∂L/∂θ2‖), ``readout_norm`` ‖W‖,
    ``blow_gain``, ``field_divergence``.
    """

    trained: bool
    success: bool
    held_control: bool
    lost_control_reason: str | None
    closed_loop_error: str | None
    train_nrmse: float | None
    free_rel_rmse: float | None
    max_drift: float | None
    worst_recovery: float | None
    recovery_times: tuple[float | None, ...] | None
    pose_sensitivity: tuple[float | None, float | None] | None = None
    readout_norm: float | None = None
    blow_gain: float | None = None
    field_divergence: float | None = None

    @classmethod
    def failed(cls, stage: str, error: str | None) -> ClosedLoop:
        """A network that never reached the closed loop (``stage``: what failed)."""
        return cls(
            trained=False,
            success=False,
            held_control=False,
            lost_control_reason=stage,
            closed_loop_error=error,
            train_nrmse=None,
            free_rel_rmse=None,
            max_drift=None,
            worst_recovery=None,
            recovery_times=None,
        )


def motor_load(
    torque: NDArray[np.float64], omega: NDArray[np.float64], dt: float
) -> tuple[float, float]:
    """(mechanical work, peak torque) of the two motors over a recording.

    ``torque``: (rows, 2) N·length, row i the torque applied during the step after row i (the
    last row's is not applied); ``omega``: (rows, 2) rad/s. Work ``Σ_i Σ_j |τ_ij·ω_i+1,j|·dt``
    (N·length; a motor pays for braking as for driving) with the velocity at the step's end,
    as the semi-implicit integrator books the motors' work (docs/physics.md); peak
    ``max |τ_ij|`` over the applied rows.
    """
    t = np.asarray(torque, dtype=np.float64)[:-1]
    w = np.asarray(omega, dtype=np.float64)[1:]
    if t.shape[0] < 1:
        return 0.0, 0.0
    return float(np.abs(t * w).sum() * dt), float(np.abs(t).max())


def control_run(
    network: Network, experiment: Experiment, context: TaskContext
) -> ControlResult | ClosedLoop:
    """The experiment's control run on ``network`` (shared by the tasks of an evaluation that
    run the same experiment), or the :class:`ClosedLoop` failure that stopped it."""
    from lmorph.control import run_control
    from lmorph.physics import thread_buffers

    def make() -> ControlResult | ClosedLoop:
        try:
            trajectory = experiment.trajectory()
        except LmorphError as exc:
            return ClosedLoop.failed("trajectory failed", str(exc))
        try:
            return run_control(
                network,
                experiment.control,
                experiment.physics,
                experiment.config.seed,
                trajectory=trajectory,
                # reused memory: only numbers leave the evaluation
                buffers=thread_buffers("closed_loop"),
            )
        except LmorphError as exc:
            return ClosedLoop.failed("training failed", str(exc))

    key = ("control", experiment.seedless_json(), experiment.config.seed)
    return context.shared(key, make, exclusive=True)


def closed_loop_result(
    network: Network, experiment: Experiment, context: TaskContext | None = None
) -> ClosedLoop:
    """The :class:`ClosedLoop` of the experiment's control run on ``network`` (the
    experiment's seed seeds its noise), with the run's diagnostics."""
    from lmorph.control.diagnostics import control_diagnostics

    res = control_run(network, experiment, TaskContext() if context is None else context)
    if isinstance(res, ClosedLoop):
        return res
    m = res.metrics
    track = m.tracking
    rec = tuple(b.recovery_time for b in track.blows)
    d = control_diagnostics(network, res, experiment.control, experiment.physics)
    return ClosedLoop(
        trained=True,
        success=track.success,
        held_control=not track.lost_control,
        lost_control_reason=track.lost_control_reason,
        closed_loop_error=None,
        train_nrmse=finite(sum(m.training.nrmse) / 2),
        free_rel_rmse=finite(track.free_run.shape_error.rel_rmse),
        max_drift=finite(track.free_run.max_drift),
        worst_recovery=finite(track.worst_recovery),
        recovery_times=tuple(finite(r) for r in rec),
        pose_sensitivity=None
        if d.pose_sensitivity is None
        else (finite(d.pose_sensitivity[0]), finite(d.pose_sensitivity[1])),
        readout_norm=finite(d.readout_norm),
        blow_gain=finite(d.blow_gain),
        field_divergence=finite(d.field_divergence),
    )


def run(
    network: Network,
    experiment: Experiment,
    seed: int,
    config: ControlTask,
    context: TaskContext,
) -> dict[str, Any]:
    """The task's row fields: the :class:`ClosedLoop` fields and, on a dynamic arm,
    ``motor_work`` and ``peak_torque`` (:func:`motor_load` of the exploitation run)."""
    exp = task_experiment(experiment, config)
    out = closed_loop_result(network, exp, context).to_json()
    if exp.physics.arm == "dynamic":
        res = control_run(network, exp, context)  # shared: made above
        work = peak = None
        torque = None if isinstance(res, ClosedLoop) else res.exploitation.torque
        if not isinstance(res, ClosedLoop) and torque is not None:
            work, peak = motor_load(torque, res.exploitation.omega, float(exp.physics.dt))
        out["motor_work"] = finite(work)
        out["peak_torque"] = finite(peak)
    return out


def _pose(j: int) -> Any:
    def derive(row: Any) -> float | None:
        pair = row.get("pose_sensitivity")
        if not isinstance(pair, list | tuple) or len(pair) != 2 or None in pair:
            return None
        return float(min(pair)) if j == 0 else float(pair[j - 1])

    return derive


#: The closed-loop metrics (the statistics of every task that runs a closed loop).
CONTROL_METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("success", "success (held control, every blow recovered)", "rate", "max"),
    MetricSpec("held_control", "held control (never lost)", "rate", "max"),
    MetricSpec("trained", "trained (training run stable)", "rate", "max"),
    MetricSpec("free_rel_rmse", "free-run shape RMSE / radius", "error", "min"),
    MetricSpec("max_drift", "largest cycle drift", "error", "min"),
    MetricSpec("worst_recovery", "slowest blow recovery, s", "time", "min"),
    MetricSpec("train_nrmse", "training NRMSE", "error", "min"),
)

#: Described (median, quartiles), not tested: the diagnostics and the motors' load.
CONTROL_DESCRIBED: tuple[MetricSpec, ...] = (
    MetricSpec(
        "pose_sensitivity_1",
        "pose sensitivity ‖∂L/∂θ1‖",
        "norm",
        "max",
        False,
        _pose(1),
        ("pose_sensitivity", 0),
    ),
    MetricSpec(
        "pose_sensitivity_2",
        "pose sensitivity ‖∂L/∂θ2‖",
        "norm",
        "max",
        False,
        _pose(2),
        ("pose_sensitivity", 1),
    ),
    MetricSpec("readout_norm", "readout norm ‖W‖", "norm", "min", False),
    MetricSpec("blow_gain", "blow gain max|W·ΔL| / rms(v_pre)", "score", "min", False),
    MetricSpec("field_divergence", "learned-field divergence, 1/s", "score", "min", False),
    MetricSpec("motor_work", "motors' mechanical work (dynamic arm)", "energy", "min", False),
    MetricSpec("peak_torque", "motors' peak torque (dynamic arm)", "torque", "min", False),
)

#: Diagnostics related to success in the summary, with the bin edges of their success rates;
#: ``pose_sensitivity_min`` is the smaller of a row's two sensitivities.
DIAGNOSTIC_BINS: dict[str, tuple[float, ...]] = {
    "blow_gain": (0.25, 0.5, 1.0, 2.0),
    "field_divergence": (-0.1, 0.0, 0.1, 0.2),
    "pose_sensitivity_min": (1.0, 2.0, 4.0, 8.0),
    "readout_norm": (2.0, 4.0, 8.0, 16.0),
}


def _failed(reason: str) -> dict[str, Any]:
    return ClosedLoop.failed(reason, None).to_json()


def shares(config: ControlTask) -> str:
    """The control run's key: instances with the same experiment overrides share it."""
    return "control:" + json.dumps(config.overrides(), sort_keys=True)


def check(config: ControlTask, table: dict[str, Any], where: str) -> None:
    """Validate the task's experiment (``config`` over a study's experiment ``table``)."""
    from lmorph.config import build_experiment

    over = config.overrides()
    if over:
        build_experiment(task_table(table, over), where)


register(
    "closed_loop",
    description="the paper's experiment: learn a length readout along the path, hand control "
    "to it, run freely, recover from blows",
    config=ControlTask,
    run=run,
    metrics=CONTROL_METRICS + CONTROL_DESCRIBED,
    failed=_failed,
    row_order=0,
    diagnostic_bins=DIAGNOSTIC_BINS,
    derived={"pose_sensitivity_min": _pose(0)},
    check=check,
    shares=shares,
)
