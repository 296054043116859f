"""Evolution files: what to search, how, on which experiment (docs/evolution.md).

An evolution file is TOML::

    [evolve]
    seed = 1                  # every random choice of the run (operators, network seeds)
    algorithm = "ga"          # "ga" (DEAP), "cmaes" (pycma) or "random" (the control)
    space = "grammar"         # "grammar" or "generator" (a random family's own parameters)
    generations = 20
    population = 24
    networks = 8              # networks grown per genome and generation (K)
    masses = [16, 22]         # network size range, inputs and anchors included
    springs = [36, 50]        # and of springs (the paper's network: 19 masses, 43 springs)
    experiment = "../paper/experiment.toml"   # base experiment (default: the paper's)

    [experiment]              # optional inline tables over the base
    learning = { noise = 0.0 }

    [holdout]                 # the held-out answer written to DIR/best/study.toml
    networks = 100

Every key is validated (unknown keys forbidden); errors name the file and the key.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from lmorph.config import (
    apply_override,
    build_experiment,
    merge,
    parse_override,
    refuse_experiment_seed,
    resolve_trajectory_file,
)
from lmorph.errors import ConfigError, LmorphError
from lmorph.io.tomlio import check_file_kind, load_toml
from lmorph.io.validation import format_validation_error, refuse_coerced_bool
from lmorph.limits import MAX_EVOLVE_EVALUATIONS, check_count
from lmorph.seeds import MAX_SEED
from lmorph.study.evaluate import FAMILIES, RANDOM_FAMILIES
from lmorph.tasks import TaskInstance, TaskName

Algorithm = Literal["ga", "cmaes", "random", "map_elites"]
Space = Literal["grammar", "generator"]


class EvolveSection(BaseModel):
    """The ``[evolve]`` table."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str | None = Field(None, description="name in the report (default: the file's stem)")
    seed: int = Field(1, ge=0, le=MAX_SEED, description="seed of every random choice")
    algorithm: Algorithm = "ga"
    space: Space = "grammar"
    generations: int = Field(20, ge=1, le=10_000)
    population: int = Field(24, ge=2, le=10_000)
    networks: int = Field(8, ge=1, le=1000, description="networks per genome and generation")
    masses: tuple[int, int] = Field((16, 22), description="allowed network size (all masses)")
    springs: tuple[int, int] = Field((36, 50), description="allowed number of springs")
    max_symbols: int = Field(2000, ge=1, le=1_000_000, description="derived word cap")
    experiment: str | None = Field(
        None, description="base experiment file, relative to this file (default: the paper's)"
    )
    init: Literal["base", "paper", "random"] = Field(
        "base",
        description="generation 0: the base grammar (or the paper's, whatever the base) and its "
        "mutants, or random genomes",
    )
    seeds: str | None = Field(
        None,
        description="generation 0 from the elites of a finished MAP-Elites run: its folder, "
        "relative to this file (algorithm ga or map_elites; in place of init)",
    )
    random_share: float = Field(
        0.25, ge=0, le=1, description="share of random genomes in generation 0 (init = base, paper)"
    )
    elite: int = Field(2, ge=0, description="best genomes kept (and re-evaluated) each generation")
    tournament: int = Field(3, ge=1, description="tournament size of the selection")
    crossover: float = Field(0.3, ge=0, le=1, description="probability of a crossover child")
    mutations: int = Field(2, ge=1, le=20, description="at most this many operators per child")
    sigma: float = Field(0.15, gt=0, le=1, description="cmaes: initial step in the unit box")
    family: Literal["delaunay", "uniform"] = Field(
        "delaunay", description="space = generator: the random family whose parameters evolve"
    )
    generator: Literal["box", "mixture"] = Field(
        "box",
        description="space = generator: 'box' (spring ranges and the box of the free masses) or "
        "'mixture' (spring ranges, a tether probability, and discs around the shoulder, "
        "elbow, forearm tip and inputs: the rich random generator)",
    )
    structure: str | None = Field(
        None,
        description="cmaes over a grammar: a genome or experiment file whose structure stays "
        "(default: the base experiment's grammar); over a generator: a generator genome file "
        "(its [random] table) CMA-ES starts from (default: the study's default generator)",
    )
    final: int = Field(
        0,
        ge=0,
        le=1000,
        description="after the last generation, this many best genomes are evaluated again on "
        "final_networks fresh networks and the best is chosen on those alone (0: no final round)",
    )
    final_networks: int = Field(
        32, ge=1, le=10_000, description="networks of the final round (the same for every finalist)"
    )
    tasks: tuple[str, ...] = Field(
        (),
        description="training tasks: registered task names or [tasks.NAME] instances (default: "
        "the closed-loop task, its fields flat in each row)",
    )
    held_out: tuple[str, ...] = Field(
        (),
        description="held-out tasks (names or [tasks.NAME] instances): never evaluated during "
        "the search, only in the held-out study best/study.toml",
    )
    aggregate: Literal["mean", "min", "weighted"] = Field(
        "mean", description="how the training tasks' success rates make one rate (OBJECTIVES)"
    )
    weights: dict[str, float] = Field(
        default_factory=dict, description="aggregate = 'weighted': task -> weight (default 1)"
    )
    repeats: int = Field(
        1,
        ge=1,
        le=1000,
        description="independent searches, each with its own seed stream and subfolder",
    )
    costs: dict[str, float] = Field(
        default_factory=dict,
        description="'TASK.METRIC' -> c: c x the metric's median over the networks is subtracted "
        "from the score (e.g. the dynamic arm's motor_work or peak_torque)",
    )

    @model_validator(mode="after")
    def _consistent(self) -> EvolveSection:
        for name in ("masses", "springs"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"{name} must be [lo, hi] with 0 <= lo <= hi, got {[lo, hi]}")
        if self.elite >= self.population:
            raise ValueError(f"elite = {self.elite} must be below population = {self.population}")
        both = set(self.tasks) & set(self.held_out)
        if both:
            raise ValueError(f"tasks {sorted(both)} are both training and held-out tasks")
        for name, w in self.weights.items():
            if name not in self.tasks:
                raise ValueError(f"weights.{name}: not a training task (evolve.tasks)")
            if not (w >= 0 and w < float("inf")):
                raise ValueError(f"weights.{name}: must be a finite number >= 0, got {w}")
        if self.weights and self.aggregate != "weighted":
            raise ValueError("weights are given but aggregate is not 'weighted'")
        if self.aggregate == "weighted" and self.tasks:
            if sum(self.weights.get(t, 1.0) for t in self.tasks) <= 0:
                raise ValueError("weights: the training tasks' weights sum to 0")
        if self.generator != "box" and self.space != "generator":
            raise ValueError("generator = 'mixture' is a space = 'generator' setting")
        if self.space == "generator" and self.algorithm in ("ga", "map_elites"):
            raise ValueError(
                "space = 'generator' has only numbers to search: use 'cmaes' or 'random'"
            )
        return self


class HoldoutSection(BaseModel):
    """The ``[holdout]`` table: the held-out study written to ``DIR/best/study.toml``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    networks: int = Field(100, ge=1, le=1_000_000)
    families: tuple[Literal["grown", "delaunay", "uniform"], ...] = FAMILIES
    evaluations: tuple[TaskName, ...] = Field(
        ("closed_loop",), description="registered tasks of the held-out study (lmorph tasks)"
    )


class ArchiveSection(BaseModel):
    """The ``[archive]`` table of ``algorithm = "map_elites"``: a pyribs GridArchive over two
    descriptors of the history rows' diagnostics (medians over a genome's networks)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    descriptors: tuple[str, str] = Field(
        ("springs", "pose_sensitivity_min"),
        description="two one-number diagnostics of the history rows (docs/evolution.md): "
        "the networks' masses or springs, or a number the evolution's tasks record (its "
        "metrics and derived values, lmorph tasks), e.g. pose_sensitivity_min",
    )
    bins: tuple[int, int] = Field((8, 8), description="cells per descriptor")
    ranges: tuple[tuple[float, float], tuple[float, float]] | None = Field(
        None,
        description="[[lo, hi], [lo, hi]] of the descriptors (default: evolve.masses or "
        "evolve.springs for those, [0, 1] for the others)",
    )

    @field_validator("descriptors")
    @classmethod
    def _known(cls, v: tuple[str, str]) -> tuple[str, str]:
        # the names are checked against the evolution's tasks in build_evolution
        if v[0] == v[1]:
            raise ValueError(f"the two descriptors are the same ({v[0]!r})")
        return v

    @field_validator("bins")
    @classmethod
    def _bins(cls, v: tuple[int, int]) -> tuple[int, int]:
        if not all(1 <= b <= 1000 for b in v):
            raise ValueError(f"each must be in 1..1000, got {list(v)}")
        return v

    @field_validator("ranges")
    @classmethod
    def _ranges(
        cls, v: tuple[tuple[float, float], tuple[float, float]] | None
    ) -> tuple[tuple[float, float], tuple[float, float]] | None:
        for lo, hi in v or ():
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"each must be [lo, hi] with finite lo < hi, got {[lo, hi]}")
        return v


