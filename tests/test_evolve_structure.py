"""Structural operators over grammars (lmorph.evolve.genome) and the instruction registry's
genes: every evolved genome is a grammar file that `lmorph derive` and `lmorph grow` read."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import tomli_w

from lmorph.cli import main
from lmorph.config import default_table, merge
from lmorph.evolve import Arm, Genome, crossover, mutate, random_genome
from lmorph.evolve.genome import (
    BRACKETS,
    STRUCTURAL,
    apply_operator,
    balanced,
    random_instruction,
)
from lmorph.growth.instructions import OPS

ARM = Arm(inputs=4, anchors=1)


def paper_genome() -> Genome:
    t = default_table()
    return Genome.from_tables(t["lsystem"], t["growth"])


def _structure(g: Genome) -> tuple:
    return (g.axiom, tuple((r.left, r.predecessor, r.right, r.successor) for r in g.rules))


def test_random_instructions_follow_the_registry_schemas_and_bounds() -> None:
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(400):
        ins = random_instruction(rng, ARM)
        cls = OPS[ins["op"]]
        cls.model_validate(ins)  # the op's own schema accepts it
        seen.add(ins["op"])
        for name, gene in cls.GENES.items():
            if name in ins and gene.kind == "real":
                assert gene.low <= ins[name] <= gene.high
            if name in ins and gene.kind == "choice":
                assert ins[name] in gene.choices
        assert set(ins) - {"op"} <= set(cls.GENES)
    # every op that evolution may draw is drawn; push and pop are brackets, never drawn
    assert seen == {n for n, c in OPS.items() if c.DRAW > 0}
    assert "push" not in seen and "pop" not in seen


def n_br(g: Genome) -> int:
    return (g.axiom + "".join(r.successor for r in g.rules)).count("[")


def size(g: Genome) -> int:
    return sum(c not in BRACKETS for c in g.axiom + "".join(r.successor for r in g.rules))


def _genomes(n: int) -> list[tuple[Genome, np.random.Generator]]:
    out = []
    for seed in range(n):
        rng = np.random.default_rng(seed)
        g = paper_genome() if seed % 2 else random_genome(rng, ARM)
        for _ in range(int(rng.integers(0, 4))):
            g = mutate(g, rng, ARM)
        out.append((g, rng))
    return out


@pytest.mark.parametrize("name", sorted(STRUCTURAL))
def test_structural_operators_change_rules_as_they_say(name: str) -> None:
    applied = 0
    for g, rng in _genomes(40):
        out = apply_operator(name, g, rng, ARM)
        if out is None:
            continue
        applied += 1
        assert _structure(out) != _structure(g), name
        assert balanced(out.axiom) and all(balanced(r.successor) for r in out.rules)
        assert set(dict(out.symbols)) == out.used_symbols()
        if name == "insert":
            assert size(out) == size(g) + 1
        elif name == "delete":
            assert size(out) == size(g) - 1
        elif name == "replace":
            assert size(out) == size(g) and n_br(out) == n_br(g)
        elif name == "add_branch":
            assert n_br(out) == n_br(g) + 1
        elif name == "remove_branch":
            assert n_br(out) == n_br(g) - 1
        elif name == "add_rule":
            assert len(out.rules) == len(g.rules) + 1
        elif name == "remove_rule":
            assert len(out.rules) == len(g.rules) - 1
        elif name == "add_symbol":
            new = out.used_symbols() - g.used_symbols()
            assert len(new) == 1 and dict(out.symbols)[new.pop()]["op"] in OPS
        elif name == "context":
            assert [(r.predecessor, r.successor) for r in out.rules] == [
                (r.predecessor, r.successor) for r in g.rules
            ]
    assert applied >= 10, f"{name} applied to {applied} of 40 genomes"


def test_evolved_genomes_are_grammar_files_lmorph_derive_and_grow_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Chains of mutations and crossovers over many seeds: each genome written out (over the
    paper's experiment) goes through the CLI's own derive and grow; the only refusal allowed
    is a derived word over max_symbols (a property of the genome, checked on evaluation)."""
    rng = np.random.default_rng(11)
    pop = [paper_genome(), random_genome(rng, ARM), random_genome(rng, ARM)]
    structural = capped = grown = 0
    for step in range(90):
        a = pop[int(rng.integers(len(pop)))]
        if rng.random() < 0.25:
            child = crossover(a, pop[int(rng.integers(len(pop)))], rng, ARM)
        else:
            child = mutate(a, rng, ARM)
        structural += _structure(child) != _structure(a)
        pop.append(child)
        pop = pop[-6:]
        path = tmp_path / f"g{step}.toml"
        path.write_text(tomli_w.dumps(merge(default_table(), child.tables(4000))))
        rc = main(["derive", str(path)])
        err = capsys.readouterr().err
        if rc == 2 and "max_symbols" in err:
            capped += 1
            continue
        assert rc == 0, err
        rc = main(["grow", str(path), "-o", str(tmp_path / f"net{step}.json")])
        err = capsys.readouterr().err
        assert rc == 0, f"{child.text()}\n{err}"
        grown += 1
    assert structural >= 30  # structural operators changed rules, not only numbers
    assert grown >= 60 and capped <= 30


