"""A plain NumPy implementation of the same model, one vectorised step at a time.

It is the second implementation the compiled kernel is tested against: the arm dynamics use a
point-mass formulation (mass matrix ``Σ m·JᵀJ`` over the rods' centres and the input masses,
plus the rods' rotational inertia; Coriolis terms from the centripetal accelerations) built on
:mod:`lmorph.arm`'s attachment kinematics, where the kernel uses the closed-form lumped
two-link equations. Argument handling (tables, force windows, initial state) is shared with
:func:`lmorph.physics.simulate`. About 100 times slower than the kernel; for tests only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmorph.arm import attachment_points, attachment_velocities
from lmorph.errors import SimulationError
from lmorph.network import INPUT, Network
from lmorph.physics import kernel
from lmorph.physics.config import PhysicsConfig
from lmorph.physics.data import ForceWindow, Readout, Recording, State
from lmorph.physics.simulate import Seed, _prepare, _recording

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_DEFAULT = PhysicsConfig()


def _mix(z: NDArray[np.uint64]) -> NDArray[np.uint64]:
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def gauss_np(key: np.uint64, step: int, springs: NDArray[np.int64]) -> NDArray[np.float64]:
    """The kernel's counter-based normal numbers (:func:`lmorph.physics.kernel.gauss`)."""
    with np.errstate(over="ignore"):
        c = (np.uint64(step) << np.uint64(32)) + np.uint64(2) * springs.astype(np.uint64)
        h1 = _mix(key + c * _GOLDEN)
        h2 = _mix(key + (c + np.uint64(1)) * _GOLDEN)
    u1 = ((h1 >> np.uint64(11)).astype(np.float64) + 0.5) / 9007199254740992.0
    u2 = ((h2 >> np.uint64(11)).astype(np.float64) + 0.5) / 9007199254740992.0
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


class ArmBodies:
    """The dynamic arm as point masses: the two rods' centres and the input masses.

    Attributes: seg, at, off, mass (p,) of the points; rod_inertia (2,) about the rods' centres.
    """

    def __init__(self, network: Network, config: PhysicsConfig) -> None:
        geom = network.arm
        if geom is None:
            raise SimulationError("the network has no arm")
        self.geom = geom
        inp = network.indices(INPUT)
        self.seg = np.concatenate([[0, 1], network.segment[inp]]).astype(np.int64)
        self.at = np.concatenate([[0.5, 0.5], network.at[inp]])
        self.off = np.concatenate([[0.0, 0.0], network.offset[inp]])
        self.mass = np.concatenate([config.link_masses, network.masses[inp]])
        lengths = np.asarray(geom.segments)
        m = np.asarray(config.link_masses)
        self.rod_inertia = (
            m * lengths**2 / 12.0
            if config.link_inertias is None
            else np.asarray(config.link_inertias, dtype=np.float64)
        )

    def jacobians(self, q: NDArray) -> NDArray:
        """(p, 2, 2): d(point)/d(angles) of every point."""
        cols = [
            attachment_velocities(self.geom, q, e, self.seg, self.at, self.off)
            for e in ((1.0, 0.0), (0.0, 1.0))
        ]
        return np.stack(cols, axis=-1)

    def mass_matrix(self, q: NDArray) -> NDArray:
        """M(q), (2, 2)."""
        jac = self.jacobians(q)
        mm = np.einsum("p,pki,pkj->ij", self.mass, jac, jac)
        mm += self.rod_inertia[0] * np.array([[1.0, 0.0], [0.0, 0.0]])
        mm += self.rod_inertia[1] * np.ones((2, 2))
        return mm

    def points(self, q: NDArray) -> NDArray:
        return attachment_points(self.geom, q, self.seg, self.at, self.off)

    def bias(self, q: NDArray, w: NDArray) -> NDArray:
        """Coriolis and centripetal generalised forces c(q, ω), (2,)."""
        sh = np.asarray(self.geom.shoulder)
        pts = self.points(q)
        elbow = sh + self.geom.segments[0] * np.array([np.cos(q[0]), np.sin(q[0])])
        acc = np.where(
            (self.seg == 0)[:, None],
            -(w[0] ** 2) * (pts - sh),
            -(w[0] ** 2) * (elbow - sh) - (w[0] + w[1]) ** 2 * (pts - elbow),
        )
        return np.einsum("p,pki,pk->i", self.mass, self.jacobians(q), acc)

    def gravity(self, q: NDArray, g: NDArray) -> NDArray:
        """Generalised gravity forces, (2,)."""
        return np.einsum("p,pki,k->i", self.mass, self.jacobians(q), g)


