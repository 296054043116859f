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
from lmorph.study.evaluate import ClosedLoop, EvaluationSpec, RandomSection, evaluation_experiment
from lmorph.tasks import MetricSpec, Task

if TYPE_CHECKING:
    from lmorph.evolve.config import Evolution
    from lmorph.study.frame import StudyRow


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
    experiment, invalid = evaluation_experiment(
        merge(dict(evo.base), candidate.tables(s.max_symbols))
    )
    if isinstance(candidate, GeneratorGenome):
        family, random = candidate.family, candidate.random_section()
    return [
        EvaluationSpec(
            experiment=experiment,
            invalid=invalid,
            seed=int(s),
            family=family,
            evaluations=flat_evaluations(evo),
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


#: The task of an evolution without training tasks (``evolve.tasks``): the paper's closed loop.
DEFAULT_TASK = "closed_loop"


def flat_evaluations(evo: Evolution | None) -> tuple[str, ...]:
    """The tasks whose fields go flat into an evolution's network rows: none with training
    tasks (``evolve.tasks``: their fields go under the row's ``tasks``), else
    :data:`DEFAULT_TASK` (also for ``evo`` None)."""
    return () if evo is not None and evo.train else (DEFAULT_TASK,)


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
    def of(cls, rows: Sequence[StudyRow], evo: Evolution | None = None) -> Fitness:
        """The fitness of evaluation rows (:class:`lmorph.study.frame.StudyRow`) under
        ``evo``'s training tasks, objective and costs (None: the closed-loop task's flat
        fields)."""
        if evo is None or not evo.train:
            loops = [r.closed_loop for r in rows]
            return cls(
                networks=len(rows),
                feasible=sum(r.error is None and r.trained is not None for r in rows),
                success=sum(bool(r.success) for r in rows),
                held=sum(bool(r.held_control) for r in rows),
                errors=_errors(loops),
            )
        s = evo.settings
        train = evo.train
        ok = [
            [bool(i.task.value(r.task_fields(i.name), i.task.success)) for i in train] for r in rows
        ]
        # holding control and the error: from the first task that runs a closed loop
        control = next(
            (i.name for i in train if any(r.task_closed_loop(i.name) is not None for r in rows)),
            None,
        )
        loops = [r.task_closed_loop(control) for r in rows] if control is not None else []
        costs = []
        for key, c in sorted(s.costs.items()):
            name, _, metric = key.partition(".")
            inst = next(i for i in train if i.name == name)
            spec = inst.task.metric(metric)
            vals = [spec.value(r.task_fields(name)) for r in rows]
            costs.append((key, c, tuple(float(v) for v in vals if _finite(v))))
        return cls(
            networks=len(rows),
            feasible=sum(r.error is None for r in rows),
            success=sum(all(o) for o in ok),
            held=sum(bool(cl is not None and cl.held_control) for cl in loops),
            errors=_errors(loops),
            tasks=tuple((i.name, sum(o[k] for o in ok)) for k, i in enumerate(train)),
            objective=s.aggregate,
            weights=tuple(float(s.weights.get(i.name, 1.0)) for i in train),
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


def _errors(loops: Sequence[ClosedLoop | None]) -> tuple[float, ...]:
    """The free-run shape errors / scale of the networks that held control."""
    return tuple(
        float(cl.free_rel_rmse)
        for cl in loops
        if cl is not None and cl.held_control and cl.free_rel_rmse is not None
    )


def _median(vals: Sequence[Any]) -> float | None:
    finite = [float(v) for v in vals if isinstance(v, int | float) and math.isfinite(float(v))]
    return statistics.median(finite) if finite else None


#: A diagnostic: how it is read from a task's fields (a metric, the metrics that are the
#: components of one list-valued field, or a derived value).
_Reader = MetricSpec | tuple[MetricSpec, ...] | Callable[[Mapping[str, Any]], Any]


def _task_diagnostics(task: Task) -> dict[str, _Reader]:
    """A task's diagnostics, from its declarations: each number it records (every metric not
    a rate nor a curve; the components of a list-valued field as that field), then each
    derived value."""
    out: dict[str, _Reader] = {}
    for m in task.metrics:
        if m.binary or m.kind == "curve":
            continue
        if m.component is None:
            out[m.name] = m
        else:
            group = out.get(m.component[0], ())
            assert isinstance(group, tuple)
            out[m.component[0]] = tuple(sorted((*group, m), key=lambda x: x.component or ()))
    out.update(task.derived)
    return out


def _sources(evo: Evolution | None) -> list[tuple[str | None, Task]]:
    """Where an evolution's network rows keep each task's fields: ``(None, task)`` for the
    flat evaluations, ``(instance, task)`` for each training task, in order."""
    from lmorph.tasks import get

    train = evo.train if evo is not None else ()
    return [(None, get(n)) for n in flat_evaluations(evo)] + [(i.name, i.task) for i in train]


def diagnostic_names(evo: Evolution) -> list[str]:
    """The one-number diagnostics of ``evo``'s history rows (``[archive] descriptors``): the
    networks' ``masses`` and ``springs``, then each of its tasks' (:func:`diagnostics`)."""
    names = ["masses", "springs"]
    for _where, task in _sources(evo):
        for name, reader in _task_diagnostics(task).items():
            if not isinstance(reader, tuple) and name not in names:
                names.append(name)
    return names


def diagnostics(rows: Sequence[StudyRow], evo: Evolution | None = None) -> dict[str, Any]:
    """Medians over the rows of the networks' size (``masses``, ``springs``) and of every
    diagnostic the evolution's tasks declare (:mod:`lmorph.tasks`: each number a task
    records, a list-valued field as the list of its components' medians, each derived
    value), each from the first task whose rows have it (None: the closed-loop task's flat
    fields)."""
    out: dict[str, Any] = {
        "masses": _median([r.masses for r in rows]),
        "springs": _median([r.springs for r in rows]),
    }
    for where, task in _sources(evo):
        fields = [r.task_fields(where) for r in rows]
        for name, reader in _task_diagnostics(task).items():
            if name in out:
                continue
            if isinstance(reader, MetricSpec):
                if reader.derive is None and not any(name in f for f in fields):
                    continue
                out[name] = _median([reader.value(f) for f in fields])
            elif isinstance(reader, tuple):
                if not any(name in f for f in fields):
                    continue
                meds = [_median([m.value(f) for f in fields]) for m in reader]
                out[name] = None if None in meds else meds
            elif fields:
                out[name] = _median([reader(f) for f in fields])
    return out
