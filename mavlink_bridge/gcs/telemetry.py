"""The vehicle's telemetry: message builders from a ``VehicleSnapshot`` and a scheduler on
simulation time.

Sans-IO: the runtime fills a ``VehicleSnapshot`` every step (``Telemetry.update``), calls
``Telemetry.tick(now_sim, now_wall)`` and sends what it returns. Rates are in SIMULATION time,
so a recording has "duration x rate" samples on the vehicle's own clock however fast lockstep
runs; only HEARTBEAT is also guaranteed at least once per second of WALL time (ground stations
drop a vehicle ~3 s after its last heartbeat, and before the first simulator state there is no
simulation time at all), and is sent at once when the mode, the armed flag or the MAV_STATE
change (so a client sees "armed" right after its arm command is acknowledged, not up to 1 s
later). A stream due several times between two ticks is sent once (no burst):
a stream's effective rate is at most the tick rate.

Units on the wire are MAVLink's (1e7 degrees, mm, cm/s, centidegrees, mV); inside, SI.

Conventions chosen here (the lead and other engineers rely on them):

- Motor outputs. The squared motor voltage u_i in [0, u_max_v2] V^2 (0..100 V^2 for the thesis
  vehicle) goes out twice: SERVO_OUTPUT_RAW servo{i}_raw = 1000 + 1000 u_i / u_max_v2 us
  (= 1000 + 10 u_i for 100 V^2: the PWM range 1000..2000 that ground stations plot), and
  ACTUATOR_OUTPUT_STATUS actuator[i] = u_i in V^2 unscaled (active = 4).
- Altitudes: ``HomePosition.alt_amsl_m`` is used as the altitude above mean sea level and as the
  ellipsoid altitude alike (no geoid model): GPS_RAW_INT.alt_ellipsoid = alt.
- VFR_HUD airspeed = groundspeed = horizontal speed over ground (the autopilot knows no wind);
  throttle = 100 mean(u) / u_max_v2 %.
- EXTENDED_SYS_STATE.vtol_state = MAV_VTOL_STATE_UNDEFINED: MAVLink's value for a vehicle that
  is not a VTOL, and what PX4 sends for a plain multicopter (MAVSDK only reads landed_state).
- SYS_STATUS: the sensors MAVSDK maps to its health flags (3D gyro, accel, mag -> calibration
  ok; GPS present and healthy -> global/local position ok) plus absolute pressure, AHRS,
  the control loops, motor outputs and battery are present, enabled and healthy; the
  MAV_SYS_STATUS_PREARM_CHECK bit is present and enabled, and healthy only while the
  snapshot says ``armable`` (MAVSDK's ``is_armable``). MAV_SYS_STATUS_GEOFENCE is present
  and enabled while a geofence is (``geofence``: shapes or GF_MAX_* limits), and healthy
  unless the vehicle is outside it (``geofence_breached``), as PX4 reports it.
- GPS_RAW_INT: fix 3D, 12 satellites (MAVSDK's fallback position check wants >= 8).
- MISSION_CURRENT seq / total are in the WIRE numbering (what the mission protocol uploaded;
  see docs/mavlink.md §7, Numbering); total = UINT16_MAX when there is no mission (MAVLink).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs import modes
from mavlink_bridge.gcs.modes import FlightMode
from uautopilot.errors import InvalidInputError
from uautopilot.frames import euler_to_quaternion
from uautopilot.geodesy import local_to_geodetic
from uautopilot.mission.model import HomePosition
from uautopilot.validate import finite_array
from uautopilot.vehicles.events import LandedState, MissionState
from uautopilot.vehicles.quadrotor.battery import THESIS_BATTERY
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

UINT16_MAX = 0xFFFF
INT16_MAX = 0x7FFF


# --- the snapshot the runtime fills each step ---------------------------------------------------


def _finite_float64(value, n: int) -> bool:
    return (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.shape == (n,)
        and math.isfinite(sum(value.tolist()))
    )


@dataclass(frozen=True)
class VehicleSnapshot:
    """What telemetry reports, filled by the runtime each step.

    sim_time_s: simulation time since the simulator started, s (time_boot_ms / time_usec).
    state: (12,) quadrotor state [x y z | vx vy vz | roll pitch yaw | p q r], NED world
        frame with its origin at home, FRD body rates, SI units.
    home: the NED origin and reference of relative altitudes.
    armed, mode: the commander's (``Commander.armed``, ``Commander.mode``).
    landed_state: MAV_LANDED_STATE the runtime derives (ON_GROUND, TAKEOFF, IN_AIR, LANDING).
    u_v2: (4,) squared motor voltages sent to the simulator, V^2; u_max_v2 their maximum.
    mission_current, mission_total: current item and item count in the wire numbering;
        mission_state: MissionState.
    failsafe: a failsafe is active (``Commander.failsafe``): MAV_STATE_CRITICAL.
    armable: the pre-arm checks pass now (SYS_STATUS PREARM_CHECK health bit).
    battery_voltage_v, battery_remaining_pct: the pack's (the runtime's simulated battery:
        ``uautopilot.vehicles.quadrotor.battery``); remaining -1 = unknown.
    setpoint: the position setpoint being flown (POSITION_TARGET_LOCAL_NED), or None.
    attitude_target: a callable giving the controller's desired (roll, pitch, yaw, p, q, r) in
        rad and rad/s (ATTITUDE_TARGET), or None; called only when the message is due.
    alpha_deg: angle of attack for a fixed wing (NAMED_VALUE_FLOAT "alpha", degrees: the common
        dialect has no angle-of-attack message), or None.
    geofence, geofence_breached: a geofence is enabled; the vehicle is outside it now.
    """

    sim_time_s: float
    state: np.ndarray
    home: HomePosition
    armed: bool
    mode: FlightMode
    landed_state: LandedState
    u_v2: np.ndarray
    u_max_v2: float = THESIS_QUADROTOR.u_max_v2  # the top of u_v2's range (the vehicle's)
    mission_current: int = 0
    mission_total: int = 0
    mission_state: MissionState = MissionState.NO_MISSION
    failsafe: bool = False
    armable: bool = True
    battery_voltage_v: float = THESIS_BATTERY.ocv_v(1.0)
    battery_remaining_pct: int = 100
    #: pack current (A; -1 unknown), charge used (mAh; -1 unknown), MAV_BATTERY_CHARGE_STATE
    battery_current_a: float = -1.0
    battery_consumed_mah: float = -1.0
    battery_charge_state: int = mavlink.MAV_BATTERY_CHARGE_STATE_OK
    setpoint: PositionSetpointNed | None = None
    attitude_target: Callable[[], tuple[float, ...]] | None = None
    alpha_deg: float | None = None
    geofence: bool = False
    geofence_breached: bool = False

    def __post_init__(self) -> None:
        t = self.sim_time_s
        if not (isinstance(t, int | float) and math.isfinite(t) and t >= 0):
            raise InvalidInputError(f"VehicleSnapshot.sim_time_s = {t!r}; give a time >= 0 s")
        # built every step: finite float64 arrays and enum members are kept as they are
        # without numpy calls (what finite_array and the enums would return for them)
        if not _finite_float64(self.state, 12):
            object.__setattr__(self, "state", finite_array(self.state, "snapshot state", (12,)))
        if not _finite_float64(self.u_v2, 4):
            object.__setattr__(self, "u_v2", finite_array(self.u_v2, "snapshot u_v2", (4,)))
        if not isinstance(self.home, HomePosition):
            raise InvalidInputError("VehicleSnapshot.home: give a mission.model.HomePosition")
        if not isinstance(self.mode, FlightMode):
            raise InvalidInputError("VehicleSnapshot.mode: give a modes.FlightMode")
        if type(self.landed_state) is not LandedState:
            object.__setattr__(self, "landed_state", LandedState(self.landed_state))
        if type(self.mission_state) is not MissionState:
            object.__setattr__(self, "mission_state", MissionState(self.mission_state))
        if not (math.isfinite(self.u_max_v2) and self.u_max_v2 > 0):
            raise InvalidInputError(f"VehicleSnapshot.u_max_v2 = {self.u_max_v2}; give > 0 V^2")
        if not math.isfinite(self.battery_voltage_v) or self.battery_voltage_v < 0:
            raise InvalidInputError(
                f"VehicleSnapshot.battery_voltage_v = {self.battery_voltage_v}; give >= 0 V"
            )
        if not -1 <= int(self.battery_remaining_pct) <= 100:
            raise InvalidInputError(
                f"VehicleSnapshot.battery_remaining_pct = {self.battery_remaining_pct}; "
                "give 0..100 or -1 (unknown)"
            )
        for name in ("mission_current", "mission_total"):
            if not 0 <= int(getattr(self, name)) <= UINT16_MAX - 1:
                raise InvalidInputError(
                    f"VehicleSnapshot.{name} = {getattr(self, name)}; give 0..65534"
                )

    @property
    def time_boot_ms(self) -> int:
        """Simulation time in ms, wrapped to uint32 as the MAVLink field."""
        return round(self.sim_time_s * 1e3) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return round(self.sim_time_s * 1e6)

    def geodetic(self) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) of the vehicle: the inverse of
        ``uautopilot.geodesy.geodetic_to_ned``, computed once per snapshot.

        ``geodesy.local_to_geodetic`` (Newton steps, to 0.1 mm: ~15x cheaper than
        ``geodesy.ned_to_geodetic``, which it falls back to far from home)."""
        cached = self.__dict__.get("_geodetic")
        if cached is None:
            n, e, d = (float(v) for v in self.state[0:3])
            cached = local_to_geodetic(n, e, d, self.home)
            object.__setattr__(self, "_geodetic", cached)
        return cached


