"""Study files: a base experiment, the families of networks, the evaluations (docs/study.md).

A study file is TOML::

    [study]
    seed = 2026                 # root of the per-network seeds (lmorph.seeds, "study.network")
    networks = 100              # grown networks per variant
    families = ["grown", "delaunay", "uniform"]
    evaluations = ["closed_loop", "narma10", "volterra"]
    experiment = "../paper/experiment.toml"   # optional base file, relative to this file

    [experiment]                # optional inline tables over the base (an experiment file's)
    learning = { noise = 0.0 }

    [[variant]]                 # optional grown variants (default: one named "default")
    name = "iter7"
    set = ["lsystem.iterations=7"]

    [reservoir]                 # the benchmarks' schedule
    washout = 10.0

    [random]                    # optional: how the random families are made
    region = { shape = "box", min = [-10.0, 0.0], max = [10.0, 22.0] }
    masses = 30                 # optional: unmatched networks of this size ("grown" optional)
    fixed = "extremes"          # Hauser's: no arm, leftmost and rightmost masses anchored

A study may instead (or as well) name task instances: ``tasks = ["closed_loop",
"figure_eight"]`` in ``[study]``, each a registered task (:mod:`lmorph.tasks`) or a
``[tasks.NAME]`` table with ``kind = "REGISTERED_NAME"`` and its config keys; their fields go
under each row's ``"tasks"`` (with ``tasks``, ``evaluations`` defaults to none).

A variant may make its random families its own way (``[variant.random]``: keys over the
study's ``[random]``), and ``study.contrasts`` compares any two groups ``"variant/family"``
directly (unpaired; e.g. a grammar's grown networks against a tuned generator's random ones).

Everything is validated with unknown keys forbidden; errors name the file and the key.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from lmorph.config import (
    Experiment,
    apply_override,
    build_experiment,
    canonical_experiment,
    merge,
    parse_override,
    refuse_experiment_seed,
    resolve_trajectory_file,
)
from lmorph.errors import ConfigError, LmorphError
from lmorph.io.tomlio import check_file_kind, load_toml
from lmorph.io.validation import format_validation_error, refuse_coerced_bool
from lmorph.limits import MAX_STEPS, MAX_STUDY_TASKS, check_count
from lmorph.study.evaluate import (
    FAMILIES,
    Family,
    RandomSection,
    ReservoirSection,
    flat_instances,
)
from lmorph.tasks import TaskInstance, TaskName
from lmorph.tasks import get as get_task
from lmorph.tasks import names as task_names

_TASK_NAME = r"^[A-Za-z][A-Za-z0-9_.-]{0,63}$"


class StudySection(BaseModel):
    """The ``[study]`` table."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str | None = Field(None, description="name in the report (default: the file's stem)")
    seed: int = Field(2026, ge=0, description="root seed of every network's seeds")
    networks: int = Field(100, ge=1, le=1_000_000, description="grown networks per variant")
    families: tuple[Family, ...] = Field(FAMILIES, min_length=1)
    evaluations: tuple[TaskName, ...] = Field(
        ("closed_loop",),
        description="registered tasks whose fields go flat into each row (default "
        "['closed_loop']; none when 'tasks' is given)",
    )
    tasks: tuple[str, ...] = Field(
        (),
        description="task instances: registered task names or [tasks.NAME] tables; their "
        "fields go under each row's 'tasks'",
    )
    experiment: str | None = Field(
        None,
        description="base experiment file, relative to the "
        "study file (default: the embedded paper default)",
    )
    contrasts: tuple[tuple[str, str], ...] = Field(
        (),
        description="pairs of groups 'variant/family' compared directly (unpaired tests, "
        "their own Holm family)",
    )

    primary: tuple[tuple[str, str], ...] = Field(
        (),
        description="the pre-registered primary contrasts: pairs of groups 'variant/family' "
        "tested on the success rate of each task, Holm within them at alpha (paired for one "
        "variant's grown networks against one of its random families)",
    )
    primary_tasks: tuple[str, ...] = Field(
        (), description="the tasks of the primary family (default: every task of the study)"
    )
    alpha: float = Field(0.01, gt=0, lt=1, description="the primary family's level")
    effect: float = Field(
        0.1, gt=0, le=1, description="the success-rate difference the power is stated for"
    )
    power: float = Field(
        0.8, gt=0, lt=1, description="the power the needed sample size is stated for"
    )

    @field_validator("families", "evaluations", "tasks")
    @classmethod
    def _unique(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(v)) != len(v):
            raise ValueError("entries must be unique")
        return v

    @field_validator("tasks")
    @classmethod
    def _names(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        import re

        for name in v:
            if not re.fullmatch(_TASK_NAME, name):
                raise ValueError(
                    f"task name {name!r}: letters, digits, '_', '-', '.', a letter first"
                )
        return v

    @property
    def flat_evaluations(self) -> tuple[str, ...]:
        """The evaluations run: as given, or none when only ``tasks`` are given."""
        if self.tasks and "evaluations" not in self.model_fields_set:
            return ()
        return self.evaluations


class VariantSection(BaseModel):
    """One ``[[variant]]``: a named set of changes to the base experiment for the grown family
    (a grammar, a parameter); its random networks are matched to its grown ones."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", max_length=64)
    set: tuple[str, ...] = Field((), description="--set style overrides, 'key.path=value'")
    experiment: dict[str, Any] = Field(
        default_factory=dict, description="inline experiment tables over the base"
    )
    random: dict[str, Any] = Field(
        default_factory=dict,
        description="[random] keys over the study's, for this variant's random families",
    )
    ablation: Literal["passive_tail", "tethers"] | None = Field(
        None,
        description="the grown networks without their passive tail or their tethers "
        "(lmorph.study.ablation); the random families are matched to the ablated networks",
    )


class StudyFile(BaseModel):
    """A whole study file, validated."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    study: StudySection = StudySection()
    experiment: dict[str, Any] = Field(default_factory=dict)
    variant: tuple[VariantSection, ...] = ()
    reservoir: ReservoirSection = ReservoirSection()
    random: RandomSection = RandomSection()
    tasks: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="[tasks.NAME] tables: kind = 'REGISTERED_NAME' and its config keys",
    )

    @field_validator("variant")
    @classmethod
    def _names(cls, v: tuple[VariantSection, ...]) -> tuple[VariantSection, ...]:
        names = [x.name for x in v]
        if len(set(names)) != len(names):
            raise ValueError(f"variant names must be unique, got {names}")
        return v


@dataclass(frozen=True)
class Study:
    """A validated study: its settings and, per variant, the resolved raw experiment table.

    Attributes:
        file: the validated study file; source: where it came from.
        name: the study's name; variants: variant name → the raw experiment table (the
            default merged with the base, the inline tables and the overrides; no seed), in
            file order (the study's fingerprint and ``study.json`` hold them).
        fingerprint: a hash of everything that decides the rows (not of workers or schedulers).
        randoms: variant name → how its random families are made (the study's ``[random]``
            with the variant's keys over it).
        experiments: variant name → its validated experiment, as the evaluations take it
            (:func:`lmorph.study.evaluate.evaluation_experiment` of its table; each network
            puts its own seed in).
    """

    file: StudyFile
    source: str
    name: str
    variants: dict[str, dict[str, Any]]
    fingerprint: str
    randoms: dict[str, RandomSection] = field(default_factory=dict)
    flat: tuple[TaskInstance, ...] = ()
    #: variant name -> its ablation (only the variants that have one)
    ablations: dict[str, str] = field(default_factory=dict)
    tasks: tuple[TaskInstance, ...] = ()
    experiments: dict[str, Experiment] = field(default_factory=dict)

    @property
    def evaluations(self) -> tuple[str, ...]:
        """The flat evaluations' names, in row order."""
        return tuple(i.name for i in self.flat)

    def random_of(self, variant: str) -> RandomSection:
        """How ``variant``'s random families are made."""
        return self.randoms.get(variant, self.file.random)

    @property
    def settings(self) -> StudySection:
        return self.file.study

    def resolved(self) -> dict[str, Any]:
        """A JSON-ready description of the study: settings and each variant's experiment."""
        return {
            "name": self.name,
            "source": self.source,
            "fingerprint": self.fingerprint,
            "study": self.file.study.model_dump(mode="json"),
            "reservoir": self.file.reservoir.model_dump(mode="json"),
            "random": self.file.random.model_dump(mode="json", exclude_none=True),
            "variants": self.variants,
            "tasks": {i.name: i.to_json() for i in self.tasks},
            "variant_random": {
                v: r.model_dump(mode="json", exclude_none=True)
                for v, r in self.randoms.items()
                if r != self.file.random
            },
            **({"ablations": self.ablations} if self.ablations else {}),
        }


def _check_random(sf: StudyFile, source: str, rnd: RandomSection, key: str = "random") -> None:
    """What the sections must agree on: matched random families need grown networks; Hauser's
    armless networks need a size and have no closed loop. ``key`` names the table checked."""
    if "grown" not in sf.study.families and rnd.masses is None:
        raise ConfigError(
            f"{source}: study.families: must include 'grown' (the random families are matched "
            f"to it), or set {key}.masses for random networks of a fixed size"
        )
    if rnd.tether is not None and "delaunay" in sf.study.families:
        raise ConfigError(
            f"{source}: {key}.tether: only the uniform family draws its springs pair by pair "
            "(Delaunay's come from the triangulation): remove 'delaunay' from study.families, "
            "or the tether"
        )
    if rnd.fixed == "extremes":
        if rnd.masses is None:
            raise ConfigError(
                f"{source}: {key}.masses: needed with {key}.fixed = 'extremes' (there is no "
                "arm to match a grown network on)"
            )
        for key_, names in (
            ("study.evaluations", sf.study.flat_evaluations),
            ("study.tasks", sf.study.tasks),
        ):
            for name in names:
                kind = sf.tasks.get(name, {}).get("kind", name)
                if (
                    kind in task_names()
                    and get_task(kind).needs_arm
                    and any(f != "grown" for f in sf.study.families)
                ):
                    raise ConfigError(
                        f"{source}: {key_}: {name!r} needs an arm; random.fixed = "
                        "'extremes' networks have none (use the benchmarks only)"
                    )


def build_study(
    table: dict[str, Any],
    source: str,
    base_dir: Path | None = None,
    *,
    overrides: tuple[str, ...] | list[str] = (),
) -> Study:
    """Validate a study table (``--set`` overrides applied first) and resolve its experiments.

    Raises:
        ConfigError: naming ``source`` and the key (or the variant) of every problem.
    """
    raw = json.loads(json.dumps(table))  # a deep copy of plain data
    for text in overrides:
        apply_override(raw, text)
    try:
        sf = StudyFile.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source)) from None
    refuse_coerced_bool(raw, sf, source)
    refuse_experiment_seed(sf.experiment, source, "experiment.seed", "study.seed")
    for v in sf.variant:
        refuse_experiment_seed(
            v.experiment, source, f"variant {v.name!r}: experiment.seed", "study.seed"
        )
        if any(parse_override(t, f"variant {v.name!r}: set")[0] == ["seed"] for t in v.set):
            raise ConfigError(
                f"{source}: variant {v.name!r}: set 'seed=...': not used (every network's seed "
                "is drawn from study.seed); remove it"
            )
    _check_random(sf, source, sf.random)
    randoms: dict[str, RandomSection] = {}
    for v in sf.variant:
        if not v.random:
            continue
        key = f"variant {v.name!r}: random"
        merged = merge(sf.random.model_dump(mode="json", exclude_none=True), v.random)
        try:
            randoms[v.name] = RandomSection.model_validate(merged)
        except ValidationError as exc:
            raise ConfigError(format_validation_error(exc, f"{source}: {key}")) from None
        _check_random(sf, source, randoms[v.name], key)
    _check_contrasts(sf, source)
    flat = flat_instances(
        sf.study.flat_evaluations, {"reservoir": sf.reservoir}, f"{source}: study.evaluations"
    )
    named = _task_instances(sf, source)
    if not flat and not named:
        raise ConfigError(f"{source}: study.evaluations: needs at least one task (or study.tasks)")
    tasks = max(1, len(sf.variant)) * sf.study.networks * len(sf.study.families)
    check_count(
        tasks,
        MAX_STUDY_TASKS,
        f"{source}: study.networks x families x variants = {sf.study.networks} x "
        f"{len(sf.study.families)} x {max(1, len(sf.variant))}: evaluations",
        "MAX_STUDY_TASKS",
    )
    base: dict[str, Any] = {}
    if sf.study.experiment is not None:
        path = Path(sf.study.experiment)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        try:
            base = load_toml(path)
        except ConfigError as exc:
            raise ConfigError(f"{source}: study.experiment: {exc}") from None
        resolve_trajectory_file(base, path.parent)  # relative to the experiment file
    base = merge(base, sf.experiment)
    variants: dict[str, dict[str, Any]] = {}
    experiments: dict[str, Experiment] = {}
    for v in sf.variant or (VariantSection(name="default"),):
        where = f"{source}: variant {v.name!r}" if sf.variant else source
        table_v = merge(base, v.experiment)
        try:
            exp = build_experiment(
                table_v,
                where,
                overrides=list(v.set),
                overrides_where=f"{where}: set",
                base_dir=base_dir if base_dir is not None else Path.cwd(),
            )
        except LmorphError as exc:
            raise ConfigError(str(exc)) from None
        if any(i.task.study_table == "reservoir" for i in flat):
            r, dt = sf.reservoir, exp.config.physics.dt
            check_count(
                math.ceil((r.washout + r.train + r.test) / dt),
                MAX_STEPS,
                f"{where}: reservoir.washout + train + test = {r.washout + r.train + r.test:g} s "
                f"at physics.dt = {dt:g} s: steps",
                "MAX_STEPS",
            )
        resolved = json.loads(json.dumps(exp.raw))
        resolved.pop("seed", None)
        for inst in named:
            task, at = inst.task, f"{where}: tasks.{inst.name}"
            if task.check is not None:
                try:
                    task.check(inst.config, resolved, at)
                except LmorphError as exc:
                    raise ConfigError(str(exc)) from None
            if task.steps is not None:
                check_count(task.steps(inst.config, exp), MAX_STEPS, f"{at}: steps", "MAX_STEPS")
        variants[v.name] = resolved
        experiments[v.name] = canonical_experiment(resolved)
    name = sf.study.name or (
        Path(source).stem if source and not source.startswith("<") else "study"
    )
    # contrasts are analysis, not rows: a study resumes when only they change; "tasks" only
    # when given, so that the fingerprints of earlier studies stay what they were
    exclude = {"name", "experiment", "contrasts", *_ANALYSIS} | (set() if named else {"tasks"})
    decides: dict[str, Any] = {
        "study": sf.study.model_dump(mode="json", exclude=exclude),
        "reservoir": sf.reservoir.model_dump(mode="json"),
        "random": sf.random.model_dump(mode="json", exclude_none=True),
        "variants": variants,
    }
    if randoms:  # only then, so that the fingerprints of earlier studies stay what they were
        decides["variant_random"] = {
            v: r.model_dump(mode="json", exclude_none=True) for v, r in randoms.items()
        }
    if named:
        decides["tasks"] = {i.name: i.to_json() for i in named}
    ablations: dict[str, str] = {v.name: v.ablation for v in sf.variant if v.ablation is not None}
    if ablations:  # likewise
        decides["ablations"] = ablations
    digest = hashlib.sha256(json.dumps(decides, sort_keys=True).encode()).hexdigest()[:16]
    return Study(
        file=sf,
        source=source,
        name=name,
        variants=variants,
        fingerprint=digest,
        randoms=randoms,
        flat=flat,
        tasks=named,
        experiments=experiments,
        ablations=ablations,
    )


