"""The compiled simulation loop (Numba): one kernel for guided, faded and free-running control.

Everything here takes flat arrays (struct of arrays) and scalars packed into two small
parameter vectors, so there is exactly one compiled specialisation of :func:`run_network` for
single runs and one of :func:`run_batch` for populations (both cached on disk). Nothing here
allocates inside the time loop, and nothing returns to Python per step. The helpers are
inlined into the loop at Numba IR level (``inline="always"``): a call boundary per step costs
about 40 ns, which matters for small networks.

Parameter vectors (see :mod:`lmorph.physics.simulate` for how they are filled):

``fpar`` (float64, :data:`NF`):
    0 h (substep, s) · 1 L1 · 2 L2 · 3 shoulder x · 4 shoulder y ·
    5 A1 (link 1 inertia about the shoulder, inputs included) · 6 A2 (link 2 about the elbow) ·
    7 M2 (link 2 total mass) · 8, 9 S1 (link 1 first moment of mass, link frame) · 10, 11 S2 ·
    12, 13 motor gains · 14, 15 torque limits · 16, 17 gravity · 18..21 joint limits
    (lo1, hi1, lo2, hi2, rad; ±inf when none) · 22 sensor noise sigma ·
    23 motor model (0 ideal velocity motor, 1 proportional with the gains)
``ipar`` (int64, :data:`NI`):
    0 steps · 1 substeps · 2 record_every · 3 has_arm · 4 dynamic · 5 record_positions ·
    6 v_pre row stride (0 or 1) · 7 lam row stride (0 or 1)
``status`` (float64, 5), written by the kernel:
    0 code (0 ok, 1 non-finite length, 2 runaway extension, 3 arm state not finite) ·
    1 step · 2 spring · 3 substep · 4 the offending length
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

NF = 24
NI = 8
OK, NONFINITE, RUNAWAY, ARM_NONFINITE = 0, 1, 2, 3

# Columns of the per-row arm record (rows, ARM_COLS).
ARM_COLS = 10  # effector x, y · angles 1, 2 · omega 1, 2 · command 1, 2 · torque 1, 2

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
    end differences into ``tmp`` (4, s), compute, scatter-add in spring order. ``sw`` (6, n)
    is the state as struct of arrays (rows x, y, vx, vy, then gravity x, y) and ``fr`` (2, n)
    the forces (rows fx, fy); ``sidx`` (2, s) holds the ends a, b (uint32: unsigned indices
    need no negative-index wraparound, which halves the integer work of the gather and the
    scatter); ``spar`` (6, s) rest length, k1, k3, d1, d3 and the largest length.
    """
    ns = sidx.shape[1]
    for j in range(ns):
        a = sidx[0, j]
        b = sidx[1, j]
        tmp[0, j] = sw[0, b] - sw[0, a]
        tmp[1, j] = sw[1, b] - sw[1, a]
        tmp[2, j] = sw[2, b] - sw[2, a]
        tmp[3, j] = sw[3, b] - sw[3, a]
    ok = True
    for j in range(ns):
        dx = tmp[0, j]
        dy = tmp[1, j]
        length = np.sqrt(dx * dx + dy * dy)
        inv = 1.0 / length
        ux = dx * inv
        uy = dy * inv
        dl = length - spar[0, j]
        v = tmp[2, j] * ux + tmp[3, j] * uy
        ff = (spar[2, j] * dl * dl + spar[1, j]) * dl + (spar[4, j] * v * v + spar[3, j]) * v
        tmp[0, j] = ff * ux
        tmp[1, j] = ff * uy
        lens[row, j] = length
        ok &= length <= spar[5, j]
    for j in range(ns):
        a = sidx[0, j]
        b = sidx[1, j]
        fxj = tmp[0, j]
        fyj = tmp[1, j]
        fr[0, a] += fxj
        fr[1, a] += fyj
        fr[0, b] -= fxj
        fr[1, b] -= fyj
    if ok:
        return -1
    for j in range(ns):
        if not (lens[row, j] <= spar[5, j]):
            return j
    return -1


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
    l1 = fpar[1]
    l2 = fpar[2]
    sx = fpar[3]
    sy = fpar[4]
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
def _dynamic(fr, sw, in_idx, in_seg, w1, w2, cmd1, cmd2, ex, ey, c1, s1, c12, s12, fpar):
    """One semi-implicit Euler velocity update of the two-link arm.

    M(q)·dω/dt = τ_motor + Σ_inputs J_pᵀ F_p + τ_gravity − c(q, ω), with the input masses lumped
    into the links (A, M2, S in ``fpar``). Returns (ω1, ω2, τ1, τ2).
    """
    h = fpar[0]
    l1 = fpar[1]
    sx = fpar[3]
    sy = fpar[4]
    a1 = fpar[5]
    a2 = fpar[6]
    m2 = fpar[7]
    gx = fpar[16]
    gy = fpar[17]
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
    r1x = c1 * fpar[8] - s1 * fpar[9]
    r1y = s1 * fpar[8] + c1 * fpar[9]
    r2x = c12 * fpar[10] - s12 * fpar[11]
    r2y = s12 * fpar[10] + c12 * fpar[11]
    ax = r2x + m2 * (ex - sx)
    ay = r2y + m2 * (ey - sy)
    q1f += (r1x * gy - r1y * gx) + (ax * gy - ay * gx)
    q2f += r2x * gy - r2y * gx
    ct2 = c12 * c1 + s12 * s1
    st2 = s12 * c1 - c12 * s1
    hm = l1 * (fpar[10] * ct2 - fpar[11] * st2)
    beta = l1 * (-fpar[10] * st2 - fpar[11] * ct2)
    m11 = a1 + a2 + m2 * l1 * l1 + 2.0 * hm
    m12 = a2 + hm
    m22 = a2
    r1 = q1f - beta * w2 * (2.0 * w1 + w2)
    r2 = q2f + beta * w1 * w1
    lim1 = fpar[14]
    lim2 = fpar[15]
    if fpar[23] != 0.0:
        t1 = _motor(cmd1, w1, fpar[12], lim1)
        t2 = _motor(cmd2, w2, fpar[13], lim2)
    else:
        # the torques that reach the command in this step, within the limits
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


