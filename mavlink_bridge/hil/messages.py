"""Simulator -> autopilot state messages: the 12-state of every vehicle as MAVLink HIL messages.

Pure conversions (no socket, no clock): the simulator server encodes its ground truth with the
``encode_*`` functions each step; the autopilot decodes it with ``decode_state`` (or
``decode_state_payload`` straight from ODOMETRY's bytes). This docstring is THE place where the
state's wire mapping is documented; each vehicle's actuator mapping (HIL_ACTUATOR_CONTROLS) and
its extra state are in its own module: ``mavlink_bridge.hil.quadrotor`` (motor V^2) and
``mavlink_bridge.hil.f16`` (control surfaces, throttle, NAMED_VALUE_FLOAT engine and fuel).
The HIL_ACTUATOR_CONTROLS framing they share is here (mode, flags, float32 controls).

State (the ``uautopilot.vehicles.quadrotor.dynamics`` layout, the first twelve entries of the
F-16's too; SI units, radians)::

    x = [x y z | vx vy vz | phi theta psi | p q r]

position and velocity in the NED world frame with its origin at home, ZYX Euler angles of the
body (FRD) relative to NED, body rates about the FRD axes.

Messages the simulator sends each control step (in this order; ODOMETRY last, it closes the
step):

- HIL_SENSOR (107), every step, id 0: ``xacc..zacc`` the specific force (what an accelerometer
  reads: kinematic acceleration minus gravity) in body FRD, m/s^2, so a vehicle at rest and level
  reads (0, 0, -g); ``xgyro..zgyro`` = (p, q, r) rad/s; ``xmag..zmag`` the fixed earth field
  ``EARTH_FIELD_NED_GAUSS`` rotated into the body (no world magnetic model: 0.48 gauss,
  inclination 64 deg down, declination 0, roughly central Europe); ``abs_pressure`` (hPa),
  ``temperature`` (degC) and ``pressure_alt`` (m) of the ISA standard atmosphere
  (``uautopilot.atmosphere``) at the vehicle's altitude AMSL; ``diff_pressure`` the dynamic
  pressure 0.5 rho V^2 of the airspeed (hPa). ``fields_updated`` has the HIL_SENSOR_UPDATED_*
  bit of every field that holds a fresh value (all 13: 0x1FFF, unless the caller says some
  groups are stale).
- HIL_GPS (113), at 10 Hz of simulation time: fix_type 3 (3D), lat/lon (degE7) and alt (mm AMSL),
  eph = epv = 100 (DOP 1.0), vel (ground speed, cm/s), vn/ve/vd (cm/s), cog (cdeg, UINT16_MAX when
  the ground speed is below 1 cm/s: no course), 10 satellites, id 0, yaw 0 (not available).
- HIL_STATE_QUATERNION (115), every step, the ground truth as PX4 simulators send it:
  attitude_quaternion (w, x, y, z) body FRD -> NED (Hamilton, w >= 0), body rates rad/s,
  lat/lon (degE7), alt (mm AMSL), vx/vy/vz NED (cm/s), airspeeds (cm/s: true from the air-relative
  speed, indicated = true * sqrt(rho / rho0)), xacc..zacc the same body-FRD specific force as
  HIL_SENSOR, in mG (1 G = 9.80665 m/s^2; PX4 reads these fields as an accelerometer).
- ODOMETRY (331), every step: the precise state source of the offboard autopilot (the lat/lon of
  HIL_STATE_QUATERNION are quantised to ~1 cm and its velocity to 1 cm/s). frame_id
  MAV_FRAME_LOCAL_NED (1): x, y, z NED metres from home and the quaternion body -> NED;
  child_frame_id MAV_FRAME_LOCAL_NED (1): the velocity (twist) vx, vy, vz is given in local NED,
  as MAVLink defines child_frame_id as the frame of the velocity; rollspeed/pitchspeed/yawspeed
  are the FRD body rates (MAVLink: always body). Covariances unknown: NaN (all 21 entries);
  reset_counter 0, estimator_type MAV_ESTIMATOR_TYPE_UNKNOWN (no enum value says "simulator
  truth"), quality 100. ``decode_state`` also accepts child_frame_id MAV_FRAME_BODY_FRD (12)
  (body-frame velocity, rotated into NED).

Attitude, atmosphere and geodesy come from the core: ``uautopilot.frames`` (ZYX Euler angles,
quaternions, the rotation body -> NED), ``uautopilot.atmosphere`` (the ISA: pressure,
temperature, density) and ``uautopilot.geodesy`` (NED <-> lat, lon, alt AMSL: pymap3d on the
home-altitude surface, down = -(alt - home alt), the convention the missions use, so the
simulator's GPS and the mission's waypoints agree; the encoders take its fast float inverse
``local_to_geodetic``).

What the autopilot sees: the wire carries float32. ``measure(state)`` is exactly the state
``decode_state`` returns for the ODOMETRY sent for ``state`` (bit for bit): position, velocity
and rates rounded to float32, the attitude rebuilt from the float32 quaternion (so psi and phi
come back wrapped into [-pi, pi], as from any attitude quaternion). An in-process flight that
feeds its controller ``measure(x)`` flies the identical trajectory as the SITL flight.

HIL_ACTUATOR_CONTROLS (93), autopilot -> simulator, as every vehicle sends it: mode =
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1), plus MAV_MODE_FLAG_SAFETY_ARMED (128) when armed; flags =
HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP (1): the autopilot runs in lockstep with the simulator;
time_usec = the time_usec of the state this command answers; controls[4..15] = 0. What
controls[0..3] mean is the vehicle's (its module).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from mavlink_bridge.framing import mavlink
from uautopilot.atmosphere import (
    STANDARD_GRAVITY,
    density_from,
    equivalent_airspeed_at,
    isa_density,
    isa_pressure_pa,
    isa_temperature_k,
    pressure_altitude_m,
)
from uautopilot.errors import InvalidInputError
from uautopilot.frames import (
    body_to_ned,
    euler_to_quaternion,
    quaternion_to_euler,
    rotate_to_body,
    rotation_rows,
)
from uautopilot.geodesy import geodetic_to_ned, local_to_geodetic
from uautopilot.mission.model import HomePosition

# --- constants -------------------------------------------------------------------------------

EARTH_FIELD_NED_GAUSS = (0.2104, 0.0, 0.4314)  # 0.48 G, inclination 64 deg, declination 0

GPS_RATE_HZ = 10.0
GPS_SATELLITES = 10
GPS_DOP_X100 = 100  # eph / epv: DOP 1.0

SENSOR_FIELDS_ACCEL = (
    mavlink.HIL_SENSOR_UPDATED_XACC
    | mavlink.HIL_SENSOR_UPDATED_YACC
    | mavlink.HIL_SENSOR_UPDATED_ZACC
)
SENSOR_FIELDS_GYRO = (
    mavlink.HIL_SENSOR_UPDATED_XGYRO
    | mavlink.HIL_SENSOR_UPDATED_YGYRO
    | mavlink.HIL_SENSOR_UPDATED_ZGYRO
)
SENSOR_FIELDS_MAG = (
    mavlink.HIL_SENSOR_UPDATED_XMAG
    | mavlink.HIL_SENSOR_UPDATED_YMAG
    | mavlink.HIL_SENSOR_UPDATED_ZMAG
)
SENSOR_FIELDS_BARO = (
    mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE
    | mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
    | mavlink.HIL_SENSOR_UPDATED_TEMPERATURE
)
SENSOR_FIELDS_AIRSPEED = mavlink.HIL_SENSOR_UPDATED_DIFF_PRESSURE
SENSOR_FIELDS_ALL = (
    SENSOR_FIELDS_ACCEL
    | SENSOR_FIELDS_GYRO
    | SENSOR_FIELDS_MAG
    | SENSOR_FIELDS_BARO
    | SENSOR_FIELDS_AIRSPEED
)

_NAN21 = (math.nan,) * 21
_F13 = struct.Struct("<13f")  # the 13 float fields of ODOMETRY's state: x y z q[4] v[3] rates[3]
_F4 = struct.Struct("<4f")  # controls[0..3] of HIL_ACTUATOR_CONTROLS
_ACTUATOR_MODE = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
_ACTUATOR_MODE_ARMED = _ACTUATOR_MODE | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
_ZEROS12 = (0.0,) * 12


# --- checks ----------------------------------------------------------------------------------


def first_non_finite(values: list[float]) -> int | None:
    """The index of the first NaN or Inf in ``values``, None if all are finite (one sum first:
    the common case costs no loop)."""
    if math.isfinite(sum(values)):
        return None
    return next((i for i, v in enumerate(values) if not math.isfinite(v)), None)


def finite_values(value, n: int, name: str, layout: str, bad=None) -> list[float]:
    """``value`` (n,) as a list of finite floats; InvalidInputError on another shape (``layout``
    says what is expected) or a NaN/Inf (``bad(index, value)`` the message, if given)."""
    arr = value if type(value) is np.ndarray else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise InvalidInputError(f"{name}: shape {arr.shape} given, ({n},) expected ({layout})")
    values = arr.tolist()
    i = first_non_finite(values)
    if i is not None:
        raise InvalidInputError(
            bad(i, values[i])
            if bad is not None
            else f"{name}: holds NaN or Inf (first at index {i}); cannot encode it"
        )
    return values


def state_list(state, name: str = "state") -> list[float]:
    """The 12 state components as floats; InvalidInputError on a bad shape or NaN/Inf."""
    return finite_values(state, 12, name, "[x y z vx vy vz phi theta psi p q r], NED / FRD")


def check_time(time_usec) -> int:
    """``time_usec`` as an int in [0, 2^64); InvalidInputError otherwise."""
    if isinstance(time_usec, bool) or not isinstance(time_usec, int | np.integer):
        raise InvalidInputError(
            f"time_usec = {time_usec!r}: give an integer number of microseconds"
        )
    t = int(time_usec)
    if not 0 <= t < 2**64:
        raise InvalidInputError(f"time_usec = {t}: must be in [0, 2^64)")
    return t


def _int(value: float, lo: int, hi: int) -> int:
    """Round to the nearest integer and saturate to the wire type's range [lo, hi]."""
    v = round(value)
    return lo if v < lo else hi if v > hi else v


