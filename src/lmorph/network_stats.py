"""Statistics of a :class:`~lmorph.network.Network`: counts, lengths, degrees, angles, extent.

>>> stats = network_stats(net)            # a plain dict (JSON-ready)
>>> print(format_stats(stats))            # one screen of text
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lmorph.limits import MAX_CROSSING_TESTS
from lmorph.network import ANCHOR, FREE, INPUT, KIND_NAMES, Network
from lmorph.planar import angles_at_masses, count_crossings, crossing_tests

#: "long" springs: longer than 0.7 of an arm segment (the paper's "airy" network).
DEFAULT_LONG = 7.0


def _summary(v: np.ndarray) -> dict[str, float | None]:
    if v.size == 0:
        return {"min": None, "median": None, "mean": None, "max": None}
    return {
        "min": float(v.min()),
        "median": float(np.median(v)),
        "mean": float(v.mean()),
        "max": float(v.max()),
    }


def network_stats(
    net: Network, long_threshold: float = DEFAULT_LONG, max_crossing_tests: int | None = None
) -> dict[str, Any]:
    """Statistics of a network at its creation positions.

    Returns a dict with ``masses`` (total and per kind), ``springs`` (total and per pair of end
    kinds such as ``"free-input"``), ``length`` (min/median/mean/max, a 10-bin ``histogram``
    with ``edges``, ``share_longer`` than ``long_threshold``), ``degree`` (per kind summary, a
    ``histogram`` {degree: count}, ``share_above_3``), ``angles`` (smallest angle between
    springs meeting at each mass: overall ``min`` and per-mass summary, degrees), ``extent``
    (bounding box and size), ``connected`` (free masses without a path to an input or anchor)
    and ``crossings`` (pairs of springs that cross; None when that would test more than
    ``max_crossing_tests`` pairs, by default :data:`lmorph.limits.MAX_CROSSING_TESTS`).
    """
    limit = MAX_CROSSING_TESTS if max_crossing_tests is None else max_crossing_tests
    kinds = net.kinds
    masses = {"total": net.n_masses, **{KIND_NAMES[k]: net.count(k) for k in (FREE, INPUT, ANCHOR)}}
    ends = np.sort(kinds[net.springs].astype(np.int64), axis=1).reshape(-1, 2)
    codes, counts_ = np.unique(ends[:, 0] * 3 + ends[:, 1], return_counts=True)
    pair_counts = {
        f"{KIND_NAMES[int(c) // 3]}-{KIND_NAMES[int(c) % 3]}": int(k)
        for c, k in zip(codes, counts_, strict=True)
    }
    lengths = net.lengths()
    if lengths.size:
        hist, edges = np.histogram(lengths, bins=10)
        length_hist = {"counts": hist.tolist(), "edges": edges.tolist()}
    else:
        length_hist = {"counts": [], "edges": []}
    deg = net.degrees()
    degree = {KIND_NAMES[k]: _summary(deg[kinds == k].astype(float)) for k in (FREE, INPUT, ANCHOR)}
    values, counts = np.unique(deg, return_counts=True)
    gaps = angles_at_masses(net.positions, net.springs)
    min_gap = np.array([g.min() for g in gaps if g.size])
    pos = net.positions
    lo, hi = (pos.min(axis=0), pos.max(axis=0)) if net.n_masses else (np.zeros(2), np.zeros(2))
    unattached = _unattached_free(net)
    return {
        "generator": net.meta.get("generator"),
        "seed": net.meta.get("seed"),
        "masses": masses,
        "springs": {"total": net.n_springs, **dict(sorted(pair_counts.items()))},
        "length": {
            **_summary(lengths),
            "threshold": float(long_threshold),
            "share_longer": float(np.mean(lengths > long_threshold)) if lengths.size else 0.0,
            "histogram": length_hist,
        },
        "degree": {
            "all": _summary(deg.astype(float)),
            **degree,
            "histogram": {int(v): int(c) for v, c in zip(values, counts, strict=True)},
            "share_above_3": float(np.mean(deg > 3)) if deg.size else 0.0,
        },
        "angles": {
            "min": float(min_gap.min()) if min_gap.size else None,
            "per_mass_min": _summary(min_gap),
        },
        "extent": {"min": lo.tolist(), "max": hi.tolist(), "size": (hi - lo).tolist()},
        "unattached_free": int(unattached),
        "crossings": (
            count_crossings(net.positions, net.springs)
            if crossing_tests(net.n_springs) <= limit
            else None
        ),
        "skipped": net.meta.get("skipped"),
    }


def _unattached_free(net: Network) -> int:
    """Free masses with no path of springs to an input or anchor."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = net.n_masses
    if n == 0:
        return 0
    a, b = net.springs[:, 0], net.springs[:, 1]
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    anchored = np.zeros(label.max() + 1, dtype=bool)
    anchored[label[net.kinds != FREE]] = True
    return int(np.count_nonzero((net.kinds == FREE) & ~anchored[label]))


def _f(x: float | None, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def format_stats(stats: dict[str, Any]) -> str:
    """A one-screen text summary of :func:`network_stats`."""
    m, s, ln, dg, an, ex = (
        stats[k] for k in ("masses", "springs", "length", "degree", "angles", "extent")
    )
    pairs = ", ".join(f"{k} {v}" for k, v in s.items() if k != "total")
    hist = " ".join(f"{k}:{v}" for k, v in dg["histogram"].items())
    lines = [
        f"network: {stats.get('generator') or '?'} (seed {stats.get('seed')})",
        f"masses   {m['total']}  (free {m['free']}, input {m['input']}, anchor {m['anchor']})",
        f"springs  {s['total']}  ({pairs or 'none'})",
        f"length   min {_f(ln['min'])}  median {_f(ln['median'])}  mean {_f(ln['mean'])}  "
        f"max {_f(ln['max'])};  longer than {ln['threshold']:g}: {100 * ln['share_longer']:.0f}%",
        f"degree   mean {_f(dg['all']['mean'])}  max {_f(dg['all']['max'])};  "
        f"more than 3 springs: {100 * dg['share_above_3']:.0f}% of masses",
        f"         histogram (degree:masses) {hist}",
        f"         mean per kind: free {_f(dg['free']['mean'])}, input {_f(dg['input']['mean'])}, "
        f"anchor {_f(dg['anchor']['mean'])}",
        f"angles   smallest between springs at a mass {_f(an['min'])} deg;  per-mass smallest "
        f"median {_f(an['per_mass_min']['median'])} deg",
        f"extent   x {ex['min'][0]:.3g}..{ex['max'][0]:.3g}, "
        f"y {ex['min'][1]:.3g}..{ex['max'][1]:.3g}"
        f"  ({ex['size'][0]:.3g} x {ex['size'][1]:.3g})",
        f"checks   unattached free masses {stats['unattached_free']}, crossing spring pairs "
        + (
            str(stats["crossings"])
            if stats["crossings"] is not None
            else f"not counted (more than lmorph.limits.MAX_CROSSING_TESTS = "
            f"{MAX_CROSSING_TESTS:,} pairs to test)"
        ),
    ]
    if isinstance(stats.get("skipped"), dict) and stats["skipped"]:  # meta is free-form
        sk = stats["skipped"]
        lines.append(f"skipped  mass {sk.get('mass', 0)}, spring {sk.get('spring', 0)}")
    return "\n".join(lines)
