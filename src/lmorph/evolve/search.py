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
number of workers or the order in which evaluations finish.

Algorithms:

- ``ga``: generational with elitism; tournament selection (DEAP's ``selTournament``), a child
  is a crossover of two winners (probability ``crossover``) or a copy of one, then 1 to
  ``mutations`` operators of :func:`lmorph.evolve.genome.mutate`. Elites are evaluated again on
  every generation's networks and pool their results.
- ``random``: every generation ``population`` fresh random genomes (the control).

In both, a child or random genome whose network for the generation's first seed cannot be
grown within ``masses`` is drawn again (up to :data:`REDRAWS` times; :data:`REDRAWS_RANDOM`
for random genomes), so evaluations are spent on genomes of the size the comparison needs.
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
from collections.abc import Callable, Sequence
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
from lmorph.io.fileio import FolderLock, check_own_folder, make_dir, write_atomic
from lmorph.study.evaluate import EvaluationSpec, evaluate
from lmorph.study.results import ResultsLog, read_rows

if TYPE_CHECKING:
    from lmorph.config import Experiment

AnyGenome = Genome | GeneratorGenome
#: Draws of a child (or random genome) until one grows within the size range.
REDRAWS = 10
REDRAWS_RANDOM = 50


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
        self.rows: Callable[[], list[dict[str, Any]]] = list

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
        """Whether ``g`` grows a network of the allowed size for the generation's first seed
        (derivation and growth only: milliseconds)."""
        from lmorph.config import build_experiment, merge
        from lmorph.errors import LmorphError
        from lmorph.growth import grow_network
        from lmorph.study.evaluate import size_problem

        seed = generation_seeds(self.s.seed, generation, 1)[0]
        try:
            exp = build_experiment(
                merge(dict(self.evo.base), g.tables(self.s.max_symbols)), "<genome>", seed=seed
            )
            net = grow_network(exp)
        except LmorphError:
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
        from lmorph.evolve.results import genome_of

        parents = [genome_of(e["row"]) for e in elites(self.evo, self.rows())]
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
    from tqdm import tqdm

    from lmorph.study.executors import SerialExecutor

    if evo.settings.repeats > 1:
        raise ConfigError(
            f"{evo.source}: evolve.repeats = {evo.settings.repeats}: run the repeats with "
            "lmorph.evolve.repeats.run_repeats (or lmorph evolve), or one with evo.repeat(r)"
        )
    out = make_dir(out, "evolution folder")
    s = evo.settings
    search = _Search(evo)
    ex = executor if executor is not None else SerialExecutor()
    check_own_folder(out, "evolve.json", "lmorph evolve")  # before the lock file is made there
    with FolderLock(out, "lmorph evolve"):
        _check_meta(out, evo)
        ckpt = out / "checkpoint.json"
        total = s.generations * s.population * s.networks + s.final * s.final_networks
        read_rows(out / "history.jsonl")  # a damaged history is refused before anything is made
        with (
            ResultsLog(out / "evaluations.jsonl") as evals,
            ResultsLog(out / "history.jsonl") as history,
        ):
            start, pop = _resume_point(ckpt, evo, search, history)
            ran = 0
            search.rows = lambda: list(history.rows.values())
            bar = tqdm(
                total=total,
                initial=min(len(evals.rows), total),
                desc=f"lmorph evolve {evo.name}",
                unit="eval",
                file=sys.stderr,
                smoothing=0.05,
                dynamic_ncols=True,
                disable=(not progress) if progress is not None else None,
            )
            try:
                for g in range(start, s.generations):
                    pop = search.initial() if g == 0 or pop is None else search.next(g, pop)
                    ran += _evaluate_generation(g, pop, evo, ex, evals, history, bar)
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
                        f"gen {g + 1}/{s.generations} best {best.fitness.success}/"
                        f"{best.fitness.networks}"
                    )
                    if on_generation is not None:
                        on_generation(g)
                if s.final:
                    ran += _final_round(evo, ex, evals, history, bar)
            finally:
                bar.close()
            rows = list(history.rows.values())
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
    ex: Executor,
    evals: ResultsLog,
    history: ResultsLog,
    bar: Any,
) -> int:
    """Evaluate generation ``g`` (reusing the evaluations already on disk), pool the fitness
    into the individuals (and ``generation_score``), append the history rows. Returns the
    number of network evaluations run now."""

    s = evo.settings
    net_seeds = generation_seeds(s.seed, g, s.networks)
    plans = [
        specs(ind.genome, evo, net_seeds, task=f"g{g:04d}/i{i:04d}") for i, ind in enumerate(pop)
    ]
    pending = _run_pending(plans, ex, evals, bar)
    for i, (ind, plan) in enumerate(zip(pop, plans, strict=True)):
        rows = [_strip(evals.rows[sp.task]) for sp in plan]
        now = Fitness.of(rows, evo)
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
                "diagnostics": diagnostics(rows),
                "networks": rows,
            }
        )
    return len(pending)