def _int16(value: float) -> int:
    return _int(value, -32767, 32767)  # -32768 is left out: some readers use it as "unknown"


def _uint16(value: float) -> int:
    return _int(value, 0, 65534)  # 65535 is UINT16_MAX, "unknown" in several fields


# --- sensor model ----------------------------------------------------------------------------


def specific_force_body(state, accel_ned, gravity_m_s2: float) -> tuple[float, float, float]:
    """What an accelerometer reads (m/s^2, body FRD): R^T (a - g e3), a the NED acceleration."""
    s = state
    return _specific_force(rotation_rows(s[6], s[7], s[8]), accel_ned, gravity_m_s2)


def _specific_force(r, accel_ned, gravity_m_s2: float) -> tuple[float, float, float]:
    return rotate_to_body(r, (accel_ned[0], accel_ned[1], accel_ned[2] - gravity_m_s2))


# --- encoders (simulator side) ---------------------------------------------------------------


def _airspeed(s: list[float], airspeed_mps: float | None) -> float:
    if airspeed_mps is not None:
        return float(airspeed_mps)
    return math.sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5])


def encode_hil_state_quaternion(
    time_usec: int,
    state,
    home: HomePosition,
    accel_ned=(0.0, 0.0, 0.0),
    *,
    gravity_m_s2: float = STANDARD_GRAVITY,
    airspeed_mps: float | None = None,
):
    """HIL_STATE_QUATERNION of ``state`` (ground truth; see the module docstring).

    accel_ned: the NED kinematic acceleration (m/s^2) for the accelerometer fields.
    airspeed_mps: the air-relative speed, or None: the ground speed (still air).
    """
    t = check_time(time_usec)
    s = state_list(state)
    geo = local_to_geodetic(s[0], s[1], s[2], home)
    force = specific_force_body(s, accel_ned, gravity_m_s2)
    return _hil_state_message(
        t, s, euler_to_quaternion(s[6], s[7], s[8]), geo, force, _airspeed(s, airspeed_mps)
    )


