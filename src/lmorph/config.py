"""Experiment files: one TOML file with every table of an experiment, validated before running.

Tables: ``[lsystem]``, ``[arm]``, ``[growth]``, ``[physics]``, ``[trajectory]``, ``[learning]``,
``[exploitation]``, ``[[perturbation]]`` and a top-level ``seed``. A file is read on top of the
embedded default (the paper's experiment, ``examples/paper/experiment.toml``): a key the file leaves
out keeps the default's value. Tables are merged key by key, except the ones in
:data:`REPLACED_WHOLE` (a grammar, the symbol table, the list of blows), which a file replaces as a
whole. ``--set key.path=value`` overrides are applied last, before validation.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lmorph.control import (
    PAPER_BLOWS,
    TRAJECTORY_KINDS,
    ControlConfig,
    ExploitationSection,
    LearningSection,
    PerturbationSection,
    Trajectory,
    TrajectorySection,
    make_trajectory,
)
from lmorph.control.pipeline import check_control, check_run_size
from lmorph.errors import ConfigError, LimitError, TrajectoryError
from lmorph.growth import ArmSection, GrowthFile, GrowthSection, make_growth_file
from lmorph.growth.config import clean_validation_error
from lmorph.io.tomlio import check_file_kind, load_toml
from lmorph.io.validation import format_validation_error, refuse_coerced_bool
from lmorph.lsystem import Grammar, LSystemSection
from lmorph.physics import PhysicsConfig
from lmorph.seeds import MAX_SEED

if TYPE_CHECKING:
    from lmorph.experiment import RunResult

REPLACED_WHOLE: frozenset[tuple[str, ...]] = frozenset(
    {("lsystem",), ("growth", "symbols"), ("perturbation",)}
)


class ExperimentConfig(BaseModel):
    """A whole experiment, validated; see ``docs/experiment.md`` for every key and its default."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int = Field(default=38, ge=0, le=MAX_SEED, description="seed of every random stream")
    lsystem: LSystemSection
    arm: ArmSection = ArmSection()
    growth: GrowthSection = GrowthSection()
    physics: PhysicsConfig = PhysicsConfig()
    trajectory: TrajectorySection = TrajectorySection()
    learning: LearningSection = LearningSection()
    exploitation: ExploitationSection = ExploitationSection()
    perturbation: tuple[PerturbationSection, ...] = PAPER_BLOWS


#: What an experiment makes once and keeps on itself that its seed does not change (its target
#: path, :meth:`Experiment.seedless_json`): :meth:`Experiment.with_seed` hands them to the copy.
_SEEDLESS = ("_trajectory", "_seedless_json")


