"""Genomes over grammars: an L-system, its symbol-to-instruction map and its spring ranges.

A :class:`Genome` is everything of an experiment that evolution may change:

- the grammar: an ``axiom``, ``rules`` (predecessor, successor, weight; several rules of one
  predecessor are a stochastic group) and ``iterations``;
- the instruction of every symbol the grammar uses (``symbols``: the ``[growth.symbols]``
  table, one :data:`Instruction` dict per symbol; brackets are push and pop);
- the growth's ``start`` and the spring-parameter ranges (``springs``: ``[growth.springs]``,
  inside :data:`HAUSER_BOUNDS`).

:meth:`Genome.tables` turns it into experiment tables (merged over a base experiment by
:mod:`lmorph.evolve.fitness`), :meth:`Genome.text` into the TOML a person reads.

The operators (:func:`mutate`, :func:`crossover`, :func:`random_genome`) keep every genome
valid by construction: words stay bracket-balanced and non-empty, every symbol of the grammar has
an instruction, every number stays inside its bounds with r1 <= r2. Whether a genome's derived
word stays under the length cap and grows a network of the wanted size is a property of the
genome, checked when it is evaluated.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, cast

import numpy as np

from lmorph.growth.instructions import OPS as INSTRUCTIONS
from lmorph.growth.instructions import RADIUS_MAX
from lmorph.growth.instructions import Gene as InstructionGene

#: Nonterminal and terminal symbols a genome may use (brackets are push and pop).
NONTERMINALS = "ABCDEF"
TERMINALS = "abcdefgh"
ALPHABET = NONTERMINALS + TERMINALS
BRACKETS = "[]"

#: Spring-parameter bounds: the union of the ranges Hauser et al. used (reference notes, §1).
HAUSER_BOUNDS: dict[str, tuple[float, float]] = {
    "k1": (1.0, 200.0),
    "k3": (1.0, 200.0),
    "d1": (0.1, 200.0),
    "d3": (1.0, 200.0),
}
SPRING_FIELDS = ("k1", "k3", "d1", "d3")

MAX_SUCCESSOR = 12  # symbols of one successor or of the axiom
MAX_RULES = 10
MAX_ITERATIONS = 10

#: An instruction: an ``[growth.symbols]`` entry, e.g. ``{"op": "mass", "r1": 2.0, "r2": 4.0}``.
Instruction = dict[str, Any]


@dataclass(frozen=True)
class Rule:
    """One production ``[left <] predecessor [> right] -> successor`` with a weight (used when
    the predecessor has several rules: a stochastic group). ``left``, ``right``: a context of
    one symbol, or empty."""

    predecessor: str
    successor: str
    weight: float = 1.0
    left: str = ""
    right: str = ""
    #: a parametric predecessor's parameter name (its symbol is in ``Genome.parametric``)
    param: str = ""
    #: a condition on ``param`` (safe expression text, e.g. ``x < 3``), or empty
    guard: str = ""
    #: one expression per successor symbol (of ``param``; empty for a plain symbol or a
    #: bracket); empty when the genome has no parametric symbol
    args: tuple[str, ...] = ()

    def pattern(self, parametric: str = "") -> str:
        """The rule's predecessor side as the grammar writes it (``L < A(x) > R : guard``);
        ``parametric``: the genome's symbols with a parameter."""
        text = f"{self.predecessor}({self.param})" if self.param else self.predecessor
        names = [n for n in ("l", "r", "l_", "r_") if n != self.param]  # the contexts' (unused)
        if self.left:
            left = f"{self.left}({names[0]})" if self.left in parametric else self.left
            text = f"{left} < {text}"
        if self.right:
            right = f"{self.right}({names[1]})" if self.right in parametric else self.right
            text = f"{text} > {right}"
        if self.guard:
            text = f"{text} : {self.guard}"
        return text

    def successor_text(self) -> str:
        """The successor as the grammar writes it, with its parameter expressions."""
        if not self.args:
            return self.successor
        return "".join(
            f"{c}({a})" if a else c for c, a in zip(self.successor, self.args, strict=True)
        )


@dataclass(frozen=True)
class Arm:
    """What the operators need to know of the base experiment's arm: its numbers of inputs and
    anchors (jump and spring targets)."""

    inputs: int = 4
    anchors: int = 1

    def targets(self) -> tuple[str, ...]:
        """The jump and ``to`` targets this arm has."""
        out = ["next_input", "start"] if self.inputs else ["start"]
        if self.anchors:
            out.append("next_anchor")
        out += [f"input:{k}" for k in range(self.inputs)]
        out += [f"anchor:{k}" for k in range(self.anchors)]
        return tuple(out)

    def starts(self) -> tuple[str, ...]:
        return tuple(
            [f"input:{k}" for k in range(self.inputs)]
            + [f"anchor:{k}" for k in range(self.anchors)]
        )