def _hil_state_message(t, s, q, geo, force, tas: float, density: float | None = None):
    lat, lon, alt = geo
    fx, fy, fz = force
    mg = 1000.0 / STANDARD_GRAVITY
    if density is None:
        density = isa_density(alt)
    ias = equivalent_airspeed_at(tas, density)
    return mavlink.MAVLink_hil_state_quaternion_message(
        t,
        q,
        s[9],
        s[10],
        s[11],
        _int(lat * 1e7, -900000000, 900000000),
        _int(lon * 1e7, -1800000000, 1800000000),
        _int(alt * 1000.0, -(2**31) + 1, 2**31 - 1),
        _int16(s[3] * 100.0),
        _int16(s[4] * 100.0),
        _int16(s[5] * 100.0),
        _uint16(ias * 100.0),
        _uint16(tas * 100.0),
        _int16(fx * mg),
        _int16(fy * mg),
        _int16(fz * mg),
    )


def _check_fields_updated(fields_updated) -> None:
    if isinstance(fields_updated, bool) or not isinstance(fields_updated, int):
        raise InvalidInputError(f"fields_updated = {fields_updated!r}: give an int bitmask")
    if fields_updated & ~SENSOR_FIELDS_ALL:
        raise InvalidInputError(
            f"fields_updated = {fields_updated:#x} has bits outside the 13 HIL_SENSOR fields "
            f"({SENSOR_FIELDS_ALL:#x}); HIL_SENSOR_UPDATED_RESET is not supported"
        )


