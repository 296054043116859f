"""The morphological-control experiment: training run, readout fit, exploitation, metrics.

Procedure (paper, sections 2.2, 2.3 and 3):

1. *Training*: from the arm's initial pose, approach the path start (if needed), then guide the
   arm along ``learning.cycles`` cycles, recording the spring lengths (one ``simulate`` call).
2. *Fit*: drop the approach and ``learning.washout`` steps, add white noise σ = ``learning.noise``
   to the lengths, solve ``L·w = v_pre`` per actuator by least squares (see
   :mod:`lmorph.control.readout`).
3. *Exploitation*, again from the initial pose with the network at rest (one ``simulate`` call):
   approach, ``exploitation.guided_cycles`` guided cycles, then at t = 0 the fade-over
   ``λ·v_pre + (1 − λ)·(W·l + b)`` over t1 = ``fade_cycles`` periods, then ``free_cycles``
   free-running cycles, with the blows of ``[[perturbation]]`` (times on the same clock: t = 0 at
   the start of the fade).
4. *Metrics* (:mod:`lmorph.control.metrics`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from lmorph import seeds
from lmorph.arm import ArmGeometry
from lmorph.control.fade import FadeKind, fade
from lmorph.control.guidance import Guidance, guidance
from lmorph.control.metrics import Blow, MetricOptions, control_metrics
from lmorph.control.readout import Fit, LearningSection, fit_readout
from lmorph.control.trajectory import Trajectory, TrajectorySection, make_trajectory
from lmorph.errors import ConfigError, SimulationError, TrajectoryError
from lmorph.network import Network

FloatArray = NDArray[np.float64]


class ExploitationSection(BaseModel):
    """The ``[exploitation]`` table of an experiment file (every key has a default)."""

    model_config = ConfigDict(extra="forbid")
    guided_cycles: float = Field(
        1.0, ge=0, allow_inf_nan=False, description="guided cycles before the fade (paper: one)"
    )
    fade: FadeKind = "linear"
    fade_cycles: float = Field(
        0.5, gt=0, allow_inf_nan=False, description="t1 in periods (paper: half a cycle)"
    )
    free_cycles: float = Field(
        5.0, gt=0, allow_inf_nan=False, description="free-running cycles after the fade"
    )
    sensor_noise: float = Field(
        0.0, ge=0, allow_inf_nan=False, description="σ of noise on the lengths the readout sees"
    )
    lost_threshold: float = Field(
        0.5, gt=0, description="shape RMSE per cycle / scale that counts as lost control"
    )
    stop_fraction: float = Field(
        0.2,
        ge=0,
        lt=1,
        description="travelled / expected path length below which the arm counts as stopped",
    )
    recovery_hold: float = Field(
        0.5,
        gt=0,
        description="cycles the error must stay in its pre-blow band to count as recovered",
    )
    recovery_limit: float = Field(
        1.5,
        gt=0,
        description="cycles within which every blow must recover for the run to count as a success",
    )


class PerturbationSection(BaseModel):
    """One ``[[perturbation]]`` table: a blow on masses (paper: 5 N along x on all masses)."""

    model_config = ConfigDict(extra="forbid")
    start: float = Field(
        15.0,
        ge=0,
        allow_inf_nan=False,
        description="s after the start of the fade (exploitation clock)",
    )
    duration: float = Field(0.5, gt=0, allow_inf_nan=False, description="s")
    force: tuple[float, float] = Field((5.0, 0.0), description="N on each mass")
    masses: list[int] | None = Field(None, description="mass indices; omitted = all free masses")


@dataclass(frozen=True, eq=False)
class ControlResult:
    """Everything a control run produced.

    Attributes:
        trajectory: the target path.
        training: the training run's Recording; train_guidance: its guided motion.
        fit: the fitted readout and its NRMSE; readout: the physics Readout.
        exploitation: the exploitation run's Recording (when it diverged, the recording up
            to the failure, from the SimulationError);
            time = ``exploitation.time − t_offset`` is the exploitation clock (t = 0 at the fade).
        guidance: the exploitation's guided motion; lam: (steps,) the fade table.
        target: (rows, 2) time-aligned target positions of the exploitation rows.
        metrics: the JSON-ready metrics (``training``, ``trajectory``, ``cycles``, ``blows``,
            ``lost_control``, ...).
    """

    trajectory: Trajectory
    training: Any
    train_guidance: Guidance
    fit: Fit
    readout: Any
    exploitation: Any
    guidance: Guidance
    lam: FloatArray
    t_offset: float
    time: FloatArray
    target: FloatArray
    metrics: dict[str, Any] = field(default_factory=dict)


def _drive_perturbation(
    n: int, dt: float, sigma: float, tau: float, rng: np.random.Generator
) -> FloatArray:
    """Smooth zero-mean angle deviations (n, 2), std ``sigma`` rad, correlation time ``tau`` s
    (white noise through two first-order low-pass filters), ramped in over ``tau``."""
    from scipy.signal import lfilter

    a = math.exp(-dt / tau)
    x = rng.normal(size=(n, 2))
    for _ in range(2):
        x = lfilter([1 - a], [1, -a], x, axis=0)
    sd = x[n // 4 :].std(axis=0) if n > 8 else np.ones(2)
    x = x / np.where(sd > 0, sd, 1.0) * sigma
    ramp = np.clip(np.arange(n) * dt / tau, 0.0, 1.0)
    return x * ramp[:, None]


def attractor_targets(
    arm: ArmGeometry, cycle: FloatArray, angles: FloatArray, gain: float, dt: float
) -> FloatArray:
    """Joint velocities (rows, 2) that follow the path and pull back onto it.

    ``cycle``: (m + 1, 2) rad, one guided cycle on the step grid; ``angles``: (rows, 2) rad,
    the poses. For each pose the nearest cycle point p* of the end effector p (task space)
    gives the effector velocity ``u = ṗ(p*) + gain·(p* − p)`` (ṗ: the cycle's forward-difference
    velocity), turned into joint velocities by the arm's Jacobian, ``J(θ)⁻¹·u`` (rad/s).
    On the cycle this is ``v_pre``; off it, a field that depends on the pose only.
    """
    from scipy.spatial import cKDTree

    from lmorph.arm import forward, jacobian

    pc = forward(arm, cycle)
    uc = np.diff(pc, axis=0) / dt
    pc = pc[:-1]
    p = forward(arm, angles)
    _, idx = cKDTree(pc).query(p)
    u = uc[idx] + gain * (pc[idx] - p)
    return np.linalg.solve(jacobian(arm, angles), u[..., None])[..., 0]


def run_control(
    network: Network,
    arm: ArmGeometry,
    trajectory: TrajectorySection | Trajectory,
    learning: LearningSection | None = None,
    exploitation: ExploitationSection | None = None,
    perturbations: Sequence[PerturbationSection] = (),
    physics: Any = None,
    seed: int | np.random.SeedSequence = 0,
    *,
    traj_options: TrajectorySection | None = None,
    record_positions: bool = False,
) -> ControlResult:
    """Learn a readout on ``network`` and let it drive the arm; see the module docstring.

    Args:
        trajectory: a ``[trajectory]`` section or a ready :class:`Trajectory` (then
            ``traj_options`` gives elbow, approach and singularity; default: the section defaults).
        physics: a ``lmorph.physics.PhysicsConfig`` (default: its defaults).
        seed: seeds the noise streams (training lengths, drive noise, run-time sensor noise).

    Raises:
        TrajectoryError: unreachable path or singularity; ConfigError: inconsistent timing;
        SimulationError: too few springs, or the *training* run diverged. A diverging
        exploitation run is reported as lost control, not raised.
    """
    from lmorph.physics import ForceWindow, PhysicsConfig, Readout, simulate

    cfg = PhysicsConfig() if physics is None else physics
    learning = LearningSection() if learning is None else learning
    exploitation = ExploitationSection() if exploitation is None else exploitation
    dt = float(cfg.dt)
    if isinstance(trajectory, Trajectory):
        traj, topt = trajectory, traj_options or TrajectorySection()
    else:
        traj, topt = make_trajectory(trajectory), trajectory
    T = traj.period
    if T < learning.washout * dt:
        raise ConfigError(
            f"trajectory.period = {T:g} s is shorter than learning.washout = {learning.washout} "
            f"steps ({learning.washout * dt:g} s)"
        )
    steps_per_cycle = round(T / dt)
    if steps_per_cycle < 4:
        raise ConfigError(f"trajectory.period = {T:g} s is under 4 steps of dt = {dt:g} s")
    if network.n_springs < 1:
        raise SimulationError("the network has no springs: nothing for a readout to read")
    s_sensor = seeds.sequence(seed, "control.sensor")
    kw = {"elbow": topt.elbow, "approach": topt.approach, "singularity": topt.singularity}

    # ---- 1. training run
    n_cyc = round(learning.cycles * steps_per_cycle)
    g0 = guidance(arm, traj, 1, dt, **kw)
    n_train = g0.approach_steps + n_cyc
    gt = guidance(arm, traj, n_train, dt, **kw)
    drive = gt.v_pre
    if learning.drive_noise > 0:
        dev = np.zeros((n_train + 1, 2))
        dev[gt.approach_steps :] = _drive_perturbation(
            n_cyc + 1,
            dt,
            learning.drive_noise,
            learning.drive_tau,
            seeds.generator(seed, "control.drive"),
        )
        drive = np.diff(gt.angles + dev, axis=0) / dt
    rec_t = simulate(network, n_train, config=cfg, v_pre=drive)
    start = gt.approach_steps
    L = rec_t.lengths[start:n_train]
    if learning.target == "corrective":
        off = gt.angles[start:n_train] - np.asarray(rec_t.angles)[start:n_train]
        y = gt.v_pre[start:] + learning.gain * off
    elif learning.target == "attractor":
        y = attractor_targets(
            arm,
            gt.angles[start : start + steps_per_cycle + 1],
            np.asarray(rec_t.angles)[start:n_train],
            learning.gain,
            dt,
        )
    else:
        y = gt.v_pre[start:]
    fit = fit_readout(
        L,
        y,
        noise=learning.noise,
        washout=learning.washout,
        ridge=learning.ridge,
        bias=learning.bias,
        rng=seeds.generator(seed, "control.noise"),
    )
    readout = Readout(weights=np.array(fit.weights), bias=np.array(fit.bias))

    # ---- 2. exploitation run
    n_guided = round(exploitation.guided_cycles * steps_per_cycle)
    n_after = round((exploitation.fade_cycles + exploitation.free_cycles) * steps_per_cycle)
    n_exp = g0.approach_steps + n_guided + n_after
    ge = guidance(arm, traj, n_exp, dt, **kw)
    i_fade = ge.approach_steps + n_guided
    t_offset = float(ge.time[i_fade])
    t1 = exploitation.fade_cycles * T
    lam = fade(ge.time[:-1] - t_offset, t1, exploitation.fade)
    lam.setflags(write=False)
    forces = [
        ForceWindow(
            start=p.start + t_offset,
            duration=p.duration,
            force=(float(p.force[0]), float(p.force[1])),
            masses=None if p.masses is None else tuple(p.masses),
        )
        for p in perturbations
    ]
    blows = [
        Blow(p.start, p.duration, (float(p.force[0]), float(p.force[1]))) for p in perturbations
    ]
    diverged = None
    sim_kw = {
        "config": cfg,
        "readout": readout,
        "forces": forces,
        "sensor_noise": exploitation.sensor_noise,
        "record_positions": record_positions,
    }
    try:
        rec_e = simulate(network, n_exp, v_pre=ge.v_pre, lam=lam, seed=s_sensor, **sim_kw)
    except SimulationError as exc:
        # the closed loop ran away: report it as lost control, measured on the recording up
        # to the failure that the error carries
        if exc.partial is None or exc.time is None:
            raise
        rec_e = exc.partial
        diverged = (exc.time - t_offset, str(exc))
    time = np.asarray(rec_e.time) - t_offset
    eff = np.asarray(rec_e.effector)
    path_t0 = float(ge.path_t0) - t_offset
    opts = MetricOptions(
        lost_threshold=exploitation.lost_threshold,
        stop_fraction=exploitation.stop_fraction,
        hold=exploitation.recovery_hold,
        success_recovery=exploitation.recovery_limit,
    )
    m = control_metrics(
        time, eff, traj, fade_time=t1, path_t0=path_t0, blows=blows, options=opts, diverged=diverged
    )
    if diverged is not None:
        m["success"] = False
    metrics = {
        "network": {"masses": network.n_masses, "springs": network.n_springs},
        "trajectory": m.pop("trajectory"),
        "schedule": {
            "guided_start": -exploitation.guided_cycles * T,
            "fade_time": t1,
            "fade": exploitation.fade,
            "end": float(n_exp * dt - t_offset),
            "approach_steps": int(ge.approach_steps),
            "dt": dt,
        },
        "training": {
            "nrmse": [float(v) for v in fit.nrmse],
            "nrmse_clean": [float(v) for v in fit.nrmse_clean],
            "rows": fit.rows,
            "noise": learning.noise,
            "ridge": learning.ridge,
            "bias": learning.bias,
            "washout": learning.washout,
            "target": learning.target,
        },
        **m,
    }
    target = traj.at_time(time, t0=path_t0)
    for a in (time, target):
        a.setflags(write=False)
    return ControlResult(
        trajectory=traj,
        training=rec_t,
        train_guidance=gt,
        fit=fit,
        readout=readout,
        exploitation=rec_e,
        guidance=ge,
        lam=lam,
        t_offset=t_offset,
        time=time,
        target=target,
        metrics=metrics,
    )


@dataclass(frozen=True)
class SweepResult:
    """Per-seed outcomes of :func:`sweep` and the success rate.

    Attributes:
        seeds: the seeds; rows: one summary dict per seed (``seed``, ``success``,
            ``lost_control``, ``free_rmse``, ``max_drift``, ``recoveries``, ``error`` when
            growing or training failed).
        success_rate: successes / seeds.
    """

    seeds: tuple[int, ...]
    rows: tuple[dict[str, Any], ...]
    success_rate: float


def summarize(seed: int, result: ControlResult | None, error: str | None = None) -> dict:
    """The one-line summary of one seed's run used by :func:`sweep`."""
    if result is None:
        return {"seed": seed, "success": False, "lost_control": True, "error": error}
    m = result.metrics
    return {
        "seed": seed,
        "success": bool(m["success"]),
        "lost_control": bool(m["lost_control"]),
        "reason": m["lost_control_reason"],
        "nrmse": m["training"]["nrmse"],
        "free_rmse": m["free_run"]["shape_error"]["rmse"],
        "free_rel_rmse": m["free_run"]["shape_error"]["rel_rmse"],
        "max_drift": m["free_run"]["max_drift"],
        "final_drift": m["free_run"]["final_drift"],
        "recoveries": [b["recovery_time"] for b in m["blows"]],
        "springs": m["network"]["springs"],
    }


