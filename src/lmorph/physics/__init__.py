"""Physics: the arm and its mass-spring network, simulated with semi-implicit Euler (adaptive
substeps by default).

See docs/physics.md for the model, the integrator and its stability, and the recording format.

    from lmorph.physics import PhysicsConfig, simulate
    rec = simulate(network, 1000, config=PhysicsConfig(dt=1e-3), v_pre=(0.2, -0.1))
"""

from lmorph.physics.config import PhysicsConfig
from lmorph.physics.data import ForceWindow, Readout, Recording, State
from lmorph.physics.energy import angular_momentum, mechanical_energy
from lmorph.physics.simulate import RecordingBuffers, arm_parameters, simulate, simulate_batch

__all__ = [
    "ForceWindow",
    "PhysicsConfig",
    "Readout",
    "Recording",
    "RecordingBuffers",
    "State",
    "angular_momentum",
    "arm_parameters",
    "mechanical_energy",
    "simulate",
    "simulate_batch",
]
