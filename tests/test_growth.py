"""Growth: constraints (hypothesis), connectivity, determinism, ring sampling, paper example."""

from __future__ import annotations

import math
from itertools import combinations
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import stats

from lmorph.growth import ArmSection, GrowthSection, grow, grow_file, load_growth_file
from lmorph.lsystem import Module
from lmorph.network import FREE, INPUT

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper" / "growth.toml"


def W(text: str) -> tuple[Module, ...]:
    return tuple(Module(c, ()) for c in text)


def _segments_cross(p1, p2, q1, q2) -> bool:
    """Independent check: solve p1 + t(p2-p1) = q1 + u(q2-q1) for interior t, u."""
    r, s = np.subtract(p2, p1), np.subtract(q2, q1)
    den = r[0] * s[1] - r[1] * s[0]
    if abs(den) < 1e-15:
        return False
    d = np.subtract(q1, p1)
    t = (d[0] * s[1] - d[1] * s[0]) / den
    u = (d[0] * r[1] - d[1] * r[0]) / den
    eps = 1e-9
    return eps < t < 1 - eps and eps < u < 1 - eps


def check_network(net, growth: GrowthSection, arm: ArmSection) -> None:
    c = growth.constraints
    pos = net.positions
    # spring lengths (recomputed) and rest lengths
    L = np.hypot(*(pos[net.springs[:, 1]] - pos[net.springs[:, 0]]).T)
    lo, hi = c.spring_length
    assert np.all(L >= lo - 1e-9) and np.all(L <= hi + 1e-9)
    np.testing.assert_allclose(net.rest_length, L, rtol=1e-12)
    # distances between a free mass and any other mass
    for i, j in combinations(range(net.n_masses), 2):
        if net.kinds[i] == FREE or net.kinds[j] == FREE:
            assert math.dist(pos[i], pos[j]) >= c.min_mass_distance - 1e-9
    # degrees
    deg = np.zeros(net.n_masses, int)
    for a, b in net.springs:
        deg[a] += 1
        deg[b] += 1
    if c.max_springs_per_mass:
        assert deg.max(initial=0) <= c.max_springs_per_mass
    # angles between every two springs meeting at a mass
    for i in range(net.n_masses):
        nb = [b if a == i else a for a, b in net.springs if i in (a, b)]
        for x, y in combinations(nb, 2):
            u, v = pos[x] - pos[i], pos[y] - pos[i]
            ang = math.degrees(
                math.acos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))
            )
            assert ang >= c.min_angle_deg - 1e-6
    # region
    assert np.all(c.region_for(arm).contains(pos))
    # no spring joins two fixed masses, no duplicates
    ends = net.kinds[net.springs]
    assert not np.any((ends[:, 0] != FREE) & (ends[:, 1] != FREE))
    assert len({tuple(sorted(p)) for p in net.springs.tolist()}) == net.n_springs
    # crossings
    if c.no_crossings:
        for j, k in combinations(range(net.n_springs), 2):
            a, b = net.springs[j]
            p, q = net.springs[k]
            if {a, b} & {p, q}:
                continue
            assert not _segments_cross(pos[a], pos[b], pos[p], pos[q])
    # connectivity: every free mass reaches an input or anchor
    g = net.to_networkx()
    fixed = set(np.flatnonzero(net.kinds != FREE).tolist())
    for comp in nx.connected_components(g):
        assert comp & fixed


SYMBOLS = {
    "a": {"op": "mass", "r1": 1.0, "r2": 3.0},
    "f": {"op": "mass", "r1": 0.0, "r2": 2.5, "follow": False},
    "u": {"op": "mass", "r1": 1.0, "r2": 3.0, "link": False},
    "b": {"op": "spring", "r1": 1.0, "r2": 4.0},
    "c": {"op": "spring", "r1": 1.0, "r2": 4.0, "mode": "ring"},
    "d": {"op": "spring", "r1": 0.0, "r2": 6.0, "mode": "nearest", "fallback": "nearest"},
    "+": {"op": "turn", "angle_deg": 60.0, "jitter_deg": 20.0},
    "m": {"op": "move", "distance": 1.5},
    "j": {"op": "jump", "target": "next_input"},
    "k": {"op": "jump", "target": "anchor:0"},
    "[": {"op": "push"},
    "]": {"op": "pop"},
    "n": {"op": "noop"},
}

