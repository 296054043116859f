"""The end of an evolution: ``summary.json``, ``report.html`` and ``best/``.

- ``summary.json``: ``{"generations": G, "evaluations": E, "genomes": N, "best": {"fitness":
  ..., "score": ..., "key": ..., "generation": ..., "text": ..., "diagnostics": ...},
  "per_generation": [...], ...}``; ``evaluations`` counts network evaluations (closed-loop
  runs), ``genomes`` the evaluated genomes (history rows).
- ``best/experiment.toml``: a complete experiment file of the best genome (the base experiment
  with its grammar and growth tables), which ``lmorph run best/experiment.toml`` runs as it is;
  ``best/genome.toml``: the genome's own tables; ``best/study.toml``: the held-out answer, a
  study of ``[holdout] networks`` networks per family grown from seeds never used in the
  evolution (``lmorph.seeds.child_seed(seed, "evolve.holdout")``), against size-matched random
  networks: ``lmorph study best/study.toml``.

The best genome is the one whose pooled success rate has the highest Wilson lower bound (more
evidence ranks the same rate higher; elites are evaluated in every generation they survive),
then the highest score.
"""

from __future__ import annotations

import difflib
import html
import json
import statistics
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lmorph import seeds
from lmorph.config import build_experiment, merge
from lmorph.evolve.config import Evolution
from lmorph.evolve.fitness import rank
from lmorph.evolve.generator import GeneratorGenome
from lmorph.evolve.genome import Genome
from lmorph.evolve.history import HistoryRow
from lmorph.io.fileio import write_atomic


def best_row(rows: Sequence[HistoryRow], evo: Evolution | None = None) -> HistoryRow:
    """The history row of the best genome: the best final-round row where the run had a final
    round (ranked on the final networks alone), else the best of every genome's latest,
    most-evaluated row (of a MAP-Elites run's elites, given its ``evo``)."""
    final = [r for r in rows if r.final]
    if final:
        return max(final, key=lambda r: rank(r.pooled))
    if evo is not None and evo.settings.algorithm == "map_elites":
        from lmorph.evolve.archive import elites

        rows = [e["row"] for e in elites(evo, rows)] or rows
    latest: dict[str, HistoryRow] = {}
    for r in rows:
        old = latest.get(r.key)
        if old is None or r.pooled["networks"] >= old.pooled["networks"]:
            latest[r.key] = r
    return max(latest.values(), key=lambda r: rank(r.pooled))


def _diversity(texts: Sequence[str], rng: np.random.Generator, pairs: int = 60) -> float:
    """1 − the mean similarity (difflib ratio) of random pairs of genome texts (0: all equal)."""
    if len(texts) < 2:
        return 0.0
    sims = []
    for _ in range(pairs):
        i, j = rng.choice(len(texts), size=2, replace=False)
        sims.append(difflib.SequenceMatcher(None, texts[i], texts[j]).ratio())
    return 1.0 - float(np.mean(sims))


