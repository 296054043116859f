"""The task registry: every task a study or an evolution can run, with its metrics.

A task is a :class:`Task`: a name, a one-line description, its config model (a frozen pydantic
model with unknown keys forbidden), a ``run`` function and the declaration of its metrics
(:class:`MetricSpec`). :func:`register` adds one, :func:`get` finds one, :func:`make` makes an
instance (the task and a validated config), :func:`tasks` lists them all, in the style of
Gymnasium's ``register``/``make``. Tasks outside the package come from the entry-point group
``lmorph.tasks`` (docs/tasks.md, "Adding a task"): each entry point names a :class:`Task` (or a
function returning one); they are loaded the first time a name is looked up that the package
does not know, or when the whole list is asked for.

``run(network, experiment, seed, config, context)`` returns the task's row fields, a mapping
from field names (its metrics' names, and any other JSON-ready value it records) to values;
``failed(reason)`` the fields of a network that could not be made. Statistics and reports read
the metric declarations and nothing else.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationError

from lmorph.errors import ConfigError, LmorphError
from lmorph.io.validation import format_validation_error

if TYPE_CHECKING:
    from lmorph.config import Experiment
    from lmorph.network import Network

#: Entry-point group of third-party tasks.
ENTRY_POINT_GROUP = "lmorph.tasks"

#: Metric kinds. ``"rate"``: a yes/no outcome per network (a rate k/n with its Wilson interval;
#: Fisher's exact test, McNemar's paired test); ``"curve"``: a list of numbers per network
#: (summarised level by level); every other kind is a number per network (median and
#: quartiles; Mann–Whitney U with Cliff's δ, Wilcoxon signed-rank for pairs; a missing value
#: counts as the worst).
MetricKind = Literal[
    "rate", "error", "time", "count", "score", "limit", "energy", "torque", "norm", "curve"
]
Direction = Literal["max", "min"]


@dataclass(frozen=True)
class MetricSpec:
    """One metric of a task's rows.

    Attributes:
        name: the row field (or, with ``derive``, the name of the derived value).
        label: how reports name it.
        kind: see :data:`MetricKind`.
        direction: ``"max"`` (higher is better) or ``"min"``.
        tested: compared between groups with the project's tests (else only described).
        derive: computes the value from a row's fields instead of reading field ``name``.
        component: ``(field, i)`` when the metric is component ``i`` of the list-valued row
            field ``field`` (its ``derive`` reads it): an evolution's diagnostics summarise
            the field as the list of its components' medians.
    """

    name: str
    label: str
    kind: MetricKind
    direction: Direction
    tested: bool = True
    derive: Callable[[Mapping[str, Any]], Any] | None = field(default=None, compare=False)
    component: tuple[str, int] | None = None

    @property
    def binary(self) -> bool:
        return self.kind == "rate"

    @property
    def higher_is_better(self) -> bool:
        return self.direction == "max"

    def value(self, row: Mapping[str, Any]) -> Any:
        """The metric's value in ``row`` (None when missing)."""
        if self.derive is not None:
            return self.derive(row)
        return row.get(self.name)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "label": self.label,
            "kind": self.kind,
            "direction": self.direction,
            "tested": self.tested,
        }


class TaskConfig(BaseModel):
    """The base of task config models: frozen, unknown keys forbidden."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class TaskUnavailable(LmorphError):
    """A task cannot run on this network (e.g. no free mass to drive): the row's ``error``
    says why and the task's fields are those of :meth:`Task.failed`."""


class TaskContext:
    """What one evaluation's tasks share: its network seed, family and a cache of work keyed
    by content (:meth:`shared`), so that two tasks needing the same run make it once.

    Attributes:
        network_seed: the random network's placement seed (None for grown networks).
        family: the network's family; reservoir: the study's ``[reservoir]`` table.
    """

    def __init__(self, *, network_seed: int | None = None, family: str = "grown") -> None:
        self.network_seed = network_seed
        self.family = family
        self._cache: dict[Hashable, Any] = {}
        self._exclusive: set[Hashable] = set()
        self.made = 0
        self.hits = 0

    def shared(self, key: Hashable, make: Callable[[], Any], *, exclusive: bool = False) -> Any:
        """``make()``, made once per evaluation for each ``key`` (a content key: equal keys
        must mean equal results). ``exclusive``: the value lives in reused memory (a run
        recorded into :func:`lmorph.physics.thread_buffers`), so making it first drops the
        other exclusive values (an evaluation runs the tasks that share a run one after
        another)."""
        if key in self._cache:
            self.hits += 1
            return self._cache[key]
        if exclusive:
            for k in self._exclusive:
                self._cache.pop(k, None)
            self._exclusive.clear()
        value = make()
        self.made += 1
        self._cache[key] = value
        if exclusive:
            self._exclusive.add(key)
        return value