constraints = st.fixed_dictionaries(
    {
        "spring_length": st.tuples(st.floats(0.2, 1.5), st.floats(3.0, 12.0)).map(list),
        "min_mass_distance": st.floats(0.0, 1.0),
        "max_springs_per_mass": st.sampled_from([0, 2, 3, 4, 6]),
        "min_angle_deg": st.floats(0.0, 45.0),
        "no_crossings": st.booleans(),
        "region": st.sampled_from(
            [
                {"shape": "disc", "center": [0.0, 10.0], "radius": 14.0},
                {"shape": "box", "min": [-8.0, 0.0], "max": [6.0, 22.0]},
            ]
        ),
    }
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    cons=constraints,
    word=st.text(alphabet="aaaafubbbcdd+mjk[]n", min_size=40, max_size=160),
    seed=st.integers(0, 2**32 - 1),
)
def test_constraints_hold(cons, word, seed):
    arm = ArmSection()
    growth = GrowthSection.model_validate(
        {"symbols": SYMBOLS, "constraints": cons, "unmapped": "ignore"}
    )
    try:
        net = grow(W(word), arm, growth, seed)
    except Exception as exc:  # only the documented "every placement excluded" error is allowed
        from lmorph.errors import GrowthError

        assert isinstance(exc, GrowthError) and "exclude every placement" in str(exc)
        return
    check_network(net, growth, arm)
    sk, at = net.meta["skipped"], net.meta["attempted"]
    assert 0 <= sk["mass"] <= at["mass"] and 0 <= sk["spring"] <= at["spring"]
    placed = sum(1 for ch in word if ch in "afu") - sk["mass"]
    assert net.count(FREE) == placed - net.meta["pruned"]["mass"]


def test_determinism_and_seed_dependence():
    gf = load_growth_file(PAPER)
    a, b = grow_file(gf, seed=7), grow_file(gf, seed=7)
    assert a.to_json() == b.to_json()
    c = grow_file(gf, seed=8)
    assert not np.array_equal(a.positions, c.positions)


def test_placement_and_parameter_streams_are_separate():
    """Changing the spring ranges changes the parameters but not one position."""
    gf = load_growth_file(PAPER)
    other = gf.growth.model_copy(
        update={"springs": gf.growth.springs.model_copy(update={"k1": (5.0, 50.0)})}
    )
    w = W("abbabbabbabb")
    n1 = grow(w, gf.arm, gf.growth, 3)
    n2 = grow(w, gf.arm, other, 3)
    np.testing.assert_array_equal(n1.positions, n2.positions)
    np.testing.assert_array_equal(n1.k3, n2.k3)
    assert np.all((n2.k1 >= 5) & (n2.k1 <= 50))


def _ring_points(r1: float, r2: float, n: int, seed: int) -> np.ndarray:
    growth = GrowthSection.model_validate(
        {
            "start": [0.0, 1.0],
            "symbols": {"a": {"op": "mass", "r1": r1, "r2": r2, "follow": False}},
            "constraints": {
                "spring_length": [1e-9, math.inf],
                "min_mass_distance": 0.0,
                "region": {"shape": "disc", "center": [0.0, 1.0], "radius": 100.0},
            },
        }
    )
    net = grow(W("a" * n), ArmSection(), growth, seed)
    free = net.positions[net.kinds == FREE]
    assert len(free) == n
    return free - np.array([0.0, 1.0])


