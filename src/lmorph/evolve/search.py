"""Running an evolution: generations of genomes, evaluated through the study seam, resumable.

Output folder ``DIR``:

- ``evolve.json``: the resolved evolution and its fingerprint (a different evolution is refused);
- ``evaluations.jsonl``: one row per network evaluation (task ``gGGGG/iIIII/KK``), appended as
  each finishes (so a killed run loses at most the evaluations in flight);
- ``history.jsonl``: one row per evaluated genome and generation (``gGGGG/iIIII``): generation,
  index, key, origin, parents, the genome (JSON and TOML text), the network seeds, the
  generation's and the pooled fitness, the diagnostics (medians over its networks) and the
  network rows;
- ``checkpoint.json``: after every generation, the population with its pooled fitness (and the
  CMA-ES state): rerunning the same command resumes after the last complete generation and
  ends exactly like an unbroken run. The checkpoint is a shortcut, not the record: when it is
  damaged (empty, cut short, not the shape written) or ``history.jsonl`` lacks a row of a
  checkpointed generation, the generations are replayed from generation 0 (the search is
  deterministic; every evaluation in ``evaluations.jsonl`` is reused, a lost one run again, a
  lost history row written again), so the result still equals an unbroken run;
- ``summary.json``, ``report.html``, ``best/`` (written at the end; see :mod:`.results`).

The final round (``final`` > 0): after the last generation the ``final`` best genomes (by
:func:`lmorph.evolve.fitness.rank` of their pooled fitness) are evaluated on ``final_networks``
fresh networks, the same for each (:func:`lmorph.evolve.fitness.final_seeds`, a stream no generation
and no held-out study draws from; tasks ``final/KEY/KK``, history rows ``final/KEY`` with
``origin = "final"``), and the best genome is the best of the finalists *on those networks
alone*: the evaluations that selected them are biased upwards (the winner's curse), a fresh
sample is not. It resumes like a generation, and it can be added to a finished run.

Generation g draws its operators from ``lmorph.seeds.generator(seed, "evolve.search", g)`` and
its networks from :func:`lmorph.evolve.fitness.generation_seeds`, so nothing depends on the
number of workers or the order in which evaluations finish. A run is a sequence of steps
(:func:`evolution_steps`: each generation yields the evaluations it lacks); one driver,
:func:`run_side_by_side`, submits the evaluations of one run or of several (the repeats of
:mod:`lmorph.evolve.repeats`) to one executor, so several runs use the workers at once and each
ends as it would alone.

Algorithms:

- ``ga``: generational with elitism; tournament selection (DEAP's ``selTournament``), a child
  is a crossover of two winners (probability ``crossover``) or a copy of one, then 1 to
  ``mutations`` operators of :func:`lmorph.evolve.genome.mutate`. Elites are evaluated again on
  every generation's networks and pool their results.
- ``random``: every generation ``population`` fresh random genomes (the control).

In both, a child or random genome whose network for the generation's first seed cannot be
grown within ``masses`` is drawn again (up to :data:`REDRAWS` times; :data:`REDRAWS_RANDOM`
for random genomes), so evaluations are spent on genomes of the size the comparison needs. The
check (:meth:`_Search._grows`) refuses a word too short for the range from its derivation and
stops a growth once too much of it is joined to the arm: the answers of growing fully, cheaper.
- ``cmaes``: CMA-ES (pycma) over the continuous parameters in [0, 1] of a fixed grammar
  structure (space ``grammar``) or of a random generator (space ``generator``); the
  generation's score is its fitness.
"""

from __future__ import annotations

import base64
import json
import math
import pickle
import random as pyrandom
import sys
from collections import deque
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lmorph import __version__, seeds
from lmorph.errors import ConfigError
from lmorph.evolve.config import Evolution
from lmorph.evolve.fitness import (
    Fitness,
    diagnostics,
    final_seeds,
    generation_seeds,
    rank,
    specs,
)
from lmorph.evolve.generator import (
    GeneratorGenome,
    GeneratorSpace,
    generator_from_random,
    mixture_points,
)
from lmorph.evolve.genome import (
    Arm,
    Genome,
    crossover,
    get_vector,
    mutate,
    numeric_genes,
    random_genome,
    set_vector,
)
from lmorph.evolve.history import HistoryRow, history_rows
from lmorph.growth.interpreter import Builder
from lmorph.growth.trace import Recorder
from lmorph.io.fileio import FolderLock, check_own_folder, make_dir, write_atomic
from lmorph.network import FREE
from lmorph.study.evaluate import EvaluationSpec, evaluate
from lmorph.study.frame import StudyRow
from lmorph.study.results import ResultsLog, read_rows

if TYPE_CHECKING:
    from lmorph.config import Experiment

AnyGenome = Genome | GeneratorGenome
#: Draws of a child (or random genome) until one grows within the size range.
REDRAWS = 10
REDRAWS_RANDOM = 50
#: Growth instructions that place no mass and no spring (the size check's bound, _too_small).
_PLACES_NOTHING = frozenset({"move", "turn", "jump", "push", "pop", "noop"})


