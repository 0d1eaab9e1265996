"""JSBSim's F-16 over the HIL link: its command as HIL_ACTUATOR_CONTROLS, its engine and fuel as
NAMED_VALUE_FLOAT, and the autopilot's 23-state rebuilt from a simulator step.

Command (the ``uautopilot.vehicles.f16.state`` command, JSBSim's own ``fcs/*-cmd-norm`` and
signs, PX4's actuator-control order), HIL_ACTUATOR_CONTROLS (93): controls[0] = aileron in
[-1, 1] (+ rolls right), controls[1] = elevator in [-1, 1] (+ trailing edge down, nose down; the
pitch trim is part of it), controls[2] = rudder in [-1, 1] (+ yaws the nose left, JSBSim's
sign), controls[3] = throttle in [0, 1] (0 idle, 0.5 MIL, above 0.5 afterburner);
controls[4..15] = 0. Decoded (``decode_f16_actuators``) as the float32 values clamped to those
ranges; NaN or Inf is an InvalidInputError naming the field. Mode and flags are every
vehicle's (``mavlink_bridge.hil.messages``); for the F-16, SAFETY_ARMED means the autopilot is
engaged (the aircraft is airborne from time 0).

State (``uautopilot.vehicles.f16.state``, 23 entries): the first twelve have the quadrotor's
layout and go out in the same four messages (``mavlink_bridge.hil.messages``;
``encode_f16_state_messages``), with the true airspeed in HIL_STATE_QUATERNION.true_airspeed
(indicated = true * sqrt(rho / rho0), ISA) and HIL_SENSOR's diff_pressure; the accelerometer is
the finite difference of the NED velocity over the last step, as for the quadrotor. The engine
and fuel, which no HIL message carries, go out as NAMED_VALUE_FLOAT (251) messages of the
simulator between HIL_STATE_QUATERNION and ODOMETRY (so ODOMETRY still closes the step),
time_boot_ms = time_usec // 1000 (mod 2^32):

- ``FUEL_KG``: fuel on board, kg (all tanks);
- ``THR_POS``: throttle position in the command's units (0 idle, 0.5 MIL, 1 full AB);
- ``N2_PCT``: engine core speed, %.

The autopilot rebuilds the 23-state (``f16_state_from``): airspeed, alpha and beta from the
attitude and NED velocity of ODOMETRY by ``uautopilot.vehicles.f16.state.still_air_data`` (the
simulator's air data in still air), altitude AMSL = home altitude - down, height AGL over
terrain flat at ``terrain_amsl_m`` (home's altitude by default), nz = -zacc / g of HIL_SENSOR,
Mach from the ISA speed of sound (``uautopilot.atmosphere``), fuel / throttle position / N2
from the named values; thrust is not sent (0: nothing in the autopilot reads it; the
simulator's record has it).
"""

from __future__ import annotations

import numpy as np

from mavlink_bridge.framing import mavlink
from mavlink_bridge.hil.messages import (
    STANDARD_GRAVITY,
    actuator_controls_message,
    check_time,
    check_type,
    encode_state_messages,
    finite_values,
    first_non_finite,
    float32_controls,
    received_controls,
    state_list,
)
from uautopilot.atmosphere import speed_of_sound
from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import HomePosition
from uautopilot.vehicles.f16 import state as S

F16_FUEL_NAME = "FUEL_KG"
F16_THROTTLE_NAME = "THR_POS"
F16_N2_NAME = "N2_PCT"
F16_NAMED_VALUES = (F16_FUEL_NAME, F16_THROTTLE_NAME, F16_N2_NAME)
_F16_MIN = (-1.0, -1.0, -1.0, 0.0)
_F16_MAX = (1.0, 1.0, 1.0, 1.0)
_F16_NAMES = ("aileron", "elevator", "rudder", "throttle")


