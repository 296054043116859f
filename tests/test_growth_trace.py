"""The traced growth: the same network as grow(), and events that account for every part of it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lmorph.growth import (
    ArmSection,
    GrowthSection,
    grow,
    grow_traced,
    load_growth_file,
)
from lmorph.lsystem import Module, derive
from lmorph.network import FREE

ROOT = Path(__file__).resolve().parents[1]


def W(text: str) -> tuple[Module, ...]:
    return tuple(Module(c, ()) for c in text)


@pytest.mark.parametrize("seed", range(6))
def test_the_traced_network_is_the_grown_one_and_events_account_for_it(seed: int) -> None:
    grammar, arm, growth = load_growth_file(ROOT / "examples/paper/growth.toml")
    word = derive(grammar, seed=seed)[-1]
    net = grow(word, arm, growth, seed)
    trace = grow_traced(word, arm, growth, seed)
    assert json.dumps(trace.network.to_json()) == json.dumps(net.to_json())
    assert len(trace.events) == len(word)
    assert [e.index for e in trace.events] == list(range(len(word)))
    # every builder mass after the fixed ones was made by exactly one event, in order
    made = [e.new_mass for e in trace.events if e.new_mass is not None]
    n_fixed = len(arm.inputs) + len(arm.anchors)
    assert made == list(range(n_fixed, len(trace.positions)))
    springs = [p for e in trace.events for p in e.new_springs]
    assert [tuple(p) for p in trace.springs.tolist()] == springs
    # the network is the builder minus the pruned masses and their springs
    keep = trace.network_index >= 0
    np.testing.assert_array_equal(trace.positions[keep], net.positions)
    assert int((trace.spring_index >= 0).sum()) == net.n_springs
    for j, (a, b) in enumerate(trace.springs):
        k = trace.spring_index[j]
        if k >= 0:
            assert tuple(net.springs[k]) == (trace.network_index[a], trace.network_index[b])
    # a skipped instruction made nothing and says why; counts agree with the network's meta
    skipped = [e for e in trace.events if e.skipped and e.op in ("mass", "spring")]
    assert all(e.new_mass is None and not e.new_springs for e in skipped)
    counts = {op: sum(e.op == op for e in skipped) for op in ("mass", "spring")}
    assert counts == net.meta["skipped"]
    assert json.loads(json.dumps(trace.to_json()))["network"] == net.to_json()


def test_events_follow_the_interpreter() -> None:
    arm = ArmSection(inputs=[{"segment": 0, "at": 0.5}], anchors=[])
    growth = GrowthSection.model_validate(
        {
            "start": [5.0, 10.0],
            "symbols": {
                "F": {"op": "move", "distance": 2.0},
                "+": {"op": "turn", "angle_deg": 90.0},
                "[": {"op": "push"},
                "]": {"op": "pop"},
                "a": {"op": "mass", "r1": 1.0, "r2": 1.5, "follow": True},
            },
        }
    )
    trace = grow_traced(W("F+F[a]]"), arm, growth, seed=3)
    e = trace.events
    assert [x.op for x in e] == ["move", "turn", "move", "push", "mass", "pop", "pop"]
    np.testing.assert_allclose(e[0].after, (7.0, 10.0))
    assert e[1].heading_after == pytest.approx(90.0)
    np.testing.assert_allclose(e[2].after, (7.0, 12.0))
    assert e[4].ring == (1.0, 1.5) and e[4].new_mass == 1 and e[4].new_springs == ((0, 1),)
    assert 1.0 - 1e-9 <= np.hypot(*np.subtract(e[4].after, e[4].before)) <= 1.5 + 1e-9
    np.testing.assert_allclose(e[5].after, (7.0, 12.0))  # back to the pushed state
    assert e[6].skipped == "pop on an empty stack"
    assert trace.kinds[1] == FREE


def test_skip_reasons_name_the_constraint() -> None:
    arm = ArmSection(inputs=[{"segment": 0, "at": 0.5}], anchors=[])
    growth = GrowthSection.model_validate(
        {
            "symbols": {
                "a": {"op": "mass", "r1": 1.0, "r2": 2.0},
                "b": {"op": "spring", "r1": 10.0, "r2": 12.0},
            },
            "constraints": {"region": {"shape": "disc", "center": [0.0, 0.0], "radius": 100.0}},
            "max_tries": 20,
        }
    )
    trace = grow_traced(W("ab"), arm, growth, seed=1)
    assert trace.events[0].skipped is None
    assert trace.events[1].skipped == "no mass 10..12 from the current mass"
    crowded = GrowthSection.model_validate(
        {**growth.model_dump(), "constraints": {"max_springs_per_mass": 1}}
    )
    trace = grow_traced(W("aa"), arm, crowded, seed=1)
    assert trace.events[0].skipped is None
    assert trace.events[1].skipped == (
        "no placement in 20 tries: an end already has max_springs_per_mass springs ×20"
    )
    assert trace.network.meta["skipped"]["mass"] == 1
