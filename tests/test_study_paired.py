"""Paired study statistics (McNemar, Newcombe paired, Wilcoxon signed-rank, rank-biserial)
against published values, hand counts and brute-force second implementations."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sst

from lmorph.study import build_study, summarize
from lmorph.study.stats import (
    compare_paired_binary,
    compare_paired_continuous,
    mcnemar_exact,
    newcombe,
    newcombe_paired,
    paired_differences,
    rank_biserial_paired,
)
from tests.helpers import sum_rtol


def test_mcnemar_exact_known_values():
    # Cavo et al. (2012) in Fagerland, Lydersen & Laake (2014): b = 6, c = 16 discordant
    # pairs; exact conditional p = 2·Σ_{k≤6} C(22, k)/2²² = 2·110056/4194304 = 0.0525
    assert mcnemar_exact(6, 16) == pytest.approx(2 * 110056 / 2**22, rel=1e-12)
    assert mcnemar_exact(16, 6) == mcnemar_exact(6, 16)
    # Bentur et al. (2009): b = 1, c = 7: 2·(C(8, 0) + C(8, 1))/2⁸ = 18/256
    assert mcnemar_exact(1, 7) == pytest.approx(18 / 256, rel=1e-12)
    assert mcnemar_exact(0, 0) == 1.0 and mcnemar_exact(5, 5) == 1.0


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 40), st.integers(0, 40))
def test_mcnemar_exact_is_the_binomial_test(b, c):
    want = 1.0 if b + c == 0 else sst.binomtest(b, b + c, 0.5).pvalue
    assert mcnemar_exact(b, c) == pytest.approx(want, rel=1e-9)


def test_newcombe_paired_known_value():
    # Fagerland, Lydersen & Laake (2014), Cavo et al. table [[59, 6], [16, 80]]:
    # Newcombe square-and-add −0.0621 (−0.1186 to −0.0046)
    assert newcombe_paired(59, 6, 16, 80) == pytest.approx((-0.1186, -0.0046), abs=5e-5)


def test_newcombe_paired_without_correlation_is_the_unpaired_interval():
    """0 ≤ ad − bc ≤ n/2 sets φ = 0: the interval is Newcombe's unpaired one on the margins."""
    a, b, c, d = 10, 5, 20, 10  # ad − bc = 0
    n = a + b + c + d
    assert newcombe_paired(a, b, c, d) == pytest.approx(newcombe(a + b, n, a + c, n))


def test_paired_binary_table():
    g = [True, True, False, False, True, None]
    o = [False, True, True, False, False, False]
    res = compare_paired_binary(g, o)
    assert (res["both"], res["grown_only"], res["other_only"], res["neither"]) == (1, 2, 1, 2)
    assert res["difference"] == pytest.approx(1 / 6)
    assert res["p"] == pytest.approx(mcnemar_exact(2, 1))
    with pytest.raises(ValueError, match="differ in length"):
        compare_paired_binary([True], [True, False])


def _exact_signed_rank_p(d):
    """Two-sided exact p by enumerating all 2ⁿ sign patterns (distinct non-zero |d|)."""
    ranks = sst.rankdata(np.abs(d))
    n = len(d)
    mean = n * (n + 1) / 4
    obs = abs(ranks[np.asarray(d) > 0].sum() - mean)
    hits = sum(
        abs(sum(r for r, s in zip(ranks, signs, strict=True) if s) - mean) >= obs - 1e-9
        for signs in itertools.product([0, 1], repeat=n)
    )
    return hits / 2**n


def test_wilcoxon_known_values():
    # all five pairs favour grown: exact two-sided p = 2/2⁵, r = 1
    res = compare_paired_continuous([1, 2, 3, 4, 5], [2, 4, 6, 8, 10], bootstrap=0)
    assert res["p"] == pytest.approx(2 / 2**5)
    assert res["r"] == 1.0 and res["w_minus"] == 0.0 and res["w_plus"] == 15.0
    # mixed signs, distinct |d|: against brute-force enumeration
    other = [1.5, 0.0, 4.0, 2.0, 9.0, 5.8, 7.5, 12.0]
    grown = [1.0, 2.0, 1.0, 6.0, 4.0, 5.0, 0.5, 3.0]
    d = np.subtract(other, grown)
    res = compare_paired_continuous(grown, other, bootstrap=0)
    # SciPy's exact null distribution against the enumeration: a tail sum of at most
    # n(n+1)/2 + 1 positive terms
    assert res["p"] == pytest.approx(_exact_signed_rank_p(d), rel=sum_rtol(8 * 9 / 2 + 1))
    assert res["p"] == pytest.approx(sst.wilcoxon(other, grown, method="exact").pvalue)
    assert (res["grown_better"], res["other_better"], res["ties"]) == (6, 2, 0)


def test_failed_runs_in_pairs():
    """Failure vs a value: |d| above every finite one; both failed: a tie, dropped."""
    res = compare_paired_continuous([1.0, None, 3.0, 0.5], [None, None, 2.0, 0.7], bootstrap=0)
    # non-zero d: +inf (rank 3), −1 (rank 2), +0.2 (rank 1)
    assert (res["grown_better"], res["other_better"], res["ties"]) == (2, 1, 1)
    assert (res["w_plus"], res["w_minus"]) == (4.0, 2.0)
    assert res["r"] == pytest.approx(1 / 3)
    assert res["sign_p"] == pytest.approx(mcnemar_exact(2, 1))
    assert res["dominance"] == pytest.approx(1 / 4)
    d = paired_differences([1.0, None, None], [None, 2.0, None])
    assert d.tolist() == [math.inf, -math.inf, 0.0]
    # higher is better: the failure is still the worst value
    d = paired_differences([1.0, None], [None, 5.0], higher_is_better=True)
    assert d.tolist() == [math.inf, -math.inf]
    same = compare_paired_continuous([None, 1.0], [None, 1.0], bootstrap=10)
    assert same["p"] == 1.0 and same["r"] == 0.0 and same["r_ci"] == [0.0, 0.0]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-6, 6), min_size=1, max_size=14))
