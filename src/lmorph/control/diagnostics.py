"""Why a closed loop holds or fails: quasi-static diagnostics of a network and its readout.

Computed from a finished control run (:class:`~lmorph.control.pipeline.ControlResult`), the
network it ran on and the experiment's settings; ``lmorph study`` rows and ``lmorph evolve``
histories carry them (docs/study.md, "Diagnostics"). Definitions, with θ = (θ1, θ2) the joint
angles (rad), L(θ) the spring lengths (length units) of the network in **quasi-static
equilibrium** with its input masses at the arm's pose θ (free masses where the spring forces,
and gravity, balance; anchors fixed), W (2, springs) and b the fitted readout:

- ``pose_sensitivity`` = (‖∂L/∂θ1‖, ‖∂L/∂θ2‖): the Euclidean norms over the springs of the
  columns of the Jacobian J(θ) = ∂L/∂θ (springs, 2), length units per rad, averaged over
  ``poses`` poses equally spaced in time over one guided cycle. J comes from the implicit
  function theorem at each equilibrium: ``∂x_free/∂θ = −K_ff⁻¹·K_fi·∂x_in/∂θ`` with K the
  tangent stiffness (cubic terms and tension included), ``∂L_s/∂θ = u_sᵀ·(∂x_b − ∂x_a)``.
- ``readout_norm`` = ‖W‖, the Frobenius norm of the readout weights, rad/s per length unit.
- ``blow_gain`` = max over both joints of |W·ΔL| divided by rms(v_pre), the root mean square
  of the guided joint velocities over one cycle (both joints together): how large a command
  the blow makes, relative to the motion. ΔL is the quasi-static length change that the force
  of the experiment's first blow (default: the paper's, 5 N along x on every free mass) causes
  at the pose of the cycle where that blow comes (loaded minus unloaded equilibrium).
- ``field_divergence``: the mean over the same poses of the divergence of the learned
  quasi-static velocity field f(θ) = W·L(θ) + b, ``div f = ∂f1/∂θ1 + ∂f2/∂θ2 = tr(W·J(θ))``
  (1/s). Negative: the field contracts areas of the joint plane around the cycle (a necessary
  condition for an attracting cycle); positive: it spreads them.

Equilibria are found by Newton's method from the training run's final state (the network on
the cycle, phase 0) and continued pose by pose along the cycle, so the branch is the one the
moving network is on. A pose whose equilibrium does not converge is left out of the means;
``poses_used`` says how many counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypedDict

import numpy as np
from numba import njit
from numpy.typing import NDArray

from lmorph.arm import attachment_points, attachment_velocities
from lmorph.control.metrics import Jsonable
from lmorph.network import FREE, INPUT, Network
from lmorph.threads import one_blas_thread

if TYPE_CHECKING:
    from lmorph.control.pipeline import ControlConfig, ControlResult
    from lmorph.physics import PhysicsConfig

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


#: The defaults of :meth:`Statics.equilibrium`: Newton iterations, and the force tolerance
#: relative to (1 + the largest load).
EQUILIBRIUM_ITER = 60
EQUILIBRIUM_TOL = 1e-9
#: :func:`_pose_step`'s outcomes besides 0 (equilibrium and Jacobian made).
_SINGULAR = 1
_NO_EQUILIBRIUM = 2


class _Blow(TypedDict):
    force: tuple[float, float]
    start: float


#: The blow of the blow gain when the experiment has none: the paper's first (5 N along x on
#: every free mass, 15 s after the start of the fade).
DEFAULT_BLOW: _Blow = {"force": (5.0, 0.0), "start": 15.0}


@dataclass(frozen=True)
class Diagnostics(Jsonable):
    """The diagnostics of one closed-loop run (module docstring); None where undefined.

    Attributes:
        pose_sensitivity: (‖∂L/∂θ1‖, ‖∂L/∂θ2‖), length units per rad, mean over the cycle.
        readout_norm: ‖W‖ (Frobenius), rad/s per length unit.
        blow_gain: max |W·ΔL| / rms(v_pre) of the experiment's first blow (quasi-static ΔL),
            dimensionless.
        field_divergence: mean tr(W·∂L/∂θ) over the cycle, 1/s (negative = contracting).
        poses_used: poses of the cycle whose equilibrium converged.
    """

    pose_sensitivity: tuple[float, float] | None
    readout_norm: float | None
    blow_gain: float | None
    field_divergence: float | None
    poses_used: int

    @classmethod
    def empty(cls) -> Diagnostics:
        return cls(None, None, None, None, 0)


class Statics:
    """Quasi-static equilibria of a network whose input masses follow the arm's pose.

    Spring tension ``F = k1·Δ + k3·Δ³`` (Δ = length − rest length) pulls the ends together;
    free masses feel ``mass·gravity`` and an optional extra force; input masses sit at the
    arm's attachment points; anchors stay where they are.
    """

    def __init__(self, network: Network, gravity: tuple[float, float] = (0.0, 0.0)) -> None:
        if network.arm is None:
            raise ValueError("quasi-static diagnostics need a network with an arm")
        self.net = network
        self.arm = network.arm
        n = network.n_masses
        self.n = n
        self.a = network.springs[:, 0]
        self.b = network.springs[:, 1]
        self.rest = network.rest_length
        self.k1 = network.k1
        self.k3 = network.k3
        self.free = np.flatnonzero(network.kinds == FREE)
        self.inp = network.indices(INPUT)
        self.fdof = np.sort(np.concatenate([2 * self.free, 2 * self.free + 1]))
        self.idof = np.sort(np.concatenate([2 * self.inp, 2 * self.inp + 1]))
        self.gravity = np.zeros((n, 2))
        self.gravity[self.free] = network.masses[self.free, None] * np.asarray(gravity)

    def input_positions(self, angles: FloatArray) -> FloatArray:
        """(inputs, 2): where the arm puts the input masses at ``angles`` (2,); (..., inputs,
        2) for poses (..., 2)."""
        net = self.net
        i = self.inp
        return attachment_points(self.arm, angles, net.segment[i], net.at[i], net.offset[i])

    def input_rates(self, angles: FloatArray) -> FloatArray:
        """(2, inputs, 2): the input masses' velocities at ``angles`` (2,) for unit rates of θ1
        and of θ2; (..., 2, inputs, 2) for poses (..., 2)."""
        net = self.net
        i = self.inp
        return attachment_velocities(
            self.arm, angles, np.eye(2), net.segment[i], net.at[i], net.offset[i]
        )

    def _state(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        d = x[self.b] - x[self.a]
        length = np.hypot(d[:, 0], d[:, 1])
        u = d / length[:, None]
        delta = length - self.rest
        tension = self.k1 * delta + self.k3 * delta**3
        return length, u, delta, tension

    def _net_force(self, state: tuple, load: FloatArray) -> FloatArray:
        _, u, _, tension = state
        fu = tension[:, None] * u
        n = self.n
        f = np.empty((n, 2))
        for c in range(2):
            f[:, c] = np.bincount(self.a, fu[:, c], n) - np.bincount(self.b, fu[:, c], n)
        return f + load

    def forces(self, x: FloatArray, extra: FloatArray | None = None) -> FloatArray:
        """Net force on every mass (n, 2) at positions ``x`` (n, 2)."""
        load = self.gravity if extra is None else self.gravity + extra
        return self._net_force(self._state(x), load)

    def stiffness(self, x: FloatArray) -> FloatArray:
        """Tangent stiffness K = −∂f/∂x, (2n, 2n), at positions ``x``."""
        k = np.empty((2 * self.n, 2 * self.n))
        _stiffness(
            np.ascontiguousarray(x, dtype=np.float64),
            self.a,
            self.b,
            self.rest,
            self.k1,
            self.k3,
            k,
        )
        return k

    def force_limit(self, load: FloatArray, tol: float = EQUILIBRIUM_TOL) -> float:
        """The largest net force on a free mass of an equilibrium under ``load`` (n, 2):
        ``tol``·(1 + the largest load) (0 without free masses)."""
        return tol * (1.0 + float(np.max(np.abs(load)))) if self.free.size else 0.0

    def equilibrium(
        self,
        angles: FloatArray,
        x0: FloatArray,
        extra: FloatArray | None = None,
        *,
        max_iter: int = EQUILIBRIUM_ITER,
        tol: float = EQUILIBRIUM_TOL,
        inputs: FloatArray | None = None,
    ) -> FloatArray | None:
        """Positions (n, 2) in stable equilibrium at ``angles`` (2,): a minimum of the
        potential energy, by Newton's method with a shifted Hessian and an energy line search
        from ``x0`` (n, 2, the input masses moved to the pose: ``inputs``, (inputs, 2), when
        the caller has :meth:`input_positions` already). None when it does not converge
        (largest net force on a free mass above ``tol``·(1 + largest load))."""
        x = np.array(x0, dtype=np.float64, copy=True)
        at = (
            self.input_positions(np.asarray(angles, dtype=np.float64)) if inputs is None else inputs
        )
        load = self.gravity if extra is None else self.gravity + extra
        limit = self.force_limit(load, tol)
        code = _settle(
            x,
            np.ascontiguousarray(at, dtype=np.float64),
            self.inp,
            self.a,
            self.b,
            self.rest,
            self.k1,
            self.k3,
            np.ascontiguousarray(load),
            self.free,
            limit,
            int(max_iter),
        )
        return x if code == 0 else None

    def jacobian(
        self,
        x: FloatArray,
        angles: FloatArray,
        *,
        positions: bool = False,
        rates: FloatArray | None = None,
    ) -> FloatArray | tuple[FloatArray, FloatArray]:
        """∂L/∂θ (springs, 2) at the equilibrium ``x`` (n, 2) for pose ``angles`` (2,);
        with ``positions``, also ∂x/∂θ (2, n, 2). ``rates``: :meth:`input_rates` at the pose
        when the caller has it already."""
        r = self.input_rates(angles) if rates is None else rates
        ok, dx, jac = _response(
            np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(r, dtype=np.float64),
            self.a,
            self.b,
            self.rest,
            self.k1,
            self.k3,
            self.free,
            self.inp,
            self.fdof,
            self.idof,
        )
        if not ok:  # K_ff singular (a free mass that swings without stretching): least squares
            din = dx[:, self.inp].reshape(2, -1)  # (2, input dofs)
            k = self.stiffness(x)
            rhs = -k[np.ix_(self.fdof, self.idof)] @ din.T
            sol = np.linalg.lstsq(k[np.ix_(self.fdof, self.fdof)], rhs, rcond=None)[0].T
            dx[:, self.free] = sol.reshape(2, -1, 2)
            jac = _length_rates(x, self.a, self.b, dx)
        return (jac, dx) if positions else jac


def control_diagnostics(
    network: Network,
    result: ControlResult,
    control: ControlConfig,
    physics: PhysicsConfig,
    *,
    poses: int = 24,
) -> Diagnostics:
    """The :class:`Diagnostics` of a control run (module docstring).

    Args:
        network: the network the run used (with its arm).
        result: what :func:`lmorph.control.run_control` returned for it.
        control, physics: the run's settings (the blow and the guided cycle come from them).
        poses: poses over one cycle for the sensitivities and the divergence.

    One BLAS thread throughout (as the readout fit), so the numbers do not depend on the
    machine's core count.
    """
    with one_blas_thread():
        return _diagnose(network, result, control, physics, poses)


def _diagnose(
    network: Network,
    result: ControlResult,
    control: ControlConfig,
    physics: PhysicsConfig,
    poses: int,
) -> Diagnostics:
    W = np.asarray(result.fit.weights, dtype=np.float64)
    norm = float(np.linalg.norm(W))
    dt = float(physics.dt)
    gt = result.train_guidance
    period = result.trajectory.period
    spc = round(period / dt)
    start = gt.approach_steps
    v_cycle = np.asarray(gt.v_pre)[start : start + spc]
    if v_cycle.shape[0] < spc:  # fewer than one training cycle: repeat what there is
        v_cycle = np.resize(np.asarray(gt.v_pre)[start:], (spc, 2))
    rms_v = float(np.sqrt(np.mean(v_cycle**2)))
    final = result.training.final
    # the training run ends at this phase of the cycle; the guided path continues from there
    n_train = np.asarray(gt.v_pre).shape[0]
    phase0 = (n_train - start) % spc

    statics = Statics(network, physics.gravity)
    angles = np.asarray(gt.angles)[start : start + spc]
    if angles.shape[0] < spc:
        angles = np.asarray(gt.angles)[start:]
    idx = (phase0 + np.round(np.arange(poses) * spc / poses).astype(np.int64)) % angles.shape[0]
    x = np.asarray(final.positions, dtype=np.float64)
    jacobians = []  # each pose's ∂lengths/∂θ (springs, 2)
    eq: dict[int, tuple[FloatArray, FloatArray]] = {}  # pose index -> (equilibrium, ∂x/∂θ)
    q_prev, dxdq = None, None
    # the inputs' positions and rates at every pose at once (each pose's as alone, bit for bit)
    at_pose = statics.input_positions(angles[idx])
    rates_at_pose = statics.input_rates(angles[idx])
    limit = statics.force_limit(statics.gravity)
    load = np.ascontiguousarray(statics.gravity)
    no_tangent = np.zeros((2, network.n_masses, 2))  # before the first pose's (unused)
    for p, k in enumerate(idx):
        q = angles[k]
        # one compiled step: the tangent predictor x(q) ≈ x(q_prev) + ∂x/∂θ·(q − q_prev), the
        # equilibrium from it (from x itself if that fails) and the Jacobian there, as
        # Statics.equilibrium and Statics.jacobian make them (the same numbers)
        state, xe, dx, J = _pose_step(
            x,
            no_tangent if dxdq is None else dxdq,
            dxdq is not None,
            np.zeros(2) if q_prev is None else q - q_prev,
            at_pose[p],
            rates_at_pose[p],
            statics.a,
            statics.b,
            statics.rest,
            statics.k1,
            statics.k3,
            load,
            statics.free,
            statics.inp,
            statics.fdof,
            statics.idof,
            limit,
            EQUILIBRIUM_ITER,
        )
        if state == _NO_EQUILIBRIUM:
            dxdq = None
            continue
        if state == _SINGULAR:  # K_ff singular: the least-squares response of jacobian()
            J, dx = statics.jacobian(xe, q, positions=True, rates=rates_at_pose[p])
        x, q_prev, dxdq = xe, q, dx
        eq[int(k)] = (xe, dxdq)
        jacobians.append(J)
    sensitivity = None
    divergence = None
    if jacobians:
        # all poses at once, each as alone (the same sums in the same order, one BLAS
        # product per pose)
        stack = np.stack(jacobians)
        m = np.mean(np.linalg.norm(stack, axis=1), axis=0)
        sensitivity = (float(m[0]), float(m[1]))
        divergence = float(np.mean(np.trace(W @ stack, axis1=1, axis2=2)))

    blow = control.perturbation[0] if control.perturbation else None
    force = np.asarray(blow.force if blow is not None else DEFAULT_BLOW["force"], dtype=float)
    b_start = float(blow.start if blow is not None else DEFAULT_BLOW["start"])
    gain = None
    if rms_v > 0 and eq:
        # the exploitation clock's t = 0 is guided_cycles after the path's phase 0
        k_blow = round(((b_start / period + control.exploitation.guided_cycles) % 1.0) * spc)
        k_blow %= angles.shape[0]
        near = min(eq, key=lambda k: min(abs(k - k_blow), angles.shape[0] - abs(k - k_blow)))
        x0, dx0 = eq[near]
        q = angles[k_blow]
        guess = x0 + np.einsum("jnk,j->nk", dx0, q - angles[near])
        x_eq = statics.equilibrium(q, guess)
        extra = np.zeros((network.n_masses, 2))
        hit = (
            statics.free
            if blow is None or blow.masses is None
            else np.intersect1d(statics.free, np.asarray(blow.masses, dtype=np.int64))
        )
        extra[hit] = force
        x_hit = None
        if x_eq is not None:
            x_hit = statics.equilibrium(q, x_eq, 0.5 * extra)
            if x_hit is not None:
                x_hit = statics.equilibrium(q, x_hit, extra)
        if x_hit is not None:
            dl = network.lengths(x_hit) - network.lengths(x_eq)
            gain = float(np.max(np.abs(W @ dl)) / rms_v)
    return Diagnostics(
        pose_sensitivity=sensitivity,
        readout_norm=norm if math.isfinite(norm) else None,
        blow_gain=gain if gain is None or math.isfinite(gain) else None,
        field_divergence=divergence,
        poses_used=len(jacobians),
    )


@njit(cache=True, error_model="numpy")
def _pose_step(  # pragma: no cover - compiled
    x: FloatArray,
    dxdq: FloatArray,
    predict: bool,
    dq: FloatArray,
    inputs: FloatArray,
    rates: FloatArray,
    a: IntArray,
    b: IntArray,
    rest: FloatArray,
    k1: FloatArray,
    k3: FloatArray,
    load: FloatArray,
    free: IntArray,
    inp: IntArray,
    fdof: IntArray,
    idof: IntArray,
    limit: float,
    max_iter: int,
) -> tuple[int, FloatArray, FloatArray, FloatArray]:
    """One pose of the diagnostics: the equilibrium from ``x + dxdq·dq`` (with ``predict``;
    from x itself when that fails or without it), the input masses at ``inputs`` (inputs, 2),
    and there ∂x/∂θ (2, n, 2) for the inputs' ``rates`` (2, inputs, 2) and ∂L/∂θ (springs,
    2): :meth:`Statics.equilibrium` and :meth:`Statics.jacobian`, the same arithmetic.
    Returns (0, x, ∂x/∂θ, ∂L/∂θ); (_SINGULAR, x, ·, ·) when K_ff is singular (the caller takes
    the least-squares response); (_NO_EQUILIBRIUM, ·, ·, ·) when neither start converges."""
    n = x.shape[0]
    xe = np.empty((n, 2))
    code = 1
    for attempt in range(2):
        if attempt == 0 and predict:
            for i in range(n):
                for c in range(2):
                    xe[i, c] = x[i, c] + (dxdq[0, i, c] * dq[0] + dxdq[1, i, c] * dq[1])
        elif attempt == 1 and not predict:
            break
        else:
            xe[:, :] = x
        code = _settle(xe, inputs, inp, a, b, rest, k1, k3, load, free, limit, max_iter)
        if code == 0:
            break
    if code != 0:
        return _NO_EQUILIBRIUM, xe, np.zeros((2, n, 2)), np.empty((0, 2))
    ok, dx, jac = _response(xe, rates, a, b, rest, k1, k3, free, inp, fdof, idof)
    return (0 if ok else _SINGULAR), xe, dx, jac


@njit(cache=True, error_model="numpy")
def _settle(  # pragma: no cover - compiled
    x: FloatArray,
    inputs: FloatArray,
    inp: IntArray,
    a: IntArray,
    b: IntArray,
    rest: FloatArray,
    k1: FloatArray,
    k3: FloatArray,
    load: FloatArray,
    free: IntArray,
    limit: float,
    max_iter: int,
) -> int:
    """The input masses of x (n, 2) moved to ``inputs`` (inputs, 2), then the free ones to a
    minimum of the energy, in place (:func:`_newton`): its code (0 without free masses)."""
    for p in range(inp.shape[0]):
        x[inp[p], 0] = inputs[p, 0]
        x[inp[p], 1] = inputs[p, 1]
    if free.shape[0] == 0:
        return 0
    return _newton(x, a, b, rest, k1, k3, load, free, limit, max_iter)


@njit(cache=True, error_model="numpy")
def _response(  # pragma: no cover - compiled
    x: FloatArray,
    rates: FloatArray,
    a: IntArray,
    b: IntArray,
    rest: FloatArray,
    k1: FloatArray,
    k3: FloatArray,
    free: IntArray,
    inp: IntArray,
    fdof: IntArray,
    idof: IntArray,
) -> tuple[bool, FloatArray, FloatArray]:
    """At the equilibrium x (n, 2), for the inputs' ``rates`` (2, inputs, 2): (True, ∂x/∂θ
    (2, n, 2), ∂L/∂θ (springs, 2)); (False, ∂x/∂θ with the inputs' rows only, ·) when K_ff is
    singular (:func:`_free_response`)."""
    n = x.shape[0]
    dx = np.zeros((2, n, 2))
    for j in range(2):
        for p in range(inp.shape[0]):
            dx[j, inp[p], 0] = rates[j, p, 0]
            dx[j, inp[p], 1] = rates[j, p, 1]
    if free.shape[0]:
        din = np.empty((2, 2 * inp.shape[0]))  # dx[:, inp] as (2, input dofs)
        for j in range(2):
            for p in range(inp.shape[0]):
                din[j, 2 * p] = rates[j, p, 0]
                din[j, 2 * p + 1] = rates[j, p, 1]
        sol = np.empty((2, fdof.shape[0]))
        if not _free_response(x, a, b, rest, k1, k3, fdof, idof, din, sol):
            return False, dx, np.empty((0, 2))
        for j in range(2):
            for p in range(free.shape[0]):
                dx[j, free[p], 0] = sol[j, 2 * p]
                dx[j, free[p], 1] = sol[j, 2 * p + 1]
    return True, dx, _length_rates(x, a, b, dx)


# ---- compiled statics: the Newton loop of Statics.equilibrium (flat arrays, no Python objects)


@njit(cache=True, error_model="numpy")
def _energy_force(  # pragma: no cover - compiled
    x: FloatArray,
    a: IntArray,
    b: IntArray,
    rest: FloatArray,
    k1: FloatArray,
    k3: FloatArray,
    load: FloatArray,
    free: IntArray,
    f: FloatArray,
) -> float:
    """Potential energy at x (n, 2); the net force on the free masses into f (2·free,)."""
    n = x.shape[0]
    fa = np.zeros((n, 2))
    e = 0.0
    for s in range(a.shape[0]):
        i, j = a[s], b[s]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        length = np.sqrt(dx * dx + dy * dy)
        d = length - rest[s]
        t = k1[s] * d + k3[s] * d * d * d
        e += d * d * (0.5 * k1[s] + 0.25 * k3[s] * d * d)
        ux = dx / length
        uy = dy / length
        fa[i, 0] += t * ux
        fa[i, 1] += t * uy
        fa[j, 0] -= t * ux
        fa[j, 1] -= t * uy
    for p in range(free.shape[0]):
        m = free[p]
        f[2 * p] = fa[m, 0] + load[m, 0]
        f[2 * p + 1] = fa[m, 1] + load[m, 1]
        e -= load[m, 0] * x[m, 0] + load[m, 1] * x[m, 1]
    return e


@njit(cache=True, error_model="numpy")
def _stiffness(  # pragma: no cover - compiled
    x: FloatArray,
    a: IntArray,
    b: IntArray,
    rest: FloatArray,
    k1: FloatArray,
    k3: FloatArray,
    K: FloatArray,
) -> None:
    """The tangent stiffness −∂f/∂x of all masses into K (2n, 2n)."""
    K[:, :] = 0.0
    for s in range(a.shape[0]):
        i, j = a[s], b[s]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        length = np.sqrt(dx * dx + dy * dy)
        d = length - rest[s]
        t = k1[s] * d + k3[s] * d * d * d
        kt = k1[s] + 3.0 * k3[s] * d * d
        geo = t / length
        u0 = dx / length
        u1 = dy / length
        uu = np.empty((2, 2))
        uu[0, 0] = u0 * u0
        uu[0, 1] = u0 * u1
        uu[1, 0] = u0 * u1
        uu[1, 1] = u1 * u1
        for r in range(2):
            for c in range(2):
                v = kt * uu[r, c] + geo * ((1.0 if r == c else 0.0) - uu[r, c])
                K[2 * i + r, 2 * i + c] += v
                K[2 * j + r, 2 * j + c] += v
                K[2 * i + r, 2 * j + c] -= v
                K[2 * j + r, 2 * i + c] -= v


@njit(cache=True, error_model="numpy")
def _free_response(  # pragma: no cover - compiled
    x: FloatArray,
    a: IntArray,
    b: IntArray,
    rest: FloatArray,
    k1: FloatArray,
    k3: FloatArray,
    fdof: IntArray,
    idof: IntArray,
    din: FloatArray,
    out: FloatArray,
) -> bool:
    """``∂x_free/∂θ = −K_ff⁻¹·K_fi·∂x_in/∂θ`` into out (2, free dofs), din (2, input dofs)
    the inputs' rates, K the tangent stiffness at x (n, 2), K_ff shifted by 1e-12 of its
    largest diagonal entry; False when that is not positive definite (the caller then takes
    the least-squares solution)."""
    n = x.shape[0]
    m = fdof.shape[0]
    K = np.empty((2 * n, 2 * n))
    _stiffness(x, a, b, rest, k1, k3, K)
    H = np.empty((m, m))
    L = np.zeros((m, m))
    rhs = np.empty(m)
    scale = 0.0
    for p in range(m):
        for q in range(m):
            H[p, q] = K[fdof[p], fdof[q]]
        scale = max(scale, abs(H[p, p]))
    if scale == 0.0:
        scale = 1.0
    for p in range(m):
        H[p, p] += 1e-12 * scale
    if not _cholesky(H, L):
        return False
    for j in range(2):
        for p in range(m):
            v = 0.0
            for q in range(idof.shape[0]):
                v -= K[fdof[p], idof[q]] * din[j, q]
            rhs[p] = v
        _cho_solve(L, rhs, out[j])
    return True


@njit(cache=True, error_model="numpy")
def _length_rates(  # pragma: no cover - compiled
    x: FloatArray, a: IntArray, b: IntArray, dx: FloatArray
) -> FloatArray:
    """∂L/∂θ (springs, 2): each spring's unit vector at x (n, 2) dotted with the rates of its
    ends, dx (2, n, 2)."""
    out = np.empty((a.shape[0], 2))
    for s in range(a.shape[0]):
        i, j = a[s], b[s]
        ex = x[j, 0] - x[i, 0]
        ey = x[j, 1] - x[i, 1]
        length = np.sqrt(ex * ex + ey * ey)
        for k in range(2):
            out[s, k] = (
                ex * (dx[k, j, 0] - dx[k, i, 0]) + ey * (dx[k, j, 1] - dx[k, i, 1])
            ) / length
    return out


@njit(cache=True, error_model="numpy")
def _cholesky(A: FloatArray, L: FloatArray) -> bool:  # pragma: no cover - compiled
    """Lower Cholesky factor of A into L; False when A is not positive definite."""
    m = A.shape[0]
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            v = A[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True, error_model="numpy")
def _cho_solve(L: FloatArray, rhs: FloatArray, out: FloatArray) -> None:  # pragma: no cover
    m = L.shape[0]
    for i in range(m):
        v = rhs[i]
        for k in range(i):
            v -= L[i, k] * out[k]
        out[i] = v / L[i, i]
    for i in range(m - 1, -1, -1):
        v = out[i]
        for k in range(i + 1, m):
            v -= L[k, i] * out[k]
        out[i] = v / L[i, i]


@njit(cache=True, error_model="numpy")
def _newton(  # pragma: no cover - compiled
    x: FloatArray,
    a: IntArray,
    b: IntArray,
    rest: FloatArray,
    k1: FloatArray,
    k3: FloatArray,
    load: FloatArray,
    free: IntArray,
    limit: float,
    max_iter: int,
) -> int:
    """Minimise the potential energy over the free masses of x (n, 2), in place: Newton steps
    on K_ff shifted until positive definite, backtracking on the energy. Returns 0 when the
    largest net force is at most ``limit``, 1 when not converged, 2 on non-finite values."""
    n = x.shape[0]
    m = 2 * free.shape[0]
    f = np.empty(m)
    ft = np.empty(m)
    K = np.empty((2 * n, 2 * n))
    H = np.empty((m, m))
    L = np.zeros((m, m))
    step = np.empty(m)
    trial = x.copy()
    e = _energy_force(x, a, b, rest, k1, k3, load, free, f)
    shift = 0.0
    for _ in range(max_iter):
        res = np.max(np.abs(f)) if m else 0.0
        if not np.isfinite(res) or not np.isfinite(e):
            return 2
        if res <= limit:
            return 0
        _stiffness(x, a, b, rest, k1, k3, K)
        scale = 0.0
        for p in range(m):
            mp = free[p // 2]
            for q in range(m):
                H[p, q] = K[2 * mp + p % 2, 2 * free[q // 2] + q % 2]
            scale = max(scale, abs(H[p, p]))
        if scale == 0.0:
            scale = 1.0
        shift = 0.25 * shift
        if shift < 1e-10 * scale:
            shift = 0.0
        ok = False
        for _try in range(80):
            for p in range(m):
                H[p, p] += shift
            ok = _cholesky(H, L)
            for p in range(m):
                H[p, p] -= shift
            if ok:
                break
            shift = max(4.0 * shift, 1e-10 * scale)
        if not ok:
            return 2
        _cho_solve(L, f, step)
        slope = 0.0
        for p in range(m):
            slope -= f[p] * step[p]
        t = 1.0
        accepted = False
        for _ls in range(40):
            trial[:, :] = x
            for p in range(free.shape[0]):
                trial[free[p], 0] += t * step[2 * p]
                trial[free[p], 1] += t * step[2 * p + 1]
            et = _energy_force(trial, a, b, rest, k1, k3, load, free, ft)
            if np.isfinite(et):
                # sufficient decrease, or (near convergence, where energies differ in their
                # last bits) a full step that halves the largest force
                if et <= e + 1e-4 * t * slope or (t == 1.0 and np.max(np.abs(ft)) < 0.5 * res):
                    accepted = True
                    break
            t *= 0.5
        if not accepted:
            return 1
        x[:, :] = trial
        e = et
        f[:] = ft
    res = np.max(np.abs(f)) if m else 0.0
    return 0 if res <= limit else 1