@dataclass(frozen=True)
class Genome:
    """A grammar with its instructions; see the module docstring.

    Attributes:
        axiom: the start word (symbols of :data:`ALPHABET` and brackets).
        rules: the productions, in order.
        iterations: derivation steps.
        symbols: symbol -> instruction, sorted by symbol; exactly the grammar's symbols.
        start: the growth's start (``"input:K"`` or ``"anchor:K"``).
        springs: k1, k3, d1, d3 -> (lo, hi), drawn log-uniformly per spring.
        parametric: the symbols that carry one parameter (sorted; empty: a genome without
            parameters, guards or expressions). Their parameters are the grammar's own (guards
            test them, successors compute them); growth ignores them (``params = []``).
        axiom_args: one constant per axiom symbol (text; empty for plain symbols and
            brackets), when ``parametric``.
    """

    axiom: str
    rules: tuple[Rule, ...]
    iterations: int
    symbols: tuple[tuple[str, Mapping[str, Any]], ...]
    start: str = "input:0"
    springs: tuple[tuple[str, tuple[float, float]], ...] = (
        ("k1", (1.0, 10.0)),
        ("k3", (100.0, 200.0)),
        ("d1", (1.0, 10.0)),
        ("d3", (100.0, 200.0)),
    )
    parametric: str = ""
    axiom_args: tuple[str, ...] = ()
    _key: str = field(default="", compare=False, repr=False)

    # ------------------------------------------------------------------ views
    def used_symbols(self) -> set[str]:
        """Every non-bracket symbol of the axiom, the predecessors and the successors (the
        grammar's symbols; a context names one of them or matches nothing)."""
        text = self.axiom + "".join(r.predecessor + r.successor for r in self.rules)
        return {c for c in text if c not in BRACKETS}

    def tables(self, max_symbols: int = 5000) -> dict[str, Any]:
        """The ``[lsystem]`` and ``[growth]`` tables (growth: start, symbols, springs)."""
        groups: dict[str, int] = {}
        for r in self.rules:
            groups[r.predecessor] = groups.get(r.predecessor, 0) + 1
        rules = []
        for r in self.rules:
            text = f"{r.pattern(self.parametric)} -> {r.successor_text()}"
            if groups[r.predecessor] > 1:
                text += f" : {_fmt(r.weight)}"
            rules.append(text)
        symbols: dict[str, Any] = {s: dict(ins) for s, ins in self.symbols}
        for s in self.parametric:  # a parameter is the grammar's: growth does not read it
            if s in symbols and INSTRUCTIONS[symbols[s]["op"]].PARAMS:
                symbols[s]["params"] = []
        axiom = self.axiom
        if self.axiom_args:
            axiom = "".join(
                f"{c}({a})" if a else c for c, a in zip(self.axiom, self.axiom_args, strict=True)
            )
        for b, op in (("[", "push"), ("]", "pop")):
            if b in self.axiom or any(b in r.successor for r in self.rules):
                symbols[b] = {"op": op}
        return {
            "lsystem": {
                "axiom": axiom,
                "rules": rules,
                "iterations": self.iterations,
                "max_symbols": max_symbols,
            },
            "growth": {
                "start": self.start,
                "symbols": symbols,
                "springs": {k: list(v) for k, v in self.springs},
            },
        }

    def text(self) -> str:
        """The genome as TOML (its ``[lsystem]`` and ``[growth]`` tables)."""
        import tomli_w

        return tomli_w.dumps(_toml_safe(self.tables()))

    @property
    def key(self) -> str:
        """A short content hash (equal genomes have equal keys)."""
        if not self._key:
            digest = hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode())
            object.__setattr__(self, "_key", digest.hexdigest()[:12])
        return self._key

    def size(self) -> int:
        """Symbols in the axiom and successors (a measure of the grammar's length)."""
        return len(self.axiom) + sum(len(r.successor) for r in self.rules)

    # ------------------------------------------------------------------- JSON
    def to_json(self) -> dict[str, Any]:
        out = {
            "axiom": self.axiom,
            "rules": [_rule_json(r) for r in self.rules],
            "iterations": self.iterations,
            "symbols": {s: dict(ins) for s, ins in self.symbols},
            "start": self.start,
            "springs": {k: list(v) for k, v in self.springs},
        }
        if self.parametric:  # only then: genomes without parameters keep their keys
            out["parametric"] = self.parametric
            out["axiom_args"] = list(self.axiom_args)
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Genome:
        rules = []
        for r in data["rules"]:
            extra = dict(r[5]) if len(r) > 5 else {}
            rules.append(
                Rule(
                    str(r[0]),
                    str(r[1]),
                    float(r[2]),
                    str(r[3]) if len(r) > 3 else "",
                    str(r[4]) if len(r) > 4 else "",
                    param=str(extra.get("param", "")),
                    guard=str(extra.get("guard", "")),
                    args=tuple(str(a) for a in extra.get("args", ())),
                )
            )
        return cls(
            axiom=str(data["axiom"]),
            rules=tuple(rules),
            iterations=int(data["iterations"]),
            symbols=tuple(sorted((str(k), dict(v)) for k, v in data["symbols"].items())),
            start=str(data["start"]),
            springs=tuple((k, (float(v[0]), float(v[1]))) for k, v in data["springs"].items()),
            parametric=str(data.get("parametric", "")),
            axiom_args=tuple(str(a) for a in data.get("axiom_args", ())),
        )

    @classmethod
    def from_tables(cls, lsystem: Mapping[str, Any], growth: Mapping[str, Any]) -> Genome:
        """A genome from an experiment's ``[lsystem]`` and ``[growth]`` tables (a seed genome).

        A parametric grammar (modules with parameters, guards, expressions) makes a genome with
        :attr:`parametric` symbols of one parameter each.

        Raises:
            ValueError: a context longer than one symbol, multi-character modules, a symbol
                outside :data:`ALPHABET` (genomes are bracketed L-systems of one-symbol
                modules), a symbol of more than one parameter, a context whose parameter is
                used, or a parametric symbol whose instruction reads its parameter.
        """
        parametric, axiom = "", str(lsystem["axiom"])
        axiom_args: tuple[str, ...] = ()
        rules: list[Rule] = []
        with_params = "(" in axiom + "".join(str(t) for t in lsystem.get("rules", []))
        if with_params:
            parametric, axiom, axiom_args, rules = _parametric_grammar(lsystem)
        for text in lsystem.get("rules", []) if not with_params else ():
            lhs, _, rhs = str(text).partition("->")
            succ, _, weight = rhs.partition(":")
            left, _, pred = lhs.rpartition("<") if "<" in lhs else ("", "", lhs)
            pred, _, right = pred.partition(">")
            w = float(weight) if weight.strip() else 1.0
            rules.append(Rule(pred.strip(), succ.strip(), w, left.strip(), right.strip()))
        symbols = {
            str(k): _finite_radii(dict(v))
            for k, v in dict(growth.get("symbols", {})).items()
            if k not in BRACKETS
        }
        springs = dict(growth.get("springs", {}))
        ranges = {
            k: tuple(float(x) for x in springs.get(k, default))
            for k, default in zip(
                SPRING_FIELDS, ((1, 10), (100, 200), (1, 10), (100, 200)), strict=True
            )
        }
        for sym in parametric:  # growth ignores a parametric symbol's parameter
            ins = symbols.get(sym)
            if ins is None:
                continue
            if ins.get("params") == []:
                del ins["params"]
            elif INSTRUCTIONS[ins["op"]].PARAMS:
                raise ValueError(
                    f"symbol {sym!r} has a parameter and its instruction ({ins['op']}) would "
                    "read it: a genome's parameters are the grammar's own; give it params = []"
                )
        g = cls(
            axiom=axiom,
            rules=tuple(rules),
            iterations=int(lsystem.get("iterations", 0)),
            symbols=tuple(sorted(symbols.items())),
            start=str(growth.get("start", "input:0")),
            springs=tuple((k, (v[0], v[1])) for k, v in ranges.items()),
            parametric=parametric,
            axiom_args=axiom_args,
        )
        for c in g.axiom + "".join(r.left + r.predecessor + r.right + r.successor for r in g.rules):
            if c not in ALPHABET + BRACKETS:
                raise ValueError(f"symbol {c!r} is outside the genome alphabet {ALPHABET}")
        for r in g.rules:
            if len(r.predecessor) != 1 or r.predecessor in BRACKETS:
                raise ValueError(f"rule {r}: a genome rule rewrites one symbol")
            if len(r.left) > 1 or len(r.right) > 1 or set(r.left + r.right) & set(BRACKETS):
                raise ValueError(f"rule {r}: a genome rule's context is one symbol")
        missing = g.used_symbols() - set(symbols)
        if missing:
            raise ValueError(f"symbols without an instruction: {sorted(missing)}")
        return g


