"""Statistics of a study: Wilson rates, Mann–Whitney U, Cliff's δ, paired tests, Holm.

Conventions (docs/study.md):

- A *binary* metric (``success``, ``held_control``, ``trained``) is a rate k/n with its Wilson
  score interval; grown and random are compared by Fisher's exact test, with the difference of
  rates and its Newcombe (hybrid Wilson score) interval.
- A *continuous* metric (errors, drift, recovery time, NMSE; lower is better) counts a missing
  value (the run failed: training diverged, a blow never recovered, a benchmark blew up) as
  the worst value, +inf, so every network counts and the tests compare populations, not
  survivors. Mann–Whitney U (two-sided, ``scipy.stats.mannwhitneyu``) and Cliff's δ, oriented
  so that **δ > 0 favours grown**: δ = P(grown better) − P(random better), ties counting half
  (δ = 1 − 2U/(n₁n₂) for a lower-is-better metric, U the grown sample's statistic), with a
  seeded percentile-bootstrap 95 % interval.
- Holm's step-down correction over all the tests of a summary (``p_holm``).

Paired analysis (random network *i* is built like grown network *i*, so the samples are
matched pairs, not independent):

- binary: **McNemar's exact test** (two-sided conditional binomial test on the discordant
  pairs b = grown only, c = random only: p = min(1, 2·P[Bin(b + c, ½) ≤ min(b, c)])); the
  difference of the paired proportions (b − c)/n with **Newcombe's square-and-add interval for
  paired proportions** (Newcombe 1998, Stat. Med. 17:2635, method 10: Wilson limits of both
  margins combined with the correlation estimate φ, corrected towards 0 by n/2 when
  ad − bc > 0, as in Fagerland, Lydersen & Laake 2014, Stat. Med. 33:2850);
- continuous: **Wilcoxon signed-rank** (two-sided, ``scipy.stats.wilcoxon``) on the pair
  differences d = other − grown (lower is better, so d > 0 favours grown), failures +inf as
  above: a pair where one run failed has |d| larger than every finite difference (all such
  pairs tie at the top ranks), a pair where both failed is a zero difference. Zero differences
  carry no direction and are dropped (Wilcoxon's convention, ``zero_method="wilcox"``; the
  analogue of McNemar using only discordant pairs). Effect size: the **matched-pairs
  rank-biserial correlation** r = (R₊ − R₋)/(R₊ + R₋) over the non-zero differences (Kerby
  2014), r > 0 favours grown, with a seeded percentile-bootstrap 95 % interval over pairs.
  The signed-rank test weighs differences by size, so the top-ranked failure pairs dominate it
  when failures are common; the **sign test** (exact binomial on the pairs grown wins against
  the pairs it loses, ``sign_p``) and the paired dominance (wins − losses)/pairs use only which
  network of a pair is better, the paired analogue of Cliff's δ, and are reported beside it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats as sst

if TYPE_CHECKING:
    from lmorph.tasks import MetricSpec

Z95 = 1.959963984540054


@dataclass(frozen=True)
class Metric:
    """A metric of the rows as the statistics see it: its key, label, kind (``"binary"``: a
    rate, ``"continuous"``: a number, ``"curve"``: a list per row), direction and task."""

    key: str
    label: str
    kind: str
    higher_is_better: bool
    evaluation: str
    spec: MetricSpec | None = field(default=None, compare=False, repr=False)

    def value(self, row: dict) -> Any:
        """The row's value (a derived metric computed from the row's fields)."""
        return row.get(self.key) if self.spec is None else self.spec.value(row)

    @classmethod
    def of(cls, task: str, spec: MetricSpec) -> Metric:
        kind = "binary" if spec.binary else "curve" if spec.kind == "curve" else "continuous"
        return cls(spec.name, spec.label, kind, spec.higher_is_better, task, spec)


def task_metrics(tasks: Sequence[str], *, tested: bool) -> list[Metric]:
    """The metrics the tasks ``tasks`` declare (:mod:`lmorph.tasks`), tested or described
    ones, in the registry's order of the tasks."""
    from lmorph import tasks as registry

    chosen = set(tasks)
    return [
        Metric.of(t.name, m)
        for t in registry.tasks()
        if t.name in chosen
        for m in t.metrics
        if m.tested == tested
    ]