@dataclass(frozen=True)
class Experiment:
    """A validated experiment, its parsed grammar and growth tables, and where it came from.

    Attributes
    ----------
    config : ExperimentConfig
        Every table, validated, defaults filled in.
    growth_file : GrowthFile
        The parsed grammar and the ``[arm]`` and ``[growth]`` tables.
    source : str
        The file it was read from (``<default experiment>`` for the embedded default).
    raw : dict
        The raw table it was validated from (merged over the default, overrides applied).
    """

    config: ExperimentConfig
    growth_file: GrowthFile
    source: str
    raw: dict[str, Any]

    @property
    def grammar(self) -> Grammar:
        """The parsed ``[lsystem]`` grammar."""
        return self.growth_file.grammar

    @property
    def seed(self) -> int:
        """The top-level ``seed``: of the derivation, the growth and the control run."""
        return self.config.seed

    def with_overrides(self, overrides: Mapping[str, Any] | Iterable[str]) -> Experiment:
        """A new experiment with some keys changed, validated like the file.

        Parameters
        ----------
        overrides : mapping or iterable of str
            Key paths as in ``--set`` (``"learning.cycles"``, ``"perturbation.0.start"``)
            mapped to values (``{"learning.cycles": 3}``), or ``--set`` texts
            (``["learning.cycles=3"]``, values in TOML syntax).

        Returns
        -------
        Experiment
            This experiment with the overrides applied; this one is unchanged.

        Raises
        ------
        ConfigError
            A key that does not exist or a value out of range, named with its key path.
        """
        if isinstance(overrides, Mapping):
            texts: tuple[str, ...] = ()
            values: Mapping[str, Any] = overrides
        elif isinstance(overrides, str):
            texts, values = (overrides,), {}
        else:
            texts, values = tuple(overrides), {}
        return build_experiment(self.raw, self.source, overrides=texts, values=values)

    def seedless_json(self) -> str:
        """The raw table without its ``seed`` as JSON text (sorted keys), made once and kept
        by the seed's copies: a content key (equal texts, equal experiments but for the seed),
        e.g. of the work a study's tasks share (:mod:`lmorph.tasks.closed_loop`)."""
        made: str | None = self.__dict__.get("_seedless_json")
        if made is None:
            made = json.dumps({k: v for k, v in self.raw.items() if k != "seed"}, sort_keys=True)
            object.__setattr__(self, "_seedless_json", made)
        return made

    def with_seed(self, seed: int) -> Experiment:
        """This experiment with another top-level ``seed`` (validated; nothing else changes, so
        nothing else is validated again: a study's evaluations make one per network).

        Raises
        ------
        ConfigError
            ``seed`` is not a whole number in 0..2**63 - 1.
        """
        if seed == self.seed and type(seed) is int:
            return self
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed <= MAX_SEED:
            raise ConfigError(
                f"{self.source}: seed: must be a whole number in 0..{MAX_SEED}, got {seed!r}"
            )
        out = dataclasses.replace(
            self,
            config=self.config.model_copy(update={"seed": int(seed)}),
            raw={**self.raw, "seed": int(seed)},
        )
        for name in _SEEDLESS:  # made once: the seed does not change them
            made = self.__dict__.get(name)
            if made is not None:
                object.__setattr__(out, name, made)
        return out

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as its validated tables (a study's worker processes get experiments): the
        compiled grammar holds closures, so it is compiled again from them on unpickling (not
        validated again), and the target path is made again where it is first used."""
        return (_unpickle_experiment, (self.config, self.source, self.raw))

    def run(
        self,
        seed: int | None = None,
        *,
        out: str | Path | None = None,
        animation: bool = True,
        progress: bool = False,
        force: bool = False,
    ) -> RunResult:
        """Grow, learn, exploit and measure; with ``out``, write a run directory.

        Parameters
        ----------
        seed : int, optional
            The seed in place of the experiment's ``seed`` (the same as ``lmorph run --seed``).
        out : path, optional
            A run directory, written as ``lmorph run -o`` writes it (figures, report,
            ``animation.gif`` unless ``animation=False``). None: in memory only.
        animation : bool
            With ``out``: write ``animation.gif`` (the slowest part).
        progress : bool
            Show a progress bar over the phases.
        force : bool
            Replace ``out`` even when it is not a run directory of lmorph.

        Returns
        -------
        RunResult
            The network, the control run with its recordings, the typed metrics.
        """
        from lmorph.experiment import run_experiment

        experiment = self if seed is None or seed == self.seed else self.with_seed(seed)
        return run_experiment(experiment, out, animation=animation, progress=progress, force=force)

    @property
    def control(self) -> ControlConfig:
        """The control tables (trajectory, learning, exploitation, perturbations)."""
        c = self.config
        return ControlConfig(
            trajectory=c.trajectory,
            learning=c.learning,
            exploitation=c.exploitation,
            perturbation=c.perturbation,
        )

    @property
    def physics(self) -> PhysicsConfig:
        """The ``[physics]`` settings."""
        return self.config.physics

    def trajectory(self) -> Trajectory:
        """The target path; a CSV file is resolved against the experiment file's folder. Made
        once per experiment (a Trajectory is immutable, and its spline, polyline index and size
        are then made once too)."""
        made: Trajectory | None = self.__dict__.get("_trajectory")
        if made is None:
            base = None if self.source.startswith("<") else Path(self.source).parent
            made = make_trajectory(self.config.trajectory, base)
            object.__setattr__(self, "_trajectory", made)
        return made

    def input_files(self) -> list[Path]:
        """The files this experiment was read from: the experiment file and a CSV
        trajectory (a run directory that holds one of them is never replaced)."""
        if self.source.startswith("<"):
            return []
        out = [Path(self.source)]
        t = self.config.trajectory
        if t.kind == "csv" and t.file is not None:
            out.append(Path(self.source).parent / t.file)
        return out

    def to_toml(self) -> str:
        """The resolved configuration, every default filled in, as TOML text; a CSV
        trajectory's relative ``file`` is written resolved against the experiment file's
        folder, so that the text reruns from anywhere (``lmorph run RUN_DIR/config.toml``)."""
        config = self.config
        t = config.trajectory
        if t.kind == "csv" and t.file is not None and not self.source.startswith("<"):
            path = Path(t.file)
            if not path.is_absolute():
                path = (Path(self.source).parent / path).resolve()
                trajectory = t.model_copy(update={"file": str(path)})
                config = config.model_copy(update={"trajectory": trajectory})
        return dump_toml(config)


def _unpickle_experiment(config: ExperimentConfig, source: str, raw: dict[str, Any]) -> Experiment:
    """The :class:`Experiment` of validated tables (:meth:`Experiment.__reduce__`): its
    grammar and growth tables made as :func:`build_experiment` makes them."""
    grammar = Grammar.from_section(config.lsystem, source, "lsystem")
    growth_file = make_growth_file(grammar, config.arm, config.growth, source)
    return Experiment(config=config, growth_file=growth_file, source=source, raw=raw)


def canonical_experiment(
    table: Mapping[str, Any], source: str = "<evaluation>", *, seed: int | None = None
) -> Experiment:
    """:func:`build_experiment` of a raw table's canonical JSON form (sorted keys, lists for
    tuples): the experiment a study or an evolution evaluates, the same (errors included)
    whatever the order of the table's keys.

    Raises
    ------
    ConfigError
        As :func:`build_experiment`, naming ``source``.
    """
    return build_experiment(json.loads(json.dumps(table, sort_keys=True)), source, seed=seed)


@cache
def _default_raw() -> dict[str, Any]:
    """The embedded default, parsed once per process (never handed out: callers get copies)."""
    text = resources.files("lmorph").joinpath("data/paper.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def default_table() -> dict[str, Any]:
    """The embedded default experiment (the paper's) as a raw TOML table (a fresh copy)."""
    return copy.deepcopy(_default_raw())


def merge(base: dict[str, Any], top: dict[str, Any], path: tuple[str, ...] = ()) -> dict[str, Any]:
    """``top`` over ``base``, key by key; tables in :data:`REPLACED_WHOLE` replace as a whole.
    Neither argument is changed, nor shares anything with the result."""
    out = copy.deepcopy(base)
    _merge_into(out, top, path)
    return out


def _merge_into(out: dict[str, Any], top: dict[str, Any], path: tuple[str, ...]) -> None:
    for key, value in top.items():
        here = (*path, key)
        if (
            isinstance(value, dict)
            and isinstance(out.get(key), dict)
            and here not in REPLACED_WHOLE
        ):
            _merge_into(out[key], value, here)
        else:
            out[key] = copy.deepcopy(value)


def parse_key(key: str, text: str, where: str = "--set") -> list[str | int]:
    """A key path ``learning.cycles`` or ``perturbation.0.start`` as its parts (digits: list
    indices); ``text`` (the whole override) and ``where`` name it in errors."""
    parts: list[str | int] = []
    for part in key.strip().split("."):
        if not part:
            raise ConfigError(f"{where} {text!r}: empty key in {key!r}")
        parts.append(int(part) if part.isdigit() else part)
    return parts


#: A ``--set`` value that is not TOML but is taken as a string as it is: a word or a path
#: (``trajectory.kind=ellipse``, ``trajectory.file=data/path.csv``, ``growth.start=input:0``).
BARE_WORD = re.compile(r"[A-Za-z_./~][A-Za-z0-9_./~:+-]*")


def parse_override(text: str, where: str = "--set") -> tuple[list[str | int], Any]:
    """Split ``key.path=value``; the value is read as a TOML value; one that is not TOML is
    taken as a string when it is a bare word or path (:data:`BARE_WORD`), else refused.

    List items are addressed by index: ``perturbation.0.start=12``. ``where`` names the
    override in errors (``--set``, or a study variant's ``set``).
    """
    if not isinstance(text, str):
        raise ConfigError(f"{where} {text!r}: expected a string key.path=value")
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"{where} {text!r}: expected key.path=value")
    parts = parse_key(key, text, where)
    value = value.strip()
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        if not BARE_WORD.fullmatch(value):
            raise ConfigError(
                f"{where} {text!r}: {value!r} is not a TOML value (a number, true/false, a "
                f"[list], a 'string'); a string with other characters needs quotes: "
                f"{key}='{value}'"
            ) from None
        parsed = value
    return parts, parsed