class _TooBig(Exception):
    """Internal: a growth watched by :class:`_SizeWatch` went past the size range."""


class _SizeWatch(Recorder):
    """Stops a growth (raises :class:`_TooBig`) once more than ``masses`` masses or
    ``springs`` springs are joined to an input or anchor. Growth only adds masses and springs
    and its pruning removes only what is not joined to one, so these are in the final network:
    a stopped growth is one whose network is too large. Records nothing."""

    def __init__(self, masses: int, springs: int) -> None:
        super().__init__()
        self.max_masses, self.max_springs = masses, springs
        self.parent: list[int] = []
        self.size: list[int] = []
        self.links: list[int] = []  # springs of each component (at its root)
        self.rooted: list[bool] = []
        self.n_masses = self.n_springs = 0  # of the rooted components
        self.seen = self.seen_springs = 0

    def _find(self, i: int) -> int:
        parent = self.parent
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def start(self, b: Builder) -> None:
        self.seen_springs = 0
        self._add_masses(b)

    def _add_masses(self, b: Builder) -> None:
        for i in range(self.seen, b.n):
            fixed = b.kinds[i] != FREE
            self.parent.append(i)
            self.size.append(1)
            self.links.append(0)
            self.rooted.append(fixed)
            self.n_masses += fixed
        self.seen = b.n

    def event(
        self,
        index: int,
        mod: Any,
        op: str,
        before: Any,
        after: Any,
        b: Builder,
        *args: Any,
        **kwargs: Any,
    ) -> None:
        self._add_masses(b)
        for a, c in b.springs[self.seen_springs :]:
            ra, rc = self._find(a), self._find(c)
            if ra == rc:
                self.links[ra] += 1
                self.n_springs += self.rooted[ra]
            else:
                for r in (ra, rc):
                    if self.rooted[r]:
                        self.n_masses -= self.size[r]
                        self.n_springs -= self.links[r]
                self.parent[ra] = rc
                self.size[rc] += self.size[ra]
                self.links[rc] += self.links[ra] + 1
                self.rooted[rc] = self.rooted[rc] or self.rooted[ra]
                if self.rooted[rc]:
                    self.n_masses += self.size[rc]
                    self.n_springs += self.links[rc]
        self.seen_springs = len(b.springs)
        if self.n_masses > self.max_masses or self.n_springs > self.max_springs:
            raise _TooBig

    def finish(self, b: Builder, network: Any) -> None:
        pass


