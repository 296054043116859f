"""Prototype: linearly implicit Euler (Baraff & Witkin 1998) for the springs and dampers.

Measured against the adaptive integrator in ``bench/physics.py`` (``experiment`` rows) and
``bench/stability.py``; not shipped in ``lmorph.physics`` (docs/physics.md, "Why not implicit").
One Numba function simulates one network with a kinematic arm (guided, faded or free-running
through a linear readout, force windows), one linear solve per step:

    (M + h·C + h²·K)·Δv = h·f − h²·K·v,   v ← v + Δv,   x ← x + h·v

over the free masses, with ``f`` the spring forces at the free masses' positions and velocities
and the input masses already moved to the end of the step, ``C`` the damping matrix (per spring
``(d1 + 3·d3·v²)·u·uᵀ``) and ``K`` the stiffness matrix (per spring
``(k1 + 3·k3·Δ²)·u·uᵀ + max(F, 0)/L·(I − u·uᵀ)``; the compressive geometric term is dropped
so that the matrix stays positive definite). The matrix is assembled dense and solved by a
Cholesky factorisation (networks of tens of masses).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from lmorph.network import FREE, INPUT, Network


@njit(cache=True, error_model="numpy")
def _cholesky_solve(a, b) -> bool:
    """Solve a·x = b in place (x in b) for a symmetric positive definite ``a`` (overwritten)."""
    n = a.shape[0]
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= a[i, k] * b[k]
        b[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= a[k, i] * b[k]
        b[i] = s / a[i, i]
    return True


@njit(cache=True, error_model="numpy")
def _run(
    pos,
    vel,
    mass,
    dof,
    sa,
    sb,
    rest,
    k1,
    k3,
    d1,
    d3,
    maxlen,
    in_idx,
    in_seg,
    in_al,
    in_off,
    arm,
    q,
    vpre,
    lam,
    wout,
    bout,
    win,
    win_f,
    win_free,
    dt,
    steps,
    rec_len,
    rec_pos,
    rec_q,
):
    """Returns the step that failed (-1: none). dof[m]: the free mass's first row, or -1."""
    n = pos.shape[0]
    nd = 0
    for m in range(n):
        if dof[m] >= 0:
            nd += 2
    a = np.zeros((nd, nd))
    b = np.zeros(nd)
    f = np.zeros((n, 2))
    l1, l2, sx, sy = arm[0], arm[1], arm[2], arm[3]
    ns = sa.shape[0]
    h = dt
    for i in range(steps + 1):
        # lengths and the command of this state
        bad = False
        for j in range(ns):
            dx = pos[sb[j], 0] - pos[sa[j], 0]
            dy = pos[sb[j], 1] - pos[sa[j], 1]
            length = np.sqrt(dx * dx + dy * dy)
            rec_len[i, j] = length
            if not length <= maxlen[j]:
                bad = True
        for m in range(n):
            rec_pos[i, m, 0] = pos[m, 0]
            rec_pos[i, m, 1] = pos[m, 1]
        rec_q[i, 0] = q[0]
        rec_q[i, 1] = q[1]
        if bad:
            return i
        if i == steps:
            break
        c1 = vpre[i, 0]
        c2 = vpre[i, 1]
        li = lam[i]
        if li != 1.0:
            r1 = bout[0]
            r2 = bout[1]
            for j in range(ns):
                r1 += wout[0, j] * rec_len[i, j]
                r2 += wout[1, j] * rec_len[i, j]
            c1 = li * c1 + (1.0 - li) * r1
            c2 = li * c2 + (1.0 - li) * r2
        # the arm to the end of the step, the inputs with it
        q[0] += h * c1
        q[1] += h * c2
        co1, si1 = np.cos(q[0]), np.sin(q[0])
        co12, si12 = np.cos(q[0] + q[1]), np.sin(q[0] + q[1])
        ex, ey = sx + l1 * co1, sy + l1 * si1
        for p in range(in_idx.shape[0]):
            m = in_idx[p]
            al, of = in_al[p], in_off[p]
            if in_seg[p] == 0:
                pos[m, 0] = sx + al * co1 - of * si1
                pos[m, 1] = sy + al * si1 + of * co1
                vel[m, 0] = c1 * (-al * si1 - of * co1)
                vel[m, 1] = c1 * (al * co1 - of * si1)
            else:
                pos[m, 0] = ex + al * co12 - of * si12
                pos[m, 1] = ey + al * si12 + of * co12
                vel[m, 0] = -l1 * si1 * c1 + (c1 + c2) * (-al * si12 - of * co12)
                vel[m, 1] = l1 * co1 * c1 + (c1 + c2) * (al * co12 - of * si12)
        _ = l2
        # forces and the system matrix
        for m in range(n):
            f[m, 0] = 0.0
            f[m, 1] = 0.0
        for r in range(nd):
            b[r] = 0.0
            for c in range(nd):
                a[r, c] = 0.0
        for m in range(n):
            if dof[m] >= 0:
                a[dof[m], dof[m]] = mass[m]
                a[dof[m] + 1, dof[m] + 1] = mass[m]
        t = i * dt
        for w in range(win.shape[0]):
            if win[w, 0] <= t + 1e-9 * h and t + 1e-9 * h < win[w, 1]:
                for m in range(n):
                    if win_free[m]:
                        f[m, 0] += win_f[w, 0]
                        f[m, 1] += win_f[w, 1]
        for j in range(ns):
            ia, ib = sa[j], sb[j]
            dx = pos[ib, 0] - pos[ia, 0]
            dy = pos[ib, 1] - pos[ia, 1]
            length = np.sqrt(dx * dx + dy * dy)
            ux, uy = dx / length, dy / length
            dl = length - rest[j]
            v = (vel[ib, 0] - vel[ia, 0]) * ux + (vel[ib, 1] - vel[ia, 1]) * uy
            ff = (k3[j] * dl * dl + k1[j]) * dl + (d3[j] * v * v + d1[j]) * v
            f[ia, 0] += ff * ux
            f[ia, 1] += ff * uy
            f[ib, 0] -= ff * ux
            f[ib, 1] -= ff * uy
            ke = k1[j] + 3.0 * k3[j] * dl * dl
            ce = d1[j] + 3.0 * d3[j] * v * v
            g = max(ff, 0.0) / length
            # block h·C_j + h²·K_j
            bxx = h * ce * ux * ux + h * h * (ke * ux * ux + g * (1.0 - ux * ux))
            bxy = h * ce * ux * uy + h * h * (ke - g) * ux * uy
            byy = h * ce * uy * uy + h * h * (ke * uy * uy + g * (1.0 - uy * uy))
            ra, rb = dof[ia], dof[ib]
            for r, other in ((ra, rb), (rb, ra)):
                if r >= 0:
                    a[r, r] += bxx
                    a[r, r + 1] += bxy
                    a[r + 1, r] += bxy
                    a[r + 1, r + 1] += byy
                    if other >= 0:
                        a[r, other] -= bxx
                        a[r, other + 1] -= bxy
                        a[r + 1, other] -= bxy
                        a[r + 1, other + 1] -= byy
            # − h²·K·v (K's blocks times the free velocities)
            kxx = h * h * (ke * ux * ux + g * (1.0 - ux * ux))
            kxy = h * h * (ke - g) * ux * uy
            kyy = h * h * (ke * uy * uy + g * (1.0 - uy * uy))
            dvx = (vel[ia, 0] if ra >= 0 else 0.0) - (vel[ib, 0] if rb >= 0 else 0.0)
            dvy = (vel[ia, 1] if ra >= 0 else 0.0) - (vel[ib, 1] if rb >= 0 else 0.0)
            if ra >= 0:
                b[ra] -= kxx * dvx + kxy * dvy
                b[ra + 1] -= kxy * dvx + kyy * dvy
            if rb >= 0:
                b[rb] += kxx * dvx + kxy * dvy
                b[rb + 1] += kxy * dvx + kyy * dvy
        for m in range(n):
            if dof[m] >= 0:
                b[dof[m]] += h * f[m, 0]
                b[dof[m] + 1] += h * f[m, 1]
        if not _cholesky_solve(a, b):
            return i
        for m in range(n):
            r = dof[m]
            if r >= 0:
                vel[m, 0] += b[r]
                vel[m, 1] += b[r + 1]
                pos[m, 0] += h * vel[m, 0]
                pos[m, 1] += h * vel[m, 1]
    return -1


