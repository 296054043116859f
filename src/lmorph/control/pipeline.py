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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from lmorph import seeds
from lmorph.arm import ArmGeometry
from lmorph.control.fade import FadeKind, fade_series
from lmorph.control.guidance import Guidance, guidance_memo
from lmorph.control.metrics import Blow, Jsonable, MetricOptions, Tracking, control_metrics
from lmorph.control.readout import Fit, LearningSection, fit_readout
from lmorph.control.trajectory import Trajectory, TrajectorySection, make_trajectory
from lmorph.errors import ConfigError, SimulationError, TrajectoryError
from lmorph.network import Network
from lmorph.seeds import Seed

if TYPE_CHECKING:
    from lmorph.physics import PhysicsConfig, Readout, Recording, RecordingBuffers

FloatArray = NDArray[np.float64]


class ExploitationSection(BaseModel):
    """The ``[exploitation]`` table of an experiment file (every key has a default)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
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

    model_config = ConfigDict(extra="forbid", frozen=True)
    start: float = Field(
        15.0,
        ge=0,
        allow_inf_nan=False,
        description="s after the start of the fade (exploitation clock)",
    )
    duration: float = Field(0.5, gt=0, allow_inf_nan=False, description="s")
    force: tuple[float, float] = Field((5.0, 0.0), description="N on each mass")
    masses: list[int] | None = Field(None, description="mass indices; omitted = all free masses")


#: The paper's two blows (Fig. 3): 5 N along x on every free mass for 0.5 s, 15 s and 35 s after
#: the start of the fade; the default ``[[perturbation]]`` list.
PAPER_BLOWS: tuple[PerturbationSection, ...] = (
    PerturbationSection(start=15.0),
    PerturbationSection(start=35.0),
)


class ControlConfig(BaseModel):
    """The control experiment: the ``[trajectory]``, ``[learning]``, ``[exploitation]`` and
    ``[[perturbation]]`` tables of an experiment file. Defaults are the paper's experiment."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    trajectory: TrajectorySection = TrajectorySection()
    learning: LearningSection = LearningSection()
    exploitation: ExploitationSection = ExploitationSection()
    perturbation: tuple[PerturbationSection, ...] = PAPER_BLOWS


@dataclass(frozen=True)
class NetworkSize(Jsonable):
    """Masses and springs of the network that was run."""

    masses: int
    springs: int


@dataclass(frozen=True)
class ScheduleInfo(Jsonable):
    """The exploitation run's clock: guided start (s, < 0), fade time t1 (s), fade kind, end (s),
    the approach's steps and dt (s)."""

    guided_start: float
    fade_time: float
    fade: str
    end: float
    approach_steps: int
    dt: float


@dataclass(frozen=True)
class TrainingMetrics(Jsonable):
    """The readout fit: NRMSE per actuator on the fitted (noisy) and on the clean lengths, rows
    used, and the learning settings that made it."""

    nrmse: tuple[float, float]
    nrmse_clean: tuple[float, float]
    rows: int
    noise: float
    ridge: float
    bias: bool
    washout: int
    target: str


