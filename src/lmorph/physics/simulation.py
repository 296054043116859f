"""Running simulations: :func:`simulate` (one network) and :func:`simulate_batch` (many).

Both prepare flat arrays from the :class:`~lmorph.network.Network`, call the compiled kernels
of :mod:`lmorph.physics.kernel`, turn a bad status into :class:`~lmorph.errors.SimulationError`
and wrap the recording buffers in a :class:`~lmorph.physics.data.Recording`.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypedDict, cast

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lmorph import seeds
from lmorph.errors import SimulationError
from lmorph.network import ANCHOR, FREE, INPUT, Network
from lmorph.physics import kernel
from lmorph.physics import layout as L
from lmorph.physics.config import SAFETY, PhysicsConfig
from lmorph.physics.data import ForceWindow, Readout, Recording, State

Seed = int | np.random.SeedSequence | None


class RecordingBuffers:
    """Preallocated recording memory, reused across runs and batches.

    First touch of fresh memory is slow on small cloud machines (≈ 0.4 GB/s), so studies that
    run many simulations should pass one of these as ``buffers=``. Buffers grow as needed and
    never shrink. A :class:`Recording` made with them holds read-only views into the buffers,
    valid until the next run with the same buffers.
    """

    def __init__(self) -> None:
        self._store: dict[str, NDArray[np.float64]] = {}
        self._parts: dict[str, RecordingBuffers] = {}

    def take(self, name: str, size: int, dtype: type = np.float64) -> NDArray:
        """A writable flat view of ``size`` elements of buffer ``name`` (float64 or int64)."""
        buf = self._store.get(name)
        if buf is None or buf.size < size:
            buf = np.empty(max(size, 1), dtype=np.float64)
            self._store[name] = buf
        return buf[:size].view(dtype)

    def part(self, name: str) -> RecordingBuffers:
        """The named child buffers (made on first use), for a caller whose recordings must
        stay valid side by side: :func:`lmorph.control.run_control` keeps its training run's
        in ``part("training")`` and its exploitation run's in ``part("exploitation")``."""
        child = self._parts.get(name)
        if child is None:
            child = self._parts[name] = RecordingBuffers()
        return child

    @property
    def nbytes(self) -> int:
        """Bytes held (child buffers included)."""
        return sum(b.nbytes for b in self._store.values()) + sum(
            c.nbytes for c in self._parts.values()
        )


_THREAD = threading.local()


def thread_buffers(purpose: str) -> RecordingBuffers:
    """This thread's recording buffers for ``purpose`` (made on first use, kept for the
    thread's life).

    For loops that run one simulation after another and keep only numbers from each, such as a
    study's evaluations (:mod:`lmorph.study.evaluate`): each thread has its own, as Dask runs
    tasks in threads. Reused memory is already mapped, so an evaluation does not pay the first
    touch of its fresh recordings (≈ 45 MB for a closed loop; the figures are in
    docs/physics.md).
    """
    pools: dict[str, RecordingBuffers] | None = getattr(_THREAD, "pools", None)
    if pools is None:
        pools = _THREAD.pools = {}
    buffers = pools.get(purpose)
    if buffers is None:
        buffers = pools[purpose] = RecordingBuffers()
    return buffers


def _fresh_take(_name: str, size: int, dtype: type = np.float64) -> NDArray:
    return np.empty(size, dtype=dtype)


@dataclass
class _Prep:
    """Flat kernel inputs of one network (all arrays contiguous and writable)."""

    net: Network
    n: int
    s: int
    st: NDArray
    qw: NDArray
    invm: NDArray
    grav: NDArray
    sidx: NDArray
    spar: NDArray
    in_idx: NDArray
    in_seg: NDArray
    in_al: NDArray
    in_off: NDArray
    isp: NDArray
    ispw: NDArray
    vpre: NDArray
    lam: NDArray
    wout: NDArray
    bout: NDArray
    win_k: NDArray
    win_s: NDArray
    win_f: NDArray
    win_ptr: NDArray
    win_idx: NDArray
    sig: NDArray
    sig_idx: NDArray
    sig_w: NDArray
    fpar: NDArray
    ipar: NDArray
    key: np.uint64
    t0: float
    rows: int


def _f64(a: Any) -> NDArray[np.float64]:
    return np.array(a, dtype=np.float64, copy=True, order="C")


def _i64(a: Any) -> NDArray[np.int64]:
    return np.array(a, dtype=np.int64, copy=True, order="C")


def noise_key(seed: Seed, index: int = 0) -> np.uint64:
    """The 64-bit key of the sensor-noise stream of ``seed`` (None: fresh OS entropy) for
    network ``index`` of a batch (0 for a single run)."""
    if seed is None:
        seed = np.random.SeedSequence()
    return seeds.key64(seed, "physics.sensor", index)


