"""The paper's experiment (seed 7) and the improved configuration on the real physics; the
pose-only 'attractor' training target; the blow arrows of the trajectory figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lmorph.arm import forward, jacobian
from lmorph.control import TrajectorySection, guidance, make_trajectory, run_control
from lmorph.control.pipeline import attractor_targets

ROOT = Path(__file__).resolve().parents[1]


def _cycle():
    from lmorph.arm import ArmGeometry

    arm = ArmGeometry()
    traj = make_trajectory(TrajectorySection())
    dt = 1e-3
    g = guidance(arm, traj, 2000 + 10_000, dt)
    s = g.approach_steps
    return arm, traj, dt, g.angles[s : s + 10_001], g.v_pre[s : s + 10_000]


def test_attractor_targets_on_the_cycle_are_the_guided_velocities():
    arm, _, dt, cyc, v = _cycle()
    y = attractor_targets(arm, cyc, cyc[:-1], 1.0, dt)
    # J(θ)⁻¹ of the effector's forward difference = the joints' forward difference + O(dt)
    np.testing.assert_allclose(y, v, atol=1e-4)
    assert np.abs(v).max() > 0.1


@pytest.mark.parametrize("gain", [0.5, 2.0])
def test_attractor_targets_off_the_cycle_pull_radially_back(gain):
    # circle r = 4 around (0, 15), ccw, period 10 s: off the path at angle φ and radius ρ the
    # effector velocity must be the path's tangential velocity at φ plus gain·(4 − ρ) radially
    arm, _, dt, cyc, _ = _cycle()
    rng = np.random.default_rng(3)
    phi = rng.uniform(0, 2 * np.pi, 200)
    rho = 4.0 + rng.uniform(-0.6, 0.6, 200)
    c = np.array([0.0, 15.0])
    ur = np.column_stack([np.cos(phi), np.sin(phi)])
    ut = np.column_stack([-np.sin(phi), np.cos(phi)])
    from lmorph.arm import inverse

    q = inverse(arm, c + rho[:, None] * ur, "up")
    y = attractor_targets(arm, cyc, q, gain, dt)
    u = np.einsum("nij,nj->ni", jacobian(arm, q), y)
    expected = ut * (2 * np.pi * 4.0 / 10.0) + gain * (4.0 - rho)[:, None] * ur
    np.testing.assert_allclose(u, expected, atol=5e-3)
    np.testing.assert_allclose(forward(arm, q), c + rho[:, None] * ur, atol=1e-9)


def _run(experiment: str | None, seed: int):
    from lmorph.config import load_experiment
    from lmorph.growth import grow_file

    exp = load_experiment(experiment, seed=seed)
    net = grow_file(exp.growth_file, seed)
    return run_control(net, exp.control, exp.physics, seed)


def _holds(m: dict) -> bool:
    """Control held for 5 free cycles after the fade (no cycle lost, the run reached its end)
    and both blows recovered within one and a half cycles (the pipeline's ``success``)."""
    period = m["trajectory"]["period"]
    free_time = m["schedule"]["end"] - m["schedule"]["fade_time"]
    return (
        not m["lost_control"]
        and free_time >= 5 * period - 1e-6
        and m["success"]
        and all(
            b["recovery_time"] is not None and b["recovery_time"] <= 1.5 * period
            for b in m["blows"]
        )
    )


@pytest.mark.slow
@pytest.mark.skip(reason="TEMPORARY (issues 10/11): pinned seeds, replaced after the stream change")
def test_paper_seed_7_reproduces():
    m = _run(None, 7).metrics.to_json()
    assert m["network"] == {"masses": 19, "springs": 43}
    assert _holds(m), m["lost_control_reason"]
    assert len(m["blows"]) == 2
    assert m["free_run"]["shape_error"]["rel_rmse"] < 0.05
    assert m["free_run"]["max_drift"] < 0.2


@pytest.mark.slow
@pytest.mark.skip(reason="TEMPORARY (issues 10/11): pinned seeds, replaced after the stream change")
@pytest.mark.parametrize("seed", [1, 4])
def test_improved_configuration_holds_where_the_paper_fails(seed):
    # seeds where the paper's settings lose control in the free run (docs/control.md)
    improved = ROOT / "examples/improved/experiment.toml"
    paper = _run(None, seed).metrics.to_json()
    assert paper["lost_control"] and not _holds(paper)
    m = _run(improved, seed).metrics.to_json()
    assert _holds(m), m["lost_control_reason"]
    assert m["training"]["target"] == "attractor"


def test_blow_arrows_at_the_same_place_are_offset():
    from lmorph.control import BlowMetrics
    from lmorph.viz.control import blow_arrows

    t = np.arange(0, 30, 0.01)
    eff = np.column_stack([4 * np.cos(2 * np.pi * t / 10), 15 + 4 * np.sin(2 * np.pi * t / 10)])
    blows = [
        BlowMetrics(start, 0.5, (5.0, 0.0), None, None, None) for start in (5.0, 15.0, 25.0, 99.0)
    ]
    arrows = blow_arrows(t, eff, blows, 8.0)
    heads = [p for p, _ in arrows[:3]]
    # the first arrow points at the effector where the blow starts, along the force
    np.testing.assert_allclose(heads[0], eff[500], atol=1e-12)
    np.testing.assert_allclose(arrows[0][1], [2.0, 0.0])
    # the other two (same phase, later cycles) are moved apart, perpendicular to the force
    for i in range(3):
        for j in range(i):
            assert np.hypot(*(heads[i] - heads[j])) >= 0.15 * 8.0 - 1e-9
    np.testing.assert_allclose([h[0] for h in heads], heads[0][0], atol=1e-9)
    assert arrows[3] == (None, None)


def _with_ring_sensors(net):
    """The grown network plus 8 anchors on a circle of radius 2 around the path's centre (0, 15),
    each joined to input 3 (segment 1 at 0.9) by a spring between two driven masses: its length
    is the distance of that arm point from the anchor (bench/control_sweep.py, 'sensors')."""
    from lmorph.network import ANCHOR, INPUT

    a = np.column_stack(
        [2 * np.cos(np.arange(8) * np.pi / 4), 15 + 2 * np.sin(np.arange(8) * np.pi / 4)]
    )
    n, k = net.n_masses, len(a)
    target = int(net.indices(INPUT)[3])
    pos = np.vstack([net.positions, a])
    new = np.column_stack([n + np.arange(k), np.full(k, target)])
    fill = {
        f: np.concatenate([getattr(net, f), np.full(k, v)])
        for f, v in (("k1", 5.0), ("k3", 150.0), ("d1", 5.0), ("d3", 150.0))
    }
    return net.replace(
        positions=pos,
        masses=np.concatenate([net.masses, np.ones(k)]),
        kinds=np.concatenate([net.kinds, np.full(k, ANCHOR, np.int8)]),
        segment=np.concatenate([net.segment, np.full(k, -1)]),
        at=np.concatenate([net.at, np.zeros(k)]),
        offset=np.concatenate([net.offset, np.zeros(k)]),
        velocities=np.vstack([net.velocities, np.zeros((k, 2))]),
        ids=np.arange(n + k),
        springs=np.vstack([net.springs, new]),
        rest_length=np.concatenate([net.rest_length, np.hypot(*(pos[target] - a).T)]),
        **fill,
    )


@pytest.mark.slow
@pytest.mark.skip(reason="TEMPORARY (issues 10/11): pinned seeds, replaced after the stream change")
@pytest.mark.parametrize("seed", [2, 6])
def test_ring_sensor_springs_hold_a_small_cycle_where_improved_fails(seed):
    # seeds 2 and 6: the improved configuration alone loses control (docs/control.md); with the
    # ring of sensor springs and the same training it holds, recovers, and stays within a few
    # per cent of the radius (the improved configuration's held runs: about 8 %)
    from lmorph.config import load_experiment
    from lmorph.growth import grow_file

    exp = load_experiment(ROOT / "examples/improved/experiment.toml", seed=seed)
    base = grow_file(exp.growth_file, seed)
    assert not _holds(run_control(base, exp.control, exp.physics, seed).metrics.to_json())
    net = _with_ring_sensors(base)
    assert net.n_springs == base.n_springs + 8
    m = run_control(net, exp.control, exp.physics, seed).metrics.to_json()
    assert _holds(m), m["lost_control_reason"]
    assert m["free_run"]["shape_error"]["rel_rmse"] < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("seed", [6, 7])
def test_anchored_example_holds_a_small_cycle(seed):
    """examples/anchored/: eight grown distance sensors; holds, recovers, stays within 5 %."""
    from lmorph.config import load_experiment
    from lmorph.experiment import run_experiment

    exp = load_experiment(ROOT / "examples" / "anchored" / "experiment.toml", seed=seed)
    from lmorph.network import ANCHOR, INPUT

    result = run_experiment(exp, None, animation=False, progress=False)
    m, net = result.metrics, result.network
    assert m["success"] and not m["lost_control"]
    assert all(b["recovery_time"] is not None for b in m["blows"])
    assert m["free_run"]["shape_error"]["rel_rmse"] < 0.05
    # sensor springs: anchor to the input next to the effector (up to eight; the min angle
    # between springs at that input rejects some)
    kinds = net.kinds[net.springs]
    sensors = np.sum(((kinds == ANCHOR) & (kinds[:, ::-1] == INPUT)).any(axis=1))
    assert 4 <= sensors <= 8
