"""Energy and angular momentum of a state, for bookkeeping checks (NumPy, not compiled)."""

from __future__ import annotations

import numpy as np

from lmorph.network import FREE, Network
from lmorph.physics.config import PhysicsConfig
from lmorph.physics.data import State


def mechanical_energy(network: Network, state: State, config: PhysicsConfig) -> dict[str, float]:
    """Energy of a state, in mass·length²/s².

    Returns a dict with ``free_kinetic`` (free masses), ``arm_kinetic`` (½ ωᵀM(q)ω of the links
    with the input masses; 0 without an arm), ``springs`` (k1·Δ²/2 + k3·Δ⁴/4 summed),
    ``gravity`` (−Σ m g·x over free masses, and the arm in dynamic mode) and ``total``.
    """
    from lmorph.physics.reference import ArmBodies

    pos, vel = state.positions, state.velocities
    free = network.kinds == FREE
    m = network.masses
    ke = 0.5 * float(np.sum(m[free] * np.sum(vel[free] ** 2, axis=1)))
    dl = network.lengths(pos) - network.rest_length
    pe = float(np.sum(0.5 * network.k1 * dl**2 + 0.25 * network.k3 * dl**4))
    g = np.asarray(config.gravity)
    pg = -float(np.sum(m[free] * (pos[free] @ g)))
    arm_ke = 0.0
    if network.arm is not None:
        bodies = ArmBodies(network, config)
        w = state.omega
        arm_ke = 0.5 * float(w @ bodies.mass_matrix(state.angles) @ w)
        if config.arm == "dynamic":
            pg -= float(np.sum(bodies.mass * (bodies.points(state.angles) @ g)))
    return {
        "free_kinetic": ke,
        "arm_kinetic": arm_ke,
        "springs": pe,
        "gravity": pg,
        "total": ke + arm_ke + pe + pg,
    }


def angular_momentum(network: Network, state: State, config: PhysicsConfig) -> float:
    """Angular momentum about the shoulder (the origin without an arm), mass·length²/s.

    Free masses ``Σ m·(r × v)`` plus the arm's ``(M(q)·ω)[0]`` (links and input masses).
    Conserved in dynamic mode without anchors, gravity, external forces and shoulder torque.
    """
    from lmorph.physics.reference import ArmBodies

    origin = np.zeros(2) if network.arm is None else np.asarray(network.arm.shoulder)
    moving = network.kinds == FREE
    r = state.positions[moving] - origin
    v = state.velocities[moving]
    total = float(np.sum(network.masses[moving] * (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0])))
    if network.arm is not None:
        bodies = ArmBodies(network, config)
        total += float((bodies.mass_matrix(state.angles) @ state.omega)[0])
    return total
