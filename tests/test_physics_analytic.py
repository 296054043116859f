"""The kernel against analytic results: oscillators, energy, damping, Duffing, the arm."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lmorph.arm import attachment_points, attachment_velocities, forward
from lmorph.network import ANCHOR, FREE, INPUT, Network
from lmorph.physics import (
    PhysicsConfig,
    Readout,
    angular_momentum,
    mechanical_energy,
    simulate,
)
from lmorph.physics.kernel import gauss
from lmorph.physics.reference import gauss_np
from tests.helpers import (
    assert_close_conditioned,
    assert_sums_close,
    one_spring,
    random_network,
    smooth_velocity,
)


def _crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times of upward zero crossings, linearly interpolated."""
    i = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])


def _chunks(net: Network, total: int, chunk: int, **kw):
    """States every ``chunk`` steps (with velocities), by continuing from each final state."""
    states, rec = [], None
    for _ in range(total // chunk):
        rec = simulate(net, chunk, initial=None if rec is None else rec.final, **kw)
        states.append(rec.final)
    return states


@pytest.mark.parametrize(("k", "m"), [(4.0, 1.0), (25.0, 2.0)])
def test_linear_spring_period(k: float, m: float) -> None:
    dt = 1e-4
    net = one_spring(k1=k, mass=m, rest=2.0, x0=2.3)
    rec = simulate(net, 60_000, config=PhysicsConfig(dt=dt), record_positions=True)
    x = rec.positions[:, 1, 0] - 2.0
    period = np.mean(np.diff(_crossings(rec.time, x)))
    omega = np.sqrt(k / m)
    discrete = 2 * np.pi / (np.arccos(1 - omega**2 * dt**2 / 2) / dt)  # symplectic Euler
    assert period == pytest.approx(discrete, rel=1e-6)
    assert period == pytest.approx(2 * np.pi * np.sqrt(m / k), rel=1e-5)
    # and the mass stays on the spring's axis
    assert np.all(rec.positions[:, 1, 1] == 0.0)


def test_energy_stays_bounded_without_damping() -> None:
    net = random_network(3, n_free=25, arm=False, anchors=4, damping=False)
    rng = np.random.default_rng(0)
    vel = np.where((net.kinds == FREE)[:, None], rng.normal(0, 0.5, (net.n_masses, 2)), 0.0)
    net = net.replace(velocities=vel)
    config = PhysicsConfig(dt=1e-3)
    e0 = mechanical_energy(net, simulate(net, 0).final, config)["total"]
    energies = np.array(
        [
            mechanical_energy(net, s, config)["total"]
            for s in _chunks(net, 40_000, 500, config=config)
        ]
    )
    assert np.max(np.abs(energies - e0)) < 5e-3 * e0
    # no drift: the last quarter wanders no further than the first
    q = len(energies) // 4
    assert np.max(np.abs(energies[-q:] - e0)) < 2 * np.max(np.abs(energies[:q] - e0)) + 1e-4 * e0


@pytest.mark.parametrize(("d1", "m"), [(0.2, 1.0), (1.0, 2.0)])
def test_linear_damping_decay_rate(d1: float, m: float) -> None:
    dt = 1e-4
    net = one_spring(k1=9.0, d1=d1, mass=m, rest=2.0, x0=2.5)
    rec = simulate(net, 100_000, config=PhysicsConfig(dt=dt), record_positions=True)
    x = rec.positions[:, 1, 0] - 2.0
    peaks = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1
    slope = np.polyfit(rec.time[peaks], np.log(x[peaks]), 1)[0]
    # symplectic Euler: the update matrix has determinant 1 - h·d1/m, so amplitudes decay
    # by sqrt(1 - h·d1/m) per step; continuous time: exp(-d1·t/(2m))
    assert slope == pytest.approx(np.log(1 - dt * d1 / m) / (2 * dt), rel=2e-3)
    assert slope == pytest.approx(-d1 / (2 * m), rel=2e-3)


def test_duffing_oscillator_matches_solve_ivp() -> None:
    k1, k3, d1, d3, m, rest = 3.0, 150.0, 1.5, 120.0, 1.0, 2.0

    def rhs(_t: float, z: np.ndarray) -> list[float]:
        dl, v = z[0] - rest, z[1]
        return [v, -(k3 * dl**3 + k1 * dl + d3 * v**3 + d1 * v) / m]

    t_end = 2.0
    sol = solve_ivp(
        rhs, (0, t_end), [2.4, 0.3], method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True
    )
    errors = []
    for dt in (1e-4, 1e-5):
        steps = round(t_end / dt)
        net = one_spring(k1=k1, k3=k3, d1=d1, d3=d3, mass=m, rest=rest, x0=2.4, v0=0.3)
        rec = simulate(
            net, steps, config=PhysicsConfig(dt=dt), record_every=100, record_positions=True
        )
        exact = sol.sol(rec.time)[0]
        errors.append(np.max(np.abs(rec.positions[:, 1, 0] - exact)))
    assert errors[1] < 2e-5
    assert 5 < errors[0] / errors[1] < 20  # first order in dt


@pytest.mark.parametrize("arm", ["kinematic", "dynamic"])
def test_input_masses_follow_forward_kinematics(arm: str) -> None:
    net = random_network(4)
    config = PhysicsConfig(arm=arm)
    rec = simulate(
        net, 1500, config=config, v_pre=smooth_velocity(1500, amp=0.1), record_positions=True
    )
    geom = net.arm
    inp = net.indices(INPUT)
    seg, at, off = net.segment[inp], net.at[inp], net.offset[inp]
    assert np.ptp(rec.angles[:, 1]) > 1e-3
    for row in range(0, rec.rows, 50):
        expect = attachment_points(geom, rec.angles[row], seg, at, off)
        np.testing.assert_allclose(rec.positions[row, inp], expect, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rec.effector, forward(geom, rec.angles), rtol=0, atol=1e-12)
    final = rec.final
    np.testing.assert_allclose(
        final.velocities[inp],
        attachment_velocities(geom, final.angles, final.omega, seg, at, off),
        rtol=0,
        atol=1e-12,
    )
    anchors = net.kinds == ANCHOR
    assert np.all(rec.positions[:, anchors] == net.positions[anchors])


def test_guided_arm_tracks_its_velocity_table() -> None:
    net = random_network(5)
    steps, dt = 1000, 1e-3
    vp = smooth_velocity(steps, amp=0.1)
    rec = simulate(net, steps, v_pre=vp)
    # exact: the guided arm copies its table into the command and the joint rates (no arithmetic)
    np.testing.assert_array_equal(rec.command[:-1], vp)
    np.testing.assert_array_equal(rec.omega[1:], vp)
    # the angles are running sums of dt·ω (the kernel adds step by step, or substep by substep)
    expect = net.arm.angles + np.concatenate([[[0, 0]], np.cumsum(dt * vp, axis=0)])
    terms = np.abs(net.arm.angles) + np.concatenate([[[0, 0]], np.cumsum(np.abs(dt * vp), axis=0)])
    assert_sums_close(rec.angles, expect, terms, steps + 1)
    sub = simulate(net, steps, v_pre=vp, config=PhysicsConfig(substeps=4))
    assert_sums_close(sub.angles, expect, terms, 4 * steps + 1)


def test_faded_command_and_sensor_noise() -> None:
    net = random_network(6)
    steps = 600
    rng = np.random.default_rng(1)
    readout = Readout(1e-3 * rng.standard_normal((2, net.n_springs)), np.array([0.01, -0.02]))
    vp = smooth_velocity(steps)
    lam = np.linspace(1.0, 0.0, steps)
    clean = simulate(net, steps, v_pre=vp, lam=lam, readout=readout)
    w, b = readout.weights, readout.bias
    expect = lam[:, None] * vp + (1 - lam[:, None]) * (clean.lengths[:-1] @ w.T + b)
    # the kernel's readout sum (spring order) against BLAS: bounded by its absolute terms
    n = net.n_springs + 4

    def terms(lengths):
        return lam[:, None] * np.abs(vp) + (1 - lam[:, None]) * (
            np.abs(lengths) @ np.abs(w).T + np.abs(b)
        )

    assert_sums_close(clean.command[:-1], expect, terms(clean.lengths[:-1]), n)
    sigma, seed = 0.3, 5
    noisy = simulate(net, steps, v_pre=vp, lam=lam, readout=readout, sensor_noise=sigma, seed=seed)
    from lmorph.physics.simulation import noise_key

    key = noise_key(seed)
    springs = np.arange(net.n_springs)
    noise = np.array([gauss_np(key, i, springs) for i in range(steps)])
    expect = lam[:, None] * vp + (1 - lam[:, None]) * (
        (noisy.lengths[:-1] + sigma * noise) @ w.T + b
    )
    # plus the generators' difference (below): at most 16·eps·8.65 per number
    noisy_terms = terms(np.abs(noisy.lengths[:-1]) + sigma * 8.65)
    assert_sums_close(noisy.command[:-1], expect, noisy_terms, n + 16)
    # the kernel's generator equals the NumPy one (libm's log and cos against NumPy's: within
    # their rounding, r·(a few eps) with r = sqrt(−2·ln u1) at most sqrt(2·ln 2⁵⁴) = 8.65)
    # and is standard normal
    assert_close_conditioned(gauss(key, 3, 4), noise[3, 4], 8.65, 16)
    z = noise.ravel()
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1) < 0.02
    assert abs(np.mean(z**4) - 3) < 0.15