@dataclass
class Individual:
    """A genome in a population: its pooled fitness and where it came from."""

    genome: AnyGenome
    fitness: Fitness = field(default_factory=Fitness)
    origin: str = "seed"
    parents: tuple[str, ...] = ()
    born: int = 0
    last: Fitness = field(default_factory=Fitness)  # this generation's fitness alone

    def to_json(self) -> dict[str, Any]:
        f = self.fitness
        return {
            "genome": self.genome.to_json(),
            "kind": "generator" if isinstance(self.genome, GeneratorGenome) else "grammar",
            "fitness": f.state(),
            "origin": self.origin,
            "parents": list(self.parents),
            "born": self.born,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Individual:
        g = data["genome"]
        genome: AnyGenome = (
            GeneratorGenome.from_json(g) if data["kind"] == "generator" else Genome.from_json(g)
        )
        f = data["fitness"]
        return cls(
            genome=genome,
            fitness=Fitness.from_state(f),
            origin=data["origin"],
            parents=tuple(data["parents"]),
            born=data["born"],
        )


@dataclass(frozen=True)
class EvolutionResult:
    """What :func:`run_evolution` did: where, the generations and evaluations, the best.

    Attributes
    ----------
    path : Path
        The evolution folder.
    generations : int
        The generations of the run.
    evaluations : int
        Network evaluations (closed-loop runs) of the whole run.
    ran : int
        Evaluations made by this call (the others were resumed).
    best : dict
        The best genome: ``fitness``, ``score``, ``text`` (its tables as TOML), ``genome``,
        ``diagnostics`` (medians over its networks).
    summary : dict
        ``summary.json`` (docs/evolution.md).
    """

    path: Path
    generations: int
    evaluations: int
    ran: int
    best: dict[str, Any]
    summary: dict[str, Any]

    @property
    def history(self) -> list[HistoryRow]:
        """The lines of ``history.jsonl`` read by field, in file order (one per genome and
        generation; :class:`lmorph.evolve.history.HistoryRow`)."""
        return history_rows(read_rows(self.path / "history.jsonl").values())

    def best_experiment(self) -> Experiment:
        """The best genome's complete experiment (``best/experiment.toml``, written with the
        report), ready to :meth:`~lmorph.config.Experiment.run`."""
        from lmorph.config import load_experiment

        return load_experiment(self.path / "best" / "experiment.toml")


class _Randn:
    """CMA-ES's normal numbers from a Generator (picklable, so a checkpoint holds its state)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


class _Search:
    """The state of one run: settings, the base genome, the CMA-ES state."""

    def __init__(self, evo: Evolution) -> None:
        from lmorph.config import build_experiment

        self._xs: list[Any] = []
        self.evo = evo
        self.s = evo.settings
        exp = build_experiment(evo.base, f"{evo.source}: base experiment")
        gf = exp.growth_file
        self.arm = Arm(inputs=len(gf.arm.inputs), anchors=len(gf.arm.anchors))
        base_tables = evo.structure if evo.structure is not None else evo.base
        if self.s.init == "paper" and evo.structure is None:
            from lmorph.config import default_table

            base_tables = default_table()
        self.base_genome: Genome | None = None
        if self.s.space == "grammar":
            try:
                self.base_genome = Genome.from_tables(
                    base_tables["lsystem"], base_tables.get("growth", {})
                )
            except (ValueError, KeyError) as exc:
                if self.s.init != "random" or self.s.algorithm == "cmaes":
                    raise ConfigError(
                        f"{evo.source}: the base grammar cannot be a genome ({exc}); set "
                        "evolve.init = 'random' or give evolve.structure"
                    ) from None
        springs = dict(evo.base.get("growth", {}).get("springs", {}))
        for k, v in (
            ("k1", (1.0, 10.0)),
            ("k3", (100.0, 200.0)),
            ("d1", (1.0, 10.0)),
            ("d3", (100.0, 200.0)),
        ):
            springs.setdefault(k, v)
        self.template_box = _template_box(exp)
        self.gspace = GeneratorSpace(
            self.s.family,
            self.s.generator,
            mixture_points(len(gf.arm.inputs)),
            self.template_box,
        )
        self.base_generator = self.gspace.base(springs)
        if self.s.space == "generator" and evo.structure is not None:
            try:
                self.base_generator = generator_from_random(self.s.family, evo.structure["random"])
            except ValueError as exc:  # pydantic.ValidationError included
                raise ConfigError(
                    f"{evo.source}: evolve.structure: not a generator genome ({exc})"
                ) from None
        self.genes = numeric_genes(self.base_genome) if self.base_genome is not None else []
        self.es: Any = None
        #: the history rows so far (map_elites builds its archive from them)
        self.rows: Callable[[], list[HistoryRow]] = list
        #: (genome key, generation) -> whether it grows within the size range
        self._checked: dict[tuple[str, int], bool] = {}
        #: (grammar table, seed) -> (grammar, derived word, symbol counts) or None
        self._words: dict[tuple[str, int], tuple[Any, Any, Any] | None] = {}
        self._base_growth: dict[str, Any] = dict(evo.base.get("growth", {}))
        self._base_arm = gf.arm

    # ------------------------------------------------------------- generations
    def rng(self, generation: int) -> np.random.Generator:
        return seeds.generator(self.s.seed, "evolve.search", generation)

    def initial(self) -> list[Individual]:
        rng = self.rng(0)
        n = self.s.population
        if self.s.algorithm == "cmaes":
            self._start_cmaes()
            return self._ask()
        if self.s.space == "generator":  # random search over generators
            return [
                Individual(self.gspace.genome(rng.random(self.gspace.size)), origin="random")
                for _ in range(n)
            ]
        out: list[Individual] = []
        if self.evo.seeds:  # evolve.seeds: a MAP-Elites run's elites, then their mutants
            elites = [Genome.from_json(d) for d in self.evo.seeds]
            out = [Individual(g, origin="seed") for g in elites[:n]]
            while len(out) < n:
                parent = elites[int(rng.integers(len(elites)))]
                g = self._viable(0, lambda p=parent: self._mutant(p, rng))  # type: ignore[misc]
                out.append(Individual(g, origin="mutant", parents=(parent.key,)))
            return out
        if self.s.init in ("base", "paper") and self.s.algorithm in ("ga", "map_elites"):
            base = self.base_genome
            assert base is not None
            out.append(Individual(base, origin="seed"))
            n_random = round(self.s.random_share * (n - 1))
            while len(out) < n - n_random:
                g = self._viable(0, lambda: self._mutant(base, rng))
                out.append(Individual(g, origin="mutant", parents=(base.key,)))
        while len(out) < n:
            g = self._viable(0, lambda: random_genome(rng, self.arm), tries=REDRAWS_RANDOM)
            out.append(Individual(g, origin="random"))
        return out

    def _mutant(self, g: Genome, rng: np.random.Generator) -> Genome:
        for _ in range(int(rng.integers(1, self.s.mutations + 1))):
            g = mutate(g, rng, self.arm)
        return g

    def _viable(self, generation: int, make: Callable[[], Genome], tries: int = REDRAWS) -> Genome:
        """The first of up to ``tries`` genomes from ``make`` whose network for the
        generation's first seed grows within the size range (else the last one drawn)."""
        g = make()
        for _ in range(tries - 1):
            if self._grows(g, generation):
                break
            g = make()
        return g

    def _grows(self, g: Genome, generation: int) -> bool:
        """Whether ``g`` grows a network of the allowed size for the generation's first seed.

        Decided by the derivation alone when it can be (:meth:`_too_small`: the word cannot
        place enough masses or springs), else by growing the network; each genome's answer is
        kept for its generation (a redrawn child is often a genome already checked). The
        answer is always that of growing the network, so the draws do not depend on the
        shortcut."""
        memo_key = (g.key, generation)
        known = self._checked.get(memo_key)
        if known is None:
            known = not self._too_small(g, generation) and self._grows_fully(g, generation)
            if len(self._checked) > 4096:
                self._checked.clear()
            self._checked[memo_key] = known
        return known

    def _derived(self, g: Genome, generation: int) -> tuple[Any, Any, Any] | None:
        """The grammar of ``g``, its derived word for the generation's first seed and the word's
        symbol counts, or None when the grammar or its derivation is refused. Kept per grammar
        and generation: the numeric operators leave a child's grammar as its parent's."""
        from collections import Counter

        from lmorph.errors import LmorphError
        from lmorph.lsystem import Grammar, derive

        seed = generation_seeds(self.s.seed, generation, 1)[0]
        table = g.tables(self.s.max_symbols)["lsystem"]  # an experiment's [lsystem] (whole)
        key = (json.dumps(table, sort_keys=True), seed)
        if key not in self._words:
            try:
                grammar = Grammar.from_table(table, "<genome>")
                word = derive(grammar, seed=seed)[-1]  # as grow_network derives
                self._words[key] = (grammar, word, Counter(m.name for m in word))
            except LmorphError:
                self._words[key] = None
            if len(self._words) > 512:
                self._words.pop(next(iter(self._words)))
        return self._words[key]

    def _too_small(self, g: Genome, generation: int) -> bool:
        """Whether ``g``'s derived word (for the generation's first seed) cannot grow a network
        of the allowed size: every mass beyond the arm's comes from a ``mass`` module, every
        spring from a ``mass`` module that links or a ``spring`` module, and pruning only
        removes, so their counts bound the network from above. False when the derivation
        fails (growing decides then)."""
        derived = self._derived(g, generation)
        if derived is None:
            return False
        counts = derived[2]
        masses = self.arm.inputs + self.arm.anchors
        springs = 0
        for sym, ins in g.symbols:
            n = counts.get(sym, 0)
            if ins["op"] == "mass":
                masses += n
                springs += n if ins.get("link", True) else 0
            elif ins["op"] == "spring":
                springs += n
            elif ins["op"] not in _PLACES_NOTHING and n:
                return False  # an op this bound does not know: growing decides
        return masses < self.s.masses[0] or springs < self.s.springs[0]

    def _grows_fully(self, g: Genome, generation: int) -> bool:
        """:meth:`_grows` by growing the network of the derived word over the base's arm and
        growth tables (as :func:`lmorph.config.build_experiment` and
        :func:`lmorph.growth.grow_network` would); the growth stops as soon as the masses and
        springs already joined to the arm exceed the size range (:class:`_SizeWatch`)."""
        from lmorph.config import merge
        from lmorph.errors import LmorphError
        from lmorph.growth import grow
        from lmorph.growth.config import GrowthSection, parse_section
        from lmorph.growth.files import make_growth_file
        from lmorph.study.evaluate import size_problem

        derived = self._derived(g, generation)
        if derived is None:
            return False
        grammar, word, _counts = derived
        seed = generation_seeds(self.s.seed, generation, 1)[0]
        table = merge(self._base_growth, g.tables(self.s.max_symbols)["growth"], ("growth",))
        try:
            growth = parse_section(GrowthSection, table, "<genome>", "growth")
            gf = make_growth_file(grammar, self._base_arm, growth, "<genome>")
            watch = _SizeWatch(self.s.masses[1], self.s.springs[1])
            net = grow(word, gf.arm, gf.growth, seed, trace=watch)
        except (LmorphError, _TooBig):
            return False
        return size_problem(net, self.s.masses, self.s.springs) is None

    def next(self, generation: int, pop: list[Individual]) -> list[Individual]:
        """The population of ``generation`` from the evaluated previous one."""
        if self.s.algorithm == "cmaes":
            return self._ask()
        rng = self.rng(generation)
        if self.s.algorithm == "random":
            if self.s.space == "generator":
                return [
                    Individual(
                        self.gspace.genome(rng.random(self.gspace.size)),
                        origin="random",
                        born=generation,
                    )
                    for _ in range(self.s.population)
                ]
            return [
                Individual(
                    self._viable(
                        generation, lambda: random_genome(rng, self.arm), tries=REDRAWS_RANDOM
                    ),
                    origin="random",
                    born=generation,
                )
                for _ in range(self.s.population)
            ]
        if self.s.algorithm == "map_elites":
            return self._from_archive(generation, pop, rng)
        return self._breed(generation, pop, rng)

    def _from_archive(
        self, generation: int, pop: list[Individual], rng: np.random.Generator
    ) -> list[Individual]:
        """MAP-Elites: ``population`` children of elites drawn uniformly from the archive of
        the history so far (:mod:`lmorph.evolve.archive`); the population itself when no row
        has both descriptors yet."""
        from lmorph.evolve.archive import elites

        parents = [e["row"].genome_of() for e in elites(self.evo, self.rows())]
        pool = [p for p in parents if isinstance(p, Genome)] or [
            i.genome for i in pop if isinstance(i.genome, Genome)
        ]
        out: list[Individual] = []
        while len(out) < self.s.population:
            pair: tuple[Genome, Genome | None]
            if len(pool) > 1 and rng.random() < self.s.crossover:
                i, j = rng.choice(len(pool), size=2, replace=False)
                pair = (pool[int(i)], pool[int(j)])
                keys: tuple[str, ...] = (pair[0].key, pair[1].key)
                origin = "crossover"
            else:
                pair = (pool[int(rng.integers(len(pool)))], None)
                keys, origin = (pair[0].key,), "mutant"

            def make(pair: tuple[Genome, Genome | None] = pair) -> Genome:
                a, b = pair
                return self._mutant(a if b is None else crossover(a, b, rng, self.arm), rng)

            child = self._viable(generation, make)
            out.append(Individual(child, origin=origin, parents=keys, born=generation))
        return out

    def _breed(
        self, generation: int, pop: list[Individual], rng: np.random.Generator
    ) -> list[Individual]:
        from deap import base, creator, tools

        if not hasattr(creator, "LmorphRank"):  # selection ranks like elitism: fitness.rank
            creator.create("LmorphRank", base.Fitness, weights=(1.0, 1.0))
        ranked = sorted(pop, key=_rank, reverse=True)
        out = [
            Individual(i.genome, i.fitness, i.origin, i.parents, i.born)
            for i in ranked[: self.s.elite]
        ]
        seen = {i.genome.key for i in out}
        wrapped = []
        for k, ind in enumerate(pop):
            w = _Wrapped(k)
            w.fitness = creator.LmorphRank(_rank(ind))
            wrapped.append(w)
        state = pyrandom.getstate()
        pyrandom.seed(int(rng.integers(2**63)))
        try:
            tries = 0
            parents: tuple[str, ...]
            while len(out) < self.s.population:
                tries += 1
                if rng.random() < self.s.crossover:
                    a, b = (pop[w.k] for w in tools.selTournament(wrapped, 2, self.s.tournament))
                    child = crossover(a.genome, b.genome, rng, self.arm)
                    parents, origin = (a.genome.key, b.genome.key), "crossover"
                else:
                    (w,) = tools.selTournament(wrapped, 1, self.s.tournament)
                    child, parents, origin = pop[w.k].genome, (pop[w.k].genome.key,), "mutant"
                parent = child
                child = self._viable(
                    generation,
                    lambda p=parent: self._mutant(p, rng),  # type: ignore[misc]
                )
                if child.key in seen and tries < 20 * self.s.population:
                    continue
                seen.add(child.key)
                out.append(Individual(child, origin=origin, parents=parents, born=generation))
        finally:
            pyrandom.setstate(state)
        return out

    # --------------------------------------------------------------- CMA-ES
    def _start_cmaes(self) -> None:
        import cma

        if self.s.space == "generator":
            x0 = self.gspace.vector(self.base_generator)
        else:
            assert self.base_genome is not None
            x0 = get_vector(self.base_genome, self.genes)
        self.es = cma.CMAEvolutionStrategy(
            list(x0),
            self.s.sigma,
            {
                "bounds": [0.0, 1.0],
                "popsize": self.s.population,
                "seed": int(seeds.child_seed(self.s.seed, "evolve.search", 0) % (2**31 - 1)) + 1,
                "verbose": -9,
                "randn": _Randn(self.rng(0)),
            },
        )

    def _ask(self) -> list[Individual]:
        xs = self.es.ask()
        self._xs = xs
        out = []
        for x in xs:
            if self.s.space == "generator":
                g: AnyGenome = self.gspace.genome(x)
            else:
                assert self.base_genome is not None
                g = set_vector(self.base_genome, self.genes, x)
            out.append(Individual(g, origin="cmaes"))
        return out

    def tell(self, scores: Sequence[float]) -> None:
        if self.es is not None:
            self.es.tell(self._xs, [-s if math.isfinite(s) else 10.0 for s in scores])

    def state(self) -> str | None:
        """The CMA-ES state (after its last ``tell``) for the checkpoint, or None."""
        if self.es is None:
            return None
        return base64.b64encode(pickle.dumps(self.es)).decode("ascii")

    def restore(self, text: str | None) -> None:
        if text is not None:
            self.es = pickle.loads(base64.b64decode(text))  # our own checkpoint file


class _Wrapped:
    """A population slot for DEAP's selection (DEAP reads ``.fitness``)."""

    def __init__(self, k: int) -> None:
        self.k = k
        self.fitness: Any = None


def _rank(ind: Individual) -> tuple[float, float]:
    """An individual's rank: :func:`lmorph.evolve.fitness.rank` of its pooled fitness."""
    return rank(ind.fitness.to_json())


def _template_box(experiment: Any) -> tuple[float, float, float, float]:
    """The bounding box of the base experiment's grown network (seed 0)."""
    from lmorph.errors import LmorphError
    from lmorph.growth import grow_network

    try:
        net = grow_network(experiment)
    except LmorphError:  # a base that cannot grow has no template: a box around the arm
        return (-10.0, 0.0, 10.0, 22.0)
    lo, hi = net.positions.min(axis=0), net.positions.max(axis=0)
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _eval_row(spec: EvaluationSpec) -> dict[str, Any]:
    return evaluate(spec).to_row()


# ------------------------------------------------------------------------- the loop
@dataclass
class _Batch:
    """Evaluations a run waits for before it goes on: its specs not yet in its log."""

    specs: list[EvaluationSpec]
    evals: ResultsLog


#: A run as steps: it yields the evaluations it waits for and returns its result.
Steps = Generator[_Batch, None, EvolutionResult]


def run_evolution(
    evo: Evolution,
    out: str | Path,
    *,
    executor: Executor | None = None,
    progress: bool | None = None,
    report: bool = True,
    on_generation: Callable[[int], None] | None = None,
) -> EvolutionResult:
    """Run (or resume) an evolution into ``out``; see the module docstring.

    Parameters
    ----------
    evo : Evolution
        The loaded evolution (:func:`lmorph.evolve.load_evolution`).
    out : path
        The evolution folder; a checkpoint there resumes.
    executor : Executor, optional
        Where evaluations run (default: serially here); see
        :func:`lmorph.study.executors.make_executor`.
    progress : bool, optional
        A progress bar with generation, best fitness, rate and time left (None: on a
        terminal only).
    report : bool
        Write ``summary.json``, ``report.html`` and ``best/`` at the end.
    on_generation : callable, optional
        Called with each generation's index once it is checkpointed.

    Returns
    -------
    EvolutionResult
        The generations, the evaluations, the best genome and the summary.

    Raises
    ------
    ConfigError
        ``out`` holds another evolution, or is in use.
    """
    if evo.settings.repeats > 1:
        raise ConfigError(
            f"{evo.source}: evolve.repeats = {evo.settings.repeats}: run the repeats with "
            "lmorph.evolve.repeats.run_repeats (or lmorph evolve), or one with evo.repeat(r)"
        )
    bar = progress_bar(f"lmorph evolve {evo.name}", planned_evaluations(evo), progress)
    try:
        steps = evolution_steps(evo, out, bar, report=report, on_generation=on_generation)
        (result,) = run_side_by_side([steps], executor, bar)
    finally:
        bar.close()
    return result


def planned_evaluations(evo: Evolution) -> int:
    """The network evaluations of one run of ``evo`` (generations and final round)."""
    s = evo.settings
    return s.generations * s.population * s.networks + s.final * s.final_networks


def progress_bar(desc: str, total: int, progress: bool | None) -> Any:
    """A tqdm bar on stderr (``progress`` None: on a terminal only)."""
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit="eval",
        file=sys.stderr,
        smoothing=0.05,
        dynamic_ncols=True,
        disable=(not progress) if progress is not None else None,
    )