def _rule_json(r: Rule) -> list[Any]:
    """A rule as JSON: [predecessor, successor, weight] (and left, right when it has a
    context, and then {param, guard, args} when it has parameters, so genomes without them
    keep their keys)."""
    out: list[Any] = [r.predecessor, r.successor, r.weight]
    if r.param or r.guard or r.args:
        return [*out, r.left, r.right, {"param": r.param, "guard": r.guard, "args": list(r.args)}]
    return [*out, r.left, r.right] if r.left or r.right else out


def _parametric_grammar(
    lsystem: Mapping[str, Any],
) -> tuple[str, str, tuple[str, ...], list[Rule]]:
    """(parametric symbols, axiom, axiom constants, rules) of a parametric ``[lsystem]``
    table, parsed by the grammar's own parser (:class:`lmorph.lsystem.Grammar`)."""
    from lmorph.errors import LmorphError
    from lmorph.lsystem import Grammar
    from lmorph.lsystem.word import format_number

    try:
        grammar = Grammar.from_table(dict(lsystem), "<genome>")
    except LmorphError as exc:
        raise ValueError(str(exc)) from None
    arity: dict[str, int] = {}
    for m in grammar.axiom:
        arity[m.name] = len(m.params)
    for r in grammar.rules:
        for pat in (*r.left, r.predecessor, *r.right):
            arity.setdefault(pat.name, len(pat.params))
        for name, exprs in r.successor:
            arity.setdefault(name, len(exprs))
    many = sorted(n for n, k in arity.items() if k > 1)
    if many:
        raise ValueError(
            f"symbol {many[0]!r} has {arity[many[0]]} parameters (a genome's have one)"
        )
    parametric = "".join(sorted(n for n, k in arity.items() if k == 1))
    axiom = "".join(m.name for m in grammar.axiom)
    axiom_args = tuple(format_number(m.params[0]) if m.params else "" for m in grammar.axiom)
    rules = []
    for r in grammar.rules:
        if len(r.left) > 1 or len(r.right) > 1:
            raise ValueError(f"rule {r.text!r}: a genome rule's context is one symbol")
        context = {p for pat in (*r.left, *r.right) for p in pat.params}
        used = [r.guard or ""] + [e for _n, texts in r.successor for e in texts]
        if context & {n for e in used for n in _names(e)}:
            raise ValueError(f"rule {r.text!r}: a genome rule does not use its context's parameter")
        rules.append(
            Rule(
                r.predecessor.name,
                "".join(n for n, _e in r.successor),
                1.0 if r.weight is None else float(r.weight),
                r.left[0].name if r.left else "",
                r.right[0].name if r.right else "",
                param=r.predecessor.params[0] if r.predecessor.params else "",
                guard=(r.guard or "").strip(),
                args=tuple(es[0].strip() if es else "" for _n, es in r.successor),
            )
        )
    return parametric, axiom, axiom_args, rules


def _names(expr: str) -> set[str]:
    """The names an expression text uses."""
    import ast

    try:
        return {n.id for n in ast.walk(ast.parse(expr, mode="eval")) if isinstance(n, ast.Name)}
    except SyntaxError:
        return set()


def _valid_expr(text: str, param: str, condition: bool) -> bool:
    """Whether ``text`` is a valid successor parameter (or, ``condition``, a guard) of a rule
    whose predecessor's parameter is ``param`` (none: ``""``), by the grammar's own safe
    expression compiler (:func:`lmorph.lsystem.expr.compile_expr`)."""
    from lmorph.lsystem.expr import ExprError, compile_expr

    try:
        compile_expr(text, {param: 0} if param else {}, condition=condition)
    except ExprError:
        return False
    return True


def _fill(word: str, args: Sequence[str], parametric: str, param: str) -> tuple[str, ...]:
    """One expression per symbol of ``word``: its own where valid (``args`` aligned with
    ``word``), else ``param`` (passed on) or ``0`` for a parametric symbol; empty for the
    others."""
    if len(args) != len(word):
        args = ("",) * len(word)
    default = param or "0"
    return tuple(
        (a if a and _valid_expr(a, param, False) else default) if c in parametric else ""
        for c, a in zip(word, args, strict=True)
    )


def _realign(old: str, old_args: Sequence[str], new: str) -> tuple[str, ...]:
    """The expressions of ``old``'s symbols carried over to the symbols of ``new`` that an edit
    kept (``difflib``'s matching; the new symbols get none: :func:`_fill` gives them one)."""
    import difflib

    out = [""] * len(new)
    if len(old_args) != len(old):
        return tuple(out)
    for tag, i1, i2, j1, j2 in difflib.SequenceMatcher(
        None, old, new, autojunk=False
    ).get_opcodes():
        if tag == "equal":
            out[j1:j2] = old_args[i1:i2]
    return tuple(out)


