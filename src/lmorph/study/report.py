"""``report.html`` of a study: one self-contained page, figures inlined as PNG.

A figure that cannot be drawn does not lose the page: its place says why, the page is written,
and then :class:`ReportError` names every figure that failed (``summary.json`` and
``results.jsonl`` are on disk before the report is drawn).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from lmorph.errors import OutputError
from lmorph.io.report import STYLE
from lmorph.study.stats import task_metrics

if TYPE_CHECKING:
    from matplotlib.collections import PolyCollection


class ReportError(OutputError):
    """Figures of a study report could not be drawn (the page and the data files were written)."""


_STYLE = (
    STYLE
    + """
.g { color: #176117; font-weight: bold; } .r { color: #a11; font-weight: bold; }
"""
)
_COLOURS = {"grown": "#2e7d32", "delaunay": "#1565c0", "uniform": "#ef6c00"}


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="figure">'


def _f(v: Any, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if math.isfinite(v) else str(v)
    return html.escape(str(v))


def _rates_figure(summary: dict[str, Any], variant: str, keys: list[str]) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fams = list(summary["families"][variant])
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    width = 0.8 / max(len(fams), 1)
    for j, fam in enumerate(fams):
        e = summary["families"][variant][fam]
        rates = [e[k]["rate"] or 0.0 for k in keys]
        # error bars are clamped at 0: a Wilson bound may round to just inside the rate
        lo = [max(0.0, r - e[k]["ci"][0]) for r, k in zip(rates, keys, strict=True)]
        hi = [max(0.0, e[k]["ci"][1] - r) for r, k in zip(rates, keys, strict=True)]
        x = np.arange(len(keys)) + (j - (len(fams) - 1) / 2) * width
        ax.bar(
            x,
            rates,
            width,
            yerr=[lo, hi],
            capsize=3,
            label=f"{fam} (n = {e['n']})",
            color=_COLOURS.get(fam, "grey"),
        )
    ax.set_xticks(np.arange(len(keys)), keys)
    ax.set_ylim(0, 1)
    ax.set_ylabel("rate (95 % Wilson CI)")
    ax.legend(fontsize=8)
    ax.set_title(f"{variant}: rates")
    return _png(fig)


def _box_figure(
    rows: list[dict[str, Any]], variant: str, families: list[str], key: str, label: str
) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    data, names, missing = [], [], []
    for fam in families:
        vals = [r.get(key) for r in rows if r["variant"] == variant and r["family"] == fam]
        finite = [v for v in vals if v is not None and math.isfinite(v)]
        data.append(finite if finite else [math.nan])
        missing.append(len(vals) - len(finite))
        names.append(fam)
    fig, ax = plt.subplots(figsize=(5.2, 3.4))
    positive = all(v > 0 for d in data for v in d if math.isfinite(v))
    plotted = [np.log10(d) if positive else np.asarray(d) for d in data]
    parts = ax.violinplot(
        [p if np.isfinite(p).any() else [0.0] for p in plotted], showextrema=False
    )
    # matplotlib's stub types every entry as one Collection; "bodies" is a list of them
    bodies = cast("list[PolyCollection]", parts["bodies"])
    for body, fam in zip(bodies, names, strict=True):
        body.set_facecolor(_COLOURS.get(fam, "grey"))
        body.set_alpha(0.35)
    ax.boxplot([p[np.isfinite(p)] for p in plotted], widths=0.25, showfliers=False)
    ax.set_xticks(
        range(1, len(names) + 1),
        [f"{n}\n({m} failed)" for n, m in zip(names, missing, strict=True)],
    )
    ax.set_ylabel(f"log10 {label}" if positive else label)
    ax.set_title(f"{variant}: {label}", fontsize=10)
    return _png(fig)


def _contrast_table(summary: dict[str, Any]) -> list[str]:
    """``study.contrasts``: two groups ``variant/family`` compared directly."""
    contrasts = summary.get("contrasts") or []
    if not contrasts:
        return []
    parts = [
        "<h2>Contrasts</h2><table><tr><th class='l'>metric</th><th class='l'>group</th>"
        "<th class='l'>against</th><th>group</th><th>against</th><th>test</th>"
        "<th>effect [95 % CI]</th><th>p</th><th>p (Holm)</th><th>power</th>"
        "<th class='l'>favours</th></tr>"
    ]
    for c in contrasts:
        if c["test"] == "fisher_exact":
            lo, hi = c["difference_ci"]
            eff = f"Δrate {_f(c['difference'])} [{_f(lo)}, {_f(hi)}]"
        else:
            ci = c.get("delta_ci") or [None, None]
            eff = f"δ {_f(c['delta'])} [{_f(ci[0])}, {_f(ci[1])}]"
        fav = c["favours"]
        cls = "g" if fav == c["variant"] else "r" if fav != "neither" else ""
        parts.append(
            f"<tr><td class='l'>{html.escape(c['label'])}</td>"
            f"<td class='l'>{html.escape(c['variant'])}</td>"
            f"<td class='l'>{html.escape(c['grown_vs'])}</td><td>{_f(c['grown'])}</td>"
            f"<td>{_f(c['other'])}</td><td>{c['test']}</td><td>{eff}</td><td>{_f(c['p'])}</td>"
            f"<td>{_f(c.get('p_holm'))}</td><td>{_f(c.get('power'))}</td>"
            f"<td class='l {cls}'>{html.escape(fav)}</td></tr>"
        )
    parts.append(
        "</table><p>Unpaired tests between two groups of the study (<code>study.contrasts</code>"
        "), Holm-corrected as their own family; effects &gt; 0 favour the first group. Power: "
        f"of a rate test, to detect a difference of {_f(summary.get('effect'))} at the sample "
        "size used and 0.05 / (the family's tests).</p>"
    )
    return parts


def _primary_table(summary: dict[str, Any]) -> list[str]:
    """``study.primary``: the pre-registered primary family, its tests and their power."""
    fam = summary.get("primary")
    if not fam:
        return []
    parts = [
        "<h2>Primary family (pre-registered)</h2><table><tr><th class='l'>task</th>"
        "<th class='l'>group</th><th class='l'>against</th><th>design</th><th>n</th>"
        "<th>rates</th><th>Δrate [95 % CI]</th><th>p</th><th>p (Holm)</th>"
        "<th class='l'>significant</th><th>power</th><th>n needed</th></tr>"
    ]
    for t in fam["tests"]:
        lo, hi = t["difference_ci"]
        cls = "g" if t["significant"] else ""
        parts.append(
            f"<tr><td class='l'>{html.escape(t['task'])}</td>"
            f"<td class='l'>{html.escape(t['first'])}</td>"
            f"<td class='l'>{html.escape(t['second'])}</td><td>{t['design']}</td>"
            f"<td>{t['n']}</td><td>{_f(t['first_rate'])} / {_f(t['second_rate'])}</td>"
            f"<td>{_f(t['difference'])} [{_f(lo)}, {_f(hi)}]</td><td>{_f(t['p'])}</td>"
            f"<td>{_f(t['p_holm'])}</td><td class='l {cls}'>{'yes' if t['significant'] else 'no'}"
            f"</td><td>{_f(t['power'])}</td><td>{t['n_needed'] or '-'}</td></tr>"
        )
    parts.append(
        f"</table><p>The success rate of each task; Holm within the family of "
        f"{fam['tests_in_family']} tests, significant at p<sub>Holm</sub> &lt; {fam['alpha']:g}. "
        f"Power: to detect a difference of {fam['effect']:g} over the second group's rate at the "
        f"sample size used (n: per group, or pairs) and {fam['alpha']:g} / "
        f"{fam['tests_in_family']}; n needed: for power {fam['power_target']:g}. Paired: one "
        "variant's grown network i against its random partner i (McNemar's exact test, the "
        "observed share of discordant pairs assumed); unpaired: Fisher's exact test. Every "
        "other test of this report is secondary.</p>"
    )
    return parts


def _paired_table(summary: dict[str, Any], variant: str) -> list[str]:
    """The paired comparisons of a variant (network i against its matched partner i)."""
    paired = [c for c in summary.get("paired_comparisons", []) if c["variant"] == variant]
    if not paired:
        return []
    out = [
        "<h3>Paired: grown network i against the random network built like it</h3>",
        "<table><tr><th class='l'>metric</th><th>grown vs</th><th>pairs</th>"
        "<th>grown better / other better / tied</th><th>test</th>"
        "<th>effect [95 % CI]</th><th>p</th><th>p (Holm)</th><th class='l'>favours</th>"
        "</tr>",
    ]
    for c in paired:
        if c["test"] == "mcnemar_exact":
            counts = f"{c['grown_only']} / {c['other_only']} / {c['both'] + c['neither']}"
            ci = c["difference_ci"]
            eff = f"Δrate {_f(c['difference'])} [{_f(ci[0])}, {_f(ci[1])}]"
        else:
            counts = f"{c['grown_better']} / {c['other_better']} / {c['ties']}"
            if c.get("sign_p_holm") is not None:
                counts += f" (sign test p<sub>Holm</sub> {_f(c['sign_p_holm'])})"
            ci = c.get("r_ci") or [None, None]
            eff = f"r {_f(c['r'])} [{_f(ci[0])}, {_f(ci[1])}]"
        fav = c["favours"]
        cls = "g" if fav == "grown" else "r" if fav != "neither" else ""
        out.append(
            f"<tr><td class='l'>{html.escape(c['label'])}</td><td>{c['grown_vs']}</td>"
            f"<td>{c['n_pairs']}</td><td>{counts}</td><td>{c['test']}</td><td>{eff}</td>"
            f"<td>{_f(c['p'])}</td><td>{_f(c.get('p_holm'))}</td>"
            f"<td class='l {cls}'>{fav}</td></tr>"
        )
    out.append(
        "</table><p>Binary: McNemar's exact test on the discordant pairs, Δrate with "
        "Newcombe's paired square-and-add interval. Continuous: Wilcoxon signed-rank "
        "on the pair differences (a failed run is worse than any value; pairs that tie, "
        "both failed included, are dropped), matched-pairs rank-biserial r with a "
        "bootstrap interval over pairs. r &gt; 0 and Δrate &gt; 0 favour grown; Holm "
        "over the paired tests. The signed-rank test ranks a failure against a working "
        "run above every other difference; the sign test (which network of a pair is "
        "better, nothing else) is its scale-free check.</p>"
    )
    return out


def _noise_figure(summary: dict[str, Any], variant: str, names: list[tuple[str, str, str]]) -> str:
    """Median test NMSE (quartile band) over sensor noise, per family and benchmark
    (``names``: (task, curve metric, label) triples)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    levels = np.asarray(summary["noise_levels"], dtype=float)
    pos = levels[levels > 0]
    x = np.where(levels > 0, levels, (pos.min() / 10) if pos.size else 1e-10)
    fams = summary["families"][variant]
    fig, axes = plt.subplots(1, len(names), figsize=(5.0 * len(names), 3.4), squeeze=False)
    for ax, (name, key, label) in zip(axes[0], names, strict=True):
        for fam, e in fams.items():
            c = e.get(key) or {}
            if not c.get("median"):
                continue
            col = _COLOURS.get(fam, "grey")
            ax.plot(x, c["median"], "o-", color=col, label=f"{fam} (n = {c['n']})", ms=3)
            ax.fill_between(x, c["q1"], c["q3"], color=col, alpha=0.15)
        base = summary.get("no_body_nmse", {}).get(variant, {}).get(name)
        if base is not None:
            ax.axhline(base, color="k", ls="--", lw=1, label="no body")
            ax.axhline(summary["beat_ratio"] * base, color="k", ls=":", lw=1, label="beat line")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("sensor noise σ / median rest length (leftmost point: none)")
        ax.set_ylabel("test NMSE")
        ax.set_title(f"{variant}: {label}", fontsize=10)
        ax.legend(fontsize=7)
    return _png(fig)


def _diagnostics_table(summary: dict[str, Any], variant: str) -> list[str]:
    """Per family: each diagnostic's median, Spearman ρ with success, success rate per bin."""
    diag = summary.get("diagnostics", {}).get(variant)
    if not diag:
        return []
    out = [
        "<h3>Diagnostics and success (trained networks)</h3>",
        "<table><tr><th class='l'>diagnostic</th><th>family</th><th>median [quartiles]</th>"
        "<th>ρ with success (p)</th><th>AUC</th><th class='l'>success by bin: k/n</th></tr>",
    ]
    keys = list(next(iter(diag.values()))) if diag else []
    for key in (k for k in keys if k not in ("trained", "success")):
        for fam, e in diag.items():
            d = e[key]
            q = d["describe"]
            c = d["vs_success"]
            bins = "; ".join(
                f"{_edge(b['lo'])}..{_edge(b['hi'])}: {b['k']}/{b['n']}" for b in d["bins"]
            )
            out.append(
                f"<tr><td class='l'>{html.escape(key)}</td><td>{html.escape(fam)}</td>"
                f"<td>{_f(q['median'])} [{_f(q['q1'])}, {_f(q['q3'])}]</td>"
                f"<td>{_f(c['rho'])} ({_f(c['p'])})</td><td>{_f(c['auc'])}</td>"
                f"<td class='l'>{bins}</td></tr>"
            )
    out.append(
        "</table><p>AUC: probability that a successful network has a lower value than a "
        "failed one (0.5: no relation). Definitions: docs/study.md, “Diagnostics”.</p>"
    )
    return out


def heat_colour(rate: float | None) -> tuple[str, str]:
    """A task-table cell's (background, text) colours for a success rate: white at 0, green
    at 1 (grey when missing), white text on the darker greens (rate > 0.6). The studio's
    Results view uses the same scale."""
    if rate is None:
        return "#eee", "#000"
    r = max(0.0, min(1.0, float(rate)))
    red, green, blue = (round(255 - (255 - c) * r) for c in (46, 125, 50))
    return f"#{red:02x}{green:02x}{blue:02x}", "#fff" if r > 0.6 else "#000"


def comparison_cells(c: dict[str, Any]) -> tuple[str, str]:
    """A per-task comparison's (group, effect text): the group compared and its effect with
    its 95 % interval (Δrate, rank-biserial r or Cliff's δ)."""
    if "difference" in c:
        ci = c.get("difference_ci") or [None, None]
        eff = f"Δrate {_f(c['difference'])} [{_f(ci[0])}, {_f(ci[1])}]"
    elif "r" in c:
        ci = c.get("r_ci") or [None, None]
        eff = f"r {_f(c['r'])} [{_f(ci[0])}, {_f(ci[1])}]"
    else:
        ci = c.get("delta_ci") or [None, None]
        eff = f"δ {_f(c.get('delta'))} [{_f(ci[0])}, {_f(ci[1])}]"
    group = c["variant"] if c.get("contrast") else f"{c['variant']}/grown"
    return group, eff


def _tasks_table(summary: dict[str, Any]) -> list[str]:
    """Tasks × groups: each task's success rate with its Wilson interval, as a heat map."""
    tasks = summary.get("tasks") or {}
    if not tasks:
        return []
    groups = list(dict.fromkeys(g for e in tasks.values() for g in e))
    head = "".join(f"<th>{html.escape(g)}</th>" for g in groups)
    out = [
        "<h2>Tasks</h2><table><tr><th class='l'>task</th>" + head + "</tr>",
    ]
    for name, entry in tasks.items():
        cells = []
        for g in groups:
            e = (entry.get(g) or {}).get("success")
            if not e:
                cells.append("<td>–</td>")
                continue
            colour, text = heat_colour(e["rate"])
            cells.append(
                f"<td style='background:{colour};color:{text}'>{e['k']}/{e['n']} = "
                f"{_f(e['rate'])} [{_f(e['low'])}, {_f(e['high'])}]</td>"
            )
        out.append(f"<tr><td class='l'>{html.escape(name)}</td>{''.join(cells)}</tr>")
    out.append(
        "</table><p>Success rate of each task (its declared success metric, docs/tasks.md) per "
        "group variant/family, with 95 % Wilson intervals; the colour is the rate.</p>"
    )
    return out


def _task_comparisons_table(summary: dict[str, Any]) -> list[str]:
    """Per task: grown network i against its random partner i (paired) and the study's
    contrasts (unpaired), Holm over each task's tests."""
    rows = summary.get("task_comparisons") or []
    if not rows:
        return []
    out = [
        "<h3>Per-task comparisons</h3><table><tr><th class='l'>task</th>"
        "<th class='l'>metric</th><th class='l'>group</th><th class='l'>against</th>"
        "<th>test</th><th>effect [95 % CI]</th><th>p</th><th>p (Holm)</th><th>power</th>"
        "<th class='l'>favours</th></tr>"
    ]
    for c in rows:
        group, eff = comparison_cells(c)
        fav = c["favours"]
        cls = (
            "r"
            if fav not in ("neither", "grown", c["variant"])
            else ""
            if fav == "neither"
            else "g"
        )
        out.append(
            f"<tr><td class='l'>{html.escape(c['task'])}</td>"
            f"<td class='l'>{html.escape(c['label'])}</td><td class='l'>{html.escape(group)}"
            f"</td><td class='l'>{html.escape(c['grown_vs'])}</td><td>{c['test']}</td>"
            f"<td>{eff}</td><td>{_f(c.get('p'))}</td><td>{_f(c.get('p_holm'))}</td>"
            f"<td>{_f(c.get('power'))}</td><td class='l {cls}'>{html.escape(fav)}</td></tr>"
        )
    out.append(
        "</table><p>Paired (grown network i against the random network built like it): "
        "McNemar's exact test for rates, Wilcoxon signed-rank otherwise; the study's contrasts "
        "unpaired (Fisher's exact test). Holm over each task's rows. Power: of a rate test, to "
        f"detect a difference of {_f(summary.get('effect'))} at the sample size used and 0.05 / "
        "(the task's tests).</p>"
    )
    return out


def _edge(v: float | None) -> str:
    return "" if v is None else f"{v:g}"


class _Figures:
    """Draws figures into the page, keeping each failure (name, error) instead of raising."""

    def __init__(self) -> None:
        self.failed: list[str] = []

    def __call__(self, name: str, draw: Any, *args: Any) -> str:
        try:
            return f"<figure>{draw(*args)}</figure>"
        except Exception as exc:  # any drawing failure: the page is still written
            import matplotlib.pyplot as plt

            plt.close("all")
            self.failed.append(f"{name}: {type(exc).__name__}: {exc}")
            return (
                f"<p class='r'>Figure {html.escape(name)} could not be drawn: "
                f"{html.escape(type(exc).__name__)}: {html.escape(str(exc))}</p>"
            )


def write_study_report(
    path: str | Path, study: Any, rows: list[dict[str, Any]], summary: dict[str, Any]
) -> None:
    """Write the study's report page (rates, comparisons, distributions, settings).

    Raises:
        ReportError: after the page is written, when figures could not be drawn (named).
    """
    s = study.settings
    evaluations = list(study.evaluations)
    metrics = task_metrics(evaluations, tested=True)
    described = [m for m in task_metrics(evaluations, tested=False) if m.kind != "curve"]
    curves = [m for m in task_metrics(evaluations, tested=False) if m.kind == "curve"]
    figure = _Figures()
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>lmorph study {html.escape(study.name)}</title><style>{_STYLE}</style>"
        "</head><body>",
        f"<h1>lmorph study: {html.escape(study.name)}</h1>",
        f"<p>{len(rows)} networks: {s.networks} per family and variant; families "
        f"{', '.join(s.families)}; evaluations {', '.join(evaluations) or 'none'}; tasks "
        f"{', '.join(i.name for i in study.tasks) or 'none'}; seed {s.seed}; "
        f"fingerprint {study.fingerprint}.</p>",
    ]
    if summary.get("no_body_nmse"):
        plain = summary.get("no_body_plain_nmse", {})
        parts.append(
            f"<p>Benchmark readout: <b>{html.escape(str(summary.get('readout')))}</b> "
            "(docs/study.md). “No body” baselines (the same readout on the raw input), test "
            "NMSE: "
            + "; ".join(
                f"{html.escape(v)}: " + ", ".join(f"{k} {_f(x)}" for k, x in b.items())
                for v, b in summary["no_body_nmse"].items()
            )
            + "; with the plain readout: "
            + "; ".join(
                f"{html.escape(v)}: " + ", ".join(f"{k} {_f(x)}" for k, x in b.items())
                for v, b in plain.items()
            )
            + f". Noise levels: {', '.join(f'{x:g}' for x in summary.get('noise_levels', []))}"
            f" × median rest length; beat line {_f(summary.get('beat_ratio'))} × no body.</p>"
        )
    binary = [m.key for m in metrics if m.kind == "binary"]
    for variant in study.variants:
        fams = summary["families"][variant]
        parts.append(f"<h2>Variant {html.escape(variant)}</h2>")
        head = "".join(f"<th>{html.escape(f)}</th>" for f in fams)
        parts.append(f"<table><tr><th class='l'>metric</th>{head}</tr>")
        for m in metrics:
            cells = []
            for f in fams:
                e = fams[f][m.key]
                if m.kind == "binary":
                    cells.append(
                        f"<td>{e['k']}/{e['n']} = {_f(e['rate'])} "
                        f"[{_f(e['ci'][0])}, {_f(e['ci'][1])}]</td>"
                    )
                else:
                    failed = f" ({e['missing']} failed)" if e["missing"] else ""
                    cells.append(
                        f"<td>{_f(e['median'])} [{_f(e['q1'])}, {_f(e['q3'])}]{failed}</td>"
                    )
            parts.append(f"<tr><td class='l'>{html.escape(m.label)}</td>{''.join(cells)}</tr>")
        for m in described:
            cells = []
            for f in fams:
                e = fams[f].get(m.key) or {}
                if m.kind == "binary":
                    ci = e.get("ci") or [None, None]
                    cells.append(
                        f"<td>{e.get('k')}/{e.get('n')} = {_f(e.get('rate'))} "
                        f"[{_f(ci[0])}, {_f(ci[1])}]</td>"
                    )
                    continue
                cells.append(
                    f"<td>{_f(e.get('median'))} [{_f(e.get('q1'))}, {_f(e.get('q3'))}]</td>"
                )
            parts.append(
                f"<tr><td class='l'><i>{html.escape(m.label)}</i></td>{''.join(cells)}</tr>"
            )
        parts.append(
            "</table><p>Rates with 95 % Wilson intervals; continuous metrics: median "
            "[quartiles] of the finite values; in italics: described, not tested.</p>"
        )
        parts.append(
            "<table><tr><th class='l'>metric</th><th>grown vs</th><th>grown</th>"
            "<th>other</th><th>test</th><th>effect [95 % CI]</th><th>p</th>"
            "<th>p (Holm)</th><th class='l'>favours</th></tr>"
        )
        for c in summary["comparisons"]:
            if c["variant"] != variant:
                continue
            if c["test"] == "fisher_exact":
                eff = (
                    f"Δrate {_f(c['difference'])} [{_f(c['difference_ci'][0])}, "
                    f"{_f(c['difference_ci'][1])}]"
                )
            else:
                ci = c.get("delta_ci") or [None, None]
                eff = f"δ {_f(c['delta'])} [{_f(ci[0])}, {_f(ci[1])}]"
            fav = c["favours"]
            cls = "g" if fav == "grown" else "r" if fav != "neither" else ""
            parts.append(
                f"<tr><td class='l'>{html.escape(c['label'])}</td><td>{c['grown_vs']}</td>"
                f"<td>{_f(c['grown'])}</td><td>{_f(c['other'])}</td><td>{c['test']}</td>"
                f"<td>{eff}</td><td>{_f(c['p'])}</td><td>{_f(c.get('p_holm'))}</td>"
                f"<td class='l {cls}'>{fav}</td></tr>"
            )
        parts.append(
            "</table><p>Cliff's δ &gt; 0 and Δrate &gt; 0 favour grown; failed runs "
            "count as the worst value of a continuous metric.</p>"
        )
        parts.extend(_paired_table(summary, variant))
        parts.extend(_diagnostics_table(summary, variant))
        if binary:
            parts.append(figure(f"{variant}: rates", _rates_figure, summary, variant, binary))
        names = [(m.evaluation, m.key, m.label) for m in curves]
        if names:
            parts.append(figure(f"{variant}: noise curves", _noise_figure, summary, variant, names))
        for m in metrics:
            if m.kind == "continuous":
                parts.append(
                    figure(
                        f"{variant}: {m.key}",
                        _box_figure,
                        rows,
                        variant,
                        list(fams),
                        m.key,
                        m.label,
                    )
                )
    parts.extend(_primary_table(summary))
    parts.extend(_contrast_table(summary))
    parts.extend(_tasks_table(summary))
    parts.extend(_task_comparisons_table(summary))
    parts.append(
        "<h2>Study</h2><pre>"
        + html.escape(json.dumps(study.resolved(), indent=1))
        + "</pre></body></html>\n"
    )
    Path(path).write_text("".join(parts), encoding="utf-8")
    if figure.failed:
        raise ReportError(
            f"{path}: written, but {len(figure.failed)} figure(s) could not be drawn "
            "(summary.json and results.jsonl are complete): " + "; ".join(figure.failed)
        )
