"""Fitness of a genome: the base experiment on K networks grown from it, through the study's
evaluation seam (:func:`lmorph.study.evaluate`).

Generation g's K network seeds are ``lmorph.seeds.child_seed(seed, "evolve.genome", g, k)``
(k < K), the same for every genome of the generation (common random numbers: genomes are
compared on the same networks' seeds), new in every generation (no genome is tuned to a fixed
set of seeds). A genome's :class:`Fitness` pools every generation it was evaluated in (elites are
evaluated again each generation they survive). The score, highest best::

    score = success_rate + 0.1·held_rate + 0.01·(1 − min(median error, 1)) − infeasible_rate

success first (with K ≤ 10 one more success outweighs any tie-breaker), then holding control,
then the median free-run shape error / scale of the networks that held (1 when none held);
networks that cannot be grown or fall outside the size range count as infeasible.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Protocol

from lmorph import seeds
from lmorph.config import merge
from lmorph.study.evaluate import EvaluationSpec, RandomSection

if TYPE_CHECKING:
    from lmorph.evolve.config import Evolution

#: Row fields summarised (median over the networks) in each genome's diagnostics
#: (docs/study.md, "Diagnostics"): ``pose_sensitivity`` gives the two medians of its two
#: numbers, ``pose_sensitivity_min`` the median of the smaller of each row's two.
DIAGNOSTICS: tuple[str, ...] = (
    "masses",
    "springs",
    "train_nrmse",
    "free_rel_rmse",
    "max_drift",
    "worst_recovery",
    "pose_sensitivity",
    "pose_sensitivity_min",
    "readout_norm",
    "blow_gain",
    "field_divergence",
)


class Candidate(Protocol):
    """What the search evaluates: a grammar :class:`~lmorph.evolve.genome.Genome` or a
    :class:`~lmorph.evolve.generator.GeneratorGenome`."""

    @property
    def key(self) -> str: ...

    def tables(self, max_symbols: int = ...) -> dict[str, Any]: ...

    def to_json(self) -> dict[str, Any]: ...


def generation_seeds(seed: int, generation: int, k: int) -> list[int]:
    """The K network seeds of a generation (module docstring)."""
    return [seeds.child_seed(seed, "evolve.genome", generation, i) for i in range(k)]


def final_seeds(seed: int, k: int) -> list[int]:
    """The network seeds of the final round (stream ``"evolve.final"``)."""
    return [seeds.child_seed(seed, "evolve.final", i) for i in range(k)]


def specs(
    candidate: Candidate, evo: Evolution, net_seeds: Sequence[int], *, task: str
) -> list[EvaluationSpec]:
    """The closed-loop evaluations of ``candidate`` on the networks of ``net_seeds``, on
    ``evo``'s base experiment and within its size ranges (tasks ``TASK/KK``)."""
    from lmorph.evolve.generator import GeneratorGenome

    s = evo.settings
    masses, springs = s.masses, s.springs
    family, random = "grown", RandomSection()
    experiment = merge(dict(evo.base), candidate.tables(s.max_symbols))
    if isinstance(candidate, GeneratorGenome):
        family, random = candidate.family, candidate.random_section()
    return [
        EvaluationSpec(
            experiment=experiment,
            seed=int(s),
            family=family,
            evaluations=("closed_loop",),
            random=random,
            masses=masses,
            springs=springs,
            task=f"{task}/{k:02d}",
            variant="evolve",
            index=k,
        )
        for k, s in enumerate(net_seeds)
    ]


@dataclass(frozen=True)
class Fitness:
    """Pooled results of a genome over the networks it was evaluated on.

    Attributes:
        networks: networks evaluated; feasible: grown within the size range; success,
            held: networks that succeeded / held control; errors: free-run shape errors /
            scale of the networks that held.
    """

    networks: int = 0
    feasible: int = 0
    success: int = 0
    held: int = 0
    errors: tuple[float, ...] = ()

    @classmethod
    def of(cls, rows: Sequence[Mapping[str, Any]]) -> Fitness:
        """The fitness of evaluation rows (:meth:`lmorph.study.Evaluation.to_row`)."""
        feasible = [r for r in rows if r.get("error") is None and r.get("trained") is not None]
        return cls(
            networks=len(rows),
            feasible=len(feasible),
            success=sum(bool(r.get("success")) for r in rows),
            held=sum(bool(r.get("held_control")) for r in rows),
            errors=tuple(
                float(r["free_rel_rmse"])
                for r in rows
                if r.get("held_control") and r.get("free_rel_rmse") is not None
            ),
        )

    def __add__(self, other: Fitness) -> Fitness:
        return replace(
            self,
            networks=self.networks + other.networks,
            feasible=self.feasible + other.feasible,
            success=self.success + other.success,
            held=self.held + other.held,
            errors=self.errors + other.errors,
        )

    @property
    def success_rate(self) -> float:
        return self.success / self.networks if self.networks else 0.0

    @property
    def median_error(self) -> float:
        return statistics.median(self.errors) if self.errors else 1.0

    @property
    def score(self) -> float:
        if not self.networks:
            return -math.inf
        n = self.networks
        return (
            self.success / n
            + 0.1 * self.held / n
            + 0.01 * (1.0 - min(self.median_error, 1.0))
            - (n - self.feasible) / n
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "networks": self.networks,
            "feasible": self.feasible,
            "success": self.success,
            "held": self.held,
            "success_rate": self.success_rate,
            "median_error": self.median_error,
            "score": self.score,
        }


def _median(vals: Sequence[Any]) -> float | None:
    finite = [float(v) for v in vals if isinstance(v, int | float) and math.isfinite(float(v))]
    return statistics.median(finite) if finite else None


def diagnostics(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Median over the rows of every :data:`DIAGNOSTICS` field they have (a list of two
    medians for ``pose_sensitivity``)."""
    from lmorph.study.stats import row_value

    out: dict[str, Any] = {}
    for name in DIAGNOSTICS:
        if name == "pose_sensitivity_min":
            if any("pose_sensitivity" in r for r in rows):
                out[name] = _median([row_value(dict(r), name) for r in rows])
            continue
        if not any(name in r for r in rows):
            continue
        if name == "pose_sensitivity":
            meds = [_median([row_value(dict(r), f"{name}_{j}") for r in rows]) for j in (1, 2)]
            out[name] = None if None in meds else meds
        else:
            out[name] = _median([r.get(name) for r in rows])
    return out