def evolution_steps(
    evo: Evolution,
    out: str | Path,
    bar: Any,
    *,
    report: bool = True,
    on_generation: Callable[[int], None] | None = None,
) -> Steps:
    """The run of :func:`run_evolution` as steps: each generation (and the final round) yields
    the evaluations it lacks, as a :class:`_Batch`, and goes on once the driver
    (:func:`run_side_by_side`) has appended them all to its log. The folder is locked from the
    first step to the last (closing the steps releases it)."""
    s = evo.settings
    out = make_dir(out, "evolution folder")
    search = _Search(evo)
    check_own_folder(out, "evolve.json", "lmorph evolve")  # before the lock file is made there
    with FolderLock(out, "lmorph evolve"):
        _check_meta(out, evo)
        ckpt = out / "checkpoint.json"
        total = planned_evaluations(evo)
        read_rows(out / "history.jsonl")  # a damaged history is refused before anything is made
        with (
            ResultsLog(out / "evaluations.jsonl") as evals,
            ResultsLog(out / "history.jsonl") as history,
        ):
            start, pop = _resume_point(ckpt, evo, search, history)
            ran = 0
            search.rows = lambda: history_rows(history.rows.values())
            if not bar.disable:  # the evaluations resumed: counted, not part of the rate
                done = min(len(evals.rows), total)
                bar.initial += done
                bar.n += done
                bar.refresh()
            for g in range(start, s.generations):
                pop = search.initial() if g == 0 or pop is None else search.next(g, pop)
                ran += yield from _evaluate_generation(g, pop, evo, evals, history)
                search.tell([i.last.score for i in pop])
                write_atomic(
                    ckpt,
                    json.dumps(
                        {
                            "generation": g,
                            "population": [i.to_json() for i in pop],
                            "cmaes": search.state(),
                            "lmorph": __version__,
                        }
                    )
                    + "\n",
                )
                best = max(pop, key=_rank)
                bar.set_postfix_str(
                    f"{evo.name} gen {g + 1}/{s.generations} best {best.fitness.success}/"
                    f"{best.fitness.networks}"
                )
                if on_generation is not None:
                    on_generation(g)
            if s.final:
                ran += yield from _final_round(evo, evals, history)
            rows = history_rows(history.rows.values())
    from lmorph.evolve.results import summarize, write_results

    summary = summarize(evo, rows)
    if report:
        write_results(evo, out, rows, summary)
    return EvolutionResult(
        path=out,
        generations=s.generations,
        evaluations=summary["evaluations"],
        ran=ran,
        best=summary["best"],
        summary=summary,
    )