def apply_override(table: dict[str, Any], text: str, where: str = "--set") -> None:
    """Apply one ``--set key.path=value`` to a raw table in place (``where`` names it in
    errors)."""
    parts, value = parse_override(text, where)
    set_path(table, parts, value, text, where)


def set_path(
    table: dict[str, Any], parts: list[str | int], value: Any, text: str, where: str = "--set"
) -> None:
    """Set the key path ``parts`` of a raw table to ``value`` in place (tables on the way are
    made; list items must exist); ``text`` and ``where`` name the override in errors."""
    node: Any = table
    for i, part in enumerate(parts[:-1]):
        here = ".".join(map(str, parts[: i + 1]))
        if isinstance(node, list):
            if not isinstance(part, int) or part >= len(node):
                raise ConfigError(f"{where} {text!r}: {here}: no such list item")
            node = node[part]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ConfigError(f"{where} {text!r}: {here}: is a value, not a table")
    last = parts[-1]
    if isinstance(node, list):
        if not isinstance(last, int) or last >= len(node):
            raise ConfigError(f"{where} {text!r}: no such list item {last}")
        node[last] = value
    elif isinstance(node, dict):
        node[str(last)] = value
    else:
        raise ConfigError(f"{where} {text!r}: {'.'.join(map(str, parts[:-1]))}: is not a table")


