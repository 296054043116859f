"""The run report: one self-contained HTML page (figures inlined), readable offline."""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

#: The stylesheet of lmorph's HTML pages (run and study reports).
STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em;
       color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.92em; }
.wide { overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; }
figure img { max-width: 520px; border: 1px solid #eee; }
.ok { color: #176117; font-weight: bold; } .bad { color: #a11; font-weight: bold; }
"""


def _img(path: Path) -> str:
    mime = "image/gif" if path.suffix == ".gif" else "image/png"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:{mime};base64,{data}" alt="{html.escape(path.name)}">'


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list | tuple):
        return ", ".join(_fmt(v) for v in value)
    return html.escape(str(value))


def _table(rows: Sequence[Mapping[str, Any]]) -> str:
    if not rows:
        return "<p>none</p>"
    keys = list(rows[0].keys())
    head = "".join(f"<th>{html.escape(k)}</th>" for k in keys)
    body = "".join(
        "<tr>" + "".join(f"<td>{_fmt(r.get(k))}</td>" for k in keys) + "</tr>" for r in rows
    )
    return f"<div class='wide'><table><tr>{head}</tr>{body}</table></div>"


def write_report(
    path: str | Path,
    *,
    title: str,
    metrics: Mapping[str, Any],
    config_toml: str,
    meta: Mapping[str, Any],
    figures: Sequence[tuple[str, Path]],
    summary: Sequence[tuple[str, str]] = (),
) -> None:
    """Write the report page.

    Args:
        metrics: the run's metrics.json content.
        config_toml: the resolved configuration.
        figures: ``(caption, png or gif path)``, inlined as data URIs in this order.
        summary: ``(label, value)`` lines shown at the top.
    """
    lost = bool(metrics.get("lost_control"))
    verdict = (
        '<span class="bad">control lost</span>' if lost else '<span class="ok">control held</span>'
    )
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p>{verdict}</p>",
    ]
    if summary:
        parts.append("<table>")
        parts += [
            f"<tr><th class='l'>{html.escape(k)}</th><td class='l'>{html.escape(v)}</td></tr>"
            for k, v in summary
        ]
        parts.append("</table>")
    parts.append("<h2>Figures</h2>")
    for caption, fig in figures:
        if fig.exists():
            parts.append(
                f"<figure>{_img(fig)}<figcaption>{html.escape(caption)}</figcaption></figure>"
            )
    parts.append("<h2>Cycles</h2>" + _table(metrics.get("cycles", [])))
    parts.append("<h2>Blows</h2>" + _table(metrics.get("blows", [])))
    parts.append("<h2>Metrics</h2><pre>" + html.escape(json.dumps(metrics, indent=2)) + "</pre>")
    parts.append("<h2>Configuration</h2><pre>" + html.escape(config_toml) + "</pre>")
    parts.append("<h2>Run</h2><pre>" + html.escape(json.dumps(dict(meta), indent=2)) + "</pre>")
    parts.append("</body></html>\n")
    Path(path).write_text("".join(parts), encoding="utf-8")
