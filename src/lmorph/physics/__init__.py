"""Physics: the arm and its mass-spring network, simulated with semi-implicit Euler (adaptive
substeps by default).

See docs/physics.md for the model, the integrator and its stability, and the recording format.

    from lmorph.physics import PhysicsConfig, simulate
    rec = simulate(network, 1000, config=PhysicsConfig(dt=1e-3), v_pre=(0.2, -0.1))
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lmorph.physics.config import PhysicsConfig
    from lmorph.physics.data import ForceWindow, Readout, Recording, State
    from lmorph.physics.energy import angular_momentum, mechanical_energy
    from lmorph.physics.simulation import (
        RecordingBuffers,
        arm_parameters,
        simulate,
        simulate_batch,
        thread_buffers,
    )

# names are loaded when first used: the settings (pydantic) need no compiled kernel, so reading
# an experiment file or `lmorph --help` does not import Numba
_WHERE = {
    "PhysicsConfig": "config",
    "ForceWindow": "data",
    "Readout": "data",
    "Recording": "data",
    "State": "data",
    "angular_momentum": "energy",
    "mechanical_energy": "energy",
    "RecordingBuffers": "simulation",
    "arm_parameters": "simulation",
    "simulate": "simulation",
    "simulate_batch": "simulation",
    "thread_buffers": "simulation",
}


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'lmorph.physics' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"lmorph.physics.{module}"), name)
    globals()[name] = value
    return value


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
    "thread_buffers",
]
