"""The restricted expression language of guards and successor parameters.

Text is parsed with :mod:`ast` (parsing never executes anything) and every node is checked
against a whitelist, then turned once into a tree of small Python closures; nothing is ever
passed to ``eval``/``exec``. A compiled expression is a function ``f(env) -> float | bool`` where
``env`` is the tuple of the rule's parameter values (left context, predecessor, right context in
text order), followed by the step's random stream when the expression draws.

Allowed: numbers; parameter names; ``pi``, ``e``; ``+ - * / ** %``, unary ``-``/``+``; comparisons
``< <= > >= == !=`` (chains such as ``0 < x <= 1`` too); ``and``, ``or``, ``not``;
``a if cond else b``; the functions in :data:`FUNCTIONS`; random draws ``uniform(a, b)`` and
``normal(mu, sigma)``. All arithmetic is in floating point (``float``).
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["DRAWS", "FUNCTIONS", "CompiledExpr", "ExprError", "compile_expr"]


class ExprError(ValueError):
    """A malformed expression; the caller adds the file and rule to the message."""


def _floor(x: float) -> float:
    return float(math.floor(x))


def _ceil(x: float) -> float:
    return float(math.ceil(x))


def _log(x: float, base: float | None = None) -> float:
    return math.log(x) if base is None else math.log(x, base)


def _mod(a: float, b: float) -> float:
    return a % b


#: name -> (function, least number of arguments, most number of arguments or None for any)
FUNCTIONS: dict[str, tuple[Callable[..., float], int, int | None]] = {
    "sqrt": (math.sqrt, 1, 1),
    "sin": (math.sin, 1, 1),
    "cos": (math.cos, 1, 1),
    "tan": (math.tan, 1, 1),
    "asin": (math.asin, 1, 1),
    "acos": (math.acos, 1, 1),
    "atan": (math.atan, 1, 1),
    "atan2": (math.atan2, 2, 2),
    "hypot": (math.hypot, 2, 2),
    "exp": (math.exp, 1, 1),
    "log": (_log, 1, 2),
    "abs": (abs, 1, 1),
    "floor": (_floor, 1, 1),
    "ceil": (_ceil, 1, 1),
    "min": (min, 2, None),
    "max": (max, 2, None),
}
#: random draws from the derivation's own stream: name -> number of arguments
DRAWS: dict[str, int] = {"uniform": 2, "normal": 2}
CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}

_NUM, _BOOL = "number", "condition"
_NOCONST = object()

_BINOPS: dict[type, tuple[str, Callable[[Any, Any], Any]]] = {
    ast.Add: ("+", operator.add),
    ast.Sub: ("-", operator.sub),
    ast.Mult: ("*", operator.mul),
    ast.Div: ("/", operator.truediv),
    ast.Mod: ("%", _mod),
    ast.Pow: ("**", math.pow),
}
_CMPOPS: dict[type, Callable[[Any, Any], bool]] = {
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
}
_REFUSED_OPS = {
    ast.BitXor: "'^' is not allowed; write ** for a power",
    ast.FloorDiv: "'//' is not allowed; use floor(a / b)",
    ast.BitAnd: "'&' is not allowed; use 'and'",
    ast.BitOr: "'|' is not allowed; use 'or'",
}


# Specialised closures for the common operators: one Python call per node instead of two.
def _spec_binop(sym: str, a: _Node, b: _Node) -> Callable[[tuple], Any] | None:
    fa, fb = a.fn, b.fn
    if a.var is not None and b.const is not _NOCONST:
        i, c = a.var, b.const
        table = {
            "+": lambda p: p[i] + c,
            "-": lambda p: p[i] - c,
            "*": lambda p: p[i] * c,
            "/": lambda p: p[i] / c,
        }
    elif a.const is not _NOCONST and b.var is not None:
        c, j = a.const, b.var
        table = {
            "+": lambda p: c + p[j],
            "-": lambda p: c - p[j],
            "*": lambda p: c * p[j],
            "/": lambda p: c / p[j],
        }
    elif a.var is not None and b.var is not None:
        i, j = a.var, b.var
        table = {
            "+": lambda p: p[i] + p[j],
            "-": lambda p: p[i] - p[j],
            "*": lambda p: p[i] * p[j],
            "/": lambda p: p[i] / p[j],
        }
    elif b.const is not _NOCONST:
        c = b.const
        table = {
            "+": lambda p: fa(p) + c,
            "-": lambda p: fa(p) - c,
            "*": lambda p: fa(p) * c,
            "/": lambda p: fa(p) / c,
        }
    else:
        table = {
            "+": lambda p: fa(p) + fb(p),
            "-": lambda p: fa(p) - fb(p),
            "*": lambda p: fa(p) * fb(p),
            "/": lambda p: fa(p) / fb(p),
        }
    return table.get(sym)


def _spec_cmp(op: type[ast.cmpop], a: _Node, b: _Node) -> Callable[[tuple], bool] | None:
    fa = a.fn
    if a.var is not None and b.const is not _NOCONST:
        i, c = a.var, b.const
        table = {
            ast.Lt: lambda p: p[i] < c,
            ast.LtE: lambda p: p[i] <= c,
            ast.Gt: lambda p: p[i] > c,
            ast.GtE: lambda p: p[i] >= c,
            ast.Eq: lambda p: p[i] == c,
            ast.NotEq: lambda p: p[i] != c,
        }
    elif a.var is not None and b.var is not None:
        i, j = a.var, b.var
        table = {
            ast.Lt: lambda p: p[i] < p[j],
            ast.LtE: lambda p: p[i] <= p[j],
            ast.Gt: lambda p: p[i] > p[j],
            ast.GtE: lambda p: p[i] >= p[j],
        }
    elif b.const is not _NOCONST:
        c = b.const
        table = {
            ast.Lt: lambda p: fa(p) < c,
            ast.LtE: lambda p: fa(p) <= c,
            ast.Gt: lambda p: fa(p) > c,
            ast.GtE: lambda p: fa(p) >= c,
        }
    else:
        return None
    return table.get(op)


@dataclass(frozen=True, slots=True)
class _Node:
    fn: Callable[[tuple], Any]
    kind: str
    const: Any = _NOCONST
    var: int | None = None
    draws: bool = False


@dataclass(frozen=True, slots=True)
class CompiledExpr:
    """A compiled expression: ``fn(env)``; ``draws`` says whether it uses the random stream."""

    text: str
    fn: Callable[[tuple], Any]
    kind: str
    draws: bool
    constant: bool


def _const(value: Any, kind: str) -> _Node:
    return _Node(lambda p: value, kind, const=value)


class _Compiler:
    def __init__(self, params: Mapping[str, int], draws_slot: int) -> None:
        self.params = params
        self.draws_slot = draws_slot

    def node(self, n: ast.AST) -> _Node:
        meth = getattr(self, "_" + type(n).__name__, None)
        if meth is None:
            raise ExprError(f"{_describe(n)} is not allowed in an expression")
        return meth(n)

    def num(self, n: ast.AST, what: str) -> _Node:
        r = self.node(n)
        if r.kind != _NUM:
            raise ExprError(f"{what} must be a number, not a condition")
        return r

    def cond(self, n: ast.AST, what: str) -> _Node:
        r = self.node(n)
        if r.kind != _BOOL:
            raise ExprError(f"{what} must be a condition (a comparison, and/or/not), not a number")
        return r

    # --- leaves
    def _Constant(self, n: ast.Constant) -> _Node:
        v = n.value
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ExprError(f"{v!r} is not a number")
        if not math.isfinite(float(v)):
            raise ExprError("a number too large for a float (it reads as infinity)")
        return _const(float(v), _NUM)

    def _Name(self, n: ast.Name) -> _Node:
        idx = self.params.get(n.id)
        if idx is not None:
            return _Node(operator.itemgetter(idx), _NUM, var=idx)
        if n.id in CONSTANTS:
            return _const(CONSTANTS[n.id], _NUM)
        if n.id in FUNCTIONS or n.id in DRAWS:
            raise ExprError(f"function {n.id!r} must be called, e.g. {n.id}(x)")
        known = ", ".join(self.params) or "none"
        raise ExprError(f"unknown parameter {n.id!r} (this rule's parameters: {known})")

    # --- arithmetic
    def _UnaryOp(self, n: ast.UnaryOp) -> _Node:
        if isinstance(n.op, ast.Not):
            a = self.cond(n.operand, "the operand of 'not'")
            if a.const is not _NOCONST:
                return _const(not a.const, _BOOL)
            fa = a.fn
            return _Node(lambda p: not fa(p), _BOOL, draws=a.draws)
        if isinstance(n.op, ast.USub | ast.UAdd):
            a = self.num(n.operand, "the operand of unary minus")
            neg = isinstance(n.op, ast.USub)
            if a.const is not _NOCONST:
                return _const(-a.const if neg else a.const, _NUM)
            if not neg:
                return a
            if a.var is not None:
                i = a.var
                return _Node(lambda p: -p[i], _NUM)
            fa = a.fn
            return _Node(lambda p: -fa(p), _NUM, draws=a.draws)
        raise ExprError(f"{_describe(n)} is not allowed in an expression")

    def _BinOp(self, n: ast.BinOp) -> _Node:
        t = type(n.op)
        if t not in _BINOPS:
            raise ExprError(_REFUSED_OPS.get(t, f"operator {_describe(n.op)} is not allowed"))
        sym, op = _BINOPS[t]
        a = self.num(n.left, f"the left operand of {sym!r}")
        b = self.num(n.right, f"the right operand of {sym!r}")
        draws = a.draws or b.draws
        if a.const is not _NOCONST and b.const is not _NOCONST:
            try:
                value = op(a.const, b.const)
            except (ArithmeticError, ValueError) as exc:
                raise ExprError(f"{a.const!r} {sym} {b.const!r}: {_arith_msg(exc)}") from None
            return _const(value, _NUM)
        fn = _spec_binop(sym, a, b)
        if fn is None:
            fa, fb = a.fn, b.fn
            fn = lambda p: op(fa(p), fb(p))  # noqa: E731
        return _Node(fn, _NUM, draws=draws)

    def _Compare(self, n: ast.Compare) -> _Node:
        operands = [self.num(x, "a compared value") for x in [n.left, *n.comparators]]
        ops = []
        for o in n.ops:
            if type(o) not in _CMPOPS:
                raise ExprError(f"comparison {_describe(o)} is not allowed")
            ops.append(type(o))
        draws = any(x.draws for x in operands)
        if len(ops) == 1:
            a, b = operands
            if a.const is not _NOCONST and b.const is not _NOCONST:
                return _const(_CMPOPS[ops[0]](a.const, b.const), _BOOL)
            fn = _spec_cmp(ops[0], a, b)
            if fn is None:
                op, fa, fb = _CMPOPS[ops[0]], a.fn, b.fn
                fn = lambda p: op(fa(p), fb(p))  # noqa: E731
            return _Node(fn, _BOOL, draws=draws)
        fns = tuple(x.fn for x in operands)
        cmps = tuple(_CMPOPS[o] for o in ops)

        def chain(p: tuple) -> bool:
            left = fns[0](p)
            for cmp, f in zip(cmps, fns[1:], strict=True):
                right = f(p)
                if not cmp(left, right):
                    return False
                left = right
            return True

        return _Node(chain, _BOOL, draws=draws)

    def _BoolOp(self, n: ast.BoolOp) -> _Node:
        word = "and" if isinstance(n.op, ast.And) else "or"
        parts = [self.cond(v, f"an operand of {word!r}") for v in n.values]
        fns = tuple(x.fn for x in parts)
        draws = any(x.draws for x in parts)
        if len(fns) == 2:
            fa, fb = fns
            if word == "and":
                return _Node(lambda p: fa(p) and fb(p), _BOOL, draws=draws)
            return _Node(lambda p: fa(p) or fb(p), _BOOL, draws=draws)
        if word == "and":
            return _Node(lambda p: all(f(p) for f in fns), _BOOL, draws=draws)
        return _Node(lambda p: any(f(p) for f in fns), _BOOL, draws=draws)

    def _IfExp(self, n: ast.IfExp) -> _Node:
        c = self.cond(n.test, "the condition of 'if'")
        a, b = self.node(n.body), self.node(n.orelse)
        if a.kind != b.kind:
            raise ExprError("both branches of 'a if c else b' must be numbers or both conditions")
        fc, fa, fb = c.fn, a.fn, b.fn
        return _Node(
            lambda p: fa(p) if fc(p) else fb(p), a.kind, draws=a.draws or b.draws or c.draws
        )

    def _Call(self, n: ast.Call) -> _Node:
        if not isinstance(n.func, ast.Name):
            raise ExprError("only named functions may be called, e.g. sqrt(x)")
        name = n.func.id
        if n.keywords:
            raise ExprError(f"{name}(): keyword arguments are not allowed")
        if any(isinstance(a, ast.Starred) for a in n.args):
            raise ExprError(f"{name}(): '*' arguments are not allowed")
        nargs = len(n.args)
        if name in DRAWS:
            want = DRAWS[name]
            if nargs != want:
                raise ExprError(f"{name}() takes {want} arguments, not {nargs}")
            args = [self.num(a, f"an argument of {name}()") for a in n.args]
            fa, fb = args[0].fn, args[1].fn
            slot = self.draws_slot
            a, b = (x.const for x in args)
            both = a is not _NOCONST and b is not _NOCONST
            if name == "uniform":
                if both and a > b:
                    raise ExprError(f"uniform({a:g}, {b:g}): the low end is above the high end")

                def fn(p: tuple) -> float:
                    lo, hi = fa(p), fb(p)
                    if lo > hi:
                        raise ValueError(
                            f"uniform({lo:g}, {hi:g}): the low end is above the high end"
                        )
                    return p[slot].uniform(lo, hi)

            else:
                if both and b < 0:
                    raise ExprError(f"normal({a:g}, {b:g}): the deviation is negative")

                def fn(p: tuple) -> float:
                    mu, sigma = fa(p), fb(p)
                    if sigma < 0:
                        raise ValueError(f"normal({mu:g}, {sigma:g}): the deviation is negative")
                    return p[slot].normal(mu, sigma)

            return _Node(fn, _NUM, draws=True)
        if name not in FUNCTIONS:
            if name in self.params:
                raise ExprError(f"{name!r} is a parameter, not a function")
            allowed = ", ".join([*FUNCTIONS, *DRAWS])
            raise ExprError(f"unknown function {name!r} (allowed: {allowed})")
        func, lo, hi = FUNCTIONS[name]
        if nargs < lo or (hi is not None and nargs > hi):
            if lo == hi:
                arity = f"{lo} argument" + ("s" if lo > 1 else "")
            elif hi is None:
                arity = f"at least {lo} arguments"
            else:
                arity = f"{lo} to {hi} arguments"
            raise ExprError(f"{name}() takes {arity}, not {nargs}")
        args = [self.num(a, f"an argument of {name}()") for a in n.args]
        draws = any(a.draws for a in args)
        if all(a.const is not _NOCONST for a in args):
            try:
                return _const(float(func(*[a.const for a in args])), _NUM)
            except (ArithmeticError, ValueError) as exc:
                raise ExprError(f"{name}(): {_arith_msg(exc)}") from None
        fns = tuple(a.fn for a in args)
        if len(fns) == 1:
            (fa,) = fns
            if args[0].var is not None:
                i = args[0].var
                return _Node(lambda p: func(p[i]), _NUM)
            return _Node(lambda p: func(fa(p)), _NUM, draws=draws)
        if len(fns) == 2:
            fa, fb = fns
            return _Node(lambda p: func(fa(p), fb(p)), _NUM, draws=draws)
        return _Node(lambda p: func(*[f(p) for f in fns]), _NUM, draws=draws)


def _describe(n: ast.AST) -> str:
    names = {
        "Attribute": "attribute access ('.')",
        "Subscript": "indexing ('[]')",
        "Lambda": "lambda",
        "List": "a list",
        "Tuple": "a tuple",
        "Dict": "a dict",
        "Set": "a set",
        "JoinedStr": "an f-string",
        "NamedExpr": "':='",
        "ListComp": "a comprehension",
        "GeneratorExp": "a generator",
        "Starred": "'*'",
        "Is": "'is'",
        "IsNot": "'is not'",
        "In": "'in'",
        "NotIn": "'not in'",
        "Invert": "'~'",
        "LShift": "'<<'",
        "RShift": "'>>'",
        "MatMult": "'@'",
        "Await": "await",
        "Yield": "yield",
    }
    return names.get(type(n).__name__, type(n).__name__)


def _arith_msg(exc: BaseException) -> str:
    if isinstance(exc, ZeroDivisionError):
        return "division by zero"
    if isinstance(exc, OverflowError):
        return "result too large"
    return "math domain error" if "domain" in str(exc) else str(exc)


def compile_expr(
    text: str, params: Mapping[str, int], *, condition: bool, draws_slot: int | None = None
) -> CompiledExpr:
    """Compile ``text`` into a closure over the parameter tuple.

    ``params`` maps parameter names to their index in the env tuple; ``condition`` says whether
    a condition (guard) or a number (successor parameter) is wanted; ``draws_slot`` is the index of
    the random stream in env (default: after the parameters). Raises :class:`ExprError`.
    """
    src = text.strip()
    if not src:
        raise ExprError("empty expression")
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError as exc:
        col = f" at column {exc.offset}" if exc.offset else ""
        raise ExprError(f"bad expression syntax{col}: {src!r}") from None
    slot = len(params) if draws_slot is None else draws_slot
    comp = _Compiler(params, slot)
    try:
        node = comp.cond(tree.body, "a guard") if condition else comp.num(tree.body, "a parameter")
    except RecursionError:
        raise ExprError("expression nested too deeply") from None
    return CompiledExpr(src, node.fn, node.kind, node.draws, node.const is not _NOCONST)


def safe_arith_message(exc: BaseException) -> str:
    """A short message for an arithmetic failure during evaluation."""
    return _arith_msg(exc)
