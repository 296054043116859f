"""The random generators' own parameters as a genome (the baseline that a grammar must beat).

A :class:`GeneratorGenome` is a random family (Delaunay or uniform) with its spring-parameter
ranges (inside :data:`lmorph.evolve.genome.HAUSER_BOUNDS`) and the box its free masses go into.
Its networks are size-matched to the base experiment's grown network (the paper's 19 masses and
43 springs by default), exactly like a study's random families; :meth:`random_section` is the
study file's ``[random]`` table that makes them. Tuning these numbers with the same budget as a
grammar search tells whether a grammar's win is the grammar's, or only longer springs and a
better-placed cloud of masses.

**The mixture generator** (``evolve.generator = "mixture"``, the rich random generator of issue
27) tunes what the evolved bodies use: its free masses go into a mixture of discs, one around
each arm point (:data:`POINTS`: the shoulder, the elbow, the forearm's tip and every input),
each with its weight, offset and radius; a tether probability (springs from a free mass to an
input or anchor; the uniform family); and the spring ranges. :class:`GeneratorSpace` maps
either kind to CMA-ES's unit box and back.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from lmorph.baselines import MixtureComponent
from lmorph.evolve.genome import HAUSER_BOUNDS, SPRING_FIELDS
from lmorph.growth.config import BoxRegion, SpringRanges
from lmorph.study.evaluate import RandomFamily, RandomSection

#: Bounds of the free masses' box: the default growth region (a disc of radius 25 around the
#: shoulder at (0, 1)) as a box.
REGION_BOUNDS = ((-25.0, -24.0), (25.0, 26.0))
#: The mixture generator's arm points besides the inputs (``input:K``, one per input).
POINTS: tuple[str, ...] = ("shoulder", "elbow", "tip")
#: Bounds of a mixture component's offset (each coordinate) and radius, length units.
OFFSET_BOUND = 6.0
RADIUS_BOUNDS = (0.5, 12.0)
#: A component of the mixture: (at, dx, dy, radius, weight).
Component = tuple[str, float, float, float, float]


@dataclass(frozen=True)
class GeneratorGenome:
    """A random family, its spring ranges and the box of its free masses.

    Attributes:
        family: ``"delaunay"`` or ``"uniform"``.
        springs: k1, k3, d1, d3 -> (lo, hi).
        region: (xmin, ymin, xmax, ymax), or None for the grown network's bounding box.
        mixture: the mixture generator's discs (at, dx, dy, radius, weight) instead of the
            region, or None.
        tether: the tether probability (uniform family), or None for the family's own rule.
    """

    family: RandomFamily
    springs: tuple[tuple[str, tuple[float, float]], ...]
    region: tuple[float, float, float, float] | None = None
    mixture: tuple[Component, ...] | None = None
    tether: float | None = None
    _key: str = field(default="", compare=False, repr=False)

    def random_section(self) -> RandomSection:
        """The study's ``[random]`` table of this generator."""
        region = None
        if self.region is not None:
            x0, y0, x1, y1 = self.region
            region = BoxRegion(shape="box", min=(x0, y0), max=(x1, y1))
        mixture = None
        if self.mixture is not None:
            mixture = tuple(
                MixtureComponent(at=at, offset=(dx, dy), radius=r, weight=w)
                for at, dx, dy, r, w in self.mixture
            )
        return RandomSection(
            region=region,
            springs=SpringRanges(**{k: v for k, v in self.springs}),
            mixture=mixture,
            tether=self.tether,
        )

    def tables(self, max_symbols: int = 0) -> dict[str, Any]:
        """No experiment tables change (the random family is made from ``[random]``)."""
        return {}

    def text(self) -> str:
        import tomli_w

        return tomli_w.dumps(
            {
                "study": {"families": ["grown", self.family]},
                "random": self.random_section().model_dump(mode="json", exclude_none=True),
            }
        )

    @property
    def key(self) -> str:
        if not self._key:
            digest = hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode())
            object.__setattr__(self, "_key", digest.hexdigest()[:12])
        return self._key

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "family": self.family,
            "springs": {k: list(v) for k, v in self.springs},
            "region": None if self.region is None else list(self.region),
        }
        # only when set: the keys (hashes) of box generators stay what they were
        if self.mixture is not None:
            out["mixture"] = [list(c) for c in self.mixture]
        if self.tether is not None:
            out["tether"] = self.tether
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> GeneratorGenome:
        region = data.get("region")
        mixture = data.get("mixture")
        tether = data.get("tether")
        return cls(
            family=cast(RandomFamily, str(data["family"])),  # as to_json wrote it
            springs=tuple((k, (float(v[0]), float(v[1]))) for k, v in data["springs"].items()),
            region=None if region is None else tuple(float(v) for v in region),  # type: ignore[arg-type]
            mixture=None
            if mixture is None
            else tuple((str(c[0]), *(float(v) for v in c[1:])) for c in mixture),  # type: ignore[misc]
            tether=None if tether is None else float(tether),
        )