def simulate_reference(
    network: Network,
    steps: int,
    *,
    config: PhysicsConfig = _DEFAULT,
    v_pre: ArrayLike | None = None,
    lam: ArrayLike | None = None,
    readout: Readout | None = None,
    forces: Sequence[ForceWindow] = (),
    record_every: int = 1,
    record_positions: bool = False,
    sensor_noise: float = 0.0,
    seed: Seed = None,
    initial: State | None = None,
    input_signal: ArrayLike | None = None,
    input_weights: ArrayLike | None = None,
) -> Recording:
    """The same contract as :func:`lmorph.physics.simulate`, in NumPy."""
    p = _prepare(
        network,
        steps,
        config,
        v_pre,
        lam,
        readout,
        forces,
        record_every,
        record_positions,
        sensor_noise,
        seed,
        initial,
        input_signal,
        input_weights,
    )
    n, s, k_sub, h = p.n, p.s, config.substeps, config.h
    geom = network.arm
    dynamic = config.arm == "dynamic" and geom is not None
    pos = p.st[:, 0:2].copy()
    vel = p.st[:, 2:4].copy()
    q, w = p.qw[:2].copy(), p.qw[2:].copy()
    inp = network.indices(INPUT)
    seg, at, off = network.segment[inp], network.at[inp], network.offset[inp]
    free = network.kinds == 0
    inv_m = np.where(free, 1.0 / network.masses, 0.0)
    g = np.asarray(config.gravity)
    lo = np.array([p.fpar[18], p.fpar[20]])
    hi = np.array([p.fpar[19], p.fpar[21]])
    limit = np.asarray(config.torque_limit)
    bodies = ArmBodies(network, config) if dynamic else None
    a_idx, b_idx = network.springs[:, 0], network.springs[:, 1]
    sidx = np.arange(s)
    rows = p.rows
    rec_len = np.zeros((rows, s))
    rec_arm = np.zeros((rows, kernel.ARM_COLS))
    rec_pos = np.zeros((rows if record_positions else 0, n, 2))

    def place() -> None:
        if geom is not None and inp.size:
            pos[inp] = attachment_points(geom, q, seg, at, off)
            vel[inp] = attachment_velocities(geom, q, w, seg, at, off)

    def spring_forces(step: int, sub: int) -> tuple[NDArray, NDArray]:
        d = pos[b_idx] - pos[a_idx]
        length = np.sqrt(np.sum(d * d, axis=1))
        u = d / length[:, None]
        dl = length - network.rest_length
        v = np.sum((vel[b_idx] - vel[a_idx]) * u, axis=1)
        f = network.k3 * dl**3 + network.k1 * dl + network.d3 * v**3 + network.d1 * v
        bad = ~(length <= p.spar[5])
        if np.any(bad):
            j = int(np.argmax(bad))
            t = p.t0 + (step + sub / k_sub) * config.dt
            kind = "runaway extension" if np.isfinite(length[j]) else "non-finite state"
            raise SimulationError(
                f"simulation unstable at step {step} (t = {t:.6g} s): spring "
                f"{j} has length {length[j]:.6g} ({kind})"
            )
        force = np.zeros((n, 2))
        np.add.at(force, a_idx, f[:, None] * u)
        np.add.at(force, b_idx, -f[:, None] * u)
        return length, force

    def motor(cmd: NDArray, mass: NDArray, rest: NDArray) -> NDArray:
        """Motor torques for generalised forces ``rest`` (everything but the motor)."""
        if config.motor_gain is not None:
            return np.clip(np.asarray(config.motor_gain) * (cmd - w), -limit, limit)
        target = (cmd - w) / h
        tau = mass @ target - rest
        excess = np.abs(tau) - limit
        if np.all(excess <= 0):
            return tau
        # fix the joint that exceeds its limit most (relative), let the other reach its target
        j = 0 if excess[0] * (limit[1] + 1) >= excess[1] * (limit[0] + 1) else 1
        o = 1 - j
        tau[j] = np.clip(tau[j], -limit[j], limit[j])
        acc_j = (rest[j] + tau[j] - mass[j, o] * target[o]) / mass[j, j]
        tau[o] = np.clip(mass[o, j] * acc_j + mass[o, o] * target[o] - rest[o], -limit[o], limit[o])
        return tau

    def generalised(force: NDArray) -> tuple[NDArray, NDArray]:
        """M(q) and the generalised forces without the motor."""
        assert bodies is not None
        jac_in = bodies.jacobians(q)[2:]
        gen = np.einsum("pki,pk->i", jac_in, force[inp])
        gen += bodies.gravity(q, g) - bodies.bias(q, w)
        return bodies.mass_matrix(q), gen

    place()
    for i in range(steps + 1):
        length, force = spring_forces(i, 0)
        if not np.all(np.isfinite(np.concatenate([q, w]))):
            raise SimulationError(f"simulation unstable at step {i}: arm state not finite")
        ti = max(min(i, steps - 1), 0)
        cmd = p.vpre[ti * int(p.ipar[6])].copy()
        li = p.lam[ti * int(p.ipar[7])]
        if li != 1.0:
            seen = length + (sensor_noise * gauss_np(p.key, i, sidx) if sensor_noise > 0 else 0)
            cmd = li * cmd + (1.0 - li) * (p.wout @ seen + p.bout)
        rec = i % record_every == 0
        row = i // record_every
        if rec:
            rec_len[row] = length
            if geom is not None:
                rec_arm[row, 0:2] = attachment_points(geom, q, [1], [1.0], [0.0])[0]
            rec_arm[row, 2:4], rec_arm[row, 4:6], rec_arm[row, 6:8] = q, w, cmd
            if record_positions:
                rec_pos[row] = pos
        if i == steps:
            if rec and dynamic:
                rec_arm[row, 8:10] = motor(cmd, *generalised(force))
            break
        tau_sum = np.zeros(2)
        for k in range(k_sub):
            if k > 0:
                _, force = spring_forces(i, k)
            gstep = i * k_sub + k
            for wd in range(p.win_k.shape[0]):
                if p.win_k[wd, 0] <= gstep < p.win_k[wd, 1]:
                    idx = p.win_idx[p.win_ptr[wd] : p.win_ptr[wd + 1]]
                    np.add.at(force, idx, p.win_f[wd])
            if p.sig_idx.size:
                force[p.sig_idx] += p.sig_w * p.sig[i]
            if geom is not None:
                if dynamic:
                    mass, gen = generalised(force)
                    tau = motor(cmd, mass, gen)
                    tau_sum += tau
                    w = w + h * np.linalg.solve(mass, gen + tau)
                else:
                    w = cmd.copy()
                q = q + h * w
                low, high = q < lo, q > hi
                q = np.clip(q, lo, hi)
                w = np.where(low, np.maximum(w, 0.0), np.where(high, np.minimum(w, 0.0), w))
            vel += h * (force * inv_m[:, None] + np.where(free[:, None], g, 0.0))
            pos += h * vel
            place()
        if rec and dynamic:
            rec_arm[row, 8:10] = tau_sum / k_sub
    p.st = np.concatenate([pos, vel], axis=1)
    p.qw = np.concatenate([q, w])
    return _recording(p, config, rec_len, rec_arm, rec_pos if record_positions else None, steps)
