"""The compiled simulation loop (Numba): one kernel for guided, faded and free-running control.

Everything here takes flat arrays (struct of arrays) and scalars packed into two small
parameter vectors, so there is exactly one compiled specialisation of the single-network kernel
per integrator (:data:`run_semi_implicit`, :data:`run_adaptive`) and one of :func:`run_batch`
for populations (all cached on disk). Nothing here
allocates inside the time loop, and nothing returns to Python per step. The helpers are
inlined into the loop at Numba IR level (``inline="always"``): a call boundary per step costs
about 40 ns, which matters for small networks.

The packed arrays (``fpar``, ``ipar``, ``status``, ``spar``, ``tmp``, ``isp`` and the arm
record) are laid out by :mod:`lmorph.physics.layout`, and read here by its names only.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from lmorph.physics import layout as L

# Numba's cache keys on this file only: a changed layout must change this file (docs in layout).
_LAYOUT = 3120813538
if L.FINGERPRINT != _LAYOUT:
    raise ImportError(
        f"lmorph.physics.layout changed (fingerprint {L.FINGERPRINT}): set _LAYOUT = "
        f"{L.FINGERPRINT} in {__file__}, which also invalidates Numba's cached kernels"
    )

# the quick stability test skips the command's correction while every load is below this
_TIGHT = 3.5

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_S32, _ONE, _TWO = np.uint64(32), np.uint64(1), np.uint64(2)
_TWO53 = 1.0 / 9007199254740992.0


@njit(cache=True, error_model="numpy")
def _mix(z: np.uint64) -> np.uint64:
    """The splitmix64 output function (a bijective 64-bit hash)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, error_model="numpy")
def gauss(key: np.uint64, step: int, spring: int) -> float:
    """Standard normal number for (key, step, spring): counter based, order independent.

    Box-Muller on two 53-bit uniforms in (0, 1) from the splitmix64 hash of the counter
    ``(step << 32) + 2·spring`` (and + 1); :func:`lmorph.physics.reference.gauss_np` is the
    same function in NumPy.
    """
    c = (np.uint64(step) << _S32) + _TWO * np.uint64(spring)
    h1 = _mix(key + c * _GOLDEN)
    h2 = _mix(key + (c + _ONE) * _GOLDEN)
    u1 = (float(h1 >> _S11) + 0.5) * _TWO53
    u2 = (float(h2 >> _S11) + 0.5) * _TWO53
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


@njit(cache=True, error_model="numpy", inline="always")
def _springs(sw, fr, sidx, spar, lens, row, tmp) -> int:
    """Lengths of all springs into ``lens[row]`` and their forces added to ``fr``; first bad or -1.

    F = k3·D³ + k1·D + d3·v³ + d1·v along the unit vector a→b: +F on a, −F on b. Three
    passes so that the middle one (square root, division, force law) vectorises: gather the
    end differences into ``tmp``, compute, scatter-add in spring order (written out, not as
    helpers, and with the spring count read once: both cost tens of ns per step). ``sw``
    (6, n) is the state as struct of arrays (rows x, y, vx, vy, then gravity x, y) and ``fr``
    (2, n) the forces (rows fx, fy); ``sidx`` (2, s) holds the ends a, b (uint32: unsigned
    indices need no negative-index wraparound, which halves the integer work of the gather and
    the scatter); ``spar`` (NSPAR, s) the spring parameters (:mod:`lmorph.physics.layout`).
    """
    ns = sidx.shape[1]
    for j in range(ns):
        a = sidx[0, j]
        b = sidx[1, j]
        tmp[L.TMP_X, j] = sw[0, b] - sw[0, a]
        tmp[L.TMP_Y, j] = sw[1, b] - sw[1, a]
        tmp[L.TMP_VX, j] = sw[2, b] - sw[2, a]
        tmp[L.TMP_VY, j] = sw[3, b] - sw[3, a]
    ok = True
    for j in range(ns):
        dx = tmp[L.TMP_X, j]
        dy = tmp[L.TMP_Y, j]
        length = np.sqrt(dx * dx + dy * dy)
        inv = 1.0 / length
        ux = dx * inv
        uy = dy * inv
        dl = length - spar[L.REST, j]
        v = tmp[L.TMP_VX, j] * ux + tmp[L.TMP_VY, j] * uy
        ff = (spar[L.K3, j] * dl * dl + spar[L.K1, j]) * dl + (
            spar[L.D3, j] * v * v + spar[L.D1, j]
        ) * v
        tmp[L.TMP_X, j] = ff * ux
        tmp[L.TMP_Y, j] = ff * uy
        lens[row, j] = length
        ok &= length <= spar[L.MAXLEN, j]
    for j in range(ns):
        a = sidx[0, j]
        b = sidx[1, j]
        fxj = tmp[L.TMP_X, j]
        fyj = tmp[L.TMP_Y, j]
        fr[0, a] += fxj
        fr[1, a] += fyj
        fr[0, b] -= fxj
        fr[1, b] -= fyj
    if ok:
        return -1
    for j in range(ns):
        if not (lens[row, j] <= spar[L.MAXLEN, j]):
            return j
    return -1