def _fix_params(g: Genome) -> Genome:
    """``g`` with every parametric symbol given a valid expression (constant in the axiom),
    every rule of a parametric symbol its parameter (``x`` unless it has one) and only valid
    guards; nothing changes in a genome without parametric symbols."""
    if not g.parametric:
        return g
    par = g.parametric
    rules = []
    for r in g.rules:
        param = (r.param or "x") if r.predecessor in par else ""
        guard = r.guard if param and r.guard and _valid_expr(r.guard, param, True) else ""
        args = _fill(r.successor, r.args, par, param)
        rules.append(replace(r, param=param, guard=guard, args=args))
    axiom_args = tuple(
        (a if a and _valid_expr(a, "", False) and not _names(a) else "0") if c in par else ""
        for c, a in zip(g.axiom, _fill(g.axiom, g.axiom_args, par, ""), strict=True)
    )
    return replace(g, rules=tuple(rules), axiom_args=axiom_args)


def _finite_radii(ins: dict[str, Any]) -> dict[str, Any]:
    """Ring radii beyond :data:`RADIUS_MAX` (e.g. ``r2 = inf``) become RADIUS_MAX: genomes hold
    finite numbers, and the paper's spring_length (at most 20) makes a larger ring moot."""
    for key in ("r1", "r2"):
        if key in ins and not float(ins[key]) <= RADIUS_MAX:
            ins[key] = RADIUS_MAX
    return ins


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _toml_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _toml_safe(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_toml_safe(v) for v in obj]
    return obj


# ----------------------------------------------------------------------------- words
def balanced(word: str) -> bool:
    """Whether every ``]`` closes an earlier ``[`` and every ``[`` is closed."""
    depth = 0
    for c in word:
        depth += c == "["
        depth -= c == "]"
        if depth < 0:
            return False
    return depth == 0


def _groups(word: str) -> list[tuple[int, int]]:
    """Spans (start, end) of deletable units: single symbols and whole ``[...]`` groups."""
    spans, stack = [], []
    for i, c in enumerate(word):
        if c == "[":
            stack.append(i)
        elif c == "]":
            spans.append((stack.pop(), i + 1))
        else:
            spans.append((i, i + 1))
    return spans


def _units(word: str) -> list[tuple[int, int]]:
    """Spans (start, end) of the top-level units of ``word``: symbols and whole groups."""
    spans, depth, start = [], 0, 0
    for i, c in enumerate(word):
        if c == "[":
            if depth == 0:
                start = i
            depth += 1
        elif c == "]":
            depth -= 1
            if depth == 0:
                spans.append((start, i + 1))
        elif depth == 0:
            spans.append((i, i + 1))
    return spans


def random_piece(rng: np.random.Generator, symbols: str, max_len: int = 3) -> str:
    """A short balanced piece: 1..max_len symbols, bracketed with probability 0.3."""
    n = int(rng.integers(1, max_len + 1))
    body = "".join(symbols[int(i)] for i in rng.integers(len(symbols), size=n))
    return f"[{body}]" if rng.random() < 0.3 else body


# ----------------------------------------------------------------------- instructions
def _draw_ops() -> tuple[tuple[str, ...], np.ndarray]:
    names = tuple(n for n, cls in INSTRUCTIONS.items() if cls.DRAW > 0)
    w = np.array([INSTRUCTIONS[n].DRAW for n in names], dtype=np.float64)
    return names, w / w.sum()


def _active(ins: Mapping[str, Any]) -> dict[str, InstructionGene]:
    """The genes of ``ins``'s op that are in use (``unless`` fields unset)."""
    genes = INSTRUCTIONS[ins["op"]].GENES
    return {k: g for k, g in genes.items() if g.unless is None or ins.get(g.unless) is None}


def _repair(ins: dict[str, Any]) -> Instruction:
    """``ins`` with its op's ordered pairs restored (swapped) and unused genes dropped."""
    cls = INSTRUCTIONS[ins["op"]]
    for lo, hi in cls.ORDERED:
        if lo in ins and hi in ins and ins[lo] > ins[hi]:
            ins[lo], ins[hi] = ins[hi], ins[lo]
    for k, gene in cls.GENES.items():
        if gene.unless is not None and ins.get(gene.unless) is not None:
            ins.pop(k, None)
    return ins


def _draw_gene(gene: InstructionGene, rng: np.random.Generator, arm: Arm) -> Any:
    if gene.kind == "real":
        lo, hi = gene.init or (gene.low, gene.high)
        return round(float(rng.uniform(lo, hi)), 3)
    if gene.kind == "flag":
        return bool(rng.random() < gene.p)
    if gene.kind == "choice":
        return gene.choices[int(rng.integers(len(gene.choices)))]
    targets = arm.targets()
    return targets[int(rng.integers(len(targets)))]


def _step_gene(gene: InstructionGene, value: Any, rng: np.random.Generator, arm: Arm) -> Any:
    """One change of a gene's value: a Gaussian step (reals), a flip, another choice."""
    if gene.kind == "real":
        v = float(value) + float(rng.normal(0.0, gene.sigma))
        if gene.wrap:
            v = (v - gene.low) % (gene.high - gene.low) + gene.low
        return round(float(np.clip(v, gene.low, gene.high)), 3)
    if gene.kind == "flag":
        return not bool(value)
    return _draw_gene(gene, rng, arm)


def random_instruction(rng: np.random.Generator, arm: Arm, op: str | None = None) -> Instruction:
    """A random instruction: ``op`` given, or drawn with the ops' ``DRAW`` weights; every gene
    drawn inside its declared bounds (:class:`lmorph.growth.instructions.Gene`)."""
    if op is None:
        names, p = _draw_ops()
        op = names[int(rng.choice(len(names), p=p))]
    out: dict[str, Any] = {"op": op}
    for k, gene in INSTRUCTIONS[op].GENES.items():
        if gene.unless is not None and out.get(gene.unless) is not None:
            continue
        if gene.kind == "target" and rng.random() >= gene.p:
            continue  # an optional target left unset
        out[k] = _draw_gene(gene, rng, arm)
    return _repair(out)


