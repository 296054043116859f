"""``lmorph evolve EVOLVE.toml [-o DIR] [--workers N] [--scheduler ADDRESS] [--seed S]
[--set key.path=value ...] [--no-progress]``: evolve grammars (docs/evolution.md)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``evolve`` sub-command."""
    p = subparsers.add_parser(
        "evolve",
        help="evolve grammars (or random generators) for morphological control",
        description=(
            "Search grammars for networks that hold the paper's experiment: every genome is "
            "grown into several networks, each runs the base experiment (closed loop, blows), "
            "the success rate is the fitness. Writes DIR/history.jsonl (one row per genome "
            "and generation), a checkpoint after every generation (rerunning the same command "
            "resumes), DIR/summary.json, DIR/report.html and DIR/best/ (experiment.toml for "
            "lmorph run, study.toml for the held-out answer). See docs/evolution.md."
        ),
        epilog="Example: lmorph evolve examples/evolve/small.toml -o runs/evolve-small "
        "--workers 2 --set evolve.generations=2",
    )
    p.add_argument("evolve", metavar="EVOLVE.toml", help="evolution file")
    p.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default=None,
        help="output folder (default: runs/<name>); an existing one of the same run resumes",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="local worker processes (default: all cores; 1: serial, in this process)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on a Dask distributed scheduler, e.g. tcp://host:8786 (needs "
        "pip install 'lmorph[dask]')",
    )
    p.add_argument(
        "--seed", type=int, default=None, metavar="S", help="the run's seed (evolve.seed)"
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="key.path=value",
        help="override one key of the evolution file, value in TOML syntax (repeatable), e.g. "
        "--set evolve.generations=5 --set experiment.learning.noise=0.01",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lmorph.errors import ConfigError

    try:
        import cma  # noqa: F401
        import deap  # noqa: F401
    except ImportError:
        raise ConfigError(
            "lmorph evolve needs DEAP and pycma, an optional extra of lmorph: "
            "pip install 'lmorph[evolve]'"
        ) from None
    from lmorph.evolve import load_evolution, run_evolution
    from lmorph.study import make_executor

    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be >= 0")
    evo = load_evolution(args.evolve, overrides=args.overrides, seed=args.seed)
    out = Path(args.output) if args.output else Path("runs") / evo.name
    s = evo.settings
    t0 = time.perf_counter()
    with make_executor(args.workers, args.scheduler) as (executor, where):
        print(
            f"evolve         {evo.name}: {s.algorithm} over {s.space}, {s.generations} "
            f"generations of {s.population}, {s.networks} networks each, on {where}",
            file=sys.stderr,
        )
        result = run_evolution(
            evo, out, executor=executor, progress=False if args.no_progress else None
        )
    wall = time.perf_counter() - t0
    b = result.best
    f = b["fitness"]
    print(
        f"evaluations    {result.evaluations} ({result.ran} run now) in {wall:.1f} s, "
        f"{result.summary['genomes']} genomes"
    )
    print(
        f"best           {b['key']} (generation {b['generation']}): {f['success']}/"
        f"{f['networks']} networks succeeded, {f['held']} held control"
    )
    print(f"experiment     {out / 'best' / 'experiment.toml'}")
    print(f"held-out study lmorph study {out / 'best' / 'study.toml'}")
    print(f"report         {out / 'report.html'}")
    return 0
