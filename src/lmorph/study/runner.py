"""Running a study: plan the tasks, evaluate the missing ones, keep rows, summarise, report.

Output directory ``DIR``: ``study.json`` (the resolved study and its fingerprint),
``results.jsonl`` (one row per network, appended as each finishes), ``summary.json`` and
``report.html`` (written when every row is in), ``.lock`` (held while a run is going on).
Rerunning the same study into the same ``DIR`` resumes it; a different study is refused.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lmorph import __version__, seeds
from lmorph.errors import ConfigError
from lmorph.io.fileio import FolderLock, atomic_path, check_own_folder, make_dir, write_atomic
from lmorph.study.config import Study
from lmorph.study.evaluate import RANDOM_FAMILIES, EvaluationSpec, evaluate
from lmorph.study.results import ResultsLog
from lmorph.study.stats import (
    Metric,
    binned_rates,
    compare_binary,
    compare_continuous,
    compare_paired_binary,
    compare_paired_continuous,
    describe,
    holm,
    rank_correlation,
    task_metrics,
    wilson,
)
from lmorph.tasks import Task, TaskInstance

if TYPE_CHECKING:
    import pandas as pd

    from lmorph.study.frame import StudyRow


def network_seeds(seed: int, count: int) -> list[int]:
    """Per-network seeds: :func:`lmorph.seeds.child_seed` of stream ``"study.network"`` with
    index i, 63 bits wide (network i's seed depends on neither the workers nor the order of
    completion)."""
    return [seeds.child_seed(seed, "study.network", i) for i in range(count)]


def plan(study: Study) -> list[EvaluationSpec]:
    """Every task of the study, in the canonical order (variant, index, family).

    Task ids are ``variant/family/index`` (index zero-padded to 5 digits). Variants share the
    network seeds (common random numbers).
    """
    s = study.settings
    out = []
    for variant, experiment in study.experiments.items():
        for i, seed in enumerate(network_seeds(s.seed, s.networks)):
            for fam in s.families:
                out.append(
                    EvaluationSpec(
                        experiment=experiment,
                        seed=seed,
                        family=fam,
                        evaluations=study.evaluations,
                        reservoir=study.file.reservoir,
                        tasks=study.tasks,
                        random=study.random_of(variant),
                        ablation=study.ablations.get(variant),
                        task=f"{variant}/{fam}/{i:05d}",
                        variant=variant,
                        index=i,
                    )
                )
    return out


def _run_task(spec: EvaluationSpec) -> dict[str, Any]:
    return evaluate(spec).to_row()


@dataclass(frozen=True)
class StudyResult:
    """What :func:`run_study` did: where, how many rows were run now and before, the summary.

    Attributes
    ----------
    path : Path or None
        The study folder; None for a study kept in memory.
    ran, resumed : int
        Rows evaluated now, and rows found in the folder from an earlier run.
    rows : list of dict
        The ``results.jsonl`` rows, in the plan's order (:attr:`records` reads them by field).
    summary : dict
        ``summary.json``: the statistics (docs/study.md).
    """

    path: Path | None
    ran: int
    resumed: int
    rows: list[dict[str, Any]]
    summary: dict[str, Any]

    @property
    def records(self) -> tuple[StudyRow, ...]:
        """The rows as typed records, read by field (``r.held_control``)."""
        from lmorph.study.frame import StudyRow

        return tuple(StudyRow.from_row(r) for r in self.rows)

    def to_frame(self) -> pd.DataFrame:
        """The rows as a pandas DataFrame with typed columns (needs ``lmorph[frame]``); see
        :func:`lmorph.study.frame.to_frame`."""
        from lmorph.study.frame import to_frame

        return to_frame(self.rows)


class _MemoryLog:
    """The rows of a study kept in memory (a :class:`ResultsLog` without a file)."""

    path = Path("<memory>")

    def __init__(self) -> None:
        self.rows: dict[str, dict[str, Any]] = {}

    def __contains__(self, task: str) -> bool:
        return task in self.rows

    def append(self, row: dict[str, Any]) -> None:
        self.rows[row["task"]] = row


def _check_study_file(out: Path, study: Study) -> None:
    meta = out / "study.json"
    if meta.exists() or meta.is_symlink():
        from lmorph.io.fileio import read_json

        try:
            old = read_json(meta, "study.json")
        except ConfigError as exc:
            raise ConfigError(f"{exc}; use another -o") from None
        if not isinstance(old, dict):
            raise ConfigError(f"{meta}: not a JSON object; use another -o")
        if old.get("fingerprint") != study.fingerprint:
            raise ConfigError(
                f"{out}: holds results of a different study (fingerprint "
                f"{old.get('fingerprint')}, this one {study.fingerprint}); use another -o or "
                "remove the folder"
            )
        return
    if (out / "results.jsonl").exists():
        raise ConfigError(f"{out}: has results.jsonl but no study.json; use another -o")
    write_atomic(meta, json.dumps({**study.resolved(), "lmorph": __version__}, indent=1) + "\n")


def _check_rows(log: ResultsLog | _MemoryLog, tasks: list[EvaluationSpec]) -> None:
    """Refuse a row on disk that is not the one its task would write (a damaged or edited
    ``results.jsonl``): its labels and seed must be the task's, ``error`` must be there."""
    for spec in tasks:
        row = log.rows.get(spec.task)
        if row is None:
            continue
        want = {
            "variant": spec.variant,
            "family": spec.family,
            "index": spec.index,
            "seed": spec.seed,
        }
        bad = [k for k, v in want.items() if row.get(k) != v or isinstance(row.get(k), bool)]
        if "error" not in row:
            bad.append("error")
        if bad:
            raise ConfigError(
                f"{log.path}: row {spec.task!r}: {bad[0]} is not what this task writes (a "
                "damaged or edited file); remove that line to have it evaluated again, or use "
                "another -o"
            )