def mutate_instruction(ins: Mapping[str, Any], rng: np.random.Generator, arm: Arm) -> Instruction:
    """One change to an instruction: one of its active genes stepped (or, for an optional
    target, set or cleared), or (with probability 0.15, or when it has no genes) a new
    instruction of a random op."""
    genes = _active(ins)
    if rng.random() < 0.15 or not genes:
        return random_instruction(rng, arm)
    out = dict(ins)
    for k, gene in INSTRUCTIONS[out["op"]].GENES.items():  # optional targets may be set too
        if gene.kind == "target" and gene.p < 1:
            genes.setdefault(k, gene)
    key = sorted(genes)[int(rng.integers(len(genes)))]
    gene = genes[key]
    if gene.kind == "target" and gene.p < 1 and out.get(key) is not None and rng.random() < 0.5:
        del out[key]  # back to the ring
        for k, g in INSTRUCTIONS[out["op"]].GENES.items():
            if g.unless == key:
                out[k] = _draw_gene(g, rng, arm)
        return _repair(out)
    default = INSTRUCTIONS[out["op"]].model_fields[key].default
    value = out.get(key, default)
    if gene.kind == "real" and not (value is not None and math.isfinite(float(value))):
        value = gene.high
    out[key] = (
        _step_gene(gene, value, rng, arm) if value is not None else _draw_gene(gene, rng, arm)
    )
    return _repair(out)


# ---------------------------------------------------------------------------- genomes
def _with_symbols(
    g: Genome,
    rng: np.random.Generator,
    arm: Arm,
    extra: Mapping[str, Mapping[str, Any]] | None = None,
) -> Genome:
    """``g`` with exactly its grammar's symbols mapped: unused instructions dropped, new
    symbols given an instruction (from ``extra``, else noop for nonterminals and a random one
    for terminals)."""
    have = dict(g.symbols)
    out = {}
    for s in sorted(g.used_symbols()):
        if s in have:
            out[s] = dict(have[s])
        elif extra is not None and s in extra:
            out[s] = dict(extra[s])
        else:
            out[s] = {"op": "noop"} if s in NONTERMINALS else random_instruction(rng, arm)
    return _fix_params(replace(g, symbols=tuple(sorted(out.items())), _key=""))


def random_genome(rng: np.random.Generator, arm: Arm) -> Genome:
    """A random genome: 1–3 nonterminals with 1–2 rules each, short successors, 1–8 iterations."""
    n_nt = int(rng.integers(1, 4))
    nts = NONTERMINALS[:n_nt]
    pool = nts + TERMINALS[: int(rng.integers(2, len(TERMINALS) + 1))]
    axiom = "".join(pool[int(i)] for i in rng.integers(len(nts), size=int(rng.integers(1, 3))))
    rules = []
    for nt in nts:
        for _ in range(int(rng.integers(1, 3))):
            succ = "".join(random_piece(rng, pool, 2) for _ in range(int(rng.integers(1, 4))))
            rules.append(Rule(nt, succ, round(float(rng.uniform(0.5, 2.0)), 3)))
    g = Genome(
        axiom=axiom,
        rules=tuple(rules),
        iterations=int(rng.integers(1, 9)),
        symbols=(),
        start=arm.starts()[int(rng.integers(len(arm.starts())))],
        springs=tuple((k, _random_range(rng, k)) for k in SPRING_FIELDS),
    )
    return _with_symbols(g, rng, arm)


def _random_range(rng: np.random.Generator, name: str) -> tuple[float, float]:
    lo, hi = (math.log10(v) for v in HAUSER_BOUNDS[name])
    a, b = sorted(rng.uniform(lo, hi, size=2))
    return round(10**a, 4), round(10**b, 4)


def _pool(g: Genome, rng: np.random.Generator) -> str:
    """The symbols an edit may write: the grammar's own and one random terminal."""
    used = g.used_symbols()
    nts = [s for s in NONTERMINALS if s in used] or ["A"]
    return "".join(sorted(used | set(nts))) + TERMINALS[int(rng.integers(len(TERMINALS)))]


def _pick_word(g: Genome, rng: np.random.Generator) -> int:
    """-1 (the axiom, one time in five or when there are no rules) or a rule's index."""
    if not g.rules or rng.random() < 0.2:
        return -1
    return int(rng.integers(len(g.rules)))


def _with_word(g: Genome, k: int, word: str) -> Genome | None:
    """``g`` with the axiom (k = -1) or rule k's successor set to ``word``; None when the word
    breaks a bound (empty axiom, too long, unbalanced) or changes nothing."""
    old = g.axiom if k < 0 else g.rules[k].successor
    if word == old or len(word) > MAX_SUCCESSOR or not balanced(word) or (k < 0 and not word):
        return None
    if k < 0:
        if g.parametric:
            return replace(g, axiom=word, axiom_args=_realign(old, g.axiom_args, word))
        return replace(g, axiom=word)
    rules = list(g.rules)
    if g.parametric:
        args = _realign(old, rules[k].args, word)
        rules[k] = replace(rules[k], successor=word, args=args)
    else:
        rules[k] = replace(rules[k], successor=word)
    return replace(g, rules=tuple(rules))


def _word(g: Genome, k: int) -> str:
    return g.axiom if k < 0 else g.rules[k].successor