def __getattr__(name: str) -> Any:
    # the names of earlier versions: every registered task's tested / described metrics
    from lmorph import tasks as registry

    if name in ("METRICS", "DESCRIBED"):
        return tuple(task_metrics(registry.names(), tested=name == "METRICS"))
    if name == "DIAGNOSTIC_BINS":
        return {k: v for t in registry.tasks() for k, v in t.diagnostic_bins.items()}
    raise AttributeError(name)


def row_value(row: dict, key: str) -> Any:
    """A row's value of a metric key, derived keys of the registered tasks included (e.g.
    ``pose_sensitivity_1``/``_2``/``_min`` of the closed loop)."""
    from lmorph import tasks as registry

    for t in registry.tasks():
        for m in t.metrics:
            if m.name == key and m.derive is not None:
                return m.derive(row)
        if key in t.derived:
            return t.derived[key](row)
    return row.get(key)


def binned_rates(
    values: Sequence[float | None], outcomes: Sequence[object], edges: Sequence[float]
) -> list[dict[str, object]]:
    """Rates of a binary outcome in bins of a value: (−inf, e0), [e0, e1), ..., [e_last, inf).

    Pairs with a missing value are left out. Each bin: ``lo``, ``hi`` (None for ±inf), ``k``,
    ``n``, ``rate`` (None when empty) and its Wilson ``ci``.
    """
    bounds = [-math.inf, *edges, math.inf]
    out: list[dict[str, object]] = []
    pairs = [(float(v), bool(o)) for v, o in zip(values, outcomes, strict=True) if v is not None]
    for lo, hi in itertools.pairwise(bounds):
        sel = [o for v, o in pairs if lo <= v < hi]
        k, n = sum(sel), len(sel)
        out.append(
            {
                "lo": None if math.isinf(lo) else lo,
                "hi": None if math.isinf(hi) else hi,
                "k": k,
                "n": n,
                "rate": k / n if n else None,
                "ci": list(wilson(k, n)),
            }
        )
    return out


def rank_correlation(
    values: Sequence[float | None], outcomes: Sequence[object]
) -> dict[str, float | int | None]:
    """Spearman's ρ between a value and a (binary) outcome, with its p, and the AUC: the
    probability that a network with the outcome has a *lower* value than one without (ties
    half; 0.5 = no relation). Pairs with a missing value are left out."""
    pairs = [
        (float(v), float(bool(o))) for v, o in zip(values, outcomes, strict=True) if v is not None
    ]
    n = len(pairs)
    out: dict[str, float | int | None] = {"n": n, "rho": None, "p": None, "auc": None}
    if n < 3:
        return out
    x = np.array([p[0] for p in pairs])
    y = np.array([p[1] for p in pairs])
    if np.all(x == x[0]) or np.all(y == y[0]):
        return out
    res = sst.spearmanr(x, y)
    pos, neg = x[y > 0], x[y == 0]
    # AUC of "lower value → outcome": P(pos < neg) + ½ P(tie) = (1 − δ)/2 with δ = Cliff's δ
    auc = (1.0 - cliffs_delta(pos, neg)) / 2.0
    out.update(rho=float(res.statistic), p=float(res.pvalue), auc=float(auc))
    return out


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n; (0, 1) when n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # clamped so that lo <= p <= hi exactly (rounding put 1 − ε above k/n = 1 before)
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def newcombe(k1: int, n1: int, k2: int, n2: int, z: float = Z95) -> tuple[float, float]:
    """Newcombe's hybrid score interval for p1 − p2 (his method 10)."""
    p1, p2 = (k1 / n1 if n1 else 0.0), (k2 / n2 if n2 else 0.0)
    l1, u1 = wilson(k1, n1, z)
    l2, u2 = wilson(k2, n2, z)
    d = p1 - p2
    return (
        d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2),
        d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2),
    )