def encode_hil_sensor(
    time_usec: int,
    state,
    home: HomePosition,
    accel_ned=(0.0, 0.0, 0.0),
    *,
    gravity_m_s2: float = STANDARD_GRAVITY,
    airspeed_mps: float | None = None,
    fields_updated: int = SENSOR_FIELDS_ALL,
):
    """HIL_SENSOR of ``state`` (sensor id 0; see the module docstring).

    fields_updated: the HIL_SENSOR_UPDATED_* bits of the fields that are fresh this step
    (``SENSOR_FIELDS_*`` groups); every field is filled with the current value either way.
    """
    t = check_time(time_usec)
    s = state_list(state)
    _check_fields_updated(fields_updated)
    alt = home.alt_amsl_m - s[2]
    r = rotation_rows(s[6], s[7], s[8])
    pressure = isa_pressure_pa(alt)
    return _hil_sensor_message(
        t,
        s,
        r,
        alt,
        _specific_force(r, accel_ned, gravity_m_s2),
        pressure,
        isa_density(alt),
        _airspeed(s, airspeed_mps),
        fields_updated,
    )


def _hil_sensor_message(t, s, r, alt, force, pressure, density, v, fields_updated):
    fx, fy, fz = force
    mx, my, mz = rotate_to_body(r, EARTH_FIELD_NED_GAUSS)
    q_dyn = 0.5 * density * v * v
    return mavlink.MAVLink_hil_sensor_message(
        t,
        fx,
        fy,
        fz,
        s[9],
        s[10],
        s[11],
        mx,
        my,
        mz,
        pressure / 100.0,
        q_dyn / 100.0,
        pressure_altitude_m(pressure),
        isa_temperature_k(alt) - 273.15,
        fields_updated,
        0,
    )


def encode_hil_gps(time_usec: int, state, home: HomePosition):
    """HIL_GPS of ``state``: a perfect 3D fix (see the module docstring). Send at 10 Hz."""
    t = check_time(time_usec)
    s = state_list(state)
    return _hil_gps_message(t, s, local_to_geodetic(s[0], s[1], s[2], home))


