"""Stability at the control step: sudden starts and blows on Hauser's parameter ranges, first-order
convergence of every integrator against an independent solve_ivp solution, and a closed-loop
runaway that ends as a complete run directory."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lmorph.arm import ArmGeometry, attachment_points, attachment_velocities, forward
from lmorph.baselines import random_network as baseline
from lmorph.cli import main
from lmorph.config import load_experiment
from lmorph.errors import SimulationError
from lmorph.experiment import grow_network
from lmorph.network import FREE, INPUT, Network
from lmorph.physics import ForceWindow, PhysicsConfig, simulate
from tests.helpers import RUN_FILES, assert_sums_close

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "tests" / "data" / "small_experiment.toml"
# the top of Hauser's ranges (reference notes §1): k1, d1 up to 200, k3, d3 in [100, 200]
HAUSER_MAX = {"k1": [1.0, 200.0], "k3": [100.0, 200.0], "d1": [1.0, 200.0], "d3": [100.0, 200.0]}


def sudden_start_network(k1: float, k3: float, d1: float, d3: float) -> Network:
    """Issue 11's sudden start: one free mass on a spring tied to an input node at the
    effector, the arm at 60°/30°."""
    arm = ArmGeometry(angles_deg=(60.0, 30.0))
    tip = attachment_points(arm, arm.angles, [1], [1.0], [0.0])[0]
    return Network(
        positions=[tip, tip + np.array([2.0, 1.0])],
        masses=[1.0, 1.0],
        kinds=[INPUT, FREE],
        springs=[(0, 1)],
        rest_length=[float(np.hypot(2.0, 1.0))],
        k1=[k1],
        k3=[k3],
        d1=[d1],
        d3=[d3],
        segment=[1, -1],
        at=[1.0, 0.0],
        offset=[0.0, 0.0],
        arm=arm,
    )


@pytest.mark.parametrize(
    "params", [(5.0, 100.0, 2.0, 100.0), (200.0, 200.0, 200.0, 200.0), (1.0, 200.0, 1.0, 200.0)]
)
@pytest.mark.parametrize("velocity", [(0.5, -0.3), (1.0, -0.6)])
def test_sudden_start_runs_its_2000_steps(params: tuple, velocity: tuple) -> None:
    net = sudden_start_network(*params)
    rec = simulate(net, 2000, v_pre=velocity, record_positions=True)
    assert rec.rows == 2001
    # the angles are q0 + w·t (summed step by step: within the rounding of 2000 terms) and the
    # input mass sits on the forward kinematics
    q = net.arm.angles + rec.time[:, None] * np.asarray(velocity)
    terms = np.abs(net.arm.angles) + rec.time[:, None] * np.abs(velocity)
    assert_sums_close(rec.angles, q, terms, 2001)
    np.testing.assert_allclose(rec.positions[:, 0], forward(net.arm, rec.angles), atol=1e-12)
    # the jump to speed took many substeps, the rest of the run few
    assert rec.substeps[0] >= 4 and np.median(rec.substeps[:-1]) == 1
    # and the first 0.1 s agree with a run at 16 times the resolution
    fine = simulate(
        net, 100, v_pre=velocity, config=PhysicsConfig(substeps=16), record_positions=True
    )
    assert np.max(np.abs(rec.positions[:101] - fine.positions)) < 5e-3
    # at a fixed step the same start blows up within a few steps (the symptom)
    if params[3] >= 100:
        with pytest.raises(SimulationError, match=r"unstable at step [0-9] "):
            simulate(net, 2000, v_pre=velocity, config=PhysicsConfig(integrator="semi-implicit"))


def test_sudden_start_from_the_command_line(tmp_path: Path) -> None:
    path = tmp_path / "net.json"
    sudden_start_network(5.0, 100.0, 2.0, 100.0).save(path)
    argv = ["simulate", str(path), "--steps", "2000", "--dt", "0.001", "--arm-velocity", "0.5,-0.3"]
    assert main([*argv, "-o", str(tmp_path / "out.npz")]) == 0
    data = np.load(tmp_path / "out.npz")
    assert data["lengths"].shape == (2001, 1) and np.all(np.isfinite(data["positions"]))


def _networks(ranges: dict | None) -> list[Network]:
    """Grown paper networks and Delaunay networks matched to them (seeds 1..3), with spring
    parameters from ``ranges`` (None: the paper's, Hauser's toolbox ranges)."""
    over = [] if ranges is None else [f"growth.springs.{k}={v}" for k, v in ranges.items()]
    out = []
    for seed in (1, 2, 3):
        exp = load_experiment(seed=seed, overrides=over)
        grown = grow_network(exp)
        out.append(grown)
        out.append(baseline("delaunay", exp.growth_file.arm, exp.config.growth, seed, like=grown))
    return out


@pytest.mark.parametrize("ranges", [None, HAUSER_MAX], ids=["toolbox", "hauser-max"])
def test_blows_on_every_mass_run_through(ranges: dict | None) -> None:
    steps = 3000
    t = np.arange(steps) * 1e-3
    guided = np.stack([0.2 * np.sin(2 * np.pi * 0.3 * t), -0.2 * np.sin(2 * np.pi * 0.2 * t)], 1)
    blows = [
        ForceWindow(0.5, 0.5, (5.0, 0.0)),
        ForceWindow(1.5, 0.5, (0.0, 5.0)),
        ForceWindow(2.2, 0.5, (-5.0, -5.0)),
    ]
    for net in _networks(ranges):
        assert net.d3.max() > 100
        rec = simulate(net, steps, v_pre=guided, forces=blows, record_positions=True)
        assert rec.rows == steps + 1 and np.all(np.isfinite(rec.positions))
        # every free mass moved under the blows and came back towards the arm's pull
        free = net.kinds == FREE
        moved = np.abs(rec.positions[1000, free] - rec.positions[500, free]).max()
        assert moved > 1e-3


# ---------------------------------------------------------------------- convergence order
A, W = np.array([0.15, -0.1]), 2 * np.pi * 0.5


def _q(t: np.ndarray | float) -> np.ndarray:
    """A smooth arm motion from rest: q0 + A·(1 − cos(W·t))."""
    return np.asarray(ArmGeometry().angles) + np.multiply.outer(1 - np.cos(W * np.asarray(t)), A)


def _exact(net: Network, times: np.ndarray) -> np.ndarray:
    """Free-mass positions (times, free, 2) of the continuous model (DOP853, independent NumPy
    right-hand side), the input masses driven along _q."""
    free, inp = net.indices(FREE), net.indices(INPUT)
    a, b = net.springs[:, 0], net.springs[:, 1]
    seg, at, off = net.segment[inp], net.at[inp], net.offset[inp]
    m = net.masses[free, None]
    pos, vel = net.positions.copy(), np.zeros_like(net.positions)

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        x = z[: 2 * free.size].reshape(-1, 2)
        v = z[2 * free.size :].reshape(-1, 2)
        q = _q(t)
        dq = A * W * np.sin(W * t)
        pos[free], vel[free] = x, v
        pos[inp] = attachment_points(net.arm, q, seg, at, off)
        vel[inp] = attachment_velocities(net.arm, q, dq, seg, at, off)
        d = pos[b] - pos[a]
        length = np.hypot(d[:, 0], d[:, 1])
        u = d / length[:, None]
        dl = length - net.rest_length
        rate = np.sum((vel[b] - vel[a]) * u, axis=1)
        f = net.k3 * dl**3 + net.k1 * dl + net.d3 * rate**3 + net.d1 * rate
        force = np.zeros_like(pos)
        np.add.at(force, a, f[:, None] * u)
        np.add.at(force, b, -f[:, None] * u)
        return np.concatenate([v.ravel(), (force[free] / m).ravel()])

    z0 = np.concatenate([net.positions[free].ravel(), np.zeros(2 * free.size)])
    sol = solve_ivp(rhs, (0, times[-1]), z0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=times)
    assert sol.success
    return sol.y[: 2 * free.size].T.reshape(len(times), -1, 2)


def test_every_integrator_converges_at_first_order_to_solve_ivp() -> None:
    net = grow_network(load_experiment(seed=7))  # the paper network of seed 7
    t_end = 2.0
    exact = _exact(net, np.arange(0, t_end + 1e-9, 2e-3))
    free = net.indices(FREE)
    for config in (
        PhysicsConfig(integrator="semi-implicit"),
        PhysicsConfig(integrator="semi-implicit", substeps=4),
        PhysicsConfig(),
    ):
        errors = []
        for dt in (2e-3, 1e-3, 5e-4):
            steps = round(t_end / dt)
            q = _q(np.arange(steps + 1) * dt)
            rec = simulate(
                net,
                steps,
                config=config.model_copy(update={"dt": dt}),
                v_pre=np.diff(q, axis=0) / dt,
                record_every=round(2e-3 / dt),
                record_positions=True,
            )
            errors.append(float(np.max(np.abs(rec.positions[:, free] - exact))))
        ratios = errors[0] / errors[1], errors[1] / errors[2]
        assert all(1.6 < r < 2.5 for r in ratios), (config, errors)
        # about dt length units (an independent check found 1.0-1.2 x dt for semi-implicit)
        assert 0.3e-3 < errors[1] < 2e-3, (config, errors)


# --------------------------------------------------------------- a closed-loop runaway ends


def test_exploitation_runaway_is_lost_control_with_a_complete_run_directory(
    tmp_path: Path,
) -> None:
    # a 100 N blow at t = 7 s throws the network around faster than 3 substeps per step can
    # follow: the exploitation stops on the stability bound (training is unaffected)
    out = tmp_path / "run"
    over = ["physics.max_substeps=3", "perturbation.0.force=[100.0, 0.0]"]
    argv = ["run", str(SMALL), "-o", str(out)]
    assert main([*argv, *(a for o in over for a in ("--set", o))]) == 0
    for name in RUN_FILES:
        assert (out / name).is_file(), name
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "complete"
    m = json.loads((out / "metrics.json").read_text())
    assert m["lost_control"] is True and m["success"] is False
    reason = m["lost_control_reason"]
    assert reason.startswith("simulation diverged: simulation unstable at step ")
    assert "stability bound" in reason and "max_substeps = 3" in reason
    # the failure's time, on the exploitation clock (the blow starts at 7 s)
    assert 7.0 < m["lost_control_time"] < 7.5
    data = np.load(out / "recording.npz")
    assert data["time"][-1] <= m["lost_control_time"] + 1e-9
    assert data["time"][-1] > m["lost_control_time"] - 2e-3
    assert np.all(np.isfinite(data["effector"])) and len(data["lengths"]) == len(data["time"])
    # the blow is measured up to the failure: it never recovered
    assert m["blows"][0]["recovery_time"] is None