def _task_instances(sf: StudyFile, source: str) -> tuple[TaskInstance, ...]:
    """The instances of ``study.tasks`` (:func:`task_instances`; a task's study table, e.g.
    ``[reservoir]``, gives its defaults)."""
    return task_instances(
        sf.study.tasks,
        sf.tasks,
        lambda table: getattr(sf, table).model_dump(mode="json", exclude_none=True),
        source,
        "study.tasks",
    )


def task_instances(
    listed: Sequence[str],
    tables: Mapping[str, Any],
    defaults: Callable[[str], dict[str, Any]],
    source: str,
    key: str,
) -> tuple[TaskInstance, ...]:
    """Task instances named in ``listed`` (the list at ``key``): each a ``[tasks.NAME]`` table
    of ``tables`` (``kind`` and its config keys, over ``defaults(task.study_table)`` where the
    task reads such a table) or a registered task's name with its defaults.

    Raises:
        ConfigError: naming the task and the key.
    """
    from lmorph.config import merge as merge_tables

    out = []
    for name in tables:
        if name not in listed:
            raise ConfigError(f"{source}: tasks.{name}: not named in {key}")
    for i, name in enumerate(listed):
        table = tables.get(name)
        if table is None:
            if name not in task_names():
                raise ConfigError(
                    f"{source}: {key}[{i}]: {name!r} is neither a [tasks.{name}] table "
                    f"nor a registered task (registered: {', '.join(task_names())})"
                )
            kind, overrides = name, {}
        else:
            if not isinstance(table, dict) or "kind" not in table:
                raise ConfigError(
                    f"{source}: tasks.{name}.kind: missing (the registered task it runs; one "
                    f"of {', '.join(task_names())})"
                )
            kind = table["kind"]
            if not isinstance(kind, str) or kind not in task_names():
                raise ConfigError(
                    f"{source}: tasks.{name}.kind: unknown task {kind!r} (registered: "
                    f"{', '.join(task_names())})"
                )
            overrides = {k: v for k, v in table.items() if k != "kind"}
        task = get_task(kind)
        if task.study_table is not None:
            overrides = merge_tables(defaults(task.study_table), overrides)
        try:
            config = task.config.model_validate(overrides)
        except ValidationError as exc:
            raise ConfigError(format_validation_error(exc, source, f"tasks.{name}")) from None
        out.append(TaskInstance(name=name, kind=kind, config=config))
    return tuple(out)