def run_side_by_side(
    runs: Sequence[Steps], executor: Executor | None = None, bar: Any = None
) -> list[EvolutionResult]:
    """Drive ``runs`` (:func:`evolution_steps`) together on one executor: every run's waiting
    evaluations are submitted as soon as it yields them, so R runs keep the workers busy at
    once; each row is appended to its run's log as it finishes (a serial executor runs and
    appends each at once), and a run goes on once its batch is complete. Each run's history
    depends only on its own evaluations, so it is the same as run alone. On an error or an
    interrupt the queued evaluations are cancelled and every run closed (its folder unlocked).

    Returns
    -------
    list of EvolutionResult
        In the order of ``runs``.
    """
    from lmorph.study.executors import SerialExecutor

    ex = executor if executor is not None else SerialExecutor()
    serial = isinstance(ex, SerialExecutor)
    results: list[EvolutionResult | None] = [None] * len(runs)
    waiting = [0] * len(runs)
    futures: dict[Future, tuple[int, str, ResultsLog]] = {}
    ready = deque(range(len(runs)))

    def collect(block: bool) -> None:
        done = [f for f in futures if f.done()]
        if not done and block:
            done = list(wait(list(futures), return_when=FIRST_COMPLETED).done)
        for f in done:
            r, task, log = futures.pop(f)
            row = f.result()
            if row.get("task") != task:
                raise RuntimeError(f"evaluation of {task} returned a row for {row.get('task')}")
            log.append(row)
            if bar is not None:
                bar.update(1)
            waiting[r] -= 1
            if not waiting[r]:
                ready.append(r)

    try:
        while ready or futures:
            while ready:
                r = ready.popleft()
                try:
                    batch = next(runs[r])
                except StopIteration as stop:
                    results[r] = stop.value
                    continue
                waiting[r] = len(batch.specs)
                for sp in batch.specs:
                    futures[ex.submit(_eval_row, sp)] = (r, sp.task, batch.evals)
                    if serial:
                        collect(block=False)
            if futures:
                collect(block=True)
    except BaseException:
        for f in futures:
            f.cancel()
        for run in runs:
            run.close()
        raise
    assert all(res is not None for res in results)
    return [res for res in results if res is not None]


