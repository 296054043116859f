"""One network on the whole standard suite: time per task against its kernel time, and the
suite in one evaluation against its tasks evaluated one by one.

    .venv/bin/python bench/suite.py [--json] [--suite examples/suite/standard.toml]
        [--variant paper] [--seed 7] [--family grown] [--repeats 3]

One network (the suite's first variant, grown from ``--seed``; or its random partner), after
a warm-up (compilation, the shared paths and guidance, the experiment tables validated: a
study's worker does each once for all its networks), BLAS and Numba pinned to one thread,
``--repeats`` rounds (each: the suite in one evaluation, then every task alone), the fastest
kept (as ``timeit`` does: the other rounds differ by what else the machine did meanwhile):

- ``suite_s``: one :func:`lmorph.study.evaluate` of every task of the suite (the network grown
  once, a control run two tasks share made once);
- per task, ``evaluation_s``: one evaluation of that task alone (its network grown again, as a
  study of that task alone would) and ``kernel_s``: the time inside the compiled kernel calls
  (``lmorph.physics.simulate``) of that evaluation; ``in_suite_s``: the time of the task's own
  run inside the suite's evaluation (work an earlier task made for it is not counted again);
- ``separate_s``: the tasks alone, one after another, in the fastest round (their sum).

``--json`` prints ``{"tasks": [{"task": NAME, "evaluation_s": S, "kernel_s": S, "in_suite_s":
S}, ...], "suite_s": S, "separate_s": S}``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import pickle
import sys
import time
from pathlib import Path
from typing import Any

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]


class Clock:
    """Seconds inside the kernel calls and inside each task's run."""

    def __init__(self) -> None:
        self.kernel = 0.0
        self.runs: dict[int, float] = {}


def _key(kind: str, config: Any) -> tuple[str, str]:
    """A task instance's key: its task and its config's value."""
    return kind, repr(config)


def _instrument(clock: Clock, instances: Any) -> None:
    import lmorph.physics as physics
    from lmorph.tasks import registry

    real_simulate = physics.simulate

    def simulate(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return real_simulate(*args, **kwargs)
        finally:
            clock.kernel += time.perf_counter() - t

    physics.simulate = simulate  # every task imports it from lmorph.physics when it runs
    for kind in {i.kind for i in instances}:
        task = registry.get(kind)
        real_run = task.run

        def run(*args: Any, _real: Any = real_run, kind_: str = kind, **kwargs: Any) -> Any:
            t = time.perf_counter()
            try:
                return _real(*args, **kwargs)
            finally:
                # keyed by the task and its config's value (the worker's are unpickled copies)
                key = _key(kind_, args[3])
                clock.runs[key] = clock.runs.get(key, 0.0) + time.perf_counter() - t

        registry._REGISTRY[kind] = dataclasses.replace(task, run=run)


def measure(
    suite: Path, variant: str | None, seed: int, family: str, repeats: int = 3
) -> dict[str, Any]:
    from lmorph.study import EvaluationSpec, evaluate, load_study

    study = load_study(suite)
    name = variant or next(iter(study.variants))
    experiment = study.experiments[name]
    instances = study.tasks
    clock = Clock()
    _instrument(clock, instances)

    def spec(chosen: tuple[Any, ...]) -> bytes:
        """The evaluation as a study's parent sends it to a worker (pickled)."""
        return pickle.dumps(
            EvaluationSpec(
                experiment=experiment,
                seed=seed,
                family=family,
                evaluations=(),
                reservoir=study.file.reservoir,
                random=study.random_of(name),
                tasks=chosen,
            )
        )

    suite_spec = spec(instances)
    alone = [spec((inst,)) for inst in instances]
    evaluate(pickle.loads(suite_spec))  # warm-up: compilation, paths, guidance, tables
    suite_s, separate_s, in_suite = math.inf, math.inf, {}
    best = [(math.inf, 0.0)] * len(instances)  # per task, the fastest repeat's (wall, kernel)
    for _ in range(repeats):  # the suite, then each task alone: a drift moves both alike
        clock.runs.clear()
        t = time.perf_counter()
        evaluate(pickle.loads(suite_spec))  # the worker's part: unpickle and evaluate
        wall = time.perf_counter() - t
        if wall < suite_s:
            suite_s = wall
            in_suite = {i.name: clock.runs.get(_key(i.kind, i.config), 0.0) for i in instances}
        total = 0.0
        for k, one in enumerate(alone):
            clock.kernel = 0.0
            t = time.perf_counter()
            evaluate(pickle.loads(one))
            wall = time.perf_counter() - t
            total += wall
            best[k] = min(best[k], (wall, clock.kernel))
        separate_s = min(separate_s, total)
    rows = [
        {
            "task": inst.name,
            "evaluation_s": round(wall, 4),
            "kernel_s": round(kernel, 4),
            "in_suite_s": round(in_suite[inst.name], 4),
        }
        for inst, (wall, kernel) in zip(instances, best, strict=True)
    ]
    return {
        "tasks": rows,
        "suite_s": round(suite_s, 4),
        "separate_s": round(separate_s, 4),
        "variant": name,
        "family": family,
        "seed": seed,
        "repeats": repeats,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--suite", type=Path, default=ROOT / "examples" / "suite" / "standard.toml")
    ap.add_argument("--variant", default=None, help="the suite's variant (default: its first)")
    ap.add_argument("--seed", type=int, default=7, help="the network's seed")
    ap.add_argument("--family", default="grown", choices=["grown", "delaunay", "uniform"])
    ap.add_argument(
        "--repeats", type=int, default=3, help="repeats per measurement, the fastest kept"
    )
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    out = measure(args.suite, args.variant, args.seed, args.family, args.repeats)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{out['variant']}/{out['family']} network of seed {out['seed']}")
    for r in out["tasks"]:
        ratio = r["evaluation_s"] / r["kernel_s"] if r["kernel_s"] > 0 else float("inf")
        print(
            f"{r['task']:14s} alone {r['evaluation_s']:7.3f} s = {ratio:5.2f} x kernel "
            f"({r['kernel_s']:.3f} s); in the suite {r['in_suite_s']:.3f} s"
        )
    print(
        f"suite {out['suite_s']:.3f} s in one evaluation, {out['separate_s']:.3f} s one by one "
        f"({out['suite_s'] / out['separate_s']:.2f})"
    )
    print("goals: each task <= 1.5 x its kernel, suite < one by one")
    return 0


if __name__ == "__main__":
    sys.exit(main())