class EvolveFile(BaseModel):
    """A whole evolution file, validated."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    evolve: EvolveSection = EvolveSection()
    experiment: dict[str, Any] = Field(default_factory=dict)
    holdout: HoldoutSection = HoldoutSection()
    archive: ArchiveSection = ArchiveSection()
    tasks: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="[tasks.NAME] instances: kind = 'REGISTERED_NAME' and its config keys",
    )


@dataclass(frozen=True)
class Evolution:
    """A validated evolution: its settings, the base experiment table and where it came from.

    Attributes:
        file: the validated file; source: its path (or ``<...>``); name: the run's name.
        base: the raw base experiment table (default, base file and inline tables merged; no
            seed); ``lmorph.config.build_experiment(base)`` makes it whole.
        structure: the raw tables of ``evolve.structure`` (cmaes), or None.
        fingerprint: a hash of everything that decides the history.
        train: the training task instances (empty: the closed-loop task, flat rows).
        held: the held-out task instances.
    """

    file: EvolveFile
    source: str
    name: str
    base: dict[str, Any]
    structure: dict[str, Any] | None
    fingerprint: str
    train: tuple[TaskInstance, ...] = ()
    held: tuple[TaskInstance, ...] = ()
    raw: dict[str, Any] | None = None
    base_dir: Path | None = None
    #: ``evolve.seeds``: the MAP-Elites run's elites (genome JSON), best first
    seeds: tuple[dict[str, Any], ...] = ()

    def repeat(self, r: int) -> Evolution:
        """Independent search ``r`` of ``evolve.repeats``: this evolution with seed
        ``lmorph.seeds.child_seed(seed, "evolve.repeat", r)`` and one repeat (its own
        fingerprint, history and checkpoint)."""
        from lmorph import seeds

        s = self.settings
        if not 0 <= r < s.repeats:
            raise ValueError(f"repeat {r} of {s.repeats}")
        raw = json.loads(json.dumps(self.raw or {}))
        ev = raw.setdefault("evolve", {})
        ev["seed"] = seeds.child_seed(s.seed, "evolve.repeat", r)
        ev["repeats"] = 1
        ev["name"] = f"{self.name}-r{r:02d}"
        return build_evolution(raw, self.source, self.base_dir)

    @property
    def settings(self) -> EvolveSection:
        return self.file.evolve

    def resolved(self) -> dict[str, Any]:
        """A JSON-ready description (``DIR/evolve.json``)."""
        return {
            "name": self.name,
            "source": self.source,
            "fingerprint": self.fingerprint,
            "evolve": self.file.evolve.model_dump(mode="json"),
            "holdout": self.file.holdout.model_dump(mode="json"),
            "tasks": {i.name: i.to_json() for i in self.train},
            "held_out": {i.name: i.to_json() for i in self.held},
            "base": self.base,
            "structure": self.structure,
        }


def _load_relative(path_text: str, base_dir: Path | None, source: str, key: str) -> dict[str, Any]:
    path = Path(path_text)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        table = load_toml(path)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {key}: {exc}") from None
    resolve_trajectory_file(table, path.parent)  # relative to that file
    return table


def build_evolution(
    table: dict[str, Any],
    source: str,
    base_dir: Path | None = None,
    *,
    overrides: tuple[str, ...] | list[str] = (),
    seed: int | None = None,
) -> Evolution:
    """Validate an evolution table (``--set`` overrides and ``--seed`` applied first).

    Raises:
        ConfigError: naming ``source`` and the key of every problem; also when the base
            experiment is invalid.
    """
    raw = json.loads(json.dumps(table))
    for text in overrides:
        if seed is not None and parse_override(text)[0] == ["evolve", "seed"]:
            raise ConfigError(f"--seed {seed} and --set {text!r}: two seeds for one run; give one")
        apply_override(raw, text)
    if seed is not None:
        raw.setdefault("evolve", {})["seed"] = seed
    try:
        ef = EvolveFile.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source)) from None
    refuse_coerced_bool(raw, ef, source)
    refuse_experiment_seed(ef.experiment, source, "experiment.seed", "evolve.seed")
    s = ef.evolve
    check_count(
        s.repeats * (s.generations * s.population * s.networks + s.final * s.final_networks),
        MAX_EVOLVE_EVALUATIONS,
        f"{source}: evolve.repeats x (generations x population x networks + final x "
        f"final_networks) = {s.repeats} x ({s.generations} x {s.population} x {s.networks} + "
        f"{s.final} x {s.final_networks}): "
        "network evaluations",
        "MAX_EVOLVE_EVALUATIONS",
    )
    base: dict[str, Any] = {}
    if s.experiment is not None:
        base = _load_relative(s.experiment, base_dir, source, "evolve.experiment")
    base = merge(base, ef.experiment)
    try:
        exp = build_experiment(
            base,
            f"{source}: base experiment",
            base_dir=base_dir if base_dir is not None else Path.cwd(),
        )
    except LmorphError as exc:
        raise ConfigError(str(exc)) from None
    resolved = json.loads(json.dumps(exp.raw))
    resolved.pop("seed", None)
    structure = None
    if s.structure is not None:
        structure = _load_relative(s.structure, base_dir, source, "evolve.structure")
        for key in ("random",) if s.space == "generator" else ("lsystem", "growth"):
            if key not in structure:
                raise ConfigError(f"{source}: evolve.structure: {s.structure} has no [{key}]")
    if s.space == "generator" and s.family not in RANDOM_FAMILIES:  # pragma: no cover
        raise ConfigError(f"{source}: evolve.family: {s.family!r} is not a random family")
    from lmorph.study.config import task_instances

    for key in ef.tasks:
        if key not in s.tasks and key not in s.held_out:
            raise ConfigError(f"{source}: tasks.{key}: not named in evolve.tasks or held_out")
    train, held = (
        task_instances(
            names, {k: v for k, v in ef.tasks.items() if k in names}, lambda _t: {}, source, key
        )
        for names, key in ((s.tasks, "evolve.tasks"), (s.held_out, "evolve.held_out"))
    )
    _check_costs(s, train, source)
    seed_genomes = _seed_genomes(s, base_dir, source, resolved)
    name = s.name or (Path(source).stem if not source.startswith("<") else "evolve")
    # the objective's keys join the fingerprint only when set (earlier runs keep theirs); the
    # held-out tasks never decide the history
    new_keys = {"tasks", "aggregate", "weights", "costs"}
    unset = {k for k in new_keys if k not in s.model_fields_set or not getattr(s, k)}
    if s.aggregate == "mean":
        unset.add("aggregate")
    if s.generator == "box":  # earlier runs keep their fingerprints
        unset.add("generator")
    digest = hashlib.sha256(
        json.dumps(
            {
                # the final round is a choice among the history, not part of it: a finished run
                # resumes into a final round, and earlier runs keep their fingerprints
                "evolve": s.model_dump(
                    mode="json",
                    exclude={"name", "experiment", "structure", "final", "final_networks", "seeds"}
                    | unset
                    | {"held_out", "repeats"},
                ),
                **({"instances": [i.to_json() for i in train]} if train else {}),
                **(
                    {"archive": ef.archive.model_dump(mode="json")}
                    if s.algorithm == "map_elites"
                    else {}
                ),
                "base": resolved,
                "structure": structure,
                **({"seeds": list(seed_genomes)} if seed_genomes else {}),
            },
            sort_keys=True,
        ).encode()
    ).hexdigest()[:16]
    evo = Evolution(
        file=ef,
        source=source,
        name=name,
        base=resolved,
        structure=structure,
        fingerprint=digest,
        train=train,
        held=held,
        raw=raw,
        base_dir=base_dir,
        seeds=seed_genomes,
    )
    if s.algorithm == "map_elites" or "descriptors" in ef.archive.model_fields_set:
        from lmorph.evolve.fitness import diagnostic_names

        known = diagnostic_names(evo)
        for d in ef.archive.descriptors:
            if d not in known:
                raise ConfigError(
                    f"{source}: archive.descriptors: unknown descriptor {d!r} (the one-number "
                    f"diagnostics of this evolution's tasks: {', '.join(known)})"
                )
    return evo


def _seed_genomes(
    s: EvolveSection, base_dir: Path | None, source: str, base: dict[str, Any]
) -> tuple[dict[str, Any], ...]:
    """``evolve.seeds``: the elites of the MAP-Elites run folder it names (relative to the
    file), each checked to make a valid experiment over ``base``."""
    if s.seeds is None:
        return ()
    where = f"{source}: evolve.seeds"
    if s.algorithm not in ("ga", "map_elites") or s.space != "grammar":
        raise ConfigError(
            f"{where}: seeds a grammar search (algorithm 'ga' or 'map_elites', space "
            f"'grammar'), not algorithm {s.algorithm!r} over space {s.space!r}"
        )
    if "init" in s.model_fields_set and s.init != "base":
        raise ConfigError(f"{where}: generation 0 comes from the seeds; remove evolve.init")
    from lmorph.evolve.archive import seed_genomes

    path = Path(s.seeds)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    from lmorph.evolve.genome import Genome

    out = seed_genomes(path, where)
    for data in out:
        try:
            genome = Genome.from_json(data)
            build_experiment(merge(base, genome.tables(s.max_symbols)), f"{where}: {path}")
        except LmorphError as exc:
            raise ConfigError(f"{where}: elite {genome.key}: {exc}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(
                f"{where}: {path}: an elite's genome cannot be read ({exc})"
            ) from None
    return tuple(out)


def _check_costs(s: EvolveSection, train: tuple[TaskInstance, ...], source: str) -> None:
    """Every cost names a training task and a numeric metric it declares."""
    by_name = {i.name: i for i in train}
    for key, c in s.costs.items():
        task, _, metric = key.partition(".")
        where = f"{source}: evolve.costs.{key}"
        if task not in by_name:
            raise ConfigError(f"{where}: {task!r} is not a training task (evolve.tasks)")
        declared = {m.name: m for m in by_name[task].task.metrics}
        m = declared.get(metric)
        if m is None or m.binary or m.kind == "curve":
            numeric = [n for n, m in declared.items() if not m.binary and m.kind != "curve"]
            raise ConfigError(
                f"{where}: {metric!r} is not a numeric metric of task {by_name[task].kind!r} "
                f"(its numeric metrics: {', '.join(numeric)})"
            )
        if not (c >= 0 and c < float("inf")):
            raise ConfigError(f"{where}: must be a finite number >= 0, got {c}")


def load_evolution(
    path: str | Path,
    *,
    overrides: tuple[str, ...] | list[str] = (),
    seed: int | None = None,
) -> Evolution:
    """Read and validate an evolution file; relative paths in it are relative to the file."""
    p = Path(path)
    table = load_toml(p)
    if not table:
        raise ConfigError(f"{p}: the file is empty (it needs at least an [evolve] table)")
    check_file_kind(table, str(p), "evolution file")
    return build_evolution(table, str(p), p.parent, overrides=overrides, seed=seed)
