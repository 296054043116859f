"""``lmorph.study(...)``: a study from Python, in memory or into a folder as ``lmorph study``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lmorph.study.config import Study, load_study
from lmorph.study.executors import make_executor
from lmorph.study.runner import StudyResult, run_study


def study(
    source: str | Path | Study,
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    overrides: Sequence[str] = (),
    progress: bool = False,
) -> StudyResult:
    """Run a study: grown against random networks, every network evaluated, the statistics.

    Parameters
    ----------
    source : path or Study
        A study file (docs/study.md) or a study already loaded (:func:`load_study`).
    out : path, optional
        A study folder, written as ``lmorph study -o`` writes it (``results.jsonl``,
        ``summary.json``, ``report.html``); an earlier run of the same study there resumes.
        None: the rows are kept in memory and nothing is written.
    workers : int, optional
        Local worker processes (None: all cores; 1: serial, in this process).
    scheduler : str, optional
        A Dask scheduler address in place of local workers (``lmorph[dask]``).
    overrides : sequence of str
        ``--set key.path=value`` texts applied to the study file (with a path ``source``).
    progress : bool
        Show a progress bar.

    Returns
    -------
    StudyResult
        The rows (:attr:`StudyResult.records` typed, :meth:`StudyResult.to_frame` a
        DataFrame) and the summary.
    """
    if isinstance(source, Study):
        if overrides:
            raise TypeError("overrides apply to a study file, not to a loaded Study")
        loaded = source
    else:
        loaded = load_study(source, overrides=tuple(overrides))
    with make_executor(workers, scheduler) as (executor, _):
        return run_study(loaded, out, executor=executor, progress=progress)
