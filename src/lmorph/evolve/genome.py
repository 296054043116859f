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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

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

RADIUS_MAX = 20.0  # ring radii (length units); the paper's spring_length tops out at 20
RADIUS_MIN = 1.0  # smallest outer ring radius (the paper's masses keep 0.5 apart)
MAX_SUCCESSOR = 12  # symbols of one successor or of the axiom
MAX_RULES = 10
MAX_ITERATIONS = 10
OPS = ("mass", "spring", "jump", "turn", "move", "noop")
_OP_WEIGHTS = np.array([0.3, 0.35, 0.15, 0.07, 0.05, 0.08])

#: An instruction: an ``[growth.symbols]`` entry, e.g. ``{"op": "mass", "r1": 2.0, "r2": 4.0}``.
Instruction = dict[str, Any]


@dataclass(frozen=True)
class Rule:
    """One production ``predecessor -> successor`` with a weight (used when the predecessor has
    several rules: a stochastic group)."""

    predecessor: str
    successor: str
    weight: float = 1.0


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
    _key: str = field(default="", compare=False, repr=False)

    # ------------------------------------------------------------------ views
    def used_symbols(self) -> set[str]:
        """Every non-bracket symbol of the axiom and the rules."""
        text = self.axiom + "".join(r.predecessor + r.successor for r in self.rules)
        return {c for c in text if c not in BRACKETS}

    def tables(self, max_symbols: int = 5000) -> dict[str, Any]:
        """The ``[lsystem]`` and ``[growth]`` tables (growth: start, symbols, springs)."""
        groups: dict[str, int] = {}
        for r in self.rules:
            groups[r.predecessor] = groups.get(r.predecessor, 0) + 1
        rules = []
        for r in self.rules:
            text = f"{r.predecessor} -> {r.successor}"
            if groups[r.predecessor] > 1:
                text += f" : {_fmt(r.weight)}"
            rules.append(text)
        symbols: dict[str, Any] = {s: dict(ins) for s, ins in self.symbols}
        for b, op in (("[", "push"), ("]", "pop")):
            if b in self.axiom or any(b in r.successor for r in self.rules):
                symbols[b] = {"op": op}
        return {
            "lsystem": {
                "axiom": self.axiom,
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
        return {
            "axiom": self.axiom,
            "rules": [[r.predecessor, r.successor, r.weight] for r in self.rules],
            "iterations": self.iterations,
            "symbols": {s: dict(ins) for s, ins in self.symbols},
            "start": self.start,
            "springs": {k: list(v) for k, v in self.springs},
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Genome:
        return cls(
            axiom=str(data["axiom"]),
            rules=tuple(Rule(str(p), str(s), float(w)) for p, s, w in data["rules"]),
            iterations=int(data["iterations"]),
            symbols=tuple(sorted((str(k), dict(v)) for k, v in data["symbols"].items())),
            start=str(data["start"]),
            springs=tuple((k, (float(v[0]), float(v[1]))) for k, v in data["springs"].items()),
        )

    @classmethod
    def from_tables(cls, lsystem: Mapping[str, Any], growth: Mapping[str, Any]) -> Genome:
        """A genome from an experiment's ``[lsystem]`` and ``[growth]`` tables (a seed genome).

        Raises:
            ValueError: a rule with contexts, guards or parameters, multi-character modules, or
                a symbol outside :data:`ALPHABET` (genomes are plain bracketed 0L systems).
        """
        rules = []
        for text in lsystem.get("rules", []):
            lhs, _, rhs = str(text).partition("->")
            succ, _, weight = rhs.partition(":")
            pred = lhs.strip()
            rules.append(Rule(pred, succ.strip(), float(weight) if weight.strip() else 1.0))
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
        g = cls(
            axiom=str(lsystem["axiom"]),
            rules=tuple(rules),
            iterations=int(lsystem.get("iterations", 0)),
            symbols=tuple(sorted(symbols.items())),
            start=str(growth.get("start", "input:0")),
            springs=tuple((k, (v[0], v[1])) for k, v in ranges.items()),
        )
        for c in g.axiom + "".join(r.predecessor + r.successor for r in g.rules):
            if c not in ALPHABET + BRACKETS:
                raise ValueError(f"symbol {c!r} is outside the genome alphabet {ALPHABET}")
        for r in g.rules:
            if len(r.predecessor) != 1 or r.predecessor in BRACKETS:
                raise ValueError(f"rule {r}: a genome rule rewrites one symbol")
        missing = g.used_symbols() - set(symbols)
        if missing:
            raise ValueError(f"symbols without an instruction: {sorted(missing)}")
        return g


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


def random_piece(rng: np.random.Generator, symbols: str, max_len: int = 3) -> str:
    """A short balanced piece: 1..max_len symbols, bracketed with probability 0.3."""
    n = int(rng.integers(1, max_len + 1))
    body = "".join(symbols[int(i)] for i in rng.integers(len(symbols), size=n))
    return f"[{body}]" if rng.random() < 0.3 else body


# ----------------------------------------------------------------------- instructions
def _ring(rng: np.random.Generator) -> tuple[float, float]:
    r1 = float(rng.uniform(0.0, 10.0))
    r2 = float(np.clip(r1 + rng.uniform(0.5, 8.0), RADIUS_MIN, RADIUS_MAX))
    return round(r1, 3), round(r2, 3)


def random_instruction(rng: np.random.Generator, arm: Arm, op: str | None = None) -> Instruction:
    """A random instruction (``op`` given, or drawn with the weights of :data:`OPS`)."""
    if op is None:
        op = OPS[int(rng.choice(len(OPS), p=_OP_WEIGHTS / _OP_WEIGHTS.sum()))]
    if op == "mass":
        r1, r2 = _ring(rng)
        return {
            "op": "mass",
            "r1": r1,
            "r2": r2,
            "spread_deg": float(rng.choice([360.0, 180.0, 90.0])),
            "link": bool(rng.random() < 0.85),
            "follow": bool(rng.random() < 0.7),
        }
    if op == "spring":
        if rng.random() < 0.3:
            targets = arm.targets()
            return {
                "op": "spring",
                "to": targets[int(rng.integers(len(targets)))],
                "fixed_ends": bool(rng.random() < 0.6),
            }
        r1, r2 = _ring(rng)
        return {
            "op": "spring",
            "mode": ("current", "ring", "nearest")[int(rng.integers(3))],
            "r1": r1,
            "r2": r2,
            "fallback": "nearest" if rng.random() < 0.5 else "none",
        }
    if op == "jump":
        targets = arm.targets()
        return {"op": "jump", "target": targets[int(rng.integers(len(targets)))]}
    if op == "turn":
        return {
            "op": "turn",
            "angle_deg": round(float(rng.uniform(-180, 180)), 2),
            "jitter_deg": round(float(rng.choice([0.0, rng.uniform(0, 45)])), 2),
        }
    if op == "move":
        return {"op": "move", "distance": round(float(rng.uniform(0.5, 8.0)), 3)}
    return {"op": "noop"}


def mutate_instruction(ins: Mapping[str, Any], rng: np.random.Generator, arm: Arm) -> Instruction:
    """One change to an instruction: a Gaussian step of one number, a flip of one choice, or
    (with probability 0.15) a new instruction of a random op."""
    if rng.random() < 0.15:
        return random_instruction(rng, arm)
    out = dict(ins)
    op = out["op"]
    if op in ("mass", "spring") and "to" not in out:
        keys = ["r1", "r2"] + (["spread_deg", "link", "follow"] if op == "mass" else [])
        keys += ["mode", "fallback"] if op == "spring" else []
        key = keys[int(rng.integers(len(keys)))]
        if key in ("r1", "r2"):
            r1 = float(out.get("r1", 2.0))
            r2 = float(out.get("r2", 4.0))
            if key == "r1":
                r1 = float(np.clip(r1 + rng.normal(0, 1.0), 0.0, RADIUS_MAX - 0.1))
            else:
                r2 = float(np.clip(r2 + rng.normal(0, 1.5), RADIUS_MIN, RADIUS_MAX))
            if not math.isfinite(r2):
                r2 = RADIUS_MAX
            out["r1"], out["r2"] = round(min(r1, r2 - 0.1), 3), round(max(r2, r1 + 0.1), 3)
            out["r1"] = max(out["r1"], 0.0)
        elif key == "spread_deg":
            out[key] = float(np.clip(out.get(key, 360.0) + rng.normal(0, 45), 10.0, 360.0))
        elif key in ("link", "follow"):
            out[key] = not bool(out.get(key, True))
        elif key == "mode":
            out[key] = ("current", "ring", "nearest")[int(rng.integers(3))]
        else:
            out[key] = "none" if out.get(key, "none") == "nearest" else "nearest"
    elif op == "spring":
        if rng.random() < 0.5:
            targets = arm.targets()
            out["to"] = targets[int(rng.integers(len(targets)))]
        else:
            out["fixed_ends"] = not bool(out.get("fixed_ends", False))
    elif op == "jump":
        targets = arm.targets()
        out["target"] = targets[int(rng.integers(len(targets)))]
    elif op == "turn":
        key = "angle_deg" if rng.random() < 0.7 else "jitter_deg"
        if key == "angle_deg":
            out[key] = round(float((out.get(key, 90.0) + rng.normal(0, 20) + 180) % 360 - 180), 2)
        else:
            out[key] = round(float(np.clip(out.get(key, 0.0) + rng.normal(0, 10), 0.0, 90.0)), 2)
    elif op == "move":
        d = float(out.get("distance", 1.0)) + rng.normal(0, 1)
        out["distance"] = round(float(np.clip(d, 0.0, 10.0)), 3)
    else:
        return random_instruction(rng, arm)
    return out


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
    return replace(g, symbols=tuple(sorted(out.items())), _key="")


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


def _mutate_word(word: str, rng: np.random.Generator, pool: str, allow_empty: bool) -> str:
    """Substitute, insert or delete, keeping the word balanced (and non-empty if asked)."""
    kind = rng.choice(["substitute", "insert", "delete"], p=[0.45, 0.3, 0.25])
    plain = [i for i, c in enumerate(word) if c not in BRACKETS]
    if kind == "substitute" and plain:
        i = plain[int(rng.integers(len(plain)))]
        return word[:i] + pool[int(rng.integers(len(pool)))] + word[i + 1 :]
    if kind == "delete" and word:
        spans = _groups(word)
        a, b = spans[int(rng.integers(len(spans)))]
        out = word[:a] + word[b:]
        if out or allow_empty:
            return out
    if len(word) < MAX_SUCCESSOR:
        i = int(rng.integers(len(word) + 1))
        out = word[:i] + random_piece(rng, pool, 2) + word[i:]
        if len(out) <= MAX_SUCCESSOR:
            return out
    return word


def mutate(g: Genome, rng: np.random.Generator, arm: Arm) -> Genome:
    """One random operator: word edits, rule duplication/removal/addition, instruction, weight,
    spring-range, iteration or start changes. The result is valid (module docstring)."""
    used = g.used_symbols()
    nts = [s for s in NONTERMINALS if s in used] or ["A"]
    pool = "".join(sorted(used | set(nts))) + TERMINALS[int(rng.integers(len(TERMINALS)))]
    choice = rng.choice(
        [
            "axiom",
            "successor",
            "duplicate",
            "remove",
            "add",
            "instruction",
            "weight",
            "springs",
            "iterations",
            "start",
        ],
        p=[0.08, 0.27, 0.07, 0.05, 0.05, 0.28, 0.04, 0.08, 0.05, 0.03],
    )
    rules = list(g.rules)
    if choice == "axiom":
        g = replace(g, axiom=_mutate_word(g.axiom, rng, pool, allow_empty=False))
    elif choice == "successor" and rules:
        k = int(rng.integers(len(rules)))
        rules[k] = replace(rules[k], successor=_mutate_word(rules[k].successor, rng, pool, True))
        g = replace(g, rules=tuple(rules))
    elif choice == "duplicate" and rules and len(rules) < MAX_RULES:
        k = int(rng.integers(len(rules)))
        copy = replace(rules[k], successor=_mutate_word(rules[k].successor, rng, pool, True))
        rules.insert(k + 1, copy)
        g = replace(g, rules=tuple(rules))
    elif choice == "remove" and len(rules) > 1:
        del rules[int(rng.integers(len(rules)))]
        g = replace(g, rules=tuple(rules))
    elif choice == "add" and len(rules) < MAX_RULES:
        pred = pool[int(rng.integers(len(pool)))]
        succ = "".join(random_piece(rng, pool, 2) for _ in range(int(rng.integers(1, 3))))
        if len(succ) <= MAX_SUCCESSOR:
            rules.append(Rule(pred, succ, 1.0))
            g = replace(g, rules=tuple(rules))
    elif choice == "instruction" and g.symbols:
        syms = dict(g.symbols)
        s = sorted(syms)[int(rng.integers(len(syms)))]
        syms[s] = mutate_instruction(syms[s], rng, arm)
        g = replace(g, symbols=tuple(sorted(syms.items())))
    elif choice == "weight" and rules:
        k = int(rng.integers(len(rules)))
        w = float(np.clip(rules[k].weight * math.exp(rng.normal(0, 0.5)), 0.05, 20.0))
        rules[k] = replace(rules[k], weight=round(w, 4))
        g = replace(g, rules=tuple(rules))
    elif choice == "springs":
        springs = dict(g.springs)
        name = SPRING_FIELDS[int(rng.integers(4))]
        lo_b, hi_b = (math.log10(v) for v in HAUSER_BOUNDS[name])
        lo, hi = (math.log10(v) for v in springs[name])
        end = int(rng.integers(2))
        vals = [lo, hi]
        vals[end] = float(np.clip(vals[end] + rng.normal(0, 0.25), lo_b, hi_b))
        a, b = sorted(vals)
        springs[name] = (round(10**a, 4), round(10**b, 4))
        g = replace(g, springs=tuple((k, springs[k]) for k in SPRING_FIELDS))
    elif choice == "iterations":
        step = 1 if rng.random() < 0.5 else -1
        g = replace(g, iterations=int(np.clip(g.iterations + step, 1, MAX_ITERATIONS)))
    elif choice == "start":
        starts = arm.starts()
        g = replace(g, start=starts[int(rng.integers(len(starts)))])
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
            for c in r.predecessor + r.successor:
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
    structure): ring radii, spreads, turn angles and jitters, move distances, rule weights, and
    the spring ranges (log10)."""
    genes: list[Gene] = []
    for s, ins in g.symbols:
        op = ins["op"]
        if op in ("mass", "spring") and "to" not in ins:
            genes.append(Gene(("symbols", s, "r1"), 0.0, RADIUS_MAX - 0.1))
            genes.append(Gene(("symbols", s, "r2"), RADIUS_MIN, RADIUS_MAX))
        if op == "mass":
            genes.append(Gene(("symbols", s, "spread_deg"), 10.0, 360.0))
        if op == "turn":
            genes.append(Gene(("symbols", s, "angle_deg"), -180.0, 180.0))
            genes.append(Gene(("symbols", s, "jitter_deg"), 0.0, 90.0))
        if op == "move":
            genes.append(Gene(("symbols", s, "distance"), 0.0, 10.0))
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
            default = {
                "r1": 2.0,
                "r2": 4.0,
                "spread_deg": 360.0,
                "angle_deg": 90.0,
                "jitter_deg": 0.0,
                "distance": 1.0,
            }[gene.path[2]]
            v = float(syms[gene.path[1]].get(gene.path[2], default))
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
        if "r1" in ins and "r2" in ins and ins["r1"] > ins["r2"]:
            ins["r1"], ins["r2"] = ins["r2"], ins["r1"]
        if "r2" in ins and ins["r2"] < RADIUS_MIN:
            ins["r2"] = RADIUS_MIN
    for k in springs:
        springs[k] = sorted(springs[k])
    return replace(
        g,
        symbols=tuple(sorted(syms.items())),
        rules=tuple(rules),
        springs=tuple((k, (springs[k][0], springs[k][1])) for k in SPRING_FIELDS),
        _key="",
    )