def cliffs_delta(x: ArrayLike, y: ArrayLike) -> float:
    """P(x > y) − P(x < y) over all pairs (by ranks, O(n log n)); 0 for an empty sample."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        return 0.0
    ranks = sst.rankdata(np.concatenate([x, y]))
    u = ranks[: x.size].sum() - x.size * (x.size + 1) / 2  # pairs x > y, ties half
    return float(2 * u / (x.size * y.size) - 1)


def _prepare(values: Sequence[float | None], higher_is_better: bool) -> np.ndarray:
    """Values as "lower is better" floats, missing ones +inf (worst)."""
    sign = -1.0 if higher_is_better else 1.0
    return np.array([math.inf if v is None else sign * float(v) for v in values], dtype=np.float64)


def compare_continuous(
    grown: Sequence[float | None],
    other: Sequence[float | None],
    *,
    higher_is_better: bool = False,
    bootstrap: int = 2000,
    seed: int = 0,
) -> dict[str, float | int | list[float] | None]:
    """Mann–Whitney U and Cliff's δ (positive favours grown) of two samples; see module doc."""
    g = _prepare(grown, higher_is_better)
    o = _prepare(other, higher_is_better)
    out: dict[str, float | int | list[float] | None] = {
        "n_grown": int(g.size),
        "n_other": int(o.size),
    }
    if g.size == 0 or o.size == 0:
        return {**out, "u": None, "p": None, "delta": None, "delta_ci": None}
    # finite stand-in for +inf: ranks are all that matter, and they are unchanged
    both = np.concatenate([g, o])
    finite = both[np.isfinite(both)]
    big = (finite.max() + 1.0 + abs(finite.max())) if finite.size else 1.0
    g = np.where(np.isinf(g), big, g)
    o = np.where(np.isinf(o), big, o)
    if np.all(np.concatenate([g, o]) == g[0]):
        u, p = g.size * o.size / 2.0, 1.0
    else:
        res = sst.mannwhitneyu(g, o, alternative="two-sided", method="auto")
        u, p = float(res.statistic), float(res.pvalue)
    delta = -cliffs_delta(g, o)  # lower is better: δ = P(g < o) − P(g > o)
    rng = np.random.default_rng(seed)
    boots = np.empty(bootstrap)
    for b in range(bootstrap):
        boots[b] = -cliffs_delta(rng.choice(g, g.size), rng.choice(o, o.size))
    lo, hi = np.quantile(boots, [0.025, 0.975]) if bootstrap else (math.nan, math.nan)
    return {**out, "u": u, "p": p, "delta": delta, "delta_ci": [float(lo), float(hi)]}


def compare_binary(k1: int, n1: int, k2: int, n2: int) -> dict[str, float | list[float]]:
    """Fisher's exact test and the rate difference (grown − other) with Newcombe's interval."""
    p = float(sst.fisher_exact([[k1, n1 - k1], [k2, n2 - k2]]).pvalue) if n1 and n2 else 1.0
    diff = (k1 / n1 if n1 else 0.0) - (k2 / n2 if n2 else 0.0)
    return {"p": p, "difference": diff, "difference_ci": list(newcombe(k1, n1, k2, n2))}


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm–Bonferroni adjusted p-values, in the input order."""
    p = np.asarray(pvalues, dtype=np.float64)
    m = p.size
    order = np.argsort(p, kind="stable")
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adj[i] = running
    return adj.tolist()


def describe(values: Sequence[float | None]) -> dict[str, float | int | None]:
    """n, failures (missing), and median / quartiles / mean of the finite values."""
    finite = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    out: dict[str, float | int | None] = {"n": len(values), "missing": len(values) - finite.size}
    if finite.size:
        q1, med, q3 = np.quantile(finite, [0.25, 0.5, 0.75])
        out.update(median=float(med), q1=float(q1), q3=float(q3), mean=float(finite.mean()))
    else:
        out.update(median=None, q1=None, q3=None, mean=None)
    return out


# ---- paired analysis (network i of a random family is matched to grown network i)


def mcnemar_exact(b: int, c: int) -> float:
    """McNemar's exact (conditional binomial) two-sided p of b and c discordant pairs."""
    if b + c == 0:
        return 1.0
    return float(min(1.0, 2.0 * sst.binom.cdf(min(b, c), b + c, 0.5)))