@njit(cache=True, error_model="numpy", inline="always")
def _springs_bound(sw, fr, sidx, spar, lens, row, tmp):
    """:func:`_springs` (the same arithmetic, so the same forces bit for bit) that also computes
    each spring's stability load at the longest allowed substep H,
    ``e = E0 + EK·Δ² + ED·v² = ((k1 + 3·k3·Δ²)·H² + (d1 + 3·d3·v²)·2H)·D`` (the terms of the
    semi-implicit
    stability condition ``(ω·H)² + 2·c·H < 4`` with the spring's tangent stiffness and
    damping, times the larger weighted degree of its free ends), and returns (first bad spring
    or -1, whether every ``e < 4``, whether every ``e < _TIGHT``), and leaves each spring's
    rate of change of length for :func:`_gershgorin` in ``tmp[TMP_V]``. ``e < 4`` bounds each free
    mass's block-Gershgorin row sum ``Σ_j e_j·w_aj <= max_j e_j·Σ_j w_aj``: within it, the
    state is within the bound."""
    ns = sidx.shape[1]
    for j in range(ns):
        a = sidx[0, j]
        b = sidx[1, j]
        tmp[L.TMP_X, j] = sw[0, b] - sw[0, a]
        tmp[L.TMP_Y, j] = sw[1, b] - sw[1, a]
        tmp[L.TMP_VX, j] = sw[2, b] - sw[2, a]
        tmp[L.TMP_VY, j] = sw[3, b] - sw[3, a]
    ok = True
    within = True
    tight = True
    for j in range(ns):
        dx = tmp[L.TMP_X, j]
        dy = tmp[L.TMP_Y, j]
        length = np.sqrt(dx * dx + dy * dy)
        inv = 1.0 / length
        ux = dx * inv
        uy = dy * inv
        dl = length - spar[L.REST, j]
        v = tmp[L.TMP_VX, j] * ux + tmp[L.TMP_VY, j] * uy
        ff = (spar[L.K3, j] * dl * dl + spar[L.K1, j]) * dl + (
            spar[L.D3, j] * v * v + spar[L.D1, j]
        ) * v
        tmp[L.TMP_X, j] = ff * ux
        tmp[L.TMP_Y, j] = ff * uy
        e = spar[L.E0, j] + spar[L.EK, j] * (dl * dl) + spar[L.ED, j] * (v * v)
        # the rate of change of length as the exact bound takes it (its own rounding)
        tmp[L.TMP_V, j] = (tmp[L.TMP_VX, j] * dx + tmp[L.TMP_VY, j] * dy) * inv
        within &= e < 4.0
        tight &= e < _TIGHT
        lens[row, j] = length
        ok &= length <= spar[L.MAXLEN, j]
    for j in range(ns):
        a = sidx[0, j]
        b = sidx[1, j]
        fxj = tmp[L.TMP_X, j]
        fyj = tmp[L.TMP_Y, j]
        fr[0, a] += fxj
        fr[1, a] += fyj
        fr[0, b] -= fxj
        fr[1, b] -= fyj
    if ok:
        return -1, within, tight
    for j in range(ns):
        if not (lens[row, j] <= spar[L.MAXLEN, j]):
            return j, within, tight
    return -1, within, tight


@njit(cache=True, error_model="numpy", inline="always")
def _bound_h(kq: float, cq: float) -> float:
    """The largest stable step of semi-implicit Euler for a mode with stiffness rate ``kq``
    (ω², 1/s²) and damping rate ``cq`` (1/s): the root of (ω·h)² + 2·c·h = 4 (NaN → 0)."""
    h = 4.0 / (cq + np.sqrt(cq * cq + 4.0 * kq))
    return h if h == h else 0.0


@njit(cache=True, error_model="numpy")
def _gershgorin(spar, sidx, lens, lr, sw, tmp, load, invm, isp, ispw, vin):
    """The stability bound of this state: the largest stable substep, s, over the free masses'
    block-Gershgorin rows ``K_a = Σ_j (k1 + 3·k3·Δ²)·w_aj`` and ``C_a = Σ_j (d1 + 3·d3·v²)·w_aj``,
    v the larger of each spring's rate of change of length now (``tmp[TMP_V]``, from
    :func:`_springs_bound`) and, for the springs between an input and a free mass, with the
    input's velocity changed by ``vin``; and the binding mass (:func:`_binding` names its
    spring). Not inlined (it runs only on steps that fail the quick test). Updates
    ``tmp[TMP_V]`` to those larger rates, uses ``load`` (2, n) as scratch and leaves it
    cleared."""
    ns = sidx.shape[1]
    for r in range(isp.shape[1]):
        j = isp[L.ISP_SPRING, r]
        p = isp[L.ISP_SLOT, r]
        a = sidx[0, j]
        b = sidx[1, j]
        inv = 1.0 / lens[lr, j]
        v1 = (
            tmp[L.TMP_V, j]
            + ispw[L.ISPW_SIGN, r]
            * (vin[0, p] * (sw[0, b] - sw[0, a]) + vin[1, p] * (sw[1, b] - sw[1, a]))
            * inv
        )
        if abs(v1) > abs(tmp[L.TMP_V, j]):
            tmp[L.TMP_V, j] = v1
    for j in range(ns):
        a = sidx[0, j]
        b = sidx[1, j]
        dl = lens[lr, j] - spar[L.REST, j]
        v = tmp[L.TMP_V, j]
        ke = spar[L.K1, j] + 3.0 * spar[L.K3, j] * dl * dl
        ce = spar[L.D1, j] + 3.0 * spar[L.D3, j] * v * v
        load[0, a] += ke * spar[L.WA, j]
        load[1, a] += ce * spar[L.WA, j]
        load[0, b] += ke * spar[L.WB, j]
        load[1, b] += ce * spar[L.WB, j]
    hmin = np.inf
    mb = -1
    for m in range(load.shape[1]):
        if invm[m] > 0.0:
            hb = _bound_h(load[0, m], load[1, m])
            if hb < hmin:
                hmin = hb
                mb = m
        load[0, m] = 0.0
        load[1, m] = 0.0
    return hmin, mb


