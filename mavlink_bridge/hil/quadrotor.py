"""The quadrotor's motor commands as HIL_ACTUATOR_CONTROLS (autopilot -> simulator).

Motor i (i = 0..3, our motors 1..4 of ``uautopilot.vehicles.quadrotor.dynamics``):
controls[i] = u_i / u_max, where u_i is the squared motor voltage in V^2 and u_max the motor
limit (``THESIS_QUADROTOR.u_max_v2`` = 100 V^2: 0..100 V^2 -> 0..1, the PX4 motor convention
of 0 = stopped, 1 = full); controls[4..15] = 0. Decoded as u_i = controls[i] * u_max,
clamped to [u_min, u_max] (``u_min_v2`` = 0 V^2); NaN or Inf in controls[0..3] is an
InvalidInputError naming the field. ``measure_actuators(u)`` is exactly what the simulator
applies for ``u`` (float32 wire rounding, clamp). Mode and flags are every vehicle's
(``mavlink_bridge.hil.messages``): SAFETY_ARMED when the motors are armed, LOCKSTEP.

Another airframe passes its own ``u_min_v2`` / ``u_max_v2`` (both ends of the link must use
the same); the defaults are the thesis quadrotor's.
"""

from __future__ import annotations

import numpy as np

from mavlink_bridge.hil.messages import (
    actuator_controls_message,
    check_time,
    finite_values,
    float32_controls,
    received_controls,
)
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

U_MIN_V2 = THESIS_QUADROTOR.u_min_v2
U_MAX_V2 = THESIS_QUADROTOR.u_max_v2  # controls[i] = u_i / U_MAX_V2


def _not_finite(i: int, v: float) -> str:
    return f"u_v2[{i}] is {v}; motor commands must be finite (V^2)"


def _command_list(u_v2) -> list[float]:
    return finite_values(u_v2, 4, "u_v2", "squared motor voltages, V^2", _not_finite)


def encode_actuators(u_v2, time_usec: int, armed: bool, *, u_max_v2: float = U_MAX_V2):
    """HIL_ACTUATOR_CONTROLS for motor commands u (4,) in V^2: controls[i] = u_i / u_max,
    LOCKSTEP flag, mode CUSTOM_MODE_ENABLED (+ SAFETY_ARMED when armed)."""
    u = _command_list(u_v2)
    t = check_time(time_usec)
    controls = (u[0] / u_max_v2, u[1] / u_max_v2, u[2] / u_max_v2, u[3] / u_max_v2)
    float32_controls(controls, "u_v2 =", u)  # fail here, not in the link's pack
    return actuator_controls_message(t, controls, armed)


def _controls_to_u(c: tuple[float, ...], u_min_v2: float, u_max_v2: float) -> np.ndarray:
    out = []
    for v in c:
        u = v * u_max_v2
        out.append(u_min_v2 if u < u_min_v2 else u_max_v2 if u > u_max_v2 else u)
    return np.array(out)


def decode_actuators(msg, *, u_min_v2: float = U_MIN_V2, u_max_v2: float = U_MAX_V2) -> np.ndarray:
    """Motor commands (4,) in V^2 from HIL_ACTUATOR_CONTROLS: controls[i] * u_max clamped to
    [u_min, u_max]; NaN or Inf in controls[0..3] raises InvalidInputError naming the field."""

    def bad(i: int, v: float) -> str:
        return (
            f"HIL_ACTUATOR_CONTROLS.controls[{i}] is {v}; motor commands must be finite "
            f"(0..1 = 0..{u_max_v2:g} V^2)"
        )

    return _controls_to_u(received_controls(msg, bad), u_min_v2, u_max_v2)


def measure_actuators(
    u_v2, *, u_min_v2: float = U_MIN_V2, u_max_v2: float = U_MAX_V2
) -> np.ndarray:
    """Exactly (bit for bit) the command the simulator applies when the autopilot sends
    ``u_v2``: u / u_max rounded to float32, times u_max, clamped to [u_min, u_max] V^2."""
    u = _command_list(u_v2)
    c = (u[0] / u_max_v2, u[1] / u_max_v2, u[2] / u_max_v2, u[3] / u_max_v2)
    return _controls_to_u(float32_controls(c, "u_v2 =", u), u_min_v2, u_max_v2)
