"""One closed-loop evaluation against its kernel time and its physical floor.

    .venv/bin/python bench/evaluate.py [--json] [--reps 3]

One default evaluation (``lmorph.study.evaluate``: the paper's experiment, training, fade,
free run with both blows, diagnostics) of a grown network and of its size-matched Delaunay
partner, in one process, after a warm-up, BLAS and Numba pinned to one thread. Each
repetition takes its experiment from the table as every evaluation of a study does (the table
validated once per process, copied with the evaluation's seed), the two families alternate,
and the floor is measured again before each evaluation (its best kept): this machine's speed
drifts within minutes, and this way a drift moves the evaluations and the floor alike. Per
family the best of ``--reps``:

- ``evaluation_s``: the whole :func:`lmorph.study.evaluate` call;
- ``kernel_s``: the time inside the compiled kernel calls (``lmorph.physics.simulation``);
- ``spring_updates``: springs × substeps actually integrated (the adaptive integrator's
  substeps included);
- ``floor_s``: ``spring_updates`` × the floor's ns per spring update, measured in the same run
  as in bench/physics.py (a compiled loop doing only each spring's square root and division);
- ``parts``: seconds of the named parts (the rest is ``other``).

``--json`` prints ``{"evaluations": [{"family": "grown", "evaluation_s": ..., "kernel_s": ...,
"floor_s": ..., "spring_updates": ..., "parts": {"NAME": seconds, ...}}, ...]}``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))

from physics import test_network, time_floor  # noqa: E402 (bench/physics.py, next to this)


class Timers:
    """Seconds spent in wrapped functions, by part name (outermost call only)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.updates = 0
        self._depth = 0

    def wrap(
        self, owner: Any, attr: str, part: str, count: Callable[..., int] | None = None
    ) -> None:
        real = getattr(owner, attr)

        def timed(*args: Any, **kwargs: Any) -> Any:
            self._depth += 1
            t = time.perf_counter()
            try:
                out = real(*args, **kwargs)
            finally:
                self._depth -= 1
                if self._depth == 0 or part == "kernel":
                    self.seconds[part] += time.perf_counter() - t
            if count is not None:
                self.updates += count(args, kwargs, out)
            return out

        setattr(owner, attr, timed)


def _instrument() -> Timers:
    import lmorph.control.diagnostics as diagnostics
    import lmorph.control.pipeline as pipeline
    import lmorph.control.trajectory as trajectory
    import lmorph.experiment as experiment
    import lmorph.physics as physics

    evaluate = importlib.import_module("lmorph.study.evaluate")  # the module, not the function
    timers = Timers()

    def updates(args: Any, kwargs: Any, rec: Any) -> int:
        return int(rec.substeps_total) * int(args[0].n_springs)

    timers.wrap(physics, "simulate", "kernel", updates)
    timers.wrap(pipeline, "fit_readout", "readout fit")
    timers.wrap(pipeline, "guidance_memo", "guidance (IK)")
    timers.wrap(trajectory.Trajectory, "distance", "shape error")
    timers.wrap(pipeline, "control_metrics", "other metrics")
    timers.wrap(diagnostics, "control_diagnostics", "diagnostics")
    timers.wrap(experiment, "grow_network", "growth")
    timers.wrap(evaluate, "experiment_of", "experiment build")
    return timers


def measure(reps: int) -> list[dict[str, Any]]:
    import numpy as np

    from lmorph.config import default_table
    from lmorph.study import EvaluationSpec, evaluate

    timers = _instrument()
    table = default_table()
    table.pop("seed", None)
    evaluate(EvaluationSpec(experiment=table, seed=1))  # warm-up: compilation and caches
    evaluate(EvaluationSpec(experiment=table, seed=1, family="delaunay"))
    net = test_network(100, np.random.default_rng(0))
    floor_ns = np.inf
    best: dict[str, dict[str, Any]] = {}
    # the families alternate, and the floor is measured before each evaluation (its best kept),
    # so that a change of the machine's speed during the run moves all three alike
    for _ in range(reps):
        for family in ("grown", "delaunay"):
            floor_ns = min(floor_ns, time_floor(net, 100_000, 3) / 100 * 1e9)
            timers.seconds.clear()
            timers.updates = 0
            spec = EvaluationSpec(experiment=table, seed=7, family=family)
            t = time.perf_counter()
            evaluate(spec)
            wall = time.perf_counter() - t
            if family not in best or wall < best[family]["evaluation_s"]:
                parts = {k: round(v, 4) for k, v in sorted(timers.seconds.items())}
                parts["other"] = round(wall - sum(timers.seconds.values()), 4)
                best[family] = {
                    "family": family,
                    "evaluation_s": round(wall, 4),
                    "kernel_s": round(timers.seconds["kernel"], 4),
                    "spring_updates": timers.updates,
                    "parts": parts,
                }
    out = []
    for row in best.values():
        row["floor_s"] = round(row["spring_updates"] * floor_ns * 1e-9, 4)
        row["floor_ns_per_update"] = round(floor_ns, 3)
        out.append(row)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--reps", type=int, default=3, help="evaluations per family (best kept)")
    args = ap.parse_args(argv)
    rows = measure(args.reps)
    if args.json:
        print(json.dumps({"evaluations": rows}))
        return 0
    for r in rows:
        print(
            f"{r['family']:9s} evaluation {r['evaluation_s']:.3f} s = "
            f"{r['evaluation_s'] / r['kernel_s']:.2f} x kernel ({r['kernel_s']:.3f} s) = "
            f"{r['evaluation_s'] / r['floor_s']:.2f} x floor ({r['floor_s']:.3f} s, "
            f"{r['spring_updates']:,} spring updates)"
        )
        for name, sec in sorted(r["parts"].items(), key=lambda kv: -kv[1]):
            print(f"    {name:18s} {sec:7.3f} s  {sec / r['evaluation_s']:6.1%}")
    print("goals: evaluation / kernel <= 1.25, evaluation / floor <= 2.5")
    return 0


if __name__ == "__main__":
    sys.exit(main())