def test_joint_limits_stop_the_arm() -> None:
    net = random_network(7)
    for arm in ("kinematic", "dynamic"):
        config = PhysicsConfig(arm=arm, joint_limits_deg=((80.0, 92.0), (-3.0, 3.0)))
        rec = simulate(net, 2000, config=config, v_pre=(0.05, -0.08))
        deg = np.degrees(rec.angles)
        assert deg[:, 0].max() == pytest.approx(92.0) and deg[:, 0].max() <= 92.0 + 1e-12
        assert deg[:, 1].min() == pytest.approx(-3.0) and deg[:, 1].min() >= -3.0 - 1e-12
        assert np.all(rec.omega[-10:] == 0.0)


# -------------------------------------------------------------------------- dynamic arm
def _free_network(seed: int, damping: bool) -> Network:
    """A network without anchors (inputs and free masses only)."""
    return random_network(seed, n_free=15, anchors=0, damping=damping)


def test_dynamic_angular_momentum_without_shoulder_torque() -> None:
    net = _free_network(8, damping=True)
    config = PhysicsConfig(arm="dynamic", torque_limit=(0.0, 1e4), dt=1e-3)
    states = _chunks(net, 3000, 100, config=config, v_pre=(0.0, 0.4))
    momenta = np.array([angular_momentum(net, s, config) for s in states])
    # the elbow motor spins the lower arm, so the parts exchange a lot of momentum...
    arm_part = np.array(
        [
            angular_momentum(
                net.replace(kinds=np.where(net.kinds == FREE, ANCHOR, net.kinds)), s, config
            )
            for s in states
        ]
    )
    assert np.ptp(arm_part) > 1.0
    # ... but the total about the shoulder stays put (it starts at 0)
    assert np.max(np.abs(momenta)) < 1e-3 * np.ptp(arm_part)


