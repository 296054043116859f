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
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lmorph.control import (
    ExploitationSection,
    LearningSection,
    PerturbationSection,
    TrajectorySection,
)
from lmorph.errors import ConfigError
from lmorph.growth import ArmSection, GrowthFile, GrowthSection, parse_growth_tables
from lmorph.growth.config import clean_validation_error
from lmorph.lsystem import Grammar
from lmorph.physics import PhysicsConfig
from lmorph.seeds import MAX_SEED
from lmorph.tomlio import load_toml
from lmorph.validation import format_validation_error

DEFAULT_NAME = "paper"
REPLACED_WHOLE: frozenset[tuple[str, ...]] = frozenset(
    {("lsystem",), ("growth", "symbols"), ("perturbation",)}
)


class ExperimentConfig(BaseModel):
    """A whole experiment, validated; see ``docs/experiment.md`` for every key and its default."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int = Field(default=1, ge=0, le=MAX_SEED, description="seed of every random stream")
    lsystem: dict[str, Any]
    arm: ArmSection = ArmSection()
    growth: GrowthSection = GrowthSection()
    physics: PhysicsConfig = PhysicsConfig()
    trajectory: TrajectorySection = TrajectorySection()
    learning: LearningSection = LearningSection()
    exploitation: ExploitationSection = ExploitationSection()
    perturbation: list[PerturbationSection] = []


@dataclass(frozen=True)
class Experiment:
    """A validated experiment, its parsed grammar and growth tables, and where it came from."""

    config: ExperimentConfig
    growth_file: GrowthFile
    source: str
    raw: dict[str, Any]

    @property
    def grammar(self) -> Grammar:
        return self.growth_file.grammar

    def to_toml(self) -> str:
        """The resolved configuration, every default filled in, as TOML text."""
        return dump_toml(self.config)


def default_table() -> dict[str, Any]:
    """The embedded default experiment (the paper's) as a raw TOML table."""
    text = resources.files("lmorph").joinpath("data/paper.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def merge(base: dict[str, Any], top: dict[str, Any], path: tuple[str, ...] = ()) -> dict[str, Any]:
    """``top`` over ``base``, key by key; tables in :data:`REPLACED_WHOLE` replace as a whole."""
    out = copy.deepcopy(base)
    for key, value in top.items():
        here = (*path, key)
        if (
            isinstance(value, dict)
            and isinstance(out.get(key), dict)
            and here not in REPLACED_WHOLE
        ):
            out[key] = merge(out[key], value, here)
        else:
            out[key] = copy.deepcopy(value)
    return out


def parse_override(text: str) -> tuple[list[str | int], Any]:
    """Split ``key.path=value``; the value is read as a TOML value, else taken as a string.

    List items are addressed by index: ``perturbation.0.start=12``.
    """
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set {text!r}: expected key.path=value")
    parts: list[str | int] = []
    for part in key.split("."):
        if not part:
            raise ConfigError(f"--set {text!r}: empty key in {key!r}")
        parts.append(int(part) if part.isdigit() else part)
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return parts, parsed


def apply_override(table: dict[str, Any], text: str) -> None:
    """Apply one ``--set key.path=value`` to a raw table in place."""
    parts, value = parse_override(text)
    node: Any = table
    for i, part in enumerate(parts[:-1]):
        where = ".".join(map(str, parts[: i + 1]))
        if isinstance(node, list):
            if not isinstance(part, int) or part >= len(node):
                raise ConfigError(f"--set {text!r}: {where}: no such list item")
            node = node[part]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ConfigError(f"--set {text!r}: {where}: is a value, not a table")
    last = parts[-1]
    if isinstance(node, list):
        if not isinstance(last, int) or last >= len(node):
            raise ConfigError(f"--set {text!r}: no such list item {last}")
        node[last] = value
    elif isinstance(node, dict):
        node[str(last)] = value
    else:
        raise ConfigError(f"--set {text!r}: {'.'.join(map(str, parts[:-1]))}: is not a table")


def build_experiment(
    table: dict[str, Any] | None = None,
    source: str = "<default>",
    *,
    overrides: tuple[str, ...] | list[str] = (),
    seed: int | None = None,
) -> Experiment:
    """Merge ``table`` over the default, apply overrides and the seed, validate everything.

    Raises:
        ConfigError: with the file and the key path of every problem found.
    """
    raw = merge(default_table(), table or {})
    for text in overrides:
        apply_override(raw, text)
    if seed is not None:
        raw["seed"] = seed
    try:
        config = ExperimentConfig.model_validate(raw)
    except ValidationError as exc:
        # clean_validation_error drops pydantic's union tags from key paths (symbols, region)
        raise ConfigError(format_validation_error(clean_validation_error(exc), source)) from None
    # the grammar, and the checks across [lsystem], [arm] and [growth] (symbols, inputs in region)
    growth_file = parse_growth_tables(raw, source)
    return Experiment(config=config, growth_file=growth_file, source=source, raw=raw)


def load_experiment(
    path: str | Path | None = None,
    *,
    overrides: tuple[str, ...] | list[str] = (),
    seed: int | None = None,
) -> Experiment:
    """Read and validate an experiment file (None: the embedded default)."""
    if path is None:
        return build_experiment(None, "<default experiment>", overrides=overrides, seed=seed)
    return build_experiment(load_toml(path), str(path), overrides=overrides, seed=seed)


def dump_toml(model: BaseModel) -> str:
    """A validated model as TOML text (None values left out: TOML has no null)."""
    return tomli_w.dumps(_drop_none(model.model_dump(mode="json")))


def _drop_none(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _drop_none(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_drop_none(v) for v in obj if v is not None]
    return obj