def _op_insert(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Insert a symbol of the grammar (or a new terminal) into a successor or the axiom."""
    k = _pick_word(g, rng)
    w = _word(g, k)
    pool = _pool(g, rng)
    i = int(rng.integers(len(w) + 1))
    return _with_word(g, k, w[:i] + pool[int(rng.integers(len(pool)))] + w[i:])


def _plain_symbol(g: Genome, rng: np.random.Generator) -> tuple[Any, str, int] | None:
    """A successor or the axiom (its key and word) and the index of one of its symbols that is
    not a bracket; None when it has none."""
    k = _pick_word(g, rng)
    w = _word(g, k)
    plain = [i for i, c in enumerate(w) if c not in BRACKETS]
    if not plain:
        return None
    return k, w, plain[int(rng.integers(len(plain)))]


def _op_delete(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Delete one symbol (not a bracket) of a successor or the axiom."""
    picked = _plain_symbol(g, rng)
    if picked is None:
        return None
    k, w, i = picked
    return _with_word(g, k, w[:i] + w[i + 1 :])


def _op_replace(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Replace one symbol of a successor or the axiom by another."""
    picked = _plain_symbol(g, rng)
    if picked is None:
        return None
    k, w, i = picked
    pool = _pool(g, rng)
    return _with_word(g, k, w[:i] + pool[int(rng.integers(len(pool)))] + w[i + 1 :])


def _op_add_branch(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Add a bracketed branch: wrap a run of whole units of a successor in ``[...]``, or insert
    a new bracketed piece."""
    k = _pick_word(g, rng)
    w = _word(g, k)
    units = _units(w)
    if units and rng.random() < 0.5:
        i = int(rng.integers(len(units)))
        j = int(rng.integers(i, min(len(units), i + 3)))
        a, b = units[i][0], units[j][1]
        return _with_word(g, k, w[:a] + "[" + w[a:b] + "]" + w[b:])
    pool = _pool(g, rng)
    body = "".join(pool[int(c)] for c in rng.integers(len(pool), size=int(rng.integers(1, 3))))
    i = units[int(rng.integers(len(units)))][1] if units and rng.random() < 0.9 else 0
    return _with_word(g, k, w[:i] + "[" + body + "]" + w[i:])


def _op_remove_branch(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Remove a bracketed branch: delete a whole ``[...]`` group or unwrap it (keep its
    symbols)."""
    k = _pick_word(g, rng)
    w = _word(g, k)
    groups = [(a, b) for a, b in _groups(w) if w[a] == "["]
    if not groups:
        return None
    a, b = groups[int(rng.integers(len(groups)))]
    if rng.random() < 0.5:
        return _with_word(g, k, w[:a] + w[b:])
    return _with_word(g, k, w[:a] + w[a + 1 : b - 1] + w[b:])


def _op_add_rule(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """A new rule: a copy of a rule with an edited successor (a stochastic alternative), or a
    rule for a symbol of the grammar, or for a new nonterminal written into a successor."""
    if len(g.rules) >= MAX_RULES:
        return None
    pool = _pool(g, rng)
    rules = list(g.rules)
    u = rng.random()
    if rules and u < 0.4:
        k = int(rng.integers(len(rules)))
        copy = _op_replace(replace(g, rules=(rules[k],), axiom="A"), rng, arm)
        if copy is None:
            return None
        rules.insert(k + 1, replace(copy.rules[0], weight=1.0))
        return replace(g, rules=tuple(rules))
    succ = "".join(random_piece(rng, pool, 2) for _ in range(int(rng.integers(1, 3))))
    if len(succ) > MAX_SUCCESSOR:
        return None
    if u < 0.7:
        pred = pool[int(rng.integers(len(pool)))]
        return replace(g, rules=(*rules, Rule(pred, succ, 1.0)))
    free = [s for s in NONTERMINALS if s not in g.used_symbols()]
    if not free:
        return None
    new = free[0]
    g2 = replace(g, rules=(*rules, Rule(new, succ, 1.0)))
    k = _pick_word(g, rng)
    w = _word(g, k)
    i = int(rng.integers(len(w) + 1))
    return _with_word(g2, k, w[:i] + new + w[i:])


def _op_remove_rule(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Remove one rule (a genome keeps at least one)."""
    if len(g.rules) <= 1:
        return None
    rules = list(g.rules)
    del rules[int(rng.integers(len(rules)))]
    return replace(g, rules=tuple(rules))


def _op_add_symbol(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """A new terminal with its own random instruction, inserted into a successor or the
    axiom."""
    free = [s for s in TERMINALS if s not in g.used_symbols()]
    if not free:
        return None
    new = free[int(rng.integers(len(free)))]
    k = _pick_word(g, rng)
    w = _word(g, k)
    i = int(rng.integers(len(w) + 1))
    out = _with_word(g, k, w[:i] + new + w[i:])
    if out is None:
        return None
    syms = dict(out.symbols)
    syms[new] = random_instruction(rng, arm)
    return replace(out, symbols=tuple(sorted(syms.items())))


def _op_context(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Set, change or clear a rule's left or right context (one symbol of the grammar)."""
    if not g.rules:
        return None
    k = int(rng.integers(len(g.rules)))
    r = g.rules[k]
    side = "left" if rng.random() < 0.5 else "right"
    pool = "".join(sorted(g.used_symbols()))
    now = getattr(r, side)
    value = "" if now and rng.random() < 0.5 else pool[int(rng.integers(len(pool)))]
    if value == now:
        return None
    rules = list(g.rules)
    rules[k] = replace(r, left=value) if side == "left" else replace(r, right=value)
    return replace(g, rules=tuple(rules))


def _op_instruction(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    syms = dict(g.symbols)
    if not syms:
        return None
    s = sorted(syms)[int(rng.integers(len(syms)))]
    syms[s] = mutate_instruction(syms[s], rng, arm)
    return replace(g, symbols=tuple(sorted(syms.items())))


def _op_weight(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    if not g.rules:
        return None
    rules = list(g.rules)
    k = int(rng.integers(len(rules)))
    w = float(np.clip(rules[k].weight * math.exp(rng.normal(0, 0.5)), 0.05, 20.0))
    rules[k] = replace(rules[k], weight=round(w, 4))
    return replace(g, rules=tuple(rules))


def _op_springs(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    springs = dict(g.springs)
    name = SPRING_FIELDS[int(rng.integers(4))]
    lo_b, hi_b = (math.log10(v) for v in HAUSER_BOUNDS[name])
    vals = [math.log10(v) for v in springs[name]]
    end = int(rng.integers(2))
    vals[end] = float(np.clip(vals[end] + rng.normal(0, 0.25), lo_b, hi_b))
    a, b = sorted(vals)
    springs[name] = (round(10**a, 4), round(10**b, 4))
    return replace(g, springs=tuple((k, springs[k]) for k in SPRING_FIELDS))


def _op_iterations(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    step = 1 if rng.random() < 0.5 else -1
    n = int(np.clip(g.iterations + step, 1, MAX_ITERATIONS))
    return None if n == g.iterations else replace(g, iterations=n)


def _op_start(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    starts = arm.starts()
    return replace(g, start=starts[int(rng.integers(len(starts)))])


_COMPARE = ("<", "<=", ">", ">=")
_SIMPLE_GUARD = re.compile(r"^\s*([A-Za-z_]\w*)\s*(<=|>=|<|>)\s*(-?[0-9.]+(?:[eE]-?\d+)?)\s*$")


def _op_guard(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Set, change or clear the guard of a parametric rule: a guard ``x OP c`` gets another
    comparison or its threshold stepped (Gaussian, sd 1); a rule without one (or with another
    kind of condition) gets a new ``x OP c`` (c uniform in [0, 6])."""
    ks = [k for k, r in enumerate(g.rules) if r.param]
    if not ks:
        return None
    k = ks[int(rng.integers(len(ks)))]
    r = g.rules[k]
    m = _SIMPLE_GUARD.match(r.guard)
    simple = m is not None and m.group(1) == r.param
    u = rng.random()
    if r.guard and u < 0.15:
        guard = ""
    elif m is not None and simple and u < 0.55:
        guard = f"{r.param} {_COMPARE[int(rng.integers(len(_COMPARE)))]} {m.group(3)}"
    elif m is not None and simple:
        c = round(float(m.group(3)) + float(rng.normal(0.0, 1.0)), 1)
        guard = f"{r.param} {m.group(2)} {_fmt(c)}"
    else:
        c = round(float(rng.uniform(0.0, 6.0)), 1)
        guard = f"{r.param} {_COMPARE[int(rng.integers(len(_COMPARE)))]} {_fmt(c)}"
    if guard == r.guard or (guard and not _valid_expr(guard, r.param, True)):
        return None
    rules = list(g.rules)
    rules[k] = replace(r, guard=guard)
    return replace(g, rules=tuple(rules))


def _random_expr(param: str, rng: np.random.Generator) -> str:
    """A parameter expression: ``p``, ``p + c``, ``p - c``, ``p * m`` or ``c`` (c in 1..3, m in
    {0.5, 1.5, 2}); a constant alone without a parameter. No division: never undefined."""
    c = int(rng.integers(1, 4))
    if not param:
        return str(c)
    forms = (
        param,
        f"{param} + {c}",
        f"{param} - {c}",
        f"{param} * {(0.5, 1.5, 2)[int(rng.integers(3))]}",
        str(c),
    )
    return forms[int(rng.integers(len(forms)))]


def _step_constants(expr: str, rng: np.random.Generator) -> str | None:
    """``expr`` with each numeric constant stepped (Gaussian, sd 0.5, to 0.1), or None."""
    import ast

    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError:
        return None
    found = False
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            node.value = round(float(cast(float, node.value)) + float(rng.normal(0.0, 0.5)), 1)
            found = True
    return ast.unparse(tree) if found else None


def _op_expression(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome | None:
    """Change one parameter expression of a successor (or a constant of the axiom): a new one
    (:func:`_random_expr`) or, half the time, its constants stepped."""
    spots = [(k, i) for k, r in enumerate(g.rules) for i, a in enumerate(r.args) if a]
    spots += [(-1, i) for i, a in enumerate(g.axiom_args) if a]
    if not spots:
        return None
    k, i = spots[int(rng.integers(len(spots)))]
    old = g.axiom_args[i] if k < 0 else g.rules[k].args[i]
    param = "" if k < 0 else g.rules[k].param
    new = _step_constants(old, rng) if rng.random() < 0.5 else None
    if new is None:
        new = _random_expr(param, rng)
    if new == old or not _valid_expr(new, param, False):
        return None
    if k < 0:
        axiom_args = list(g.axiom_args)
        axiom_args[i] = new
        return replace(g, axiom_args=tuple(axiom_args))
    rules = list(g.rules)
    args = list(rules[k].args)
    args[i] = new
    rules[k] = replace(rules[k], args=tuple(args))
    return replace(g, rules=tuple(rules))


Operator = Callable[[Genome, np.random.Generator, Arm], "Genome | None"]

#: The structural operators (they change the grammar's rules or symbols) and their weights.
STRUCTURAL: dict[str, tuple[Operator, float]] = {
    "insert": (_op_insert, 0.09),
    "delete": (_op_delete, 0.07),
    "replace": (_op_replace, 0.09),
    "add_branch": (_op_add_branch, 0.06),
    "remove_branch": (_op_remove_branch, 0.04),
    "add_rule": (_op_add_rule, 0.06),
    "remove_rule": (_op_remove_rule, 0.04),
    "add_symbol": (_op_add_symbol, 0.05),
    "context": (_op_context, 0.04),
}
#: The numeric operators (instruction genes, rule weights, spring ranges, iterations, start).
NUMERIC: dict[str, tuple[Operator, float]] = {
    "instruction": (_op_instruction, 0.28),
    "weight": (_op_weight, 0.04),
    "springs": (_op_springs, 0.08),
    "iterations": (_op_iterations, 0.03),
    "start": (_op_start, 0.03),
}
#: The operators of parametric rules, drawn (with these weights) only for a genome with
#: parametric symbols, so the draws over genomes without them are those of the others alone.
PARAMETRIC: dict[str, tuple[Operator, float]] = {
    "guard": (_op_guard, 0.06),
    "expression": (_op_expression, 0.08),
}
OPERATORS: dict[str, tuple[Operator, float]] = {**STRUCTURAL, **NUMERIC}
_OP_NAMES = tuple(OPERATORS)
_OP_P = np.array([w for _, w in OPERATORS.values()]) / sum(w for _, w in OPERATORS.values())
_ALL_OPERATORS: dict[str, tuple[Operator, float]] = {**OPERATORS, **PARAMETRIC}
_PAR_NAMES = tuple(_ALL_OPERATORS)
_PAR_P = np.array([w for _, w in _ALL_OPERATORS.values()])
_PAR_P = _PAR_P / _PAR_P.sum()


def apply_operator(
    name: str, g: Genome, rng: np.random.Generator, arm: Arm, tries: int = 8
) -> Genome | None:
    """Operator ``name`` applied to ``g`` (up to ``tries`` draws until it applies and the
    result stays valid), or None when it never did."""
    fn = _ALL_OPERATORS[name][0]
    for _ in range(tries):
        out = fn(g, rng, arm)
        if (
            out is not None
            and out.axiom
            and all(len(r.successor) <= MAX_SUCCESSOR for r in out.rules)
        ):
            return _with_symbols(replace(out, _key=""), rng, arm)
    return None


def mutate(g: Genome, rng: np.random.Generator, arm: Arm, op: str | None = None) -> Genome:
    """One operator (``op``, or one drawn with the weights of :data:`OPERATORS`, and of
    :data:`PARAMETRIC` for a genome with parametric symbols): structural edits of rules and
    symbols, guards and expressions, or numeric changes. An operator that does not apply (e.g. no
    branch to remove) is replaced by another draw. The result is valid (module docstring)."""
    names, p = (_PAR_NAMES, _PAR_P) if g.parametric else (_OP_NAMES, _OP_P)
    for _ in range(16):
        name = op if op is not None else names[int(rng.choice(len(names), p=p))]
        out = apply_operator(name, g, rng, arm)
        if out is not None:
            return out
        if op is not None:
            break
    return _with_symbols(replace(g, _key=""), rng, arm)


def crossover(a: Genome, b: Genome, rng: np.random.Generator, arm: Arm) -> Genome:
    """Exchange whole productions: per predecessor the child takes the rules (with their
    symbols' instructions) of one parent; axiom, iterations, start and spring ranges come from
    a random parent each."""
    preds = list(dict.fromkeys([r.predecessor for r in a.rules + b.rules]))
    rules: list[Rule] = []
    extra: dict[str, Mapping[str, Any]] = {}
    for p in preds:
        src = a if rng.random() < 0.5 else b
        mine = [r for r in src.rules if r.predecessor == p]
        if not mine:  # the chosen parent has no rule for p: take the other's
            src = b if src is a else a
            mine = [r for r in src.rules if r.predecessor == p]
        rules += mine
        syms = dict(src.symbols)
        for r in mine:
            for c in r.left + r.predecessor + r.right + r.successor:
                if c in syms:
                    extra.setdefault(c, syms[c])
    pick = lambda: a if rng.random() < 0.5 else b  # noqa: E731
    base = pick()
    for c, ins in base.symbols:
        extra.setdefault(c, ins)
    for c, ins in (b if base is a else a).symbols:
        extra.setdefault(c, ins)
    child = Genome(
        axiom=base.axiom,
        rules=tuple(rules[:MAX_RULES]),
        iterations=pick().iterations,
        symbols=(),
        start=pick().start,
        springs=pick().springs,
        parametric="".join(sorted(set(a.parametric) | set(b.parametric))),
        axiom_args=base.axiom_args,
    )
    return _with_symbols(child, rng, arm, extra)


# ------------------------------------------------------------- continuous parameters
@dataclass(frozen=True)
class Gene:
    """One continuous parameter of a genome: where it lives and its bounds (log10 when
    ``log``)."""

    path: tuple[Any, ...]
    lo: float
    hi: float
    log: bool = False


def numeric_genes(g: Genome) -> list[Gene]:
    """The genome's continuous parameters in a fixed order (for CMA-ES over a fixed
    structure): every instruction's real genes as its op declares them
    (:attr:`lmorph.growth.instructions.Op.GENES`), rule weights, and the spring ranges
    (log10)."""
    genes: list[Gene] = []
    for s, ins in g.symbols:
        for name, gene in _active(ins).items():
            if gene.kind == "real":
                genes.append(Gene(("symbols", s, name), gene.low, gene.high))
    groups: dict[str, int] = {}
    for r in g.rules:
        groups[r.predecessor] = groups.get(r.predecessor, 0) + 1
    for k, r in enumerate(g.rules):
        if groups[r.predecessor] > 1:
            genes.append(Gene(("rules", k), -1.3, 1.3, log=True))
    for name in SPRING_FIELDS:
        lo, hi = HAUSER_BOUNDS[name]
        for end in (0, 1):
            genes.append(Gene(("springs", name, end), math.log10(lo), math.log10(hi), log=True))
    return genes


def get_vector(g: Genome, genes: Sequence[Gene]) -> np.ndarray:
    """The genes' values scaled to [0, 1]."""
    syms, springs = dict(g.symbols), dict(g.springs)
    out = []
    for gene in genes:
        kind = gene.path[0]
        if kind == "symbols":
            ins = syms[gene.path[1]]
            default = INSTRUCTIONS[ins["op"]].model_fields[gene.path[2]].default
            v = float(ins.get(gene.path[2], default))
            v = min(v, gene.hi) if math.isfinite(v) else gene.hi
        elif kind == "rules":
            v = math.log10(g.rules[gene.path[1]].weight)
        else:
            v = math.log10(springs[gene.path[1]][gene.path[2]])
        out.append((v - gene.lo) / (gene.hi - gene.lo))
    return np.clip(np.array(out, dtype=np.float64), 0.0, 1.0)


def set_vector(g: Genome, genes: Sequence[Gene], x: Sequence[float]) -> Genome:
    """``g`` with the genes set from ``x`` (in [0, 1], clipped); r1 <= r2 and lo <= hi are
    restored by swapping."""
    syms = {s: dict(ins) for s, ins in g.symbols}
    springs = {k: list(v) for k, v in g.springs}
    rules = list(g.rules)
    for gene, xi in zip(genes, np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0), strict=True):
        v = gene.lo + float(xi) * (gene.hi - gene.lo)
        kind = gene.path[0]
        if kind == "symbols":
            syms[gene.path[1]][gene.path[2]] = round(v, 4)
        elif kind == "rules":
            rules[gene.path[1]] = replace(rules[gene.path[1]], weight=round(10**v, 5))
        else:
            springs[gene.path[1]][gene.path[2]] = round(10**v, 5)
    for ins in syms.values():
        _repair(ins)
    for k in springs:
        springs[k] = sorted(springs[k])
    return replace(
        g,
        symbols=tuple(sorted(syms.items())),
        rules=tuple(rules),
        springs=tuple((k, (springs[k][0], springs[k][1])) for k in SPRING_FIELDS),
        _key="",
    )
