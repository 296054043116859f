"""The paper's experiment (its documented seed), the tube training and the grown distance
sensors on populations of networks (the studies of docs/control.md), on the real physics; the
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


def test_the_documented_seed_reproduces_the_paper():
    # docs/control.md: the embedded default's seed grows the paper's 19 masses and 43 springs,
    # holds the circle for five free cycles at about 1 % of the radius and recovers from both
    # blows within a cycle and a half (paper, Fig. 3)
    from lmorph.config import load_experiment
    from lmorph.experiment import grow_network

    exp = load_experiment()
    assert exp.config.seed == 38
    net = grow_network(exp)
    m = run_control(net, exp.control, exp.physics, exp.config.seed).metrics.to_json()
    assert m["network"] == {"masses": 19, "springs": 43}
    # one seed of a closed loop: asserted with margins that the last bits of another CPU's
    # BLAS or libm cannot cross (the loop settles on a stable cycle; measured: recovery 2.8 s
    # and 0.5 s of the 15 s allowed, error 1.0 % of the radius, drift 0.027; under
    # NUMBA_CPU_NAME=generic OPENBLAS_CORETYPE=Prescott the training error differs in its last
    # bits, the free run's error by 2e-9 of itself, and the outcome is the same)
    assert _holds(m), m["lost_control_reason"]
    assert len(m["blows"]) == 2
    assert all(b["recovery_time"] <= 0.75 * m["trajectory"]["period"] for b in m["blows"])
    assert m["free_run"]["shape_error"]["rel_rmse"] < 0.03
    assert m["free_run"]["max_drift"] < 0.1


def _study(file: str, variants: list[str], tmp_path: Path, networks: int = 10) -> dict:
    """Rows by variant of a docs/control.md study file, on its first ``networks`` networks."""
    from lmorph.io.tomlio import load_toml
    from lmorph.study import build_study, run_study

    path = ROOT / "examples" / "control" / file
    table = load_toml(path)
    table["variant"] = [v for v in table["variant"] if v["name"] in variants]
    study = build_study(table, str(path), path.parent, overrides=[f"study.networks={networks}"])
    rows = run_study(study, tmp_path / file, progress=False, report=False).rows
    return {v: [r for r in rows if r["variant"] == v] for v in variants}


def _held_error(rows: list[dict]) -> float:
    return float(np.median([r["free_rel_rmse"] for r in rows if r["held_control"]]))


@pytest.mark.slow
def test_the_tube_training_holds_where_the_paper_loses_control(tmp_path):
    # docs/control.md: on the same networks the paper's training holds control on few of them
    # (5 % success over 20), the tube training of examples/improved/ on half (50 %)
    rows = _study("remedies.toml", ["paper", "improved"], tmp_path)
    paper, improved = (sum(r["success"] for r in rows[v]) for v in ("paper", "improved"))
    # a count over 10 networks with room for networks near their boundary (measured 0 and 7:
    # three networks may flip on another machine's last bits before this fails)
    assert improved >= paper + 4, (paper, improved)
    assert all(r["trained"] for r in rows["improved"])


@pytest.mark.slow
def test_ring_sensor_springs_hold_a_small_cycle(tmp_path):
    # docs/control.md, "Sensor springs": with eight grown distance sensors from a ring of
    # anchors (examples/anchored/) the same training holds on most networks and keeps the held
    # runs within a few per cent of the radius, where the tube training alone leaves about 15 %
    rows = _study("sensors.toml", ["improved", "ring2"], tmp_path)
    ring, improved = rows["ring2"], rows["improved"]
    # counts over 10 networks with room (measured 9 and 7; held errors 0.030 and 0.157)
    assert sum(r["success"] for r in ring) >= max(7, sum(r["success"] for r in improved))
    assert _held_error(ring) < 0.05 < _held_error(improved)
    assert all(r["springs"] > 43 for r in ring)  # the sensors grew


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


def test_the_anchored_example_is_the_ring_of_sensors_of_the_docs():
    # examples/anchored/experiment.toml is the "ring2" row of examples/control/sensors.toml
    from lmorph.config import load_experiment
    from lmorph.study import load_study

    study = load_study(ROOT / "examples" / "control" / "sensors.toml")
    example = load_experiment(ROOT / "examples" / "anchored" / "experiment.toml")
    ring = {**study.variants["ring2"], "seed": example.config.seed}
    assert example.raw == ring
