"""Parsing one production in the notation of *The Algorithmic Beauty of Plants*.

``[left <] predecessor [> right] [: guard] -> successor [: weight]``

The text is split in a fixed order, each split only at parenthesis depth 0: first at ``->``, then
the successor side at its last ``:`` (the weight), then the predecessor side at its first ``:``
(the guard, which may contain ``<`` and ``>``), and only then the remaining pattern at ``<`` and
``>``. So ``A(k) : k < 3 -> B`` has a guard, not a left context.
"""

from __future__ import annotations

import keyword
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

from lmorph.lsystem.expr import DRAWS, FUNCTIONS, ExprError, compile_expr
from lmorph.lsystem.word import CLOSE, CUT, OPEN, Module, Tokenizer, check_brackets, plain

__all__ = ["Pattern", "Rule", "RuleError", "parse_rule"]

_new = tuple.__new__


class RuleError(ValueError):
    """A malformed rule; the grammar adds the file and key path to the message."""


class NonFiniteError(ArithmeticError):
    """A successor expression produced an infinite or NaN parameter."""


class Pattern(NamedTuple):
    """A module in a rule's predecessor or context: its name and parameter names."""

    name: str
    params: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"{self.name}({','.join(self.params)})" if self.params else self.name


@dataclass(frozen=True, slots=True, eq=False)
class Compiled:
    """What the derivation needs of one rule (internal)."""

    name: str
    left: tuple[str, ...]  # nearest first
    left_arity: tuple[int, ...]  # nearest first
    right: tuple[str, ...]  # text order; may hold '[' and ']'
    right_arity: tuple[int, ...]
    ctx_params: bool  # contexts carry parameters (env is not just the module's own)
    guard: Callable[[tuple], bool] | None
    draws: bool
    const: tuple[Module, ...] | None
    gens: tuple[Callable[[tuple], Module], ...]
    length: int
    weight: float | None
    index: int
    has_ctx: bool
    simple_ctx: bool  # at most one plain module on each side (1L/2L without brackets)


@dataclass(frozen=True)
class Rule:
    """One production as written in the file (``index`` is its 0-based position in ``rules``)."""

    index: int
    text: str
    left: tuple[Pattern, ...]
    predecessor: Pattern
    right: tuple[Pattern, ...]
    guard: str | None
    successor: tuple[tuple[str, tuple[str, ...]], ...]
    weight: float | None
    compiled: Compiled = field(repr=False, compare=False)

    def __str__(self) -> str:
        return self.text


def _split_top(text: str, sep: str) -> list[int]:
    """Positions of ``sep`` in ``text`` at parenthesis depth 0."""
    out, depth, i, n, k = [], 0, 0, len(text), len(sep)
    while i < n:
        c = text[i]
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
        elif depth == 0 and text.startswith(sep, i):
            out.append(i)
            i += k
            continue
        i += 1
    return out


def _pattern_list(text: str, tok: Tokenizer, where: str) -> list[Pattern]:
    try:
        items = tok.split(text)
    except ValueError as exc:
        raise RuleError(f"{where}: {exc}") from None
    pats = []
    for name, args, _col in items:
        params: tuple[str, ...] = ()
        if args is not None:
            params = tuple(a.strip() for a in args)
            for p in params:
                if not p.isidentifier() or keyword.iskeyword(p):
                    raise RuleError(
                        f"{where}: {name}({','.join(params)}): parameter {p!r} must "
                        "be a name such as x or len"
                    )
                if p in FUNCTIONS or p in DRAWS:
                    raise RuleError(f"{where}: parameter name {p!r} is a function name")
        pats.append(Pattern(name, params))
    return pats


def _make_gen(name: str, fns: tuple[Callable[[tuple], float], ...]) -> Callable[[tuple], Module]:
    if len(fns) == 1:
        (f,) = fns

        def gen1(p: tuple) -> Module:
            v = f(p)
            if v - v:
                raise NonFiniteError(f"{name}(...) got a non-finite parameter ({v})")
            return _new(Module, (name, (v,)))

        return gen1
    if len(fns) == 2:
        f, g = fns

        def gen2(p: tuple) -> Module:
            a = f(p)
            b = g(p)
            if a - a or b - b:
                raise NonFiniteError(f"{name}(...) got a non-finite parameter ({a}, {b})")
            return _new(Module, (name, (a, b)))

        return gen2

    def genn(p: tuple) -> Module:
        vals = tuple([f(p) for f in fns])
        for v in vals:
            if v - v:
                raise NonFiniteError(f"{name}(...) got a non-finite parameter ({v})")
        return _new(Module, (name, vals))

    return genn


def _const_gen(m: Module) -> Callable[[tuple], Module]:
    return lambda p: m


