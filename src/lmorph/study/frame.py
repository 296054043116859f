"""A study's rows read by field (:class:`StudyRow`) and as a typed pandas DataFrame.

The rows are those of ``results.jsonl`` (docs/study.md); :func:`to_frame` needs pandas, an
optional extra (``pip install 'lmorph[frame]'``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from lmorph.errors import ConfigError
from lmorph.study.evaluate import BenchmarkScore, ClosedLoop

if TYPE_CHECKING:
    import pandas as pd

FRAME_MISSING = "DataFrames need pandas, an optional extra of lmorph: pip install 'lmorph[frame]'"

#: Columns of whole numbers that every row has.
INT_COLUMNS = ("index", "seed")
#: Columns of whole numbers that may be missing (a grown network has no ``network_seed``; a
#: network that could not be made has no size).
NULLABLE_INT_COLUMNS = ("network_seed", "masses", "springs")
#: Columns of a few repeated labels.
CATEGORY_COLUMNS = ("variant", "family", "lost_control_reason")
#: Yes/no columns (missing where the closed loop was not evaluated).
BOOL_COLUMNS = ("trained", "success", "held_control")
#: Columns of free text (None where there is none).
TEXT_COLUMNS = ("task", "error", "closed_loop_error")
#: Columns of several numbers per row (kept as tuples).
TUPLE_COLUMNS = ("recovery_times", "pose_sensitivity")


def _tuple(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


@dataclass(frozen=True)
class StudyRow:
    """One evaluation of a study, read by field (a ``results.jsonl`` row, typed).

    Attributes
    ----------
    task, variant, family : str
        The task id ``variant/family/index`` and its parts.
    index, seed : int
        The network's index in its family and its seed.
    network_seed : int or None
        The random network's placement seed (None for grown networks).
    masses, springs : int or None
        The network's size (None when it could not be made).
    error : str or None
        Why the network could not be made, else None.
    closed_loop : ClosedLoop or None
        The closed-loop result, when the study evaluates ``closed_loop``.
    benchmarks : mapping of str to BenchmarkScore
        Reservoir benchmark name (``narma10``, ``volterra``) to its scores.
    time_s : float
        Seconds the evaluation took (the only field that is not reproducible).
    """

    task: str
    variant: str
    family: str
    index: int
    seed: int
    network_seed: int | None
    masses: int | None
    springs: int | None
    error: str | None
    closed_loop: ClosedLoop | None
    benchmarks: Mapping[str, BenchmarkScore]
    time_s: float

    @property
    def trained(self) -> bool | None:
        """The network could be trained (None without a closed loop)."""
        return None if self.closed_loop is None else self.closed_loop.trained

    @property
    def held_control(self) -> bool | None:
        """The free run never lost control (None without a closed loop)."""
        return None if self.closed_loop is None else self.closed_loop.held_control

    @property
    def success(self) -> bool | None:
        """Held control and every blow recovered in time (None without a closed loop)."""
        return None if self.closed_loop is None else self.closed_loop.success

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> StudyRow:
        """The typed record of a ``results.jsonl`` row.

        Raises
        ------
        ConfigError
            A row without the identity keys (task, variant, family, index, seed).
        """
        missing = [k for k in ("task", "variant", "family", "index", "seed") if k not in row]
        if missing:
            raise ConfigError(f"study row {row.get('task')!r}: no {', '.join(missing)}")
        loop_fields = [f.name for f in dataclasses.fields(ClosedLoop)]
        closed_loop = None
        if "trained" in row:
            closed_loop = ClosedLoop(**{k: _tuple(row[k]) for k in loop_fields if k in row})
        score_fields = [f.name for f in dataclasses.fields(BenchmarkScore)]
        names = [k[: -len("_nmse")] for k in row if _is_benchmark_key(k, row)]
        benchmarks = {
            name: BenchmarkScore(**{f: _tuple(row.get(f"{name}_{f}")) for f in score_fields})
            for name in names
        }
        return cls(
            task=row["task"],
            variant=row["variant"],
            family=row["family"],
            index=int(row["index"]),
            seed=int(row["seed"]),
            network_seed=row.get("network_seed"),
            masses=row.get("masses"),
            springs=row.get("springs"),
            error=row.get("error"),
            closed_loop=closed_loop,
            benchmarks=benchmarks,
            time_s=float(row.get("time_s") or 0.0),
        )


def _is_benchmark_key(key: str, row: Mapping[str, Any]) -> bool:
    """``NAME_nmse`` of a benchmark NAME (its other keys ``NAME_train_nmse``, ... beside it)."""
    if not key.endswith("_nmse"):
        return False
    name = key[: -len("_nmse")]
    return f"{name}_train_nmse" in row and f"{name}_error" in row


def to_frame(rows: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """A study's rows as a DataFrame: one row per evaluation, one column per row key.

    Columns are typed: ``index``, ``seed`` int64; ``network_seed``, ``masses``, ``springs``
    nullable Int64; ``variant``, ``family``, ``lost_control_reason`` categories; ``trained``,
    ``success``, ``held_control`` nullable booleans; task and error texts strings; the
    per-blow ``recovery_times``, ``pose_sensitivity`` and the noise curves ``NAME_noise_nmse``
    tuples (objects); every other column (NMSEs, RMSEs, diagnostics, ``time_s``) float64, NaN
    where missing.

    Raises
    ------
    ConfigError
        pandas is not installed.
    """
    try:
        import pandas as pd
    except ImportError:
        raise ConfigError(FRAME_MISSING) from None
    data = [dict(r) for r in rows]
    keys: dict[str, None] = {}
    for r in data:
        keys.update(dict.fromkeys(r))
    columns: dict[str, Any] = {}
    for key in keys:
        values = [r.get(key) for r in data]
        if key in INT_COLUMNS:
            columns[key] = pd.Series(values, dtype="int64")
        elif key in NULLABLE_INT_COLUMNS:
            columns[key] = pd.Series(values, dtype="Int64")
        elif key in CATEGORY_COLUMNS:
            columns[key] = pd.Series(values, dtype="category")
        elif key in BOOL_COLUMNS:
            columns[key] = pd.Series(values, dtype="boolean")
        elif key in TEXT_COLUMNS or key.endswith("_error"):
            columns[key] = pd.Series(values, dtype="string")
        elif key in TUPLE_COLUMNS or key.endswith("_noise_nmse"):
            columns[key] = pd.Series([_tuple(v) for v in values], dtype="object")
        else:
            columns[key] = pd.Series(
                [float("nan") if v is None else v for v in values], dtype="float64"
            )
    return pd.DataFrame(columns)