def _resume_point(
    ckpt: Path, evo: Evolution, search: _Search, history: ResultsLog
) -> tuple[int, list[Individual] | None]:
    """Where a run resumes: after the checkpoint's generation, with its population, when the
    checkpoint is whole and ``history.jsonl`` holds every row up to that generation; else at
    generation 0 with nothing, so that the generations are replayed from the evaluations on
    disk (each evaluation found in ``evaluations.jsonl`` is reused, a lost one is run again, a
    lost history row is written again): the result equals an unbroken run either way.
    A damaged checkpoint is announced on stderr."""
    s = evo.settings
    if not ckpt.exists() and not ckpt.is_symlink():
        return 0, None
    from lmorph.io.fileio import read_json

    try:
        data = read_json(ckpt, "checkpoint")
        if not isinstance(data, dict):
            raise ConfigError(f"{ckpt}: not a JSON object")
        g = data.get("generation")
        if not isinstance(g, int) or isinstance(g, bool) or not 0 <= g < s.generations:
            raise ConfigError(f"{ckpt}: generation {g!r} is not one of this evolution's")
        population = data.get("population")
        if not isinstance(population, list) or len(population) != s.population:
            raise ConfigError(f"{ckpt}: population: not a list of {s.population} genomes")
        try:
            pop = [Individual.from_json(d) for d in population]
            search.restore(data.get("cmaes"))
        except Exception as exc:  # a damaged entry of our own file: any failure to rebuild it
            raise ConfigError(f"{ckpt}: population: cannot be read ({exc!r})") from None
    except ConfigError as exc:
        print(
            f"lmorph: warning: {exc}; replaying the generations from the evaluations on disk",
            file=sys.stderr,
        )
        return 0, None
    lost = [
        f"g{h:04d}/i{i:04d}"
        for h in range(g + 1)
        for i in range(s.population)
        if f"g{h:04d}/i{i:04d}" not in history
    ]
    if lost:
        print(
            f"lmorph: warning: {history.path}: {len(lost)} row(s) of the checkpointed "
            f"generations are missing (the first {lost[0]}); replaying the generations from the "
            "evaluations on disk",
            file=sys.stderr,
        )
        return 0, None  # search.initial() starts CMA-ES afresh
    return g + 1, pop