@dataclass(frozen=True)
class AutopilotInfo:
    """What AUTOPILOT_VERSION says about this autopilot.

    capabilities: MAV_PROTOCOL_CAPABILITY bits. MISSION_INT is required by MAVSDK (without it it
    refuses mission transfers). PARAM_FLOAT and PARAM_ENCODE_BYTEWISE tell ground stations that
    integer parameters travel byte-wise in PARAM_VALUE.param_value, as PX4 does (the parameter
    service must encode them that way).
    flight_sw_version: PX4 layout (major << 24) | (minor << 16) | (patch << 8) | type, type
    255 = release.
    uid: a 64-bit unique id of the vehicle.
    """

    capabilities: int = (
        mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    )
    flight_sw_version: int = (0 << 24) | (1 << 16) | (0 << 8) | 255  # uautopilot 0.1.0
    uid: int = 0x7561_7574_6F00_0001  # "uauto" + system 1

    def message(self):
        return mavlink.MAVLink_autopilot_version_message(
            capabilities=int(self.capabilities),
            flight_sw_version=int(self.flight_sw_version),
            middleware_sw_version=0,
            os_sw_version=0,
            board_version=0,
            flight_custom_version=[0] * 8,
            middleware_custom_version=[0] * 8,
            os_custom_version=[0] * 8,
            vendor_id=0,
            product_id=0,
            uid=int(self.uid),
        )


