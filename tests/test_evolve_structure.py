"""Structural operators over grammars (lmorph.evolve.genome) and the instruction registry's
genes: every evolved genome is a grammar file that `lmorph derive` and `lmorph grow` read."""

from __future__ import annotations

import json
from dataclasses import replace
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


PARAMETRIC = Path(__file__).resolve().parents[1] / "examples" / "evolve" / "parametric-small.toml"


def parametric_genome() -> Genome:
    """The parametric grammar of examples/evolve/parametric-small.toml as a genome."""
    from lmorph.io.tomlio import load_toml

    exp = load_toml(PARAMETRIC)["experiment"]
    return Genome.from_tables(exp["lsystem"], exp["growth"])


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
    # two lines of descent: grammars without parameters (two steps in three), and the
    # parametric example's (its crossovers with either line)
    pops = [
        [paper_genome(), random_genome(rng, ARM), random_genome(rng, ARM)],
        [parametric_genome()],
    ]
    structural = capped = grown = parametric = 0
    for step in range(90):
        line = int(step % 3 == 2)
        pop = pops[line]
        a = pop[int(rng.integers(len(pop)))]
        if rng.random() < 0.25:
            other = pops[int(rng.integers(2))] if line else pop
            child = crossover(a, other[int(rng.integers(len(other)))], rng, ARM)
        else:
            child = mutate(a, rng, ARM)
        structural += _structure(child) != _structure(a)
        pop.append(child)
        pops[line] = pop[-6:]
        path = tmp_path / f"g{step}.toml"
        cap = 800 if child.parametric else 4000  # long parametric words grow slowly
        path.write_text(tomli_w.dumps(merge(default_table(), child.tables(cap))))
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
        parametric += bool(child.parametric)
    assert structural >= 30  # structural operators changed rules, not only numbers
    assert grown >= 60 and capped <= 30
    assert parametric >= 20  # guards and expressions went through derive and grow too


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


def _derives(g: Genome) -> list:
    """The genome's grammar parsed and derived by lmorph.lsystem (what lmorph derive runs)."""
    from lmorph.lsystem import Grammar, derive

    return derive(Grammar.from_table(g.tables()["lsystem"]))


def test_a_parametric_grammar_is_a_genome_and_back() -> None:
    """The genome of a parametric grammar keeps its parameters, guards and expressions: its
    tables derive the same words as the file's grammar, and it survives JSON and its own
    tables unchanged."""
    from lmorph.io.tomlio import load_toml
    from lmorph.lsystem import Grammar, derive

    g = parametric_genome()
    assert g.parametric == "A" and g.axiom_args == ("0",)
    assert [r.guard for r in g.rules] == ["x < 7", "x >= 7", ""]
    exp = load_toml(PARAMETRIC)["experiment"]
    assert _derives(g)[-1] == derive(Grammar.from_table(exp["lsystem"]))[-1]
    assert Genome.from_json(g.to_json()) == g
    t = g.tables()
    assert Genome.from_tables(t["lsystem"], t["growth"]) == g
    assert t["growth"]["symbols"]["A"]["params"] == []  # growth does not read A's parameter
    assert "parametric" not in paper_genome().to_json()  # other genomes keep their keys


@pytest.mark.parametrize(
    ("rules", "symbols", "message"),
    [
        (["A(x,y) -> A(x,y)"], {"A": {"op": "noop"}}, "has 2 parameters"),
        (["A(x) -> a(x)A(x)"], {"A": {"op": "noop"}, "a": {"op": "mass"}}, "would read it"),
        (["B(y) < A(x) : y > 1 -> A(x)"], {"A": {"op": "noop"}, "B": {"op": "noop"}}, "context"),
    ],
)
def test_parametric_grammars_a_genome_cannot_hold_are_named(
    rules: list[str], symbols: dict, message: str
) -> None:
    axiom = "A(1,2)" if "x,y" in rules[0] else "B(0)A(1)"
    with pytest.raises(ValueError) as err:
        Genome.from_tables({"axiom": axiom, "rules": rules, "iterations": 2}, {"symbols": symbols})
    assert message in str(err.value)


def test_guard_and_expression_operators_change_what_they_say_and_stay_valid() -> None:
    """Over many seeds: ``guard`` changes one rule's guard alone (another comparison, a
    stepped threshold, a new ``x OP c`` or none), ``expression`` one parameter expression
    alone; every result parses and derives (the safe evaluator accepts it)."""
    from lmorph.evolve.genome import _SIMPLE_GUARD

    base = parametric_genome()
    kinds: dict[str, int] = {}
    for seed in range(40):
        rng = np.random.default_rng(seed)
        g = base
        for _ in range(int(rng.integers(0, 3))):
            g = mutate(g, rng, ARM)
        if seed % 4 == 0:  # a rule without a guard
            g = replace(g, rules=(replace(g.rules[0], guard=""), *g.rules[1:]))
        out = apply_operator("guard", g, rng, ARM)
        assert out is not None
        changed = [(a, b) for a, b in zip(g.rules, out.rules, strict=True) if a != b]
        assert len(changed) == 1 and len(out.rules) == len(g.rules)
        before, after = changed[0]
        assert (before.successor, before.args) == (after.successor, after.args)
        m0, m1 = _SIMPLE_GUARD.match(before.guard), _SIMPLE_GUARD.match(after.guard)
        if not after.guard:
            kinds["cleared"] = kinds.get("cleared", 0) + 1
        elif m0 and m1 and m0.group(3) == m1.group(3):
            assert m0.group(2) != m1.group(2)
            kinds["comparison"] = kinds.get("comparison", 0) + 1
        elif m0 and m1 and m0.group(2) == m1.group(2):
            kinds["threshold"] = kinds.get("threshold", 0) + 1
        else:
            kinds["new"] = kinds.get("new", 0) + 1
        assert _derives(out)
        out = apply_operator("expression", g, rng, ARM)
        assert out is not None
        old = [*g.axiom_args, *(a for r in g.rules for a in r.args)]
        new = [*out.axiom_args, *(a for r in out.rules for a in r.args)]
        assert sum(a != b for a, b in zip(old, new, strict=True)) == 1
        assert [r.guard for r in out.rules] == [r.guard for r in g.rules]
        assert _derives(out)
    assert set(kinds) == {"cleared", "comparison", "threshold", "new"}, kinds
    # a genome without parametric symbols has neither
    assert apply_operator("guard", paper_genome(), np.random.default_rng(0), ARM) is None


def test_the_parametric_example_evolves_parametric_genomes(tmp_path: Path) -> None:
    from lmorph.evolve import load_evolution
    from lmorph.evolve.search import run_evolution

    cut = ["evolve.generations=1", "evolve.population=2", "evolve.networks=1", "evolve.elite=1"]
    res = run_evolution(
        load_evolution(PARAMETRIC, overrides=cut), tmp_path / "p", progress=False, report=False
    )
    rows = [json.loads(r) for r in (tmp_path / "p" / "history.jsonl").read_text().splitlines()]
    assert res.ran == 2 and [r["origin"] for r in rows] == ["seed", "mutant"]
    assert all(Genome.from_json(r["genome"]).parametric == "A" for r in rows)
    assert rows[0]["genome"] == parametric_genome().to_json()
