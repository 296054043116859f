"""The evaluator: one network, from an :class:`EvaluationSpec` to an :class:`Evaluation`.

This is the seam every population runs through (``lmorph study``, and any search over grammars):
:func:`evaluate` is a pure function of its spec (apart from ``time_s``). It takes the spec's
validated experiment with the spec's seed, grows the network, makes the random network matched to it
(same numbers of masses and springs, same extent) for a random family, and runs the named
evaluations. ``lmorph run --seed SEED`` with the same experiment reproduces a grown
evaluation's closed-loop numbers, and ``lmorph random --kind KIND --like grown.json --seed
NETWORK_SEED`` its random counterpart's network.

Seeds: the spec's seed gives, through :func:`lmorph.seeds.child_seed`, the Delaunay and the
uniform placement seeds (``network_seed``), and the stream ``"study.inputs"`` the reservoir
benchmarks' input masses and weights. The closed loop of a random network uses ``seed`` (its
grown partner's noise streams).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from lmorph import seeds
from lmorph.baselines import MixtureComponent
from lmorph.errors import ConfigError, LmorphError
from lmorph.growth.config import Region, SpringRanges
from lmorph.tasks import TaskContext, TaskInstance, TaskUnavailable
from lmorph.tasks import get as get_task
from lmorph.tasks.closed_loop import ClosedLoop, closed_loop_result
from lmorph.tasks.reservoir import BenchmarkScore, BenchmarkSection, ReservoirSection

if TYPE_CHECKING:
    from lmorph.config import Experiment
    from lmorph.network import Network

Family = Literal["grown", "delaunay", "uniform"]
RandomFamily = Literal["delaunay", "uniform"]
FAMILIES: tuple[Family, ...] = ("grown", "delaunay", "uniform")
RANDOM_FAMILIES: tuple[RandomFamily, ...] = ("delaunay", "uniform")

__all__ = [
    "FAMILIES",
    "RANDOM_FAMILIES",
    "BenchmarkScore",
    "BenchmarkSection",
    "ClosedLoop",
    "Evaluation",
    "EvaluationSpec",
    "RandomSection",
    "ReservoirSection",
    "closed_loop",
    "derived_seeds",
    "evaluate",
    "evaluation_experiment",
    "flat_instances",
    "size_problem",
]


def __getattr__(name: str) -> Any:
    if name == "EVALUATIONS":  # the registered tasks (the name of earlier versions)
        from lmorph.tasks import names

        return tuple(names())
    raise AttributeError(name)


class RandomSection(BaseModel):
    """The ``[random]`` table: how the random families are made (default: matched to the grown
    network, inside its bounding box, with the experiment's ``[growth.springs]`` ranges).

    Attributes:
        region: where the free masses go (a ``{shape = "box", min, max}`` or ``{shape =
            "disc", center, radius}`` table); default: the grown network's bounding box
            (matched), the growth region (``masses`` set), the 10 × 10 square from the origin
            (``fixed = "extremes"``).
        springs: spring-parameter ranges (the ``[growth.springs]`` keys) of the random
            networks only; default: the experiment's ``[growth.springs]``.
        masses: unmatched random networks with this many masses (inputs and anchors
            included) and, for Delaunay, every triangulation edge (uniform: round(2.25·masses)
            springs); no grown network is grown for them, and ``grown`` may be left out of
            ``study.families``. Default: matched to the grown network (its masses and springs).
        fixed: ``"arm"``: on the experiment's arm (its inputs and anchors first); ``"extremes"``
            (Hauser et al.): no arm, the leftmost and rightmost masses fixed (needs
            ``masses``; benchmarks only, no closed loop).
        min_distance: least distance between masses; default the experiment's
            ``growth.constraints.min_mass_distance``.
        mixture: the mixture generator (:mod:`lmorph.baselines`): a list of ``{at, offset,
            radius, weight}`` discs around arm points that the free masses go into, instead
            of ``region``.
        tether: the probability that a spring of the uniform family is a tether (a free mass
            joined to an input or anchor); default: the uniform family's own rule.
        match: ``"all"``: matched to the whole grown network; ``"participating"``: to the
            masses and springs that take part in its readout (:mod:`lmorph.study.ablation`).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    region: Region | None = None
    mixture: tuple[MixtureComponent, ...] | None = Field(None, min_length=1)
    tether: float | None = Field(None, ge=0, le=1, allow_inf_nan=False)
    match: Literal["all", "participating"] | None = None
    springs: SpringRanges | None = None
    masses: int | None = Field(None, ge=3, le=100_000)
    fixed: Literal["arm", "extremes"] = "arm"
    min_distance: float | None = Field(None, ge=0, allow_inf_nan=False)

    @model_validator(mode="after")
    def _one_region(self) -> RandomSection:
        if self.mixture is not None:
            if self.region is not None:
                raise ValueError("give region or mixture, not both")
            if self.fixed != "arm":
                raise ValueError("a mixture places masses around the arm: fixed must be 'arm'")
            if not sum(c.weight for c in self.mixture) > 0:
                raise ValueError("mixture: the weights are all 0")
        return self


@dataclass(frozen=True)
class EvaluationSpec:
    """What to evaluate: one network of one family of one experiment, and its seed.

    Attributes:
        experiment: the validated experiment (:func:`evaluation_experiment` makes it from a
            raw table); its own ``seed`` is not used, the spec's replaces it. None when the
            experiment did not validate (a search's made-up one): ``invalid`` says why, and
            the evaluation is that error. It pickles as its validated tables (a few kB), so
            specs travel to worker processes and Dask workers.
        seed: the network's seed (the experiment's top-level seed).
        family: ``"grown"`` or a random family matched to the grown network.
        evaluations: registered task names (:mod:`lmorph.tasks`) whose fields go flat into
            the row (a study's ``evaluations``).
        reservoir: the benchmarks' schedule (the config of the tasks that read the study's
            ``[reservoir]`` table).
        random: how a random family's network is made (``[random]``).
        masses: an allowed range (lo, hi) of the network's masses, inputs and anchors included;
            a network outside it is an ``error`` and is not evaluated (a search keeps sizes
            comparable with it). None: any size.
        springs: likewise for the network's springs.
        task, variant, index: the population's labels (a study's task id
            ``variant/family/index``); they are copied into the result.
        tasks: named task instances (a study's ``tasks``), their fields under the row's
            ``"tasks"``.
        invalid: why the experiment did not validate (``experiment`` is then None).
        ablation: an ablation of the grown network (:mod:`lmorph.study.ablation`; a random
            family is then matched to the ablated network), or None.
    """

    experiment: Experiment | None = field(hash=False, compare=False)
    seed: int
    family: str = "grown"
    evaluations: tuple[str, ...] = ("closed_loop",)
    reservoir: ReservoirSection = field(default_factory=ReservoirSection)
    random: RandomSection = field(default_factory=RandomSection)
    masses: tuple[int, int] | None = None
    springs: tuple[int, int] | None = None
    task: str = ""
    variant: str = "default"
    index: int = 0
    tasks: tuple[TaskInstance, ...] = ()
    invalid: str | None = None
    ablation: str | None = None


def evaluation_experiment(table: Mapping[str, Any]) -> tuple[Experiment | None, str | None]:
    """The experiment of an :class:`EvaluationSpec` from a raw experiment table (merged over
    the embedded default; JSON-ready), as ``(experiment, None)``, or ``(None, why)`` when the
    table does not validate (``why``: the error's type and message, the row's ``error``).

    Built by :func:`lmorph.config.canonical_experiment` (named ``<evaluation>``), so one
    table gives one experiment whatever the order of its keys.
    """
    from lmorph.config import canonical_experiment

    try:
        return canonical_experiment(table), None
    except LmorphError as exc:  # an experiment a search made up may not validate
        return None, f"{type(exc).__name__}: {exc}"


@dataclass(frozen=True)
class Evaluation:
    """The result of :func:`evaluate`; :meth:`to_row` is its ``results.jsonl`` row.

    Attributes:
        task, variant, family, index, seed: from the spec.
        network_seed: the random network's placement seed (None for grown networks).
        masses, springs: the network's size (None when it could not be made).
        error: why the network could not be made (or a task could not run on it), else None.
        fields: the flat row fields of the spec's ``evaluations``, task by task, in row order.
        tasks: the spec's task instances: instance name -> its fields, in the spec's order.
        time_s: seconds the evaluation took (the only field that is not reproducible).
    """

    task: str
    variant: str
    family: str
    index: int
    seed: int
    network_seed: int | None
    masses: int | None
    springs: int | None
    error: str | None
    fields: tuple[tuple[str, Mapping[str, Any]], ...]
    tasks: tuple[tuple[str, Mapping[str, Any]], ...]
    time_s: float

    def to_row(self) -> dict[str, Any]:
        """The flat JSON row (docs/study.md): identity, size, error, each evaluation's fields
        (the closed loop's, diagnostics included; ``NAME_nmse``, ``NAME_train_nmse``,
        ``NAME_error``, ``NAME_plain_nmse``, ``NAME_noise_nmse``, ``NAME_noise_limit`` per
        benchmark), ``tasks`` (instance name -> fields, when the study names tasks),
        ``time_s``."""
        row: dict[str, Any] = {
            "task": self.task,
            "variant": self.variant,
            "family": self.family,
            "index": self.index,
            "seed": self.seed,
            "network_seed": self.network_seed,
            "masses": self.masses,
            "springs": self.springs,
            "error": self.error,
        }
        for _, fields in self.fields:
            row.update(fields)
        if self.tasks:
            row["tasks"] = {name: dict(fields) for name, fields in self.tasks}
        row["time_s"] = self.time_s
        return row


def size_problem(
    network: Network, masses: tuple[int, int] | None, springs: tuple[int, int] | None
) -> str | None:
    """Why ``network`` is outside the allowed size ranges (masses and springs), or None."""
    for what, n, rng in (
        ("masses", network.n_masses, masses),
        ("springs", network.n_springs, springs),
    ):
        if rng is not None and not rng[0] <= n <= rng[1]:
            return f"the network has {n} {what}, outside the range {rng[0]}..{rng[1]}"
    return None


def derived_seeds(seed: int) -> dict[str, int]:
    """The placement seeds of a network's random partners (:func:`lmorph.seeds.child_seed` of
    streams ``"study.delaunay"`` and ``"study.uniform"``)."""
    return {name: seeds.child_seed(seed, f"study.{name}") for name in RANDOM_FAMILIES}


def flat_instances(
    evaluations: tuple[str, ...], tables: Mapping[str, Any], where: str = "study.evaluations"
) -> tuple[TaskInstance, ...]:
    """The task instances of a list of ``evaluations`` (registered names; their fields go flat
    into the row), in row order (:attr:`lmorph.tasks.Task.row_order`, then as listed). A
    task with a ``study_table`` takes that table of ``tables`` (the study's, as validated
    models or raw tables) as its config.

    Raises:
        ConfigError: an unknown name, or two evaluations writing the same row field.
    """
    out = []
    for name in evaluations:
        task = get_task(name)
        table = tables.get(task.study_table) if task.study_table else None
        if isinstance(table, BaseModel) and isinstance(table, task.config):
            config = table
        else:
            config = task.config.model_validate(
                table.model_dump() if isinstance(table, BaseModel) else (table or {})
            )
        out.append(TaskInstance(name=name, kind=name, config=config))
    out.sort(key=lambda i: i.task.row_order)
    seen: dict[str, str] = {}
    for inst in out:
        for m in inst.task.metrics:
            if m.derive is None and seen.setdefault(m.name, inst.name) != inst.name:
                raise ConfigError(
                    f"{where}: {seen[m.name]!r} and {inst.name!r} both write the row field "
                    f"{m.name!r}; name them in study.tasks instead"
                )
    return tuple(out)


def closed_loop(network: Network, experiment: Experiment) -> ClosedLoop:
    """The experiment's control run on ``network`` (the experiment's seed seeds its noise),
    with the run's diagnostics (task ``closed_loop``, :mod:`lmorph.tasks.closed_loop`)."""
    return closed_loop_result(network, experiment)


def _run_instances(
    instances: tuple[TaskInstance, ...],
    network: Network | None,
    experiment: Experiment | None,
    seed: int,
    context: TaskContext,
    missing: str,
) -> tuple[list[tuple[str, Mapping[str, Any]]], str | None]:
    """Each instance's fields on ``network`` (``missing``'s failure fields when None); the
    first :class:`~lmorph.tasks.TaskUnavailable` message, if any."""
    out: dict[str, Mapping[str, Any]] = {}
    error: str | None = None
    for inst in _share_order(instances):
        task = inst.task
        if network is None or experiment is None:
            out[inst.name] = task.failed_fields(missing)
            continue
        try:
            fields = task.run(network, experiment, seed, inst.config, context)
        except TaskUnavailable as exc:
            error = error or str(exc)
            fields = task.failed_fields("no network")
        out[inst.name] = dict(fields)
    return [(inst.name, out[inst.name]) for inst in instances], error


def _share_order(instances: tuple[TaskInstance, ...]) -> list[TaskInstance]:
    """The instances in the order they run: those that share work
    (:attr:`lmorph.tasks.Task.shares`) one after another, each group where its first one is."""
    keys = [None if i.task.shares is None else i.task.shares(i.config) for i in instances]
    first = {k: n for n, k in reversed(list(enumerate(keys))) if k is not None}
    order = sorted(range(len(instances)), key=lambda n: (first.get(keys[n], n), n))
    return [instances[n] for n in order]


def _grown(experiment: Experiment, ablation: str | None) -> Network:
    """The experiment's grown network, ablated when ``ablation`` names one."""
    from lmorph.growth import grow_network
    from lmorph.study.ablation import ablate

    network = grow_network(experiment)
    return network if ablation is None else ablate(network, experiment, ablation)  # type: ignore[arg-type]


def evaluate(spec: EvaluationSpec) -> Evaluation:
    """Evaluate one network (see the module docstring): grow it once, then run every task of
    the spec on it (the work two tasks share, such as one control run, made once).

    A network that cannot be grown, or whose training run diverges, is a result (``error`` or
    ``closed_loop.trained = False``), not an exception. Bugs raise. Every least-squares fit runs
    on one BLAS thread (:func:`lmorph.control.fit_readout`), so a result does not depend on the
    executor or the machine's core count.
    """
    from lmorph.baselines import random_network
    from lmorph.study.ablation import participating_part

    t0 = time.perf_counter()
    seed = int(spec.seed)
    error: str | None = None
    network_seed: int | None = None
    network: Network | None = None
    flat = flat_instances(spec.evaluations, {"reservoir": spec.reservoir})
    experiment: Experiment | None = None
    if spec.experiment is None:
        error = spec.invalid or "no experiment"
    else:
        experiment = spec.experiment.with_seed(seed)
    rnd = spec.random
    if experiment is not None:
        try:
            if spec.family in RANDOM_FAMILIES:
                gf = experiment.growth_file
                growth = gf.growth
                if rnd.springs is not None:
                    growth = growth.model_copy(update={"springs": rnd.springs})
                network_seed = derived_seeds(seed)[spec.family]
                like = None if rnd.masses is not None else _grown(experiment, spec.ablation)
                if like is not None and rnd.match == "participating":
                    like = participating_part(like, experiment)
                network = random_network(
                    spec.family,
                    gf.arm,
                    growth,
                    network_seed,
                    n_masses=rnd.masses,
                    like=like,
                    region=rnd.region,
                    fixed=rnd.fixed,
                    min_distance=rnd.min_distance,
                    mixture=rnd.mixture,
                    tether=rnd.tether,
                )
            else:
                network = _grown(experiment, spec.ablation)
        except LmorphError as exc:
            error = f"{type(exc).__name__}: {exc}"
            network = None
    size = None if network is None else (int(network.n_masses), int(network.n_springs))
    if network is not None:
        problem = size_problem(network, spec.masses, spec.springs)
        if problem is not None:
            error, network = problem, None
    context = TaskContext(network_seed=network_seed, family=spec.family)
    fields, unavailable = _run_instances(flat, network, experiment, seed, context, "no network")
    error = error or unavailable
    named, unavailable = _run_instances(
        spec.tasks, network, experiment, seed, context, "no network"
    )
    error = error or unavailable
    return Evaluation(
        task=spec.task,
        variant=spec.variant,
        family=spec.family,
        index=spec.index,
        seed=seed,
        network_seed=None if experiment is None else network_seed,
        masses=None if size is None else size[0],
        springs=None if size is None else size[1],
        error=error,
        fields=tuple(fields),
        tasks=tuple(named),
        time_s=round(time.perf_counter() - t0, 4),
    )
