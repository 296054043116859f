"""The main job: grow the network, learn, fade over, run freely with blows, write a run directory.

>>> from lmorph.config import load_experiment
>>> from lmorph.experiment import run_experiment
>>> result = run_experiment(load_experiment(seed=38), "runs/paper")  # doctest: +SKIP

Seeds: the experiment's top-level ``seed`` seeds the derivation, the growth (placement and spring
parameters, separate streams) and the control run (training noise, drive noise, sensor noise,
separate streams), so ``lmorph run --seed S`` and ``lmorph grow --seed S`` grow the same network.
"""

from __future__ import annotations

import contextlib
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, cast

import numpy as np
from tqdm import tqdm

from lmorph import __version__
from lmorph.config import Experiment
from lmorph.control import ControlMetrics, ControlResult, run_control
from lmorph.growth import grow_network
from lmorph.io.rundir import RunDirectory
from lmorph.network import Network
from lmorph.physics import Recording

LIBRARIES: tuple[str, ...] = ("numpy", "scipy", "numba", "matplotlib", "pydantic", "networkx")
PHASES: tuple[str, ...] = ("grow", "learn and run", "metrics", "figures", "animation", "report")


@dataclass(frozen=True)
class RunResult:
    """What :func:`run_experiment` produced: the network, the control run, the metrics, where.

    Attributes
    ----------
    network : Network
        The grown network.
    control : ControlResult
        The control run: the training and exploitation recordings, the readout, the fade.
    metrics : ControlMetrics
        Everything measured (``metrics.held_control``, ``metrics.success``, ...).
    metrics_json : dict
        ``metrics.json`` of the run directory: ``metrics.to_json()`` with the seed.
    path : Path or None
        The run directory, when one was written.
    timings : dict
        Seconds per phase.
    """

    network: Network
    control: ControlResult
    metrics: ControlMetrics
    metrics_json: dict[str, Any]
    path: Path | None
    timings: dict[str, float]

    @property
    def recording(self) -> Recording:
        """The exploitation run's recording (guided cycle, fade, free run with blows)."""
        return self.control.exploitation


def git_commit(where: Path) -> str | None:
    """The git commit of the source tree lmorph runs from, if it is a git checkout."""
    try:
        out = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def library_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return versions


def _recording_arrays(result: ControlResult) -> dict[str, np.ndarray]:
    """recording.npz: the exploitation run on its own clock (t = 0 at the start of the fade), the
    guided velocities and fade table, and the training run (``train_*``); no mass positions (they
    serve the animation only and would triple the file)."""
    ex = result.exploitation
    tr = result.training
    arrays = {
        "time": np.asarray(result.time),
        "lengths": np.asarray(ex.lengths),
        "effector": np.asarray(ex.effector),
        "angles": np.asarray(ex.angles),
        "omega": np.asarray(ex.omega),
        "commands": np.asarray(ex.command),
        "target": np.asarray(result.target),
        "lam": np.asarray(result.lam),
        "v_pre": np.asarray(result.guidance.v_pre),
        "train_time": np.asarray(tr.time),
        "train_lengths": np.asarray(tr.lengths),
        "train_effector": np.asarray(tr.effector),
        "train_angles": np.asarray(tr.angles),
        "train_v_pre": np.asarray(result.train_guidance.v_pre),
    }
    return arrays


def _readout_json(result: ControlResult) -> dict[str, Any]:
    return {
        "actuators": ["shoulder", "elbow"],
        "inputs": "spring lengths, in the order of network.json's springs",
        "weights": np.asarray(result.readout.weights).tolist(),
        "bias": np.asarray(result.readout.bias).tolist(),
        "nrmse": [float(v) for v in result.fit.nrmse],
    }


