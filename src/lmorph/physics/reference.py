"""A plain NumPy implementation of the same model, one vectorised step at a time.

It is the second implementation the compiled kernel is tested against, and it shares none of the
kernel's argument preparation: it reads the :class:`~lmorph.network.Network`, the
:class:`~lmorph.physics.PhysicsConfig` and the arguments itself (tables, force windows as time
windows, the noise key from :mod:`lmorph.seeds`, the largest spring lengths, the adaptive
integrator's stability bound), and the arm dynamics use a point-mass formulation (mass matrix
``Σ m·JᵀJ`` over the rods' centres and the input masses, plus the rods' rotational inertia;
Coriolis terms from the centripetal accelerations) built on :mod:`lmorph.arm`'s attachment
kinematics, where the kernel uses the closed-form lumped two-link equations. Only the layout of
the returned :class:`~lmorph.physics.data.Recording` is common. About 100-2000 times slower than
the kernel; for tests only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmorph import seeds
from lmorph.arm import attachment_points, attachment_velocities
from lmorph.errors import SimulationError
from lmorph.network import ANCHOR, FREE, INPUT, Network
from lmorph.physics.config import SAFETY, PhysicsConfig
from lmorph.physics.data import ForceWindow, Readout, Recording, State

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_DEFAULT = PhysicsConfig()
Seed = int | np.random.SeedSequence | None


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


def stability_substeps(
    network: Network,
    positions: NDArray,
    velocities: NDArray,
    command_velocities: NDArray,
    dt: float,
    safety: float = SAFETY,
) -> tuple[float, int]:
    """The substeps the adaptive integrator's bound asks for in a state (not rounded), and the
    spring with the largest damping load.

    Per spring the tangent stiffness ``k1 + 3·k3·Δ²`` and tangent damping ``d1 + 3·d3·v²`` (v
    the rate of change of its length, the larger of its value with ``velocities`` and with
    ``command_velocities``, the velocities the step's command gives the input masses); per
    free mass a the block-Gershgorin row sums ``K_a = Σ_j k_j·w_aj``, ``C_a = Σ_j c_j·w_aj``
    with ``w_aj = 1/m_a + [other end b free]/sqrt(m_a·m_b)``; the step ``h`` of each mass is the
    root of ``K_a·h² + 2·C_a·h = 4``, and ``dt / (safety · min_a h)`` substeps are needed.
    """
    a, b = network.springs[:, 0], network.springs[:, 1]
    d = positions[b] - positions[a]
    length = np.hypot(d[:, 0], d[:, 1])
    u = d / length[:, None]
    dl = length - network.rest_length
    v_now = np.sum((velocities[b] - velocities[a]) * u, axis=1)
    v_cmd = np.sum((command_velocities[b] - command_velocities[a]) * u, axis=1)
    v2 = np.maximum(v_now * v_now, v_cmd * v_cmd)
    k_eff = network.k1 + 3.0 * network.k3 * dl * dl
    c_eff = network.d1 + 3.0 * network.d3 * v2
    free = network.kinds == FREE
    m = network.masses
    cross = np.where(free[a] & free[b], 1.0 / np.sqrt(m[a] * m[b]), 0.0)
    wa = np.where(free[a], 1.0 / m[a] + cross, 0.0)
    wb = np.where(free[b], 1.0 / m[b] + cross, 0.0)
    k_row = np.zeros(network.n_masses)
    c_row = np.zeros(network.n_masses)
    np.add.at(k_row, a, k_eff * wa)
    np.add.at(k_row, b, k_eff * wb)
    np.add.at(c_row, a, c_eff * wa)
    np.add.at(c_row, b, c_eff * wb)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = 4.0 / (c_row + np.sqrt(c_row * c_row + 4.0 * k_row))
    h = np.where(np.isnan(h), 0.0, h)
    h_min = float(h[free].min()) if np.any(free) else math.inf
    worst = int(np.argmax(c_eff * np.maximum(wa, wb))) if network.n_springs else -1
    with np.errstate(divide="ignore"):
        return dt / (safety * h_min), worst


def _table(value: ArrayLike | None, steps: int, width: int, default: float) -> NDArray:
    """A per-step table (steps, width) or (steps,) from a constant, a table or None."""
    shape = (steps, width) if width else (steps,)
    if value is None:
        return np.full(shape, default)
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == shape:
        return arr
    return np.broadcast_to(arr, shape).copy()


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
    """The same contract as :func:`lmorph.physics.simulation` (valid arguments only), in NumPy.

    A run that stops raises :class:`SimulationError` with ``kind``, ``step``, ``time``,
    ``spring`` and ``partial`` as the kernel's does.
    """
    n, s = network.n_masses, network.n_springs
    geom = network.arm
    kinds = network.kinds
    free = kinds == FREE
    inp = network.indices(INPUT)
    seg, at, off = network.segment[inp], network.at[inp], network.offset[inp]
    dt = config.dt
    adaptive = config.integrator == "adaptive"
    dynamic = config.arm == "dynamic" and geom is not None

    # the state
    if initial is not None:
        pos, vel = initial.positions.copy(), initial.velocities.copy()
        q, w, t0 = initial.angles.copy(), initial.omega.copy(), float(initial.time)
    else:
        pos, vel = network.positions.copy(), network.velocities.copy()
        q = geom.angles.copy() if geom is not None else np.zeros(2)
        w, t0 = np.zeros(2), 0.0
    vel[kinds == ANCHOR] = 0.0

    vp = _table(v_pre, max(steps, 1), 2, 0.0)
    lam_t = _table(lam, max(steps, 1), 0, 1.0)
    wout = np.zeros((2, s)) if readout is None else readout.weights
    bout = np.zeros(2) if readout is None else readout.bias
    key = seeds.key64(np.random.SeedSequence() if seed is None else seed, "physics.sensor", 0)
    sig = None if input_signal is None else np.asarray(input_signal, dtype=np.float64)
    sig_w = None if input_weights is None else np.asarray(input_weights, dtype=np.float64)
    windows = [
        (
            fw.start,
            fw.start + fw.duration,
            np.flatnonzero(free) if fw.masses is None else np.asarray(fw.masses),
            np.asarray(fw.force),
        )
        for fw in forces
    ]
    rest = network.rest_length
    longest = np.maximum(rest, np.median(rest) if s else 0.0) * config.max_stretch
    inv_m = np.where(free, 1.0 / network.masses, 0.0)
    g = np.asarray(config.gravity)
    if config.joint_limits_deg is not None:
        lo = np.radians([config.joint_limits_deg[0][0], config.joint_limits_deg[1][0]])
        hi = np.radians([config.joint_limits_deg[0][1], config.joint_limits_deg[1][1]])
    else:
        lo, hi = np.full(2, -np.inf), np.full(2, np.inf)
    limit = np.asarray(config.torque_limit)
    bodies = ArmBodies(network, config) if dynamic else None
    a_idx, b_idx = network.springs[:, 0], network.springs[:, 1]
    sidx = np.arange(s)
    rows = steps // record_every + 1
    rec_len = np.zeros((rows, s))
    rec_eff = np.zeros((rows, 2))
    rec_q = np.zeros((rows, 2))
    rec_w = np.zeros((rows, 2))
    rec_cmd = np.zeros((rows, 2))
    rec_tau = np.zeros((rows, 2))
    rec_sub = np.zeros(rows, dtype=np.int64)
    rec_pos = np.zeros((rows, n, 2)) if record_positions else None
    done = 0  # rows whose state passed the checks
    total = 0

    def place() -> None:
        if geom is not None and inp.size:
            pos[inp] = attachment_points(geom, q, seg, at, off)
            vel[inp] = attachment_velocities(geom, q, w, seg, at, off)

    def recording(count: int, end_time: float) -> Recording:
        def ro(x: NDArray) -> NDArray:
            x = np.array(x[:count])
            x.setflags(write=False)
            return x

        time = t0 + np.arange(count, dtype=np.float64) * (record_every * dt)
        time.setflags(write=False)
        return Recording(
            time=time,
            lengths=ro(rec_len),
            effector=ro(rec_eff),
            angles=ro(rec_q),
            omega=ro(rec_w),
            command=ro(rec_cmd),
            positions=None if rec_pos is None else ro(rec_pos),
            final=State(pos, vel, q, w, end_time),
            torque=ro(rec_tau) if dynamic else None,
            substeps=ro(rec_sub),
            substeps_total=total,
        )

    def fail(
        kind: str, step: int, t: float, spring: int | None, what: str, extra: int
    ) -> SimulationError:
        """The error of a run stopped at ``t``; ``extra``: the row of this step passed too."""
        return SimulationError(
            f"simulation unstable at step {step} (t = {t:.6g} s): {what}",
            kind=kind,
            step=step,
            time=t,
            spring=spring,
            partial=recording(done + extra, t),
        )

    def spring_forces(step: int, t: float, extra: int) -> tuple[NDArray, NDArray]:
        d = pos[b_idx] - pos[a_idx]
        length = np.sqrt(np.sum(d * d, axis=1))
        u = d / length[:, None]
        dl = length - rest
        v = np.sum((vel[b_idx] - vel[a_idx]) * u, axis=1)
        f = network.k3 * dl**3 + network.k1 * dl + network.d3 * v**3 + network.d1 * v
        bad = ~(length <= longest)
        if np.any(bad):
            j = int(np.argmax(bad))
            kind = "runaway" if np.isfinite(length[j]) else "non-finite"
            raise fail(kind, step, t, j, f"spring {j} has length {length[j]:.6g}", extra)
        force = np.zeros((n, 2))
        np.add.at(force, a_idx, f[:, None] * u)
        np.add.at(force, b_idx, -f[:, None] * u)
        return length, force

    def motor(cmd: NDArray, mass: NDArray, rest_f: NDArray, h: float) -> NDArray:
        """Motor torques for generalised forces ``rest_f`` (everything but the motor)."""
        if config.motor_gain is not None:
            return np.clip(np.asarray(config.motor_gain) * (cmd - w), -limit, limit)
        target = (cmd - w) / h
        tau = mass @ target - rest_f
        excess = np.abs(tau) - limit
        if np.all(excess <= 0):
            return tau
        # fix the joint that exceeds its limit most (relative), let the other reach its target
        j = 0 if excess[0] * (limit[1] + 1) >= excess[1] * (limit[0] + 1) else 1
        o = 1 - j
        tau[j] = np.clip(tau[j], -limit[j], limit[j])
        acc_j = (rest_f[j] + tau[j] - mass[j, o] * target[o]) / mass[j, j]
        tau[o] = np.clip(
            mass[o, j] * acc_j + mass[o, o] * target[o] - rest_f[o], -limit[o], limit[o]
        )
        return tau

    def generalised(force: NDArray) -> tuple[NDArray, NDArray]:
        """M(q) and the generalised forces without the motor."""
        assert bodies is not None
        jac_in = bodies.jacobians(q)[2:]
        gen = np.einsum("pki,pk->i", jac_in, force[inp])
        gen += bodies.gravity(q, g) - bodies.bias(q, w)
        return bodies.mass_matrix(q), gen

    place()
    nsub = config.substeps
    for i in range(steps + 1):
        t_i = t0 + i * dt
        length, force = spring_forces(i, t_i, 0)
        if not np.all(np.isfinite(np.concatenate([q, w]))):
            raise fail("arm", i, t_i, None, "the arm's angles or velocities are not finite", 0)
        ti = max(min(i, steps - 1), 0)
        cmd = vp[ti].copy()
        li = lam_t[ti]
        if li != 1.0:
            seen = length + (sensor_noise * gauss_np(key, i, sidx) if sensor_noise > 0 else 0)
            cmd = li * cmd + (1.0 - li) * (wout @ seen + bout)
        rec = i % record_every == 0
        row = i // record_every
        if rec:
            rec_len[row] = length
            if geom is not None:
                rec_eff[row] = attachment_points(geom, q, [1], [1.0], [0.0])[0]
            rec_q[row], rec_w[row], rec_cmd[row] = q, w, cmd
            if rec_pos is not None:
                rec_pos[row] = pos
        if i == steps:
            if rec and dynamic:
                rec_tau[row] = motor(cmd, *generalised(force), dt / nsub)
            break
        if adaptive:
            vel_cmd = vel.copy()
            if geom is not None and inp.size:
                vel_cmd[inp] = attachment_velocities(geom, q, cmd, seg, at, off)
            need, worst = stability_substeps(network, pos, vel, vel_cmd, dt)
            if not need <= config.max_substeps:
                raise fail(
                    "bound",
                    i,
                    t_i,
                    worst,
                    f"the stability bound asks for {need:.4g} substeps, more than "
                    f"max_substeps = {config.max_substeps}",
                    int(rec),
                )
            nsub = max(config.substeps, math.ceil(need))
        h = dt / nsub
        total += nsub
        if rec:
            rec_sub[row] = nsub
        tau_sum = np.zeros(2)
        for k in range(nsub):
            t_k = t0 + (i + k / nsub) * dt
            if k > 0:
                _, force = spring_forces(i, t_k, int(rec))
            tol = 1e-9 * h
            for start, end, idx, fw in windows:
                if start <= t_k + tol < end:
                    np.add.at(force, idx, fw)
            if sig is not None and sig_w is not None:
                force += sig_w * sig[i]
            if geom is not None:
                if dynamic:
                    mass, gen = generalised(force)
                    tau = motor(cmd, mass, gen, h)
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
        if rec:
            if dynamic:
                rec_tau[row] = tau_sum / nsub
            done += 1
    t_end = t0 + steps * dt
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
        raise fail("non-finite", steps, t_end, None, "a mass state is not finite", rows - done)
    return recording(rows, t_end)