# --- small conversions --------------------------------------------------------------------------


def _clip_int(value: float, low: int, high: int) -> int:
    return int(min(high, max(low, round(value))))


def _cdeg_0_35999(angle_rad: float) -> int:
    """An angle as centidegrees 0..35999 (heading convention)."""
    return round(math.degrees(angle_rad) * 100.0) % 36000


def _deg_e7(angle_deg: float) -> int:
    return round(angle_deg * 1e7)


# --- STATUSTEXT --------------------------------------------------------------------------------

STATUSTEXT_CHUNK = 50  # bytes of text per STATUSTEXT
STATUSTEXT_MAX_CHUNKS = 20  # longer texts are cut (with "...")
_chunk_ids = itertools.count(1)


def statustext(severity: int, text: str) -> list:
    """STATUSTEXT message(s) for ``text`` (MAV_SEVERITY ``severity``).

    Up to 50 characters: one message with id 0 (MAVLink: "the only chunk"). Longer: chunks of
    50 with one non-zero id and chunk_seq 0, 1, ...; the last chunk is NUL-terminated (an empty
    chunk is added when the text is a multiple of 50). Non-ASCII characters become "?".
    """
    raw = str(text).encode("ascii", errors="replace")
    limit = STATUSTEXT_CHUNK * STATUSTEXT_MAX_CHUNKS - 1  # room for the final NUL
    if len(raw) > limit:
        raw = raw[: limit - 3] + b"..."
    if len(raw) <= STATUSTEXT_CHUNK:
        return [mavlink.MAVLink_statustext_message(int(severity), raw, 0, 0)]
    text_id = (next(_chunk_ids) - 1) % UINT16_MAX + 1  # 1..65535, never 0
    chunks = [raw[i : i + STATUSTEXT_CHUNK] for i in range(0, len(raw), STATUSTEXT_CHUNK)]
    if len(chunks[-1]) == STATUSTEXT_CHUNK:
        chunks.append(b"")
    return [
        mavlink.MAVLink_statustext_message(int(severity), chunk, text_id, seq)
        for seq, chunk in enumerate(chunks)
    ]