@pytest.mark.parametrize(("r1", "r2"), [(2.0, 4.0), (0.0, 3.0)])
def test_ring_sampling_uniform_by_area(r1, r2):
    d = _ring_points(r1, r2, 1500, seed=11)
    r = np.hypot(d[:, 0], d[:, 1])
    assert r.min() >= r1 - 1e-12 and r.max() <= r2 + 1e-12
    # uniform by area <=> r^2 uniform on [r1^2, r2^2]; the direction uniform on the circle
    assert stats.kstest(r**2, stats.uniform(r1**2, r2**2 - r1**2).cdf).pvalue > 1e-3
    phi = np.arctan2(d[:, 1], d[:, 0])
    assert stats.kstest(phi, stats.uniform(-np.pi, 2 * np.pi).cdf).pvalue > 1e-3
    # the same test rejects radii uniform on [r1, r2] (it has the power to see the difference)
    naive = np.random.default_rng(0).uniform(r1, r2, 1500)
    assert stats.kstest(naive**2, stats.uniform(r1**2, r2**2 - r1**2).cdf).pvalue < 1e-6


def test_parametric_module_overrides_ring():
    growth = GrowthSection.model_validate(
        {
            "start": [0.0, 1.0],
            "symbols": {
                "a": {"op": "mass", "r1": 1.0, "r2": 1.5, "follow": False},
                "c": {"op": "mass", "params": ["r2"], "follow": False},
            },
            "constraints": {"spring_length": [1e-9, math.inf], "min_mass_distance": 0.0},
        }
    )
    word = tuple(Module("a", (6.0, 7.0)) for _ in range(200))
    d = grow(word, ArmSection(), growth, 1).positions[5:] - np.array([0.0, 1.0])
    r = np.hypot(d[:, 0], d[:, 1])
    assert r.min() >= 6.0 and r.max() <= 7.0
    d2 = grow((Module("c", (2.5,)),) * 100, ArmSection(), growth, 1).positions[5:] - [0.0, 1.0]
    r2 = np.hypot(d2[:, 0], d2[:, 1])
    assert r2.min() >= 2.0 and r2.max() <= 2.5  # r1 keeps its default 2, r2 set to 2.5
    from lmorph.errors import GrowthError

    with pytest.raises(GrowthError, match=r"^word module 0 a\(5.0, 3.0\): r2: must be >= r1 \(5\)"):
        grow((Module("a", (5.0, 3.0)),), ArmSection(), growth, 1)


@pytest.mark.parametrize(
    ("module", "expect"),
    [
        (Module("a", (-1.0, 2.0)), "a(-1.0, 2.0): r1: Input should be greater than or equal to 0"),
        (Module("a", (1.0, 2.0, 400.0)), "a(1.0, 2.0, 400.0): spread_deg: Input should be less"),
        (Module("a", (1.0, 2.0, 90.0, 0.0)), "a(1.0, 2.0, 90.0, 0.0): m: Input should be greater"),
        (Module("a", (1.0, math.nan)), "a(1.0, nan): r2: Input should be greater than 0"),
        (Module("t", (math.inf,)), "t(inf): angle_deg: Input should be a finite number"),
        (Module("t", (1.0, -2.0)), "t(1.0, -2.0): jitter_deg: Input should be greater than or"),
        (Module("J", (1.5,)), "J(1.5): index: Input should be a valid integer"),
        (Module("J", (-1.0,)), "J(-1.0): index: Input should be greater than or equal to 0"),
        (Module("J", (4.0,)), "J(4.0): there is no input 4 (the arm has 4)"),
    ],
)
def test_bad_module_parameters_name_the_module_and_the_key(module, expect):
    """Module parameters are checked by the instruction's own schema; the error names both."""
    from lmorph.errors import GrowthError

    growth = GrowthSection.model_validate(
        {
            "symbols": {
                "a": {"op": "mass"},
                "t": {"op": "turn"},
                "J": {"op": "jump", "target": "input:0"},
            }
        }
    )
    word = (Module("a", (2.0, 3.0)), module)
    with pytest.raises(GrowthError) as info:
        grow(word, ArmSection(), growth, 1, source="g.toml")
    assert str(info.value).startswith(f"g.toml: word module 1 {expect}"), str(info.value)


def test_interpreter_moves_to_new_mass_and_jumps():
    growth = GrowthSection.model_validate(
        {
            "symbols": {
                "a": {"op": "mass", "r1": 2.0, "r2": 2.0},
                "J": {"op": "jump", "target": "input:3"},
            },
        }
    )
    net = grow(W("aaJa"), ArmSection(), growth, 5)
    p = net.positions
    # chain: input 0 -> m5 -> m6, then jump to input 3 -> m7; all links of length 2
    assert net.springs.tolist() == [[0, 5], [5, 6], [3, 7]]
    np.testing.assert_allclose(net.rest_length, 2.0)
    np.testing.assert_allclose(math.dist(p[3], p[7]), 2.0)


