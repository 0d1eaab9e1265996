"""Simulator <-> autopilot messages: our quadrotor state and motor commands as MAVLink HIL messages.

Pure conversions (no socket, no clock): the simulator server encodes its ground truth with the
``encode_*`` functions each step; the autopilot decodes it with ``decode_state``; the autopilot
encodes its motor command with ``encode_actuators`` and the simulator decodes it with
``decode_actuators``. This docstring is THE place where the wire mapping is documented.

State (``uautopilot.vehicles.quadrotor.dynamics`` layout, SI units, radians)::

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
  ``temperature`` (degC) and ``pressure_alt`` (m) of the ISA standard atmosphere (troposphere) at
  the vehicle's altitude AMSL; ``diff_pressure`` the dynamic pressure 0.5 rho V^2 of the airspeed
  (hPa). ``fields_updated`` has the HIL_SENSOR_UPDATED_* bit of every field that holds a fresh
  value (all 13: 0x1FFF, unless the caller says some groups are stale).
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

Geodesy: NED <-> (lat, lon, alt AMSL) is ``uautopilot.mission.model.geodetic_to_ned`` (pymap3d on
the
home-altitude surface, down = -(alt - home alt)), the convention the missions use, so the
simulator's GPS and the mission's waypoints agree. Its inverse here is solved by Newton steps
(``local_to_geodetic``, to 0.1 mm) on pymap3d's own formulas (WGS-84 ECEF, the ENU rotation at
home) evaluated with ``math`` on floats, which agree with pymap3d's numpy evaluation to 1e-9 m
(bit for bit in ~99 % of points) at a tenth of its cost: ~100x cheaper per step than
``mission.ned_to_geodetic``.

What the autopilot sees: the wire carries float32. ``measure(state)`` is exactly the state
``decode_state`` returns for the ODOMETRY sent for ``state`` (bit for bit): position, velocity
and rates rounded to float32, the attitude rebuilt from the float32 quaternion (so psi and phi
come back wrapped into [-pi, pi], as from any attitude quaternion). An in-process flight that
feeds its controller ``measure(x)`` flies the identical trajectory as the SITL flight.

Actuators (autopilot -> simulator), HIL_ACTUATOR_CONTROLS (93):

- quadrotor motor i (i = 0..3, our motors 1..4 of ``dynamics``): controls[i] = u_i / 100 where
  u_i is the squared motor voltage in V^2 (0..100 V^2 -> 0..1, the PX4 motor convention);
  controls[4..15] = 0. Decoded as u_i = controls[i] * 100, clamped to [0, 100] V^2; NaN or Inf
  in controls[0..3] is an InvalidInputError naming the field. ``measure_actuators(u)`` is
  exactly what the simulator applies for ``u`` (float32 wire rounding, clamp).
- mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1), plus MAV_MODE_FLAG_SAFETY_ARMED (128) when armed.
- flags = HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP (1): the autopilot runs in lockstep with the
  simulator; time_usec = the time_usec of the state this command answers.
- F-16 (``uautopilot.vehicles.f16.state`` command, JSBSim's own ``fcs/*-cmd-norm`` and signs, PX4's
  actuator-control order): controls[0] = aileron in [-1, 1] (+ rolls right), controls[1] =
  elevator in [-1, 1] (+ trailing edge down, nose down; the pitch trim is part of it),
  controls[2] = rudder in [-1, 1] (+ yaws the nose left, JSBSim's sign), controls[3] = throttle
  in [0, 1] (0 idle, 0.5 MIL, above 0.5 afterburner); controls[4..15] = 0. Decoded
  (``decode_f16_actuators``) as the float32 values clamped to those ranges; NaN or Inf is an
  InvalidInputError naming the field. Same mode and flags as the quadrotor's; for the F-16,
  SAFETY_ARMED means the autopilot is engaged (the aircraft is airborne from time 0).

F-16 state (``uautopilot.vehicles.f16.state``, 23 entries): the first twelve have the quadrotor's
layout
and go out in the same four messages (``encode_f16_state_messages``), with the true airspeed in
HIL_STATE_QUATERNION.true_airspeed (indicated = true * sqrt(rho / rho0), ISA) and HIL_SENSOR's
diff_pressure; the accelerometer is the finite difference of the NED velocity over the last
step, as for the quadrotor. The engine and fuel, which no HIL message carries, go out as
NAMED_VALUE_FLOAT (251) messages of the simulator between HIL_STATE_QUATERNION and ODOMETRY
(so ODOMETRY still closes the step), time_boot_ms = time_usec // 1000 (mod 2^32):

- ``FUEL_KG``: fuel on board, kg (all tanks);
- ``THR_POS``: throttle position in the command's units (0 idle, 0.5 MIL, 1 full AB);
- ``N2_PCT``: engine core speed, %.

The autopilot rebuilds the 23-state (``f16_state_from``): airspeed, alpha and beta from the
attitude and NED velocity of ODOMETRY by ``uautopilot.vehicles.f16.state.still_air_data`` (the
simulator's air data in still air), altitude AMSL = home altitude - down, height AGL over
terrain flat at ``terrain_amsl_m`` (home's altitude by default), nz = -zacc / g of HIL_SENSOR,
Mach from the ISA speed of sound, fuel / throttle position / N2 from the named values;
thrust is not sent (0: nothing in the autopilot reads it; the simulator's record has it).
"""

