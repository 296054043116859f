"""The growth instruction set: one registry in which each op owns its schema and its action.

An instruction is a pydantic model registered with :func:`register`. The model is the schema of
its ``[growth.symbols]`` entry (keys, defaults, ranges; the ``op`` literal names it) and its
methods are what it does:

- :meth:`Op.apply` acts on the interpreter (:class:`lmorph.growth.interpreter.Growth`: position,
  heading, current mass, stack, the network under construction, the placement stream) and
  returns an :class:`Outcome` (the ring it searched, why it made nothing);
- :meth:`Op.check` makes the checks that need the arm and the constraints too, before growth;
- :meth:`Op.with_params` applies a word module's parameters by validating the op's own schema
  with the new values, so the range rules live once, in the schema.

:data:`OPS` (name -> class, in definition order), :data:`OP_NAMES` and the discriminated union
:data:`Instruction` that ``GrowthSection.symbols`` validates against are derived from the
registry. Adding an instruction is one class in this module. See ``docs/growth.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import reduce
from operator import or_
from typing import (
    TYPE_CHECKING,
    Annotated,
    Any,
    ClassVar,
    Literal,
    NamedTuple,
    Self,
    TypeVar,
    get_args,
)

import numpy as np
from pydantic import BaseModel, Field, ValidationInfo, field_validator

from lmorph.growth.fields import STRICT, Finite, check_target
from lmorph.growth.geometry import ring_radius

if TYPE_CHECKING:
    from lmorph.growth.interpreter import Compat, Growth


class Outcome(NamedTuple):
    """What one instruction did, for the trace and the counters.

    ``ring``: (r1, r2) it searched, or None; ``skipped``: why it made nothing (None: it did what
    it should, or it has nothing to make).
    """

    ring: tuple[float, float] | None = None
    skipped: str | None = None


NOTHING = Outcome()


class Gene(NamedTuple):
    """One mutable field of an instruction, for evolution (``lmorph.evolve.genome``).

    ``kind``: ``"real"`` (a number in ``low..high``, Gaussian steps of ``sigma``, fresh draws in
    ``init`` or ``low..high``; ``wrap``: the range is periodic), ``"flag"`` (a bool; fresh draws
    True with probability ``p``), ``"choice"`` (one of ``choices``) or ``"target"`` (an input or
    anchor of the arm; when ``p < 1`` the field is left unset with probability ``1 - p`` on a
    fresh draw). ``unless``: the gene is unused while that field is set (a spring ``to`` a
    target has no ring).
    """

    kind: Literal["real", "flag", "choice", "target"]
    low: float = 0.0
    high: float = 1.0
    sigma: float = 0.0
    init: tuple[float, float] | None = None
    wrap: bool = False
    p: float = 0.5
    choices: tuple[str, ...] = ()
    unless: str | None = None


def _real(
    low: float, high: float, sigma: float, init: tuple[float, float] | None = None, **kw: Any
) -> Gene:
    return Gene("real", low, high, sigma, init, **kw)


#: ring radii's range for evolution (the paper's spring_length tops out at 20)
RADIUS_MAX = 20.0
RADIUS_MIN = 1.0  # smallest outer ring radius (the paper's masses keep 0.5 apart)


class Op(BaseModel):
    """Common base of the instructions.

    Class attributes a subclass may set:
        PARAMS: the parameters word-module parameters set, in their default order.
        COUNTED: the op is counted in ``meta.attempted`` and ``meta.skipped`` of the network.
        DISPLACES: the op moves the interpreter off the current mass (so a linked mass's spring
            need not lie in its ring).
        GENES: the fields evolution may change, with their bounds (:class:`Gene`); an op
            without genes is all structure (push, pop, noop).
        ORDERED: pairs of fields that must stay ordered (``r1 <= r2``).
        DRAW: the op's relative frequency when evolution draws a new symbol's instruction (0:
            never; brackets are push and pop).

    ``params`` (a key of every op) names the instruction parameters module parameters set,
    instead of ``PARAMS``'s order.
    """

    model_config = STRICT
    NAME: ClassVar[str] = ""
    PARAMS: ClassVar[tuple[str, ...]] = ()
    COUNTED: ClassVar[bool] = False
    DISPLACES: ClassVar[bool] = False
    GENES: ClassVar[dict[str, Gene]] = {}
    ORDERED: ClassVar[tuple[tuple[str, str], ...]] = ()
    DRAW: ClassVar[float] = 0.0
    params: tuple[str, ...] | None = None

    @field_validator("params")
    @classmethod
    def _check_params(cls, v: tuple[str, ...] | None) -> tuple[str, ...] | None:
        for name in v or ():
            if name not in cls.PARAMS:
                allowed = ", ".join(cls.PARAMS) or "none"
                raise ValueError(f"{name!r} is not a settable parameter here (settable: {allowed})")
        return v

    def param_order(self) -> tuple[str, ...]:
        """Which instruction parameter each module parameter sets, in order."""
        return self.PARAMS if self.params is None else self.params

    def with_params(self, values: Sequence[float]) -> Self:
        """This instruction with module parameters ``values`` applied (extra values ignored),
        validated by the op's own schema.

        Raises:
            pydantic.ValidationError: a value breaks the schema's rules; the interpreter names the
                word module.
        """
        names = self.param_order()
        if not values or not names:
            return self
        data: dict[str, Any] = {name: getattr(self, name) for name in type(self).model_fields}
        data.update((name, float(v)) for name, v in zip(names, values, strict=False))
        return type(self).model_validate(data)

    def check(self, key: str, compat: Compat) -> None:
        """Checks that need the arm and the constraints (``key``: ``growth.symbols.X``).

        Raises:
            ConfigError: through ``compat``, naming ``key``.
        """

    def apply(self, g: Growth) -> Outcome:
        """Act on the interpreter ``g``; return what was done."""
        raise NotImplementedError(f"{type(self).__name__}.apply")


OPS: dict[str, type[Op]] = {}
T = TypeVar("T", bound=Op)


def register(cls: type[T]) -> type[T]:
    """Class decorator: add an op to :data:`OPS` under the value of its ``op`` literal."""
    (name,) = get_args(cls.model_fields["op"].annotation)
    if name in OPS:
        raise RuntimeError(f"growth instruction {name!r} registered twice")
    cls.NAME = name
    OPS[name] = cls
    return cls


def _tally(reasons: dict[str, int]) -> str:
    """``reason ×count`` items, most frequent first."""
    items = sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0]))
    return ", ".join(f"{why} ×{n}" for why, n in items)


class _RingOp(Op):
    """An op with a ring ``r1..r2`` (``0 <= r1 <= r2``, ``r2 > 0``, r2 may be inf)."""

    r1: Finite = Field(default=2.0, ge=0.0)
    r2: float = Field(default=4.0, gt=0.0)  # may be inf
    ORDERED: ClassVar[tuple[tuple[str, str], ...]] = (("r1", "r2"),)

    @field_validator("r2")
    @classmethod
    def _ring(cls, v: float, info: ValidationInfo) -> float:
        r1 = info.data.get("r1")
        if r1 is not None and v < r1:
            raise ValueError(f"must be >= r1 ({r1:g}), got {v:g}")
        return v


@register
class MassOp(_RingOp):
    """A new mass in the ring r1..r2 around the interpreter (uniform by area), linked to the
    current mass unless ``link = false``; the interpreter follows it unless ``follow = false``."""

    op: Literal["mass"]
    PARAMS: ClassVar[tuple[str, ...]] = ("r1", "r2", "spread_deg", "m")
    COUNTED: ClassVar[bool] = True
    DRAW: ClassVar[float] = 0.3
    GENES: ClassVar[dict[str, Gene]] = {
        "r1": _real(0.0, RADIUS_MAX - 0.1, 1.0, (0.0, 10.0)),
        "r2": _real(RADIUS_MIN, RADIUS_MAX, 1.5, (1.0, 14.0)),
        "spread_deg": _real(10.0, 360.0, 45.0),
        "link": Gene("flag", p=0.85),
        "follow": Gene("flag", p=0.7),
    }
    link: bool = True
    follow: bool = True
    spread_deg: Finite = Field(default=360.0, gt=0.0, le=360.0)
    m: Finite | None = Field(default=None, gt=0.0)

    def check(self, key: str, compat: Compat) -> None:
        if self.link and not compat.displaced:
            compat.ring(self.r1, self.r2, key)

    def apply(self, g: Growth) -> Outcome:
        b, st, ring = g.builder, g.state, (self.r1, self.r2)
        spread = math.radians(self.spread_deg)
        reasons: dict[str, int] = {}
        for _ in range(g.growth.max_tries):
            u = g.rng.random(2)
            r = float(ring_radius(u[0], self.r1, self.r2))
            phi = st.heading + (u[1] - 0.5) * spread
            q = st.pos + r * np.array([math.cos(phi), math.sin(phi)])
            why = b.mass_problem(q)
            if why is None and self.link:
                why = b.spring_problem(st.current, b.n, q)
            if why is None:
                new = b.add_mass(q, g.growth.mass if self.m is None else self.m)
                if self.link:
                    b.add_spring(st.current, new)
                g.state = st.at(q, phi, new) if self.follow else st.at(current=new)
                return Outcome(ring)
            reasons[why] = reasons.get(why, 0) + 1
        return Outcome(ring, f"no placement in {g.growth.max_tries} tries: " + _tally(reasons))


@register
class SpringOp(_RingOp):
    """A new spring; ``mode`` picks the reading of the paper's "spring creation [r1, r2]"."""

    op: Literal["spring"]
    PARAMS: ClassVar[tuple[str, ...]] = ("r1", "r2")
    COUNTED: ClassVar[bool] = True
    DRAW: ClassVar[float] = 0.35
    GENES: ClassVar[dict[str, Gene]] = {
        "to": Gene("target", p=0.3),
        "r1": _real(0.0, RADIUS_MAX - 0.1, 1.0, (0.0, 10.0), unless="to"),
        "r2": _real(RADIUS_MIN, RADIUS_MAX, 1.5, (1.0, 14.0), unless="to"),
        "mode": Gene("choice", choices=("current", "ring", "nearest"), unless="to"),
        "fallback": Gene("choice", choices=("none", "nearest"), unless="to"),
        "fixed_ends": Gene("flag", p=0.6),
    }
    mode: Literal["current", "ring", "nearest"] = "current"
    fallback: Literal["none", "nearest"] = "none"
    #: a spring from the current mass to this input or anchor (``input:K``, ``anchor:K``,
    #: ``next_input``, ``next_anchor``, ``start``); ``mode``, ``r1`` and ``r2`` are then unused
    to: str | None = None
    #: allow a spring whose both ends are fixed (an anchor and an input, two inputs): it does
    #: not move but its length measures the arm's pose in the world (a distance sensor)
    fixed_ends: bool = False

    @field_validator("to")
    @classmethod
    def _to(cls, v: str | None) -> str | None:
        return None if v is None else check_target(v)

    def check(self, key: str, compat: Compat) -> None:
        if self.to is not None:
            compat.target(self.to, f"{key}.to")
        elif self.mode in ("current", "nearest"):
            compat.ring(self.r1, self.r2, key)

    def apply(self, g: Growth) -> Outcome:
        b = g.builder
        ring: tuple[float, float] | None = None
        if self.to is not None:
            current, other = g.state.current, g.target_mass(self.to)
            problem = b.spring_problem(current, other, fixed_ends=self.fixed_ends)
            if problem is None:
                b.add_spring(current, other)
            else:
                problem = f"spring to {self.to} refused: {problem}"
        else:
            ring = (self.r1, self.r2)
            problem = self._connect(g, self.mode, self.r1, self.r2)
        if problem is not None and self.fallback == "nearest":
            if self._connect(g, "nearest", 0.0, math.inf) is None:
                g.counters["fallbacks"] += 1
                problem = None
        return Outcome(ring, problem)

    def _connect(self, g: Growth, mode: str, r1: float, r2: float) -> str | None:
        """One spring in ``mode`` with ring r1..r2; None when a spring was made, else why not."""
        b, st, rng = g.builder, g.state, g.rng
        pos = b.pos[: b.n]
        reasons: dict[str, int] = {}
        if mode in ("current", "nearest"):
            c = st.current
            d = np.hypot(pos[:, 0] - pos[c, 0], pos[:, 1] - pos[c, 1])
            cand = np.flatnonzero((d >= r1) & (d <= r2))
            cand = cand[cand != c]
            if cand.size == 0:
                return f"no mass {r1:g}..{r2:g} from the current mass"
            order = (
                rng.permutation(len(cand))
                if mode == "current"
                else np.argsort(d[cand], kind="stable")
            )
            for j in cand[order]:
                why = b.spring_problem(c, int(j), fixed_ends=self.fixed_ends)
                if why is None:
                    b.add_spring(c, int(j))
                    return None
                reasons[why] = reasons.get(why, 0) + 1
            return f"{cand.size} candidate(s), all refused: " + _tally(reasons)
        # "ring": two masses whose distances from the interpreter lie in r1..r2
        d = np.hypot(pos[:, 0] - st.pos[0], pos[:, 1] - st.pos[1])
        cand = np.flatnonzero((d >= r1) & (d <= r2))
        k = len(cand)
        if k < 2:
            return f"{k} mass(es) in the ring {r1:g}..{r2:g} around the interpreter (needs 2)"
        iu, ju = np.triu_indices(k, 1)
        for p in rng.permutation(len(iu)):
            a, c = int(cand[iu[p]]), int(cand[ju[p]])
            why = b.spring_problem(a, c, fixed_ends=self.fixed_ends)
            if why is None:
                b.add_spring(a, c)
                return None
            reasons[why] = reasons.get(why, 0) + 1
        return f"{len(iu)} pair(s) in the ring, all refused: " + _tally(reasons)