def parse_rule(text: str, index: int, tok: Tokenizer) -> Rule:
    """Parse one rule; raises :class:`RuleError` saying what is wrong."""
    if not isinstance(text, str):
        raise RuleError(f"a rule must be a string, not {type(text).__name__}")
    if text.count("(") != text.count(")"):
        raise RuleError("unbalanced parentheses")
    arrows = _split_top(text, "->")
    if not arrows:
        raise RuleError("missing '->' between predecessor and successor")
    if len(arrows) > 1:
        raise RuleError("more than one '->'")
    lhs, rhs = text[: arrows[0]], text[arrows[0] + 2 :]

    # successor side: the last ':' at depth 0 separates the weight
    weight: float | None = None
    colons = _split_top(rhs, ":")
    succ_text = rhs
    if colons:
        if len(colons) > 1:
            raise RuleError("more than one ':' after '->' (only a weight may follow)")
        succ_text, wtext = rhs[: colons[0]], rhs[colons[0] + 1 :].strip()
        try:
            weight = float(wtext)
        except ValueError:
            raise RuleError(f"weight {wtext!r} is not a number") from None
        if not math.isfinite(weight) or weight <= 0:
            raise RuleError(f"weight must be a finite number > 0, not {wtext}")

    # predecessor side: the first ':' at depth 0 starts the guard
    guard_text: str | None = None
    colons = _split_top(lhs, ":")
    pat_text = lhs
    if colons:
        pat_text, guard_text = lhs[: colons[0]], lhs[colons[0] + 1 :].strip()
        if not guard_text:
            raise RuleError("empty guard after ':'")

    lt = _split_top(pat_text, "<")
    gt = _split_top(pat_text, ">")
    if len(lt) > 1:
        raise RuleError("more than one '<' before the guard")
    if len(gt) > 1:
        raise RuleError("more than one '>' before the guard")
    if lt and gt and gt[0] < lt[0]:
        raise RuleError("'>' (right context) comes before '<' (left context)")
    start = lt[0] + 1 if lt else 0
    stop = gt[0] if gt else len(pat_text)
    left = _pattern_list(pat_text[: lt[0]], tok, "left context") if lt else []
    right = _pattern_list(pat_text[gt[0] + 1 :], tok, "right context") if gt else []
    pred_list = _pattern_list(pat_text[start:stop], tok, "predecessor")
    if len(pred_list) != 1:
        found = "nothing" if not pred_list else " ".join(map(str, pred_list))
        raise RuleError(f"the predecessor must be exactly one module, not {found}")
    pred = pred_list[0]
    if pred.name in (OPEN, CLOSE, CUT):
        raise RuleError(f"{pred.name!r} cannot be rewritten")
    if lt and not left:
        raise RuleError("empty left context before '<'")
    if gt and not right:
        raise RuleError("empty right context after '>'")
    for p in left:
        if p.name in (OPEN, CLOSE):
            raise RuleError(
                "a left context cannot contain brackets (it follows the path towards the root)"
            )
    depth = 0
    for p in right:
        if p.name in (OPEN, CLOSE) and p.params:
            raise RuleError(f"{p.name!r} takes no parameters")
        if p.name == OPEN:
            depth += 1
        elif p.name == CLOSE:
            depth -= 1
            if depth < 0:
                raise RuleError("right context: ']' without a matching '['")
    if depth:
        raise RuleError("right context: '[' never closed")

    # parameter environment: left context, predecessor, right context, in text order
    env: dict[str, int] = {}
    for p in [*left, pred, *right]:
        for name in p.params:
            if name in env:
                raise RuleError(f"parameter {name!r} appears twice")
            env[name] = len(env)

    where = ""
    try:
        guard = None
        draws = False
        if guard_text is not None:
            where = "guard: "
            g = compile_expr(guard_text, env, condition=True)
            draws = g.draws
            guard = g.fn
            if g.constant:
                guard = (lambda p: True) if g.fn(()) else (lambda p: False)
        where = "successor: "
        try:
            items = tok.split(succ_text)
        except ValueError as exc:
            raise RuleError(f"successor: {exc}") from None
        bmsg = check_brackets(name for name, _a, _c in items)
        if bmsg:
            raise RuleError(f"successor: {bmsg}")
        successor: list[tuple[str, tuple[str, ...]]] = []
        mods: list[Module | None] = []
        gens = []
        for name, args, _col in items:
            if args is None:
                successor.append((name, ()))
                mods.append(plain(name))
                gens.append(_const_gen(plain(name)))
                continue
            if name in (OPEN, CLOSE, CUT):
                raise RuleError(f"successor: {name!r} takes no parameters")
            exprs = [compile_expr(a, env, condition=False) for a in args]
            successor.append((name, tuple(e.text for e in exprs)))
            if all(e.constant for e in exprs):
                m = _new(Module, (name, tuple(e.fn(()) for e in exprs)))
                mods.append(m)
                gens.append(_const_gen(m))
            else:
                draws = draws or any(e.draws for e in exprs)
                mods.append(None)
                gens.append(_make_gen(name, tuple(e.fn for e in exprs)))
    except ExprError as exc:
        raise RuleError(f"{where}{exc}") from None

    known = [m for m in mods if m is not None]
    const = tuple(known) if len(known) == len(mods) else None
    compiled = Compiled(
        name=pred.name,
        left=tuple(p.name for p in reversed(left)),
        left_arity=tuple(len(p.params) for p in reversed(left)),
        right=tuple(p.name for p in right),
        right_arity=tuple(len(p.params) for p in right),
        ctx_params=any(p.params for p in [*left, *right]),
        guard=guard,
        draws=draws,
        const=const,
        gens=tuple(gens),
        length=len(mods),
        weight=weight,
        index=index,
        has_ctx=bool(left or right),
        simple_ctx=len(left) <= 1
        and len(right) <= 1
        and all(p.name not in (OPEN, CLOSE) for p in right),
    )
    return Rule(
        index=index,
        text=text,
        left=tuple(left),
        predecessor=pred,
        right=tuple(right),
        guard=guard_text,
        successor=tuple(successor),
        weight=weight,
        compiled=compiled,
    )


def arities(rule: Rule) -> list[tuple[str, int, str]]:
    """``(name, number of parameters, where)`` for every module the rule mentions."""
    out = [(p.name, len(p.params), "left context") for p in rule.left]
    out.append((rule.predecessor.name, len(rule.predecessor.params), "predecessor"))
    out += [(p.name, len(p.params), "right context") for p in rule.right]
    out += [(name, len(args), "successor") for name, args in rule.successor]
    return out