def generator_from_random(family: RandomFamily, table: Mapping[str, Any]) -> GeneratorGenome:
    """The generator of a study's ``[random]`` table (what ``best/genome.toml`` of a generator
    run holds): its spring ranges and box region; ranges it leaves out are the paper's."""
    section = RandomSection.model_validate(dict(table))
    springs = section.springs if section.springs is not None else SpringRanges()
    region = None
    if section.region is not None:
        if not isinstance(section.region, BoxRegion):
            raise ValueError("the region of a generator genome is a box")
        (x0, y0), (x1, y1) = section.region.min, section.region.max
        region = (float(x0), float(y0), float(x1), float(y1))
    mixture = None
    if section.mixture is not None:
        mixture = tuple(
            (c.at, float(c.offset[0]), float(c.offset[1]), float(c.radius), float(c.weight))
            for c in section.mixture
        )
    return GeneratorGenome(
        family=family,
        springs=tuple((k, tuple(float(v) for v in getattr(springs, k))) for k in SPRING_FIELDS),  # type: ignore[misc]
        region=region,
        mixture=mixture,
        tether=section.tether,
    )


def default_generator(
    family: RandomFamily, springs: Mapping[str, Sequence[float]]
) -> GeneratorGenome:
    """The generator as a study makes it: the experiment's spring ranges, no region (the grown
    network's bounding box)."""
    return GeneratorGenome(
        family=family,
        springs=tuple((k, (float(springs[k][0]), float(springs[k][1]))) for k in SPRING_FIELDS),
    )


def generator_vector(
    g: GeneratorGenome, template_box: tuple[float, float, float, float]
) -> np.ndarray:
    """The 12 genes in [0, 1]: log10 spring range ends (8), then the box (4; the grown
    network's bounding box ``template_box`` when ``g.region`` is None)."""
    x = _spring_genes(dict(g.springs))
    (bx0, by0), (bx1, by1) = REGION_BOUNDS
    x0, y0, x1, y1 = g.region if g.region is not None else template_box
    x += [(x0 - bx0) / (bx1 - bx0), (y0 - by0) / (by1 - by0)]
    x += [(x1 - bx0) / (bx1 - bx0), (y1 - by0) / (by1 - by0)]
    return np.clip(np.array(x), 0.0, 1.0)