def test_rank_biserial_is_the_walsh_count(d):
    """Tukey: R₊ counts Walsh averages (dᵢ + dⱼ)/2 > 0 (i ≤ j, zeros dropped, exact ties of
    opposite sign counting half), so r = (#positive − #negative)/#Walsh averages."""
    nz = [x for x in d if x != 0]
    walsh = [(nz[i] + nz[j]) / 2 for i in range(len(nz)) for j in range(i, len(nz))]
    want = (sum(w > 0 for w in walsh) - sum(w < 0 for w in walsh)) / len(walsh) if walsh else 0
    assert rank_biserial_paired(d) == pytest.approx(want, abs=1e-12)


def test_bootstrap_interval_is_seeded_and_brackets():
    rng = np.random.default_rng(3)
    g = rng.normal(0.0, 1.0, 60)
    o = g + rng.normal(0.5, 1.0, 60)
    a = compare_paired_continuous(g.tolist(), o.tolist(), bootstrap=300, seed=5)
    b = compare_paired_continuous(g.tolist(), o.tolist(), bootstrap=300, seed=5)
    assert a == b
    assert a["r_ci"][0] < a["r"] < a["r_ci"][1]
    assert a["r"] > 0  # the partners are worse by 0.5 on average


def _row(family, index, success, err):
    return {
        "task": f"default/{family}/{index:05d}",
        "variant": "default",
        "family": family,
        "index": index,
        "seed": index,
        "network_seed": None,
        "masses": 19,
        "springs": 43,
        "error": None,
        "trained": True,
        "success": success,
        "held_control": success,
        "free_rel_rmse": err,
        "max_drift": err,
        "worst_recovery": err,
        "train_nrmse": err,
    }


def test_summary_pairs_by_index():
    """Grown i beats its partner i on the errors (grown errors i/100, partner i/100 + 0.5),
    though the samples overlap; successes: 12 grown-only and 2 random-only pairs. The rows
    are shuffled: pairing goes by index, not by order."""
    study = build_study({"study": {"networks": 30, "families": ["grown", "delaunay"]}}, "<test>")
    rows = [_row("grown", i, i < 14, i / 10) for i in range(30)]
    rows += [_row("delaunay", i, 12 <= i < 16, i / 10 + 0.5) for i in range(30)]
    order = np.random.default_rng(1).permutation(len(rows))
    s = summarize(study, [rows[k] for k in order])
    paired = {c["metric"]: c for c in s["paired_comparisons"]}
    assert len(s["comparisons"]) == len(s["paired_comparisons"])  # unpaired kept alongside
    succ = paired["success"]
    assert (succ["grown_only"], succ["other_only"]) == (12, 2)
    assert succ["test"] == "mcnemar_exact" and succ["favours"] == "grown"
    err = paired["free_rel_rmse"]
    d = [(i / 10 + 0.5) - i / 10 for i in range(30)]
    # the summary hands the same differences to SciPy (one code path): equal up to the rounding
    # of the n(n+1)/2 rank terms and of the normal tail at z (relative error ~ z²·that)
    n = len(d)
    z2 = (n * (n + 1) / 4) ** 2 / (n * (n + 1) * (2 * n + 1) / 24)  # the largest z², n pairs
    rel = sum_rtol(n * (n + 1) / 2) * (1 + z2)
    assert err["r"] == 1.0 and err["p"] == pytest.approx(sst.wilcoxon(d).pvalue, rel=rel)
    assert err["favours"] == "grown" and err["sign_p_holm"] >= err["sign_p"]
    unpaired = {c["metric"]: c for c in s["comparisons"]}["free_rel_rmse"]
    assert unpaired["delta"] < 0.5  # unpaired, the overlap hides what the pairs show
    ps = [c["p"] for c in s["paired_comparisons"]]
    assert all(c["p_holm"] >= c["p"] for c in s["paired_comparisons"])
    assert min(c["p_holm"] for c in s["paired_comparisons"]) == pytest.approx(
        min(1.0, len(ps) * min(ps))
    )


def test_report_shows_the_paired_table(tmp_path):
    from lmorph.study.report import write_study_report

    study = build_study({"study": {"networks": 6, "families": ["grown", "delaunay"]}}, "<test>")
    rows = [_row("grown", i, i < 4, i / 10) for i in range(6)]
    rows += [_row("delaunay", i, i == 5, None if i < 2 else i / 10 + 0.5) for i in range(6)]
    s = summarize(study, rows)
    write_study_report(tmp_path / "report.html", study, rows, s)
    page = (tmp_path / "report.html").read_text()
    assert "Paired: grown network i" in page and "mcnemar_exact" in page
    assert "wilcoxon_signed_rank" in page and "sign test p<sub>Holm</sub>" in page
    c = {c["metric"]: c for c in s["paired_comparisons"]}["free_rel_rmse"]
    assert (c["grown_better"], c["other_better"], c["ties"]) == (6, 0, 0)
