"""Population studies: grown versus random networks, at scale (docs/study.md).

>>> from lmorph.study import load_study, make_executor, run_study
>>> study = load_study("examples/study/grown_vs_random.toml")  # doctest: +SKIP
>>> with make_executor(workers=2) as (executor, _):  # doctest: +SKIP
...     result = run_study(study, "runs/study", executor=executor)
"""

import sys as _sys
import types as _types
from pathlib import Path
from typing import Any

from lmorph.study.config import Study, StudyFile, build_study, load_study
from lmorph.study.evaluate import (
    FAMILIES,
    BenchmarkScore,
    BenchmarkSection,
    ClosedLoop,
    Evaluation,
    EvaluationSpec,
    RandomSection,
    ReservoirSection,
    derived_seeds,
    evaluate,
    evaluation_experiment,
)
from lmorph.study.executors import SerialExecutor, make_executor
from lmorph.study.facade import study
from lmorph.study.results import ResultsLog, read_rows
from lmorph.study.runner import StudyResult, network_seeds, plan, run_study, summarize


def __getattr__(name: str) -> object:
    if name == "EVALUATIONS":  # the registered tasks (lmorph.tasks.names())
        from lmorph.tasks import names

        return tuple(names())
    raise AttributeError(name)


__all__ = [
    "FAMILIES",
    "BenchmarkScore",
    "BenchmarkSection",
    "ClosedLoop",
    "Evaluation",
    "EvaluationSpec",
    "RandomSection",
    "ReservoirSection",
    "ResultsLog",
    "SerialExecutor",
    "Study",
    "StudyFile",
    "StudyResult",
    "build_study",
    "derived_seeds",
    "evaluate",
    "evaluation_experiment",
    "load_study",
    "make_executor",
    "network_seeds",
    "plan",
    "read_rows",
    "run_study",
    "study",
    "summarize",
]


class _StudyPackage(_types.ModuleType):
    """``lmorph.study`` is a package and a function: ``lmorph.study("study.toml")`` runs
    :func:`lmorph.study.facade.study`."""

    def __call__(
        self, source: str | Path | Study, **options: Any
    ) -> StudyResult:  # the façade's signature: see lmorph.study.facade.study
        return study(source, **options)


_sys.modules[__name__].__class__ = _StudyPackage
