"""``lmorph run [EXPERIMENT.toml] [-o RUN_DIR] [--seed S] [--set key.path=value ...]
[--no-animation]``: the main job."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``run`` sub-command."""
    p = subparsers.add_parser(
        "run",
        help="run an experiment end to end and write a run directory",
        description=(
            "Grow the network, guide the arm along the trajectory while recording spring "
            "lengths, fit the readout, fade control over to the network, let it run freely "
            "with the blows, and write metrics, figures, an animation and report.html into "
            "the run directory. Without a file: the paper's experiment (the embedded default, "
            "examples/paper/experiment.toml). A file holds only what differs from that default "
            "(docs/experiment.md)."
        ),
        epilog="Example: lmorph run -o runs/paper --set learning.noise=0.01 --set seed=3",
    )
    p.add_argument(
        "experiment",
        nargs="?",
        metavar="EXPERIMENT.toml",
        default=None,
        help="experiment file (default: the paper's experiment)",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="RUN_DIR",
        default=None,
        help="run directory (default: a new runs/<name>-<date>-<time>); an earlier run there "
        "is replaced only when the new one completes",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace RUN_DIR even if it is not an lmorph run directory (everything in it is "
        "removed once the new run completes)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="S",
        help="seed of every random stream (overrides the file's seed)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="key.path=value",
        help="override one key, value in TOML syntax (repeatable), e.g. "
        "--set learning.ridge=1e-3 --set perturbation.0.start=20",
    )
    p.add_argument(
        "--no-animation", action="store_true", help="skip animation.gif (the slowest output)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lmorph.commands import warn_incomplete
    from lmorph.config import load_experiment
    from lmorph.errors import ConfigError
    from lmorph.experiment import run_experiment, summary_lines
    from lmorph.io.fileio import output_path
    from lmorph.io.rundir import unique_run_path

    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be >= 0")
    if args.experiment is not None:
        warn_incomplete(args.experiment)
    experiment = load_experiment(args.experiment, overrides=args.overrides, seed=args.seed)
    if args.output is not None:
        out = output_path(args.output, "-o RUN_DIR")
    else:
        name = Path(args.experiment).stem if args.experiment else "paper"
        out = unique_run_path("runs", name, time.time())
    result = run_experiment(
        experiment,
        out,
        animation=not args.no_animation,
        command_line=["lmorph", *sys.argv[1:]],
        force=args.force,
    )
    for label, value in summary_lines(result.control.metrics):
        print(f"{label:15s} {value}")
    print(f"report         {Path(out) / 'report.html'}")
    return 0