def summary_lines(metrics: ControlMetrics) -> list[tuple[str, str]]:
    """The few lines a person reads first: size, fit, tracking, blows, verdict."""
    net, track = metrics.network, metrics.tracking
    traj = track.trajectory
    lines = [
        ("network", f"{net.masses} masses, {net.springs} springs"),
        ("trajectory", f"{traj.kind}, scale {traj.scale:g}, period {traj.period:g} s"),
        ("training NRMSE", ", ".join(f"{v:.3g}" for v in metrics.training.nrmse)),
    ]
    free = [c for c in track.cycles if c.phase == "free"]
    if free:
        worst = max(free, key=lambda c: c.rmse)
        lines.append(
            (
                "free cycles",
                f"{len(free)}, worst RMSE {worst.rmse:.3g} "
                f"({worst.rmse / traj.scale:.1%} of scale), "
                f"largest drift {max(c.drift for c in free):.3g}",
            )
        )
    for i, b in enumerate(track.blows):
        rec = b.recovery_time
        outcome = "never recovered" if rec is None else f"recovered in {rec:.3g} s"
        lines.append(
            (
                f"blow {i + 1}",
                f"t = {b.start:g} s, {list(b.force)} N for {b.duration:g} s: {outcome}",
            )
        )
    lines.append(("control", "LOST" if track.lost_control else "held"))
    return lines


def run_experiment(
    experiment: Experiment,
    out: str | Path | None,
    *,
    animation: bool = True,
    progress: bool | None = None,
    command_line: Sequence[str] | None = None,
    on_phase: Callable[[str], None] | None = None,
    record_positions: bool | None = None,
    force: bool = False,
    task: Mapping[str, Any] | None = None,
) -> RunResult:
    """Run one experiment and, with ``out``, write its run directory.

    Parameters
    ----------
    experiment : Experiment
        The validated experiment; its ``seed`` seeds every random stream.
    out : path or None
        The run directory, or None to only compute. An earlier run there is replaced only
        when this one completes; a folder that is not a run directory is refused unless
        ``force`` (see :mod:`lmorph.io.rundir`).
    animation : bool
        Write ``animation.gif`` (the slowest part).
    progress : bool, optional
        Show a progress bar (None: only on a terminal).
    command_line : sequence of str, optional
        The command line recorded in ``meta.json``.
    on_phase : callable, optional
        Called with each phase's name as it starts (tests use it to interrupt).
    record_positions : bool, optional
        Keep the masses' positions of the exploitation run in
        ``result.control.exploitation.positions`` (default: only when the animation needs
        them).
    force : bool
        Replace ``out`` even when it is not a run directory of lmorph.
    task : mapping, optional
        The task the experiment is an instance of (``{"name", "kind", "config"}``, the
        config's overrides already applied to ``experiment``), recorded in ``meta.json`` as
        ``task`` so that a reopened run names it (the studio's runs as a task).

    Returns
    -------
    RunResult
        The network, the control run, the typed metrics, where it was written.

    Raises
    ------
    LmorphError
        Bad configuration, an unreachable trajectory, an unstable training run, an output
        that cannot be written (:class:`~lmorph.errors.OutputError`). A diverging free run is
        not an error: it is reported as lost control.
    """
    cfg = experiment.config
    names = [
        p
        for p in PHASES
        if (out is not None or p in PHASES[:3]) and (animation or p != "animation")
    ]
    phases = _Phases(names, progress, on_phase)
    meta = {
        "lmorph": __version__,
        "git_commit": git_commit(Path(__file__).resolve().parent),
        "seed": cfg.seed,
        # the entropy of a SeedSequence made from an int is that int (numpy types it as a union)
        "seed_entropy": int(cast(int, np.random.SeedSequence(cfg.seed).entropy)),
        "source": experiment.source,
        "command_line": list(command_line) if command_line is not None else None,
        "libraries": library_versions(),
    }
    if task is not None:
        meta["task"] = dict(task)
    directory = (
        RunDirectory(out, meta, force=force, inputs=experiment.input_files())
        if out is not None
        else contextlib.nullcontext()
    )
    try:
        with directory as rd:
            phases("grow")
            network = grow_network(experiment)
            phases("learn and run")
            control = run_control(
                network,
                experiment.control,
                experiment.physics,
                cfg.seed,
                trajectory=experiment.trajectory(),
                record_positions=(animation and rd is not None)
                if record_positions is None
                else record_positions,
            )
            phases("metrics")
            metrics = {"seed": cfg.seed, **control.metrics.to_json()}
            if rd is not None:
                _write_run(rd, experiment, network, control, metrics, animation, phases)
            durations = phases.durations()
            if rd is not None:
                rd.meta["timings_s"] = {k: round(v, 4) for k, v in durations.items()}
    finally:
        phases.close()
    return RunResult(
        network=network,
        control=control,
        metrics=control.metrics,
        metrics_json=metrics,
        path=None if rd is None else rd.path,
        timings=durations,
    )