@njit(cache=True, error_model="numpy")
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
    vpre,
    lam,
    wout,
    bout,
    win_k,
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
    f,
    tmp,
    status,
) -> None:
    """Simulate one network for ``ipar[0]`` steps; ``st`` and ``qw`` are updated in place.

    Shapes: st (n, 4) = x, y, vx, vy; invm (n,); grav, f (n, 2) (st and f C-contiguous);
    sidx (2, s) spring ends (uint32);
    spar (6, s) rest length, k1, k3, d1, d3, largest length; tmp (4, s); in_* (k,);
    qw (4,) = angles, omega; vpre (m, 2); lam (m,); wout (2, s); bout (2,);
    win_k (w, 2) substep ranges [k0, k1); win_f (w, 2); win_ptr (w + 1,);
    sig (steps or 1,) the per-step input signal u, sig_idx (k,) the masses it drives and
    sig_w (k, 2) their weights: force ``sig_w[p]·u[i]`` on mass ``sig_idx[p]`` during step i
    (k = 0: no input);
    rec_len (rows + 1, s) (the last row is scratch for unrecorded steps);
    rec_arm (rows, ARM_COLS); rec_pos (rows or 0, n, 2); f (n, 2) and tmp (4, s) scratch
    (their contents on return are unspecified); status (5,).
    """
    steps = ipar[0]
    nsub = ipar[1]
    every = ipar[2]
    has_arm = ipar[3] != 0
    dyn = ipar[4] != 0
    rpos = ipar[5] != 0
    vst = ipar[6]
    lst = ipar[7]
    h = fpar[0]
    lo1 = fpar[18]
    hi1 = fpar[19]
    lo2 = fpar[20]
    hi2 = fpar[21]
    sigma = fpar[22]
    n = st.shape[0]
    ns = sidx.shape[1]
    nwin = win_k.shape[0]
    nsig = sig_idx.shape[0]
    # Inside the loop the state is a struct of arrays, sw (6, n): x, y, vx, vy, gravity x, y
    # (allocated once per call, copied back to st at the end), and f is used as fr (2, n): fx,
    # fy. The mass update then vectorises; the gather and scatter cost the same as with (n, 4).
    sw = np.empty((6, n))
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
    for c in range(5):
        status[c] = 0.0
    ex = ey = fxe = fye = c1 = s1 = c12 = s12 = 0.0
    if has_arm:
        ex, ey, fxe, fye, c1, s1, c12, s12 = _place(
            sw, in_idx, in_seg, in_al, in_off, q1, q2, w1, w2, fpar
        )
    stop = False
    scratch = rec_len.shape[0] - 1
    row = 0
    count = 0
    for i in range(steps + 1):
        rec = count == 0
        lr = row if rec else scratch
        bad = _springs(sw, fr, sidx, spar, rec_len, lr, tmp)
        if bad >= 0 or not (abs(w1) + abs(w2) + abs(q1) + abs(q2) < np.inf):
            status[0] = ARM_NONFINITE
            if bad >= 0:
                length = rec_len[lr, bad]
                status[0] = RUNAWAY if length < np.inf else NONFINITE
                status[2] = bad
                status[4] = length
            status[1] = i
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
            rec_arm[row, 0] = fxe
            rec_arm[row, 1] = fye
            rec_arm[row, 2] = q1
            rec_arm[row, 3] = q2
            rec_arm[row, 4] = w1
            rec_arm[row, 5] = w2
            rec_arm[row, 6] = cm1
            rec_arm[row, 7] = cm2
            rec_arm[row, 8] = 0.0
            rec_arm[row, 9] = 0.0
            if rpos:
                for m in range(n):
                    rec_pos[row, m, 0] = sw[0, m]
                    rec_pos[row, m, 1] = sw[1, m]
        if i == steps:
            if rec and dyn and has_arm:
                # the torque the final state would get (forces on the inputs are in f)
                t1, t2 = _dynamic(
                    fr, sw, in_idx, in_seg, w1, w2, cm1, cm2, ex, ey, c1, s1, c12, s12, fpar
                )[2:]
                rec_arm[row, 8] = t1
                rec_arm[row, 9] = t2
            for m in range(n):
                fr[0, m] = 0.0
                fr[1, m] = 0.0
            break
        tsum1 = 0.0
        tsum2 = 0.0
        for k in range(nsub):
            g = i * nsub + k
            if k > 0:
                bad = _springs(sw, fr, sidx, spar, rec_len, scratch, tmp)
                if bad >= 0:
                    length = rec_len[scratch, bad]
                    status[0] = RUNAWAY if length < np.inf else NONFINITE
                    status[1] = i
                    status[2] = bad
                    status[3] = k
                    status[4] = length
                    stop = True
                    break
            for wd in range(nwin):
                if win_k[wd, 0] <= g and g < win_k[wd, 1]:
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
                        fr, sw, in_idx, in_seg, w1, w2, cm1, cm2, ex, ey, c1, s1, c12, s12, fpar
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
            break
        if rec:
            if dyn:
                rec_arm[row, 8] = tsum1 / nsub
                rec_arm[row, 9] = tsum2 / nsub
            row += 1
        count += 1
        if count == every:
            count = 0
    for i in range(n):
        for c in range(4):
            st[i, c] = sw[c, i]
    qw[0] = q1
    qw[1] = q2
    qw[2] = w1
    qw[3] = w2