from __future__ import annotations

import functools
import math
import struct

import numpy as np

from mavlink_bridge.link import mavlink
from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import HomePosition, geodetic_to_ned
from uautopilot.vehicles.f16 import state as S

# --- constants -------------------------------------------------------------------------------

STANDARD_GRAVITY = 9.80665  # m/s^2, the "G" of the mG fields
EARTH_FIELD_NED_GAUSS = (0.2104, 0.0, 0.4314)  # 0.48 G, inclination 64 deg, declination 0

# ISA troposphere (ICAO standard atmosphere, valid to 11 km)
ISA_P0_PA = 101325.0
ISA_T0_K = 288.15
ISA_LAPSE_K_M = 0.0065
ISA_RHO0_KG_M3 = 1.225
_ISA_R_AIR = 287.05287  # J/(kg K)
_ISA_EXP = STANDARD_GRAVITY / (_ISA_R_AIR * ISA_LAPSE_K_M)  # 5.25588

GPS_RATE_HZ = 10.0
GPS_SATELLITES = 10
GPS_DOP_X100 = 100  # eph / epv: DOP 1.0
MOTOR_SCALE_V2 = 100.0  # controls[i] = u_i / MOTOR_SCALE_V2
U_MIN_V2 = 0.0
U_MAX_V2 = 100.0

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
_F4 = struct.Struct("<4f")
_ACTUATOR_MODE = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
_ACTUATOR_MODE_ARMED = _ACTUATOR_MODE | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
_ZEROS12 = (0.0,) * 12


# --- checks ----------------------------------------------------------------------------------


def _state_list(state, name: str = "state") -> list[float]:
    """The 12 state components as floats; InvalidInputError on a bad shape or NaN/Inf."""
    arr = state if type(state) is np.ndarray else np.asarray(state, dtype=float)
    if arr.shape != (12,):
        raise InvalidInputError(
            f"{name}: shape {arr.shape} given, (12,) expected "
            "([x y z vx vy vz phi theta psi p q r], NED / FRD)"
        )
    s = arr.tolist()
    if not math.isfinite(sum(s)):
        bad = next(i for i, v in enumerate(s) if not math.isfinite(v))
        raise InvalidInputError(
            f"{name}: holds NaN or Inf (first at index {bad}); cannot encode it"
        )
    return s


def _time(time_usec) -> int:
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


# --- attitude --------------------------------------------------------------------------------


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the rotation body FRD -> NED for ZYX Euler angles, Hamilton, w >= 0."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    if w < 0.0:
        return -w, -x, -y, -z
    return w, x, y, z


def quaternion_to_euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) of a quaternion body -> NED (normalised first).

    phi, psi in [-pi, pi], theta in [-pi/2, pi/2]. InvalidInputError for a zero or non-finite
    quaternion.
    """
    n2 = w * w + x * x + y * y + z * z
    if not (n2 > 1e-12 and math.isfinite(n2)):
        raise InvalidInputError(
            f"attitude quaternion ({w}, {x}, {y}, {z}) is zero or not finite; "
            "send a unit quaternion (w, x, y, z)"
        )
    inv = 1.0 / math.sqrt(n2)
    w, x, y, z = w * inv, x * inv, y * inv, z * inv
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    theta = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def _rotation(phi: float, theta: float, psi: float):
    """R = Rz(psi) Ry(theta) Rx(phi), body -> NED, as 9 floats row by row."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
        ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
        -st, sf * ct, cf * ct,
    )  # fmt: skip