@register
class MoveOp(Op):
    """Move the interpreter ``distance`` along its heading (no mass is created)."""

    op: Literal["move"]
    PARAMS: ClassVar[tuple[str, ...]] = ("distance",)
    DISPLACES: ClassVar[bool] = True
    DRAW: ClassVar[float] = 0.05
    GENES: ClassVar[dict[str, Gene]] = {"distance": _real(0.0, 10.0, 1.0, (0.5, 8.0))}
    distance: Finite = 1.0

    def apply(self, g: Growth) -> Outcome:
        st = g.state
        step = self.distance * np.array([math.cos(st.heading), math.sin(st.heading)])
        g.state = st.at(pos=st.pos + step)
        return NOTHING


@register
class TurnOp(Op):
    """Turn the heading by ``angle_deg`` (counter-clockwise) plus U(-jitter_deg, jitter_deg)."""

    op: Literal["turn"]
    PARAMS: ClassVar[tuple[str, ...]] = ("angle_deg", "jitter_deg")
    DRAW: ClassVar[float] = 0.07
    GENES: ClassVar[dict[str, Gene]] = {
        "angle_deg": _real(-180.0, 180.0, 20.0, wrap=True),
        "jitter_deg": _real(0.0, 90.0, 10.0, (0.0, 45.0)),
    }
    angle_deg: Finite = 90.0
    jitter_deg: Finite = Field(default=0.0, ge=0.0)

    def apply(self, g: Growth) -> Outcome:
        jitter = self.jitter_deg
        extra = g.rng.uniform(-jitter, jitter) if jitter > 0 else 0.0
        g.state = g.state.at(heading=g.state.heading + math.radians(self.angle_deg + extra))
        return NOTHING