def test_push_pop_restore_state():
    growth = GrowthSection.model_validate(
        {
            "symbols": {
                "a": {"op": "mass", "r1": 3.0, "r2": 3.0},
                "[": {"op": "push"},
                "]": {"op": "pop"},
            },
            "constraints": {"min_mass_distance": 0.0},
        }
    )
    net = grow(W("a[a]a]"), ArmSection(), growth, 2)
    # the third mass grows from the first one again (the branch was popped)
    assert net.springs.tolist() == [[0, 5], [5, 6], [5, 7]]
    assert net.meta["empty_pops"] == 1


def test_pruning_counts_unattached_masses():
    growth = GrowthSection.model_validate(
        {
            "symbols": {"u": {"op": "mass", "r1": 2.0, "r2": 3.0, "link": False}},
        }
    )
    net = grow(W("uuu"), ArmSection(), growth, 0)
    assert net.count(FREE) == 0
    assert net.meta["pruned"] == {"mass": 3, "spring": 0}


def test_paper_example_counts():
    gf = load_growth_file(PAPER)
    net = grow_file(PAPER)
    assert (net.n_masses, net.n_springs) == (19, 43)
    assert net.count(INPUT) == 4 and net.count(FREE) == 14
    assert net.meta["skipped"] == {"mass": 0, "spring": 0}
    check_network(net, gf.growth, gf.arm)
    counts = [grow_file(gf, seed=s).n_springs for s in range(20)]
    assert sum(c == 43 for c in counts) >= 16  # the size is typical, not one lucky seed
    assert max(counts) <= 43


def test_spring_to_a_fixed_mass_and_fixed_ends():
    """`to` joins the current mass to a named input/anchor; two fixed ends need `fixed_ends`."""
    from lmorph.lsystem import parse_word
    from lmorph.network import ANCHOR

    arm = ArmSection.model_validate({"anchors": [[-6.0, 1.0], [2.0, 15.0]]})
    symbols = {
        "J": {"op": "jump", "target": "anchor:1"},
        "s": {"op": "spring", "to": "input:3", "fixed_ends": True},
        "t": {"op": "spring", "to": "input:2"},
    }
    growth = GrowthSection.model_validate({"symbols": symbols})
    net = grow(parse_word("Jst"), arm, growth, seed=1)
    assert net.n_springs == 1 and net.meta["skipped"]["spring"] == 1
    a, b = sorted(int(i) for i in net.springs[0])
    assert {net.kinds[a], net.kinds[b]} == {INPUT, ANCHOR}
    assert net.rest_length[0] == pytest.approx(np.hypot(*(net.positions[a] - net.positions[b])))


def test_the_instruction_registry_is_the_one_source():
    """Op names, the symbols' union, settable parameters and counters all come from OPS."""
    from lmorph.errors import ConfigError
    from lmorph.growth import parse_section
    from lmorph.growth.instructions import COUNTED, OP_NAMES, OPS, Op, register

    assert (
        OP_NAMES
        == tuple(OPS)
        == (
            "mass",
            "spring",
            "move",
            "turn",
            "jump",
            "push",
            "pop",
            "noop",
        )
    )
    assert COUNTED == ("mass", "spring")
    for name, cls in OPS.items():
        assert cls.NAME == name and cls.apply is not Op.apply
        op = GrowthSection.model_validate({"symbols": {"x": {"op": name}}}).symbols["x"]
        assert type(op) is cls
        assert all(p in cls.model_fields for p in cls.PARAMS), name
    with pytest.raises(RuntimeError, match="registered twice"):
        register(OPS["noop"])
    with pytest.raises(ConfigError, match=r"x\.op: unknown op 'grow' \(one of mass, spring, move"):
        parse_section(GrowthSection, {"symbols": {"x": {"op": "grow"}}}, "g.toml", "growth")