#: the longest SET_MESSAGE_INTERVAL accepted (60 s): a longer one stops the stream in all but
#: name (1e38 us did); -1 is the way to stop it
MAX_INTERVAL_US = 60_000_000

# --- builders ------------------------------------------------------------------------------------

_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
)
_PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK


def attitude(s: VehicleSnapshot):
    x = s.state
    return mavlink.MAVLink_attitude_message(
        s.time_boot_ms,
        float(x[6]),
        float(x[7]),
        float(x[8]),
        float(x[9]),
        float(x[10]),
        float(x[11]),
    )


def attitude_quaternion(s: VehicleSnapshot):
    x = s.state
    q = euler_to_quaternion(float(x[6]), float(x[7]), float(x[8]))
    return mavlink.MAVLink_attitude_quaternion_message(
        s.time_boot_ms, *q, float(x[9]), float(x[10]), float(x[11]), [1.0, 0.0, 0.0, 0.0]
    )


def local_position_ned(s: VehicleSnapshot):
    x = s.state
    return mavlink.MAVLink_local_position_ned_message(s.time_boot_ms, *(float(v) for v in x[0:6]))


def global_position_int(s: VehicleSnapshot):
    """Position from ``geodetic()``, altitudes in mm, velocity NED cm/s, heading."""
    lat, lon, alt = s.geodetic()
    vn, ve, vd = (float(v) for v in s.state[3:6])
    return mavlink.MAVLink_global_position_int_message(
        s.time_boot_ms,
        _deg_e7(lat),
        _deg_e7(lon),
        _clip_int(alt * 1e3, -(2**31), 2**31 - 1),
        _clip_int(-float(s.state[2]) * 1e3, -(2**31), 2**31 - 1),  # above home
        _clip_int(vn * 100, -INT16_MAX, INT16_MAX),
        _clip_int(ve * 100, -INT16_MAX, INT16_MAX),
        _clip_int(vd * 100, -INT16_MAX, INT16_MAX),
        _cdeg_0_35999(float(s.state[8])),
    )


def home_position(s: VehicleSnapshot):
    """Home; its local position is (0, 0, 0): home is the origin of the NED frame."""
    h = s.home
    return mavlink.MAVLink_home_position_message(
        _deg_e7(h.lat_deg),
        _deg_e7(h.lon_deg),
        _clip_int(h.alt_amsl_m * 1e3, -(2**31), 2**31 - 1),
        0.0,
        0.0,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        s.time_usec,
    )


def gps_raw_int(s: VehicleSnapshot):
    lat, lon, alt = s.geodetic()
    vn, ve = float(s.state[3]), float(s.state[4])
    alt_mm = _clip_int(alt * 1e3, -(2**31), 2**31 - 1)
    return mavlink.MAVLink_gps_raw_int_message(
        time_usec=s.time_usec,
        fix_type=mavlink.GPS_FIX_TYPE_3D_FIX,
        lat=_deg_e7(lat),
        lon=_deg_e7(lon),
        alt=alt_mm,
        eph=70,  # HDOP 0.7
        epv=100,  # VDOP 1.0
        vel=_clip_int(math.hypot(vn, ve) * 100, 0, UINT16_MAX - 1),
        cog=_cdeg_0_35999(math.atan2(ve, vn)),
        satellites_visible=12,
        alt_ellipsoid=alt_mm,
        h_acc=300,  # mm
        v_acc=500,
        vel_acc=100,  # mm/s
        hdg_acc=0,
        yaw=0,  # no GPS yaw
    )