def summarize(evo: Evolution, rows: Sequence[HistoryRow]) -> dict[str, Any]:
    """The statistics of an evolution's history rows (``summary.json``)."""
    s = evo.settings
    per_gen = []
    final = [r for r in rows if r.final]
    gens = sorted({r.generation for r in rows if not r.final})
    rng = seeds.generator(s.seed, "evolve.search", 10**6)  # for the diversity sample only
    for g in gens:
        rs = [r for r in rows if r.generation == g and not r.final]
        scores = [r.fitness["score"] for r in rs]
        rates = [r.fitness["success_rate"] for r in rs]
        top = max(scores)  # gens come from the rows: no generation is empty
        q = np.quantile(scores, [0.25, 0.5, 0.75])
        per_gen.append(
            {
                "generation": g,
                "genomes": len(rs),
                "best_score": top,
                "median_score": float(q[1]),
                "q1_score": float(q[0]),
                "q3_score": float(q[2]),
                "best_success_rate": max(rates),
                "median_success_rate": statistics.median(rates),
                "distinct": len({r.key for r in rs}),
                "diversity": _diversity([r.text for r in rs], rng),
            }
        )
    best = best_row(rows, evo) if rows else None
    return {
        "name": evo.name,
        "fingerprint": evo.fingerprint,
        "algorithm": s.algorithm,
        "space": s.space,
        "generations": len(gens),
        "evaluations": sum(r.fitness["networks"] for r in rows),
        "genomes": len(rows),
        "networks_per_genome": s.networks,
        "best": None
        if best is None
        else {
            "fitness": best.pooled,
            "score": best.score,
            "key": best.key,
            "generation": best.generation,
            "index": best.index,
            "origin": best.origin,
            "kind": best.kind,
            "text": best.text,
            "genome": best.genome,
            "diagnostics": best.diagnostics,
        },
        "per_generation": per_gen,
        "final": None
        if not final
        else {
            "networks": s.final_networks,
            "seeds": list(final[0].seeds),
            "finalists": [
                {
                    "key": r.key,
                    "evolution": r.evolution_pooled,
                    "final": r.fitness,
                }
                for r in sorted(final, key=lambda r: r.index)
            ],
        },
        "holdout": {
            "study": "best/study.toml",
            "networks": evo.file.holdout.networks,
            "seed": holdout_seed(evo),
        },
        "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def holdout_seed(evo: Evolution) -> int:
    """The held-out study's seed: a stream no evolution seed comes from."""
    return seeds.child_seed(evo.settings.seed, "evolve.holdout")


def best_experiment(evo: Evolution, genome: Genome | GeneratorGenome) -> str:
    """The complete experiment file of a genome, as TOML (validated)."""
    table = merge(dict(evo.base), genome.tables(evo.settings.max_symbols))
    return build_experiment(table, f"{evo.source}: best genome").to_toml()


def _study_toml(evo: Evolution, genome: Genome | GeneratorGenome) -> str:
    import tomli_w

    h = evo.file.holdout
    families = list(h.families)
    table: dict[str, Any] = {
        "study": {
            "name": f"{evo.name}-holdout",
            "seed": holdout_seed(evo),
            "networks": h.networks,
            "families": families,
            "evaluations": list(h.evaluations),
            "experiment": "experiment.toml",
        }
    }
    if evo.held:  # the held-out tasks: evaluated here and nowhere in the search
        table["study"]["tasks"] = [i.name for i in evo.held]
        if "evaluations" not in h.model_fields_set:
            del table["study"]["evaluations"]
        tables = {i.name: i.to_json() for i in evo.held if i.name in evo.file.tasks}
        if tables:
            table["tasks"] = tables
    if isinstance(genome, GeneratorGenome):
        table["study"]["families"] = ["grown", genome.family]
        table["random"] = genome.random_section().model_dump(mode="json", exclude_none=True)
    header = (
        f"# The held-out answer of evolution {evo.name!r}: the best genome's networks grown "
        "from seeds\n# never used in the evolution, against size-matched random networks.\n"
        "#   lmorph study best/study.toml -o runs/holdout\n"
    )
    return header + tomli_w.dumps(table)


def write_results(
    evo: Evolution, out: Path, rows: Sequence[HistoryRow], summary: Mapping[str, Any]
) -> None:
    """Write ``summary.json``, ``best/`` and ``report.html`` into ``out``."""
    best = best_row(rows, evo)
    genome = best.genome_of()
    folder = out / "best"
    folder.mkdir(exist_ok=True)
    where = (
        f"the final round, {best.pooled['success']}/{best.pooled['networks']} of its "
        "fresh networks succeeded"
        if best.final
        else f"generation {best.generation}, "
        f"{best.pooled['success']}/{best.pooled['networks']} networks succeeded"
    )
    write_atomic(
        folder / "experiment.toml",
        f"# The best genome of evolution {evo.name!r} ({where}).\n"
        "#   lmorph run best/experiment.toml\n" + best_experiment(evo, genome),
    )
    write_atomic(folder / "genome.toml", genome.text())
    write_atomic(folder / "study.toml", _study_toml(evo, genome))
    write_atomic(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    archive = None
    if evo.settings.algorithm == "map_elites":
        from lmorph.evolve.archive import write_archive

        archive = write_archive(evo, out, rows)
    _write_report(evo, out, rows, summary, genome, archive)


def _write_report(
    evo: Evolution,
    out: Path,
    rows: Sequence[HistoryRow],
    summary: Mapping[str, Any],
    genome: Genome | GeneratorGenome,
    archive: Mapping[str, Any] | None = None,
) -> None:
    import base64

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from lmorph.io.report import STYLE

    per = summary["per_generation"]
    g = [p["generation"] for p in per]
    fig = Figure(figsize=(8.0, 5.5))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.fill_between(
        g,
        [p["q1_score"] for p in per],
        [p["q3_score"] for p in per],
        color="tab:blue",
        alpha=0.2,
        lw=0,
        label="middle half",
    )
    ax1.plot(g, [p["median_score"] for p in per], color="tab:blue", label="median")
    ax1.plot(g, [p["best_score"] for p in per], color="k", label="best")
    ax1.set_ylabel("score (generation)")
    ax1.legend(loc="lower right", fontsize="small")
    ax2.plot(g, [p["best_success_rate"] for p in per], color="k", label="best success rate")
    ax2.plot(g, [p["median_success_rate"] for p in per], color="tab:blue", label="median")
    ax2.plot(g, [p["diversity"] for p in per], color="tab:green", ls="--", label="diversity")
    ax2.set_xlabel("generation")
    ax2.set_ylim(-0.02, 1.02)
    ax2.legend(loc="upper left", fontsize="small")
    fig.tight_layout()
    images = [("Fitness over generations; diversity of the population", _png(fig))]
    if archive is not None:
        from lmorph.evolve.archive import heatmap_png

        images.append(
            (
                f"The MAP-Elites archive (archive.json, archive.csv): each cell's elite score, "
                f"{archive['filled']} cells filled",
                heatmap_png(archive),
            )
        )
    net_png = _network_png(evo, genome)
    if net_png is not None:
        images.append(("The best genome's network (held-out seed)", net_png))
    b = summary["best"]
    f = b["fitness"]
    head = (
        f"<p>{html.escape(evo.settings.algorithm)} over the {html.escape(evo.settings.space)} "
        f"space: {summary['generations']} generations, {summary['genomes']} genomes, "
        f"{summary['evaluations']} network evaluations.</p>"
        f"<p>Best genome <code>{b['key']}</code> (generation {b['generation']}, "
        f"{html.escape(b['origin'])}): {f['success']}/{f['networks']} networks succeeded, "
        f"{f['held']} held control, median free-run error {f['median_error']:.3g} of the "
        "radius.</p><p>Held-out answer: <code>lmorph study best/study.toml</code>.</p>"
    )
    table = "".join(
        f"<tr><td>{p['generation']}</td><td>{p['best_score']:.3f}</td>"
        f"<td>{p['median_score']:.3f}</td><td>{p['best_success_rate']:.3f}</td>"
        f"<td>{p['distinct']}</td><td>{p['diversity']:.3f}</td></tr>"
        for p in per
    )
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>lmorph evolve: {html.escape(evo.name)}</title><style>{STYLE}</style></head>",
        f"<body><h1>lmorph evolve: {html.escape(evo.name)}</h1>{head}<h2>Figures</h2>",
        *(
            f"<figure><img src='data:image/png;base64,{base64.b64encode(png).decode()}' "
            f"alt='{html.escape(cap)}'><figcaption>{html.escape(cap)}</figcaption></figure>"
            for cap, png in images
        ),
        "<h2>The best genome</h2><pre>" + html.escape(b["text"]) + "</pre>",
        "<h2>Diagnostics (medians over its networks)</h2><pre>"
        + html.escape(json.dumps(b["diagnostics"], indent=1))
        + "</pre>",
        "<h2>Generations</h2><div class='wide'><table><tr><th>generation</th><th>best score"
        "</th><th>median score</th><th>best success rate</th><th>distinct</th><th>diversity"
        f"</th></tr>{table}</table></div>",
        "</body></html>\n",
    ]
    write_atomic(out / "report.html", "".join(parts))


def _png(fig: Any) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def _network_png(evo: Evolution, genome: Genome | GeneratorGenome) -> bytes | None:
    """The best genome's network grown with the held-out seed (None if it cannot grow)."""
    import tempfile

    from lmorph.errors import LmorphError
    from lmorph.growth import grow_network
    from lmorph.viz.network import plot_network

    try:
        table = merge(dict(evo.base), genome.tables(evo.settings.max_symbols))
        exp = build_experiment(table, "<best genome>", seed=holdout_seed(evo))
        net = grow_network(exp)
        if isinstance(genome, GeneratorGenome):
            from lmorph.baselines import random_network

            gf = exp.growth_file
            rs = genome.random_section()
            growth = gf.growth.model_copy(update={"springs": rs.springs})
            net = random_network(
                genome.family, gf.arm, growth, holdout_seed(evo), like=net, region=rs.region
            )
    except LmorphError:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "net.png"
        plot_network(net, path, title=f"{net.n_masses} masses, {net.n_springs} springs")
        return path.read_bytes()
