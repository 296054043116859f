"""The Network value: masses and nonlinear damped springs, attached to an arm and the world.

A network is a struct of arrays (n masses, s springs):

- ``positions`` (n, 2): positions at creation, length units; ``velocities`` (n, 2) initial ones.
- ``masses`` (n,): mass of each node (default 1).
- ``kinds`` (n,) int8: :data:`FREE` (moves under the spring forces), :data:`INPUT` (rigidly attached
  to an arm segment) or :data:`ANCHOR` (fixed in the world).
- ``segment`` (n,) int64, ``at`` (n,), ``offset`` (n,): the attachment of input masses (segment
  index 0/1, fraction along it, perpendicular offset in length units; see :mod:`lmorph.arm`);
  -1, 0, 0 for other kinds.
- ``springs`` (s, 2) int64: the two mass indices of each spring; ``rest_length``, ``k1``, ``k3``,
  ``d1``, ``d3`` (s,): the spring law ``F = k3·Δ³ + k1·Δ + d3·v³ + d1·v`` along the spring.
- ``ids`` (n,): the mass ids of the JSON file (by default 0..n-1); spring ends are indices.
- ``arm``: the :class:`~lmorph.arm.ArmGeometry`, or None when no mass is an input.
- ``meta``: free-form provenance (seed, generator, skipped counts, ...).

The JSON format ``lmorph.network`` version 1 is a public contract, see ``docs/network-format.md``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from lmorph.arm import ArmGeometry, attachment_points
from lmorph.errors import GrowthError, LmorphError
from lmorph.io.validation import format_validation_error
from lmorph.limits import MAX_MASSES, MAX_SPRINGS, check_count

FREE, INPUT, ANCHOR = 0, 1, 2
KIND_NAMES: tuple[str, str, str] = ("free", "input", "anchor")
FORMAT_NAME = "lmorph.network"
FORMAT_VERSION = 1
SPRING_FIELDS: tuple[str, ...] = ("rest_length", "k1", "k3", "d1", "d3")


def _check_size(masses: int, springs: int) -> None:
    """Refuse networks above :data:`lmorph.limits.MAX_MASSES` / ``MAX_SPRINGS``."""
    try:
        check_count(masses, MAX_MASSES, "masses", "MAX_MASSES")
        check_count(springs, MAX_SPRINGS, "springs", "MAX_SPRINGS")
    except LmorphError as exc:
        raise GrowthError(f"the network is too large: {exc}") from None


def _ro(a: Any, dtype: Any, shape: tuple | None = None) -> NDArray:
    arr = np.array(a, dtype=dtype, copy=True)
    if shape is not None:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


def _is_toml(text: str) -> bool:
    """Whether ``text`` (not JSON) is a TOML table with keys: a grammar or experiment file
    given where a network file belongs (small files only: this is the error path)."""
    import tomllib

    from lmorph import limits

    if len(text) > limits.MAX_TEXT_FILE_BYTES:
        return False
    try:
        return bool(tomllib.loads(text))
    except (tomllib.TOMLDecodeError, RecursionError):
        return False


@dataclass(frozen=True, eq=False)
class Network:
    """An immutable mass-spring network; see the module docstring for the fields and shapes."""

    positions: NDArray[np.float64]
    masses: NDArray[np.float64]
    kinds: NDArray[np.int8]
    springs: NDArray[np.int64]
    rest_length: NDArray[np.float64]
    k1: NDArray[np.float64]
    k3: NDArray[np.float64]
    d1: NDArray[np.float64]
    d3: NDArray[np.float64]
    if TYPE_CHECKING:
        # None asks for the default; __post_init__ fills it in, so a Network always has them
        segment: NDArray[np.int64]
        at: NDArray[np.float64]
        offset: NDArray[np.float64]
        velocities: NDArray[np.float64]
        ids: NDArray[np.int64]
    else:
        segment: NDArray[np.int64] | None = None
        at: NDArray[np.float64] | None = None
        offset: NDArray[np.float64] | None = None
        velocities: NDArray[np.float64] | None = None
        ids: NDArray[np.int64] | None = None
    arm: ArmGeometry | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    if TYPE_CHECKING:
        # the constructor takes anything numpy turns into the arrays (lists from from_json)
        def __init__(
            self,
            positions: ArrayLike,
            masses: ArrayLike,
            kinds: ArrayLike,
            springs: ArrayLike,
            rest_length: ArrayLike,
            k1: ArrayLike,
            k3: ArrayLike,
            d1: ArrayLike,
            d3: ArrayLike,
            segment: ArrayLike | None = None,
            at: ArrayLike | None = None,
            offset: ArrayLike | None = None,
            velocities: ArrayLike | None = None,
            ids: ArrayLike | None = None,
            arm: ArmGeometry | None = None,
            meta: Mapping[str, Any] = ...,
        ) -> None: ...

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise GrowthError(f"network positions must have shape (n, 2), got {pos.shape}")
        n = pos.shape[0]
        sp = np.asarray(self.springs, dtype=np.int64).reshape(-1, 2)
        s = sp.shape[0]
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("positions", _ro(pos, np.float64))
        set_("springs", _ro(sp, np.int64))
        set_("masses", _ro(self.masses, np.float64, (n,)))
        set_("kinds", _ro(self.kinds, np.int8, (n,)))
        zeros = np.zeros(n)
        seg = np.full(n, -1) if self.segment is None else self.segment
        set_("segment", _ro(seg, np.int64, (n,)))
        set_("at", _ro(zeros if self.at is None else self.at, np.float64, (n,)))
        set_("offset", _ro(zeros if self.offset is None else self.offset, np.float64, (n,)))
        vel = np.zeros((n, 2)) if self.velocities is None else self.velocities
        set_("velocities", _ro(vel, np.float64, (n, 2)))
        set_("ids", _ro(np.arange(n) if self.ids is None else self.ids, np.int64, (n,)))
        for name in SPRING_FIELDS:
            set_(name, _ro(getattr(self, name), np.float64, (s,)))
        set_("meta", dict(self.meta))
        self._check()

    def _check(self) -> None:
        """The structural checks every network passes, however it was made (messages name
        masses and springs by their index, as ``masses[i]`` and ``springs[j]`` of the file)."""
        n = self.n_masses
        if not np.all(np.isfinite(self.positions)) or not np.all(np.isfinite(self.velocities)):
            raise GrowthError("network positions and velocities must be finite")
        if np.any(~np.isfinite(self.masses) | (self.masses <= 0)):
            raise GrowthError("network masses must be finite and > 0")
        if np.any((self.kinds < 0) | (self.kinds > 2)):
            raise GrowthError("network kinds must be 0 (free), 1 (input) or 2 (anchor)")
        if len(np.unique(self.ids)) != n:
            raise GrowthError("network mass ids must be unique")
        _check_size(n, self.n_springs)
        self._check_coincident()
        if self.n_springs:
            if np.any((self.springs < 0) | (self.springs >= n)):
                raise GrowthError("a spring refers to a mass index out of range")
            if np.any(self.springs[:, 0] == self.springs[:, 1]):
                raise GrowthError("a spring joins a mass to itself")
            self._check_duplicate_springs()
        for name in SPRING_FIELDS:
            v = getattr(self, name)
            if np.any(~np.isfinite(v) | (v < 0)):
                raise GrowthError(f"spring {name} values must be finite and >= 0")
        if np.any(self.rest_length <= 0):
            raise GrowthError("spring rest lengths must be > 0 (two masses at the same place?)")
        with np.errstate(over="ignore", invalid="ignore"):
            overflow = self.n_springs and not np.all(np.isfinite(self.lengths()))
        if overflow:
            raise GrowthError("spring lengths overflow at the given positions (too large)")
        inp = self.kinds == INPUT
        if np.any(inp):
            self._check_inputs(inp)

    def _check_coincident(self) -> None:
        if self.n_masses < 2:
            return
        order = np.lexsort((self.positions[:, 1], self.positions[:, 0]))
        p = self.positions[order]
        same = np.flatnonzero(np.all(p[1:] == p[:-1], axis=1))
        if same.size:
            i, j = sorted((int(order[same[0]]), int(order[same[0] + 1])))
            x, y = self.positions[i]
            raise GrowthError(
                f"masses[{i}] (id {int(self.ids[i])}) and masses[{j}] (id {int(self.ids[j])}) "
                f"are at the same position ({x:.6g}, {y:.6g}): coincident masses"
            )

    def _check_duplicate_springs(self) -> None:
        pairs = np.sort(self.springs, axis=1)
        order = np.lexsort((pairs[:, 1], pairs[:, 0]))
        p = pairs[order]
        dup = np.flatnonzero(np.all(p[1:] == p[:-1], axis=1))
        if dup.size:
            j, k = sorted((int(order[dup[0]]), int(order[dup[0] + 1])))
            a, b = (int(self.ids[v]) for v in self.springs[k])
            raise GrowthError(
                f"springs[{k}] joins masses {a} and {b} like springs[{j}]: duplicate spring"
            )

    def _check_inputs(self, inp: NDArray[np.bool_]) -> None:
        if self.arm is None:
            raise GrowthError("the network has input masses but no arm")
        for i in np.flatnonzero(inp):
            if self.segment[i] not in (0, 1):
                raise GrowthError(f"masses[{i}].segment: input masses hang on segment 0 or 1")
            if not (math.isfinite(self.at[i]) and math.isfinite(self.offset[i])):
                raise GrowthError(f"masses[{i}]: input attachments must be finite")
            if not 0.0 <= self.at[i] <= 1.0:
                raise GrowthError(
                    f"masses[{i}].at: {self.at[i]:g} is off its segment (0 <= at <= 1)"
                )
        want = self.input_positions()
        have = self.positions[inp]
        tol = 1e-6 * (1.0 + max(self.arm.segments))
        off = np.flatnonzero(np.hypot(*(have - want).T) > tol)
        if off.size:
            k = int(off[0])
            bad = int(np.flatnonzero(inp)[k])
            raise GrowthError(
                f"masses[{bad}]: the input is at ({have[k, 0]:.6g}, {have[k, 1]:.6g}) but its "
                f"attachment (segment {int(self.segment[bad])}, at {self.at[bad]:g}, offset "
                f"{self.offset[bad]:g}) puts it at ({want[k, 0]:.6g}, {want[k, 1]:.6g})"
            )

    # ----------------------------------------------------------------- views
    @property
    def n_masses(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_springs(self) -> int:
        return int(self.springs.shape[0])

    def count(self, kind: int) -> int:
        """Number of masses of one kind (:data:`FREE`, :data:`INPUT`, :data:`ANCHOR`)."""
        return int(np.count_nonzero(self.kinds == kind))

    def indices(self, kind: int) -> NDArray[np.int64]:
        """Indices of the masses of one kind, ascending."""
        return np.flatnonzero(self.kinds == kind)

    def lengths(self, positions: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Spring lengths (s,) for positions (n, 2) (default: the positions at creation)."""
        p = self.positions if positions is None else np.asarray(positions)
        d = p[self.springs[:, 1]] - p[self.springs[:, 0]]
        return np.hypot(d[:, 0], d[:, 1])

    def degrees(self) -> NDArray[np.int64]:
        """Number of springs at each mass, shape (n,)."""
        return np.bincount(self.springs.ravel(), minlength=self.n_masses).astype(np.int64)

    def input_positions(self, angles: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Positions (k, 2) of the input masses for arm angles (default: the arm's initial ones)."""
        idx = self.indices(INPUT)
        if self.arm is None or idx.size == 0:
            return np.zeros((0, 2))
        q = self.arm.angles if angles is None else angles
        return attachment_points(self.arm, q, self.segment[idx], self.at[idx], self.offset[idx])

    def replace(self, **changes: Any) -> Network:
        """A copy with some fields replaced (validated again)."""
        fields = {name: getattr(self, name) for name in self.__dataclass_fields__}
        fields.update(changes)
        return Network(**fields)

    # ------------------------------------------------------------------ JSON
    def to_json(self) -> dict[str, Any]:
        """The ``lmorph.network`` version 1 JSON object."""
        masses = []
        for i in range(self.n_masses):
            m: dict[str, Any] = {
                "id": int(self.ids[i]),
                "x": float(self.positions[i, 0]),
                "y": float(self.positions[i, 1]),
                "m": float(self.masses[i]),
                "kind": KIND_NAMES[int(self.kinds[i])],
            }
            if self.kinds[i] == INPUT:
                m["segment"] = int(self.segment[i])
                m["at"] = float(self.at[i])
                m["offset"] = float(self.offset[i])
            if self.velocities[i, 0] != 0.0 or self.velocities[i, 1] != 0.0:
                m["vx"] = float(self.velocities[i, 0])
                m["vy"] = float(self.velocities[i, 1])
            masses.append(m)
        springs = [
            {
                "a": int(self.ids[self.springs[j, 0]]),
                "b": int(self.ids[self.springs[j, 1]]),
                **{name: float(getattr(self, name)[j]) for name in SPRING_FIELDS},
            }
            for j in range(self.n_springs)
        ]
        out: dict[str, Any] = {"format": FORMAT_NAME, "version": FORMAT_VERSION}
        if self.arm is not None:
            out["arm"] = self.arm.to_json()
        out["masses"] = masses
        out["springs"] = springs
        out["meta"] = _jsonable(self.meta)
        return out

    @classmethod
    def from_json(cls, data: Any, source: str = "<network>") -> Network:
        """Validate a ``lmorph.network`` JSON object; errors name ``source`` and the key.

        Besides the schema (types are strict: ``"k1": "5"`` is refused), a network must have
        masses, no two of them at the same place, no spring twice, and every input on its
        segment (``0 <= at <= 1``) where its attachment puts it.
        """
        if not isinstance(data, dict):
            raise GrowthError(
                f"{source}: not a network: the file holds a JSON {_json_kind(data)}, not an object"
            )
        springs = data.get("springs")
        if isinstance(data.get("masses"), list) and isinstance(springs, list | None):
            _check_size(len(data["masses"]), len(springs or ()))
        try:
            doc = _NetworkDoc.model_validate(data)
        except ValidationError as exc:
            raise GrowthError(format_validation_error(exc, source)) from None
        if not doc.masses:
            raise GrowthError(f"{source}: masses: the network has no masses (an empty network)")
        index = {}
        for i, m in enumerate(doc.masses):
            if m.id in index:
                raise GrowthError(f"{source}: masses[{i}].id: duplicate id {m.id}")
            index[m.id] = i
        arm = None
        if doc.arm is not None:
            arm = ArmGeometry(
                _pair(doc.arm.segments), _pair(doc.arm.shoulder), _pair(doc.arm.angles_deg)
            )
        kinds, seg, at, off = [], [], [], []
        for i, m in enumerate(doc.masses):
            kinds.append(KIND_NAMES.index(m.kind))
            if m.kind == "input":
                if arm is None:
                    raise GrowthError(f"{source}: masses[{i}]: an input mass needs an 'arm'")
                if m.segment is None or m.at is None:
                    raise GrowthError(f"{source}: masses[{i}]: an input needs 'segment' and 'at'")
                seg.append(m.segment)
                at.append(m.at)
                off.append(m.offset or 0.0)
            else:
                for key in ("segment", "at", "offset"):
                    if getattr(m, key) is not None:
                        raise GrowthError(f"{source}: masses[{i}].{key}: only input masses have it")
                seg.append(-1)
                at.append(0.0)
                off.append(0.0)
        pairs = []
        for j, s in enumerate(doc.springs):
            for end in ("a", "b"):
                ref = getattr(s, end)
                if ref not in index:
                    raise GrowthError(f"{source}: springs[{j}].{end}: no mass has id {ref}")
            if s.a == s.b:
                raise GrowthError(f"{source}: springs[{j}]: joins mass {s.a} to itself")
            pairs.append((index[s.a], index[s.b]))
        try:
            return cls(
                positions=[(m.x, m.y) for m in doc.masses] or np.zeros((0, 2)),
                velocities=[(m.vx, m.vy) for m in doc.masses] or np.zeros((0, 2)),
                masses=[m.m for m in doc.masses],
                kinds=kinds,
                segment=seg,
                at=at,
                offset=off,
                ids=[m.id for m in doc.masses],
                springs=pairs or np.zeros((0, 2), dtype=np.int64),
                **{name: [getattr(s, name) for s in doc.springs] for name in SPRING_FIELDS},
                arm=arm,
                meta=doc.meta,
            )
        except GrowthError as exc:
            raise GrowthError(f"{source}: {exc}") from None

    def save(self, path: str | Path) -> None:
        """Write the JSON file atomically (a temporary name, then a rename).

        Raises:
            OutputError: the file cannot be written (naming the path).
        """
        from lmorph.io.fileio import write_atomic

        write_atomic(path, json.dumps(self.to_json(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Network:
        """Read and validate a network JSON file; errors name the file and the key."""
        from lmorph.io.fileio import read_text

        p = Path(path)
        text = read_text(p, "network file", GrowthError, limit="MAX_NETWORK_FILE_BYTES")
        try:
            data = json.loads(text)
        except RecursionError:
            raise GrowthError(f"{p}: invalid network JSON: nested too deeply") from None
        except ValueError as exc:  # JSONDecodeError, or an integer of thousands of digits
            hint = " (it is a TOML file, not a network file: lmorph grow makes one)"
            raise GrowthError(f"{p}: invalid JSON: {exc}{hint if _is_toml(text) else ''}") from None
        return cls.from_json(data, source=str(p))

    # -------------------------------------------------------------- analysis
    def to_networkx(self) -> Any:
        """A ``networkx.Graph``: nodes are mass indices with ``x, y, m, kind, id`` attributes,
        edges carry the spring fields and ``index`` (row in :attr:`springs`).

        Two springs between the same pair of masses make a ``MultiGraph`` instead.
        """
        import networkx as nx

        pairs = {tuple(sorted(map(int, p))) for p in self.springs}
        g = nx.Graph() if len(pairs) == self.n_springs else nx.MultiGraph()
        for i in range(self.n_masses):
            g.add_node(
                i,
                x=float(self.positions[i, 0]),
                y=float(self.positions[i, 1]),
                m=float(self.masses[i]),
                kind=KIND_NAMES[int(self.kinds[i])],
                id=int(self.ids[i]),
            )
        for j, (a, b) in enumerate(self.springs):
            g.add_edge(
                int(a),
                int(b),
                index=j,
                **{name: float(getattr(self, name)[j]) for name in SPRING_FIELDS},
            )
        return g


_Finite = Annotated[float, Field(allow_inf_nan=False)]


_DOC = ConfigDict(extra="forbid", strict=True)
_MAX_ID = 2**63 - 1  # ids are stored as int64


class _ArmDoc(BaseModel):
    model_config = _DOC
    segments: list[_Finite] = Field(min_length=2, max_length=2)
    shoulder: list[_Finite] = Field(default=[0.0, 0.0], min_length=2, max_length=2)
    angles_deg: list[_Finite] = Field(default=[90.0, 0.0], min_length=2, max_length=2)

    @field_validator("segments")
    @classmethod
    def _positive(cls, v: list[float]) -> list[float]:
        if not all(x > 0 for x in v):
            raise ValueError("segment lengths must be > 0")
        return v


def reachable(n: int, edges: ArrayLike, sources: ArrayLike) -> NDArray[np.bool_]:
    """The nodes of 0..n-1 that a path over ``edges`` ((k, 2) node pairs, undirected) joins to
    a node of ``sources`` (a boolean mask, shape (n,)), the sources included: shape (n,)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return np.isin(labels, labels[np.asarray(sources, dtype=bool)])


class _MassDoc(BaseModel):
    model_config = _DOC
    id: int = Field(ge=0, le=_MAX_ID)
    x: float = Field(allow_inf_nan=False)
    y: float = Field(allow_inf_nan=False)
    m: float = Field(default=1.0, gt=0, allow_inf_nan=False)
    kind: Literal["free", "input", "anchor"]
    segment: int | None = Field(default=None, ge=0, le=1)
    at: float | None = Field(default=None, ge=0, le=1, allow_inf_nan=False)
    offset: float | None = Field(default=None, allow_inf_nan=False)
    vx: float = Field(default=0.0, allow_inf_nan=False)
    vy: float = Field(default=0.0, allow_inf_nan=False)


class _SpringDoc(BaseModel):
    model_config = _DOC
    a: int = Field(ge=0, le=_MAX_ID)
    b: int = Field(ge=0, le=_MAX_ID)
    rest_length: float = Field(gt=0, allow_inf_nan=False)
    k1: float = Field(ge=0, allow_inf_nan=False)
    k3: float = Field(ge=0, allow_inf_nan=False)
    d1: float = Field(ge=0, allow_inf_nan=False)
    d3: float = Field(ge=0, allow_inf_nan=False)


class _NetworkDoc(BaseModel):
    model_config = _DOC
    format: Literal["lmorph.network"]
    version: Literal[1]
    arm: _ArmDoc | None = None
    masses: list[_MassDoc]
    springs: list[_SpringDoc] = []
    meta: dict[str, Any] = {}


def _pair(v: list[float]) -> tuple[float, float]:
    """The two numbers of a validated two-element list (``_ArmDoc`` checks the length)."""
    a, b = v
    return (a, b)


def _json_kind(obj: Any) -> str:
    for t, name in ((list, "array"), (str, "string"), (bool, "boolean"), (type(None), "null")):
        if isinstance(obj, t):
            return name
    return "number"


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


class Attachment(Protocol):
    """Where an input mass sits on the arm (:class:`lmorph.growth.InputSpec` is one)."""

    @property
    def segment(self) -> int: ...
    @property
    def at(self) -> float: ...
    @property
    def offset(self) -> float: ...


def pack_network(
    arm: ArmGeometry,
    inputs: Sequence[Attachment],
    positions: NDArray[np.float64],
    kinds: NDArray[np.int8],
    masses: NDArray[np.float64],
    springs: NDArray[np.int64],
    params: Mapping[str, NDArray[np.float64]],
    meta: Mapping[str, Any],
) -> Network:
    """The Network of grown or random masses on ``arm``: the first ``len(inputs)`` masses are
    the inputs, attached as ``inputs`` say (segment, fraction along it, offset); rest lengths
    are the spring lengths at ``positions``.

    Shapes: positions (n, 2), kinds and masses (n,), springs (s, 2) mass indices; ``params``
    ``k1``, ``k3``, ``d1``, ``d3`` (s,).

    Raises:
        GrowthError: the inputs are not exactly the first ``len(inputs)`` masses, or the arrays
            do not make a valid network.
    """
    kinds = np.asarray(kinds)
    n = len(positions)
    n_in = len(inputs)
    if n_in != int(np.count_nonzero(kinds == INPUT)) or np.any(kinds[:n_in] != INPUT):
        raise GrowthError(
            f"the {n_in} input masses must be the network's first masses, and no other mass an "
            f"input (kinds: {np.bincount(kinds.astype(np.int64), minlength=3).tolist()} "
            "free, input, anchor)"
        )
    segment = np.full(n, -1)
    at = np.zeros(n)
    offset = np.zeros(n)
    for i, spec in enumerate(inputs):
        segment[i], at[i], offset[i] = spec.segment, spec.at, spec.offset
    springs = np.asarray(springs, dtype=np.int64).reshape(-1, 2)
    d = positions[springs[:, 1]] - positions[springs[:, 0]]
    return Network(
        positions=positions,
        masses=masses,
        kinds=kinds,
        springs=springs,
        rest_length=np.hypot(d[:, 0], d[:, 1]),
        segment=segment,
        at=at,
        offset=offset,
        arm=arm,
        meta=meta,
        **params,
    )
