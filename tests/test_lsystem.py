"""The classic L-systems of *The Algorithmic Beauty of Plants* (ABOP), word by word."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from lmorph.lsystem import (
    Grammar,
    Module,
    derive,
    derive_text,
    load_grammar,
    parse_word,
    predicted_lengths,
    word_to_text,
)

ROOT = Path(__file__).resolve().parents[1]


def g(axiom: str, rules: list[str], n: int = 1, **kw) -> Grammar:
    return Grammar.from_table({"axiom": axiom, "rules": rules, "iterations": n, **kw})


def test_algae_words_and_fibonacci_lengths() -> None:
    # Lindenmayer's algae, ABOP section 1.2 (with a_r = A, b_r = B)
    words = derive_text(g("A", ["A -> AB", "B -> A"], 20))
    assert words[:6] == ["A", "AB", "ABA", "ABAAB", "ABAABABA", "ABAABABAABAAB"]
    fib = [1, 2]
    while len(fib) < 21:
        fib.append(fib[-1] + fib[-2])
    assert [len(w) for w in words] == fib[:21]


def test_quadratic_koch_curve() -> None:
    words = derive_text(g("F", ["F -> F+F-F-F+F"], 3))
    assert words[1] == "F+F-F-F+F"
    assert words[2] == ("F+F-F-F+F+F+F-F-F+F-F+F-F-F+F-F+F-F-F+F+F+F-F-F+F")
    # F count 5^n; each step adds 4 turns per F
    for n, w in enumerate(words):
        assert w.count("F") == 5**n
        assert len(w) == 5**n + (5**n - 1)


def test_koch_snowflake_first_step() -> None:
    words = derive_text(g("F--F--F", ["F -> F+F--F+F"], 1))
    assert words[1] == "F+F--F+F--F+F--F+F--F+F--F+F"


def test_signal_propagation_1l() -> None:
    # ABOP section 1.8: omega = baaaaaaaa, b < a -> b, b -> a
    words = derive_text(g("baaaaaaaa", ["b < a -> b", "b -> a"], 9))
    expected = ["a" * k + "b" + "a" * (8 - k) for k in range(9)] + ["a" * 9]
    assert words == expected


def test_signal_propagation_right_context() -> None:
    words = derive_text(g("aaaab", ["a > b -> b", "b -> a"], 4))
    assert words == ["aaaab", "aaaba", "aabaa", "abaaa", "baaaa"]


@pytest.mark.parametrize(
    ("rule", "applies"),
    [
        # ABOP section 1.8: in ABC[DE][SG[HI[JK]L]MNO], S has left context BC, right G[H]M
        ("BC < S > G[H]M -> X", True),
        ("C < S -> X", True),
        ("BC < S -> X", True),
        ("E < S -> X", False),  # [DE] is a sibling branch, not on the path to the root
        ("S > G -> X", True),
        ("S > H -> X", False),  # H is inside a branch
        ("S > G[H] -> X", True),
        ("S > G[I] -> X", False),
        ("S > G[H]N -> X", False),
    ],
)
def test_bracketed_context_book_example(rule: str, applies: bool) -> None:
    word = "ABC[DE][SG[HI[JK]L]MNO]"
    out = derive_text(g(word, [rule], 1))[1]
    assert out == (word.replace("S", "X") if applies else word)


@pytest.mark.parametrize(
    ("rule", "pred", "applies"),
    [
        ("I < L -> X", "L", True),  # left context skips the branch [JK]
        ("K < L -> X", "L", False),
        ("G > M -> X", "G", True),  # right context skips the branch [HI[JK]L]
        ("E > X -> Y", "E", False),  # E ends its branch: no right context
        ("C < D -> X", "D", True),  # stepping out of a branch reaches its parent
        ("C < S -> X", "S", True),  # ... past the sibling branch [DE]
    ],
)
def test_bracketed_context_paths(rule: str, pred: str, applies: bool) -> None:
    word = "ABC[DE][SG[HI[JK]L]MNO]"
    out = derive_text(g(word, [rule], 1))[1]
    assert (out != word) is applies


def test_ignore_in_contexts() -> None:
    # without ignore the '+' blocks the context; with ignore = "+-" it is skipped
    assert derive_text(g("b+-a", ["b < a -> b"], 1))[1] == "b+-a"
    assert derive_text(g("b+-a", ["b < a -> b"], 1, ignore="+-"))[1] == "b+-b"
    assert derive_text(g("a-+b", ["a > b -> b"], 1, ignore=["+", "-"]))[1] == "b-+b"


def test_parametric_section_1_10() -> None:
    # ABOP section 1.10, Fig. 1.30: the published words (the book rounds 8/7 to 1.143)
    gr = load_grammar(ROOT / "examples/lsystem/parametric.toml")
    words = derive(gr)
    published = [
        "B(2)A(4,4)",
        "B(1)B(4)A(1,0)",
        "B(0)B(3)A(2,1)",
        "CB(2)A(4,3)",
        "CB(1)A(8,7)",
        "CB(0)B(8)A(1.143,0)",
    ]
    assert len(words) == len(published)
    for got, text in zip(words, published, strict=True):
        want = parse_word(text)
        assert [m.name for m in got] == [m.name for m in want]
        for a, b in zip(got, want, strict=True):
            assert a.params == pytest.approx(b.params, abs=5e-4)
    assert word_to_text(words[5]) == "CB(0)B(8)A(1.1428571428571428,0)"
    assert derive_text(gr)[:5] == published[:5]


def test_parametric_contexts_bind_parameters() -> None:
    # a value flows left to right through context parameters
    gr = g("A(1)A(0)A(0)", ["A(x) < A(y) -> A(x+y)"], 2)
    assert derive_text(gr) == ["A(1)A(0)A(0)", "A(1)A(1)A(0)", "A(1)A(2)A(1)"]
    gr = g("A(1)A(2)A(3)", ["A(x) < A(y) > A(z) -> A(x*100+y*10+z)"], 1)
    assert derive_text(gr)[1] == "A(1)A(123)A(3)"


def test_deterministic_rules_in_file_order() -> None:
    gr = g("A(1)A(5)A(9)", ["A(x) : x > 3 -> B", "A(x) : x > 7 -> C", "A(x) -> D"], 1)
    assert derive_text(gr)[1] == "DBB"


def test_cut_symbol_removes_rest_of_branch() -> None:
    gr = g("A[BC%DE[F]G]H%IJ", ["B -> X"], 1)
    assert derive_text(gr)[1] == "A[XC]H"


def test_multichar_modules() -> None:
    gr = load_grammar(ROOT / "examples/lsystem/multichar.toml")
    w = derive(gr, 2)
    assert [m.name for m in w[1]] == ["Fl", "+", "Fr", "+"]
    assert word_to_text(w[2], gr.modules) == "Fl+Fr++-Fl-Fr+"
    # a lone F next to r must be separated so that it does not read back as Fr
    word = (Module("F"), Module("r"), Module("Fr"))
    text = word_to_text(word, ["Fr"])
    assert text == "F rFr"
    assert parse_word(text, ["Fr"]) == word


def test_random_draws_in_successors_are_reproducible() -> None:
    gr = g("A(0)", ["A(x) -> A(x + uniform(0, 1))B(normal(0, 1))"], 5, seed=3)
    a, b = derive(gr), derive(gr)
    assert a == b
    assert a != derive(gr, seed=4)
    xs = [w[0].params[0] for w in a]
    assert all(0 < xs[i + 1] - xs[i] < 1 for i in range(5))


def test_deep_nesting_has_no_recursion_limit() -> None:
    depth = 10_000
    axiom = "B" + "[" * depth + "A" + "]" * depth
    gr = g(axiom, ["B < A -> C"], 1, max_symbols=10**6)
    out = derive_text(gr)[1]
    assert out == axiom.replace("A", "C")
    gr = g(axiom, ["A > B -> C", "A -> A[A]"], 2, max_symbols=10**6)
    assert len(derive(gr)[2]) == len(axiom) + 3 + 6  # A -> A[A], twice
    assert parse_word(axiom) == derive(g(axiom, [], 0, max_symbols=10**6))[0]


def test_max_symbols_predicted_for_d0l() -> None:
    gr = g("F", ["F -> FF+[+F-F-F]-[-F+F+F]"], 6, max_symbols=100_000)
    # 8 F among 20 symbols: L(n) = 1 + 19 (8^n - 1) / 7; 88,940 at step 5, 711,532 at step 6
    assert predicted_lengths(gr) == [1 + 19 * (8**n - 1) // 7 for n in range(7)]
    with pytest.raises(Exception, match=r"iteration 6 would reach 711,532 symbols"):
        derive(gr)
    assert len(derive(gr, 5)[-1]) == 88_940


def test_max_symbols_during_derivation() -> None:
    gr = g("A(1)", ["A(x) : x > 0 -> A(x)A(x)"], 12, max_symbols=1000)
    with pytest.raises(Exception, match=r"iteration 10 would reach 1,024 symbols"):
        derive(gr)


def test_paper_grammar_counts() -> None:
    gr = load_grammar(ROOT / "examples/paper/grammar.toml")
    words = derive_text(gr)
    for n, w in enumerate(words):
        if n == 0:
            assert w == "A"
            continue
        assert w == "abb" * (n - 1) + "BAB" + "abb" * (n - 1)
        assert (w.count("a"), w.count("b")) == (2 * (n - 1), 4 * (n - 1))
    assert gr.iterations == 8 and words[-1].count("a") == 14


def test_ints_and_floats_print_and_parse_back() -> None:
    gr = g("A(2,0.5)", ["A(x,y) -> A(x/2, y*3)"], 2)
    assert derive_text(gr) == ["A(2,0.5)", "A(1,1.5)", "A(0.5,4.5)"]
    w = derive(gr)[2]
    assert parse_word(word_to_text(w)) == w
    assert str(Module("B", (2,))) == "B(2)" and str(Module("B", (1e20,))) == "B(1e+20)"
    assert math.isclose(parse_word("A(1e-07)")[0].params[0], 1e-7)
