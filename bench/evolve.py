"""Evolution throughput: network evaluations per minute of ``lmorph evolve`` on the default
experiment (the paper's, both blows), against the same evaluations run one by one in a plain
loop (``lmorph.study.evaluate``, serial), and the extrapolated time of a 3,000-evaluation run.

    .venv/bin/python bench/evolve.py [--generations 2] [--population 12] [--networks 4]
                                     [--workers 2] [--json]

An *evaluation* is one network's closed-loop run (a genome of K networks costs K). The GA's
own work (operators, selection, bookkeeping, the history on disk) and the workers' start-up are
inside the measured wall time. The breeding line times one generation's breeding alone
(selection, crossover, the structural and numeric operators, each child's size check by
derivation and growth) against the time that generation's evaluations take at the measured
rate. The MAP-Elites line does the same for one generation of ``algorithm = "map_elites"``
bred from the archive of a history of ``--history`` generations (synthetic rows: the paper's
grammar mutated and size-checked as a run's genomes are, random descriptors and scores), the
archive's rebuilding from the history timed on its own. The shares are of the generation's
time at the measured ``lmorph evolve`` rate and, steadier on a shared machine, of its
evaluations' time at the serial loop's rate spread over the workers (``*_of_loop``).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def evolve_rate(
    generations: int, population: int, networks: int, workers: int
) -> tuple[float, int]:
    """(evaluations per minute, evaluations) of a GA run on the default experiment."""
    from lmorph.evolve import build_evolution, run_evolution
    from lmorph.study import make_executor

    evo = build_evolution(
        {
            "evolve": {
                "name": "bench",
                "seed": 1,
                "generations": generations,
                "population": population,
                "networks": networks,
            }
        },
        "<bench>",
    )
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        with make_executor(workers) as (ex, _):
            res = run_evolution(evo, Path(tmp) / "run", executor=ex, progress=False, report=False)
        wall = time.perf_counter() - t
    return 60.0 * res.evaluations / wall, res.evaluations


def _timed_checks(search: object) -> list[float]:
    """Wrap ``search._grows`` so that its seconds add up in the returned one-element list."""
    checks = [0.0]
    grows = search._grows  # type: ignore[attr-defined]

    def timed(g: object, generation: int) -> bool:
        t = time.perf_counter()
        try:
            return grows(g, generation)  # type: ignore[no-any-return]
        finally:
            checks[0] += time.perf_counter() - t

    search._grows = timed  # type: ignore[attr-defined]
    return checks


def breeding_seconds(population: int, networks: int, repeats: int = 5) -> tuple[float, float]:
    """(seconds to breed one GA generation of ``population`` children, of which the children's
    size checks: derivation and growth), means of ``repeats`` generations."""
    import numpy as np

    from lmorph.evolve import Fitness, build_evolution
    from lmorph.evolve.search import _Search

    evo = build_evolution(
        {"evolve": {"seed": 1, "population": population, "networks": networks}}, "<bench>"
    )
    search = _Search(evo)
    pop = search.initial()
    checks = _timed_checks(search)
    rng = np.random.default_rng(0)
    for ind in pop:
        k = int(rng.integers(networks + 1))
        ind.fitness = Fitness(networks=networks, feasible=networks, success=k, held=k)
    t = time.perf_counter()
    for g in range(1, repeats + 1):
        search.next(g, pop)
    return (time.perf_counter() - t) / repeats, checks[0] / repeats


def map_elites_seconds(
    population: int, networks: int, history: int, repeats: int = 3
) -> tuple[float, float, float]:
    """(seconds to breed one MAP-Elites generation of ``population`` children from the archive
    of ``history`` generations, of which the size checks, of which the archive's rebuilding),
    means of ``repeats`` generations."""
    import numpy as np

    import lmorph.evolve.archive as archive
    from lmorph.evolve import build_evolution
    from lmorph.evolve.genome import mutate
    from lmorph.evolve.search import _Search

    evo = build_evolution(
        {
            "evolve": {
                "seed": 1,
                "algorithm": "map_elites",
                "population": population,
                "networks": networks,
            }
        },
        "<bench>",
    )
    search = _Search(evo)
    rng = np.random.default_rng(0)
    assert search.base_genome is not None
    rows, g = [], search.base_genome
    (lo0, hi0), (lo1, hi1) = archive.archive_ranges(evo)
    for j in range(history * population):  # genomes as a run keeps them: sized by the check
        parent = search.base_genome if j % 3 == 0 else g
        g = search._viable(j // population, lambda p=parent: mutate(p, rng, search.arm))
        rows.append(
            {
                "task": f"g{j // population:04d}/i{j % population:04d}",
                "origin": "mutant",
                "key": g.key,
                "kind": "grammar",
                "genome": g.to_json(),
                "diagnostics": {
                    name: float(rng.uniform(lo, hi))
                    for name, (lo, hi) in zip(
                        evo.file.archive.descriptors, ((lo0, hi0), (lo1, hi1)), strict=True
                    )
                },
                "pooled": {"score": float(rng.random())},
            }
        )
    search.rows = lambda: rows
    checks = _timed_checks(search)
    spent = [0.0]
    elites = archive.elites

    def timed_elites(*args: object) -> object:
        t = time.perf_counter()
        try:
            return elites(*args)  # type: ignore[arg-type]
        finally:
            spent[0] += time.perf_counter() - t

    archive.elites = timed_elites  # type: ignore[assignment]
    try:
        pop = search.initial()
        archive.build_archive(evo, rows[:1])  # pyribs' import (numba: seconds, once a process)
        spent[0] = 0.0
        checks[0] = 0.0
        t = time.perf_counter()
        for gen in range(1, repeats + 1):
            search.next(gen, pop)
        total = time.perf_counter() - t
    finally:
        archive.elites = elites
    return total / repeats, checks[0] / repeats, spent[0] / repeats


def loop_rate(count: int) -> float:
    """Evaluations per minute of a serial loop over :func:`lmorph.study.evaluate` (warm)."""
    from lmorph.config import default_table
    from lmorph.study import EvaluationSpec, evaluate, evaluation_experiment

    table = default_table()
    table.pop("seed", None)
    exp, _ = evaluation_experiment(table)
    evaluate(EvaluationSpec(experiment=exp, seed=10_000))  # warm-up (compilation, caches)
    t = time.perf_counter()
    for s in range(count):
        evaluate(EvaluationSpec(experiment=exp, seed=s))
    return 60.0 * count / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=2)
    ap.add_argument("--population", type=int, default=12)
    ap.add_argument("--networks", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--loop", type=int, default=10, help="evaluations of the serial loop")
    ap.add_argument("--history", type=int, default=20, help="generations of the MAP-Elites history")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    loop = loop_rate(args.loop)
    rate, n = evolve_rate(args.generations, args.population, args.networks, args.workers)
    breed, checks = breeding_seconds(args.population, args.networks)
    me, me_checks, me_archive = map_elites_seconds(args.population, args.networks, args.history)
    generation = args.population * args.networks / (rate / 60.0)
    ideal = args.population * args.networks / args.workers / (loop / 60.0)
    out = {
        "breeding_s_per_generation": breed,
        "breeding_share": breed / generation,
        "operators_share": (breed - checks) / generation,
        "size_checks_share": checks / generation,
        "map_elites_s_per_generation": me,
        "map_elites_share": me / generation,
        "archive_share": me_archive / generation,
        "breeding_share_of_loop": breed / ideal,
        "map_elites_share_of_loop": me / ideal,
        "serial_loop_per_min": loop,
        "evolve_per_min": rate,
        "workers": args.workers,
        "evaluations": n,
        "minutes_for_3000": 3000 / rate,
    }
    if args.json:
        print(json.dumps(out))
        return
    print(f"serial loop of evaluate()      : {loop:7.1f} evaluations per minute (1 core)")
    print(
        f"lmorph evolve, {args.workers} workers        : {rate:7.1f} evaluations per minute "
        f"({n} evaluations, start-up included)"
    )
    print(f"parallel efficiency            : {rate / (args.workers * loop):7.2f}")
    print(f"3,000 evaluations (extrapolated): {3000 / rate:5.1f} min (goal: within 30 min)")
    print(
        f"breeding one generation        : {breed:7.3f} s, {100 * breed / generation:.2f} % of "
        f"its {args.population * args.networks} evaluations ({generation:.1f} s; goal: < 5 %)"
    )
    print(
        f"  operators and selection      : {breed - checks:7.3f} s, "
        f"{100 * (breed - checks) / generation:.2f} %"
    )
    print(f"  children's size checks       : {checks:7.3f} s, {100 * checks / generation:.2f} %")
    print(
        f"  of the loop's {ideal:.1f} s          : {100 * breed / ideal:.2f} % (the serial loop's "
        f"rate on {args.workers} workers)"
    )
    print(
        f"MAP-Elites generation          : {me:7.3f} s, {100 * me / generation:.2f} % "
        f"(a history of {args.history} generations; goal: < 5 %)"
    )
    print(
        f"  the archive from the history : {me_archive:7.3f} s, "
        f"{100 * me_archive / generation:.2f} %; size checks {100 * me_checks / generation:.2f} %"
    )
    print(f"  of the loop's {ideal:.1f} s          : {100 * me / ideal:.2f} %")


if __name__ == "__main__":
    main()