@dataclass(frozen=True)
class ControlMetrics:
    """Everything measured of a control run; :meth:`to_json` is ``metrics.json`` without the
    seed (docs/experiment.md)."""

    network: NetworkSize
    schedule: ScheduleInfo
    training: TrainingMetrics
    tracking: Tracking

    @property
    def success(self) -> bool:
        return self.tracking.success

    @property
    def lost_control(self) -> bool:
        return self.tracking.lost_control

    @property
    def held_control(self) -> bool:
        """The free run never lost control (``not lost_control``; a study row's
        ``held_control``)."""
        return not self.tracking.lost_control

    def to_json(self) -> dict[str, Any]:
        track = self.tracking.to_json()
        return {
            "network": self.network.to_json(),
            "trajectory": track.pop("trajectory"),
            "schedule": self.schedule.to_json(),
            "training": self.training.to_json(),
            **track,
        }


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
        shape_error: (rows,) distance of the effector to the path (the metrics' shape error).
        metrics: the :class:`ControlMetrics`.
    """

    trajectory: Trajectory
    training: Recording
    train_guidance: Guidance
    fit: Fit
    readout: Readout
    exploitation: Recording
    guidance: Guidance
    lam: FloatArray
    t_offset: float
    time: FloatArray
    target: FloatArray
    shape_error: FloatArray
    metrics: ControlMetrics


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


def run_size(control: ControlConfig, dt: float, substeps: int = 1) -> dict[str, tuple[int, str]]:
    """Upper bounds of the steps of a control run's two simulations, before anything is made:
    ``{"training": (steps, why), "exploitation": (steps, why)}`` (the approach counted in full;
    ``why`` names the keys that decide it)."""
    t, lr, ex = control.trajectory, control.learning, control.exploitation
    spc = t.period / dt
    app = t.approach / dt
    common = f"trajectory.period = {t.period:g} s at physics.dt = {dt:g} s"
    return {
        "training": (
            math.ceil(app + lr.cycles * spc),
            f"learning.cycles = {lr.cycles:g} of {common}",
        ),
        "exploitation": (
            math.ceil(app + (ex.guided_cycles + ex.fade_cycles + ex.free_cycles) * spc),
            f"exploitation.guided_cycles + fade_cycles + free_cycles = "
            f"{ex.guided_cycles + ex.fade_cycles + ex.free_cycles:g} of {common}",
        ),
    }


def check_run_size(
    control: ControlConfig,
    dt: float,
    substeps: int = 1,
    *,
    springs: int | None = None,
    masses: int = 0,
    record_positions: bool = False,
) -> None:
    """Refuse a control run over :data:`lmorph.limits.MAX_STEPS` steps or
    ``MAX_TOTAL_SUBSTEPS`` substeps per simulation, or (``springs`` given) one whose
    recordings, tables and fit would need more than :func:`lmorph.limits.max_memory`.

    Raises:
        LimitError: naming the keys that decide the size.
    """
    from lmorph import limits

    sizes = run_size(control, dt, substeps)
    for name, (steps, why) in sizes.items():
        limits.check_count(steps, limits.MAX_STEPS, f"the {name} run ({why}): steps", "MAX_STEPS")
        limits.check_count(
            steps * substeps,
            limits.MAX_TOTAL_SUBSTEPS,
            f"the {name} run ({why}, physics.substeps = {substeps}): integration substeps",
            "MAX_TOTAL_SUBSTEPS",
        )
    if springs is not None:
        n_train, n_exp = sizes["training"][0], sizes["exploitation"][0]
        # lengths recorded, noisy copies and the fit (training); lengths and commands, the
        # guided tables, target and metrics (exploitation); positions for the animation
        per_exp = 2 * springs + 40 + (2 * masses if record_positions else 0)
        need = 8.0 * (n_train * (3 * springs + 40) + n_exp * per_exp)
        limits.check_memory(
            need,
            f"the control run ({n_train:,} training and {n_exp:,} exploitation steps of "
            f"{springs} springs)",
        )


#: (arm, path key, elbow, singularity) of the paths :func:`check_control` found reachable
_REACHABLE: set[tuple[Any, ...]] = set()

#: The smallest path lmorph follows: its scale (RMS distance from its centroid), length units.
MIN_PATH_SCALE = 1e-6


def check_control(control: ControlConfig, dt: float, arm: ArmGeometry, traj: Trajectory) -> None:
    """The checks of a control run that follow from the files alone, the same for ``lmorph
    run``, a study's rows and an evolution's evaluations (each calls this when it reads its
    file, :func:`lmorph.config.build_experiment`, and :func:`run_control` again):
    the washout fits a cycle, a cycle has at least 4 steps, the path has a size, every point
    of one cycle is reachable away from the singularities, every blow ends before the run
    does.

    Raises:
        ConfigError, TrajectoryError: naming the keys.
    """
    from lmorph.control.guidance import path_angles

    learning, exploitation = control.learning, control.exploitation
    T = traj.period
    if T < learning.washout * dt:
        raise ConfigError(
            f"trajectory.period = {T:g} s is shorter than learning.washout = {learning.washout} "
            f"steps ({learning.washout * dt:g} s at physics.dt = {dt:g} s): lower physics.dt "
            "or learning.washout"
        )
    if round(T / dt) < 4:
        raise ConfigError(f"trajectory.period = {T:g} s is under 4 steps of physics.dt = {dt:g} s")
    if not traj.scale > MIN_PATH_SCALE:
        raise TrajectoryError(
            f"trajectory ({traj.kind}): the path's size (RMS distance from its centre) is "
            f"{traj.scale:.3g}, under {MIN_PATH_SCALE:g} length units: nothing to follow"
        )
    t = control.trajectory
    key = (arm, traj.key, t.elbow, float(t.singularity))
    if key not in _REACHABLE:  # every run of a study checks the same few paths
        path_angles(arm, traj, np.arange(2048) / 2048, t.elbow, t.singularity)
        if len(_REACHABLE) >= 64:
            _REACHABLE.clear()
        _REACHABLE.add(key)
    end = (exploitation.fade_cycles + exploitation.free_cycles) * T
    for k, b in enumerate(control.perturbation):
        if b.start + b.duration > end:
            raise ConfigError(
                f"perturbation[{k}]: start + duration = {b.start:g} + {b.duration:g} s ends after "
                f"the run (the exploitation run lasts exploitation.fade_cycles + free_cycles = "
                f"{exploitation.fade_cycles + exploitation.free_cycles:g} cycles = {end:g} s "
                "after the start of the fade): a blow must end before the run does"
            )


_TARGETS: dict[tuple[str, float], tuple[FloatArray, FloatArray]] = {}
#: Paths whose exploitation targets are remembered (a suite's tasks each have their own).
_TARGETS_SIZE = 16


def _target(traj: Trajectory, time: FloatArray, path_t0: float) -> FloatArray:
    """``traj.at_time(time, t0=path_t0)``, read-only, remembered for the last
    :data:`_TARGETS_SIZE` paths: the exploitation runs of a study share their clock (a run
    stopped early, a prefix of it)."""
    key = (traj.key, float(path_t0))
    hit = _TARGETS.get(key)
    if hit is not None:
        t_all, target = hit
        if len(time) <= len(t_all) and np.array_equal(t_all[: len(time)], time):
            return target[: len(time)]
    target = traj.at_time(time, t0=path_t0)
    target.setflags(write=False)
    if len(_TARGETS) >= _TARGETS_SIZE:
        _TARGETS.pop(next(iter(_TARGETS)))
    _TARGETS[key] = (np.array(time), target)
    return target


class _GuidanceOptions(TypedDict):
    """The path options :func:`guidance_memo` takes by keyword."""

    elbow: str
    approach: float
    singularity: float


def _train(
    network: Network,
    control: ControlConfig,
    cfg: PhysicsConfig,
    seed: Seed,
    traj: Trajectory,
    kw: _GuidanceOptions,
    buffers: RecordingBuffers | None,
) -> tuple[Recording, Guidance, Guidance, Fit, int, FloatArray]:
    """The training run and its readout fit (run_control's step 1): the recording, its
    guidance, the guidance of both runs, the fit, the exploitation's step count and the
    lengths fitted (rows after the approach, springs)."""
    from lmorph.physics import simulate

    learning, exploitation = control.learning, control.exploitation
    arm = network.arm
    assert arm is not None
    dt = float(cfg.dt)
    steps_per_cycle = round(traj.period / dt)
    n_cyc = round(learning.cycles * steps_per_cycle)
    g0 = guidance_memo(arm, traj, 1, dt, **kw)
    n_train = g0.approach_steps + n_cyc
    n_guided = round(exploitation.guided_cycles * steps_per_cycle)
    n_after = round((exploitation.fade_cycles + exploitation.free_cycles) * steps_per_cycle)
    n_exp = g0.approach_steps + n_guided + n_after
    # one guided motion for both runs: each is a prefix of the longer one (Guidance.head)
    g_all = guidance_memo(arm, traj, max(n_train, n_exp), dt, **kw)
    gt = g_all.head(n_train)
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
    rec_t = simulate(
        network,
        n_train,
        config=cfg,
        v_pre=drive,
        buffers=None if buffers is None else buffers.part("training"),
    )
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
        rng=seeds.generator(seed, "control.noise") if learning.noise > 0 else None,
    )
    return rec_t, gt, g_all, fit, n_exp, L


def train_readout(
    network: Network,
    control: ControlConfig | None = None,
    physics: PhysicsConfig | None = None,
    seed: Seed = 0,
    *,
    trajectory: Trajectory | None = None,
) -> tuple[Fit, FloatArray]:
    """The readout :func:`run_control` fits on ``network`` (the same numbers), without the
    exploitation run: the fit and the training run's spring lengths after the approach,
    shape (rows, springs) (the fit's washout not yet dropped).

    Raises:
        as :func:`run_control`'s training run.
    """
    control, cfg, traj, kw = _prepared(network, control, physics, trajectory, False)
    _, _, _, fit, _, lengths = _train(network, control, cfg, seed, traj, kw, None)
    return fit, np.asarray(lengths)


def _prepared(
    network: Network,
    control: ControlConfig | None,
    physics: PhysicsConfig | None,
    trajectory: Trajectory | None,
    record_positions: bool,
) -> tuple[ControlConfig, PhysicsConfig, Trajectory, _GuidanceOptions]:
    """The settings of a control run on ``network`` (defaults filled in, the path made),
    checked before anything runs: an arm and springs, the timing and the path's reach, the
    runs' size, the blows' masses."""
    from lmorph.physics import PhysicsConfig

    control = ControlConfig() if control is None else control
    cfg = PhysicsConfig() if physics is None else physics
    topt = control.trajectory
    traj = make_trajectory(topt) if trajectory is None else trajectory
    if network.arm is None:
        raise SimulationError("the network has no arm: nothing for the readout to drive")
    dt = float(cfg.dt)
    check_control(control, dt, network.arm, traj)
    if network.n_springs < 1:
        raise SimulationError("the network has no springs: nothing for a readout to read")
    check_run_size(
        control,
        dt,
        cfg.substeps,
        springs=network.n_springs,
        masses=network.n_masses,
        record_positions=record_positions,
    )
    for k, p in enumerate(control.perturbation):
        bad = [i for i in p.masses or () if not 0 <= i < network.n_masses]
        if bad:
            raise ConfigError(
                f"perturbation[{k}].masses: no mass {bad[0]} (the network has "
                f"{network.n_masses} masses, indices 0..{network.n_masses - 1})"
            )
    kw: _GuidanceOptions = {
        "elbow": topt.elbow,
        "approach": topt.approach,
        "singularity": topt.singularity,
    }
    return control, cfg, traj, kw


def run_control(
    network: Network,
    control: ControlConfig | None = None,
    physics: PhysicsConfig | None = None,
    seed: Seed = 0,
    *,
    trajectory: Trajectory | None = None,
    record_positions: bool = False,
    buffers: RecordingBuffers | None = None,
) -> ControlResult:
    """Learn a readout on ``network`` and let it drive the network's arm (module docstring).

    Args:
        network: the network and its arm (``network.arm``).
        control: the trajectory, learning, exploitation and blows (default: the paper's).
        physics: how to integrate (default: :class:`lmorph.physics.PhysicsConfig`'s defaults).
        seed: seeds the noise streams (training lengths, drive noise, run-time sensor noise).
        trajectory: a ready path to use instead of ``control.trajectory``'s (whose elbow,
            approach and singularity settings still apply), e.g. a CSV path resolved against
            its file's folder (:meth:`lmorph.config.Experiment.trajectory`).
        record_positions: record the masses' positions in the exploitation run (animation).
        buffers: reusable recording memory (:class:`lmorph.physics.RecordingBuffers`; the
            two runs use its parts ``"training"`` and ``"exploitation"``): the result's
            recordings are then views into it, valid until the next run with the same
            buffers; for loops that keep only numbers from each run (a study's evaluations).

    Raises:
        TrajectoryError: unreachable path or singularity; ConfigError: inconsistent timing;
        SimulationError: no arm or no springs, or the *training* run diverged. A diverging
        exploitation run is reported as lost control, not raised.
    """
    from lmorph.physics import ForceWindow, Readout, simulate

    control, cfg, traj, kw = _prepared(network, control, physics, trajectory, record_positions)
    learning, exploitation = control.learning, control.exploitation
    perturbations = control.perturbation
    arm = network.arm
    assert arm is not None  # checked by _prepared
    dt = float(cfg.dt)
    T = traj.period
    steps_per_cycle = round(T / dt)
    s_sensor = seeds.sequence(seed, "control.sensor")

    # ---- 1. training run
    n_guided = round(exploitation.guided_cycles * steps_per_cycle)
    rec_t, gt, g_all, fit, n_exp, _ = _train(network, control, cfg, seed, traj, kw, buffers)
    readout = Readout(weights=np.array(fit.weights), bias=np.array(fit.bias))

    # ---- 2. exploitation run
    ge = g_all.head(n_exp)
    i_fade = ge.approach_steps + n_guided
    t_offset = float(ge.time[i_fade])
    t1 = exploitation.fade_cycles * T
    lam = fade_series(ge.time[:-1] - t_offset, t1, exploitation.fade)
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
    try:
        rec_e = simulate(
            network,
            n_exp,
            v_pre=ge.v_pre,
            lam=lam,
            seed=s_sensor,
            config=cfg,
            readout=readout,
            forces=forces,
            sensor_noise=exploitation.sensor_noise,
            record_positions=record_positions,
            buffers=None if buffers is None else buffers.part("exploitation"),
        )
    except SimulationError as exc:
        # the closed loop ran away: report it as lost control, measured on the recording up
        # to the failure that the error carries
        if exc.partial is None or exc.time is None:
            raise
        rec_e = exc.partial
        diverged = (exc.time - t_offset, str(exc))
    time = np.asarray(rec_e.time) - t_offset
    eff = np.asarray(rec_e.effector)  # two columns of the recording, read in place
    path_t0 = float(ge.path_t0) - t_offset
    opts = MetricOptions(
        lost_threshold=exploitation.lost_threshold,
        stop_fraction=exploitation.stop_fraction,
        hold=exploitation.recovery_hold,
        success_recovery=exploitation.recovery_limit,
    )
    shape_error = traj.distance(eff)
    target = _target(traj, time, path_t0)
    tracking = control_metrics(
        time,
        eff,
        traj,
        fade_time=t1,
        path_t0=path_t0,
        blows=blows,
        options=opts,
        diverged=diverged,
        shape_error=shape_error,
        target=target,
    )
    metrics = ControlMetrics(
        network=NetworkSize(masses=network.n_masses, springs=network.n_springs),
        schedule=ScheduleInfo(
            guided_start=-exploitation.guided_cycles * T,
            fade_time=t1,
            fade=exploitation.fade,
            end=float(n_exp * dt - t_offset),
            approach_steps=int(ge.approach_steps),
            dt=dt,
        ),
        training=TrainingMetrics(
            nrmse=(float(fit.nrmse[0]), float(fit.nrmse[1])),
            nrmse_clean=(float(fit.nrmse_clean[0]), float(fit.nrmse_clean[1])),
            rows=fit.rows,
            noise=learning.noise,
            ridge=learning.ridge,
            bias=learning.bias,
            washout=learning.washout,
            target=learning.target,
        ),
        tracking=tracking,
    )
    for a in (time, shape_error):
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
        shape_error=shape_error,
        metrics=metrics,
    )


__all__ = [
    "PAPER_BLOWS",
    "ControlConfig",
    "ControlMetrics",
    "ControlResult",
    "ExploitationSection",
    "NetworkSize",
    "PerturbationSection",
    "ScheduleInfo",
    "TrainingMetrics",
    "TrajectoryError",
    "attractor_targets",
    "check_run_size",
    "run_control",
    "run_size",
    "train_readout",
]