#: keys of [study] that decide the analysis, not the rows (not in the fingerprint)
_ANALYSIS = ("primary", "primary_tasks", "alpha", "effect", "power")


def _check_contrasts(sf: StudyFile, source: str) -> None:
    """Every contrast (and primary contrast) names two existing, different groups
    ``variant/family``; every primary task is a task of the study."""
    names = [v.name for v in sf.variant] or ["default"]
    for key, pairs in (("contrasts", sf.study.contrasts), ("primary", sf.study.primary)):
        _check_pairs(pairs, names, sf, source, key)
    tasks = set(sf.study.tasks) | set(sf.study.flat_evaluations)
    for i, name in enumerate(sf.study.primary_tasks):
        if name not in tasks:
            raise ConfigError(
                f"{source}: study.primary_tasks[{i}]: {name!r} is not a task of this study "
                f"({', '.join(sorted(tasks))})"
            )
    if sf.study.primary_tasks and not sf.study.primary:
        raise ConfigError(f"{source}: study.primary_tasks: given without study.primary")


def _check_pairs(
    pairs: tuple[tuple[str, str], ...], names: list[str], sf: StudyFile, source: str, key: str
) -> None:
    for i, pair in enumerate(pairs):
        for g in pair:
            variant, _, family = g.partition("/")
            if variant not in names or family not in sf.study.families:
                raise ConfigError(
                    f"{source}: study.{key}[{i}]: {g!r} is not a group 'variant/family' of "
                    f"this study (variants {names}, families {list(sf.study.families)})"
                )
        if pair[0] == pair[1]:
            raise ConfigError(f"{source}: study.{key}[{i}]: compares {pair[0]!r} with itself")


def load_study(path: str | Path, *, overrides: tuple[str, ...] | list[str] = ()) -> Study:
    """Read and validate a study file; relative paths in it are relative to the file."""
    p = Path(path)
    table = load_toml(p)
    if not table:
        raise ConfigError(
            f"{p}: the file is empty (it needs at least a [study] table; an empty file would "
            "start the full default study)"
        )
    check_file_kind(table, str(p), "study file")
    return build_study(table, str(p), p.parent, overrides=overrides)