def _hil_gps_message(t, s, geo):
    lat, lon, alt = geo
    vn, ve, vd = s[3], s[4], s[5]
    ground = math.hypot(vn, ve)
    if ground < 0.01:
        cog = 65535  # UINT16_MAX: course unknown when not moving
    else:
        cog = round(math.degrees(math.atan2(ve, vn)) * 100.0) % 36000
    return mavlink.MAVLink_hil_gps_message(
        t,
        3,
        _int(lat * 1e7, -900000000, 900000000),
        _int(lon * 1e7, -1800000000, 1800000000),
        _int(alt * 1000.0, -(2**31) + 1, 2**31 - 1),
        GPS_DOP_X100,
        GPS_DOP_X100,
        _uint16(ground * 100.0),
        _int16(vn * 100.0),
        _int16(ve * 100.0),
        _int16(vd * 100.0),
        cog,
        GPS_SATELLITES,
        0,
        0,
    )


def encode_state_messages(
    time_usec: int,
    state,
    home: HomePosition,
    accel_ned=(0.0, 0.0, 0.0),
    *,
    gravity_m_s2: float = STANDARD_GRAVITY,
    airspeed_mps: float | None = None,
    gps: bool = False,
    fields_updated: int = SENSOR_FIELDS_ALL,
) -> list:
    """One simulator step's messages in send order: HIL_SENSOR, HIL_GPS (when ``gps``),
    HIL_STATE_QUATERNION, ODOMETRY (it closes the step) -- field for field what
    ``encode_hil_sensor``, ``encode_hil_gps``, ``encode_hil_state_quaternion`` and
    ``encode_odometry`` give, with what they share (the checks, the attitude's rotation and
    quaternion, the atmosphere, the geodetic position) computed once."""
    t = check_time(time_usec)
    s = state_list(state)
    _check_fields_updated(fields_updated)
    r = rotation_rows(s[6], s[7], s[8])
    q = euler_to_quaternion(s[6], s[7], s[8])
    odometry = _odometry_message(t, s, q)
    force = _specific_force(r, accel_ned, gravity_m_s2)
    geo = local_to_geodetic(s[0], s[1], s[2], home)
    alt = geo[2]  # home.alt_amsl_m - s[2], as HIL_SENSOR computes it
    pressure = isa_pressure_pa(alt)
    density = density_from(pressure, isa_temperature_k(alt))  # isa_density(alt)
    tas = _airspeed(s, airspeed_mps)
    out = [_hil_sensor_message(t, s, r, alt, force, pressure, density, tas, fields_updated)]
    if gps:
        out.append(_hil_gps_message(t, s, geo))
    out.append(_hil_state_message(t, s, q, geo, force, tas, density))
    out.append(odometry)
    return out


def _odometry_fields(s: list[float]) -> tuple[float, ...]:
    """The 13 float fields x y z q0..q3 vx vy vz p q r of ODOMETRY, before float32 rounding."""
    w, qx, qy, qz = euler_to_quaternion(s[6], s[7], s[8])
    return (s[0], s[1], s[2], w, qx, qy, qz, s[3], s[4], s[5], s[9], s[10], s[11])


def _to_float32(fields, what: str) -> tuple[float, ...]:
    try:
        return _F13.unpack(_F13.pack(*fields))
    except (OverflowError, struct.error) as exc:
        raise InvalidInputError(f"{what}: a value is too large for float32 ({exc})") from exc


def encode_odometry(time_usec: int, state):
    """ODOMETRY of ``state``: LOCAL_NED pose and NED velocity, body rates (module docstring)."""
    s = state_list(state)
    return _odometry_message(check_time(time_usec), s, euler_to_quaternion(s[6], s[7], s[8]))


def _odometry_message(t, s, q):
    f = (s[0], s[1], s[2], *q, s[3], s[4], s[5], s[9], s[10], s[11])  # _odometry_fields(s)
    _to_float32(f, "ODOMETRY of state")  # fail here, not in the link's pack
    return mavlink.MAVLink_odometry_message(
        t,
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_LOCAL_NED,
        f[0],
        f[1],
        f[2],
        f[3:7],
        f[7],
        f[8],
        f[9],
        f[10],
        f[11],
        f[12],
        _NAN21,
        _NAN21,
        0,
        mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN,
        100,
    )