def finalists(evo: Evolution, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The ``final`` best genomes of the generations' history rows (each genome's latest,
    most-evaluated row, ranked like the search ranks), best first."""
    latest: dict[str, dict[str, Any]] = {}
    for r in rows:
        if r.get("origin") == "final":
            continue
        old = latest.get(r["key"])
        if old is None or r["pooled"]["networks"] >= old["pooled"]["networks"]:
            latest[r["key"]] = r
    ranked = sorted(latest.values(), key=lambda r: (rank(r["pooled"]), r["key"]), reverse=True)
    return ranked[: evo.settings.final]


def _final_round(
    evo: Evolution, ex: Executor, evals: ResultsLog, history: ResultsLog, bar: Any
) -> int:
    """Evaluate the finalists on the final networks; append their ``final/KEY`` history rows.
    Returns the number of network evaluations run now."""
    from lmorph.evolve.results import genome_of

    s = evo.settings
    net_seeds = final_seeds(s.seed, s.final_networks)
    chosen = finalists(evo, list(history.rows.values()))
    plans = [specs(genome_of(r), evo, net_seeds, task=f"final/{r['key']}") for r in chosen]
    pending = _run_pending(plans, ex, evals, bar)
    for place, (r, plan) in enumerate(zip(chosen, plans, strict=True)):
        task = f"final/{r['key']}"
        if task in history:
            continue
        rows = [_strip(evals.rows[sp.task]) for sp in plan]
        now = Fitness.of(rows, evo)
        history.append(
            {
                **{k: r[k] for k in ("key", "kind", "parents", "born", "genome", "text")},
                "task": task,
                "generation": s.generations,
                "index": place,
                "origin": "final",
                "seeds": net_seeds,
                "fitness": now.to_json(),
                "pooled": now.to_json(),  # the final choice rests on the final round alone
                "evolution_pooled": r["pooled"],
                "score": now.score,
                "diagnostics": diagnostics(rows),
                "networks": rows,
            }
        )
    return len(pending)


def _run_pending(
    plans: Sequence[Sequence[EvaluationSpec]], ex: Executor, evals: ResultsLog, bar: Any
) -> list[EvaluationSpec]:
    """Evaluate every spec of ``plans`` not yet in ``evals`` on ``ex``, each row appended as it
    finishes (a serial executor drains as it goes); returns the specs run now. On an error or
    an interrupt the evaluations still queued are cancelled."""
    from lmorph.study.executors import SerialExecutor

    pending = [sp for plan in plans for sp in plan if sp.task not in evals]
    futures: dict[Future, str] = {}
    try:
        for sp in pending:
            futures[ex.submit(_eval_row, sp)] = sp.task
            if isinstance(ex, SerialExecutor):
                _drain(futures, evals, bar, block=False)
        while futures:
            _drain(futures, evals, bar, block=True)
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    return pending


def _strip(row: dict[str, Any]) -> dict[str, Any]:
    """A network row without what is not reproducible (``time_s``) or redundant."""
    return {k: v for k, v in row.items() if k not in ("time_s", "variant")}


def _drain(futures: dict[Future, str], log: ResultsLog, bar: Any, *, block: bool) -> None:
    done = [f for f in futures if f.done()]
    if not done and block:
        done = list(wait(list(futures), return_when=FIRST_COMPLETED).done)
    for f in done:
        task = futures.pop(f)
        row = f.result()
        if row.get("task") != task:
            raise RuntimeError(f"evaluation of {task} returned a row for {row.get('task')}")
        log.append(row)
        bar.update(1)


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