@pytest.mark.parametrize("gain", [None, (800.0, 800.0)])
def test_dynamic_energy_bookkeeping_with_motor_work(gain: tuple | None) -> None:
    net = _free_network(9, damping=False)
    config = PhysicsConfig(
        arm="dynamic", gravity=(0.0, -2.0), motor_gain=gain, torque_limit=(60.0, 40.0)
    )
    steps = 3000
    vp = smooth_velocity(steps, amp=0.3)
    rec = simulate(net, steps, config=config, v_pre=vp)
    e0 = mechanical_energy(net, simulate(net, 0, config=config).final, config)["total"]
    e1 = mechanical_energy(net, rec.final, config)["total"]
    work = config.dt * np.sum(rec.torque[:-1] * rec.omega[1:])
    assert abs(work) > 1.0
    assert e1 - e0 == pytest.approx(work, rel=2e-2)


def test_dynamic_energy_conserved_without_motor_or_damping() -> None:
    net = _free_network(10, damping=False)
    config = PhysicsConfig(arm="dynamic", gravity=(0.3, -1.0), torque_limit=(0.0, 0.0))
    states = _chunks(net, 4000, 200, config=config)
    e = [mechanical_energy(net, s, config) for s in states]
    total = np.array([x["total"] for x in e])
    swing = np.ptp([x["arm_kinetic"] for x in e])
    assert swing > 1.0  # gravity swings the arm
    assert (
        np.max(
            np.abs(
                total
                - mechanical_energy(net, simulate(net, 0, config=config).final, config)["total"]
            )
        )
        < 1e-2 * swing
    )


