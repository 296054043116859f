"""``lmorph.evolve(...)``: an evolution from Python, into a folder as ``lmorph evolve``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lmorph.errors import ConfigError
from lmorph.evolve.config import Evolution, load_evolution
from lmorph.evolve.search import EvolutionResult, run_evolution

EVOLVE_MISSING = (
    "lmorph evolve needs DEAP, pycma and pyribs, an optional extra of lmorph: "
    "pip install 'lmorph[evolve]'"
)


def check_installed() -> None:
    """Raise :class:`ConfigError` naming the extra when DEAP, pycma or pyribs is missing."""
    try:
        import cma  # noqa: F401
        import deap  # noqa: F401
        import ribs  # noqa: F401
    except ImportError:
        raise ConfigError(EVOLVE_MISSING) from None


def evolve(
    source: str | Path | Evolution,
    *,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    overrides: Sequence[str] = (),
    seed: int | None = None,
    progress: bool = False,
) -> EvolutionResult:
    """Run (or resume) an evolution of grammars into ``out``, as ``lmorph evolve -o`` does.

    Parameters
    ----------
    source : path or Evolution
        An evolution file (docs/evolution.md) or one already loaded (:func:`load_evolution`).
    out : path
        The evolution folder: ``history.jsonl``, a checkpoint per generation (rerunning
        resumes), ``summary.json``, ``report.html`` and ``best/``.
    workers : int, optional
        Local worker processes (None: all cores; 1: serial, in this process).
    scheduler : str, optional
        A Dask scheduler address in place of local workers (``lmorph[dask]``).
    overrides : sequence of str
        ``--set key.path=value`` texts applied to the evolution file (with a path ``source``).
    seed : int, optional
        The run's seed in place of ``evolve.seed`` (with a path ``source``).
    progress : bool
        Show a progress bar.

    Returns
    -------
    EvolutionResult
        The generations, the best genome (:meth:`EvolutionResult.best_experiment` is its
        experiment) and the summary.
    """
    from lmorph.study.executors import make_executor

    check_installed()
    if isinstance(source, Evolution):
        if overrides or seed is not None:
            raise TypeError("overrides and seed apply to an evolution file, not to an Evolution")
        evo = source
    else:
        if seed is not None and seed < 0:
            raise ConfigError(f"seed {seed}: must be >= 0")
        evo = load_evolution(source, overrides=tuple(overrides), seed=seed)
    with make_executor(workers, scheduler) as (executor, _):
        return run_evolution(evo, out, executor=executor, progress=progress)
