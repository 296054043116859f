"""Evolving grammars (and, as the baseline, random generators) for morphological control.

>>> from lmorph.evolve import load_evolution, run_evolution
>>> evo = load_evolution("examples/evolve/small.toml")  # doctest: +SKIP
>>> result = run_evolution(evo, "runs/evolve-small")  # doctest: +SKIP

See docs/evolution.md: the genome, the operators, the fitness, the algorithms, the outputs.
"""

import sys as _sys
import types as _types
from pathlib import Path
from typing import Any

from lmorph.evolve.config import Evolution, EvolveFile, build_evolution, load_evolution
from lmorph.evolve.facade import evolve
from lmorph.evolve.fitness import Fitness, generation_seeds
from lmorph.evolve.generator import GeneratorGenome
from lmorph.evolve.genome import Arm, Genome, Rule, crossover, mutate, random_genome
from lmorph.evolve.history import HistoryRow
from lmorph.evolve.search import EvolutionResult, run_evolution

__all__ = [
    "Arm",
    "Evolution",
    "EvolutionResult",
    "EvolveFile",
    "Fitness",
    "GeneratorGenome",
    "Genome",
    "HistoryRow",
    "Rule",
    "build_evolution",
    "crossover",
    "evolve",
    "generation_seeds",
    "load_evolution",
    "mutate",
    "random_genome",
    "run_evolution",
]


class _EvolvePackage(_types.ModuleType):
    """``lmorph.evolve`` is a package and a function: ``lmorph.evolve("evolve.toml", out=DIR)``
    runs :func:`lmorph.evolve.facade.evolve`."""

    def __call__(self, source: str | Path | Evolution, **options: Any) -> EvolutionResult:
        return evolve(source, **options)


_sys.modules[__name__].__class__ = _EvolvePackage