def arm_parameters(network: Network, config: PhysicsConfig) -> dict[str, float]:
    """Lumped rigid-body parameters of the two links, input masses included.

    Returns A1 (link 1 inertia about the shoulder), A2 (link 2 about the elbow), M1, M2
    (masses) and S1x, S1y, S2x, S2y (first moments of mass in each link's frame: x along the
    link from its proximal joint, y to its left).
    """
    geom = network.arm
    if geom is None:
        raise SimulationError("the network has no arm")
    out: dict[str, float] = {}
    for s in (0, 1):
        length = geom.segments[s]
        m_rod = config.link_masses[s]
        i_rod = (
            m_rod * length * length / 12.0
            if config.link_inertias is None
            else config.link_inertias[s]
        )
        a = i_rod + m_rod * (length / 2.0) ** 2
        sx = m_rod * length / 2.0
        sy = 0.0
        mass = m_rod
        sel = (network.kinds == INPUT) & (network.segment == s)
        for m, at, off in zip(
            network.masses[sel], network.at[sel], network.offset[sel], strict=True
        ):
            al = at * length
            a += m * (al * al + off * off)
            sx += m * al
            sy += m * off
            mass += m
        out[f"A{s + 1}"] = float(a)
        out[f"M{s + 1}"] = float(mass)
        out[f"S{s + 1}x"] = float(sx)
        out[f"S{s + 1}y"] = float(sy)
    return out


def _table(
    value: ArrayLike | None, steps: int, width: int, name: str, default: float
) -> tuple[NDArray[np.float64], int]:
    """A per-step table as (rows, width) (or (rows,) for width 0) and its row stride."""
    shape_one = (1, width) if width else (1,)
    if value is None:
        return np.full(shape_one, default, dtype=np.float64), 0
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise SimulationError(f"{name} must be finite")
    if (width and arr.shape == (width,)) or (not width and arr.ndim == 0):
        return _f64(arr.reshape(shape_one)), 0
    want = (steps, width) if width else (steps,)
    if arr.shape != want:
        what = f"({width},) or {want}" if width else f"a number or {want}"
        raise SimulationError(f"{name} must have shape {what}, got {arr.shape}")
    if steps == 0:
        return np.full(shape_one, default, dtype=np.float64), 0
    return _f64(arr), 1