# --- decoders (autopilot side) ---------------------------------------------------------------


def _state_from_odometry_fields(f, child_frame_id: int) -> np.ndarray:
    """The 12-state from the 13 float32-valued ODOMETRY fields (one code path for decode and
    measure, so that both give the same bits)."""
    phi, theta, psi = quaternion_to_euler(f[3], f[4], f[5], f[6])
    vx, vy, vz = f[7], f[8], f[9]
    if child_frame_id == mavlink.MAV_FRAME_BODY_FRD:
        vx, vy, vz = body_to_ned((vx, vy, vz), phi, theta, psi)
    return np.array([f[0], f[1], f[2], vx, vy, vz, phi, theta, psi, f[10], f[11], f[12]])


def check_type(msg, name: str) -> None:
    """InvalidInputError unless ``msg`` is a ``name`` message."""
    get_type = getattr(msg, "get_type", None)
    got = get_type() if get_type is not None else type(msg).__name__
    if got != name:
        raise InvalidInputError(f"a {name} message expected, {got} given")


def _finite_fields(msg, names) -> None:
    for name in names:
        value = getattr(msg, name)
        values = value if isinstance(value, list | tuple) else (value,)
        for i, v in enumerate(values):
            if not math.isfinite(v):
                idx = f"[{i}]" if len(values) > 1 else ""
                raise InvalidInputError(
                    f"{msg.get_type()}.{name}{idx} is {v}; the simulator must send finite values"
                )


_ODOMETRY_STATE_FIELDS = ("x", "y", "z", "q", "vx", "vy", "vz")
_ODOMETRY_RATE_FIELDS = ("rollspeed", "pitchspeed", "yawspeed")


def decode_state(odometry_msg) -> np.ndarray:
    """The 12-state from an ODOMETRY message (frame_id MAV_FRAME_LOCAL_NED; velocity in
    child_frame_id MAV_FRAME_LOCAL_NED or MAV_FRAME_BODY_FRD). The fields are taken as float32
    (the wire type), so decoding a message that never went over the wire gives the same bits."""
    msg = odometry_msg
    check_type(msg, "ODOMETRY")
    if msg.frame_id != mavlink.MAV_FRAME_LOCAL_NED:
        raise InvalidInputError(
            f"ODOMETRY.frame_id = {msg.frame_id}: only MAV_FRAME_LOCAL_NED "
            f"({mavlink.MAV_FRAME_LOCAL_NED}) is supported (pose relative to home, NED)"
        )
    child = msg.child_frame_id
    if child not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD):
        raise InvalidInputError(
            f"ODOMETRY.child_frame_id = {child}: give the velocity in MAV_FRAME_LOCAL_NED "
            f"({mavlink.MAV_FRAME_LOCAL_NED}) or MAV_FRAME_BODY_FRD ({mavlink.MAV_FRAME_BODY_FRD})"
        )
    q = msg.q
    f = (msg.x, msg.y, msg.z, q[0], q[1], q[2], q[3], msg.vx, msg.vy, msg.vz)
    f = (*f, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    if not math.isfinite(sum(f)):
        _finite_fields(msg, _ODOMETRY_STATE_FIELDS + _ODOMETRY_RATE_FIELDS)
    return _state_from_odometry_fields(_to_float32(f, "ODOMETRY"), child)


#: ODOMETRY on the wire: time_usec (uint64), then x y z, q[4], vx vy vz and the three rates as
#: float32, the two 21-float covariances, then frame_id and child_frame_id (uint8)
_ODOMETRY_HEAD = struct.Struct("<Q13f")
_ODOMETRY_FRAME_IDS_AT = 8 + 4 * (13 + 42)


def decode_state_payload(payload: bytes) -> np.ndarray | None:
    """``decode_state`` straight from ODOMETRY's payload (its full wire size, a MAVLink 2
    payload padded back with the zeros it stripped), without building the message: the same
    state, bit for bit (the fields are float32 on the wire already). None when the message
    is not one ``decode_state`` accepts (unsupported frames, NaN/Inf): call it on the decoded
    message for the error that names the field."""
    f = _ODOMETRY_HEAD.unpack_from(payload)[1:]
    frame_id = payload[_ODOMETRY_FRAME_IDS_AT]
    child = payload[_ODOMETRY_FRAME_IDS_AT + 1]
    if (
        frame_id != mavlink.MAV_FRAME_LOCAL_NED
        or child not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD)
        or not math.isfinite(sum(f))
    ):
        return None
    return _state_from_odometry_fields(f, child)


