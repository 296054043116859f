"""L-systems in the notation of *The Algorithmic Beauty of Plants*.

D0L, stochastic, context-sensitive (1L/2L, bracket-aware), parametric with guards, multi-character
module names and the cut symbol ``%``; see docs/grammar.md for the file format.

>>> from lmorph.lsystem import Grammar, derive, word_to_text
>>> g = Grammar.from_table({"axiom": "A", "rules": ["A -> AB", "B -> A"], "iterations": 4})
>>> [word_to_text(w) for w in derive(g)]
['A', 'AB', 'ABA', 'ABAAB', 'ABAABABA']
"""

from lmorph.lsystem.derive import derive, derive_text, predicted_lengths
from lmorph.lsystem.grammar import DEFAULT_MAX_SYMBOLS, Grammar, LSystemSection, load_grammar
from lmorph.lsystem.rules import Pattern, Rule
from lmorph.lsystem.word import Module, Word, format_number, parse_word, word_to_text

__all__ = [
    "DEFAULT_MAX_SYMBOLS",
    "Grammar",
    "LSystemSection",
    "Module",
    "Pattern",
    "Rule",
    "Word",
    "derive",
    "derive_text",
    "format_number",
    "load_grammar",
    "parse_word",
    "predicted_lengths",
    "word_to_text",
]
