"""Statistics of a study: rates with Wilson intervals, Mann–Whitney U, Cliff's δ, Holm.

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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats as sst

Z95 = 1.959963984540054


@dataclass(frozen=True)
class Metric:
    """A metric of the rows: its key, label, kind and which direction is better."""

    key: str
    label: str
    kind: str  # "binary" or "continuous"
    higher_is_better: bool
    evaluation: str


METRICS: tuple[Metric, ...] = (
    Metric("success", "success (held control, every blow recovered)", "binary", True,
           "closed_loop"),
    Metric("held_control", "held control (never lost)", "binary", True, "closed_loop"),
    Metric("trained", "trained (training run stable)", "binary", True, "closed_loop"),
    Metric("free_rel_rmse", "free-run shape RMSE / radius", "continuous", False, "closed_loop"),
    Metric("max_drift", "largest cycle drift", "continuous", False, "closed_loop"),
    Metric("worst_recovery", "slowest blow recovery, s", "continuous", False, "closed_loop"),
    Metric("train_nrmse", "training NRMSE", "continuous", False, "closed_loop"),
    Metric("narma10_nmse", "NARMA-10 test NMSE", "continuous", False, "narma10"),
    Metric("volterra_nmse", "Volterra test NMSE", "continuous", False, "volterra"),
)


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n; (0, 1) when n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def newcombe(k1: int, n1: int, k2: int, n2: int, z: float = Z95) -> tuple[float, float]:
    """Newcombe's hybrid score interval for p1 − p2 (his method 10)."""
    p1, p2 = (k1 / n1 if n1 else 0.0), (k2 / n2 if n2 else 0.0)
    l1, u1 = wilson(k1, n1, z)
    l2, u2 = wilson(k2, n2, z)
    d = p1 - p2
    return (d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2),
            d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2))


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
    a = np.array([math.inf if v is None else float(v) for v in values], dtype=np.float64)
    return -a if higher_is_better and a.size else a


def compare_continuous(grown: Sequence[float | None], other: Sequence[float | None], *,
                       higher_is_better: bool = False, bootstrap: int = 2000,
                       seed: int = 0) -> dict[str, float | int | list[float] | None]:
    """Mann–Whitney U and Cliff's δ (positive favours grown) of two samples; see module doc."""
    g = _prepare(grown, higher_is_better)
    o = _prepare(other, higher_is_better)
    out: dict[str, float | int | list[float] | None] = {"n_grown": int(g.size),
                                                        "n_other": int(o.size)}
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
