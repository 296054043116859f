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

With training tasks (``evolve.tasks``) the success rate is the objective
(:data:`OBJECTIVES`, ``evolve.aggregate``) of the tasks' success rates, holding control and the
error come from the first task that records them, and each ``evolve.costs`` entry subtracts
its coefficient times the metric's median. Genomes are ranked by :func:`rank` (selection,
elitism, the final round and the results alike).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Mapping, Sequence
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
    evaluations: tuple[str, ...] = () if evo.train else ("closed_loop",)
    family, random = "grown", RandomSection()
    experiment = merge(dict(evo.base), candidate.tables(s.max_symbols))
    if isinstance(candidate, GeneratorGenome):
        family, random = candidate.family, candidate.random_section()
    return [
        EvaluationSpec(
            experiment=experiment,
            seed=int(s),
            family=family,
            evaluations=evaluations,
            tasks=evo.train,
            random=random,
            masses=masses,
            springs=springs,
            task=f"{task}/{k:02d}",
            variant="evolve",
            index=k,
        )
        for k, s in enumerate(net_seeds)
    ]


#: An objective: the training tasks' success rates and their weights -> one rate in [0, 1].
Objective = Callable[[Sequence[float], Sequence[float]], float]
#: The registered objectives (``evolve.aggregate``).
OBJECTIVES: dict[str, Objective] = {}


def objective(name: str) -> Callable[[Objective], Objective]:
    """Decorator: register an objective under ``name``."""

    def add(fn: Objective) -> Objective:
        OBJECTIVES[name] = fn
        return fn

    return add


@objective("mean")
def _mean(rates: Sequence[float], weights: Sequence[float]) -> float:
    return sum(rates) / len(rates)


@objective("min")
def _min(rates: Sequence[float], weights: Sequence[float]) -> float:
    return min(rates)


@objective("weighted")
def _weighted(rates: Sequence[float], weights: Sequence[float]) -> float:
    return sum(w * r for w, r in zip(weights, rates, strict=True)) / sum(weights)