@njit(cache=True, error_model="numpy", parallel=True)
def run_batch(
    moff,
    soff,
    ioff,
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
    vpre,
    lam,
    wout,
    bout,
    win_rows,
    win_k,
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
    f,
    tmp,
    status,
) -> None:
    """:func:`run_network` for many networks in parallel (prange), ragged arrays via offsets.

    Network ``k`` owns masses ``moff[k]:moff[k+1]`` (rows of st, grav, f; spring ends are
    local indices); springs ``soff[k]:soff[k+1]`` (blocks ``2·soff[k]:2·soff[k+1]`` of the
    flat sidx, ``6·soff[k]:6·soff[k+1]`` of spar, ``4·soff[k]:4·soff[k+1]`` of tmp); inputs
    ``ioff[k]:ioff[k+1]``; v_pre rows ``voff[k]:voff[k+1]``; lam rows ``loff[k]:loff[k+1]``;
    readout weights ``woff[k]:woff[k+1]`` (2·s, row-major); force windows
    ``win_rows[k]:win_rows[k+1]`` (their ``win_ptr`` block starts at ``win_rows[k] + k``,
    pointers into the shared ``win_idx``); input signal rows ``goff[k]:goff[k+1]`` of ``sig``
    and driven masses ``gioff[k]:gioff[k+1]`` of ``sig_idx``/``sig_w``; and the recording
    blocks starting at ``rlen_off[k]`` (rows + 1 rows of lengths), ``rarm_off[k]``,
    ``rpos_off[k]``.
    fpar (N, NF), ipar (N, NI), qw (N, 4), bout (N, 2), status (N, 5).
    """
    nnet = moff.shape[0] - 1
    for k in prange(nnet):
        m0 = moff[k]
        m1 = moff[k + 1]
        s0 = soff[k]
        s1 = soff[k + 1]
        i0 = ioff[k]
        i1 = ioff[k + 1]
        w0 = win_rows[k]
        w1 = win_rows[k + 1]
        n = m1 - m0
        ns = s1 - s0
        rows = ipar[k, 0] // ipar[k, 2] + 1
        prow = rows if ipar[k, 5] != 0 else 0
        rl = rec_len[rlen_off[k] : rlen_off[k] + (rows + 1) * ns].reshape((rows + 1, ns))
        ra = rec_arm[rarm_off[k] : rarm_off[k] + rows * ARM_COLS].reshape((rows, ARM_COLS))
        rp = rec_pos[rpos_off[k] : rpos_off[k] + prow * n * 2].reshape((prow, n, 2))
        run_network(
            st[m0:m1],
            qw[k],
            invm[m0:m1],
            grav[m0:m1],
            sidx[2 * s0 : 2 * s1].reshape((2, ns)),
            spar[6 * s0 : 6 * s1].reshape((6, ns)),
            in_idx[i0:i1],
            in_seg[i0:i1],
            in_al[i0:i1],
            in_off[i0:i1],
            vpre[voff[k] : voff[k + 1]],
            lam[loff[k] : loff[k + 1]],
            wout[woff[k] : woff[k + 1]].reshape((2, ns)),
            bout[k],
            win_k[w0:w1],
            win_f[w0:w1],
            win_ptr[w0 + k : w1 + k + 1],
            win_idx,
            sig[goff[k] : goff[k + 1]],
            sig_idx[gioff[k] : gioff[k + 1]],
            sig_w[gioff[k] : gioff[k + 1]],
            fpar[k],
            ipar[k],
            keys[k],
            rl,
            ra,
            rp,
            f[m0:m1],
            tmp[4 * s0 : 4 * s1].reshape((4, ns)),
            status[k],
        )