@njit(cache=True, error_model="numpy")
def _binding(spar, sidx, tmp, mb):
    """The spring that loads mass ``mb`` most in damping, and its speed (for the error that
    names it): reads the rates of change of length :func:`_gershgorin` left in ``tmp[TMP_V]``."""
    ns = sidx.shape[1]
    jb = -1
    best = -1.0
    for j in range(ns):
        a = sidx[0, j]
        b = sidx[1, j]
        w = spar[L.WA, j] if a == mb else (spar[L.WB, j] if b == mb else -1.0)
        v = tmp[L.TMP_V, j]
        c = (spar[L.D1, j] + 3.0 * spar[L.D3, j] * v * v) * w
        if w >= 0.0 and not (c <= best):
            best = c
            jb = j
    speed = abs(tmp[L.TMP_V, jb]) if jb >= 0 else 0.0
    return jb, speed


@njit(cache=True, error_model="numpy", inline="always")
def _move(sw, fr, invm, h) -> None:
    """Semi-implicit Euler for all masses (inverse mass 0 keeps anchors still); clears fr.

    sw (6, n) rows x, y, vx, vy, gravity acceleration x, y (0 unless free); fr (2, n) forces.
    Struct of arrays, so that this loop vectorises (AVX2, 4 masses at a time).
    """
    for i in range(invm.shape[0]):
        vxi = sw[2, i] + h * (fr[0, i] * invm[i] + sw[4, i])
        vyi = sw[3, i] + h * (fr[1, i] * invm[i] + sw[5, i])
        sw[2, i] = vxi
        sw[3, i] = vyi
        sw[0, i] += h * vxi
        sw[1, i] += h * vyi
        fr[0, i] = 0.0
        fr[1, i] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _place(sw, in_idx, in_seg, in_al, in_off, q1, q2, w1, w2, fpar):
    """Put the input masses at their attachment points in ``sw`` (velocity J·omega).

    Returns (elbow x, elbow y, effector x, effector y, cos t1, sin t1, cos t12, sin t12).
    """
    l1 = fpar[L.L1]
    l2 = fpar[L.L2]
    sx = fpar[L.SHOULDER_X]
    sy = fpar[L.SHOULDER_Y]
    c1 = np.cos(q1)
    s1 = np.sin(q1)
    q12 = q1 + q2
    c12 = np.cos(q12)
    s12 = np.sin(q12)
    ex = sx + l1 * c1
    ey = sy + l1 * s1
    evx = -l1 * s1 * w1
    evy = l1 * c1 * w1
    w12 = w1 + w2
    for p in range(in_idx.shape[0]):
        m = in_idx[p]
        al = in_al[p]
        of = in_off[p]
        if in_seg[p] == 0:
            sw[0, m] = sx + al * c1 - of * s1
            sw[1, m] = sy + al * s1 + of * c1
            sw[2, m] = w1 * (-al * s1 - of * c1)
            sw[3, m] = w1 * (al * c1 - of * s1)
        else:
            sw[0, m] = ex + al * c12 - of * s12
            sw[1, m] = ey + al * s12 + of * c12
            sw[2, m] = evx + w12 * (-al * s12 - of * c12)
            sw[3, m] = evy + w12 * (al * c12 - of * s12)
    return ex, ey, ex + l2 * c12, ey + l2 * s12, c1, s1, c12, s12


@njit(cache=True, error_model="numpy", inline="always")
def _motor(cmd, w, gain, limit) -> float:
    t = gain * (cmd - w)
    if t > limit:
        t = limit
    elif t < -limit:
        t = -limit
    return t


