"""Quality diversity: ``algorithm = "map_elites"`` over a pyribs ``GridArchive``.

The archive has ``[archive] bins`` cells over two descriptors (``[archive] descriptors``: medians
over a genome's networks of its history row's diagnostics, e.g. the springs and the smaller pose
sensitivity) in ``[archive] ranges``; each cell keeps its elite, the genome with the highest
score (:attr:`lmorph.evolve.fitness.Fitness.score`). The archive is a function of the history:
:func:`build_archive` keeps what adding every generation row in order would keep (each cell's
first row of the highest score; the solution is the row's number in the history), in one
``add``, so a resumed run rebuilds the same archive from ``history.jsonl`` and no checkpoint
holds it. Each generation's children are drawn from the elites (uniformly, with the run's
``evolve.search`` stream) by the structural and numeric operators and crossover
(:mod:`lmorph.evolve.genome`), since grammars are of variable structure. Written to
``DIR/archive.json`` and ``DIR/archive.csv``; report.html shows it as a heat map. ``best/`` is
the best of the elites by :func:`lmorph.evolve.fitness.rank` (the ranking of every algorithm;
the archive keeps each cell's highest score, which need not be its best-ranked genome), and
with a final round its finalists are the best-ranked elites. A finished run's elites seed a
GA or another MAP-Elites run: ``[evolve] seeds = "RUN_FOLDER"`` (:func:`seed_genomes`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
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
    kept = []
    for j, row in enumerate(rows):
        if row.final:
            continue
        m = measures(evo, row)
        score = row.pooled["score"]
        if m is None or not math.isfinite(score):
            continue
        kept.append((j, float(score), m))
    if not kept:
        return archive
    # one add of each cell's winner: the first row of the highest score, as adding the rows
    # one by one in order keeps (a row enters only with a higher score than the cell's)
    cells = archive.index_of(np.array([m for _j, _s, m in kept]))
    best: dict[int, tuple[int, float, tuple[float, float]]] = {}
    for cell, item in zip(cells.tolist(), kept, strict=True):
        if cell not in best or item[1] > best[cell][1]:
            best[cell] = item
    won = sorted(best.values())
    archive.add(
        np.array([[float(j)] for j, _s, _m in won]),
        np.array([sc for _j, sc, _m in won]),
        np.array([m for _j, _s, m in won]),
    )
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


def seed_genomes(folder: str | Path, where: str) -> list[dict[str, Any]]:
    """The elites of the finished MAP-Elites run in ``folder`` as genome JSON
    (:meth:`lmorph.evolve.genome.Genome.to_json`), best first (``archive.json``'s order: score,
    then key), one per genome; their genomes are those of the run's ``history.jsonl``.

    ``where`` names the key in errors (``evolve.toml: evolve.seeds``).

    Raises:
        ConfigError: ``folder`` is not a folder of a MAP-Elites run written to its end
            (``evolve.json`` with ``algorithm = "map_elites"``, ``archive.json``,
            ``history.jsonl`` holding every elite), or its archive has no elite.
    """
    from lmorph.errors import ConfigError
    from lmorph.io.fileio import read_json
    from lmorph.study.results import read_rows

    path = Path(folder)
    if not path.is_dir():
        raise ConfigError(f"{where}: {path}: not a folder (a MAP-Elites run folder is needed)")
    meta = path / "evolve.json"
    if not meta.is_file():
        raise ConfigError(f"{where}: {path}: not an evolution run folder (it has no evolve.json)")
    resolved = read_json(meta, "evolve.json")
    algorithm = resolved.get("evolve", {}).get("algorithm") if isinstance(resolved, dict) else None
    if algorithm != "map_elites":
        raise ConfigError(
            f"{where}: {path}: a run of algorithm {algorithm!r}, not a MAP-Elites run "
            '(algorithm = "map_elites")'
        )
    if not (path / "archive.json").is_file():
        raise ConfigError(
            f"{where}: {path}: has no archive.json (the MAP-Elites run has not been run to its "
            "end: rerun its lmorph evolve command)"
        )
    data = read_json(path / "archive.json", "archive.json")
    els = data.get("elites") if isinstance(data, dict) else None
    if not isinstance(els, list) or not els:
        raise ConfigError(f"{where}: {path / 'archive.json'}: the archive has no elite")
    history = read_rows(path / "history.jsonl")
    out: list[dict[str, Any]] = []
    seen: set[str] = set()
    for e in els:
        row = history.get(str(e.get("task"))) if isinstance(e, dict) else None
        if row is None or row.get("key") != e.get("key") or row.get("kind") != "grammar":
            raise ConfigError(
                f"{where}: {path}: elite {e.get('key') if isinstance(e, dict) else e!r} of "
                "archive.json is not a grammar row of history.jsonl"
            )
        if row["key"] not in seen:
            seen.add(row["key"])
            out.append(row["genome"])
    return out