RunFunction = Callable[["Network", "Experiment", int, Any, TaskContext], Mapping[str, Any]]


@dataclass(frozen=True)
class Task:
    """A registered task.

    Attributes:
        name: its registered name; description: one line.
        config: its config model (a :class:`TaskConfig` subclass; every key has a default).
        run: ``run(network, experiment, seed, config, context) -> fields``.
        metrics: its metric declarations, the success rate first by convention.
        failed: ``failed(reason) -> fields`` of a network that could not be made (default:
            every metric None).
        study_table: a study-file table whose keys are the defaults of this task's config
            (the reservoir tasks: ``"reservoir"``), or None.
        needs_arm: the task drives the network's arm (not runnable on armless networks).
        row_order: where its fields go in a flat (``evaluations``) row: lower first.
        steps: ``steps(config, experiment) -> int``, the most simulation steps one run takes
            (checked against :data:`lmorph.limits.MAX_STEPS` before a study starts), or None.
        diagnostic_bins: row values related to success in the summary, with bin edges.
        success: the name of its success metric (a rate; every task has one).
        derived: values computed from a row's fields (named in ``diagnostic_bins``).
        no_body: ``no_body(config, dt, readout) -> NMSE`` of the task's "no body" baseline
            (the readout on the raw input alone), reported beside the networks', or None.
        check: ``check(config, experiment_table, where)``: validates an instance against a
            study's experiment before anything runs (raises ConfigError naming ``where``).
        shares: ``shares(config) -> key``: instances (of any task) with equal keys share
            work through :meth:`TaskContext.shared` (one control run), so an evaluation runs
            them one after another; None: shares nothing.
    """

    name: str
    description: str
    config: type[TaskConfig]
    run: RunFunction
    metrics: tuple[MetricSpec, ...]
    failed: Callable[[str], Mapping[str, Any]] | None = None
    study_table: str | None = None
    needs_arm: bool = True
    row_order: int = 1
    steps: Callable[[Any, Experiment], int] | None = None
    diagnostic_bins: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    success: str = "success"
    derived: Mapping[str, Callable[[Mapping[str, Any]], Any]] = field(default_factory=dict)
    no_body: Callable[[Any, float, str], float] | None = None
    check: Callable[[Any, dict[str, Any], str], None] | None = None
    shares: Callable[[Any], Hashable] | None = None

    def value(self, row: Mapping[str, Any], key: str) -> Any:
        """A row's value of a metric or derived key of this task (else the field ``key``)."""
        for m in self.metrics:
            if m.name == key:
                return m.value(row)
        if key in self.derived:
            return self.derived[key](row)
        return row.get(key)

    def failed_fields(self, reason: str) -> dict[str, Any]:
        """The fields of a network that could not be evaluated."""
        if self.failed is not None:
            return dict(self.failed(reason))
        return {m.name: None for m in self.metrics if m.derive is None}

    def metric(self, name: str) -> MetricSpec:
        for m in self.metrics:
            if m.name == name:
                return m
        raise KeyError(f"task {self.name!r} has no metric {name!r}")

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "metrics": [m.to_json() for m in self.metrics],
            "config": self.config.model_json_schema(),
        }


@dataclass(frozen=True)
class TaskInstance:
    """A task with a validated config, named (a study's ``tasks`` entry).

    Attributes:
        name: the instance's name (the study's ``[tasks.NAME]`` or the task's own name).
        kind: the registered task's name; config: its validated config.
    """

    name: str
    kind: str
    config: TaskConfig

    @property
    def task(self) -> Task:
        return get(self.kind)

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, **self.config.model_dump(mode="json", exclude_none=True)}


_REGISTRY: dict[str, Task] = {}
_ENTRY_POINTS_LOADED = False
_BUILTINS_LOADED = False


def _check_metrics(name: str, metrics: Iterable[MetricSpec]) -> tuple[MetricSpec, ...]:
    out = tuple(metrics)
    names = [m.name for m in out]
    if len(set(names)) != len(names):
        raise ValueError(f"task {name!r}: metric names must be unique, got {names}")
    for m in out:
        if m.direction not in ("max", "min"):
            raise ValueError(f"task {name!r}: metric {m.name!r}: direction must be max or min")
    return out