@dataclass(frozen=True)
class Fitness:
    """Pooled results of a genome over the networks it was evaluated on.

    Attributes:
        networks: networks evaluated; feasible: grown within the size range; success,
            held: networks that succeeded (on every training task) / held control; errors:
            free-run shape errors / scale of the networks that held.
        tasks: per training task (name, successes); empty: the closed-loop task alone.
        objective, weights: the objective (:data:`OBJECTIVES`) and the tasks' weights.
        costs: per cost (``TASK.METRIC``, coefficient, the metric's values).
    """

    networks: int = 0
    feasible: int = 0
    success: int = 0
    held: int = 0
    errors: tuple[float, ...] = ()
    tasks: tuple[tuple[str, int], ...] = ()
    objective: str = "mean"
    weights: tuple[float, ...] = ()
    costs: tuple[tuple[str, float, tuple[float, ...]], ...] = ()

    @classmethod
    def of(cls, rows: Sequence[Mapping[str, Any]], evo: Evolution | None = None) -> Fitness:
        """The fitness of evaluation rows (:meth:`lmorph.study.Evaluation.to_row`) under
        ``evo``'s training tasks, objective and costs (None: the closed-loop task's flat
        fields)."""
        if evo is None or not evo.train:
            feasible = [r for r in rows if r.get("error") is None and r.get("trained") is not None]
            flat = list(rows)
            return cls(
                networks=len(rows),
                feasible=len(feasible),
                success=sum(bool(r.get("success")) for r in rows),
                held=sum(bool(r.get("held_control")) for r in flat),
                errors=_errors(flat),
            )
        s = evo.settings
        fields = [
            {i.name: dict(r.get("tasks", {}).get(i.name) or {}) for i in evo.train} for r in rows
        ]
        ok = [[bool(f[i.name].get(i.task.success)) for i in evo.train] for f in fields]
        control = next(
            (i.name for i in evo.train if any("held_control" in f[i.name] for f in fields)), None
        )
        flat = [f[control] for f in fields] if control is not None else []
        costs = []
        for key, c in sorted(s.costs.items()):
            name, _, metric = key.partition(".")
            inst = next(i for i in evo.train if i.name == name)
            spec = inst.task.metric(metric)
            vals = [spec.value(f[name]) for f in fields]
            costs.append((key, c, tuple(float(v) for v in vals if _finite(v))))
        return cls(
            networks=len(rows),
            feasible=sum(r.get("error") is None for r in rows),
            success=sum(all(o) for o in ok),
            held=sum(bool(f.get("held_control")) for f in flat),
            errors=_errors(flat),
            tasks=tuple((i.name, sum(o[k] for o in ok)) for k, i in enumerate(evo.train)),
            objective=s.aggregate,
            weights=tuple(float(s.weights.get(i.name, 1.0)) for i in evo.train),
            costs=tuple(costs),
        )

    def __add__(self, other: Fitness) -> Fitness:
        if not self.tasks or not other.tasks:
            tasks = self.tasks or other.tasks
        else:
            tasks = tuple(
                (n, k + k2) for (n, k), (_n, k2) in zip(self.tasks, other.tasks, strict=True)
            )
        if not self.costs or not other.costs:
            costs = self.costs or other.costs
        else:
            costs = tuple(
                (key, c, v + v2)
                for (key, c, v), (_k, _c, v2) in zip(self.costs, other.costs, strict=True)
            )
        return replace(
            self,
            networks=self.networks + other.networks,
            feasible=self.feasible + other.feasible,
            success=self.success + other.success,
            held=self.held + other.held,
            errors=self.errors + other.errors,
            tasks=tasks,
            objective=self.objective if self.tasks else other.objective,
            weights=self.weights or other.weights,
            costs=costs,
        )

    @property
    def success_rate(self) -> float:
        """The objective of the training tasks' success rates (the closed-loop task alone:
        its success rate)."""
        if not self.networks:
            return 0.0
        if not self.tasks:
            return self.success / self.networks
        rates = [k / self.networks for _n, k in self.tasks]
        return OBJECTIVES[self.objective](rates, self.weights)

    @property
    def median_error(self) -> float:
        return statistics.median(self.errors) if self.errors else 1.0

    @property
    def cost(self) -> float:
        """Σ coefficient × the metric's median over the costs (0 without costs)."""
        return sum(c * statistics.median(v) for _k, c, v in self.costs if v)

    @property
    def score(self) -> float:
        if not self.networks:
            return -math.inf
        n = self.networks
        return (
            self.success_rate
            + 0.1 * self.held / n
            + 0.01 * (1.0 - min(self.median_error, 1.0))
            - (n - self.feasible) / n
            - self.cost
        )

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "networks": self.networks,
            "feasible": self.feasible,
            "success": self.success,
            "held": self.held,
            "success_rate": self.success_rate,
            "median_error": self.median_error,
            "score": self.score,
        }
        if self.tasks:
            n = self.networks
            out["objective"] = self.objective
            out["tasks"] = {
                name: {"success": k, "success_rate": k / n if n else 0.0, "weight": w}
                for (name, k), w in zip(self.tasks, self.weights, strict=True)
            }
        if self.costs:
            out["costs"] = {
                key: {"coefficient": c, "median": statistics.median(v) if v else None}
                for key, c, v in self.costs
            }
            out["cost"] = self.cost
        return out

    def state(self) -> dict[str, Any]:
        """Everything needed to pool further (a checkpoint's ``fitness``)."""
        out: dict[str, Any] = {
            "networks": self.networks,
            "feasible": self.feasible,
            "success": self.success,
            "held": self.held,
            "errors": list(self.errors),
        }
        if self.tasks:
            out["tasks"] = [list(t) for t in self.tasks]
            out["objective"] = self.objective
            out["weights"] = list(self.weights)
        if self.costs:
            out["costs"] = [[k, c, list(v)] for k, c, v in self.costs]
        return out

    @classmethod
    def from_state(cls, f: Mapping[str, Any]) -> Fitness:
        return cls(
            networks=f["networks"],
            feasible=f["feasible"],
            success=f["success"],
            held=f["held"],
            errors=tuple(f["errors"]),
            tasks=tuple((str(n), int(k)) for n, k in f.get("tasks", ())),
            objective=str(f.get("objective", "mean")),
            weights=tuple(float(w) for w in f.get("weights", ())),
            costs=tuple((str(k), float(c), tuple(v)) for k, c, v in f.get("costs", ())),
        )


def rank(pooled: Mapping[str, Any]) -> tuple[float, float]:
    """The ranking of genomes, used by selection, elitism, the final round and the results:
    the Wilson lower bound of the (objective's) success rate over the networks (more evidence
    ranks a rate higher), then the score. ``pooled``: :meth:`Fitness.to_json`."""
    from lmorph.study.stats import wilson

    n = pooled["networks"]
    if not n:
        return (-1.0, pooled["score"])
    k = pooled["success_rate"] * n if "tasks" in pooled else pooled["success"]
    return (wilson(k, n)[0], pooled["score"])


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(float(v))


def _errors(rows: Sequence[Mapping[str, Any]]) -> tuple[float, ...]:
    return tuple(
        float(r["free_rel_rmse"])
        for r in rows
        if r.get("held_control") and r.get("free_rel_rmse") is not None
    )


def _median(vals: Sequence[Any]) -> float | None:
    finite = [float(v) for v in vals if isinstance(v, int | float) and math.isfinite(float(v))]
    return statistics.median(finite) if finite else None


def _flat(row: Mapping[str, Any]) -> dict[str, Any]:
    """A row's own fields and, where it has none of that name, its task instances' fields
    (the first task first)."""
    out = dict(row)
    for fields in (row.get("tasks") or {}).values():
        for k, v in (fields or {}).items():
            out.setdefault(k, v)
    return out


def diagnostics(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Median over the rows of every :data:`DIAGNOSTICS` field they have (a list of two
    medians for ``pose_sensitivity``); with task instances, the first task's fields that the
    row itself does not have."""
    from lmorph.study.stats import row_value

    rows = [_flat(r) for r in rows]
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