def build_experiment(
    table: dict[str, Any] | None = None,
    source: str = "<default>",
    *,
    overrides: tuple[str, ...] | list[str] = (),
    seed: int | None = None,
    overrides_where: str = "--set",
    values: Mapping[str, Any] | None = None,
    base_dir: str | Path | None = None,
) -> Experiment:
    """Merge ``table`` over the default, apply overrides and the seed, validate everything.

    Parameters
    ----------
    table : dict, optional
        A raw experiment table (as parsed from TOML); None: the embedded default alone.
    source : str
        What the table came from, named in errors.
    overrides : sequence of str
        ``--set key.path=value`` texts.
    seed : int, optional
        The top-level ``seed`` in place of the table's.
    overrides_where : str
        How the overrides are named in errors (``--set``, a study variant's ``set``).
    values : mapping, optional
        Key paths (as in ``--set``) to values already parsed, applied after ``overrides``.
    base_dir : str or Path, optional
        The folder a relative ``trajectory.file`` is relative to; it is then made absolute in
        ``raw`` (a study's or evolution's experiments are evaluated from anywhere).

    Returns
    -------
    Experiment
        The validated experiment.

    Raises
    ------
    ConfigError
        With the file and the key path of every problem found.
    """
    default = _default_raw()
    raw = merge(default, table or {})
    for text in overrides:
        if seed is not None and parse_override(text, overrides_where)[0] == ["seed"]:
            raise ConfigError(
                f"--seed {seed} and {overrides_where} {text!r}: two seeds for one run; give one"
            )
        apply_override(raw, text, overrides_where)
    for key, value in (values or {}).items():
        if not isinstance(key, str):
            raise ConfigError(f"override {key!r}: a key path must be a string")
        text = f"{key}={value!r}"
        set_path(raw, parse_key(key, text, "override"), copy.deepcopy(value), text, "override")
    _drop_inherited_trajectory_keys(raw, default)
    if base_dir is not None:
        resolve_trajectory_file(raw, base_dir)
    if seed is not None:
        raw["seed"] = seed
    try:
        config = ExperimentConfig.model_validate(raw)
    except ValidationError as exc:
        # clean_validation_error drops pydantic's union tags from key paths (symbols, region)
        raise ConfigError(format_validation_error(clean_validation_error(exc), source)) from None
    refuse_coerced_bool(raw, config, source)
    # the grammar parsed from the validated table, and the checks across [lsystem], [arm] and
    # [growth] (symbols, inputs in region); the tables are not validated again
    grammar = Grammar.from_section(config.lsystem, source, "lsystem")
    growth_file = make_growth_file(grammar, config.arm, config.growth, source)
    experiment = Experiment(config=config, growth_file=growth_file, source=source, raw=raw)
    try:
        check_run_size(experiment.control, config.physics.dt, config.physics.substeps)
    except LimitError as exc:
        raise LimitError(f"{source}: {exc}") from None
    # what a control run refuses from the files alone (reach, timing, blows), refused here, for
    # lmorph run, every study variant and an evolution's base alike
    try:
        check_control(
            experiment.control, config.physics.dt, config.arm.geometry(), experiment.trajectory()
        )
    except (ConfigError, TrajectoryError) as exc:
        text = str(exc)
        raise type(exc)(text if text.startswith(source) else f"{source}: {text}") from None
    return experiment


