"""Random baseline networks, for comparing grown networks with the usual way of making them.

- ``"delaunay"`` (Hauser et al.): free masses at random points uniform in the region, all masses
  (inputs and anchors included) joined by a Delaunay triangulation; springs between two fixed
  masses are dropped. When fewer springs are asked for, random springs are removed as long as
  every free mass stays connected to an input or anchor; when more are asked for than the
  triangulation has, the shortest other pairs are added.
- ``"uniform"`` (the paper's description): free masses placed uniformly at random in the region,
  "springs between randomly selected masses": each free mass, in random order, is first joined to
  a random mass already attached (so all stay connected to an input or anchor), then the remaining
  springs join random pairs (no duplicates, never two fixed masses).

Both start with the arm's inputs and anchors (in that order), keep ``min_mass_distance`` between
masses, and draw k1, k3, d1, d3 log-uniformly from ``growth.springs``; unlike grown networks they
ignore the other growth constraints. Counts: ``n_masses`` counts inputs and anchors too. With
``like=`` and no ``region``, the free masses go into like's bounding box (same extent).

**The mixture generator** (the rich random generator, issue 27): ``mixture=`` places each free
mass in one of several discs around points of the arm at its initial pose (``shoulder``,
``elbow``, ``tip``: the end effector, ``input:K``, ``anchor:K``, each plus an ``offset``),
the disc drawn with probability proportional to its ``weight``, the point uniform by area in it
(stream ``baseline.place``; the ``min_mass_distance`` rejection redraws both). ``tether=p``
(uniform family only) makes each spring a *tether* (a free mass joined to an input or anchor,
the fixed mass uniform among them) with probability p, else a spring between two free masses,
independently: in the tree stage each free mass after the first is tied to a fixed mass with
probability p, else to a random free mass already attached (the first has only fixed masses
to tie to); in the remaining springs each is a tether with probability p (a drawn pair already
taken is drawn again within its kind; when every pair of the drawn kind is taken, the other
kind). Without ``mixture`` and ``tether`` nothing changes: the same draws as before.

``fixed="extremes"`` makes Hauser et al.'s networks instead: no arm; all ``n_masses`` (default
30) masses are placed uniformly in the region (default the 10 × 10 square from the origin), and
the leftmost and the rightmost become anchors (the springs between them, if any, dropped).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

from lmorph import seeds
from lmorph.arm import joint_positions
from lmorph.errors import GrowthError
from lmorph.growth.config import ArmSection, BoxRegion, DiscRegion, GrowthSection
from lmorph.growth.fields import Finite
from lmorph.network import ANCHOR, FREE, INPUT, Network, pack_network, reachable

KINDS: tuple[str, ...] = ("delaunay", "uniform")
FIXED: tuple[str, ...] = ("arm", "extremes")
#: Where ``fixed="extremes"`` networks go by default (Hauser et al.'s square).
HAUSER_SQUARE = BoxRegion(shape="box", min=(0.0, 0.0), max=(10.0, 10.0))


_POINT = re.compile(r"^(shoulder|elbow|tip)$|^(input|anchor):(\d+)$")


class MixtureComponent(BaseModel):
    """One region of the mixture generator: a disc of ``radius`` around an arm point.

    Attributes:
        at: ``"shoulder"``, ``"elbow"``, ``"tip"`` (the end effector), ``"input:K"`` or
            ``"anchor:K"``, at the arm's initial pose.
        offset: (dx, dy) of the disc's centre from the point, length units.
        radius: the disc's radius, length units, > 0.
        weight: the share of the free masses drawn into it (relative to the other components'),
            >= 0.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    at: str
    offset: tuple[Finite, Finite] = (0.0, 0.0)
    radius: Finite = Field(gt=0)
    weight: Finite = Field(1.0, ge=0)

    @field_validator("at")
    @classmethod
    def _point(cls, v: str) -> str:
        if not _POINT.match(v):
            raise ValueError(
                f"{v!r} is not an arm point: use 'shoulder', 'elbow', 'tip', 'input:K' or "
                "'anchor:K'"
            )
        return v

    @field_validator("offset", mode="before")
    @classmethod
    def _pair(cls, v: object) -> object:
        return tuple(v) if isinstance(v, list) else v


def arm_point(arm: ArmSection, at: str) -> NDArray[np.float64]:
    """The position (2,) of an arm point (:class:`MixtureComponent` ``at``) at the initial pose.

    Raises:
        GrowthError: an input or anchor index the arm does not have.
    """
    m = _POINT.match(at)
    if m is None:
        raise GrowthError(f"random network: {at!r} is not an arm point")
    if m.group(1):
        g = arm.geometry()
        return joint_positions(g, g.angles)[("shoulder", "elbow", "tip").index(m.group(1))]
    kind, k = m.group(2), int(m.group(3))
    pts = arm.input_positions() if kind == "input" else arm.anchor_positions()
    if k >= len(pts):
        raise GrowthError(f"random network: mixture point {at!r}: the arm has {len(pts)} {kind}s")
    return np.asarray(pts[k], dtype=np.float64)


@dataclass(frozen=True)
class Mixture:
    """The mixture generator's region: discs (centres (m, 2), radii (m,)) drawn with
    probabilities (m,); :meth:`sample` and :attr:`area` as a region's."""

    centers: NDArray[np.float64]
    radii: NDArray[np.float64]
    probabilities: NDArray[np.float64]

    @classmethod
    def of(cls, arm: ArmSection, components: Sequence[MixtureComponent]) -> Mixture:
        """The discs of ``components`` on ``arm``.

        Raises:
            GrowthError: no component, or no component of positive weight.
        """
        if not components:
            raise GrowthError("random network: the mixture has no component")
        w = np.array([c.weight for c in components], dtype=np.float64)
        if not w.sum() > 0:
            raise GrowthError("random network: the mixture's weights are all 0")
        centers = np.array([arm_point(arm, c.at) + np.asarray(c.offset) for c in components])
        radii = np.array([c.radius for c in components], dtype=np.float64)
        return cls(centers.reshape(-1, 2), radii, w / w.sum())

    def sample(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        """``n`` points, shape (n, 2): a component each (by the probabilities), then a point
        uniform by area in its disc."""
        k = rng.choice(len(self.radii), size=n, p=self.probabilities)
        r = self.radii[k] * np.sqrt(rng.random(n))
        phi = rng.uniform(0.0, 2.0 * np.pi, n)
        return self.centers[k] + np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)

    def contains(self, p: NDArray[np.float64], tol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether points (..., 2) lie in the components of positive probability, shape (...,)."""
        q = np.asarray(p, dtype=np.float64)[..., None, :]
        d = np.hypot(*np.moveaxis(q - self.centers, -1, 0))
        return np.any((d <= self.radii + tol) & (self.probabilities > 0), axis=-1)

    @property
    def area(self) -> float:
        """The components' summed area (an upper bound of their union's)."""
        return float(np.sum(np.pi * self.radii**2 * (self.probabilities > 0)))

    def describe(self) -> str:
        return f"mixture of {len(self.radii)} discs around arm points"


def _place(
    region: DiscRegion | BoxRegion | Mixture,
    fixed: np.ndarray,
    n_free: int,
    dmin: float,
    rng: np.random.Generator,
    max_tries: int,
) -> np.ndarray:
    """``n_free`` points uniform in the region, each at least ``dmin`` from all others."""
    pts = [p for p in fixed]
    placed = 0
    tries = 0
    budget = max_tries * max(n_free, 1)
    while placed < n_free:
        batch = region.sample(rng, 64)
        for q in batch:
            tries += 1
            if tries > budget:
                raise GrowthError(
                    f"random network: could place only {placed} of {n_free} free masses with "
                    f"min_mass_distance {dmin:g} in the region ({region.describe()})"
                )
            if dmin > 0 and pts:
                d = np.asarray(pts) - q
                if np.min(d[:, 0] ** 2 + d[:, 1] ** 2) < dmin * dmin:
                    continue
            pts.append(q)
            placed += 1
            if placed == n_free:
                break
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)[len(fixed) :]


def _delaunay_edges(points: np.ndarray) -> list[tuple[int, int]]:
    from scipy.spatial import Delaunay, QhullError

    try:
        tri = Delaunay(points)
    except QhullError as exc:
        raise GrowthError(f"random network: Delaunay triangulation failed: {exc}") from None
    edges = set()
    for simplex in tri.simplices:
        for i in range(3):
            a, b = int(simplex[i]), int(simplex[(i + 1) % 3])
            edges.add((min(a, b), max(a, b)))
    return sorted(edges)


def _connected_to_fixed(n: int, fixed: np.ndarray, edges: list[tuple[int, int]]) -> bool:
    """Every node of 0..n-1 joined by ``edges`` to a fixed one."""
    return bool(np.all(reachable(n, edges, fixed)))


def random_network(
    kind: Literal["delaunay", "uniform"],
    arm: ArmSection,
    growth: GrowthSection,
    seed: int | np.random.SeedSequence,
    n_masses: int | None = None,
    n_springs: int | None = None,
    like: Network | None = None,
    region: DiscRegion | BoxRegion | None = None,
    *,
    fixed: Literal["arm", "extremes"] = "arm",
    min_distance: float | None = None,
    mixture: Sequence[MixtureComponent] | None = None,
    tether: float | None = None,
) -> Network:
    """A random baseline network attached to the arm's inputs and anchors.

    Args:
        kind: ``"delaunay"`` or ``"uniform"`` (see the module docstring).
        arm: inputs and anchors (the first masses).
        growth: spring parameter ranges, ``min_mass_distance``, ``max_tries`` and the region.
        seed: seed; placement, springs and spring parameters use separate streams.
        n_masses: total masses including inputs and anchors (default: like's, else fixed + 14).
        n_springs: springs (default: like's; else all Delaunay edges, or round(2.25·n_masses)).
        like: a network whose numbers of masses and springs to match.
        region: where the free masses go (default: like's bounding box when ``like`` is given,
            else the ``growth.constraints`` region; with ``fixed="extremes"``, 10 × 10 from
            the origin).
        fixed: ``"arm"`` (the arm's inputs and anchors) or ``"extremes"`` (no arm; the
            leftmost and rightmost masses anchored; see the module docstring).
        min_distance: least distance between masses (default
            ``growth.constraints.min_mass_distance``).
        mixture: the mixture generator's components (module docstring): where the free
            masses go, instead of ``region`` or like's bounding box (``fixed="arm"`` only).
        tether: the probability that a spring is a tether (module docstring; the uniform
            family only).

    Raises:
        GrowthError: impossible counts (fewer masses than fixed nodes, more springs than the
            triangulation or the free pairs allow, too few to connect every free mass).
    """
    if kind not in KINDS:
        raise GrowthError(f"random network: unknown kind {kind!r} (one of {', '.join(KINDS)})")
    if fixed not in FIXED:
        raise GrowthError(f"random network: unknown fixed {fixed!r} (one of {', '.join(FIXED)})")
    dmin = growth.constraints.min_mass_distance if min_distance is None else float(min_distance)
    if tether is not None and (kind != "uniform" or not 0.0 <= tether <= 1.0):
        raise GrowthError(
            f"random network: tether = {tether!r}: a probability in [0, 1], for the uniform "
            "family only (Delaunay's springs come from the triangulation)"
        )
    if mixture is not None and (fixed != "arm" or region is not None):
        raise GrowthError("random network: a mixture is on the arm, instead of a region")
    if fixed == "extremes":
        return _extremes_network(
            kind, growth, seed, 30 if n_masses is None else int(n_masses), n_springs, region, dmin
        )
    fixed_pos = np.concatenate([arm.input_positions(), arm.anchor_positions()]).reshape(-1, 2)
    n_fixed = len(fixed_pos)
    if like is not None:
        n_masses = like.n_masses if n_masses is None else n_masses
        n_springs = like.n_springs if n_springs is None else n_springs
    n_masses = n_fixed + 14 if n_masses is None else int(n_masses)
    if n_masses < n_fixed:
        raise GrowthError(
            f"random network: n_masses = {n_masses} is below the {n_fixed} inputs "
            "and anchors it must include"
        )
    n_free = n_masses - n_fixed
    if n_springs is not None and int(n_springs) < 0:
        raise GrowthError(f"random network: n_springs = {n_springs} must be >= 0")
    if n_springs is None:
        n_springs = -1 if kind == "delaunay" else round(2.25 * n_masses)
    n_springs = int(n_springs)
    if n_springs >= 0 and n_springs < n_free:
        raise GrowthError(
            f"random network: n_springs = {n_springs} cannot connect all "
            f"{n_free} free masses (needs at least {n_free})"
        )
    place_rng, spring_rng, param_rng = (
        seeds.generator(seed, f"baseline.{name}") for name in ("place", "springs", "params")
    )
    if region is None and like is not None and like.n_masses:
        lo, hi = like.positions.min(axis=0), like.positions.max(axis=0)
        region = BoxRegion(shape="box", min=tuple(lo - 1e-6), max=tuple(hi + 1e-6))
    reg: DiscRegion | BoxRegion | Mixture = region or growth.constraints.region_for(arm)
    if mixture is not None:
        reg = Mixture.of(arm, mixture)
    _check_size(n_masses, n_free, n_springs, reg, dmin)
    free_pos = _place(reg, fixed_pos, n_free, dmin, place_rng, growth.max_tries)
    pos = np.concatenate([fixed_pos, free_pos])
    is_fixed = np.arange(n_masses) < n_fixed
    if kind == "delaunay":
        edges = _delaunay(pos, is_fixed, n_springs, spring_rng)
    else:
        edges = _uniform(n_masses, n_fixed, n_springs, spring_rng, tether)
    sp = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    kinds = np.full(n_masses, FREE, dtype=np.int8)
    kinds[: len(arm.inputs)] = INPUT
    kinds[len(arm.inputs) : n_fixed] = ANCHOR
    meta = {
        "seed": None if isinstance(seed, np.random.SeedSequence) else int(seed),
        "generator": kind,
    }
    return pack_network(
        arm.geometry(),
        arm.inputs,
        pos,
        kinds,
        np.full(n_masses, growth.mass),
        sp,
        growth.springs.draw(param_rng, len(sp)),
        meta,
    )


def _extremes_network(
    kind: str,
    growth: GrowthSection,
    seed: int | np.random.SeedSequence,
    n: int,
    n_springs: int | None,
    region: DiscRegion | BoxRegion | None,
    dmin: float,
) -> Network:
    """Hauser et al.'s random network: no arm, the leftmost and rightmost masses anchored."""
    if n < 3:
        raise GrowthError(f"random network: fixed = 'extremes' needs at least 3 masses, got {n}")
    place_rng, spring_rng, param_rng = (
        seeds.generator(seed, f"baseline.{name}") for name in ("place", "springs", "params")
    )
    reg = region or HAUSER_SQUARE
    _check_size(n, n, max(int(n_springs or 0), 0), reg, dmin)
    pos = _place(reg, np.zeros((0, 2)), n, dmin, place_rng, growth.max_tries)
    is_fixed = np.zeros(n, dtype=bool)
    is_fixed[int(np.argmin(pos[:, 0]))] = True
    is_fixed[int(np.argmax(pos[:, 0]))] = True
    if n_springs is None:
        n_springs = -1 if kind == "delaunay" else round(2.25 * n)
    n_springs = int(n_springs)
    if 0 <= n_springs < n - 2:
        raise GrowthError(
            f"random network: n_springs = {n_springs} cannot connect all {n - 2} free masses "
            f"(needs at least {n - 2})"
        )
    if kind == "delaunay":
        edges = _delaunay(pos, is_fixed, n_springs, spring_rng)
    else:
        # the anchors first for the uniform builder, then back to placement order
        order = np.concatenate([np.flatnonzero(is_fixed), np.flatnonzero(~is_fixed)])
        raw = _uniform(n, 2, n_springs, spring_rng)
        edges = [
            (min(int(order[a]), int(order[b])), max(int(order[a]), int(order[b]))) for a, b in raw
        ]
    sp = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    kinds = np.where(is_fixed, ANCHOR, FREE).astype(np.int8)
    d = pos[sp[:, 1]] - pos[sp[:, 0]]
    meta = {
        "seed": None if isinstance(seed, np.random.SeedSequence) else int(seed),
        "generator": kind,
        "fixed": "extremes",
    }
    return Network(
        positions=pos,
        masses=np.full(n, growth.mass),
        kinds=kinds,
        springs=sp,
        rest_length=np.hypot(d[:, 0], d[:, 1]),
        arm=None,
        meta=meta,
        **growth.springs.draw(param_rng, len(sp)),
    )


#: the densest random sequential placement of discs (the jamming limit): free masses at
#: least d apart cover at most this share of the region with discs of diameter d
JAMMING = 0.547


def _check_size(
    n_masses: int,
    n_free: int,
    n_springs: int,
    region: DiscRegion | BoxRegion | Mixture,
    dmin: float,
) -> None:
    """Refuse, before placing anything, a random network above the limits of
    :mod:`lmorph.limits` or with more free masses than the region holds at ``dmin``."""
    from lmorph import limits
    from lmorph.errors import LmorphError

    try:
        limits.check_count(n_masses, limits.MAX_RANDOM_MASSES, "masses", "MAX_RANDOM_MASSES")
        limits.check_count(n_springs, limits.MAX_SPRINGS, "springs", "MAX_SPRINGS")
    except LmorphError as exc:
        raise GrowthError(f"random network: too large: {exc}") from None
    most = JAMMING * region.area / (math.pi * dmin * dmin / 4) if dmin > 0 else math.inf
    if n_free > most:
        raise GrowthError(
            f"random network: {n_free:,} free masses at least min_mass_distance {dmin:g} apart "
            f"do not fit in the region ({region.describe()}, area {region.area:.4g}): random "
            f"placement fits at most about {int(most):,}"
        )


def _delaunay(
    pos: np.ndarray, is_fixed: np.ndarray, n_springs: int, rng: np.random.Generator
) -> list[tuple[int, int]]:
    n = len(pos)
    if n < 3:
        raise GrowthError(f"random network: a Delaunay triangulation needs 3 masses, got {n}")
    edges = [e for e in _delaunay_edges(pos) if not (is_fixed[e[0]] and is_fixed[e[1]])]
    if n_springs < 0:
        return edges
    from lmorph import limits

    if n_springs > len(edges):
        # too few triangulation edges: add the shortest other pairs with a free end
        limits.check_count(
            n * (n - 1) // 2,
            limits.MAX_RANDOM_WORK,
            f"random network: n_springs = {n_springs} is more than the {len(edges)} Delaunay "
            f"edges, and the search for more looks at every pair of the {n} masses: pairs",
            "MAX_RANDOM_WORK",
        )
        have = set(edges)
        extra = [
            (a, b)
            for a in range(n)
            for b in range(a + 1, n)
            if (a, b) not in have and not (is_fixed[a] and is_fixed[b])
        ]
        if n_springs > len(edges) + len(extra):
            raise GrowthError(
                f"random network: n_springs = {n_springs} exceeds the "
                f"{len(edges) + len(extra)} pairs of {n} masses with a free end"
            )
        ln = np.array([np.hypot(*(pos[b] - pos[a])) for a, b in extra])
        add = [extra[i] for i in np.argsort(ln, kind="stable")[: n_springs - len(edges)]]
        return edges + add
    # remove random edges whose removal keeps every free mass attached
    limits.check_count(
        (len(edges) - n_springs) * len(edges),
        limits.MAX_RANDOM_WORK,
        f"random network: n_springs = {n_springs}, {len(edges) - n_springs} of the "
        f"{len(edges)} Delaunay edges to remove, each a connectivity check of every edge: "
        "edges looked at",
        "MAX_RANDOM_WORK",
    )
    order = list(rng.permutation(len(edges)))
    keep = list(edges)
    for idx in order:
        if len(keep) == n_springs:
            break
        e = edges[idx]
        trial = [x for x in keep if x != e]
        if _connected_to_fixed(n, is_fixed, trial):
            keep = trial
    if len(keep) != n_springs:
        raise GrowthError(
            f"random network: cannot remove Delaunay edges down to n_springs = "
            f"{n_springs} and keep every free mass attached"
        )
    return keep


def _uniform(
    n: int,
    n_fixed: int,
    n_springs: int,
    rng: np.random.Generator,
    tether: float | None = None,
) -> list[tuple[int, int]]:
    n_free = n - n_fixed
    possible = n_free * (n_free - 1) // 2 + n_free * n_fixed
    if n_springs > possible:
        raise GrowthError(
            f"random network: n_springs = {n_springs} exceeds the {possible} "
            f"pairs of {n} masses that have a free end"
        )
    if n_fixed == 0 and n_free:
        raise GrowthError("random network: needs at least one input or anchor")
    if tether is not None:
        return _tethered(n, n_fixed, n_springs, rng, tether)
    attached = list(range(n_fixed))
    edges: list[tuple[int, int]] = []
    pairs: set[tuple[int, int]] = set()
    for i in rng.permutation(np.arange(n_fixed, n)):
        j = attached[int(rng.integers(len(attached)))]
        e = (min(int(i), j), max(int(i), j))
        edges.append(e)
        pairs.add(e)
        attached.append(int(i))
    while len(edges) < n_springs:
        a, b = (int(x) for x in rng.integers(n, size=2))
        if a == b or (a < n_fixed and b < n_fixed):
            continue
        e = (min(a, b), max(a, b))
        if e in pairs:
            continue
        pairs.add(e)
        edges.append(e)
    return edges


def _tethered(
    n: int, n_fixed: int, n_springs: int, rng: np.random.Generator, p: float
) -> list[tuple[int, int]]:
    """The uniform family's springs with tether probability ``p`` (module docstring)."""
    n_free = n - n_fixed
    left = {True: n_free * n_fixed, False: n_free * (n_free - 1) // 2}  # pairs of each kind
    edges: list[tuple[int, int]] = []
    pairs: set[tuple[int, int]] = set()

    def add(e: tuple[int, int], kind: bool) -> None:
        edges.append(e)
        pairs.add(e)
        left[kind] -= 1

    attached: list[int] = []
    for i in (int(x) for x in rng.permutation(np.arange(n_fixed, n))):
        is_tether = bool(rng.random() < p) or not attached
        j = int(rng.integers(n_fixed)) if is_tether else attached[int(rng.integers(len(attached)))]
        add((min(i, j), max(i, j)), is_tether)
        attached.append(i)
    while len(edges) < n_springs:
        is_tether = bool(rng.random() < p)
        if not left[is_tether]:
            is_tether = not is_tether
        while True:
            a = n_fixed + int(rng.integers(n_free))
            b = int(rng.integers(n_fixed)) if is_tether else n_fixed + int(rng.integers(n_free))
            e = (min(a, b), max(a, b))
            if a != b and e not in pairs:
                break
        add(e, is_tether)
    return edges
