"""Study throughput: evaluations per minute of ``lmorph study`` against a naive serial loop of
``lmorph run --no-animation`` processes, and the extrapolated time of a 1,000-network study
(500 grown, 500 Delaunay random, the default experiment, closed loop only).

    .venv/bin/python bench/study.py [--naive 5] [--networks 30] [--workers 2]

Measures on a sample and extrapolates linearly (the evaluations are independent; the
per-study start-up, about the workers' imports, is included in the measured wall time).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def naive(count: int) -> float:
    """Seconds per network of a serial loop of `lmorph run` processes (an unstable training
    run exits with code 2: it counts, as in a study)."""
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        for seed in range(count):
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "lmorph",
                    "run",
                    "--no-animation",
                    "-o",
                    f"{tmp}/run{seed}",
                    "--seed",
                    str(seed),
                ],
                check=False,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        return (time.perf_counter() - t) / count


def study(networks: int, workers: int) -> float:
    """Seconds per network of `lmorph study` (grown + Delaunay, closed loop only)."""
    from lmorph.study import build_study, make_executor, run_study

    s = build_study(
        {
            "study": {
                "name": "bench",
                "seed": 1,
                "networks": networks,
                "families": ["grown", "delaunay"],
                "evaluations": ["closed_loop"],
            }
        },
        "<bench>",
    )
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        with make_executor(workers) as (ex, _):
            run_study(s, tmp, executor=ex, progress=False, report=False)
        return (time.perf_counter() - t) / (2 * networks)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--naive", type=int, default=5, help="networks for the naive loop")
    ap.add_argument("--networks", type=int, default=30, help="networks per family (study)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    t_naive = naive(args.naive)
    t_study = study(args.networks, args.workers)
    print(
        f"naive loop of lmorph run : {t_naive:6.3f} s/network, {60 / t_naive:7.1f} per minute"
        f" ({args.naive} networks)"
    )
    print(
        f"lmorph study, {args.workers} workers : {t_study:6.3f} s/network, "
        f"{60 / t_study:7.1f} per minute ({2 * args.networks} networks)"
    )
    print(f"speed-up                 : {t_naive / t_study:6.1f}x")
    print(
        f"1,000 networks (extrapolated): study {1000 * t_study / 60:5.1f} min, "
        f"naive {1000 * t_naive / 60:5.1f} min (goal: under 10 min)"
    )


if __name__ == "__main__":
    main()