def measure(state) -> np.ndarray:
    """Exactly (bit for bit) what ``decode_state`` returns for the ODOMETRY sent for ``state``:
    float32 position, velocity and rates, attitude from the float32 quaternion (wrapped)."""
    f = _to_float32(_odometry_fields(state_list(state)), "state")
    return _state_from_odometry_fields(f, mavlink.MAV_FRAME_LOCAL_NED)


def decode_state_from_hil_state(msg, home: HomePosition) -> np.ndarray:
    """The 12-state from HIL_STATE_QUATERNION (a fallback: position quantised to ~1 cm by the
    degE7 lat/lon and 1 mm in altitude, velocity to 1 cm/s)."""
    check_type(msg, "HIL_STATE_QUATERNION")
    _finite_fields(msg, ("attitude_quaternion", "rollspeed", "pitchspeed", "yawspeed"))
    q = msg.attitude_quaternion
    phi, theta, psi = quaternion_to_euler(q[0], q[1], q[2], q[3])
    n, e, d = geodetic_to_ned(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, home)
    return np.array(
        [
            n,
            e,
            d,
            msg.vx * 0.01,
            msg.vy * 0.01,
            msg.vz * 0.01,
            phi,
            theta,
            psi,
            msg.rollspeed,
            msg.pitchspeed,
            msg.yawspeed,
        ]
    )


# --- HIL_ACTUATOR_CONTROLS framing (every vehicle; the module docstring) ---------------------


def actuator_controls_message(t: int, controls, armed: bool):
    """HIL_ACTUATOR_CONTROLS at time ``t`` (checked: ``check_time``) with the 4 ``controls`` as
    controls[0..3] and zeros after; LOCKSTEP, CUSTOM_MODE_ENABLED (+ SAFETY_ARMED if armed)."""
    mode = _ACTUATOR_MODE_ARMED if armed else _ACTUATOR_MODE
    return mavlink.MAVLink_hil_actuator_controls_message(t, (*controls, *_ZEROS12), mode, _LOCKSTEP)


def float32_controls(controls, what: str, values) -> tuple[float, float, float, float]:
    """The 4 controls as the float32 values the wire carries; InvalidInputError naming the
    command (``what`` and the ``values`` it was made of) if one is too large for float32."""
    try:
        return _F4.unpack(_F4.pack(*controls))
    except OverflowError as exc:
        raise InvalidInputError(
            f"{what} {values}: too large for the float32 controls field"
        ) from exc


def received_controls(msg, bad) -> tuple[float, float, float, float]:
    """controls[0..3] of a received HIL_ACTUATOR_CONTROLS as float32 values (what the wire
    carries; a message that never went over the wire gives the same): +-1e39 where a value is
    beyond float32, for the vehicle's clamp. InvalidInputError for another message type, or
    with ``bad(i, value)`` as its message for a NaN or Inf in controls[i]."""
    check_type(msg, "HIL_ACTUATOR_CONTROLS")
    c = msg.controls
    for i in range(4):
        if not math.isfinite(c[i]):
            raise InvalidInputError(bad(i, c[i]))
    try:
        return _F4.unpack(_F4.pack(c[0], c[1], c[2], c[3]))
    except OverflowError:
        return tuple(math.copysign(1e39, v) for v in c[:4])


def is_armed(msg) -> bool:
    """The SAFETY_ARMED bit of a HIL_ACTUATOR_CONTROLS mode."""
    return bool(msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def is_lockstep(msg) -> bool:
    """The LOCKSTEP flag of a HIL_ACTUATOR_CONTROLS."""
    return bool(msg.flags & _LOCKSTEP)
