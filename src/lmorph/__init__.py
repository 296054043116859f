"""lmorph: L-system grown mass-spring networks for morphological computation.

The Python API (docs/api.md)::

    import lmorph
    exp = lmorph.load_experiment()                    # the paper's experiment, or a file
    exp = exp.with_overrides({"learning.cycles": 3})  # a new, validated Experiment
    net = lmorph.grow(exp, seed=38)                   # a Network
    res = exp.run(seed=38)                            # a RunResult, in memory (out=DIR writes)
    st = lmorph.study("examples/study/small.toml", workers=1)  # a StudyResult
    df = st.to_frame()                                # one typed row per evaluation
    ev = lmorph.evolve("examples/evolve/small.toml", out="runs/evolve", workers=2)

Names are imported when first used (PEP 562), so ``import lmorph`` and ``lmorph --help`` load
no numerical library.

Stability
---------
The public API is the names in ``__all__``, with the parameters and result attributes their
docstrings document, together with the ``lmorph`` command and the file formats (experiment,
study and evolution files; run directories, ``results.jsonl``, network JSON). Within a minor
version these only grow: a new parameter has a default, a new attribute or column is added
beside the old ones. A name or parameter is removed or renamed only after a release in which
it warns (``DeprecationWarning``). Everything else (modules and names not re-exported here,
names starting with ``_``) is internal and may change in any release. Numbers are part of the
contract too: the same file and seed give the same result bit for bit on one installation.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Public name -> (module, attribute); None: the name is the module itself.
_EXPORTS: dict[str, tuple[str, str | None]] = {
    "load_experiment": ("lmorph.config", "load_experiment"),
    "build_experiment": ("lmorph.config", "build_experiment"),
    "Experiment": ("lmorph.config", "Experiment"),
    "ExperimentConfig": ("lmorph.config", "ExperimentConfig"),
    "RunResult": ("lmorph.experiment", "RunResult"),
    "grow": ("lmorph.growth", "grow_network"),
    "Network": ("lmorph.network", "Network"),
    "random_network": ("lmorph.baselines", "random_network"),
    "study": ("lmorph.study", None),
    "load_study": ("lmorph.study", "load_study"),
    "StudyResult": ("lmorph.study", "StudyResult"),
    "StudyRow": ("lmorph.study.frame", "StudyRow"),
    "evolve": ("lmorph.evolve", None),
    "load_evolution": ("lmorph.evolve", "load_evolution"),
    "EvolutionResult": ("lmorph.evolve", "EvolutionResult"),
    "LmorphError": ("lmorph.errors", "LmorphError"),
    "ConfigError": ("lmorph.errors", "ConfigError"),
}

__all__ = [
    "ConfigError",
    "EvolutionResult",
    "Experiment",
    "ExperimentConfig",
    "LmorphError",
    "Network",
    "RunResult",
    "StudyResult",
    "StudyRow",
    "__version__",
    "build_experiment",
    "evolve",
    "grow",
    "load_evolution",
    "load_experiment",
    "load_study",
    "random_network",
    "study",
]

if TYPE_CHECKING:
    from lmorph import evolve, study
    from lmorph.baselines import random_network
    from lmorph.config import Experiment, ExperimentConfig, build_experiment, load_experiment
    from lmorph.errors import ConfigError, LmorphError
    from lmorph.evolve import EvolutionResult, load_evolution
    from lmorph.experiment import RunResult
    from lmorph.growth import grow_network as grow
    from lmorph.network import Network
    from lmorph.study import StudyResult, load_study
    from lmorph.study.frame import StudyRow


def __getattr__(name: str) -> Any:
    """Import a public name on first use (PEP 562)."""
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'lmorph' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    if attr is not None:
        value = getattr(value, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
