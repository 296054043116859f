"""Study statistics and benchmark generators against known answers and their definitions."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lmorph.study import build_study, summarize
from lmorph.study.stats import (
    cliffs_delta,
    compare_binary,
    compare_continuous,
    holm,
    newcombe,
    wilson,
)
from lmorph.tasks.benchmarks import (
    Schedule,
    no_body,
    product_of_sines,
    task_signals,
    volterra,
    volterra_kernel,
)
from tests.helpers import assert_close_conditioned


def test_wilson_known_values():
    # Newcombe (1998), Table I: 81/263 -> 0.2553 .. 0.3662; 15/148 -> 0.0624 .. 0.1605
    assert wilson(81, 263) == pytest.approx((0.2553, 0.3662), abs=5e-5)
    assert wilson(15, 148) == pytest.approx((0.0624, 0.1605), abs=5e-5)
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=5e-5)
    assert wilson(0, 0) == (0.0, 1.0)


def test_newcombe_known_value():
    # Newcombe (1998b), example (a): 56/70 - 48/80 = 0.2, method 10: 0.0524 .. 0.3339
    assert newcombe(56, 70, 48, 80) == pytest.approx((0.0524, 0.3339), abs=5e-5)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(0, 6), min_size=1, max_size=12),
    st.lists(st.integers(0, 6), min_size=1, max_size=12),
)
def test_cliffs_delta_is_the_pair_count(x, y):
    pairs = list(itertools.product(x, y))
    brute = (sum(a > b for a, b in pairs) - sum(a < b for a, b in pairs)) / len(pairs)
    assert cliffs_delta(x, y) == pytest.approx(brute, abs=1e-12)


def test_separated_samples():
    """Grown all better (lower) than random, 5 vs 5: δ = 1, exact two-sided p = 2/C(10,5)."""
    res = compare_continuous([1, 2, 3, 4, 5], [6, 7, 8, 9, 10], bootstrap=200)
    assert res["delta"] == 1.0
    assert res["p"] == pytest.approx(2 / math.comb(10, 5))
    assert res["delta_ci"] == [1.0, 1.0]
    worse = compare_continuous([6, 7, 8, 9, 10], [1, 2, 3, 4, 5], bootstrap=0)
    assert worse["delta"] == -1.0
    # higher is better flips the orientation
    assert (
        compare_continuous([6, 7, 8], [1, 2, 3], higher_is_better=True, bootstrap=0)["delta"] == 1.0
    )


def test_failures_rank_worst():
    """None (a failed run) is worse than every value: hand-counted pairs give δ = 5/9."""
    res = compare_continuous([1.0, 2.0, None], [None, None, 3.0], bootstrap=0)
    assert res["delta"] == pytest.approx(5 / 9)
    same = compare_continuous([None, None], [None, None], bootstrap=0)
    assert same["delta"] == 0.0 and same["p"] == 1.0


def test_fisher_and_holm():
    res = compare_binary(10, 10, 0, 10)
    # Fisher exact two-sided for the table [[10, 0], [0, 10]]: 2 / C(20, 10)
    assert res["p"] == pytest.approx(2 / math.comb(20, 10))
    assert res["difference"] == 1.0
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])


def _row(task, family, index, success, err):
    return {
        "task": task,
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


def test_summary_of_synthetic_rows():
    """40 grown rows (30 successes, errors 0..0.39) against 40 delaunay rows (10 successes,
    errors 1..1.39): the rates, intervals and directions are known."""
    study = build_study({"study": {"networks": 40, "families": ["grown", "delaunay"]}}, "<test>")
    rows = [_row(f"default/grown/{i:05d}", "grown", i, i < 30, i / 100) for i in range(40)]
    rows += [
        _row(f"default/delaunay/{i:05d}", "delaunay", i, i < 10, 1 + i / 100) for i in range(40)
    ]
    s = summarize(study, rows)
    g = s["families"]["default"]["grown"]["success"]
    assert (g["k"], g["n"], g["rate"]) == (30, 40, 0.75)
    assert g["ci"] == pytest.approx(list(wilson(30, 40)))
    med = s["families"]["default"]["delaunay"]["free_rel_rmse"]["median"]
    assert med == pytest.approx(1.195)
    comp = {c["metric"]: c for c in s["comparisons"]}
    assert comp["success"]["difference"] == pytest.approx(0.5)
    assert comp["success"]["favours"] == "grown"
    assert comp["free_rel_rmse"]["delta"] == 1.0
    assert comp["free_rel_rmse"]["favours"] == "grown"
    assert comp["trained"]["favours"] == "neither"  # 40/40 both
    assert all(c["p_holm"] >= c["p"] for c in s["comparisons"])


# ---- benchmark generators against their definitions (plain loops)


def _volterra_loop(s, dt):
    """y(t) = Σ_τ1 Σ_τ2 h(τ1, τ2) s(t − τ1) s(t − τ2), h = A·g(τ1)·g(τ2), A = dt."""
    taps = round(0.2 / dt) + 1
    g = [math.exp(-((j * dt - 0.1) ** 2) / (2 * 0.05**2)) for j in range(taps)]
    out = []
    for k in range(len(s)):
        acc = 0.0
        for a in range(min(taps, k + 1)):
            for b in range(min(taps, k + 1)):
                acc += dt * g[a] * g[b] * s[k - a] * s[k - b]
        out.append(acc)
    return np.array(out)


def test_product_of_sines():
    t = np.arange(50) * 1e-3
    want = [
        math.sin(2 * math.pi * 2.11 * x)
        * math.sin(2 * math.pi * 3.73 * x)
        * math.sin(2 * math.pi * 4.33 * x)
        for x in t
    ]
    # NumPy's sin against libm's: a few ulps of each factor (all within [-1, 1])
    assert_close_conditioned(product_of_sines(50, 1e-3), want, 1.0, 16)


def test_volterra_matches_definition():
    dt = 0.005  # 41 taps: the double sum stays cheap
    s = product_of_sines(300, dt)
    # the double sum's taps² terms against np.convolve, bounded by dt·(Σ_j |g_j·s_{k−j}|)²
    taps = round(0.2 / dt) + 1
    a = np.convolve(np.abs(s), volterra_kernel(dt))[: len(s)]
    assert_close_conditioned(volterra(s, dt), _volterra_loop(s, dt), dt * a * a, taps * taps + 8)


def test_task_signals_and_no_body():
    inp, y = task_signals("narma10", 20_000, 1e-3)
    assert abs(inp.mean()) < 1e-9 and inp.std() == pytest.approx(1.0)
    assert y.std() == pytest.approx(1.0)
    sched = Schedule.from_seconds(2.0, 12.0, 6.0, 1e-3)
    # reference.md: a linear model on the raw input gives ≈ 1 (NARMA) and ≈ 2 (Volterra)
    assert no_body("narma10", sched, 1e-3) == pytest.approx(1.0, abs=0.05)
    assert 1.5 < no_body("volterra", sched, 1e-3) < 2.5
    with pytest.raises(ValueError, match="unknown benchmark"):
        task_signals("narma2", 10, 1e-3)


# ---- power of the exact tests (the pre-registered primary family)


def test_fisher_power_is_the_rejection_probability_of_scipys_fisher_exact() -> None:
    # enumeration of every table with scipy's own test: the same rejection set, the same power
    from scipy.stats import binom, fisher_exact

    from lmorph.study.stats import fisher_power

    for n1, n2, p1, p2, alpha in [(9, 11, 0.8, 0.3, 0.05), (10, 10, 0.6, 0.4, 0.2)]:
        want = sum(
            binom.pmf(a, n1, p1) * binom.pmf(b, n2, p2)
            for a in range(n1 + 1)
            for b in range(n2 + 1)
            if fisher_exact([[a, n1 - a], [b, n2 - b]]).pvalue <= alpha
        )
        assert fisher_power(n1, n2, p1, p2, alpha) == pytest.approx(want, abs=1e-12)


def test_mcnemar_power_is_the_rejection_probability_of_mcnemar_exact() -> None:
    from scipy.stats import multinomial

    from lmorph.study.stats import mcnemar_exact, mcnemar_power

    n, p10, p01, alpha = 14, 0.3, 0.1, 0.05
    want = 0.0
    for b in range(n + 1):
        for c in range(n + 1 - b):
            if mcnemar_exact(b, c) <= alpha:
                want += multinomial.pmf([b, c, n - b - c], n, [p10, p01, 1 - p10 - p01])
    assert mcnemar_power(n, p10, p01, alpha) == pytest.approx(want, abs=1e-12)


def test_power_agrees_with_scipys_monte_carlo_power() -> None:
    # scipy.stats.power simulates the test: within 4 standard errors of 300 resamples
    from scipy import stats

    from lmorph.study.stats import fisher_power

    rng = np.random.default_rng(1)

    def fisher(x, y, axis=-1):
        k1, k2 = x.sum(axis=axis), y.sum(axis=axis)
        n1, n2 = x.shape[axis], y.shape[axis]
        return np.array(
            [
                stats.fisher_exact([[a, n1 - a], [b, n2 - b]]).pvalue
                for a, b in zip(k1.ravel(), k2.ravel(), strict=True)
            ]
        ).reshape(k1.shape)

    res = stats.power(
        fisher,
        (lambda size: rng.random(size) < 0.7, lambda size: rng.random(size) < 0.35),
        (12, 12),
        significance=0.05,
        n_resamples=300,
        vectorized=True,
    )
    exact = fisher_power(12, 12, 0.7, 0.35, 0.05)
    se = np.sqrt(exact * (1 - exact) / 300)
    assert abs(float(res.power) - exact) < 4 * se


def test_sample_size_is_the_least_n_that_reaches_the_power() -> None:
    from lmorph.study.stats import contrast_power, sample_size

    for design, disc in (("unpaired", None), ("paired", 0.3)):
        n = sample_size(design, 0.5, 0.3, 0.05, 0.8, discordant=disc)
        assert n is not None
        assert contrast_power(design, n, 0.5, 0.3, 0.05, discordant=disc) >= 0.8
        assert contrast_power(design, n - 1, 0.5, 0.3, 0.05, discordant=disc) < 0.8
    # 0.8 against 0.6 at 0.05 and 80 %: the normal approximation's 82 per group; Fisher's
    # exact test, conservative, a little more; a paired design with 30 % discordant pairs fewer
    n = sample_size("unpaired", 0.6, 0.2, 0.05, 0.8)
    assert n is not None and 82 <= n <= 100
    paired = sample_size("paired", 0.6, 0.2, 0.05, 0.8, discordant=0.3)
    assert paired is not None and paired < n
    assert sample_size("unpaired", 0.5, 0.01, 0.05, 0.99, most=64) is None
