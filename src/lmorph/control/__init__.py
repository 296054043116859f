"""Morphological control: trajectories, guided velocities, readout fitting, fade-over, blows,
the experiment pipeline and its metrics. See ``docs/control.md``."""

from lmorph.control.fade import FADES, fade
from lmorph.control.guidance import Guidance, guidance, path_angles
from lmorph.control.metrics import (
    Blow,
    BlowMetrics,
    CycleMetrics,
    ErrorSummary,
    FreeRun,
    MetricOptions,
    PathInfo,
    Tracking,
    control_metrics,
)
from lmorph.control.pipeline import (
    PAPER_BLOWS,
    ControlConfig,
    ControlMetrics,
    ControlResult,
    ExploitationSection,
    NetworkSize,
    PerturbationSection,
    ScheduleInfo,
    TrainingMetrics,
    check_control,
    run_control,
)
from lmorph.control.readout import Fit, LearningSection, fit_readout, nrmse
from lmorph.control.trajectory import (
    TRAJECTORY_KINDS,
    Trajectory,
    TrajectorySection,
    make_trajectory,
)

__all__ = [
    "FADES",
    "PAPER_BLOWS",
    "TRAJECTORY_KINDS",
    "Blow",
    "BlowMetrics",
    "ControlConfig",
    "ControlMetrics",
    "ControlResult",
    "CycleMetrics",
    "ErrorSummary",
    "ExploitationSection",
    "Fit",
    "FreeRun",
    "Guidance",
    "LearningSection",
    "MetricOptions",
    "NetworkSize",
    "PathInfo",
    "PerturbationSection",
    "ScheduleInfo",
    "Tracking",
    "TrainingMetrics",
    "Trajectory",
    "TrajectorySection",
    "check_control",
    "control_metrics",
    "fade",
    "fit_readout",
    "guidance",
    "make_trajectory",
    "nrmse",
    "path_angles",
    "run_control",
]