@register
class JumpOp(Op):
    """Jump to an input or anchor: it becomes the current mass, the interpreter moves there.

    ``index`` (usually set by a module parameter, ``J(2)``) replaces the K of the target.
    """

    op: Literal["jump"]
    PARAMS: ClassVar[tuple[str, ...]] = ("index",)
    DRAW: ClassVar[float] = 0.15
    GENES: ClassVar[dict[str, Gene]] = {"target": Gene("target", p=1.0)}
    target: str = "next_input"
    index: int | None = Field(default=None, ge=0)
    _t = field_validator("target")(check_target)

    def check(self, key: str, compat: Compat) -> None:
        compat.target(self.target, f"{key}.target")

    def apply(self, g: Growth) -> Outcome:
        current = g.target_mass(self.target, self.index)
        g.state = g.state.at(pos=g.builder.pos[current].copy(), current=current)
        return NOTHING


@register
class PushOp(Op):
    """Push (position, heading, current mass) on the stack."""

    op: Literal["push"]

    def apply(self, g: Growth) -> Outcome:
        g.stack.append(g.state)
        return NOTHING


@register
class PopOp(Op):
    """Pop the state pushed last; a pop on an empty stack does nothing (counted in meta)."""

    op: Literal["pop"]

    def apply(self, g: Growth) -> Outcome:
        if g.stack:
            g.state = g.stack.pop()
            return NOTHING
        g.counters["empty_pops"] += 1
        return Outcome(skipped="pop on an empty stack")


@register
class NoopOp(Op):
    """Do nothing (a nonterminal such as the paper's A and B)."""

    op: Literal["noop"]
    DRAW: ClassVar[float] = 0.08

    def apply(self, g: Growth) -> Outcome:
        return NOTHING


OP_NAMES: tuple[str, ...] = tuple(OPS)
#: the ops that ``meta.attempted`` and ``meta.skipped`` count, in registry order
COUNTED: tuple[str, ...] = tuple(name for name, cls in OPS.items() if cls.COUNTED)

if TYPE_CHECKING:
    Instruction = Op
else:
    #: any registered op, told apart by its ``op`` key
    Instruction = Annotated[reduce(or_, OPS.values()), Field(discriminator="op")]