@njit(cache=True, error_model="numpy", inline="always")
def _dynamic(fr, sw, in_idx, in_seg, w1, w2, cmd1, cmd2, ex, ey, c1, s1, c12, s12, fpar, h):
    """One semi-implicit Euler velocity update of the two-link arm over a substep ``h``.

    M(q)·dω/dt = τ_motor + Σ_inputs J_pᵀ F_p + τ_gravity − c(q, ω), with the input masses lumped
    into the links (A, M2, S in ``fpar``). Returns (ω1, ω2, τ1, τ2).
    """
    l1 = fpar[L.L1]
    sx = fpar[L.SHOULDER_X]
    sy = fpar[L.SHOULDER_Y]
    a1 = fpar[L.A1]
    a2 = fpar[L.A2]
    m2 = fpar[L.M2]
    gx = fpar[L.GRAVITY_X]
    gy = fpar[L.GRAVITY_Y]
    q1f = 0.0
    q2f = 0.0
    for p in range(in_idx.shape[0]):
        m = in_idx[p]
        ffx = fr[0, m]
        ffy = fr[1, m]
        q1f += (sw[0, m] - sx) * ffy - (sw[1, m] - sy) * ffx
        if in_seg[p] == 1:
            q2f += (sw[0, m] - ex) * ffy - (sw[1, m] - ey) * ffx
    # gravity on the links (first moments of mass rotated into the world frame)
    r1x = c1 * fpar[L.S1X] - s1 * fpar[L.S1Y]
    r1y = s1 * fpar[L.S1X] + c1 * fpar[L.S1Y]
    r2x = c12 * fpar[L.S2X] - s12 * fpar[L.S2Y]
    r2y = s12 * fpar[L.S2X] + c12 * fpar[L.S2Y]
    ax = r2x + m2 * (ex - sx)
    ay = r2y + m2 * (ey - sy)
    q1f += (r1x * gy - r1y * gx) + (ax * gy - ay * gx)
    q2f += r2x * gy - r2y * gx
    ct2 = c12 * c1 + s12 * s1
    st2 = s12 * c1 - c12 * s1
    hm = l1 * (fpar[L.S2X] * ct2 - fpar[L.S2Y] * st2)
    beta = l1 * (-fpar[L.S2X] * st2 - fpar[L.S2Y] * ct2)
    m11 = a1 + a2 + m2 * l1 * l1 + 2.0 * hm
    m12 = a2 + hm
    m22 = a2
    r1 = q1f - beta * w2 * (2.0 * w1 + w2)
    r2 = q2f + beta * w1 * w1
    lim1 = fpar[L.TORQUE1]
    lim2 = fpar[L.TORQUE2]
    if fpar[L.MOTOR] != 0.0:
        t1 = _motor(cmd1, w1, fpar[L.GAIN1], lim1)
        t2 = _motor(cmd2, w2, fpar[L.GAIN2], lim2)
    else:
        # the torques that reach the command in this substep, within the limits
        g1 = (cmd1 - w1) / h
        g2 = (cmd2 - w2) / h
        t1 = m11 * g1 + m12 * g2 - r1
        t2 = m12 * g1 + m22 * g2 - r2
        e1 = abs(t1) - lim1
        e2 = abs(t2) - lim2
        if e1 > 0.0 or e2 > 0.0:
            if e1 * (lim2 + 1.0) >= e2 * (lim1 + 1.0):
                t1 = min(max(t1, -lim1), lim1)
                t2 = min(max(m12 * (r1 + t1 - m12 * g2) / m11 + m22 * g2 - r2, -lim2), lim2)
            else:
                t2 = min(max(t2, -lim2), lim2)
                t1 = min(max(m11 * g1 + m12 * (r2 + t2 - m12 * g1) / m22 - r1, -lim1), lim1)
    r1 += t1
    r2 += t2
    det = m11 * m22 - m12 * m12
    acc1 = (m22 * r1 - m12 * r2) / det
    acc2 = (m11 * r2 - m12 * r1) / det
    return w1 + h * acc1, w2 + h * acc2, t1, t2