def sys_status(s: VehicleSnapshot):
    fence = mavlink.MAV_SYS_STATUS_GEOFENCE if s.geofence else 0
    present = _SENSORS | _PREARM | fence
    health = _SENSORS | (_PREARM if s.armable else 0) | (0 if s.geofence_breached else fence)
    return mavlink.MAVLink_sys_status_message(
        onboard_control_sensors_present=present,
        onboard_control_sensors_enabled=present,
        onboard_control_sensors_health=health,
        load=0,
        voltage_battery=_clip_int(s.battery_voltage_v * 1e3, 0, UINT16_MAX - 1),
        current_battery=_centiamps(s.battery_current_a),
        battery_remaining=int(s.battery_remaining_pct),
        drop_rate_comm=0,
        errors_comm=0,
        errors_count1=0,
        errors_count2=0,
        errors_count3=0,
        errors_count4=0,
    )


def extended_sys_state(s: VehicleSnapshot):
    return mavlink.MAVLink_extended_sys_state_message(
        mavlink.MAV_VTOL_STATE_UNDEFINED, int(s.landed_state)
    )


def battery_status(s: VehicleSnapshot):
    """Total voltage in cell 0 and UINT16_MAX in the others (cells not measured: MAVLink)."""
    return mavlink.MAVLink_battery_status_message(
        id=0,
        battery_function=mavlink.MAV_BATTERY_FUNCTION_ALL,
        type=mavlink.MAV_BATTERY_TYPE_LIPO,
        temperature=INT16_MAX,  # unknown
        voltages=[_clip_int(s.battery_voltage_v * 1e3, 0, UINT16_MAX - 1)] + [UINT16_MAX] * 9,
        current_battery=_centiamps(s.battery_current_a),
        current_consumed=-1 if s.battery_consumed_mah < 0 else round(s.battery_consumed_mah),
        energy_consumed=-1,
        battery_remaining=int(s.battery_remaining_pct),
        time_remaining=0,
        charge_state=int(s.battery_charge_state),
    )


def _centiamps(current_a: float) -> int:
    """MAVLink's current_battery (cA; -1 unknown)."""
    return -1 if current_a < 0 else _clip_int(current_a * 100.0, 0, INT16_MAX)


def vfr_hud(s: VehicleSnapshot):
    alt = s.home.alt_amsl_m - float(s.state[2])  # geodetic()'s altitude, without lat/lon
    speed = math.hypot(float(s.state[3]), float(s.state[4]))
    throttle = 100.0 * float(np.mean(s.u_v2)) / s.u_max_v2
    return mavlink.MAVLink_vfr_hud_message(
        airspeed=speed,
        groundspeed=speed,
        heading=_cdeg_0_35999(float(s.state[8])) // 100,
        throttle=_clip_int(throttle, 0, 100),
        alt=alt,
        climb=-float(s.state[5]),
    )


def servo_output_raw(s: VehicleSnapshot):
    """PWM = 1000 + 1000 u / u_max_v2 us for motors 1..4 (1000 + 10 u for 100 V^2)."""
    pwm = [_clip_int(1000.0 + 1000.0 * float(u) / s.u_max_v2, 1000, 2000) for u in s.u_v2]
    return mavlink.MAVLink_servo_output_raw_message(s.time_usec & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0)


def actuator_output_status(s: VehicleSnapshot):
    """The raw squared voltages u_i (V^2) in actuator[0..3]; 4 active outputs."""
    values = [float(u) for u in s.u_v2] + [0.0] * 28
    return mavlink.MAVLink_actuator_output_status_message(s.time_usec, 4, values)


_TARGET_POSITION_VELOCITY_YAW = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


def position_target_local_ned(s: VehicleSnapshot):
    """What the vehicle is flying to (PX4 streams it too); None while no setpoint is flown."""
    sp = s.setpoint
    if sp is None:
        return None
    p = sp.position_ned
    v = sp.velocity_ned if sp.velocity_ned is not None else (0.0, 0.0, 0.0)
    mask = _TARGET_POSITION_VELOCITY_YAW
    yaw = sp.yaw_rad
    if yaw is None:
        mask |= mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
        yaw = 0.0
    return mavlink.MAVLink_position_target_local_ned_message(
        s.time_boot_ms,
        mavlink.MAV_FRAME_LOCAL_NED,
        mask,
        float(p[0]),
        float(p[1]),
        float(p[2]),
        float(v[0]),
        float(v[1]),
        float(v[2]),
        0.0,
        0.0,
        0.0,
        float(yaw),
        0.0,
    )


