"""``lmorph evolve EVOLVE.toml [-o DIR] [--workers N] [--scheduler ADDRESS] [--seed S]
[--set key.path=value ...] [--repeats R] [--no-progress]``: evolve grammars (docs/evolution.md)."""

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
    p.add_argument(
        "--repeats",
        type=int,
        default=None,
        metavar="R",
        help="independent searches (evolve.repeats), each with its own seed stream, into "
        "DIR/repeat-RR/; DIR/repeats.json gives the distribution over them",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lmorph.errors import ConfigError
    from lmorph.evolve.facade import check_installed

    check_installed()
    from lmorph.evolve import load_evolution, run_evolution
    from lmorph.study import make_executor

    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed {args.seed}: must be >= 0")
    if args.repeats is not None and args.repeats < 1:
        raise ConfigError(f"--repeats {args.repeats}: must be >= 1")
    overrides = list(args.overrides)
    if args.repeats is not None:
        overrides.append(f"evolve.repeats={args.repeats}")
    evo = load_evolution(args.evolve, overrides=overrides, seed=args.seed)
    out = Path(args.output) if args.output else Path("runs") / evo.name
    s = evo.settings
    if s.repeats > 1:
        return _run_repeats(args, evo, out)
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


def _run_repeats(args: argparse.Namespace, evo: Any, out: Path) -> int:
    from lmorph.evolve.repeats import repeat_folder, run_repeats
    from lmorph.study import make_executor

    s = evo.settings
    t0 = time.perf_counter()
    with make_executor(args.workers, args.scheduler) as (executor, where):
        print(
            f"evolve         {evo.name}: {s.repeats} repeats of {s.algorithm} over {s.space}, "
            f"{s.generations} generations of {s.population}, {s.networks} networks each, on "
            f"{where}",
            file=sys.stderr,
        )

        def one(r: int, res: Any) -> None:
            f = res.best["fitness"]
            print(
                f"repeat {r:<7} {res.best['key']}: {f['success']}/{f['networks']} networks "
                f"succeeded (rate {f['success_rate']:.3g}), {res.ran} evaluations run now"
            )

        result = run_repeats(
            evo,
            out,
            executor=executor,
            progress=False if args.no_progress else None,
            on_repeat=one,
        )
    d = result.summary["best_success_rate"]
    print(
        f"best rates     median {d['median']:.3g} (min {d['min']:.3g}, max {d['max']:.3g}) over "
        f"{d['n']} repeats in {time.perf_counter() - t0:.1f} s"
    )
    print(f"summary        {out / 'repeats.json'}")
    print(
        f"held-out       lmorph study {repeat_folder(out, 0) / 'best' / 'study.toml'} -o "
        f"{repeat_folder(out, 0) / 'holdout'} (each repeat's; rerun this command to summarise)"
    )
    return 0