def newcombe_paired(a: int, b: int, c: int, d: int, z: float = Z95) -> tuple[float, float]:
    """Newcombe's square-and-add interval for p₁ − p₂ of paired proportions (method 10).

    The 2×2 table of pairs: ``a`` both yes, ``b`` first only, ``c`` second only, ``d`` neither;
    p₁ = (a + b)/n, p₂ = (a + c)/n. φ = (ad − bc)/√((a+b)(c+d)(a+c)(b+d)), with ad − bc
    replaced by max(ad − bc − n/2, 0) when positive, and 0 when a margin is empty.
    """
    n = a + b + c + d
    if n == 0:
        return -1.0, 1.0
    p1, p2 = (a + b) / n, (a + c) / n
    l1, u1 = wilson(a + b, n, z)
    l2, u2 = wilson(a + c, n, z)
    margins = (a + b) * (c + d) * (a + c) * (b + d)
    cross = a * d - b * c
    if margins == 0:
        phi = 0.0
    else:
        num = max(cross - n / 2, 0.0) if cross > 0 else float(cross)
        phi = num / math.sqrt(margins)
    diff = p1 - p2
    lo = diff - math.sqrt(
        max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2)
    )
    hi = diff + math.sqrt(
        max(0.0, (u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2)
    )
    return max(-1.0, lo), min(1.0, hi)


def compare_paired_binary(
    grown: Sequence[object], other: Sequence[object]
) -> dict[str, float | int | list[float]]:
    """McNemar's exact test and the paired rate difference (grown − other), Newcombe's CI.

    ``grown[i]`` and ``other[i]`` are the outcomes of pair i (truthy: yes; None: a failed run,
    counted as no). Returns the table counts ``both``, ``grown_only`` (b), ``other_only`` (c),
    ``neither``, ``n_pairs``, ``p``, ``difference`` = (b − c)/n and ``difference_ci``.
    """
    if len(grown) != len(other):
        raise ValueError(f"paired samples differ in length: {len(grown)} and {len(other)}")
    g = [bool(v) for v in grown]
    o = [bool(v) for v in other]
    a = sum(x and y for x, y in zip(g, o, strict=True))
    b = sum(x and not y for x, y in zip(g, o, strict=True))
    c = sum(y and not x for x, y in zip(g, o, strict=True))
    n = len(g)
    d = n - a - b - c
    return {
        "n_pairs": n,
        "both": a,
        "grown_only": b,
        "other_only": c,
        "neither": d,
        "p": mcnemar_exact(b, c),
        "difference": (b - c) / n if n else 0.0,
        "difference_ci": list(newcombe_paired(a, b, c, d)),
    }


def paired_differences(
    grown: Sequence[float | None], other: Sequence[float | None], *, higher_is_better: bool = False
) -> np.ndarray:
    """Pair differences, shape (pairs,), oriented so that > 0 favours grown; failures ±inf.

    d = other − grown for a lower-is-better metric (None, a failed run, is +inf, the worst
    value); a pair where both runs failed gives 0, one failed run gives ±inf.
    """
    if len(grown) != len(other):
        raise ValueError(f"paired samples differ in length: {len(grown)} and {len(other)}")
    g = _prepare(grown, higher_is_better)
    o = _prepare(other, higher_is_better)
    with np.errstate(invalid="ignore"):
        d = o - g
    d[np.isinf(g) & np.isinf(o)] = 0.0  # both failed: inf − inf
    return d


def _rank_biserial_rows(d: np.ndarray) -> np.ndarray:
    """Matched-pairs rank-biserial r of each row of d (finite, shape (rows, pairs))."""
    a = np.abs(d)
    ranks = sst.rankdata(a, axis=1)
    zeros = (a == 0).sum(axis=1, keepdims=True)
    r = np.where(a > 0, ranks - zeros, 0.0)  # rank among the non-zero differences
    total = r.sum(axis=1)
    signed = (np.sign(d) * r).sum(axis=1)
    return np.divide(signed, total, out=np.zeros_like(total), where=total > 0)


def _finite_stand_in(d: np.ndarray) -> np.ndarray:
    finite = np.abs(d[np.isfinite(d)])
    big = 2.0 * finite.max() + 1.0 if finite.size else 1.0
    return np.where(np.isinf(d), np.sign(d) * big, d)


def rank_biserial_paired(d: ArrayLike) -> float:
    """(R₊ − R₋)/(R₊ + R₋): signed-rank sums of the non-zero differences d; 0 if none."""
    a = _finite_stand_in(np.asarray(d, dtype=np.float64))
    if a.size == 0:
        return 0.0
    return float(_rank_biserial_rows(a[None, :])[0])


def compare_paired_continuous(
    grown: Sequence[float | None],
    other: Sequence[float | None],
    *,
    higher_is_better: bool = False,
    bootstrap: int = 2000,
    seed: int = 0,
) -> dict[str, float | int | list[float] | None]:
    """Wilcoxon signed-rank test and rank-biserial r (> 0 favours grown) of matched pairs.

    ``grown[i]`` and ``other[i]`` are pair i; see the module doc for failures and zeros.
    Returns ``n_pairs``, ``grown_better``, ``other_better``, ``ties`` (pair counts),
    ``w_plus``/``w_minus`` (rank sums of the pairs grown / other is better in), ``p``,
    ``r`` and ``r_ci`` (percentile bootstrap over pairs, ``bootstrap`` resamples, ``seed``),
    the sign test's ``sign_p`` and ``dominance`` = (grown_better − other_better)/n_pairs.
    """
    d = _finite_stand_in(paired_differences(grown, other, higher_is_better=higher_is_better))
    nz = d[d != 0]
    better, worse = int((d > 0).sum()), int((d < 0).sum())
    out: dict[str, float | int | list[float] | None] = {
        "n_pairs": int(d.size),
        "grown_better": better,
        "other_better": worse,
        "ties": int((d == 0).sum()),
    }
    if d.size == 0:
        return {
            **out,
            "w_plus": None,
            "w_minus": None,
            "p": None,
            "r": None,
            "r_ci": None,
            "sign_p": None,
            "dominance": None,
        }
    out["sign_p"] = mcnemar_exact(better, worse)
    out["dominance"] = (better - worse) / d.size
    ranks = sst.rankdata(np.abs(nz))
    w_plus, w_minus = float(ranks[nz > 0].sum()), float(ranks[nz < 0].sum())
    if nz.size == 0:
        p = 1.0
    else:
        p = float(
            sst.wilcoxon(nz, zero_method="wilcox", alternative="two-sided", method="auto").pvalue
        )
    r = (w_plus - w_minus) / (w_plus + w_minus) if nz.size else 0.0
    if bootstrap:
        rng = np.random.default_rng(seed)
        boots = _rank_biserial_rows(d[rng.integers(0, d.size, (bootstrap, d.size))])
        lo, hi = np.quantile(boots, [0.025, 0.975])
        ci = [float(lo), float(hi)]
    else:
        ci = [math.nan, math.nan]
    return {**out, "w_plus": w_plus, "w_minus": w_minus, "p": p, "r": float(r), "r_ci": ci}


# ---- power of the exact tests (a pre-registered study's primary family, docs/study.md)
#
# The exact power of the tests the study runs, by enumeration of their outcomes under the
# assumed rates with scipy's binomial and hypergeometric distributions: Fisher's exact test
# (unpaired groups) rejects a table when its two-sided p (the probabilities of the tables of
# the same margins no more likely than it, as scipy.stats.fisher_exact computes it) is at most
# the level; McNemar's exact test (paired networks) when :func:`mcnemar_exact` of its discordant
# pairs is. Exact tests' power is a sawtooth in n: :func:`sample_size` is the least n at which
# it reaches the target.

#: the relative tolerance of "no more likely" in Fisher's two-sided p (scipy's)
_FISHER_RTOL = 1 + 1e-7


def fisher_power(n1: int, n2: int, p1: float, p2: float, alpha: float) -> float:
    """Power of Fisher's exact two-sided test at level ``alpha`` for groups of ``n1`` and
    ``n2`` with success probabilities ``p1`` and ``p2``."""
    if n1 < 1 or n2 < 1:
        return 0.0
    from scipy.special import gammaln

    k1, k2 = np.arange(n1 + 1), np.arange(n2 + 1)
    w1, w2 = sst.binom.pmf(k1, n1, p1), sst.binom.pmf(k2, n2, p2)
    lc1 = gammaln(n1 + 1) - gammaln(k1 + 1) - gammaln(n1 - k1 + 1)  # log C(n1, k)
    lc2 = gammaln(n2 + 1) - gammaln(k2 + 1) - gammaln(n2 - k2 + 1)
    # the tables of each margin (rows: total successes t; columns: k1 = x, k2 = t - x)
    t = np.arange(n1 + n2 + 1)[:, None]
    x = k1[None, :]
    valid = (t - x >= 0) & (t - x <= n2)
    lp = np.where(valid, lc1[x] + lc2[np.clip(t - x, 0, n2)], -np.inf)
    pmf = np.exp(lp - lp.max(axis=1, keepdims=True))
    pmf /= pmf.sum(axis=1, keepdims=True)
    # two-sided p of each table: the sum of its row's probabilities no larger than its own
    # (rows sorted, placed side by side 2 apart, so that one searchsorted serves them all)
    order = np.sort(pmf, axis=1)
    cum = np.cumsum(order, axis=1).ravel()
    shift = 2.0 * t
    at = np.searchsorted((order + shift).ravel(), (pmf * _FISHER_RTOL + shift).ravel(), "right")
    pvalue = cum[at - 1].reshape(pmf.shape)
    reject = valid & (pvalue <= alpha * (1 + 1e-12))
    rows, cols = np.nonzero(reject)
    hit = np.zeros((n1 + 1, n2 + 1))
    hit[cols, rows - cols] = 1.0
    return float(w1 @ hit @ w2)


def mcnemar_power(n: int, p10: float, p01: float, alpha: float) -> float:
    """Power of McNemar's exact two-sided test (:func:`mcnemar_exact`) at level ``alpha`` on
    ``n`` pairs whose discordant outcomes have probabilities ``p10`` (first only) and ``p01``
    (second only)."""
    pd = p10 + p01
    if n < 1 or pd <= 0:
        return 0.0
    q = p10 / pd
    # with d discordant pairs the test rejects b <= c(d) or b >= d - c(d), c(d) the largest b
    # with P[Bin(d, 1/2) <= b] <= alpha/2 (-1: none)
    d = np.arange(1, n + 1)
    c = sst.binom.ppf(alpha / 2, d, 0.5)
    c = np.where(sst.binom.cdf(c, d, 0.5) <= alpha / 2 * (1 + 1e-12), c, c - 1)
    c = np.where(c < d / 2, c, -1)  # the two tails never meet (p = 1 at the middle)
    tails = sst.binom.cdf(c, d, q) + sst.binom.sf(d - c - 1, d, q)
    tails = np.where(c >= 0, tails, 0.0)
    return float(np.sum(sst.binom.pmf(d, n, pd) * tails))


def contrast_power(
    design: str,
    n: int,
    reference: float,
    effect: float,
    alpha: float,
    *,
    discordant: float | None = None,
) -> float:
    """Power to detect a success-rate difference ``effect`` over ``reference`` (the second
    group's rate) at level ``alpha``: ``design = "unpaired"`` (Fisher, two groups of ``n``) or
    ``"paired"`` (McNemar, ``n`` pairs with discordance ``discordant``, the share of pairs that
    differ, at least ``effect``: p10 = (discordant + effect)/2, p01 = (discordant − effect)/2).
    A first rate above 1 is taken below the reference instead."""
    p2 = float(reference)
    p1 = p2 + effect if p2 + effect <= 1.0 else p2 - effect
    if design == "unpaired":
        return fisher_power(n, n, min(max(p1, 0.0), 1.0), p2, alpha)
    if design != "paired":
        raise ValueError(f"design is 'paired' or 'unpaired', got {design!r}")
    pd = max(float(discordant if discordant is not None else effect), effect)
    pd = min(pd, 1.0)
    return mcnemar_power(n, (pd + effect) / 2, (pd - effect) / 2, alpha)


def sample_size(
    design: str,
    reference: float,
    effect: float,
    alpha: float,
    power: float,
    *,
    discordant: float | None = None,
    most: int = 20_000,
) -> int | None:
    """The least n (per group, or pairs) at which :func:`contrast_power` reaches ``power``
    (a doubling, then a bisection, then a step back over the sawtooth); None when even
    ``most`` does not."""

    def ok(n: int) -> bool:
        return contrast_power(design, n, reference, effect, alpha, discordant=discordant) >= power

    hi = 8
    while not ok(hi):
        if hi >= most:
            return None
        hi = min(2 * hi, most)
    lo = hi // 2 if hi > 8 else 0
    while hi - lo > 1:  # ok(hi), and ok(lo) false or lo = 0
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    while hi > 1 and ok(hi - 1):  # the sawtooth: a smaller n may reach it too
        hi -= 1
    return hi