def generator_from_vector(family: RandomFamily, x: ArrayLike) -> GeneratorGenome:
    """The genome of 12 genes in [0, 1] (clipped; ends sorted; the box at least 1 unit wide)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    springs = _springs_of(x)
    (bx0, by0), (bx1, by1) = REGION_BOUNDS
    xs = sorted(bx0 + x[[8, 10]] * (bx1 - bx0))
    ys = sorted(by0 + x[[9, 11]] * (by1 - by0))
    if xs[1] - xs[0] < 1.0:
        xs[1] = min(xs[0] + 1.0, bx1)
        xs[0] = xs[1] - 1.0
    if ys[1] - ys[0] < 1.0:
        ys[1] = min(ys[0] + 1.0, by1)
        ys[0] = ys[1] - 1.0
    region = tuple(round(float(v), 4) for v in (xs[0], ys[0], xs[1], ys[1]))
    return GeneratorGenome(family=family, springs=springs, region=region)  # type: ignore[arg-type]


def mixture_points(inputs: int) -> tuple[str, ...]:
    """The arm points of the mixture generator on an arm with ``inputs`` inputs."""
    return POINTS + tuple(f"input:{k}" for k in range(inputs))


def _spring_genes(springs: Mapping[str, Sequence[float]]) -> list[float]:
    x = []
    for name in SPRING_FIELDS:
        lo, hi = (math.log10(v) for v in HAUSER_BOUNDS[name])
        for v in springs[name]:
            x.append((math.log10(v) - lo) / (hi - lo))
    return x


def _springs_of(x: np.ndarray) -> tuple[tuple[str, tuple[float, float]], ...]:
    springs = []
    for j, name in enumerate(SPRING_FIELDS):
        lo, hi = (math.log10(v) for v in HAUSER_BOUNDS[name])
        a, b = sorted(lo + x[2 * j : 2 * j + 2] * (hi - lo))
        springs.append((name, (round(float(10**a), 5), round(float(10**b), 5))))
    return tuple(springs)


def mixture_vector(g: GeneratorGenome, points: Sequence[str]) -> np.ndarray:
    """The mixture generator's 9 + 4·len(points) genes in [0, 1]: log10 spring range ends (8),
    the tether probability, then per point its weight, offset (dx, dy, over ±:data:`OFFSET_BOUND`)
    and radius (log10 over :data:`RADIUS_BOUNDS`). A point ``g`` has no component for gets
    weight 0 (and a centred disc of the bounds' geometric-mean radius)."""
    x = _spring_genes(dict(g.springs))
    x.append(0.5 if g.tether is None else g.tether)
    comps = {c[0]: c for c in (g.mixture or ())}
    rlo, rhi = (math.log10(v) for v in RADIUS_BOUNDS)
    for at in points:
        _, dx, dy, r, w = comps.get(at, (at, 0.0, 0.0, 10 ** ((rlo + rhi) / 2), 0.0))
        x += [w, (dx + OFFSET_BOUND) / (2 * OFFSET_BOUND), (dy + OFFSET_BOUND) / (2 * OFFSET_BOUND)]
        x.append((math.log10(r) - rlo) / (rhi - rlo))
    return np.clip(np.array(x), 0.0, 1.0)


def mixture_from_vector(
    family: RandomFamily, x: ArrayLike, points: Sequence[str]
) -> GeneratorGenome:
    """The mixture generator of :func:`mixture_vector`'s genes (clipped to [0, 1]; every point's
    component kept, weight 0 included, so that the genome maps back to the same genes; all
    weights 0 read as equal weights)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    if x.size != 9 + 4 * len(points):
        raise ValueError(
            f"a mixture generator over {len(points)} points has "
            f"{9 + 4 * len(points)} genes, got {x.size}"
        )
    rlo, rhi = (math.log10(v) for v in RADIUS_BOUNDS)
    comps = []
    weights = x[9::4]
    for k, at in enumerate(points):
        w, gx, gy, gr = x[9 + 4 * k : 13 + 4 * k]
        comps.append(
            (
                at,
                round(float(-OFFSET_BOUND + 2 * OFFSET_BOUND * gx), 4),
                round(float(-OFFSET_BOUND + 2 * OFFSET_BOUND * gy), 4),
                round(float(10 ** (rlo + gr * (rhi - rlo))), 4),
                round(float(w if weights.sum() > 0 else 1.0), 4),
            )
        )
    return GeneratorGenome(
        family=family,
        springs=_springs_of(x),
        mixture=tuple(comps),
        tether=round(float(x[8]), 4) if family == "uniform" else None,
    )


@dataclass(frozen=True)
class GeneratorSpace:
    """A generator kind's unit box for CMA-ES and random search.

    Attributes:
        family: the random family; kind: ``"box"`` (:func:`generator_vector`, 12 genes) or
            ``"mixture"`` (:func:`mixture_vector`); points: the mixture's arm points;
        template_box: the grown network's bounding box (the box kind's default region).
    """

    family: RandomFamily
    kind: str = "box"
    points: tuple[str, ...] = ()
    template_box: tuple[float, float, float, float] = (-1.0, 0.0, 1.0, 2.0)

    @property
    def size(self) -> int:
        """The number of genes."""
        return 12 if self.kind == "box" else 9 + 4 * len(self.points)

    def vector(self, g: GeneratorGenome) -> np.ndarray:
        """``g``'s genes, shape (size,)."""
        if self.kind == "box":
            return generator_vector(g, self.template_box)
        return mixture_vector(g, self.points)

    def genome(self, x: ArrayLike) -> GeneratorGenome:
        """The generator of genes ``x`` (shape (size,))."""
        if self.kind == "box":
            return generator_from_vector(self.family, x)
        return mixture_from_vector(self.family, x, self.points)

    def base(self, springs: Mapping[str, Sequence[float]]) -> GeneratorGenome:
        """Where CMA-ES starts without ``evolve.structure``: the study's default generator
        (box), or the mixture of every point at weight 0.5, centred, with the radius of the
        bounds' geometric mean and tether probability 0.5 (the unit box's middle)."""
        g = default_generator(self.family, springs)
        if self.kind == "box":
            return g
        x = self.vector(g)
        x[8] = 0.5
        x[9:] = 0.5
        return self.genome(x)