def attitude_target(s: VehicleSnapshot):
    """The controller's desired attitude and body rates; None while nothing is being flown."""
    if s.attitude_target is None:
        return None
    roll, pitch, yaw, p, q, r = s.attitude_target()
    return mavlink.MAVLink_attitude_target_message(
        s.time_boot_ms,
        mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE,
        euler_to_quaternion(roll, pitch, yaw),
        float(p),
        float(q),
        float(r),
        0.0,
    )


def named_value_alpha(s: VehicleSnapshot):
    """NAMED_VALUE_FLOAT "alpha" (degrees) for a fixed wing; None for a multicopter."""
    if s.alpha_deg is None:
        return None
    return mavlink.MAVLink_named_value_float_message(s.time_boot_ms, b"alpha", float(s.alpha_deg))


def mission_current(s: VehicleSnapshot):
    total = UINT16_MAX if s.mission_state == MissionState.NO_MISSION else int(s.mission_total)
    return mavlink.MAVLink_mission_current_message(
        seq=int(s.mission_current),
        total=total,
        mission_state=int(s.mission_state),
        mission_mode=1 if s.mode is FlightMode.MISSION else 2,  # 1 in mission mode, 2 suspended
    )


# message id -> builder of that message from a snapshot
BUILDERS: Mapping[int, Callable[[VehicleSnapshot], object]] = {
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: named_value_alpha,
}

# Default rates, Hz of simulation time (close to PX4 SITL's "normal" stream on 14550).
DEFAULT_RATES_HZ: Mapping[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 20.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 2.0,
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 10.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 10.0,
}

# Sent at once when their content changes (besides their periodic rate).
_ON_CHANGE = (
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
)


def _change_key(message_id: int, s: VehicleSnapshot) -> tuple:
    if message_id == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
        return (s.mission_current, s.mission_total, s.mission_state, s.mode is FlightMode.MISSION)
    if message_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
        return (s.home.lat_deg, s.home.lon_deg, s.home.alt_amsl_m)
    return (s.landed_state,)


def _message_name(message_id: int) -> str:
    cls = mavlink.mavlink_map.get(int(message_id))
    return cls.msgname if cls is not None else f"message {int(message_id)}"


class _Stream:
    __slots__ = ("interval_s", "next_due")

    def __init__(self, interval_s: float | None):
        self.interval_s = interval_s  # None: disabled
        self.next_due: float | None = None  # None: due at the next tick


def _interval(rate_hz: float, message_id: int) -> float | None:
    if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz >= 0):
        raise InvalidInputError(
            f"telemetry rate of {_message_name(message_id)} = {rate_hz!r}; give Hz >= 0 "
            "(0 disables the stream)"
        )
    return None if rate_hz == 0 else 1.0 / rate_hz