def run_implicit(
    net: Network,
    steps: int,
    dt: float,
    v_pre: np.ndarray,
    lam: np.ndarray | None = None,
    readout: tuple[np.ndarray, np.ndarray] | None = None,
    forces: list[tuple[float, float, tuple[float, float]]] = (),
    max_stretch: float = 10.0,
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Simulate ``steps`` steps; returns (failed step or -1, lengths (steps+1, s),
    positions (steps+1, n, 2), angles (steps+1, 2)). ``forces``: (start, end, force) on all
    free masses; ``v_pre`` (steps, 2)."""
    geom = net.arm
    assert geom is not None
    n, s = net.n_masses, net.n_springs
    free = net.kinds == FREE
    dof = np.full(n, -1, dtype=np.int64)
    dof[free] = 2 * np.arange(int(free.sum()))
    inp = net.indices(INPUT)
    seg = net.segment[inp]
    rest = net.rest_length
    w, b = readout if readout is not None else (np.zeros((2, s)), np.zeros(2))
    rec_len = np.zeros((steps + 1, s))
    rec_pos = np.zeros((steps + 1, n, 2))
    rec_q = np.zeros((steps + 1, 2))
    win = np.array([(a, e) for a, e, _ in forces], dtype=np.float64).reshape(-1, 2)
    win_f = np.array([fv for _, _, fv in forces], dtype=np.float64).reshape(-1, 2)
    fail = _run(
        net.positions.copy(),
        net.velocities.copy(),
        net.masses.astype(np.float64),
        dof,
        net.springs[:, 0].astype(np.int64),
        net.springs[:, 1].astype(np.int64),
        rest,
        net.k1,
        net.k3,
        net.d1,
        net.d3,
        np.maximum(rest, np.median(rest)) * max_stretch,
        inp.astype(np.int64),
        seg.astype(np.int64),
        net.at[inp] * np.asarray(geom.segments)[seg],
        net.offset[inp].astype(np.float64),
        np.array([*geom.segments, *geom.shoulder], dtype=np.float64),
        geom.angles.astype(np.float64),
        np.ascontiguousarray(np.broadcast_to(v_pre, (steps, 2)), dtype=np.float64),
        np.ones(steps) if lam is None else np.asarray(lam, dtype=np.float64),
        np.ascontiguousarray(w, dtype=np.float64),
        np.asarray(b, dtype=np.float64),
        win,
        win_f,
        free,
        dt,
        steps,
        rec_len,
        rec_pos,
        rec_q,
    )
    return int(fail), rec_len, rec_pos, rec_q
