"""The one controller signature of the project.

Every controller (the U-model pole placement loop, the U-state-space inversion, the quadrotor
cascade, the F-16 autopilot, the baselines) implements ``step(state, setpoint, dt) -> command``:
const inputs in, a command out, controller memory held in the object and reset by ``reset()``.
This follows the Crazyflie controller table and PX4's PositionControl (setters, update, getters).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """A discrete-time controller: one call per control period."""

    def step(self, state: np.ndarray, setpoint: np.ndarray, dt: float) -> np.ndarray:
        """Return the command for this period given the measured state and the setpoint."""
        ...

    def reset(self) -> None:
        """Forget the controller's memory (past inputs, integrators)."""
        ...
