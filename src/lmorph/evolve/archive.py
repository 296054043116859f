"""Quality diversity: ``algorithm = "map_elites"`` over a pyribs ``GridArchive``.

The archive has ``[archive] bins`` cells over two descriptors (``[archive] descriptors``: medians
over a genome's networks of its history row's diagnostics, e.g. the springs and the smaller pose
sensitivity) in ``[archive] ranges``; each cell keeps its elite, the genome with the highest
score (:attr:`lmorph.evolve.fitness.Fitness.score`). The archive is a function of the history:
:func:`build_archive` adds every generation row in order (one ``add`` per row; the solution is
the row's number in the history), so a resumed run rebuilds the same archive from
``history.jsonl`` and no checkpoint holds it. Each generation's children are drawn from the
elites (uniformly, with the run's ``evolve.search`` stream) by the structural and numeric
operators and crossover (:mod:`lmorph.evolve.genome`), since grammars are of variable
structure. Written to ``DIR/archive.json`` and ``DIR/archive.csv``; report.html shows it as a
heat map; the best elite is ``best/`` (the best genome of the run).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from lmorph.evolve.config import Evolution
    from lmorph.evolve.history import HistoryRow


def archive_ranges(evo: Evolution) -> list[tuple[float, float]]:
    """The descriptors' ranges: ``[archive] ranges``, else the size ranges for ``masses`` and
    ``springs`` and [0, 1] for the others."""
    a = evo.file.archive
    if a.ranges is not None:
        return [tuple(r) for r in a.ranges]  # type: ignore[misc]
    s = evo.settings
    default = {"masses": s.masses, "springs": s.springs}
    out = []
    for name in a.descriptors:
        lo, hi = default.get(name, (0.0, 1.0))
        out.append((float(lo), float(hi) if hi > lo else float(lo) + 1.0))
    return out


def measures(evo: Evolution, row: HistoryRow) -> tuple[float, float] | None:
    """A history row's two descriptors (None when one is missing or not finite)."""
    vals: list[Any] = [row.diagnostics.get(name) for name in evo.file.archive.descriptors]
    if not all(isinstance(v, int | float) and math.isfinite(float(v)) for v in vals):
        return None
    return float(vals[0]), float(vals[1])


def build_archive(evo: Evolution, rows: Sequence[HistoryRow]) -> Any:
    """The GridArchive of the generation rows of ``rows`` (history order); solution: the row's
    index in ``rows``."""
    from ribs.archives import GridArchive

    a = evo.file.archive
    archive = GridArchive(
        solution_dim=1, dims=list(a.bins), ranges=archive_ranges(evo), dtype=np.float64
    )
    for j, row in enumerate(rows):
        if row.final:
            continue
        m = measures(evo, row)
        score = row.pooled["score"]
        if m is None or not math.isfinite(score):
            continue
        archive.add(np.array([[float(j)]]), np.array([score]), np.array([m]))
    return archive


def elites(evo: Evolution, rows: Sequence[HistoryRow]) -> list[dict[str, Any]]:
    """The archive's elites, best score first: ``{"row": HistoryRow, "cell": [i, j],
    "objective", "measures"}``."""
    archive = build_archive(evo, rows)
    data = archive.data()
    out: list[dict[str, Any]] = []
    for sol, obj, meas, idx in zip(
        data["solution"], data["objective"], data["measures"], data["index"], strict=True
    ):
        cell = [int(c) for c in np.unravel_index(int(idx), tuple(evo.file.archive.bins))]
        out.append(
            {
                "row": rows[int(sol[0])],
                "cell": cell,
                "objective": float(obj),
                "measures": [float(x) for x in meas],
            }
        )
    out.sort(key=lambda e: (-e["objective"], e["row"].key))
    return out


def archive_json(evo: Evolution, rows: Sequence[HistoryRow]) -> dict[str, Any]:
    """``DIR/archive.json``: the grid and every elite (key, cell, score, descriptors, text)."""
    a = evo.file.archive
    els = elites(evo, rows)
    cells = a.bins[0] * a.bins[1]
    return {
        "descriptors": list(a.descriptors),
        "bins": list(a.bins),
        "ranges": [list(r) for r in archive_ranges(evo)],
        "filled": len(els),
        "coverage": len(els) / cells,
        "elites": [
            {
                "key": e["row"].key,
                "task": e["row"].task,
                "generation": e["row"].generation,
                "cell": e["cell"],
                "score": e["objective"],
                "measures": e["measures"],
                "success_rate": e["row"].pooled["success_rate"],
                "networks": e["row"].pooled["networks"],
                "text": e["row"].text,
            }
            for e in els
        ],
    }


def archive_csv(data: Mapping[str, Any]) -> str:
    """``DIR/archive.csv``: one line per elite (no genome text; archive.json has it)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    d0, d1 = data["descriptors"]
    w.writerow(["key", "generation", "cell_0", "cell_1", d0, d1, "score", "success_rate"])
    for e in data["elites"]:
        w.writerow(
            [e["key"], e["generation"], *e["cell"], *e["measures"], e["score"], e["success_rate"]]
        )
    return buf.getvalue()


def heatmap_png(data: Mapping[str, Any]) -> bytes:
    """The archive as a heat map of the elites' scores (empty cells blank)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    b0, b1 = data["bins"]
    grid = np.full((b1, b0), np.nan)
    for e in data["elites"]:
        grid[e["cell"][1], e["cell"][0]] = e["score"]
    (lo0, hi0), (lo1, hi1) = data["ranges"]
    fig = Figure(figsize=(6.0, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    im = ax.imshow(grid, origin="lower", extent=(lo0, hi0, lo1, hi1), aspect="auto", cmap="viridis")
    fig.colorbar(im, ax=ax, label="elite's score")
    ax.set_xlabel(data["descriptors"][0])
    ax.set_ylabel(data["descriptors"][1])
    ax.set_title(f"MAP-Elites archive: {data['filled']} of {b0 * b1} cells")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def write_archive(evo: Evolution, out: Any, rows: Sequence[HistoryRow]) -> dict[str, Any]:
    """Write ``archive.json`` and ``archive.csv`` into ``out``; return the JSON."""
    from lmorph.io.fileio import write_atomic

    data = archive_json(evo, rows)
    write_atomic(out / "archive.json", json.dumps(data, indent=1) + "\n")
    write_atomic(out / "archive.csv", archive_csv(data))
    return data