class Telemetry:
    """Periodic telemetry on simulation time, REQUEST_MESSAGE and SET_MESSAGE_INTERVAL.

    vehicle_type: MAV_TYPE of the HEARTBEAT. rates_hz: overrides of ``DEFAULT_RATES_HZ`` by
    message id (0 disables a stream). info: AUTOPILOT_VERSION content.

    The commander forwards MAV_CMD_REQUEST_MESSAGE / SET_MESSAGE_INTERVAL to
    ``request_message`` / ``set_message_interval`` and acknowledges with their result.
    """

    HANDLES = frozenset({"REQUEST_DATA_STREAM"})
    _EPS_S = 1e-9  # a stream due at t is sent by a tick at t - 1 ns (float sums of intervals)

    def __init__(
        self,
        *,
        vehicle_type: int = mavlink.MAV_TYPE_QUADROTOR,
        rates_hz: Mapping[int, float] | None = None,
        info: AutopilotInfo | None = None,
        heartbeat_wall_period_s: float = 1.0,
    ):
        self.vehicle_type = int(vehicle_type)
        self.info = info if info is not None else AutopilotInfo()
        self.heartbeat_wall_period_s = float(heartbeat_wall_period_s)
        rates = dict(DEFAULT_RATES_HZ)
        for message_id, rate in (rates_hz or {}).items():
            if int(message_id) not in DEFAULT_RATES_HZ:
                raise InvalidInputError(
                    f"telemetry rate for {_message_name(message_id)}: not a streamed message; "
                    f"streamed: {', '.join(_message_name(m) for m in DEFAULT_RATES_HZ)}"
                )
            rates[int(message_id)] = rate
        self._default_interval = {m: _interval(r, m) for m, r in rates.items()}
        self._streams = {m: _Stream(i) for m, i in self._default_interval.items()}
        self._snapshot: VehicleSnapshot | None = None
        self._last_sim: float | None = None
        #: MAV_STATE to report instead of the snapshot's (None: the snapshot's)
        self.system_status: int | None = None
        self._last_heartbeat_wall: float | None = None
        self._heartbeat_key: tuple | None = None
        self._heartbeat_args: tuple | None = None
        self._heartbeat_msg = None
        self._earliest_due: float | None = None  # no stream is due before this sim time
        self._sent_keys: dict[int, tuple] = {}

    # --- inputs ------------------------------------------------------------------------------

    @property
    def snapshot(self) -> VehicleSnapshot | None:
        return self._snapshot

    def update(self, snapshot: VehicleSnapshot) -> None:
        """The vehicle as it is now (call every step, before ``tick``)."""
        if not isinstance(snapshot, VehicleSnapshot):
            raise InvalidInputError("Telemetry.update: give a VehicleSnapshot")
        self._snapshot = snapshot

    def handle(self, msg, peer, now_wall: float) -> list:
        """REQUEST_DATA_STREAM (MAVProxy sends it on connect) is deprecated in MAVLink and
        ignored: rates are set with SET_MESSAGE_INTERVAL."""
        return []

    # --- the schedule ------------------------------------------------------------------------

    def heartbeat(self):
        """The HEARTBEAT of the current snapshot (the same object while it says the same:
        ``tick`` asks for it every step)."""
        s = self._snapshot
        if s is None:
            args = (modes.GROUND_IDLE_MODE, False, modes.mav_state(False, ready=False))
        else:
            args = (s.mode, s.armed, modes.mav_state(s.armed, s.failsafe))
        if self.system_status is not None:  # the runtime's word: simulator stalled or lost
            args = (*args[:2], self.system_status)
        args = (self.vehicle_type, *args)
        if args != self._heartbeat_args:
            self._heartbeat_msg = modes.heartbeat(*args)
            self._heartbeat_args = args
        return self._heartbeat_msg

    def tick(self, now_sim: float | None, now_wall: float) -> list:
        """The messages due now. ``now_sim`` None: no simulation time yet (heartbeat only)."""
        out = []
        hb_id = mavlink.MAVLINK_MSG_ID_HEARTBEAT
        if now_sim is not None and self._last_sim is not None and now_sim < self._last_sim:
            for stream in self._streams.values():  # the simulation restarted
                stream.next_due = None
            self._earliest_due = None
        heartbeat_sent = False
        earliest = self._earliest_due
        if now_sim is not None and (earliest is None or now_sim + self._EPS_S >= earliest):
            self._last_sim = now_sim
            for message_id, stream in self._streams.items():
                if message_id != hb_id and self._snapshot is None:
                    continue
                if not self._due(stream, now_sim):
                    continue
                if message_id == hb_id:
                    heartbeat_sent = True
                else:
                    msg = BUILDERS[message_id](self._snapshot)
                    if msg is not None:  # a stream with nothing to say now (no setpoint)
                        out.append(msg)
                    self._sent_keys[message_id] = _change_key(message_id, self._snapshot)
            self._earliest_due = self._next_due()
        elif now_sim is not None:
            self._last_sim = now_sim  # no stream is due before ``earliest``: none to check
        heartbeat = self.heartbeat()
        key = (heartbeat.base_mode, heartbeat.custom_mode, heartbeat.system_status)
        if (
            heartbeat_sent
            or key != self._heartbeat_key  # mode / armed / state changed: tell at once
            or self._last_heartbeat_wall is None
            or now_wall - self._last_heartbeat_wall >= self.heartbeat_wall_period_s
        ):
            out.insert(0, heartbeat)
            self._last_heartbeat_wall = now_wall
            self._heartbeat_key = key
        if self._snapshot is not None:
            for message_id in _ON_CHANGE:
                if self._streams[message_id].interval_s is None:
                    continue
                key = _change_key(message_id, self._snapshot)
                if self._sent_keys.get(message_id) != key:
                    out.append(BUILDERS[message_id](self._snapshot))
                    self._sent_keys[message_id] = key
        return out

    def _next_due(self) -> float | None:
        """The earliest next_due of the enabled streams (None: one is due at the next tick)."""
        earliest = None
        for stream in self._streams.values():
            if stream.interval_s is None:
                continue
            if stream.next_due is None:
                return None
            if earliest is None or stream.next_due < earliest:
                earliest = stream.next_due
        return earliest

    def _due(self, stream: _Stream, now_sim: float) -> bool:
        if stream.interval_s is None:
            return False
        if stream.next_due is None:
            stream.next_due = now_sim
        if now_sim + self._EPS_S < stream.next_due:
            return False
        stream.next_due += stream.interval_s
        if stream.next_due <= now_sim:  # fell behind (ticks slower than the stream): no burst
            stream.next_due = now_sim + stream.interval_s
        return True

    # --- commands the commander forwards -----------------------------------------------------

    def interval_us(self, message_id: int) -> int:
        """MESSAGE_INTERVAL.interval_us: > 0 the interval, -1 disabled, 0 not available."""
        stream = self._streams.get(int(message_id))
        if stream is None:
            return 0
        if stream.interval_s is None:
            return -1
        return round(stream.interval_s * 1e6)

    def set_message_interval(self, message_id: int, interval_us: float) -> tuple[int, str]:
        """MAV_CMD_SET_MESSAGE_INTERVAL: interval_us > 0 sets it, 0 restores the default,
        -1 disables. Returns (MAV_RESULT, reason for a refusal or "")."""
        message_id = int(message_id)
        name = _message_name(message_id)
        stream = self._streams.get(message_id)
        if stream is None:
            return mavlink.MAV_RESULT_DENIED, f"set interval: {name} is not streamed here"
        if interval_us == -1:
            if message_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
                return mavlink.MAV_RESULT_DENIED, "set interval: HEARTBEAT cannot be disabled"
            stream.interval_s = None
        elif interval_us == 0:
            stream.interval_s = self._default_interval[message_id]
        elif 0 < interval_us <= MAX_INTERVAL_US:
            if message_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT and interval_us > 1e6:
                return (
                    mavlink.MAV_RESULT_DENIED,
                    f"set interval: HEARTBEAT every {interval_us:g} us; at most 1,000,000 "
                    "(ground stations drop a vehicle after ~3 s without one)",
                )
            stream.interval_s = float(interval_us) * 1e-6
        elif interval_us > MAX_INTERVAL_US:
            return (
                mavlink.MAV_RESULT_DENIED,
                f"set interval: param2 = {interval_us:g} us is over {MAX_INTERVAL_US:,} "
                "(60 s); give -1 to stop the stream",
            )
        else:
            return (
                mavlink.MAV_RESULT_DENIED,
                f"set interval: param2 = {interval_us} us; give > 0, 0 (default) or -1 (off)",
            )
        stream.next_due = None  # first message at the next tick, then at the new interval
        self._earliest_due = None
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def request_message(self, message_id: int, param2: float = math.nan) -> tuple[int, list]:
        """MAV_CMD_REQUEST_MESSAGE: (MAV_RESULT, the message(s) to send once, now).

        AUTOPILOT_VERSION and HEARTBEAT are always available; MESSAGE_INTERVAL answers for the
        message id in param2; the snapshot messages need a first snapshot
        (TEMPORARILY_REJECTED before it); anything else is UNSUPPORTED.
        """
        message_id = int(message_id)
        if message_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return mavlink.MAV_RESULT_ACCEPTED, [self.info.message()]
        if message_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return mavlink.MAV_RESULT_ACCEPTED, [self.heartbeat()]
        if message_id == mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            if not (math.isfinite(param2) and param2 == int(param2) and param2 >= 0):
                return mavlink.MAV_RESULT_DENIED, []
            asked = int(param2)
            return mavlink.MAV_RESULT_ACCEPTED, [
                mavlink.MAVLink_message_interval_message(asked, self.interval_us(asked))
            ]
        builder = BUILDERS.get(message_id)
        if builder is None:
            return mavlink.MAV_RESULT_UNSUPPORTED, []
        if self._snapshot is None:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, []
        if message_id in _ON_CHANGE:
            self._sent_keys[message_id] = _change_key(message_id, self._snapshot)
        msg = builder(self._snapshot)
        if msg is None:  # nothing to report now (no setpoint is being flown)
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, []
        return mavlink.MAV_RESULT_ACCEPTED, [msg]