def _one(args: tuple) -> dict:
    seed, make_network, kwargs = args
    from lmorph.errors import LmorphError

    try:
        net = make_network(seed)
        res = run_control(net, seed=seed, **kwargs)
    except LmorphError as exc:
        return summarize(seed, None, f"{type(exc).__name__}: {exc}")
    return summarize(seed, res)


def sweep(
    seeds: Iterable[int],
    make_network: Callable[[int], Network],
    *,
    executor: Executor | None = None,
    **run_kwargs: Any,
) -> SweepResult:
    """Run :func:`run_control` for each seed on ``make_network(seed)``; report the success rate.

    ``run_kwargs`` are :func:`run_control`'s (``arm``, ``trajectory``, ``learning``, ...).
    A seed whose network cannot be grown or trained counts as a failure (with its ``error``).
    With an ``executor`` (any ``concurrent.futures.Executor``) the seeds run in parallel;
    ``make_network`` must then be picklable.
    """
    seeds = tuple(int(s) for s in seeds)
    jobs = [(s, make_network, run_kwargs) for s in seeds]
    rows = list(executor.map(_one, jobs)) if executor is not None else [_one(j) for j in jobs]
    rate = sum(r["success"] for r in rows) / len(rows) if rows else 0.0
    return SweepResult(seeds=seeds, rows=tuple(rows), success_rate=rate)


def success_rate(
    seeds: Iterable[int], make_network: Callable[[int], Network], **run_kwargs: Any
) -> float:
    """Share of seeds whose run succeeds (see :func:`sweep`)."""
    return sweep(seeds, make_network, **run_kwargs).success_rate


__all__ = [
    "ControlResult",
    "ExploitationSection",
    "PerturbationSection",
    "SweepResult",
    "TrajectoryError",
    "attractor_targets",
    "run_control",
    "success_rate",
    "summarize",
    "sweep",
]
