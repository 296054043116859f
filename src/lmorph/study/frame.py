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

#: The study's own columns, typed by what they are: whole numbers every row has, whole numbers
#: that may be missing (a grown network has no ``network_seed``; a network that could not be
#: made has no size), and labels. Every other column (a task's fields, as the task registry
#: declares them) is typed by its values: see :func:`to_frame`.
INT_COLUMNS = ("index", "seed")
NULLABLE_INT_COLUMNS = ("network_seed", "masses", "springs")
CATEGORY_COLUMNS = ("variant", "family")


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
    tasks : mapping of str to mapping
        A suite study's task instances (``[study] tasks``): instance name to its fields, as
        its task declares them (``lmorph tasks``); empty for a study of ``evaluations``.
    fields : mapping of str to object
        Every field of the row's ``evaluations`` as written (the closed loop's, the
        benchmarks', any registered task's), for reading through the tasks' metric
        declarations (:meth:`lmorph.tasks.MetricSpec.value`).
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
    tasks: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    fields: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def task_fields(self, instance: str | None = None) -> Mapping[str, Any]:
        """The fields of task instance ``instance`` (``tasks``; empty when the row has none of
        that name), or with None the flat ``fields``."""
        if instance is None:
            return self.fields
        return self.tasks.get(instance) or {}

    def task_closed_loop(self, instance: str) -> ClosedLoop | None:
        """Task instance ``instance``'s closed-loop result, when its fields are a closed
        loop's (a ``closed_loop`` task's), else None."""
        return _closed_loop(self.task_fields(instance))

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
        missing = [k for k in IDENTITY if k not in row]
        if missing:
            raise ConfigError(f"study row {row.get('task')!r}: no {', '.join(missing)}")
        closed_loop = _closed_loop(row)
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
            tasks={name: dict(fields) for name, fields in (row.get("tasks") or {}).items()},
            fields={k: v for k, v in row.items() if k not in _NOT_FIELDS},
        )


#: The identity keys every row has.
IDENTITY = ("task", "variant", "family", "index", "seed")
#: A row's keys that are not its evaluations' fields.
_NOT_FIELDS = frozenset(
    (*IDENTITY, "network_seed", "masses", "springs", "error", "tasks", "time_s")
)


def _closed_loop(fields: Mapping[str, Any]) -> ClosedLoop | None:
    """The :class:`ClosedLoop` of fields that hold one (its ``trained``), else None."""
    if "trained" not in fields:
        return None
    names = [f.name for f in dataclasses.fields(ClosedLoop)]
    return ClosedLoop(**{k: _tuple(fields[k]) for k in names if k in fields})


def _is_benchmark_key(key: str, row: Mapping[str, Any]) -> bool:
    """``NAME_nmse`` of a benchmark NAME (its other keys ``NAME_train_nmse``, ... beside it)."""
    if not key.endswith("_nmse"):
        return False
    name = key[: -len("_nmse")]
    return f"{name}_train_nmse" in row and f"{name}_error" in row


def _flat(row: Mapping[str, Any]) -> dict[str, Any]:
    """A row with its task instances' fields (``row["tasks"]``, a suite study) as columns
    ``INSTANCE.FIELD``."""
    out = {k: v for k, v in row.items() if k != "tasks"}
    for name, fields in (row.get("tasks") or {}).items():
        for key, value in fields.items():
            out[f"{name}.{key}"] = value
    return out


def _series(pd: Any, key: str, values: list[Any]) -> Any:
    """One column, typed by the study's structure or, for a task's field, by its values."""
    if key in INT_COLUMNS:
        return pd.Series(values, dtype="int64")
    if key in NULLABLE_INT_COLUMNS:
        return pd.Series(values, dtype="Int64")
    if key in CATEGORY_COLUMNS:
        return pd.Series(values, dtype="category")
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pd.Series(values, dtype="boolean")
    if present and all(isinstance(v, str) for v in present):
        return pd.Series(values, dtype="string")
    if present and all(isinstance(v, list | tuple) for v in present):
        return pd.Series([_tuple(v) for v in values], dtype="object")
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pd.Series(values, dtype="Int64")
    if key == "task" or key == "error" or key.endswith("error"):
        return pd.Series(values, dtype="string")  # texts that are None in every row
    return pd.Series([float("nan") if v is None else v for v in values], dtype="float64")


def to_frame(rows: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """A study's rows as a DataFrame: one row per evaluation, one column per row key (a suite
    study's task instances as ``INSTANCE.FIELD`` columns).

    Columns are typed: ``index``, ``seed`` int64; ``network_seed``, ``masses``, ``springs``
    nullable Int64; ``variant``, ``family`` categories. A task's fields are typed by their
    values: yes/no fields (``trained``, ``success``, ...) nullable booleans, texts strings, lists
    (per-blow ``recovery_times``, noise curves) tuples (objects), whole numbers nullable Int64,
    every other number (NMSEs, RMSEs, diagnostics, ``time_s``) float64, NaN where missing.

    Raises
    ------
    ConfigError
        pandas is not installed.
    """
    try:
        import pandas as pd
    except ImportError:
        raise ConfigError(FRAME_MISSING) from None
    data = [_flat(r) for r in rows]
    keys: dict[str, None] = {}
    for r in data:
        keys.update(dict.fromkeys(r))
    return pd.DataFrame({key: _series(pd, key, [r.get(key) for r in data]) for key in keys})
