"""Setpoints passed from the navigator (or an offboard ground station) to a vehicle controller.

Frames and units are in the names: NED world frame, metres, m/s, radians. A field that is not
commanded is None, never NaN or a magic number (PX4's TrajectorySetpoint uses NaN; we do not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.validate import finite_array


@dataclass(frozen=True)
class PositionSetpointNed:
    """Where the vehicle should be now, with optional feed-forward terms.

    position_ned: (3,) target position in the local NED frame (origin at home), m.
    velocity_ned: (3,) feed-forward velocity, m/s, or None.
    acceleration_ned: (3,) feed-forward acceleration, m/s^2, or None.
    yaw_rad: heading, rad (0 = north, positive clockwise seen from above), or None to hold.
    jerk_ned: (3,) feed-forward jerk, m/s^3, or None (the attitude-rate feed-forward).
    """

    position_ned: np.ndarray
    velocity_ned: np.ndarray | None = None
    acceleration_ned: np.ndarray | None = None
    yaw_rad: float | None = None
    jerk_ned: np.ndarray | None = None

    def __post_init__(self) -> None:
        # built every control period (by the navigator): finite float64 (3,) arrays and finite
        # floats are kept as they are without finite_array's numpy calls (it would return the
        # same array; float() of a float is itself), anything else takes finite_array
        if not _finite_vector3(self.position_ned):
            object.__setattr__(
                self, "position_ned", finite_array(self.position_ned, "position_ned", (3,))
            )
        for name in ("velocity_ned", "acceleration_ned", "jerk_ned"):
            value = getattr(self, name)
            if value is not None and not _finite_vector3(value):
                object.__setattr__(self, name, finite_array(value, name, (3,)))
        yaw = self.yaw_rad
        if yaw is not None and not (type(yaw) is float and math.isfinite(yaw)):
            object.__setattr__(self, "yaw_rad", float(finite_array(yaw, "yaw_rad", ())))


def _finite_vector3(value) -> bool:
    return (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.shape == (3,)
        and math.isfinite(sum(value.tolist()))
    )