def _evaluate_generation(
    g: int,
    pop: list[Individual],
    evo: Evolution,
    evals: ResultsLog,
    history: ResultsLog,
) -> Generator[_Batch, None, int]:
    """Evaluate generation ``g`` (reusing the evaluations already on disk), pool the fitness
    into the individuals (and ``generation_score``), append the history rows. Returns the
    number of network evaluations run now."""

    s = evo.settings
    net_seeds = generation_seeds(s.seed, g, s.networks)
    plans = [
        specs(ind.genome, evo, net_seeds, task=f"g{g:04d}/i{i:04d}") for i, ind in enumerate(pop)
    ]
    pending = yield from _pending(plans, evals)
    for i, (ind, plan) in enumerate(zip(pop, plans, strict=True)):
        rows = [_strip(evals.rows[sp.task]) for sp in plan]
        records = [StudyRow.from_row(evals.rows[sp.task]) for sp in plan]
        now = Fitness.of(records, evo)
        ind.fitness = ind.fitness + now
        ind.last = now
        task = f"g{g:04d}/i{i:04d}"
        if task in history:
            continue
        genome = ind.genome
        history.append(
            {
                "task": task,
                "generation": g,
                "index": i,
                "key": genome.key,
                "kind": "generator" if isinstance(genome, GeneratorGenome) else "grammar",
                "origin": ind.origin,
                "parents": list(ind.parents),
                "born": ind.born,
                "genome": genome.to_json(),
                "text": genome.text(),
                "seeds": net_seeds,
                "fitness": now.to_json(),
                "pooled": ind.fitness.to_json(),
                "score": ind.fitness.score,
                "diagnostics": diagnostics(records, evo),
                "networks": rows,
            }
        )
    return len(pending)