def run_study(
    study: Study,
    out: str | Path | None,
    *,
    executor: Executor | None = None,
    progress: bool | None = None,
    report: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> StudyResult:
    """Evaluate every task of ``study`` not yet in ``out/results.jsonl``, then summarise.

    Parameters
    ----------
    study : Study
        The loaded study (:func:`lmorph.study.load_study`).
    out : path or None
        The study folder (created; an earlier run of the same study there resumes), or None
        to keep the rows in memory (nothing written, no report).
    executor : Executor, optional
        Where to evaluate (default: serial in this process); see
        :func:`lmorph.study.executors.make_executor`.
    progress : bool, optional
        Show a progress bar with rate and time left (None: on a terminal only).
    report : bool
        With ``out``: write ``summary.json`` and ``report.html`` at the end.
    on_row : callable, optional
        Called with each new row after it is kept (tests use it).

    Returns
    -------
    StudyResult
        The rows in the plan's order and the summary.

    Raises
    ------
    ConfigError
        ``out`` holds another study's results, or is in use.
    """
    from tqdm import tqdm

    from lmorph.study.executors import SerialExecutor

    tasks = plan(study)
    known = {spec.task for spec in tasks}
    with contextlib.ExitStack() as stack:
        log: ResultsLog | _MemoryLog
        if out is None:
            log = _MemoryLog()
        else:
            out = make_dir(out, "study folder")
            check_own_folder(out, "study.json", "lmorph study")  # before the lock file is made
            stack.enter_context(FolderLock(out, "lmorph study"))
            _check_study_file(out, study)
            log = stack.enter_context(ResultsLog(out / "results.jsonl"))
        stray = [t for t in log.rows if t not in known]
        if stray:
            raise ConfigError(f"{log.path}: row {stray[0]!r} is not a task of this study")
        _check_rows(log, tasks)
        pending = [spec for spec in tasks if spec.task not in log]
        resumed = len(tasks) - len(pending)
        ex = executor if executor is not None else SerialExecutor()
        bar = tqdm(
            total=len(tasks),
            initial=resumed,
            desc=f"lmorph study {study.name}",
            unit="net",
            file=sys.stderr,
            smoothing=0.05,
            dynamic_ncols=True,
            disable=(not progress) if progress is not None else None,
        )
        futures: dict[Future, str] = {}
        try:
            for spec in pending:
                futures[ex.submit(_run_task, spec)] = spec.task
                if isinstance(ex, SerialExecutor):
                    _drain(futures, log, bar, on_row, block=False)
            while futures:
                _drain(futures, log, bar, on_row, block=True)
        except BaseException:
            for f in futures:
                f.cancel()
            raise
        finally:
            bar.close()
        rows = [log.rows[spec.task] for spec in tasks]
    summary = summarize(study, rows)
    if report and out is not None:
        write_atomic(out / "summary.json", json.dumps(summary, indent=1) + "\n")
        from lmorph.study.report import write_study_report

        with atomic_path(out / "report.html") as tmp:
            write_study_report(tmp, study, rows, summary)
    return StudyResult(path=out, ran=len(pending), resumed=resumed, rows=rows, summary=summary)


def _drain(
    futures: dict[Future, str],
    log: ResultsLog | _MemoryLog,
    bar: Any,
    on_row: Callable[[dict[str, Any]], None] | None,
    *,
    block: bool,
) -> None:
    done = [f for f in futures if f.done()]
    if not done and block:
        done = list(wait(list(futures), return_when=FIRST_COMPLETED).done)
    for f in done:
        task = futures.pop(f)
        row = f.result()  # a bug in an evaluation stops the study (rows so far are kept)
        if row.get("task") != task:
            raise RuntimeError(f"evaluation of {task} returned a row for {row.get('task')}")
        log.append(row)
        bar.update(1)
        if on_row is not None:
            on_row(row)


def _paired_tests(
    variant: str,
    grown: list[dict[str, Any]],
    by_fam: dict[str, list[dict[str, Any]]],
    metrics: list[Any],
    families: Sequence[str],
) -> list[dict[str, Any]]:
    """Grown network i against random network i (built ``like=`` it), per family and metric.

    Pairs are matched by ``index``; every index of the grown rows must have its partner.
    """
    out: list[dict[str, Any]] = []
    g_by = {r["index"]: r for r in grown}
    order = sorted(g_by)
    for fam in (f for f in families if f in RANDOM_FAMILIES):
        o_by = {r["index"]: r for r in by_fam[fam]}
        if set(o_by) != set(g_by):
            raise ValueError(
                f"variant {variant!r}: {fam} rows do not pair one for one with the grown rows"
            )
        for m in metrics:
            g = [m.value(g_by[i]) for i in order]
            o = [m.value(o_by[i]) for i in order]
            test: dict[str, Any]
            if m.kind == "binary":
                test = {"test": "mcnemar_exact", **compare_paired_binary(g, o)}
                better = test["difference"]
            else:
                test = {
                    "test": "wilcoxon_signed_rank",
                    **compare_paired_continuous(g, o, higher_is_better=m.higher_is_better),
                }
                better = test["r"] or 0.0
            out.append(
                {
                    "variant": variant,
                    "metric": m.key,
                    "label": m.label,
                    "grown_vs": fam,
                    **test,
                    "_better": better,
                }
            )
    return out


def _unpaired(grown: list[dict[str, Any]], other: list[dict[str, Any]], m: Metric) -> dict:
    """The unpaired test of metric ``m`` between two groups of rows (``grown`` first: the
    effect is positive when it is better), with ``_better`` for :func:`_holm_and_favours`."""
    g = [m.value(r) for r in grown]
    o = [m.value(r) for r in other]
    if m.kind == "binary":
        k1, k2 = sum(bool(v) for v in g), sum(bool(v) for v in o)
        test: dict[str, Any] = {
            "test": "fisher_exact",
            **compare_binary(k1, len(g), k2, len(o)),
            "grown": k1 / len(g) if g else None,
            "other": k2 / len(o) if o else None,
            "n_grown": len(g),
            "n_other": len(o),
        }
        return {**test, "_better": test["difference"]}
    test = {
        "test": "mann_whitney_u",
        **compare_continuous(g, o, higher_is_better=m.higher_is_better),
        "grown": describe(g)["median"],
        "other": describe(o)["median"],
    }
    return {**test, "_better": test["delta"] or 0.0}


def _contrasts(
    pairs: tuple[tuple[str, str], ...], rows: list[dict[str, Any]], metrics: list[Metric]
) -> list[dict[str, Any]]:
    """``study.contrasts``: every metric compared between two groups ``variant/family``
    (unpaired, like the grown-against-random comparisons; ``grown`` is the first group,
    ``grown_vs`` the second), Holm-corrected as their own family of tests."""
    out = _contrasts_raw(pairs, rows, metrics)
    for c in out:
        del c["contrast"]
    _holm_and_favours(out)
    for c in out:  # "grown" means the first group here: name it
        if c["favours"] == "grown":
            c["favours"] = c["variant"]
    return out


def _holm_and_favours(comparisons: list[dict[str, Any]]) -> None:
    """Holm over this family of tests (``p_holm``), then ``favours`` (at p_holm < 0.05)."""
    valid = [c for c in comparisons if c.get("p") is not None]
    for c, p in zip(valid, holm([c["p"] for c in valid]), strict=True):
        c["p_holm"] = p
    for c in comparisons:
        better = c.pop("_better")
        ph = c.get("p_holm")
        c["favours"] = (
            "neither"
            if ph is None or ph >= 0.05 or better == 0
            else "grown"
            if better > 0
            else c["grown_vs"]
        )


def _curve_summary(curves: list[Any]) -> dict[str, Any]:
    """Median and quartiles, level by level, of the rows' noise curves (failed runs left out)."""
    good = [c for c in curves if isinstance(c, list) and c and None not in c]
    if not good or len({len(c) for c in good}) != 1:
        return {"n": len(good), "median": None, "q1": None, "q3": None}
    import numpy as np

    arr = np.asarray(good, dtype=float)
    q1, med, q3 = np.quantile(arr, [0.25, 0.5, 0.75], axis=0)
    return {"n": len(good), "median": med.tolist(), "q1": q1.tolist(), "q3": q3.tolist()}


def _diagnostics_summary(by_fam: dict[str, list[dict[str, Any]]], task: Task) -> dict[str, Any]:
    """Per family (and all families pooled, ``"all"``): over the trained networks, Spearman's ρ
    (and the AUC) of each diagnostic with success, and success rates in bins of it
    (the task's :attr:`~lmorph.tasks.Task.diagnostic_bins`)."""
    out: dict[str, Any] = {}
    groups = dict(by_fam)
    if len(by_fam) > 1:
        groups["all"] = [r for rs in by_fam.values() for r in rs]
    for fam, rs in groups.items():
        trained = [r for r in rs if r.get("trained")]
        ok = [bool(task.value(r, task.success)) for r in trained]
        entry: dict[str, Any] = {"trained": len(trained), "success": sum(ok)}
        for key, edges in task.diagnostic_bins.items():
            vals = [task.value(r, key) for r in trained]
            entry[key] = {
                "describe": describe(vals),
                "vs_success": rank_correlation(vals, ok),
                "bins": binned_rates(vals, ok, edges),
            }
        out[fam] = entry
    return out


def _metric_summary(m: Metric, rs: list[dict[str, Any]]) -> dict[str, Any]:
    """A metric over a group's rows: a rate with its Wilson interval, a curve level by
    level, or the median and quartiles."""
    vals = [m.value(r) for r in rs]
    if m.kind == "binary":
        k = sum(bool(v) for v in vals)
        lo, hi = wilson(k, len(vals))
        return {"k": k, "n": len(vals), "rate": k / len(vals) if vals else None, "ci": [lo, hi]}
    if m.kind == "curve":
        return _curve_summary(vals)
    return describe(vals)


def task_rows(rows: list[dict[str, Any]], instance: TaskInstance) -> list[dict[str, Any]]:
    """The rows as task ``instance`` sees them: a named task's fields (the row's ``"tasks"``)
    over the row's identity; a flat evaluation's rows as they are."""
    out = []
    for r in rows:
        named = (r.get("tasks") or {}).get(instance.name)
        if named is None:
            out.append(r)
        else:
            out.append({**{k: v for k, v in r.items() if k != "tasks"}, **named})
    return out


def _task_summaries(
    study: Study, rows: list[dict[str, Any]]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """``summary["tasks"]``: per task instance and group ``variant/family``, its success
    rate (``rate``, Wilson ``low``/``high``, ``k``, ``n``) and each declared metric's summary;
    and the per-task comparisons (grown network i against its random partner i, paired;
    ``study.contrasts`` on the success rate, unpaired), Holm over each task's own tests."""
    s = study.settings
    out: dict[str, Any] = {}
    comparisons: list[dict[str, Any]] = []
    for inst in study.flat + study.tasks:
        task = inst.task
        view = task_rows(rows, inst)
        succ = Metric.of(task.name, task.metric(task.success))
        metrics = [Metric.of(task.name, m) for m in task.metrics]
        entry: dict[str, Any] = {}
        for variant in study.variants:
            by_fam: dict[str, list[dict[str, Any]]] = {
                f: [r for r in view if r["variant"] == variant and r["family"] == f]
                for f in s.families
            }
            for fam, rs in by_fam.items():
                rate = _metric_summary(succ, rs)
                group: dict[str, Any] = {
                    "success": {
                        "rate": rate["rate"],
                        "low": rate["ci"][0],
                        "high": rate["ci"][1],
                        "k": rate["k"],
                        "n": rate["n"],
                    }
                }
                for m in metrics:
                    if m.key != "success":
                        group[m.key] = _metric_summary(m, rs)
                entry[f"{variant}/{fam}"] = group
            tested = [succ, *(m for m in metrics if m.spec and m.spec.tested and m != succ)]
            if "grown" in by_fam:
                for c in _paired_tests(variant, by_fam["grown"], by_fam, tested, s.families):
                    comparisons.append({"task": inst.name, **c})
        for c in _contrasts_raw(s.contrasts, view, [succ]):
            comparisons.append({"task": inst.name, **c})
        out[inst.name] = entry
    for inst in study.flat + study.tasks:  # each task's tests are their own Holm family
        _holm_and_favours([c for c in comparisons if c["task"] == inst.name])
    for c in comparisons:
        if c.get("contrast") and c["favours"] == "grown":
            c["favours"] = c["variant"]
    return out, comparisons


def _contrasts_raw(
    pairs: tuple[tuple[str, str], ...], rows: list[dict[str, Any]], metrics: list[Metric]
) -> list[dict[str, Any]]:
    """The unpaired tests of ``study.contrasts`` before Holm (see :func:`_contrasts`)."""
    out: list[dict[str, Any]] = []
    for first, second in pairs:
        a, b = ([r for r in rows if f"{r['variant']}/{r['family']}" == g] for g in (first, second))
        for m in metrics:
            out.append(
                {
                    "variant": first,
                    "metric": m.key,
                    "label": m.label,
                    "grown_vs": second,
                    "contrast": True,
                    **_unpaired(a, b, m),
                }
            )
    return out


def summarize(study: Study, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The statistics of a study's rows (``summary.json``); see :mod:`lmorph.study.stats`."""
    s = study.settings
    flat = [i.task for i in study.flat]
    names = [t.name for t in flat]
    metrics = task_metrics(names, tested=True)
    described = task_metrics(names, tested=False)
    families: dict[str, Any] = {}
    diagnostics: dict[str, Any] = {}
    comparisons: list[dict[str, Any]] = []
    paired: list[dict[str, Any]] = []
    for variant in study.variants:
        by_fam: dict[str, list[dict[str, Any]]] = {
            f: [r for r in rows if r["variant"] == variant and r["family"] == f] for f in s.families
        }
        fam_out: dict[str, Any] = {}
        for fam, rs in by_fam.items():
            entry: dict[str, Any] = {"n": len(rs)}
            sizes = [r["springs"] for r in rs if r["springs"] is not None]
            entry["springs"] = describe(sizes)
            entry["masses"] = describe([r["masses"] for r in rs if r["masses"] is not None])
            for m in described + metrics:
                entry[m.key] = _metric_summary(m, rs)
            fam_out[fam] = entry
        families[variant] = fam_out
        for t in (t for t in flat if t.diagnostic_bins):
            diagnostics.setdefault(variant, {}).update(_diagnostics_summary(by_fam, t))
        if "grown" not in by_fam:
            continue  # unmatched random networks only (random.masses): nothing to compare
        grown = by_fam["grown"]
        for fam in (f for f in s.families if f in RANDOM_FAMILIES):
            other = by_fam[fam]
            for m in metrics:
                comparisons.append(
                    {
                        "variant": variant,
                        "metric": m.key,
                        "label": m.label,
                        "grown_vs": fam,
                        **_unpaired(grown, other, m),
                    }
                )
        paired.extend(_paired_tests(variant, grown, by_fam, metrics, s.families))
    for family in (comparisons, paired):
        _holm_and_favours(family)
    contrasts = _contrasts(s.contrasts, rows, metrics)
    # the sign tests in place of the signed-rank tests: the same family, its own Holm
    alt = [c for c in paired if c.get("p") is not None]
    alt_p = [c["sign_p"] if c["test"] == "wilcoxon_signed_rank" else c["p"] for c in alt]
    for c, ph in zip(alt, holm(alt_p), strict=True):
        if c["test"] == "wilcoxon_signed_rank":
            c["sign_p_holm"] = ph
    baselines: dict[str, Any] = {}
    plain_baselines: dict[str, Any] = {}
    r = study.file.reservoir
    with_baseline = [i for i in study.flat if i.task.no_body is not None]
    if with_baseline:
        for variant, experiment in study.experiments.items():
            dt = float(experiment.physics.dt)
            baselines[variant] = {
                i.name: i.task.no_body(i.config, dt, r.readout)  # type: ignore[misc]
                for i in with_baseline
            }
            plain_baselines[variant] = {
                i.name: i.task.no_body(i.config, dt, "plain")  # type: ignore[misc]
                for i in with_baseline
            }
    tasks, task_comparisons = _task_summaries(study, rows)
    from lmorph.study.primary import primary_family, secondary_power

    for family in (comparisons, paired, contrasts):
        secondary_power(family, s.effect)
    for inst in study.flat + study.tasks:
        secondary_power([c for c in task_comparisons if c["task"] == inst.name], s.effect)
    return {
        "study": study.name,
        "fingerprint": study.fingerprint,
        "networks_per_family": s.networks,
        "variants": list(study.variants),
        "families": families,
        "comparisons": comparisons,
        "paired_comparisons": paired,
        "contrasts": contrasts,
        "no_body_nmse": baselines,
        "no_body_plain_nmse": plain_baselines,
        "readout": r.readout,
        "noise_levels": list(r.noise),
        "beat_ratio": r.beat_ratio,
        "diagnostics": diagnostics,
        "tasks": tasks,
        "task_comparisons": task_comparisons,
        "primary": primary_family(study, rows),
        "effect": s.effect,
        "rows": len(rows),
        "seconds_per_network": describe([r.get("time_s") for r in rows])["mean"],
        "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
