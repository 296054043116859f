"""The pre-registered primary family of a study: its tests, Holm within it, their power."""

from __future__ import annotations

import pytest
from scipy import stats

from lmorph.errors import ConfigError
from lmorph.study.config import build_study
from lmorph.study.primary import design_of, primary_family
from lmorph.study.stats import contrast_power, holm, mcnemar_exact, sample_size


def _study(**study: object):
    table = {
        "study": {
            "networks": 20,
            "families": ["grown", "uniform"],
            "primary": [["a/grown", "a/uniform"], ["a/grown", "b/grown"]],
            "effect": 0.3,
            "alpha": 0.01,
            "power": 0.8,
            **study,
        },
        "variant": [{"name": "a"}, {"name": "b"}],
    }
    return build_study(table, "p.toml")


def _rows(success: dict[str, list[bool]]) -> list[dict]:
    rows = []
    for group, outcomes in success.items():
        variant, family = group.split("/")
        for i, ok in enumerate(outcomes):
            rows.append({"variant": variant, "family": family, "index": i, "success": ok})
    return rows


def test_design_is_paired_only_within_a_variant_against_its_random_family() -> None:
    assert design_of("a/grown", "a/uniform") == "paired"
    assert design_of("a/delaunay", "a/grown") == "paired"
    assert design_of("a/grown", "b/grown") == "unpaired"
    assert design_of("a/uniform", "a/delaunay") == "unpaired"
    assert design_of("a/grown", "b/uniform") == "unpaired"


def test_the_primary_family_tests_holm_and_power() -> None:
    study = _study()
    a_grown = [True] * 16 + [False] * 4
    a_unif = [True] * 6 + [False] * 10 + [True] * 4  # pairs: 6 both, 10 grown only, 4 uniform only
    b_grown = [True] * 9 + [False] * 11
    rows = _rows(
        {"a/grown": a_grown, "a/uniform": a_unif, "b/grown": b_grown, "b/uniform": b_grown}
    )
    out = primary_family(study, rows)
    assert out is not None and out["tests_in_family"] == 2 and out["level_per_test"] == 0.005
    paired, unpaired = out["tests"]
    assert paired["design"] == "paired" and paired["test"] == "mcnemar_exact"
    assert (paired["grown_only"], paired["other_only"]) == (10, 4)
    assert paired["p"] == pytest.approx(mcnemar_exact(10, 4))
    assert paired["difference"] == pytest.approx(0.3)
    fisher = stats.fisher_exact([[16, 4], [9, 11]]).pvalue
    assert unpaired["design"] == "unpaired" and unpaired["p"] == pytest.approx(fisher)
    assert [t["p_holm"] for t in out["tests"]] == pytest.approx(holm([paired["p"], fisher]))
    assert all(t["significant"] == (t["p_holm"] < 0.01) for t in out["tests"])
    # power at the n used for effect 0.3 over the second group's rate, at alpha / m
    assert unpaired["power"] == pytest.approx(contrast_power("unpaired", 20, 9 / 20, 0.3, 0.005))
    assert paired["power"] == pytest.approx(
        contrast_power("paired", 20, 10 / 20, 0.3, 0.005, discordant=14 / 20)
    )
    assert unpaired["n_needed"] == sample_size("unpaired", 9 / 20, 0.3, 0.005, 0.8)
    assert (
        unpaired["power"]
        < 0.8
        <= contrast_power("unpaired", unpaired["n_needed"], 9 / 20, 0.3, 0.005)
    )


def test_no_primary_no_family_and_bad_primaries_are_named() -> None:
    assert primary_family(_study(primary=[]), []) is None
    with pytest.raises(
        ConfigError, match=r"p\.toml: study\.primary\[1\]: 'c/grown' is not a group"
    ):
        _study(primary=[["a/grown", "a/uniform"], ["a/grown", "c/grown"]])
    with pytest.raises(ConfigError, match=r"study\.primary_tasks\[0\]: 'circle' is not a task"):
        _study(primary_tasks=["circle"])
    # analysis, not rows: the fingerprint does not change with the primary family
    assert _study().fingerprint == _study(primary=[], alpha=0.05, effect=0.1).fingerprint
