"""Properties (hypothesis), stochastic frequencies and reproducibility of derivations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binomtest

from lmorph.lsystem import (
    Grammar,
    Module,
    derive,
    derive_text,
    parse_word,
    predicted_lengths,
    word_to_text,
)
from lmorph.lsystem.derive import _GeneralEngine, _rules_by_name

NAMES = ["A", "B", "F", "+", "-", "Fr", "Fl", "X1"]
MODULES = ["Fr", "Fl", "X1"]

finite = st.floats(allow_nan=False, allow_infinity=False, width=64) | st.integers(-(10**9), 10**9)
module = st.builds(Module, st.sampled_from(NAMES), st.lists(finite, max_size=3).map(tuple))


@st.composite
def words(draw: st.DrawFn) -> tuple[Module, ...]:
    """Random words with balanced brackets."""
    items = draw(st.lists(st.one_of(module, st.just("["), st.just("]")), max_size=40))
    out, depth = [], 0
    for it in items:
        if it == "[":
            depth += 1
            out.append(Module("["))
        elif it == "]":
            if depth:
                depth -= 1
                out.append(Module("]"))
        else:
            out.append(it)
    out += [Module("]")] * depth
    return tuple(out)


@given(words())
@settings(max_examples=300, deadline=None)
def test_text_round_trip(word: tuple[Module, ...]) -> None:
    text = word_to_text(word, MODULES)
    back = parse_word(text, MODULES)
    assert back == word
    assert word_to_text(back, MODULES) == text


@st.composite
def d0l(draw: st.DrawFn) -> tuple[str, dict[str, str]]:
    axiom = draw(st.text("ABC", min_size=1, max_size=4))
    rules = {s: draw(st.text("ABC", max_size=4)) for s in draw(st.sets(st.sampled_from("ABC")))}
    for s in list(rules):
        if draw(st.booleans()):
            rules[s] = rules[s][:1] + "[" + rules[s][1:] + "]"
    return axiom, rules


@given(d0l(), st.integers(0, 7))
@settings(max_examples=150, deadline=None)
def test_d0l_lengths_equal_growth_matrix(case: tuple[str, dict[str, str]], n: int) -> None:
    axiom, rules = case
    gr = Grammar.from_table(
        {"axiom": axiom, "rules": [f"{k} -> {v}" for k, v in rules.items()], "iterations": n}
    )
    # independent prediction: counts @ M^n with M[s, t] = occurrences of t in the successor of s
    alpha = "ABC[]"
    m = np.zeros((5, 5), dtype=np.int64)
    for i, s in enumerate(alpha):
        succ = rules.get(s, s)
        for j, t in enumerate(alpha):
            m[i, j] = succ.count(t)
    counts = np.array([axiom.count(t) for t in alpha], dtype=np.int64)
    expected = []
    for _ in range(n + 1):
        expected.append(int(counts.sum()))
        counts = counts @ m
    assert [len(w) for w in derive(gr)] == expected
    assert predicted_lengths(gr) == expected


def _general(gr: Grammar, n: int, seed: int) -> list[str]:
    eng = _GeneralEngine(gr, _rules_by_name(gr))
    return [word_to_text(w) for w in eng.run(n, seed, None)]


@st.composite
def stochastic_grammar(draw: st.DrawFn) -> list[str]:
    rules = []
    for s in draw(st.lists(st.sampled_from("ABF"), min_size=1, max_size=6)):
        succ = draw(st.text("ABF+", max_size=4))
        if draw(st.booleans()):
            succ = "F[" + succ + "]"
        w = draw(st.none() | st.floats(0.05, 5.0))
        rules.append(f"{s} -> {succ}" + ("" if w is None else f" : {w!r}"))
    return rules


@given(stochastic_grammar(), st.integers(0, 2**32), st.integers(1, 4))
@settings(max_examples=120, deadline=None)
def test_vectorised_and_general_engines_agree(rules: list[str], seed: int, n: int) -> None:
    gr = Grammar.from_table({"axiom": "AB[F]", "rules": rules, "iterations": n})
    assert gr._engine.kind == "vectorised"
    assert derive_text(gr, seed=seed) == _general(gr, n, seed)


def test_stochastic_frequencies_binomial() -> None:
    n = 20_000
    gr = Grammar.from_table(
        {
            "axiom": "F" * n,
            "iterations": 1,
            "max_symbols": 10**6,
            "rules": ["F -> A : 1", "F -> B : 3", "F -> C : 0.5"],
        }
    )
    w = derive_text(gr, seed=11)[1]
    for sym, p in [("A", 1 / 4.5), ("B", 3 / 4.5), ("C", 0.5 / 4.5)]:
        assert binomtest(w.count(sym), n, p).pvalue > 1e-4
    assert len(w) == n


def test_stochastic_group_among_applicable_members_general_engine() -> None:
    # x < 5 rules out the first member for A(9): its group then picks C or D at 1:3
    n = 20_000
    gr = Grammar.from_table(
        {
            "axiom": "A(9)" * n,
            "iterations": 1,
            "max_symbols": 10**6,
            "rules": ["A(x) : x < 5 -> B : 5", "A(x) -> C : 1", "A(x) -> D : 3"],
        }
    )
    w = derive_text(gr, seed=5)[1]
    assert w.count("B") == 0 and w.count("C") + w.count("D") == n
    assert binomtest(w.count("C"), n, 0.25).pvalue > 1e-4


def test_deterministic_rule_before_group_wins() -> None:
    gr = Grammar.from_table(
        {
            "axiom": "A(1)A(9)" * 500,
            "iterations": 1,
            "rules": ["A(x) : x > 5 -> X", "A(x) -> C : 1", "A(x) -> D : 1"],
        }
    )
    w = derive_text(gr)[1]
    assert w.count("X") == 500 and w.count("C") + w.count("D") == 500


def test_same_seed_same_words_other_seed_other_words() -> None:
    rules = ["F -> F[+F]F[-F]F : 1", "F -> F[+F]F : 1", "F -> F[-F]F : 1"]
    gr = Grammar.from_table({"axiom": "F", "rules": rules, "iterations": 5, "seed": 1})
    assert derive(gr) == derive(gr) == derive(gr, seed=1)
    assert derive(gr) != derive(gr, seed=2)
    assert derive_text(gr, seed=2) == [word_to_text(w) for w in derive(gr, seed=2)]


def test_editing_one_rule_leaves_other_draws() -> None:
    # F's choices depend only on (seed, step, position), not on G's rules
    base = {"axiom": "FG" * 300, "iterations": 1}
    a = Grammar.from_table(
        {**base, "rules": ["F -> X : 1", "F -> Y : 1", "G -> P : 1", "G -> Q : 1"]}
    )
    b = Grammar.from_table(
        {**base, "rules": ["F -> X : 1", "F -> Y : 1", "G -> P : 9", "G -> QQQ : 1"]}
    )
    fa = [m.name for m in derive(a)[1] if m.name in "XY"]
    fb = [m.name for m in derive(b)[1] if m.name in "XY"]
    assert fa == fb


@pytest.mark.parametrize("seed", [0, 1, 2**40])
def test_stochastic_parametric_reproducible(seed: int) -> None:
    gr = Grammar.from_table(
        {
            "axiom": "A(1)",
            "iterations": 6,
            "rules": ["A(x) -> A(x*2)B(uniform(0, x)) : 1", "A(x) : x < 20 -> A(x+1)[A(x/2)] : 2"],
        }
    )
    assert derive_text(gr, seed=seed) == derive_text(gr, seed=seed)
