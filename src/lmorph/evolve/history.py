"""An evolution's ``history.jsonl`` lines read by field (:class:`HistoryRow`).

The file's format is the search's (:mod:`lmorph.evolve.search` writes one JSON object per
evaluated genome and generation, docs/evolution.md); this module only reads it: every reader of
the history (the summary, the final round, the MAP-Elites archive) takes typed records, and the
network rows inside a line are :class:`lmorph.study.frame.StudyRow` records, as a study's are.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from lmorph.errors import ConfigError
from lmorph.study.frame import StudyRow

if TYPE_CHECKING:
    from lmorph.evolve.generator import GeneratorGenome
    from lmorph.evolve.genome import Genome

#: The keys every history line has (a final-round line also ``evolution_pooled``).
KEYS = (
    "task",
    "generation",
    "index",
    "key",
    "kind",
    "origin",
    "parents",
    "born",
    "genome",
    "text",
    "seeds",
    "fitness",
    "pooled",
    "score",
    "diagnostics",
    "networks",
)


@dataclass(frozen=True)
class HistoryRow:
    """One ``history.jsonl`` line: a genome evaluated in one generation (or the final round).

    Attributes
    ----------
    task : str
        ``gGGGG/iIIII``, or ``final/KEY`` for the final round.
    generation, index : int
        The generation (the number of generations for the final round) and the genome's place
        in it (its place among the finalists).
    key, kind, text : str
        The genome's key, ``"grammar"`` or ``"generator"``, its tables as TOML.
    genome : mapping
        The genome as JSON (:meth:`genome_of` makes it).
    origin : str
        How it was made (``seed``, ``mutant``, ``crossover``, ``random``, ``cmaes``, ``final``).
    parents : tuple of str
        The parents' keys; born: the generation it was made in.
    seeds : tuple of int
        The network seeds it was evaluated on.
    fitness, pooled : mapping
        :meth:`lmorph.evolve.fitness.Fitness.to_json` of this generation alone and pooled over
        every generation it was evaluated in (the final round: its own).
    score : float
        The pooled score.
    diagnostics : mapping
        Medians over its networks (:func:`lmorph.evolve.fitness.diagnostics`).
    networks : tuple of StudyRow
        Its network evaluations.
    evolution_pooled : mapping or None
        A finalist's pooled fitness of the generations (final-round lines only).
    """

    task: str
    generation: int
    index: int
    key: str
    kind: str
    origin: str
    parents: tuple[str, ...]
    born: int
    genome: Mapping[str, Any]
    text: str
    seeds: tuple[int, ...]
    fitness: Mapping[str, Any]
    pooled: Mapping[str, Any]
    score: float
    diagnostics: Mapping[str, Any]
    networks: tuple[StudyRow, ...]
    evolution_pooled: Mapping[str, Any] | None = None

    @property
    def final(self) -> bool:
        """A line of the final round."""
        return self.origin == "final"

    @classmethod
    def from_json(cls, row: Mapping[str, Any]) -> HistoryRow:
        """The record of a history line (as parsed from JSON).

        Raises
        ------
        ConfigError
            A line without one of :data:`KEYS`.
        """
        missing = [k for k in KEYS if k not in row]
        if missing:
            raise ConfigError(f"history row {row.get('task')!r}: no {', '.join(missing)}")
        return cls(
            task=str(row["task"]),
            generation=int(row["generation"]),
            index=int(row["index"]),
            key=str(row["key"]),
            kind=str(row["kind"]),
            origin=str(row["origin"]),
            parents=tuple(row["parents"]),
            born=int(row["born"]),
            genome=row["genome"],
            text=str(row["text"]),
            seeds=tuple(int(s) for s in row["seeds"]),
            fitness=row["fitness"],
            pooled=row["pooled"],
            score=float(row["score"]),
            diagnostics=row["diagnostics"],
            # the network rows are written without their variant (always "evolve")
            networks=tuple(StudyRow.from_row({"variant": "evolve", **n}) for n in row["networks"]),
            evolution_pooled=row.get("evolution_pooled"),
        )

    def genome_of(self) -> Genome | GeneratorGenome:
        """The genome this line evaluated."""
        from lmorph.evolve.generator import GeneratorGenome
        from lmorph.evolve.genome import Genome

        if self.kind == "generator":
            return GeneratorGenome.from_json(dict(self.genome))
        return Genome.from_json(dict(self.genome))


def history_rows(rows: Iterable[Mapping[str, Any]]) -> list[HistoryRow]:
    """The records of history lines, in order."""
    return [HistoryRow.from_json(r) for r in rows]