def _network_kernel(adaptive: bool):
    """The single-network kernel of one integrator (``adaptive`` False: semi-implicit).

    One source, two compiled loops: with the adaptive integrator's code in the same loop the
    semi-implicit steps cost about 40 ns more (the larger loop body), so each integrator gets
    its own specialisation, in which the other's branches are compiled away.
    """

    def run_network(
        st,
        qw,
        invm,
        grav,
        sidx,
        spar,
        in_idx,
        in_seg,
        in_al,
        in_off,
        isp,
        ispw,
        vpre,
        lam,
        wout,
        bout,
        win_k,
        win_s,
        win_f,
        win_ptr,
        win_idx,
        sig,
        sig_idx,
        sig_w,
        fpar,
        ipar,
        key,
        rec_len,
        rec_arm,
        rec_pos,
        rec_sub,
        f,
        tmp,
        vin,
        status,
    ) -> None:
        """Simulate one network for ``ipar[STEPS]`` steps; ``st`` and ``qw`` are updated in place.

        ``adaptive`` (the factory's argument) is a compile-time constant here.

        Shapes: st (n, 4) = x, y, vx, vy; invm (n,); grav, f (n, 2) (st and f C-contiguous);
        sidx (2, s) spring ends (uint32); spar (NSPAR, s); tmp (NTMP, s) scratch; in_* (k,) the
        inputs; isp (2, m) and ispw (NISPW, m) the springs between an input and a free mass;
        vin (2, k) scratch;
        qw (4,) = angles, omega; vpre (m, 2); lam (m,); wout (2, s); bout (2,);
        force windows: win_k (w, 2) substep ranges [k0, k1) (semi-implicit), win_s (w, 2) the
        window in steps from the run's start (adaptive: substep k of n in step i is on while
        ``s0 <= i + k/n < s1``, within 1e-9 of a substep), win_f (w, 2) the force, win_ptr (w + 1,)
        and win_idx the masses;
        sig (steps or 1,) the per-step input signal u, sig_idx (k,) the masses it drives and
        sig_w (k, 2) their weights: force ``sig_w[p]·u[i]`` on mass ``sig_idx[p]`` during step i
        (k = 0: no input);
        rec_len (rows + 1, s) (the last row is scratch for unrecorded steps);
        rec_arm (rows, ARM_COLS); rec_pos (rows or 0, n, 2); rec_sub (rows,) int64, the
        substeps of the step after each row (0 on the last); f (n, 2) scratch;
        status (NS,). Layout of fpar, ipar, spar, tmp, isp, status and rec_arm:
        :mod:`lmorph.physics.layout`.
        """
        steps = ipar[L.STEPS]
        nmin = ipar[L.SUBSTEPS]
        every = ipar[L.RECORD_EVERY]
        has_arm = ipar[L.HAS_ARM] != 0
        dyn = ipar[L.DYNAMIC] != 0
        rpos = ipar[L.RECORD_POSITIONS] != 0
        vst = ipar[L.VPRE_STRIDE]
        lst = ipar[L.LAM_STRIDE]
        cap = ipar[L.MAX_SUBSTEPS]
        dt = fpar[L.DT]
        safety = fpar[L.SAFETY]
        hfix = dt / nmin
        reach = fpar[L.REACH]
        iload = fpar[L.INPUT_LOAD]
        lever = np.sqrt(4.0 * iload)
        lo1 = fpar[L.LO1]
        hi1 = fpar[L.HI1]
        lo2 = fpar[L.LO2]
        hi2 = fpar[L.HI2]
        sigma = fpar[L.SENSOR_NOISE]
        n = st.shape[0]
        ns = sidx.shape[1]
        nwin = win_k.shape[0]
        nsig = sig_idx.shape[0]
        nin = in_idx.shape[0]
        nisp = isp.shape[1]
        # Inside the loop the state is a struct of arrays, sw (6, n): x, y, vx, vy, gravity x, y
        # (allocated once per call, copied back to st at the end), and f is used as fr (2, n): fx,
        # fy. The mass update then vectorises; the gather and scatter cost the same as with (n, 4).
        sw = np.empty((6, n))
        load = np.zeros((2, n))
        for i in range(n):
            for c in range(4):
                sw[c, i] = st[i, c]
            sw[4, i] = grav[i, 0]
            sw[5, i] = grav[i, 1]
        fr = f.reshape((2, n))
        q1 = qw[0]
        q2 = qw[1]
        w1 = qw[2]
        w2 = qw[3]
        for i in range(n):
            fr[0, i] = 0.0
            fr[1, i] = 0.0
        for c in range(status.shape[0]):
            status[c] = 0.0
        status[L.SPRING] = -1.0
        ex = ey = fxe = fye = c1 = s1 = c12 = s12 = 0.0
        if has_arm:
            ex, ey, fxe, fye, c1, s1, c12, s12 = _place(
                sw, in_idx, in_seg, in_al, in_off, q1, q2, w1, w2, fpar
            )
        stop = False
        scratch = rec_len.shape[0] - 1
        row = 0
        count = 0
        nsub = nmin
        total = 0
        most = 0
        for i in range(steps + 1):
            rec = count == 0
            lr = row if rec else scratch
            if adaptive:
                bad, within, tight = _springs_bound(sw, fr, sidx, spar, rec_len, lr, tmp)
            else:
                bad = _springs(sw, fr, sidx, spar, rec_len, lr, tmp)
            if bad >= 0 or not (abs(w1) + abs(w2) + abs(q1) + abs(q2) < np.inf):
                status[L.CODE] = L.ARM_NONFINITE
                if bad >= 0:
                    length = rec_len[lr, bad]
                    status[L.CODE] = L.RUNAWAY if length < np.inf else L.NONFINITE
                    status[L.SPRING] = bad
                    status[L.VALUE] = length
                status[L.STEP] = i
                status[L.ROWS] = row
                break
            # the command from this state
            ti = i if i < steps else steps - 1
            if ti < 0:
                ti = 0
            cm1 = vpre[ti * vst, 0]
            cm2 = vpre[ti * vst, 1]
            li = lam[ti * lst]
            if li != 1.0:
                r1 = bout[0]
                r2 = bout[1]
                if sigma > 0.0:
                    for j in range(ns):
                        lj = rec_len[lr, j] + sigma * gauss(key, i, j)
                        r1 += wout[0, j] * lj
                        r2 += wout[1, j] * lj
                else:
                    for j in range(ns):
                        lj = rec_len[lr, j]
                        r1 += wout[0, j] * lj
                        r2 += wout[1, j] * lj
                cm1 = li * cm1 + (1.0 - li) * r1
                cm2 = li * cm2 + (1.0 - li) * r2
            if rec:
                rec_arm[row, L.EFFECTOR_X] = fxe
                rec_arm[row, L.EFFECTOR_Y] = fye
                rec_arm[row, L.ANGLE1] = q1
                rec_arm[row, L.ANGLE2] = q2
                rec_arm[row, L.OMEGA1] = w1
                rec_arm[row, L.OMEGA2] = w2
                rec_arm[row, L.COMMAND1] = cm1
                rec_arm[row, L.COMMAND2] = cm2
                rec_arm[row, L.TORQUE_1] = 0.0
                rec_arm[row, L.TORQUE_2] = 0.0
                rec_sub[row] = 0
                if rpos:
                    for m in range(n):
                        rec_pos[row, m, 0] = sw[0, m]
                        rec_pos[row, m, 1] = sw[1, m]
            if i == steps:
                if rec and dyn and has_arm:
                    # the torque the final state would get (forces on the inputs are in f)
                    t1, t2 = _dynamic(
                        fr,
                        sw,
                        in_idx,
                        in_seg,
                        w1,
                        w2,
                        cm1,
                        cm2,
                        ex,
                        ey,
                        c1,
                        s1,
                        c12,
                        s12,
                        fpar,
                        dt / nsub,
                    )[2:]
                    rec_arm[row, L.TORQUE_1] = t1
                    rec_arm[row, L.TORQUE_2] = t2
                for m in range(n):
                    fr[0, m] = 0.0
                    fr[1, m] = 0.0
                break
            if adaptive:
                # the stability test (written out here: every array handed to an inlined helper
                # costs reference counting per step). The springs between an input and a free mass
                # are also taken with the velocity the command gives the input, J·(cmd − ω) more
                # than now (vin); the larger damping load counts. Within the quick per-spring test
                # the step takes the fewest substeps; else the bound itself decides. The inputs'
                # change of speed is at most dmax. A spring's corrected load is
                # e' = e + ED_j·(v1² − v0²) <= e + 2·dmax·sqrt(e·ED_j) + ED_j·dmax² (as
                # ED_j·v0² <= e, and ED_j <= INPUT_LOAD): with every e < _TIGHT
                # and that growth below 4 − _TIGHT, no corrected load reaches 4 and the
                # correction is skipped.
                l1 = fpar[L.L1]
                dw1 = cm1 - w1
                dw12 = cm1 + cm2 - w1 - w2
                dmax = abs(dw1) * (l1 + reach) + abs(dw12) * reach
                growth = 2.0 * dmax * lever + iload * dmax * dmax
                if not (tight and growth < 4.0 - _TIGHT):
                    for p in range(nin):
                        al = in_al[p]
                        of = in_off[p]
                        if in_seg[p] == 0:
                            vin[0, p] = dw1 * (-al * s1 - of * c1)
                            vin[1, p] = dw1 * (al * c1 - of * s1)
                        else:
                            vin[0, p] = -l1 * s1 * dw1 + dw12 * (-al * s12 - of * c12)
                            vin[1, p] = l1 * c1 * dw1 + dw12 * (al * c12 - of * s12)
                    for r in range(nisp):
                        j = isp[L.ISP_SPRING, r]
                        p = isp[L.ISP_SLOT, r]
                        a = sidx[0, j]
                        b = sidx[1, j]
                        length = rec_len[lr, j]
                        ux = (sw[0, b] - sw[0, a]) / length
                        uy = (sw[1, b] - sw[1, a]) / length
                        v0 = (sw[2, b] - sw[2, a]) * ux + (sw[3, b] - sw[3, a]) * uy
                        v1 = v0 + ispw[L.ISPW_SIGN, r] * (vin[0, p] * ux + vin[1, p] * uy)
                        dl = length - spar[L.REST, j]
                        e0 = spar[L.E0, j] + spar[L.EK, j] * (dl * dl) + spar[L.ED, j] * (v0 * v0)
                        d2 = max(v1 * v1 - v0 * v0, 0.0)
                        within &= e0 + spar[L.ED, j] * d2 < 4.0
                nsub = nmin
                if not within:
                    hmin, mb = _gershgorin(
                        spar, sidx, rec_len, lr, sw, tmp, load, invm, isp, ispw, vin
                    )
                    need = dt / (safety * hmin)
                    if not (need <= cap):
                        jb, speed = _binding(spar, sidx, tmp, mb)
                        status[L.CODE] = L.BOUND
                        status[L.STEP] = i
                        status[L.SPRING] = jb
                        status[L.VALUE] = need
                        status[L.SPEED] = speed
                        status[L.ROWS] = row + 1 if rec else row
                        break
                    if need > nmin:
                        nsub = int(np.ceil(need))
            h = hfix if nsub == nmin else dt / nsub
            total += nsub
            if nsub > most:
                most = nsub
            if rec:
                rec_sub[row] = nsub
            tsum1 = 0.0
            tsum2 = 0.0
            for k in range(nsub):
                g = i * nsub + k
                if k > 0:
                    bad = _springs(sw, fr, sidx, spar, rec_len, scratch, tmp)
                    if bad >= 0:
                        length = rec_len[scratch, bad]
                        status[L.CODE] = L.RUNAWAY if length < np.inf else L.NONFINITE
                        status[L.STEP] = i
                        status[L.SPRING] = bad
                        status[L.SUBSTEP] = k
                        status[L.VALUE] = length
                        stop = True
                        break
                for wd in range(nwin):
                    if adaptive:
                        on = win_s[wd, 0] * nsub - 1e-9 <= g and g < win_s[wd, 1] * nsub - 1e-9
                    else:
                        on = win_k[wd, 0] <= g and g < win_k[wd, 1]
                    if on:
                        wfx = win_f[wd, 0]
                        wfy = win_f[wd, 1]
                        for p in range(win_ptr[wd], win_ptr[wd + 1]):
                            fr[0, win_idx[p]] += wfx
                            fr[1, win_idx[p]] += wfy
                if nsig > 0:
                    ui = sig[i]
                    for p in range(nsig):
                        fr[0, sig_idx[p]] += sig_w[p, 0] * ui
                        fr[1, sig_idx[p]] += sig_w[p, 1] * ui
                if has_arm:
                    if dyn:
                        w1, w2, t1, t2 = _dynamic(
                            fr,
                            sw,
                            in_idx,
                            in_seg,
                            w1,
                            w2,
                            cm1,
                            cm2,
                            ex,
                            ey,
                            c1,
                            s1,
                            c12,
                            s12,
                            fpar,
                            h,
                        )
                        tsum1 += t1
                        tsum2 += t2
                    else:
                        w1 = cm1
                        w2 = cm2
                    q1 += h * w1
                    q2 += h * w2
                    if q1 < lo1:
                        q1 = lo1
                        w1 = max(w1, 0.0)
                    elif q1 > hi1:
                        q1 = hi1
                        w1 = min(w1, 0.0)
                    if q2 < lo2:
                        q2 = lo2
                        w2 = max(w2, 0.0)
                    elif q2 > hi2:
                        q2 = hi2
                        w2 = min(w2, 0.0)
                _move(sw, fr, invm, h)
                if has_arm:
                    ex, ey, fxe, fye, c1, s1, c12, s12 = _place(
                        sw, in_idx, in_seg, in_al, in_off, q1, q2, w1, w2, fpar
                    )
            if stop:
                status[L.NSUB] = nsub
                status[L.ROWS] = row + 1 if rec else row
                break
            if rec:
                if dyn:
                    rec_arm[row, L.TORQUE_1] = tsum1 / nsub
                    rec_arm[row, L.TORQUE_2] = tsum2 / nsub
                row += 1
            count += 1
            if count == every:
                count = 0
        if status[L.CODE] != L.OK and status[L.NSUB] == 0.0:
            status[L.NSUB] = nsub
        status[L.SUBSTEPS_TOTAL] = total
        status[L.SUBSTEPS_MAX] = most
        for i in range(n):
            for c in range(4):
                st[i, c] = sw[c, i]
        qw[0] = q1
        qw[1] = q2
        qw[2] = w1
        qw[3] = w2

    # Each specialisation its own name: Numba names its cache files and its compiled symbols
    # after the qualified name, and two closures of one name got each other's code in a
    # process that had run both (run_batch then ran the semi-implicit loop for an adaptive
    # network; tests/test_physics.py::test_batch_is_bit_identical_to_single_runs after a
    # semi-implicit run).
    name = "run_adaptive" if adaptive else "run_semi_implicit"
    run_network.__name__ = name
    run_network.__qualname__ = f"_network_kernel.<locals>.{name}"
    return njit(cache=True, error_model="numpy")(run_network)