def test_torque_limit_limits() -> None:
    arm_only = random_network(1, n_free=0, anchors=0)
    vp = (0.5, -0.5)
    strong = simulate(
        arm_only, 400, config=PhysicsConfig(arm="dynamic", torque_limit=(1e5, 1e5)), v_pre=vp
    )
    weak = simulate(
        arm_only, 400, config=PhysicsConfig(arm="dynamic", torque_limit=(40.0, 20.0)), v_pre=vp
    )
    assert np.all(np.abs(weak.torque[:, 0]) <= 40.0) and np.all(np.abs(weak.torque[:, 1]) <= 20.0)
    assert weak.torque[0, 0] == 40.0 and weak.torque[0, 1] == -20.0
    assert np.abs(strong.torque[0]).max() > 100.0
    # without load the strong motor reaches the command, the weak one lags far behind
    np.testing.assert_allclose(strong.omega[-1], vp, atol=1e-6)
    assert np.all(np.abs(weak.omega[50]) < 0.5 * np.abs(strong.omega[50]))
    # while saturated, the shoulder's angular momentum grows by torque x time
    config = PhysicsConfig(arm="dynamic", torque_limit=(40.0, 0.0))
    rec = simulate(arm_only, 100, config=config, v_pre=vp)
    assert np.all(rec.torque[:-1, 0] == 40.0)
    growth = angular_momentum(arm_only, rec.final, config)
    assert growth == pytest.approx(40.0 * 100 * config.dt, rel=1e-6)


def test_dynamic_motor_tracks_command() -> None:
    # the ideal velocity motor reaches the command in every step while within its limits
    net = random_network(12)
    vp = smooth_velocity(1500, amp=0.1)
    rec = simulate(net, 1500, config=PhysicsConfig(arm="dynamic"), v_pre=vp)
    assert np.abs(rec.torque).max() > 1.0
    free = np.all(np.abs(rec.torque[:-1]) < 1000.0, axis=1)  # below the default limit
    assert free[:1000].all()
    np.testing.assert_allclose(rec.omega[1:][free], vp[free], rtol=0, atol=1e-12)
    assert np.all(np.abs(rec.torque[:-1][~free]).max(axis=1) == 1000.0)
    # a proportional motor lags: the torque is gain x velocity error
    config = PhysicsConfig(arm="dynamic", motor_gain=(2000.0, 1500.0))
    rec = simulate(net, 1500, config=config, v_pre=(0.05, -0.05))
    np.testing.assert_allclose(rec.omega[-1], (0.05, -0.05), atol=0.03)
    assert np.abs(rec.omega[-1] - (0.05, -0.05)).max() > 1e-4
    gain = np.asarray(config.motor_gain)
    assert_sums_close(
        rec.torque[:-1],
        gain * (rec.command - rec.omega)[:-1],
        gain * (np.abs(rec.command) + np.abs(rec.omega))[:-1],
        4,
    )
