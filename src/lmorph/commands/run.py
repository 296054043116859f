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
        help="run directory (default: runs/<name>-<date>-<time>)",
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
    from lmorph.config import load_experiment
    from lmorph.errors import ConfigError
    from lmorph.experiment import run_experiment, summary_lines

    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be >= 0")
    experiment = load_experiment(args.experiment, overrides=args.overrides, seed=args.seed)
    out = args.output
    if out is None:
        name = Path(args.experiment).stem if args.experiment else "paper"
        out = Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    result = run_experiment(
        experiment, out, animation=not args.no_animation, command_line=["lmorph", *sys.argv[1:]]
    )
    for label, value in summary_lines(result.control.metrics):
        print(f"{label:15s} {value}")
    print(f"report         {Path(out) / 'report.html'}")
    return 0
