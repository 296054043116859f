"""A study's pre-registered primary family and the power of its tests (docs/study.md).

``study.primary`` names a few contrasts, decided before the run, each a pair of groups
``"variant/family"``: the primary family. Each is tested on the success rate of every task of
the study (``study.primary_tasks``, default all), Holm-corrected within the family, and
significant when ``p_holm < study.alpha``. A pair of one variant's grown networks and one of its
random families is **paired** (network i against its partner i: McNemar's exact test); any
other pair is **unpaired** (Fisher's exact test). Every other test of the summary is secondary.

Each primary test states its **power** at the sample size used, the power to detect a
success-rate difference ``study.effect`` over the second group's observed rate at level
α/m (m: the family's size; Holm's first step, a lower bound of its power), and the sample size
(per group, or pairs) at which that power reaches ``study.power``. A paired design's power
assumes the observed share of discordant pairs (at least the effect). The power of the
secondary rate tests (contrasts and grown-against-random comparisons) is stated at the sample
size used and their own family's α/m (α = 0.05).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from lmorph.study.evaluate import RANDOM_FAMILIES
from lmorph.study.stats import (
    compare_binary,
    compare_paired_binary,
    contrast_power,
    holm,
    sample_size,
)

if TYPE_CHECKING:
    from lmorph.study.config import Study

#: the level of the secondary families (``favours`` is decided at p_holm < 0.05)
SECONDARY_ALPHA = 0.05


def design_of(first: str, second: str) -> str:
    """``"paired"`` for one variant's grown networks against one of its random families
    (either order), else ``"unpaired"``."""
    v1, _, f1 = first.partition("/")
    v2, _, f2 = second.partition("/")
    fams = {f1, f2}
    if v1 == v2 and "grown" in fams and fams - {"grown"} <= set(RANDOM_FAMILIES) and f1 != f2:
        return "paired"
    return "unpaired"


def _outcomes(rows: list[dict[str, Any]], group: str, value: Any) -> dict[int, bool]:
    variant, _, family = group.partition("/")
    return {
        int(r["index"]): bool(value(r))
        for r in rows
        if r["variant"] == variant and r["family"] == family
    }


def primary_family(study: Study, rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """``summary["primary"]``: the primary family's tests with their power, or None when the
    study names none (module docstring)."""
    from lmorph.study.runner import task_rows

    s = study.settings
    if not s.primary:
        return None
    instances = [
        i for i in study.flat + study.tasks if not s.primary_tasks or i.name in s.primary_tasks
    ]
    tests: list[dict[str, Any]] = []
    for inst in instances:
        task = inst.task
        view = task_rows(rows, inst)
        for first, second in s.primary:
            a = _outcomes(view, first, lambda r, t=task: t.value(r, t.success))
            b = _outcomes(view, second, lambda r, t=task: t.value(r, t.success))
            design = design_of(first, second)
            entry: dict[str, Any] = {"task": inst.name, "first": first, "second": second}
            entry["design"] = design
            if design == "paired":
                order = sorted(set(a) & set(b))
                res: dict[str, Any] = compare_paired_binary(
                    [a[i] for i in order], [b[i] for i in order]
                )
                n = res["n_pairs"]
                entry.update(
                    test="mcnemar_exact",
                    n=n,
                    first_rate=(res["both"] + res["grown_only"]) / n if n else None,
                    second_rate=(res["both"] + res["other_only"]) / n if n else None,
                    discordant=(res["grown_only"] + res["other_only"]) / n if n else None,
                    **res,
                )
            else:
                k1, n1, k2, n2 = sum(a.values()), len(a), sum(b.values()), len(b)
                entry.update(
                    test="fisher_exact",
                    n=min(n1, n2),
                    n_first=n1,
                    n_second=n2,
                    first_rate=k1 / n1 if n1 else None,
                    second_rate=k2 / n2 if n2 else None,
                    **compare_binary(k1, n1, k2, n2),
                )
            tests.append(entry)
    m = len(tests)
    for t, ph in zip(tests, holm([t["p"] for t in tests]), strict=True):
        t["p_holm"] = ph
        t["significant"] = ph < s.alpha
        level = s.alpha / m
        ref = t["second_rate"] if t["second_rate"] is not None else 0.5
        disc = t.get("discordant")
        t["power"] = contrast_power(t["design"], t["n"], ref, s.effect, level, discordant=disc)
        t["n_needed"] = sample_size(t["design"], ref, s.effect, level, s.power, discordant=disc)
    return {
        "alpha": s.alpha,
        "effect": s.effect,
        "power_target": s.power,
        "tests_in_family": m,
        "level_per_test": s.alpha / m if m else None,
        "tests": tests,
    }


def secondary_power(comparisons: list[dict[str, Any]], effect: float) -> None:
    """Add ``power`` to each rate test of one secondary family (in place): the power to
    detect ``effect`` at the sample size used and α/m (:data:`SECONDARY_ALPHA`, m the
    family's tests)."""
    m = len([c for c in comparisons if c.get("p") is not None])
    if not m:
        return
    level = SECONDARY_ALPHA / m
    for c in comparisons:
        if c.get("test") == "fisher_exact" and c.get("other") is not None:
            n = min(int(c["n_grown"]), int(c["n_other"]))
            c["power"] = contrast_power("unpaired", n, c["other"], effect, level)
        elif c.get("test") == "mcnemar_exact" and c.get("n_pairs"):
            n = int(c["n_pairs"])
            ref = (c["both"] + c["other_only"]) / n
            disc = (c["grown_only"] + c["other_only"]) / n
            c["power"] = contrast_power("paired", n, ref, effect, level, discordant=disc)