def finalists(evo: Evolution, rows: Sequence[HistoryRow]) -> list[HistoryRow]:
    """The ``final`` best genomes of the generations' history rows (each genome's latest,
    most-evaluated row, ranked like the search ranks; of a MAP-Elites run, its elites), best
    first."""
    latest: dict[str, HistoryRow] = {}
    if evo.settings.algorithm == "map_elites":  # the finalists are elites
        from lmorph.evolve.archive import elites

        rows = [e["row"] for e in elites(evo, rows)] or rows
    for r in rows:
        if r.final:
            continue
        old = latest.get(r.key)
        if old is None or r.pooled["networks"] >= old.pooled["networks"]:
            latest[r.key] = r
    ranked = sorted(latest.values(), key=lambda r: (rank(r.pooled), r.key), reverse=True)
    return ranked[: evo.settings.final]


def _final_round(
    evo: Evolution, evals: ResultsLog, history: ResultsLog
) -> Generator[_Batch, None, int]:
    """Evaluate the finalists on the final networks; append their ``final/KEY`` history rows.
    Returns the number of network evaluations run now."""
    s = evo.settings
    net_seeds = final_seeds(s.seed, s.final_networks)
    chosen = finalists(evo, history_rows(history.rows.values()))
    plans = [specs(r.genome_of(), evo, net_seeds, task=f"final/{r.key}") for r in chosen]
    pending = yield from _pending(plans, evals)
    for place, (r, plan) in enumerate(zip(chosen, plans, strict=True)):
        task = f"final/{r.key}"
        if task in history:
            continue
        rows = [_strip(evals.rows[sp.task]) for sp in plan]
        records = [StudyRow.from_row(evals.rows[sp.task]) for sp in plan]
        now = Fitness.of(records, evo)
        history.append(
            {
                "key": r.key,
                "kind": r.kind,
                "parents": list(r.parents),
                "born": r.born,
                "genome": r.genome,
                "text": r.text,
                "task": task,
                "generation": s.generations,
                "index": place,
                "origin": "final",
                "seeds": net_seeds,
                "fitness": now.to_json(),
                "pooled": now.to_json(),  # the final choice rests on the final round alone
                "evolution_pooled": r.pooled,
                "score": now.score,
                "diagnostics": diagnostics(records, evo),
                "networks": rows,
            }
        )
    return len(pending)


def _pending(
    plans: Sequence[Sequence[EvaluationSpec]], evals: ResultsLog
) -> Generator[_Batch, None, list[EvaluationSpec]]:
    """Yield the specs of ``plans`` not yet in ``evals`` (when there are any) for the driver to
    evaluate into it; returns them."""
    pending = [sp for plan in plans for sp in plan if sp.task not in evals]
    if pending:
        yield _Batch(pending, evals)
    return pending


def _strip(row: dict[str, Any]) -> dict[str, Any]:
    """A network row without what is not reproducible (``time_s``) or redundant."""
    return {k: v for k, v in row.items() if k not in ("time_s", "variant")}


def _check_meta(out: Path, evo: Evolution) -> None:
    meta = out / "evolve.json"
    if meta.exists() or meta.is_symlink():
        from lmorph.io.fileio import read_json

        try:
            old = read_json(meta, "evolve.json")
        except ConfigError as exc:
            raise ConfigError(f"{exc}; use another -o") from None
        if not isinstance(old, dict):
            raise ConfigError(f"{meta}: not a JSON object; use another -o")
        if old.get("fingerprint") != evo.fingerprint:
            raise ConfigError(
                f"{out}: holds another evolution (fingerprint {old.get('fingerprint')}, this one "
                f"{evo.fingerprint}); use another -o or remove the folder"
            )
        return
    for name in ("history.jsonl", "evaluations.jsonl", "checkpoint.json"):
        if (out / name).exists():
            raise ConfigError(f"{out}: has {name} but no evolve.json; use another -o")
    write_atomic(meta, json.dumps({**evo.resolved(), "lmorph": __version__}, indent=1) + "\n")
