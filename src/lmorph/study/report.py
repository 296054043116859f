"""``report.html`` of a study: one self-contained page, figures inlined as PNG."""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path
from typing import Any

from lmorph.report import STYLE
from lmorph.study.stats import METRICS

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
        lo = [r - e[k]["ci"][0] for r, k in zip(rates, keys, strict=True)]
        hi = [e[k]["ci"][1] - r for r, k in zip(rates, keys, strict=True)]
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
    for body, fam in zip(parts["bodies"], names, strict=True):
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


def write_study_report(
    path: str | Path, study: Any, rows: list[dict[str, Any]], summary: dict[str, Any]
) -> None:
    """Write the study's report page (rates, comparisons, distributions, settings)."""
    s = study.settings
    metrics = [m for m in METRICS if m.evaluation in s.evaluations]
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>lmorph study {html.escape(study.name)}</title><style>{_STYLE}</style>"
        "</head><body>",
        f"<h1>lmorph study: {html.escape(study.name)}</h1>",
        f"<p>{len(rows)} networks: {s.networks} per family and variant; families "
        f"{', '.join(s.families)}; evaluations {', '.join(s.evaluations)}; seed {s.seed}; "
        f"fingerprint {study.fingerprint}.</p>",
    ]
    if summary.get("no_body_nmse"):
        parts.append(
            "<p>“No body” baselines (linear model on the raw input), test NMSE: "
            + "; ".join(
                f"{html.escape(v)}: " + ", ".join(f"{k} {_f(x)}" for k, x in b.items())
                for v, b in summary["no_body_nmse"].items()
            )
            + ".</p>"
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
        parts.append(
            "</table><p>Rates with 95 % Wilson intervals; continuous metrics: median "
            "[quartiles] of the finite values.</p>"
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
        if binary:
            parts.append(f"<figure>{_rates_figure(summary, variant, binary)}</figure>")
        for m in metrics:
            if m.kind == "continuous":
                parts.append(
                    f"<figure>{_box_figure(rows, variant, list(fams), m.key, m.label)}</figure>"
                )
    parts.append(
        "<h2>Study</h2><pre>"
        + html.escape(json.dumps(study.resolved(), indent=1))
        + "</pre></body></html>\n"
    )
    Path(path).write_text("".join(parts), encoding="utf-8")
