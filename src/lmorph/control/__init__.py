"""Morphological control: trajectories, guided velocities, readout fitting, fade-over, blows,
the experiment pipeline and its metrics. See ``docs/control.md``."""

from lmorph.control.fade import FADES, fade
from lmorph.control.guidance import Guidance, guidance, path_angles
from lmorph.control.metrics import Blow, MetricOptions, control_metrics
from lmorph.control.pipeline import (
    ControlResult,
    ExploitationSection,
    PerturbationSection,
    SweepResult,
    run_control,
    success_rate,
    summarize,
    sweep,
)
from lmorph.control.readout import Fit, LearningSection, fit_readout, nrmse
from lmorph.control.trajectory import Trajectory, TrajectorySection, make_trajectory

__all__ = [
    "FADES",
    "Blow",
    "ControlResult",
    "ExploitationSection",
    "Fit",
    "Guidance",
    "LearningSection",
    "MetricOptions",
    "PerturbationSection",
    "SweepResult",
    "Trajectory",
    "TrajectorySection",
    "control_metrics",
    "fade",
    "fit_readout",
    "guidance",
    "make_trajectory",
    "nrmse",
    "path_angles",
    "run_control",
    "success_rate",
    "summarize",
    "sweep",
]
