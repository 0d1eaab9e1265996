"""Setpoints passed from the navigator (or an offboard ground station) to a vehicle controller.

Frames and units are in the names: NED world frame, metres, m/s, radians. A field that is not
commanded is None, never NaN or a magic number (PX4's TrajectorySetpoint uses NaN; we do not).
"""

from __future__ import annotations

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
    """

    position_ned: np.ndarray
    velocity_ned: np.ndarray | None = None
    acceleration_ned: np.ndarray | None = None
    yaw_rad: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "position_ned", finite_array(self.position_ned, "position_ned", (3,))
        )
        for name in ("velocity_ned", "acceleration_ned"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, finite_array(value, name, (3,)))
        if self.yaw_rad is not None:
            object.__setattr__(self, "yaw_rad", float(finite_array(self.yaw_rad, "yaw_rad", ())))
