"""The study report never loses a result to a plotting error (issue 14)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lmorph.study.report import ReportError, _rates_figure, write_study_report
from lmorph.study.stats import wilson

ROOT = Path(__file__).resolve().parents[1]


def test_wilson_bounds_hold_their_rate_for_every_k_and_n_up_to_200():
    for n in range(1, 201):
        for k in range(n + 1):
            lo, hi = wilson(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0, (k, n, lo, hi)
        assert wilson(n, n)[1] == 1.0 and wilson(0, n)[0] == 0.0


def test_all_and_none_rates_render_for_every_n_up_to_200():
    """k/k and 0/k for every n ≤ 200 in one rates figure (400 bars with error bars): matplotlib
    refused a negative error bar when the Wilson bound rounded to 0.9999999999999998."""
    entry: dict = {"n": 200}
    keys = []
    for n in range(1, 201):
        for k in (0, n):
            key = f"r{n}_{k}"
            lo, hi = wilson(k, n)
            entry[key] = {"k": k, "n": n, "rate": k / n, "ci": [lo, hi]}
            keys.append(key)
    summary = {"families": {"v": {"grown": entry, "delaunay": entry}}}
    html = _rates_figure(summary, "v", keys)
    assert html.startswith('<img src="data:image/png;base64,')


def _small_study(tmp_path):
    from lmorph.study import load_study, run_study

    study = load_study(ROOT / "examples/study/small.toml", overrides=["study.networks=2"])
    result = run_study(study, tmp_path / "s", progress=False, report=False)
    return study, result


@pytest.mark.slow
def test_a_failing_figure_is_a_named_error_after_the_files_are_written(tmp_path, monkeypatch):
    import lmorph.study.report as report
    from lmorph.study.runner import summarize

    study, result = _small_study(tmp_path)
    summary = summarize(study, result.rows)

    def broken(*args, **kwargs):
        raise ValueError("'yerr' must not contain negative values")

    monkeypatch.setattr(report, "_rates_figure", broken)
    page = tmp_path / "report.html"
    with pytest.raises(ReportError, match=r"report\.html: written, but 1 figure\(s\).*rates"):
        write_study_report(page, study, result.rows, summary)
    text = page.read_text()
    assert "could not be drawn" in text and "NARMA-10 test NMSE" in text
    json.dumps(summary, allow_nan=False)  # the summary itself is complete


@pytest.mark.slow
def test_study_with_every_network_trained_writes_its_report(tmp_path):
    """The issue's reproduction: every network trains (rates k/k), the report is written."""
    study, result = _small_study(tmp_path)
    assert all(r["trained"] for r in result.rows)
    from lmorph.study import run_study

    run_study(study, tmp_path / "s", progress=False)  # resumes, then summary and report
    assert (tmp_path / "s" / "report.html").stat().st_size > 10_000
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["families"]["default"]["grown"]["trained"]["ci"][1] == 1.0
    assert "diagnostics" in summary and "all" in summary["diagnostics"]["default"]