def _named_value(time_usec: int, name: str, value: float):
    return mavlink.MAVLink_named_value_float_message(
        (time_usec // 1000) % 2**32, name.encode(), float(value)
    )


def encode_f16_state_messages(
    time_usec: int, state, home: HomePosition, accel_ned=(0.0, 0.0, 0.0), *, gps: bool = False
) -> list:
    """One F-16 simulator step (module docstring): HIL_SENSOR, HIL_GPS (when ``gps``),
    HIL_STATE_QUATERNION with the true airspeed, NAMED_VALUE_FLOAT FUEL_KG / THR_POS / N2_PCT,
    and ODOMETRY last. ``state``: the (23,) ``uautopilot.vehicles.f16.state`` vector."""
    arr = state if type(state) is np.ndarray else np.asarray(state, dtype=float)
    x = finite_values(arr, 23, "state", "uautopilot.vehicles.f16.state layout")
    t = check_time(time_usec)
    out = encode_state_messages(t, arr[:12], home, accel_ned, airspeed_mps=x[12], gps=gps)
    odometry = out.pop()
    out.append(_named_value(t, F16_FUEL_NAME, x[17]))
    out.append(_named_value(t, F16_THROTTLE_NAME, x[18]))
    out.append(_named_value(t, F16_N2_NAME, x[19]))
    out.append(odometry)
    return out


def named_value(msg) -> tuple[str, float]:
    """(name, value) of a NAMED_VALUE_FLOAT (the name without its NUL padding)."""
    check_type(msg, "NAMED_VALUE_FLOAT")
    name = msg.name
    if isinstance(name, bytes):
        name = name.decode("ascii", "replace")
    return name.rstrip("\x00"), float(msg.value)


def f16_state_from(
    state12,
    home: HomePosition,
    *,
    fuel_kg: float,
    throttle_pos: float = 0.0,
    n2_pct: float = 0.0,
    zacc_m_s2: float | None = None,
    terrain_amsl_m: float | None = None,
) -> np.ndarray:
    """The autopilot's (23,) F-16 state from the decoded 12-state and the simulator's named
    values (module docstring). ``zacc_m_s2``: HIL_SENSOR.zacc (None: nz = 1, level flight)."""
    s = state_list(state12, "state12")
    airspeed, alpha, beta = S.still_air_data(s[6], s[7], s[8], s[3], s[4], s[5])
    alt = home.alt_amsl_m - s[2]
    terrain = home.alt_amsl_m if terrain_amsl_m is None else float(terrain_amsl_m)
    nz = 1.0 if zacc_m_s2 is None else -float(zacc_m_s2) / STANDARD_GRAVITY
    sound = speed_of_sound(alt)
    # in the order of uautopilot.vehicles.f16.state (AIRSPEED .. THRUST follow the 12 entries)
    extra = [airspeed, alpha, beta, alt, alt - terrain, float(fuel_kg), float(throttle_pos)]
    extra += [float(n2_pct), nz, airspeed / sound, 0.0]
    bad = first_non_finite(extra)
    if bad is not None:
        raise InvalidInputError(f"F-16 state entry {S.STATE_NAMES[12 + bad]} is not finite")
    return np.array(s + extra)


def _not_finite(i: int, v: float) -> str:
    return f"F-16 command {_F16_NAMES[i]} is {v}; it must be finite"


def _not_finite_received(i: int, v: float) -> str:
    return (
        f"HIL_ACTUATOR_CONTROLS.controls[{i}] ({_F16_NAMES[i]}) is {v}; F-16 commands must be "
        "finite"
    )


def _f16_controls(u) -> list[float]:
    return finite_values(u, 4, "F-16 command", "aileron, elevator, rudder, throttle", _not_finite)


def encode_f16_actuators(u, time_usec: int, armed: bool):
    """HIL_ACTUATOR_CONTROLS of the F-16 command (aileron, elevator, rudder, throttle) as
    controls[0..3] (JSBSim's units and signs), LOCKSTEP, SAFETY_ARMED = autopilot engaged."""
    c = _f16_controls(u)
    return actuator_controls_message(check_time(time_usec), c, armed)


def _clamp_f16(c) -> np.ndarray:
    out = []
    for v, lo, hi in zip(c, _F16_MIN, _F16_MAX, strict=True):
        out.append(lo if v < lo else hi if v > hi else v)
    return np.array(out)


def decode_f16_actuators(msg) -> np.ndarray:
    """The F-16 command (4,) from HIL_ACTUATOR_CONTROLS controls[0..3], float32, clamped to
    [-1, 1] x 3 and [0, 1]; NaN or Inf raises InvalidInputError naming the surface."""
    return _clamp_f16(received_controls(msg, _not_finite_received))


def measure_f16_actuators(u) -> np.ndarray:
    """Exactly what the simulator applies when the autopilot sends the F-16 command ``u``."""
    c = _f16_controls(u)
    return _clamp_f16(float32_controls(c, "F-16 command", c))