class _Phases:
    """The progress bar over a run's phases and the seconds each took."""

    def __init__(
        self, names: Sequence[str], progress: bool | None, on_phase: Callable[[str], None] | None
    ) -> None:
        self.bar = tqdm(
            total=len(names),
            desc="lmorph run",
            unit="phase",
            file=sys.stderr,
            leave=False,
            disable=None if progress is None else not progress,
        )
        self.starts: dict[str, float] = {}
        self.on_phase = on_phase

    def __call__(self, name: str) -> None:
        if self.starts:
            self.bar.update(1)
        self.starts[name] = time.perf_counter()
        self.bar.set_postfix_str(name)
        if self.on_phase is not None:
            self.on_phase(name)

    def durations(self) -> dict[str, float]:
        ends = [*list(self.starts.values())[1:], time.perf_counter()]
        return {n: e - s for (n, s), e in zip(self.starts.items(), ends, strict=True)}

    def close(self) -> None:
        self.bar.close()


def _write_run(
    rd: RunDirectory,
    experiment: Experiment,
    network: Network,
    control: ControlResult,
    metrics: dict[str, Any],
    animation: bool,
    phase: Callable[[str], None],
) -> None:
    from lmorph.viz.control import error_figure, trajectory_figure, velocities_figure
    from lmorph.viz.network import plot_network

    config_toml = experiment.to_toml()
    rd.write_text("config.toml", config_toml)
    rd.write_json("network.json", network.to_json())
    rd.write_npz("recording.npz", **_recording_arrays(control))
    rd.write_json("readout.json", _readout_json(control))
    rd.write_json("metrics.json", metrics)

    phase("figures")
    figures = [("network.png", "The grown network and the arm (paper, Fig. 2)")]
    with rd.atomic("figures/network.png") as tmp:
        plot_network(network, tmp, title=f"{network.n_masses} masses, {network.n_springs} springs")
    for name, make, caption in (
        ("trajectory", trajectory_figure, "End-effector path and target (paper, Fig. 3)"),
        ("velocities", velocities_figure, "Joint velocities: guided and the network's"),
        ("error", error_figure, "Tracking error over time, phases shaded"),
    ):
        with rd.atomic(f"figures/{name}.png") as tmp:
            make(control).savefig(tmp, dpi=110)
        figures.append((f"{name}.png", caption))
    shown = [(cap, rd.file("figures") / name) for name, cap in figures]

    if animation:
        phase("animation")
        from lmorph.viz.animation import animate_run

        ex = control.exploitation
        blows = [(b.start, b.duration, b.force) for b in control.metrics.tracking.blows]
        sched = control.metrics.schedule
        phases = [
            (sched.guided_start, 0.0, "guided"),
            (0.0, sched.fade_time, "fade"),
            (sched.fade_time, sched.end + 1.0, "free"),
        ]
        with rd.atomic("animation.gif") as tmp:
            animate_run(
                tmp,
                network,
                experiment.growth_file.arm.geometry(),
                control.time,
                np.asarray(ex.angles),
                np.asarray(ex.positions),
                target=control.trajectory.dense(256),
                blows=blows,
                phases=phases,
            )
        shown.append(
            (
                "Animation: the arm and the network, springs coloured by strain",
                rd.file("animation.gif"),
            )
        )

    phase("report")
    from lmorph.io.report import write_report

    with rd.atomic("report.html") as tmp:
        write_report(
            tmp,
            title=f"lmorph run: {experiment.source}, seed {experiment.config.seed}",
            metrics=metrics,
            config_toml=config_toml,
            meta=rd.meta,
            figures=shown,
            summary=summary_lines(control.metrics),
        )