def resolve_trajectory_file(table: dict[str, Any], folder: str | Path) -> None:
    """Make a relative ``trajectory.file`` of a raw table absolute, against ``folder`` (in
    place; anything else is left to the validation)."""
    t = table.get("trajectory")
    if isinstance(t, dict) and isinstance(t.get("file"), str) and t["file"].strip():
        path = Path(t["file"])
        if not path.is_absolute():
            t["file"] = str((Path(folder) / path).resolve())


def _drop_inherited_trajectory_keys(raw: dict[str, Any], default: dict[str, Any]) -> None:
    """When the file or ``--set`` changes the trajectory's kind, the default's keys that the new
    kind does not use (a circle's ``radius`` for an ellipse) are dropped; a key the user set
    that the kind does not use (a value other than the default's) stays, and is an error."""
    traj, base = raw.get("trajectory"), default.get("trajectory", {})
    if not isinstance(traj, dict) or traj.get("kind", base.get("kind")) == base.get("kind"):
        return
    kind = traj.get("kind")
    if not isinstance(kind, str) or kind not in TRAJECTORY_KINDS:
        return  # validation names the bad kind
    used = TrajectorySection.used_keys(kind)
    for key in [k for k in traj if k not in used and k in base and traj[k] == base[k]]:
        del traj[key]


def refuse_experiment_seed(table: dict[str, Any], source: str, key: str, owner: str) -> None:
    """A seed in the experiment table of a study or an evolution would be ignored (every
    network's seed is drawn from ``owner``): refuse it."""
    if "seed" in table:
        raise ConfigError(
            f"{source}: {key}: not used (every network's seed is drawn from {owner}); remove it, "
            f"or set {owner}"
        )


def load_experiment(
    path: str | Path | None = None,
    *,
    overrides: tuple[str, ...] | list[str] = (),
    seed: int | None = None,
) -> Experiment:
    """Read and validate an experiment file.

    Parameters
    ----------
    path : path, optional
        The experiment file (docs/experiment.md), read on top of the embedded default (the
        paper's experiment); None: the embedded default itself.
    overrides : sequence of str
        ``--set key.path=value`` texts, applied before validation.
    seed : int, optional
        The top-level ``seed`` in place of the file's.

    Returns
    -------
    Experiment
        The validated experiment.

    Raises
    ------
    ConfigError
        An unreadable file, an unknown key or a bad value, named with the file and key path.
    """
    if path is None:
        return build_experiment(None, "<default experiment>", overrides=overrides, seed=seed)
    table = load_toml(path)
    check_file_kind(table, str(path), "experiment file")
    return build_experiment(table, str(path), overrides=overrides, seed=seed)


def dump_toml(model: BaseModel) -> str:
    """A validated model as TOML text (None values left out: TOML has no null)."""
    return tomli_w.dumps(_drop_none(model.model_dump(mode="json")))


def _drop_none(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _drop_none(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_drop_none(v) for v in obj if v is not None]
    return obj