def test_init_paper_seeds_the_search_with_the_papers_grammar_whatever_the_base() -> None:
    from lmorph.evolve import load_evolution
    from lmorph.evolve.search import _Search

    small = Path(__file__).resolve().parents[1] / "examples" / "evolve" / "small.toml"
    other = ['experiment.lsystem={axiom = "A", rules = ["A -> aA"], iterations = 3}']
    other += ['experiment.growth.symbols={A = {op = "noop"}, a = {op = "mass"}}']
    base = _Search(load_evolution(small, overrides=other))
    assert base.base_genome is not None and base.base_genome.axiom == "A"
    paper = _Search(load_evolution(small, overrides=[*other, "evolve.init=paper"]))
    assert paper.base_genome == paper_genome()
    pop = paper.initial()
    assert pop[0].genome == paper_genome() and pop[0].origin == "seed"
    rand = _Search(load_evolution(small, overrides=[*other, "evolve.init=random"]))
    assert all(i.origin == "random" for i in rand.initial())


def test_the_size_check_decides_like_growing_each_child_fully() -> None:
    """The children's size check (a bound from the derived word, a growth stopped once too
    many masses or springs join the arm, one answer per genome and generation) gives the
    answer of growing the network fully and counting (the plain check), over genomes of every
    size: too small, in range, far too large."""
    from lmorph.config import build_experiment
    from lmorph.errors import LmorphError
    from lmorph.evolve import build_evolution
    from lmorph.evolve.fitness import generation_seeds
    from lmorph.evolve.search import _Search
    from lmorph.growth import grow_network
    from lmorph.study.evaluate import size_problem

    evo = build_evolution({"evolve": {"seed": 4, "masses": [12, 22], "springs": [20, 50]}}, "<t>")
    search = _Search(evo)

    def plain(g: Genome) -> bool:
        seed = generation_seeds(evo.settings.seed, 1, 1)[0]
        try:
            exp = build_experiment(merge(dict(evo.base), g.tables(5000)), "<g>", seed=seed)
            net = grow_network(exp)
        except LmorphError:
            return False
        return size_problem(net, evo.settings.masses, evo.settings.springs) is None

    answers = {True: 0, False: 0}
    stopped = small = 0
    for g, _rng in _genomes(24):
        for it in (g.iterations, g.iterations + 2):
            h = Genome.from_json({**g.to_json(), "iterations": min(it, 10)})
            expected = plain(h)
            small += search._too_small(h, 1)
            stopped += not expected and not search._too_small(h, 1)
            assert search._grows(h, 1) is expected, h.text()
            assert search._grows(h, 1) is expected  # the kept answer
            answers[expected] += 1
    assert answers[True] >= 5 and answers[False] >= 20 and small >= 10 and stopped >= 5