def register(
    name: str,
    *,
    description: str,
    config: type[TaskConfig],
    run: RunFunction,
    metrics: Iterable[MetricSpec],
    replace: bool = False,
    **options: Any,
) -> Task:
    """Register a task under ``name`` (letters, digits, ``_``, ``-``, ``.``); returns it.

    ``options`` are the other :class:`Task` fields. Registering a taken name raises
    ValueError unless ``replace``.
    """
    import re

    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_.-]{0,63}", name):
        raise ValueError(f"task name {name!r}: letters, digits, '_', '-', '.', a letter first")
    if name in _REGISTRY and not replace:
        raise ValueError(f"task {name!r} is already registered")
    task = Task(
        name=name,
        description=description,
        config=config,
        run=run,
        metrics=_check_metrics(name, metrics),
        **options,
    )
    _REGISTRY[name] = task
    return task


def unregister(name: str) -> None:
    """Remove a task (tests)."""
    _REGISTRY.pop(name, None)


def _load_entry_points() -> None:
    """Register the tasks of the ``lmorph.tasks`` entry points not registered yet (once)."""
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _REGISTRY:
            continue
        try:
            obj = ep.load()
            task = obj if isinstance(obj, Task) else obj()
        except Exception as exc:  # a broken plug-in names itself, it does not stop lmorph
            raise ConfigError(
                f"entry point {ep.name!r} of group {ENTRY_POINT_GROUP!r} ({ep.value}) could "
                f"not be loaded: {type(exc).__name__}: {exc}"
            ) from None
        if not isinstance(task, Task):
            raise ConfigError(
                f"entry point {ep.name!r} of group {ENTRY_POINT_GROUP!r} ({ep.value}) gives "
                f"{type(task).__name__}, not an lmorph.tasks.Task"
            )
        if ep.name not in _REGISTRY:
            _REGISTRY[ep.name] = (
                task if task.name == ep.name else Task(**{**task.__dict__, "name": ep.name})
            )


def reload_entry_points() -> None:
    """Look at the entry points again (after a distribution was added to ``sys.path``)."""
    global _ENTRY_POINTS_LOADED
    _ENTRY_POINTS_LOADED = False
    _load_entry_points()


def get(name: str) -> Task:
    """The task registered as ``name``.

    Raises:
        ConfigError: no such task (the message lists the registered ones).
    """
    _builtins()
    task = _REGISTRY.get(name)
    if task is None:
        _load_entry_points()
        task = _REGISTRY.get(name)
    if task is None:
        raise ConfigError(f"unknown task {name!r} (registered: {', '.join(names())})")
    return task


def names() -> list[str]:
    """Every registered task's name: the package's first, in the order of its task modules
    (whichever of them was imported first), then the others in registration order."""
    _builtins()
    _load_entry_points()
    order = {module: i for i, module in enumerate(_BUILTIN_MODULES)}

    def rank(item: tuple[int, str]) -> tuple[int, int]:
        module = getattr(_REGISTRY[item[1]].run, "__module__", "")
        return order.get(module, len(order)), item[0]

    return [name for _, name in sorted(enumerate(_REGISTRY), key=rank)]


def tasks() -> list[Task]:
    """Every registered task (see :func:`names`)."""
    return [_REGISTRY[n] for n in names()]


def make(name: str, /, *, instance: str | None = None, **overrides: Any) -> TaskInstance:
    """An instance of task ``name`` with its config validated from ``overrides``.

    Raises:
        ConfigError: unknown task, or a bad key (named).
    """
    task = get(name)
    where = f"task {instance or name!r}" + ("" if instance is None else f" (kind {name!r})")
    try:
        config = task.config.model_validate(overrides)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, where)) from None
    return TaskInstance(name=instance or name, kind=name, config=config)


def _builtins() -> None:
    """Register the package's tasks (on first use; importing them is cheap)."""
    global _BUILTINS_LOADED
    if _BUILTINS_LOADED:
        return
    _BUILTINS_LOADED = True
    from importlib import import_module

    for module in _BUILTIN_MODULES:
        import_module(module)


#: The package's task modules, imported in this order (their tasks' order in listings).
_BUILTIN_MODULES = (
    "lmorph.tasks.closed_loop",
    "lmorph.tasks.reservoir",
    "lmorph.tasks.arm_reservoir",
    "lmorph.tasks.multitask",
)


def finite(x: Any) -> float | None:
    """``x`` as a float, None when missing or not finite."""
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _check_registered(name: str) -> str:
    known = names()
    if name not in known:
        raise ValueError(f"unknown task {name!r} (registered: {', '.join(known)})")
    return name


#: A file's name of a registered task (``[study] evaluations``, ``[evolve] evaluations``):
#: pydantic names the entry (``study.evaluations[0]``) when it is not one.
TaskName = Annotated[str, AfterValidator(_check_registered)]
