"""Growth files: ``[lsystem]``, ``[arm]`` and ``[growth]``, alone or inside an experiment file."""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np

from lmorph.errors import ConfigError
from lmorph.growth.config import ArmSection, GrowthSection, parse_section
from lmorph.growth.interpreter import check_compatible, grow
from lmorph.io.tomlio import load_toml
from lmorph.lsystem import Grammar, derive
from lmorph.network import Network


class GrowthFile(NamedTuple):
    """What a growth file holds (unpacks as ``grammar, arm, growth``)."""

    grammar: Grammar
    arm: ArmSection
    growth: GrowthSection


def make_growth_file(
    grammar: Grammar, arm: ArmSection, growth: GrowthSection, source: str = "<growth>"
) -> GrowthFile:
    """A :class:`GrowthFile` of tables already validated, after the checks across them: the
    region holds the inputs and anchors, targets exist (:func:`check_compatible`), and every
    key of ``growth.symbols`` is a symbol of the grammar.

    Raises:
        ConfigError: naming ``source`` and the key.
    """
    check_compatible(arm, growth, source)
    names = grammar.symbols()
    for sym in growth.symbols:
        if sym not in names:
            known = ", ".join(sorted(names))
            raise ConfigError(
                f"{source}: growth.symbols.{sym}: the grammar has no symbol {sym!r} "
                f"(its symbols: {known})"
            )
    return GrowthFile(grammar, arm, growth)


def parse_growth_tables(data: dict[str, Any], source: str = "<growth>") -> GrowthFile:
    """Validate the ``lsystem``, ``arm`` and ``growth`` tables of a parsed TOML document.

    Other top-level tables are ignored (an experiment file may hold more). ``[arm]`` may be
    absent (the paper's arm); ``[lsystem]`` and ``[growth]`` are required.

    Raises:
        ConfigError: (``GrammarError`` for the grammar) naming ``source`` and the key.
    """
    for key in ("lsystem", "growth"):
        if key not in data:
            raise ConfigError(f"{source}: missing table [{key}]")
    grammar = Grammar.from_table(data["lsystem"], source=source, key_prefix="lsystem")
    arm = parse_section(ArmSection, data.get("arm"), source, "arm")
    growth = parse_section(GrowthSection, data["growth"], source, "growth")
    return make_growth_file(grammar, arm, growth, source)


def load_growth_file(path: str | Path) -> GrowthFile:
    """Read and validate a growth file; errors name the file and the key."""
    p = Path(path)
    return parse_growth_tables(load_toml(p), str(p))


def grow_file(
    path: str | Path | GrowthFile,
    seed: int | np.random.SeedSequence | None = None,
    *,
    source: str | None = None,
) -> Network:
    """Derive the file's grammar and grow its final word.

    ``seed`` (when given) sets both the derivation seed and the growth seed; otherwise the
    derivation uses ``[lsystem] seed`` and the growth ``[growth] seed``. The two use separate
    random streams.
    """
    gf = path if isinstance(path, GrowthFile) else load_growth_file(path)
    dseed = None if seed is None or isinstance(seed, np.random.SeedSequence) else int(seed)
    words = derive(gf.grammar, seed=dseed)
    if source is None and not isinstance(path, GrowthFile):
        source = str(path)
    return grow(words[-1], gf.arm, gf.growth, seed, source=source)


class GrowsNetwork(Protocol):
    """What :func:`grow_network` needs of an experiment (:class:`lmorph.config.Experiment`)."""

    @property
    def growth_file(self) -> GrowthFile: ...
    @property
    def seed(self) -> int: ...
    @property
    def source(self) -> str: ...


def grow_network(experiment: GrowsNetwork, seed: int | None = None) -> Network:
    """The experiment's network: its grammar derived and grown with the experiment's seed
    (``seed``, when given, in its place: the same network as the experiment with that seed)."""
    return grow_file(
        experiment.growth_file,
        experiment.seed if seed is None else seed,
        source=experiment.source,
    )
