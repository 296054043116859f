"""Independent searches: ``evolve.repeats = R`` (or ``lmorph evolve --repeats R``).

Repeat r is the evolution with seed ``lmorph.seeds.child_seed(seed, "evolve.repeat", r)``
(:meth:`lmorph.evolve.config.Evolution.repeat`), run into ``DIR/repeat-RR/`` as a whole run of
its own (history, checkpoint, best/, report); the repeats run side by side on one executor
(their evaluations submitted together), each one's history the same as if it ran alone, and
rerunning the command resumes every repeat where it stopped. ``DIR/repeats.json`` gives each
repeat's best genome and the distribution over the repeats of their best success rates (the
final round's where there was one) and, for every repeat whose held-out study was run into
``DIR/repeat-RR/holdout/``
(``lmorph study DIR/repeat-RR/best/study.toml -o DIR/repeat-RR/holdout``), of the held-out
tasks' success rates of the searched body (its grown networks; a generator search's: the
networks of its tuned family).
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lmorph.io.fileio import write_atomic

if TYPE_CHECKING:
    from lmorph.evolve.config import Evolution
    from lmorph.evolve.search import EvolutionResult
    from lmorph.study.executors import Executor


@dataclass(frozen=True)
class RepeatsResult:
    """The repeats of an evolution: each one's result, and ``repeats.json`` (``summary``)."""

    path: Path
    results: tuple[EvolutionResult, ...]
    summary: dict[str, Any]


def repeat_folder(out: Path, r: int) -> Path:
    return out / f"repeat-{r:02d}"


def run_repeats(
    evo: Evolution,
    out: str | Path,
    *,
    executor: Executor | None = None,
    progress: bool | None = None,
    report: bool = True,
    on_repeat: Callable[[int, EvolutionResult], None] | None = None,
) -> RepeatsResult:
    """Run (or resume) the ``evolve.repeats`` independent searches of ``evo`` into ``out``,
    side by side on ``executor`` (:func:`lmorph.evolve.search.run_side_by_side`: their
    evaluations submitted together, each repeat going on as soon as its own are done); write
    ``out/repeats.json``. ``report``: each repeat's ``summary.json``, ``report.html`` and
    ``best/``. ``on_repeat`` is called for each repeat, in order, once all are done."""
    from lmorph.evolve.search import (
        evolution_steps,
        planned_evaluations,
        progress_bar,
        run_side_by_side,
    )

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    R = evo.settings.repeats
    runs = [evo.repeat(r) for r in range(R)]
    total = sum(planned_evaluations(run) for run in runs)
    bar = progress_bar(f"lmorph evolve {evo.name} ({R} repeats)", total, progress)
    try:
        steps = [
            evolution_steps(run, repeat_folder(out, r), bar, report=report)
            for r, run in enumerate(runs)
        ]
        results = run_side_by_side(steps, executor, bar)
    finally:
        bar.close()
    if on_repeat is not None:
        for r, res in enumerate(results):
            on_repeat(r, res)
    summary = summarize_repeats(evo, out, results)
    write_atomic(out / "repeats.json", json.dumps(summary, indent=1) + "\n")
    return RepeatsResult(path=out, results=tuple(results), summary=summary)


def distribution(values: Sequence[float]) -> dict[str, Any]:
    """n, min, median, max and mean of ``values`` (None for an empty list)."""
    if not values:
        return {"n": 0, "min": None, "median": None, "max": None, "mean": None}
    return {
        "n": len(values),
        "min": min(values),
        "median": statistics.median(values),
        "max": max(values),
        "mean": statistics.fmean(values),
    }


def _holdout_rates(folder: Path, tasks: Sequence[str], group: str) -> dict[str, float] | None:
    """The held-out study's success rates of ``group`` (``default/FAMILY``), per task (None:
    not run)."""
    path = folder / "holdout" / "summary.json"
    if not path.exists():
        return None
    data = json.loads(path.read_text(encoding="utf-8"))
    out = {}
    for name in tasks:
        groups: Mapping[str, Any] = data.get("tasks", {}).get(name, {})
        rate = groups.get(group, {}).get("success", {}).get("rate")
        if rate is not None:
            out[name] = float(rate)
    return out


def summarize_repeats(
    evo: Evolution, out: Path, results: Sequence[EvolutionResult]
) -> dict[str, Any]:
    """``repeats.json``: every repeat's seed, folder and best genome, and the distributions."""
    held = [i.name for i in evo.held] or list(evo.file.holdout.evaluations)
    # the searched body: a grammar's grown networks, or a generator's own family's
    s = evo.settings
    group = f"default/{s.family if s.space == 'generator' else 'grown'}"
    runs = []
    best_rates: list[float] = []
    holdout: dict[str, list[float]] = {}
    for r, res in enumerate(results):
        b = res.best
        f = b["fitness"]
        best_rates.append(float(f["success_rate"]))
        rates = _holdout_rates(repeat_folder(out, r), held, group)
        for name, rate in (rates or {}).items():
            holdout.setdefault(name, []).append(rate)
        runs.append(
            {
                "repeat": r,
                "folder": repeat_folder(out, r).name,
                "seed": evo.repeat(r).settings.seed,
                "best": {
                    "key": b["key"],
                    "origin": b["origin"],
                    "generation": b["generation"],
                    "success": f["success"],
                    "networks": f["networks"],
                    "success_rate": f["success_rate"],
                    "score": b["score"],
                },
                "holdout": rates,
            }
        )
    return {
        "name": evo.name,
        "repeats": len(results),
        "runs": runs,
        "best_success_rate": distribution(best_rates),
        "holdout_success_rate": {name: distribution(v) for name, v in holdout.items()},
        "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