def ned_to_body(vec_ned, phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """R^T v: a NED vector expressed in the body FRD frame."""
    return _to_body(_rotation(phi, theta, psi), vec_ned)


def _to_body(r, vec_ned) -> tuple[float, float, float]:
    a, b, c = vec_ned
    return (
        r[0] * a + r[3] * b + r[6] * c,
        r[1] * a + r[4] * b + r[7] * c,
        r[2] * a + r[5] * b + r[8] * c,
    )


def body_to_ned(vec_body, phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """R v: a body FRD vector expressed in NED."""
    r = _rotation(phi, theta, psi)
    a, b, c = vec_body
    return (
        r[0] * a + r[1] * b + r[2] * c,
        r[3] * a + r[4] * b + r[5] * c,
        r[6] * a + r[7] * b + r[8] * c,
    )


def specific_force_body(state, accel_ned, gravity_m_s2: float) -> tuple[float, float, float]:
    """What an accelerometer reads (m/s^2, body FRD): R^T (a - g e3), a the NED acceleration."""
    s = state
    return _specific_force(_rotation(s[6], s[7], s[8]), accel_ned, gravity_m_s2)


def _specific_force(r, accel_ned, gravity_m_s2: float) -> tuple[float, float, float]:
    return _to_body(r, (accel_ned[0], accel_ned[1], accel_ned[2] - gravity_m_s2))


# --- atmosphere ------------------------------------------------------------------------------


def isa_temperature_k(alt_amsl_m: float) -> float:
    """ISA troposphere temperature T = T0 - L h (K)."""
    return ISA_T0_K - ISA_LAPSE_K_M * alt_amsl_m


def isa_pressure_pa(alt_amsl_m: float) -> float:
    """ISA troposphere pressure p = p0 (1 - L h / T0)^(g0 / (R L)) (Pa)."""
    return ISA_P0_PA * (isa_temperature_k(alt_amsl_m) / ISA_T0_K) ** _ISA_EXP


def isa_density(alt_amsl_m: float) -> float:
    """ISA density rho = p / (R T) (kg/m^3)."""
    return isa_pressure_pa(alt_amsl_m) / (_ISA_R_AIR * isa_temperature_k(alt_amsl_m))


def pressure_altitude_m(pressure_pa: float) -> float:
    """Inverse of ``isa_pressure_pa``: the ISA altitude of a static pressure (m)."""
    return ISA_T0_K / ISA_LAPSE_K_M * (1.0 - (pressure_pa / ISA_P0_PA) ** (1.0 / _ISA_EXP))


# --- geodesy ---------------------------------------------------------------------------------


@functools.lru_cache(maxsize=16)
def _inverse_jacobian(home: HomePosition) -> tuple[float, float, float, float]:
    """d(lat, lon)/d(north, east) at home (deg/m), by central differences of geodetic_to_ned."""
    h = 1e-4  # deg, ~10 m
    lat0, lon0, alt0 = home.lat_deg, home.lon_deg, home.alt_amsl_m
    n1, e1, _ = geodetic_to_ned(lat0 + h, lon0, alt0, home)
    n0, e0, _ = geodetic_to_ned(lat0 - h, lon0, alt0, home)
    n3, e3, _ = geodetic_to_ned(lat0, lon0 + h, alt0, home)
    n2, e2, _ = geodetic_to_ned(lat0, lon0 - h, alt0, home)
    a, b = (n1 - n0) / (2 * h), (n3 - n2) / (2 * h)  # dn/dlat, dn/dlon
    c, d = (e1 - e0) / (2 * h), (e3 - e2) / (2 * h)  # de/dlat, de/dlon
    det = a * d - b * c
    return d / det, -b / det, -c / det, a / det


#: WGS-84, as pymap3d's Ellipsoid.from_name("wgs84")
_WGS84_A = 6378137.0
_WGS84_B = 6356752.31424518


def _ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """pymap3d.geodetic2ecef (WGS-84), the same formula evaluated with math."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    cos_lat, sin_lat = math.cos(lat), math.sin(lat)
    n = _WGS84_A**2 / math.hypot(_WGS84_A * cos_lat, _WGS84_B * sin_lat)
    return (
        (n + alt_m) * cos_lat * math.cos(lon),
        (n + alt_m) * cos_lat * math.sin(lon),
        (n * (_WGS84_B / _WGS84_A) ** 2 + alt_m) * sin_lat,
    )


@functools.lru_cache(maxsize=16)
def _home_frame(home: HomePosition) -> tuple[float, ...]:
    """Home's ECEF position and the sines and cosines of its latitude and longitude."""
    lat0, lon0 = math.radians(home.lat_deg), math.radians(home.lon_deg)
    x0, y0, z0 = _ecef(home.lat_deg, home.lon_deg, home.alt_amsl_m)
    return x0, y0, z0, math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)


def _north_east(lat_deg: float, lon_deg: float, home: HomePosition) -> tuple[float, float]:
    """north, east of ``geodetic_to_ned`` (pymap3d.geodetic2ned on the home-altitude surface)
    by pymap3d's formulas on floats: equal to it within 1e-9 m."""
    x0, y0, z0, sin_lat0, cos_lat0, sin_lon0, cos_lon0 = _home_frame(home)
    x, y, z = _ecef(lat_deg, lon_deg, home.alt_amsl_m)
    u, v, w = x - x0, y - y0, z - z0
    t = cos_lon0 * u + sin_lon0 * v  # pymap3d.uvw2enu
    return -sin_lat0 * t + cos_lat0 * w, -sin_lon0 * u + cos_lon0 * v


def local_to_geodetic(
    north_m: float, east_m: float, down_m: float, home: HomePosition
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_amsl_m) of a local NED point: the inverse of
    ``uautopilot.mission.model.geodetic_to_ned`` (same convention as ``mission.ned_to_geodetic``),
    solved by Newton steps on it to 0.1 mm (one or two evaluations within tens of km)."""
    j00, j01, j10, j11 = _inverse_jacobian(home)
    lat, lon = home.lat_deg, home.lon_deg
    rn, re = north_m, east_m
    for _ in range(8):
        lat += j00 * rn + j01 * re
        lon += j10 * rn + j11 * re
        n, e = _north_east(lat, lon, home)
        rn, re = north_m - n, east_m - e
        if abs(rn) < 1e-4 and abs(re) < 1e-4:
            break
    else:
        raise InvalidInputError(
            f"position north {north_m} m, east {east_m} m is too far from home to convert "
            "to latitude/longitude"
        )
    return lat, lon, home.alt_amsl_m - down_m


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
    t = _time(time_usec)
    s = _state_list(state)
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
    ias = tas * math.sqrt(density / ISA_RHO0_KG_M3)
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
    t = _time(time_usec)
    s = _state_list(state)
    _check_fields_updated(fields_updated)
    alt = home.alt_amsl_m - s[2]
    r = _rotation(s[6], s[7], s[8])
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
    mx, my, mz = _to_body(r, EARTH_FIELD_NED_GAUSS)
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
    t = _time(time_usec)
    s = _state_list(state)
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
    t = _time(time_usec)
    s = _state_list(state)
    _check_fields_updated(fields_updated)
    r = _rotation(s[6], s[7], s[8])
    q = euler_to_quaternion(s[6], s[7], s[8])
    odometry = _odometry_message(t, s, q)
    force = _specific_force(r, accel_ned, gravity_m_s2)
    geo = local_to_geodetic(s[0], s[1], s[2], home)
    alt = geo[2]  # home.alt_amsl_m - s[2], as HIL_SENSOR computes it
    pressure = isa_pressure_pa(alt)
    density = pressure / (_ISA_R_AIR * isa_temperature_k(alt))  # isa_density(alt)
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
    s = _state_list(state)
    return _odometry_message(_time(time_usec), s, euler_to_quaternion(s[6], s[7], s[8]))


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


def _check_type(msg, name: str) -> None:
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
    _check_type(msg, "ODOMETRY")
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
    f = _to_float32(_odometry_fields(_state_list(state)), "state")
    return _state_from_odometry_fields(f, mavlink.MAV_FRAME_LOCAL_NED)


def decode_state_from_hil_state(msg, home: HomePosition) -> np.ndarray:
    """The 12-state from HIL_STATE_QUATERNION (a fallback: position quantised to ~1 cm by the
    degE7 lat/lon and 1 mm in altitude, velocity to 1 cm/s)."""
    _check_type(msg, "HIL_STATE_QUATERNION")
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


# --- actuators -------------------------------------------------------------------------------


def _command_list(u_v2) -> list[float]:
    arr = u_v2 if type(u_v2) is np.ndarray else np.asarray(u_v2, dtype=float)
    if arr.shape != (4,):
        raise InvalidInputError(
            f"u_v2: shape {arr.shape} given, (4,) expected (squared motor voltages, V^2)"
        )
    u = arr.tolist()
    if not math.isfinite(sum(u)):
        bad = next(i for i, v in enumerate(u) if not math.isfinite(v))
        raise InvalidInputError(f"u_v2[{bad}] is {u[bad]}; motor commands must be finite (V^2)")
    return u


def encode_actuators(u_v2, time_usec: int, armed: bool):
    """HIL_ACTUATOR_CONTROLS for motor commands u (4,) in V^2: controls[i] = u_i / 100,
    LOCKSTEP flag, mode CUSTOM_MODE_ENABLED (+ SAFETY_ARMED when armed)."""
    u = _command_list(u_v2)
    t = _time(time_usec)
    controls = (
        u[0] / MOTOR_SCALE_V2,
        u[1] / MOTOR_SCALE_V2,
        u[2] / MOTOR_SCALE_V2,
        u[3] / MOTOR_SCALE_V2,
        *_ZEROS12,
    )
    try:
        _F4.pack(*controls[:4])
    except OverflowError as exc:
        raise InvalidInputError(f"u_v2 = {u}: too large for the float32 controls field") from exc
    mode = _ACTUATOR_MODE_ARMED if armed else _ACTUATOR_MODE
    return mavlink.MAVLink_hil_actuator_controls_message(t, controls, mode, _LOCKSTEP)


def _controls_to_u(c: tuple[float, ...]) -> np.ndarray:
    out = []
    for v in c:
        u = v * MOTOR_SCALE_V2
        out.append(U_MIN_V2 if u < U_MIN_V2 else U_MAX_V2 if u > U_MAX_V2 else u)
    return np.array(out)


def decode_actuators(msg) -> np.ndarray:
    """Motor commands (4,) in V^2 from HIL_ACTUATOR_CONTROLS: controls[i] * 100 clamped to
    [0, 100]; NaN or Inf in controls[0..3] raises InvalidInputError naming the field."""
    _check_type(msg, "HIL_ACTUATOR_CONTROLS")
    c = msg.controls
    for i in range(4):
        if not math.isfinite(c[i]):
            raise InvalidInputError(
                f"HIL_ACTUATOR_CONTROLS.controls[{i}] is {c[i]}; motor commands must be finite "
                "(0..1 = 0..100 V^2)"
            )
    try:
        c4 = _F4.unpack(_F4.pack(c[0], c[1], c[2], c[3]))
    except OverflowError:
        c4 = tuple(math.copysign(1e39, v) for v in c[:4])  # beyond float32: clamps below
    return _controls_to_u(c4)


def measure_actuators(u_v2) -> np.ndarray:
    """Exactly (bit for bit) the command the simulator applies when the autopilot sends
    ``u_v2``: u / 100 rounded to float32, times 100, clamped to [0, 100] V^2."""
    u = _command_list(u_v2)
    c = (u[0] / MOTOR_SCALE_V2, u[1] / MOTOR_SCALE_V2, u[2] / MOTOR_SCALE_V2, u[3] / MOTOR_SCALE_V2)
    try:
        c4 = _F4.unpack(_F4.pack(*c))
    except OverflowError as exc:
        raise InvalidInputError(f"u_v2 = {u}: too large for the float32 controls field") from exc
    return _controls_to_u(c4)


def is_armed(msg) -> bool:
    """The SAFETY_ARMED bit of a HIL_ACTUATOR_CONTROLS mode."""
    return bool(msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def is_lockstep(msg) -> bool:
    """The LOCKSTEP flag of a HIL_ACTUATOR_CONTROLS."""
    return bool(msg.flags & _LOCKSTEP)


# --- F-16 ------------------------------------------------------------------------------------

F16_FUEL_NAME = "FUEL_KG"
F16_THROTTLE_NAME = "THR_POS"
F16_N2_NAME = "N2_PCT"
F16_NAMED_VALUES = (F16_FUEL_NAME, F16_THROTTLE_NAME, F16_N2_NAME)
_F16_MIN = (-1.0, -1.0, -1.0, 0.0)
_F16_MAX = (1.0, 1.0, 1.0, 1.0)
_F16_NAMES = ("aileron", "elevator", "rudder", "throttle")
_ISA_GAMMA = 1.4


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
    if arr.shape != (23,):
        raise InvalidInputError(
            f"state: shape {arr.shape} given, (23,) expected (uautopilot.vehicles.f16.state layout)"
        )
    x = arr.tolist()
    if not math.isfinite(sum(x)):
        bad = next(i for i, v in enumerate(x) if not math.isfinite(v))
        raise InvalidInputError(f"state: holds NaN or Inf (first at index {bad}); cannot encode it")
    t = _time(time_usec)
    out = encode_state_messages(t, arr[:12], home, accel_ned, airspeed_mps=x[12], gps=gps)
    odometry = out.pop()
    out.append(_named_value(t, F16_FUEL_NAME, x[17]))
    out.append(_named_value(t, F16_THROTTLE_NAME, x[18]))
    out.append(_named_value(t, F16_N2_NAME, x[19]))
    out.append(odometry)
    return out


def named_value(msg) -> tuple[str, float]:
    """(name, value) of a NAMED_VALUE_FLOAT (the name without its NUL padding)."""
    _check_type(msg, "NAMED_VALUE_FLOAT")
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
    s = _state_list(state12, "state12")
    airspeed, alpha, beta = S.still_air_data(s[6], s[7], s[8], s[3], s[4], s[5])
    alt = home.alt_amsl_m - s[2]
    terrain = home.alt_amsl_m if terrain_amsl_m is None else float(terrain_amsl_m)
    nz = 1.0 if zacc_m_s2 is None else -float(zacc_m_s2) / STANDARD_GRAVITY
    sound = math.sqrt(_ISA_GAMMA * _ISA_R_AIR * isa_temperature_k(alt))
    # in the order of uautopilot.vehicles.f16.state (AIRSPEED .. THRUST follow the 12 entries)
    extra = [airspeed, alpha, beta, alt, alt - terrain, float(fuel_kg), float(throttle_pos)]
    extra += [float(n2_pct), nz, airspeed / sound, 0.0]
    if not math.isfinite(sum(extra)):
        bad = next(i for i, v in enumerate(extra) if not math.isfinite(v))
        raise InvalidInputError(f"F-16 state entry {S.STATE_NAMES[12 + bad]} is not finite")
    return np.array(s + extra)


def _f16_controls(u) -> list[float]:
    arr = u if type(u) is np.ndarray else np.asarray(u, dtype=float)
    if arr.shape != (4,):
        raise InvalidInputError(
            f"F-16 command: shape {arr.shape} given, (4,) expected (aileron, elevator, rudder, "
            "throttle)"
        )
    c = arr.tolist()
    for i, v in enumerate(c):
        if not math.isfinite(v):
            raise InvalidInputError(f"F-16 command {_F16_NAMES[i]} is {v}; it must be finite")
    return c


def encode_f16_actuators(u, time_usec: int, armed: bool):
    """HIL_ACTUATOR_CONTROLS of the F-16 command (aileron, elevator, rudder, throttle) as
    controls[0..3] (JSBSim's units and signs), LOCKSTEP, SAFETY_ARMED = autopilot engaged."""
    c = _f16_controls(u)
    mode = _ACTUATOR_MODE_ARMED if armed else _ACTUATOR_MODE
    return mavlink.MAVLink_hil_actuator_controls_message(
        _time(time_usec), (*c, *_ZEROS12), mode, _LOCKSTEP
    )


def _clamp_f16(c) -> np.ndarray:
    out = []
    for v, lo, hi in zip(c, _F16_MIN, _F16_MAX, strict=True):
        out.append(lo if v < lo else hi if v > hi else v)
    return np.array(out)


def decode_f16_actuators(msg) -> np.ndarray:
    """The F-16 command (4,) from HIL_ACTUATOR_CONTROLS controls[0..3], float32, clamped to
    [-1, 1] x 3 and [0, 1]; NaN or Inf raises InvalidInputError naming the surface."""
    _check_type(msg, "HIL_ACTUATOR_CONTROLS")
    c = msg.controls
    for i in range(4):
        if not math.isfinite(c[i]):
            raise InvalidInputError(
                f"HIL_ACTUATOR_CONTROLS.controls[{i}] ({_F16_NAMES[i]}) is {c[i]}; F-16 "
                "commands must be finite"
            )
    try:
        c4 = _F4.unpack(_F4.pack(c[0], c[1], c[2], c[3]))
    except OverflowError:
        c4 = tuple(math.copysign(1e39, v) for v in c[:4])
    return _clamp_f16(c4)


def measure_f16_actuators(u) -> np.ndarray:
    """Exactly what the simulator applies when the autopilot sends the F-16 command ``u``."""
    c = _f16_controls(u)
    try:
        c4 = _F4.unpack(_F4.pack(*c))
    except OverflowError as exc:
        raise InvalidInputError(f"F-16 command {c}: too large for float32") from exc
    return _clamp_f16(c4)