def _prepare(
    network: Network,
    steps: int,
    config: PhysicsConfig,
    v_pre: ArrayLike | None,
    lam: ArrayLike | None,
    readout: Readout | None,
    forces: Sequence[ForceWindow],
    record_every: int,
    record_positions: bool,
    sensor_noise: float,
    seed: Seed,
    initial: State | None,
    input_signal: ArrayLike | None = None,
    input_weights: ArrayLike | None = None,
) -> _Prep:
    if not isinstance(network, Network):
        raise TypeError(f"expected a Network, got {type(network).__name__}")
    if not isinstance(config, PhysicsConfig):
        raise TypeError(f"config must be a PhysicsConfig, got {type(config).__name__}")
    if int(steps) != steps or steps < 0:
        raise SimulationError(f"steps must be an integer >= 0, got {steps}")
    steps = int(steps)
    if int(record_every) != record_every or record_every < 1:
        raise SimulationError(f"record_every must be an integer >= 1, got {record_every}")
    record_every = int(record_every)
    if not (math.isfinite(sensor_noise) and sensor_noise >= 0):
        raise SimulationError(f"sensor_noise must be finite and >= 0, got {sensor_noise}")
    n, s = network.n_masses, network.n_springs
    kinds = network.kinds
    free = kinds == FREE
    geom = network.arm
    h = config.h

    # state
    if initial is not None:
        if initial.positions.shape != (n, 2):
            raise SimulationError(
                f"initial state has {initial.positions.shape[0]} masses, the network {n}"
            )
        pos, vel = initial.positions, initial.velocities
        angles, omega, t0 = initial.angles, initial.omega, initial.time
        if not all(np.all(np.isfinite(a)) for a in (pos, vel, angles, omega)):
            raise SimulationError("initial state must be finite")
    else:
        pos, vel = network.positions, network.velocities
        angles = geom.angles if geom is not None else np.zeros(2)
        omega, t0 = np.zeros(2), 0.0
    vel = np.where((kinds == ANCHOR)[:, None], 0.0, vel)
    qw = _f64([angles[0], angles[1], omega[0], omega[1]])

    # scalar parameters
    fpar = np.zeros(L.NF)
    fpar[L.DT] = config.dt
    fpar[L.SAFETY] = SAFETY
    lims = [-np.inf, np.inf, -np.inf, np.inf]
    if geom is not None:
        fpar[L.L1], fpar[L.L2] = geom.segments
        fpar[L.SHOULDER_X], fpar[L.SHOULDER_Y] = geom.shoulder
        ap = arm_parameters(network, config)
        for fslot, name in (
            (L.A1, "A1"),
            (L.A2, "A2"),
            (L.M2, "M2"),
            (L.S1X, "S1x"),
            (L.S1Y, "S1y"),
            (L.S2X, "S2x"),
            (L.S2Y, "S2y"),
        ):
            fpar[fslot] = ap[name]
        if config.joint_limits_deg is not None:
            lims = [math.radians(v) for pair in config.joint_limits_deg for v in pair]
            for j in range(2):
                if not lims[2 * j] <= angles[j] <= lims[2 * j + 1]:
                    raise SimulationError(
                        f"initial angle {j + 1} ({math.degrees(angles[j]):.6g} deg) is outside "
                        f"joint_limits_deg {config.joint_limits_deg[j]}"
                    )
    if config.motor_gain is not None:
        fpar[L.GAIN1], fpar[L.GAIN2] = config.motor_gain
        fpar[L.MOTOR] = 1.0
    fpar[L.TORQUE1], fpar[L.TORQUE2] = config.torque_limit
    fpar[L.GRAVITY_X], fpar[L.GRAVITY_Y] = config.gravity
    fpar[L.LO1], fpar[L.HI1], fpar[L.LO2], fpar[L.HI2] = lims
    fpar[L.SENSOR_NOISE] = sensor_noise

    # control tables
    vpre, vst = _table(v_pre, steps, 2, "v_pre", 0.0)
    lam_t, lst = _table(lam, steps, 0, "lam", 1.0)
    if np.any((lam_t < 0) | (lam_t > 1)):
        raise SimulationError("lam must lie in [0, 1]")
    if readout is None:
        if np.any(lam_t < 1):
            raise SimulationError("a readout is required where lam < 1")
        wout, bout = np.zeros((2, s)), np.zeros(2)
    else:
        if readout.weights.shape != (2, s):
            raise SimulationError(
                f"readout weights have shape {readout.weights.shape}, the network needs (2, {s})"
            )
        wout, bout = _f64(readout.weights), _f64(readout.bias)

    # external forces: semi-implicit substep ranges [k0, k1) relative to this run's start, and
    # (adaptive) the window in steps from this run's start
    nsub_total = steps * config.substeps
    win_k, win_s, win_f, win_ptr = [], [], [], [0]
    win_idx: list[int] = []
    free_idx = np.flatnonzero(free)
    for w, fw in enumerate(forces):
        if not isinstance(fw, ForceWindow):
            raise TypeError(f"forces[{w}] is not a ForceWindow")
        k0 = math.ceil((fw.start - t0) / h - 1e-9)
        k1 = math.ceil((fw.start + fw.duration - t0) / h - 1e-9)
        k0, k1 = min(max(k0, 0), nsub_total), min(max(k1, 0), nsub_total)
        idx = free_idx if fw.masses is None else np.asarray(fw.masses, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise SimulationError(f"forces[{w}].masses: index out of range 0..{n - 1}")
        win_k.append((k0, k1))
        win_s.append(((fw.start - t0) / config.dt, (fw.start + fw.duration - t0) / config.dt))
        win_f.append(fw.force)
        win_idx.extend(int(i) for i in idx)
        win_ptr.append(len(win_idx))

    sig, sig_idx, sig_w = _input_tables(input_signal, input_weights, steps, n)

    inp = network.indices(INPUT)
    seg = network.segment[inp]
    al = network.at[inp] * np.asarray(geom.segments)[seg] if geom is not None else np.zeros(0)
    ends = network.springs.reshape(-1, 2)

    ipar = np.zeros(L.NI, dtype=np.int64)
    ipar[L.STEPS] = steps
    ipar[L.SUBSTEPS] = config.substeps
    ipar[L.RECORD_EVERY] = record_every
    ipar[L.HAS_ARM] = geom is not None
    ipar[L.DYNAMIC] = config.arm == "dynamic"
    ipar[L.RECORD_POSITIONS] = bool(record_positions)
    ipar[L.VPRE_STRIDE] = vst
    ipar[L.LAM_STRIDE] = lst
    ipar[L.INTEGRATOR] = L.INTEGRATORS[config.integrator]
    ipar[L.MAX_SUBSTEPS] = config.max_substeps
    key = noise_key(seed) if sensor_noise > 0 else np.uint64(0)

    invm = np.where(free, 1.0 / network.masses, 0.0)
    rest = network.rest_length
    spar = np.empty((L.NSPAR, s))
    spar[L.REST] = rest
    spar[L.K1] = network.k1
    spar[L.K3] = network.k3
    spar[L.D1] = network.d1
    spar[L.D3] = network.d3
    spar[L.MAXLEN] = np.maximum(rest, np.median(rest) if s else 0.0) * config.max_stretch
    # block-Gershgorin weights: w_aj = 1/m_a + [b free]/sqrt(m_a·m_b) for a free end a, else 0
    ea, eb = ends[:, 0], ends[:, 1]
    m = network.masses
    cross = np.where(free[ea] & free[eb], 1.0 / np.sqrt(m[ea] * m[eb]), 0.0)
    spar[L.WA] = np.where(free[ea], 1.0 / m[ea] + cross, 0.0)
    spar[L.WB] = np.where(free[eb], 1.0 / m[eb] + cross, 0.0)
    degree = np.zeros(n)
    np.add.at(degree, ea, spar[L.WA])
    np.add.at(degree, eb, spar[L.WB])
    deg = np.maximum(np.where(free[ea], degree[ea], 0.0), np.where(free[eb], degree[eb], 0.0))
    hq = config.dt / (config.substeps * SAFETY)
    spar[L.E0] = (network.k1 * hq * hq + network.d1 * 2.0 * hq) * deg
    spar[L.EK] = 3.0 * network.k3 * hq * hq * deg
    spar[L.ED] = 3.0 * network.d3 * 2.0 * hq * deg
    # the springs between an input and a free mass (the only ones whose load the command changes)
    slot = np.full(n, -1, dtype=np.int64)
    slot[inp] = np.arange(inp.size)
    at_b = (slot[eb] >= 0) & free[ea]
    at_a = (slot[ea] >= 0) & free[eb]
    touch = np.flatnonzero(at_a | at_b)
    tb = at_b[touch]
    isp = np.zeros((2, touch.size), dtype=np.uint32)
    isp[L.ISP_SPRING] = touch
    isp[L.ISP_SLOT] = np.where(tb, slot[eb[touch]], slot[ea[touch]])
    ispw = np.zeros((L.NISPW, touch.size))
    ispw[L.ISPW_SIGN] = np.where(tb, 1.0, -1.0)
    fpar[L.INPUT_LOAD] = float(spar[L.ED, touch].max()) if touch.size else 0.0
    fpar[L.REACH] = float(np.hypot(al, network.offset[inp]).max()) if inp.size else 0.0
    return _Prep(
        net=network,
        n=n,
        s=s,
        st=_f64(np.concatenate([pos, vel], axis=1).reshape(n, 4)),
        qw=qw,
        invm=_f64(invm),
        grav=_f64(np.where(free[:, None], np.asarray(config.gravity)[None, :], 0.0).reshape(n, 2)),
        sidx=np.ascontiguousarray(network.springs.T, dtype=np.uint32),
        spar=_f64(spar),
        in_idx=_i64(inp),
        in_seg=_i64(seg),
        in_al=_f64(al),
        in_off=_f64(network.offset[inp]),
        isp=isp,
        ispw=ispw,
        vpre=vpre,
        lam=lam_t,
        wout=wout,
        bout=bout,
        win_k=_i64(np.reshape(win_k, (-1, 2))),
        win_s=_f64(np.reshape(win_s, (-1, 2))),
        win_f=_f64(np.reshape(win_f, (-1, 2))),
        win_ptr=_i64(win_ptr),
        win_idx=_i64(win_idx),
        sig=sig,
        sig_idx=sig_idx,
        sig_w=sig_w,
        fpar=fpar,
        ipar=ipar,
        key=key,
        t0=float(t0),
        rows=steps // record_every + 1,
    )


def _input_tables(
    signal: ArrayLike | None, weights: ArrayLike | None, steps: int, n: int
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """The per-step input as kernel arrays: signal (steps or 1,), driven masses (k,) and their
    weights (k, 2) (the rows of ``weights`` that are not zero)."""
    if signal is None and weights is None:
        return np.zeros(1), np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    if signal is None or weights is None:
        raise SimulationError("input_signal and input_weights must be given together")
    u = np.asarray(signal, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if u.shape != (steps,):
        raise SimulationError(f"input_signal must have shape ({steps},), got {u.shape}")
    if w.shape != (n, 2):
        raise SimulationError(f"input_weights must have shape ({n}, 2), got {w.shape}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(w))):
        raise SimulationError("input_signal and input_weights must be finite")
    idx = np.flatnonzero(np.any(w != 0.0, axis=1))
    return (_f64(u) if steps else np.zeros(1)), _i64(idx), _f64(w[idx].reshape(-1, 2))


_KINDS = {
    L.NONFINITE: "non-finite",
    L.RUNAWAY: "runaway",
    L.ARM_NONFINITE: "arm",
    L.BOUND: "bound",
}


def _advice(config: PhysicsConfig) -> str:
    if config.integrator == "semi-implicit":
        return '; reduce dt, raise substeps or use integrator = "adaptive"'
    return ""


class _Failure(TypedDict):
    """The keyword fields of the :class:`SimulationError` of a stopped run."""

    kind: str
    step: int
    time: float
    spring: int | None
    partial: Recording


def _check_status(
    p: _Prep,
    status: NDArray,
    config: PhysicsConfig,
    rec_len: NDArray,
    rec_arm: NDArray,
    rec_pos: NDArray | None,
    rec_sub: NDArray,
    steps: int,
) -> None:
    """Raise the :class:`SimulationError` a stopped run's ``status`` describes, with the
    recording up to the failure as ``partial``; a run that went through returns."""
    code = int(status[L.CODE])
    if code == L.OK:
        if not np.all(np.isfinite(p.st)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(p.st), axis=1))[0])
            t = p.t0 + steps * config.dt
            raise SimulationError(
                f"simulation unstable: mass {bad} (id {int(p.net.ids[bad])}) has a non-finite "
                f"position or velocity at the end of the run (t = {t:.6g} s){_advice(config)}",
                kind="non-finite",
                step=steps,
                time=t,
                partial=_recording(
                    p, config, rec_len[: p.rows], rec_arm, rec_pos, rec_sub, status, t, copy=True
                ),
            )
        return
    step, sub, nsub = int(status[L.STEP]), int(status[L.SUBSTEP]), int(status[L.NSUB])
    spring = int(status[L.SPRING])
    t = p.t0 + (step + sub / max(nsub, 1)) * config.dt
    rows = int(status[L.ROWS])
    partial = _recording(
        p,
        config,
        rec_len[:rows],
        rec_arm[:rows],
        None if rec_pos is None else rec_pos[:rows],
        rec_sub[:rows],
        status,
        t,
        copy=True,
    )
    fields: _Failure = {
        "kind": _KINDS[code],
        "step": step,
        "time": t,
        "spring": spring if spring >= 0 else None,
        "partial": partial,
    }
    where = f"step {step}" + (f" substep {sub}" if sub else "") + f" (t = {t:.6g} s)"
    if code == L.ARM_NONFINITE:
        raise SimulationError(
            f"simulation unstable at {where}: the arm's angles or joint "
            f"velocities are not finite{_advice(config)}",
            **fields,
        )
    a, b = (int(v) for v in p.net.springs[spring])
    ends = f"spring {spring} (masses {int(p.net.ids[a])}-{int(p.net.ids[b])})"
    value = float(status[L.VALUE])
    if code == L.BOUND:
        raise SimulationError(
            f"simulation unstable at {where}: the adaptive integrator's stability bound asks "
            f"for {value:.4g} substeps, more than max_substeps = {config.max_substeps} ({ends} "
            f"changes length at {float(status[L.SPEED]):.4g} length/s); the motion is too fast "
            f"for dt = {config.dt:g} s",
            **fields,
        )
    if code == L.RUNAWAY:
        raise SimulationError(
            f"simulation unstable at {where}: {ends} has length {value:.6g}, more than "
            f"{p.spar[L.MAXLEN, spring]:.6g} = max_stretch {config.max_stretch:g} x max(rest "
            f"length, median rest length) (runaway extension){_advice(config)}",
            **fields,
        )
    raise SimulationError(
        f"simulation unstable at {where}: {ends} has length {value} "
        f"(non-finite state){_advice(config)}",
        **fields,
    )


def _ro_view(a: NDArray, copy: bool = False) -> NDArray:
    v = a.copy() if copy else a.view()
    v.setflags(write=False)
    return v


def _recording(
    p: _Prep,
    config: PhysicsConfig,
    rec_len: NDArray,
    rec_arm: NDArray,
    rec_pos: NDArray | None,
    rec_sub: NDArray,
    status: NDArray,
    end_time: float,
    copy: bool = False,
) -> Recording:
    """Wrap the kernel's record (``rows`` rows) in a Recording (views, or copies)."""
    rows = rec_len.shape[0]
    every = int(p.ipar[L.RECORD_EVERY])
    time = p.t0 + np.arange(rows, dtype=np.float64) * (every * config.dt)
    time.setflags(write=False)
    final = State(
        positions=p.st[:, 0:2],
        velocities=p.st[:, 2:4],
        angles=p.qw[:2],
        omega=p.qw[2:],
        time=end_time,
    )
    dyn = config.arm == "dynamic" and p.net.arm is not None
    return Recording(
        time=time,
        lengths=_ro_view(rec_len, copy),
        effector=_ro_view(rec_arm[:, L.EFFECTOR_X : L.EFFECTOR_Y + 1], copy),
        angles=_ro_view(rec_arm[:, L.ANGLE1 : L.ANGLE2 + 1], copy),
        omega=_ro_view(rec_arm[:, L.OMEGA1 : L.OMEGA2 + 1], copy),
        command=_ro_view(rec_arm[:, L.COMMAND1 : L.COMMAND2 + 1], copy),
        positions=None if rec_pos is None else _ro_view(rec_pos, copy),
        final=final,
        torque=_ro_view(rec_arm[:, L.TORQUE_1 : L.TORQUE_2 + 1], copy) if dyn else None,
        substeps=_ro_view(rec_sub, copy),
        substeps_total=int(status[L.SUBSTEPS_TOTAL]),
    )


_DEFAULT_CONFIG = PhysicsConfig()


def simulate(
    network: Network,
    steps: int,
    *,
    config: PhysicsConfig = _DEFAULT_CONFIG,
    v_pre: ArrayLike | None = None,
    lam: ArrayLike | None = None,
    readout: Readout | None = None,
    forces: Sequence[ForceWindow] = (),
    record_every: int = 1,
    record_positions: bool = False,
    sensor_noise: float = 0.0,
    seed: Seed = None,
    initial: State | None = None,
    buffers: RecordingBuffers | None = None,
    input_signal: ArrayLike | None = None,
    input_weights: ArrayLike | None = None,
) -> Recording:
    """Simulate a network and its arm for ``steps`` steps of ``config.dt``.

    Per step i (state = row i): ``l`` = spring lengths (+ sensor noise, N(0, sensor_noise²) per
    spring and step, seen only by the readout); ``command_i = lam[i]·v_pre[i] +
    (1 − lam[i])·(W @ l + b)``; then semi-implicit Euler substeps: ``config.substeps`` of them
    (``integrator="semi-implicit"``) or as many as the state's stability bound asks for
    (``"adaptive"``, the default; see docs/physics.md).

    Args:
        network: the masses, springs and arm.
        steps: number of steps (>= 0).
        config: physics settings.
        v_pre: guided joint velocities, rad/s: (steps, 2), or (2,) constant; default 0.
        lam: guidance weight per step in [0, 1]: (steps,) or a number; default 1 (guided).
        readout: W (2, springs), b (2,); required where lam < 1.
        forces: external force windows (:class:`ForceWindow`).
        record_every: record every k-th state (rows = steps // k + 1).
        record_positions: also record mass positions (rows, masses, 2).
        sensor_noise: standard deviation of the noise on l seen by the readout, length units.
        seed: seed of the sensor-noise stream (int or SeedSequence).
        initial: state to start from (default: the network at rest, arm at its initial angles).
        buffers: reusable recording memory (see :class:`RecordingBuffers`).
        input_signal: (steps,) a per-step input u (reservoir benchmarks); with
            ``input_weights`` (masses, 2), mass m feels the force ``input_weights[m]·u[i]``
            (N) during step i, like a :class:`ForceWindow` (ignored on anchors, acting on the
            arm through input masses in dynamic mode). Default: no input.

    Returns:
        the :class:`Recording`.

    Raises:
        SimulationError: bad arguments, or the run stopped (runaway extension, a non-finite
            state, the adaptive bound above ``max_substeps``): the message names the step, the
            time and the spring, and the fields ``kind``, ``step``, ``time``, ``spring`` and
            ``partial`` (the recording up to the failure) carry them. LimitError: the recording
            would need more than :func:`lmorph.limits.max_memory`.
    """
    if isinstance(network, Network) and isinstance(steps, int | np.integer) and steps > 0:
        from lmorph.limits import check_memory  # before anything of the run's size is made

        rows = int(steps) // max(int(record_every), 1) + 1
        per = network.n_springs + L.ARM_COLS + 2 * network.n_masses * bool(record_positions)
        check_memory(8.0 * (rows * per + 4 * int(steps)), f"the recording ({rows:,} rows)")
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
    take = buffers.take if buffers is not None else _fresh_take
    rec_len = take("lengths", (p.rows + 1) * p.s).reshape(p.rows + 1, p.s)
    rec_arm = take("arm", p.rows * L.ARM_COLS).reshape(p.rows, L.ARM_COLS)
    prow = p.rows if record_positions else 0
    rec_pos = take("positions", prow * p.n * 2).reshape(prow, p.n, 2)
    rec_sub = take("substeps", p.rows, np.int64)
    status = np.zeros(L.NS)
    run = kernel.run_adaptive if config.integrator == "adaptive" else kernel.run_semi_implicit
    run(
        p.st,
        p.qw,
        p.invm,
        p.grav,
        p.sidx,
        p.spar,
        p.in_idx,
        p.in_seg,
        p.in_al,
        p.in_off,
        p.isp,
        p.ispw,
        p.vpre,
        p.lam,
        p.wout,
        p.bout,
        p.win_k,
        p.win_s,
        p.win_f,
        p.win_ptr,
        p.win_idx,
        p.sig,
        p.sig_idx,
        p.sig_w,
        p.fpar,
        p.ipar,
        p.key,
        rec_len,
        rec_arm,
        rec_pos,
        rec_sub,
        np.empty((p.n, 2)),
        np.empty((L.NTMP, p.s)),
        np.empty((2, p.in_idx.size)),
        status,
    )
    rp = rec_pos if record_positions else None
    _check_status(p, status, config, rec_len, rec_arm, rp, rec_sub, steps)
    end = p.t0 + steps * config.dt
    return _recording(p, config, rec_len[: p.rows], rec_arm, rp, rec_sub, status, end)


def _per_network(value: Any, count: int, name: str, is_single: Any) -> list[Any]:
    if value is None or is_single(value):
        return [value] * count
    items = list(value)
    if len(items) != count:
        raise SimulationError(f"{name}: {len(items)} entries for {count} networks")
    return items


def _is_table(v: Any) -> bool:
    """True for one table shared by all networks: an array, a number, or a flat sequence.

    A list or tuple whose first entry is itself a sequence or array is one entry per network
    (so pass a shared (steps, 2) table as an array, not as a list of pairs).
    """
    if isinstance(v, np.ndarray) or np.ndim(v) == 0:
        return True
    return isinstance(v, list | tuple) and (len(v) == 0 or np.ndim(v[0]) == 0)


def simulate_batch(
    networks: Sequence[Network],
    steps: int,
    *,
    config: PhysicsConfig = _DEFAULT_CONFIG,
    v_pre: ArrayLike | Sequence[ArrayLike] | None = None,
    lam: ArrayLike | Sequence[ArrayLike] | None = None,
    readout: Readout | Sequence[Readout | None] | None = None,
    forces: Sequence[ForceWindow] | Sequence[Sequence[ForceWindow]] = (),
    record_every: int = 1,
    record_positions: bool = False,
    sensor_noise: float = 0.0,
    seed: Seed | Sequence[int | np.random.SeedSequence] = None,
    initial: Sequence[State | None] | None = None,
    buffers: RecordingBuffers | None = None,
    input_signal: ArrayLike | Sequence[ArrayLike] | None = None,
    input_weights: ArrayLike | Sequence[ArrayLike] | None = None,
) -> list[Recording]:
    """Simulate many networks (any sizes) in parallel; one :class:`Recording` per network.

    Arguments are as for :func:`simulate`; ``v_pre``, ``lam``, ``readout``, ``forces`` and
    ``initial`` may be given once for all networks (an array or a flat sequence / a Readout /
    a sequence of ForceWindow) or as a list with one entry per network. ``seed`` is either one
    seed per network or one seed, whose stream ``"physics.sensor"`` with index k
    (:func:`lmorph.seeds.sequence`) seeds network k's noise. Network k's recording equals
    ``simulate(networks[k], ...)`` with the same per-network arguments, bit for bit. Threads:
    ``numba.set_num_threads``. ``input_signal`` is one (steps,) array for all networks or a
    list of them; ``input_weights`` one (masses, 2) array (networks of equal size) or a list,
    one per network.

    Raises:
        SimulationError: as :func:`simulate`; an unstable run names the network's index.
    """
    nets = list(networks)
    count = len(nets)
    if count == 0:
        return []
    vps = _per_network(v_pre, count, "v_pre", _is_table)
    lams = _per_network(lam, count, "lam", _is_table)
    rds = _per_network(readout, count, "readout", lambda v: isinstance(v, Readout))
    fl = list(forces)
    fws: list[Sequence[ForceWindow]] = (
        [cast(list[ForceWindow], fl)] * count  # a flat list: all ForceWindow (_prepare checks)
        if (not fl or isinstance(fl[0], ForceWindow))
        else _per_network(fl, count, "forces", lambda v: False)
    )
    inits = _per_network(initial, count, "initial", lambda v: isinstance(v, State))
    sigs = _per_network(input_signal, count, "input_signal", _is_table)
    wins = _per_network(
        input_weights, count, "input_weights", lambda v: isinstance(v, np.ndarray) and v.ndim == 2
    )
    if isinstance(seed, Sequence) and not isinstance(seed, str):
        net_seeds = _per_network(seed, count, "seed", lambda v: False)
    elif sensor_noise > 0:
        root = np.random.SeedSequence() if seed is None else seed
        net_seeds = [seeds.sequence(root, "physics.sensor", k) for k in range(count)]
    else:
        net_seeds = [None] * count
    preps = []
    for k in range(count):
        try:
            preps.append(
                _prepare(
                    nets[k],
                    steps,
                    config,
                    vps[k],
                    lams[k],
                    rds[k],
                    fws[k],
                    record_every,
                    record_positions,
                    sensor_noise,
                    net_seeds[k],
                    inits[k],
                    sigs[k],
                    wins[k],
                )
            )
        except SimulationError as exc:
            raise SimulationError(f"network {k}: {exc}", network=k) from None

    batch = _BatchArgs(preps, record_positions, buffers)
    with numba.parallel_chunksize(1):
        kernel.run_batch(*batch.args)
    return batch.recordings(config, steps)


class _BatchArgs:
    """The flat, concatenated kernel arguments of a batch, and the unpacking of its results."""

    def __init__(
        self, preps: list[_Prep], record_positions: bool, buffers: RecordingBuffers | None
    ) -> None:
        def offsets(sizes: list[int]) -> NDArray[np.int64]:
            return _i64(np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)]))

        def cat(name: str, dtype: Any = np.float64) -> NDArray:
            parts = [getattr(p, name).ravel() for p in preps]
            return np.array(np.concatenate(parts) if parts else [], dtype=dtype, order="C")

        self.preps = preps
        self.record_positions = record_positions
        count = len(preps)
        moff = offsets([p.n for p in preps])
        soff = offsets([p.s for p in preps])
        rows = preps[0].rows
        self.rows = rows
        self.prow = prow = rows if record_positions else 0
        self.moff = moff
        self.rl_off = rl_off = offsets([(rows + 1) * p.s for p in preps])
        self.ra_off = ra_off = offsets([rows * L.ARM_COLS for p in preps])
        self.rp_off = rp_off = offsets([prow * p.n * 2 for p in preps])
        take = buffers.take if buffers is not None else _fresh_take
        self.rec_len = take("lengths", int(rl_off[-1]))
        self.rec_arm = take("arm", int(ra_off[-1]))
        self.rec_pos = take("positions", int(rp_off[-1]))
        self.rec_sub = take("substeps", count * rows, np.int64)
        # windows: per network a block of rows; win_ptr blocks are (w_k + 1) long
        win_rows = offsets([p.win_k.shape[0] for p in preps])
        ptr_parts, base = [], 0
        for p in preps:
            ptr_parts.append(p.win_ptr + base)
            base += p.win_idx.size
        self.st = _f64(np.concatenate([p.st for p in preps]).reshape(-1, 4))
        self.qw = _f64(np.stack([p.qw for p in preps]))
        self.status = np.zeros((count, L.NS))
        total_n, total_s = int(moff[-1]), int(soff[-1])
        ioff = offsets([p.in_idx.size for p in preps])
        self.args = (
            moff,
            soff,
            ioff,
            offsets([p.isp.shape[1] for p in preps]),
            offsets([p.vpre.shape[0] for p in preps]),
            offsets([p.lam.shape[0] for p in preps]),
            offsets([2 * p.s for p in preps]),
            self.st,
            self.qw,
            cat("invm"),
            _f64(np.concatenate([p.grav for p in preps]).reshape(-1, 2)),
            cat("sidx", np.uint32),
            cat("spar"),
            cat("in_idx", np.int64),
            cat("in_seg", np.int64),
            cat("in_al"),
            cat("in_off"),
            cat("isp", np.uint32),
            cat("ispw"),
            _f64(np.concatenate([p.vpre for p in preps])),
            cat("lam"),
            cat("wout"),
            _f64(np.stack([p.bout for p in preps])),
            win_rows,
            _i64(np.concatenate([p.win_k for p in preps]).reshape(-1, 2)),
            _f64(np.concatenate([p.win_s for p in preps]).reshape(-1, 2)),
            _f64(np.concatenate([p.win_f for p in preps]).reshape(-1, 2)),
            _i64(np.concatenate(ptr_parts)),
            _i64(np.concatenate([p.win_idx for p in preps])),
            offsets([p.sig.shape[0] for p in preps]),
            offsets([p.sig_idx.shape[0] for p in preps]),
            cat("sig"),
            cat("sig_idx", np.int64),
            _f64(np.concatenate([p.sig_w for p in preps]).reshape(-1, 2)),
            _f64(np.stack([p.fpar for p in preps])),
            _i64(np.stack([p.ipar for p in preps])),
            np.array([p.key for p in preps], dtype=np.uint64),
            rl_off,
            ra_off,
            rp_off,
            self.rec_len,
            self.rec_arm,
            self.rec_pos,
            self.rec_sub,
            np.empty((total_n, 2)),
            np.empty(L.NTMP * total_s),
            np.empty(2 * int(ioff[-1])),
            self.status,
        )

    def recordings(self, config: PhysicsConfig, steps: int) -> list[Recording]:
        """Check every network's status and wrap its recording (raises for the first bad one)."""
        out = []
        rows, prow = self.rows, self.prow
        for k, p in enumerate(self.preps):
            p.st = self.st[int(self.moff[k]) : int(self.moff[k + 1])]
            p.qw = self.qw[k]
            rl = self.rec_len[self.rl_off[k] : self.rl_off[k + 1]].reshape(rows + 1, p.s)
            ra = self.rec_arm[self.ra_off[k] : self.ra_off[k + 1]].reshape(rows, L.ARM_COLS)
            rp = (
                self.rec_pos[self.rp_off[k] : self.rp_off[k + 1]].reshape(prow, p.n, 2)
                if self.record_positions
                else None
            )
            rs = self.rec_sub[k * rows : (k + 1) * rows]
            try:
                _check_status(p, self.status[k], config, rl, ra, rp, rs, steps)
            except SimulationError as exc:
                raise SimulationError(
                    f"network {k}: {exc}",
                    kind=exc.kind,
                    step=exc.step,
                    time=exc.time,
                    spring=exc.spring,
                    network=k,
                    partial=exc.partial,
                ) from None
            end = p.t0 + steps * config.dt
            out.append(_recording(p, config, rl[:rows], ra, rp, rs, self.status[k], end))
        return out
