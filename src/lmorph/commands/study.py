"""``lmorph study STUDY.toml [-o DIR] [--workers N] [--scheduler ADDRESS]
[--set key.path=value ...]``: grown versus random networks, at scale (docs/study.md)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``study`` sub-command."""
    p = subparsers.add_parser(
        "study",
        help="evaluate populations of grown and random networks, with statistics",
        description=(
            "Grow the study's networks, make random (Delaunay, uniform) networks matched to "
            "them one for one, evaluate every network on the study's tasks (lmorph tasks "
            "lists them: closed-loop control, reservoir benchmarks, ...), append one row per "
            "network to DIR/results.jsonl as each finishes, and "
            "write DIR/summary.json and DIR/report.html. Rerunning the same command resumes. "
            "See docs/study.md."
        ),
        epilog="Example: lmorph study examples/study/grown_vs_random.toml -o runs/study "
        "--workers 2 --set study.networks=20",
    )
    p.add_argument("study", metavar="STUDY.toml", help="study file")
    p.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default=None,
        help="output folder (default: runs/<study name>); an existing one resumes",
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
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="key.path=value",
        help="override one key of the study file, value in TOML syntax (repeatable),"
        " e.g. --set study.networks=20 --set experiment.learning.noise=0.01",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lmorph.study import load_study, make_executor, run_study

    study = load_study(args.study, overrides=args.overrides)
    out = Path(args.output) if args.output else Path("runs") / study.name
    t0 = time.perf_counter()
    with make_executor(args.workers, args.scheduler) as (executor, where):
        print(
            f"study          {study.name}: {len(study.variants)} variant(s), "
            f"{study.settings.networks} networks per family, on {where}",
            file=sys.stderr,
        )
        result = run_study(
            study, out, executor=executor, progress=False if args.no_progress else None
        )
    wall = time.perf_counter() - t0
    print(
        f"rows           {len(result.rows)} ({result.ran} run now, {result.resumed} resumed)"
        f" in {wall:.1f} s"
    )
    for c in result.summary["comparisons"]:
        eff = _effect(c)
        p = c.get("p_holm")
        print(
            f"{c['variant']}: {c['metric']:15s} grown vs {c['grown_vs']:8s} {eff:24s} "
            f"p_holm {p:.3g}  favours {c['favours']}"
            if p is not None
            else f"{c['variant']}: {c['metric']:15s} grown vs {c['grown_vs']:8s} no data"
        )
    for c in result.summary.get("paired_comparisons", []):
        if c["test"] == "mcnemar_exact":
            eff = f"pairs +{c['grown_only']}/-{c['other_only']} diff {c['difference']:+.3f}"
        else:
            eff = f"paired r {c['r']:+.3f}" if c["r"] is not None else "paired r -"
        p = c.get("p_holm")
        sign = (
            f"; sign test p_holm {c['sign_p_holm']:.3g}" if c.get("sign_p_holm") is not None else ""
        )
        print(
            f"{c['variant']}: {c['metric']:15s} grown vs {c['grown_vs']:8s} {eff:24s} "
            f"p_holm {p:.3g}  favours {c['favours']}  (paired{sign})"
            if p is not None
            else f"{c['variant']}: {c['metric']:15s} grown vs {c['grown_vs']:8s} no data (paired)"
        )
    for c in result.summary.get("contrasts", []):
        p = c.get("p_holm")
        print(
            f"contrast: {c['metric']:15s} {c['variant']} vs {c['grown_vs']} {_effect(c)} "
            + (f"p_holm {p:.3g}  favours {c['favours']}" if p is not None else "no data")
        )
    _print_families(result.summary)
    fam: dict[str, Any] = result.summary.get("primary") or {}
    for t in fam.get("tests", ()):
        print(
            f"primary: {t['task']} {t['first']} vs {t['second']} ({t['design']}, n {t['n']}) "
            f"diff {t['difference']:+.3f} p_holm {t['p_holm']:.3g} "
            f"{'significant' if t['significant'] else 'not significant'} at {fam['alpha']:g}; "
            f"power {t['power']:.2f} for {fam['effect']:g}, "
            f"n for power {fam['power_target']:g}: {t['n_needed'] or 'over 20000'}"
        )
    for name, groups in result.summary.get("tasks", {}).items():
        cells = [
            f"{g} {e['success']['k']}/{e['success']['n']} [{e['success']['low']:.2f}, "
            f"{e['success']['high']:.2f}]"
            for g, e in groups.items()
        ]
        print(f"task {name:14s} success " + "; ".join(cells))
    print(f"report         {out / 'report.html'}")
    return 0


def _effect(c: dict[str, Any]) -> str:
    """An unpaired comparison's effect as printed: the two rates, or Cliff's delta."""
    if c["test"] == "fisher_exact":
        return f"rate {c['grown']:.3f} vs {c['other']:.3f}"
    return f"delta {c['delta']:+.3f}" if c["delta"] is not None else "delta -"


def _print_families(summary: dict[str, Any]) -> None:
    """Per variant and family: benchmark medians (study readout, plain, noise limit) and the
    diagnostics' medians with their rank correlation with success."""

    def med(entry: dict[str, Any], key: str) -> str:
        v = (entry.get(key) or {}).get("median")
        return "-" if v is None else f"{v:.3g}"

    from lmorph import tasks

    # the tasks with a no-body baseline (the reservoir benchmarks): their numbers' medians
    benchmarks = [
        (t.name, [m for m in t.metrics if m.kind in ("error", "limit")])
        for t in tasks.tasks()
        if t.no_body is not None
    ]
    for variant, fams in summary["families"].items():
        for fam, e in fams.items():
            bench = [
                f"{name} "
                + ", ".join(f"{m.name.removeprefix(name + '_')} {med(e, m.name)}" for m in metrics)
                for name, metrics in benchmarks
                if metrics and metrics[0].name in e
            ]
            if bench:
                print(f"{variant}: {fam:8s} median " + "; ".join(bench))
        diag = summary.get("diagnostics", {}).get(variant, {})
        for fam, d in diag.items():
            cells = []
            for key in (k for k in d if isinstance(d[k], dict)):
                m = d[key]["describe"]["median"]
                rho = d[key]["vs_success"]["rho"]
                cells.append(
                    f"{key} {'-' if m is None else f'{m:.3g}'}"
                    f" (rho {'-' if rho is None else f'{rho:+.2f}'})"
                )
            print(f"{variant}: {fam:8s} diagnostics " + ", ".join(cells))