run_semi_implicit = _network_kernel(False)
run_adaptive = _network_kernel(True)


@njit(cache=True, error_model="numpy", parallel=True)
def run_batch(
    moff,
    soff,
    ioff,
    pioff,
    voff,
    loff,
    woff,
    st,
    qw,
    invm,
    grav,
    sidx,
    spar,
    in_idx,
    in_seg,
    in_al,
    in_off,
    isp,
    ispw,
    vpre,
    lam,
    wout,
    bout,
    win_rows,
    win_k,
    win_s,
    win_f,
    win_ptr,
    win_idx,
    goff,
    gioff,
    sig,
    sig_idx,
    sig_w,
    fpar,
    ipar,
    keys,
    rlen_off,
    rarm_off,
    rpos_off,
    rec_len,
    rec_arm,
    rec_pos,
    rec_sub,
    f,
    tmp,
    vin,
    status,
) -> None:
    """The single-network kernel (:data:`run_semi_implicit` or :data:`run_adaptive`, by each
    network's ``ipar[INTEGRATOR]``) for many networks in parallel (prange), ragged arrays via
    offsets.

    Network ``k`` owns masses ``moff[k]:moff[k+1]`` (rows of st, grav, f; spring ends are
    local indices); springs ``soff[k]:soff[k+1]`` (blocks ``2·soff[k]:2·soff[k+1]`` of the
    flat sidx, ``NSPAR·soff[k]:…`` of spar, ``NTMP·soff[k]:…`` of tmp); inputs
    ``ioff[k]:ioff[k+1]`` (and ``2·ioff[k]:2·ioff[k+1]`` of vin); input springs
    ``pioff[k]:pioff[k+1]`` (blocks ``2·pioff[k]:2·pioff[k+1]`` of the flat isp and
    ``NISPW·pioff[k]:…`` of ispw; local indices);
    v_pre rows ``voff[k]:voff[k+1]``; lam rows ``loff[k]:loff[k+1]``;
    readout weights ``woff[k]:woff[k+1]`` (2·s, row-major); force windows
    ``win_rows[k]:win_rows[k+1]`` (their ``win_ptr`` block starts at ``win_rows[k] + k``,
    pointers into the shared ``win_idx``); input signal rows ``goff[k]:goff[k+1]`` of ``sig``
    and driven masses ``gioff[k]:gioff[k+1]`` of ``sig_idx``/``sig_w``; and the recording
    blocks starting at ``rlen_off[k]`` (rows + 1 rows of lengths), ``rarm_off[k]``,
    ``rpos_off[k]`` and ``k·rows`` (rec_sub).
    fpar (N, NF), ipar (N, NI), qw (N, 4), bout (N, 2), status (N, NS).
    """
    nnet = moff.shape[0] - 1
    for k in prange(nnet):
        m0 = moff[k]
        m1 = moff[k + 1]
        s0 = soff[k]
        s1 = soff[k + 1]
        i0 = ioff[k]
        i1 = ioff[k + 1]
        p0 = pioff[k]
        p1 = pioff[k + 1]
        w0 = win_rows[k]
        w1 = win_rows[k + 1]
        n = m1 - m0
        ns = s1 - s0
        rows = ipar[k, L.STEPS] // ipar[k, L.RECORD_EVERY] + 1
        prow = rows if ipar[k, L.RECORD_POSITIONS] != 0 else 0
        rl = rec_len[rlen_off[k] : rlen_off[k] + (rows + 1) * ns].reshape((rows + 1, ns))
        ra = rec_arm[rarm_off[k] : rarm_off[k] + rows * L.ARM_COLS].reshape((rows, L.ARM_COLS))
        rp = rec_pos[rpos_off[k] : rpos_off[k] + prow * n * 2].reshape((prow, n, 2))
        st_k = st[m0:m1]
        qw_k = qw[k]
        invm_k = invm[m0:m1]
        grav_k = grav[m0:m1]
        sidx_k = sidx[2 * s0 : 2 * s1].reshape((2, ns))
        spar_k = spar[L.NSPAR * s0 : L.NSPAR * s1].reshape((L.NSPAR, ns))
        in_idx_k = in_idx[i0:i1]
        in_seg_k = in_seg[i0:i1]
        in_al_k = in_al[i0:i1]
        in_off_k = in_off[i0:i1]
        isp_k = isp[2 * p0 : 2 * p1].reshape((2, p1 - p0))
        ispw_k = ispw[L.NISPW * p0 : L.NISPW * p1].reshape((L.NISPW, p1 - p0))
        vpre_k = vpre[voff[k] : voff[k + 1]]
        lam_k = lam[loff[k] : loff[k + 1]]
        wout_k = wout[woff[k] : woff[k + 1]].reshape((2, ns))
        bout_k = bout[k]
        win_k_k = win_k[w0:w1]
        win_s_k = win_s[w0:w1]
        win_f_k = win_f[w0:w1]
        win_ptr_k = win_ptr[w0 + k : w1 + k + 1]
        win_idx_k = win_idx
        sig_k = sig[goff[k] : goff[k + 1]]
        sig_idx_k = sig_idx[gioff[k] : gioff[k + 1]]
        sig_w_k = sig_w[gioff[k] : gioff[k + 1]]
        fpar_k = fpar[k]
        ipar_k = ipar[k]
        key_k = keys[k]
        rl_k = rl
        ra_k = ra
        rp_k = rp
        rsub_k = rec_sub[k * rows : (k + 1) * rows]
        f_k = f[m0:m1]
        tmp_k = tmp[L.NTMP * s0 : L.NTMP * s1].reshape((L.NTMP, ns))
        vin_k = vin[2 * i0 : 2 * i1].reshape((2, i1 - i0))
        status_k = status[k]
        if ipar[k, L.INTEGRATOR] == L.ADAPTIVE:
            run_adaptive(
                st_k,
                qw_k,
                invm_k,
                grav_k,
                sidx_k,
                spar_k,
                in_idx_k,
                in_seg_k,
                in_al_k,
                in_off_k,
                isp_k,
                ispw_k,
                vpre_k,
                lam_k,
                wout_k,
                bout_k,
                win_k_k,
                win_s_k,
                win_f_k,
                win_ptr_k,
                win_idx_k,
                sig_k,
                sig_idx_k,
                sig_w_k,
                fpar_k,
                ipar_k,
                key_k,
                rl_k,
                ra_k,
                rp_k,
                rsub_k,
                f_k,
                tmp_k,
                vin_k,
                status_k,
            )
        else:
            run_semi_implicit(
                st_k,
                qw_k,
                invm_k,
                grav_k,
                sidx_k,
                spar_k,
                in_idx_k,
                in_seg_k,
                in_al_k,
                in_off_k,
                isp_k,
                ispw_k,
                vpre_k,
                lam_k,
                wout_k,
                bout_k,
                win_k_k,
                win_s_k,
                win_f_k,
                win_ptr_k,
                win_idx_k,
                sig_k,
                sig_idx_k,
                sig_w_k,
                fpar_k,
                ipar_k,
                key_k,
                rl_k,
                ra_k,
                rp_k,
                rsub_k,
                f_k,
                tmp_k,
                vin_k,
                status_k,
            )
