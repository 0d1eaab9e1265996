"""What the dashboard knows of the vehicle, from its MAVLink messages alone (no rerun here).

``DashboardState.handle(msg, now_wall)`` takes one decoded message and returns what it
changed, in order: a list of ``changes.Change`` records (a new position, attitude, motor
command, home, mission drawing, a line of the event log, ...), which ``sink.DashboardSink``
logs. It is sans-IO: it reads no clock and no socket; ``now_wall`` is the wall clock of a live
link or the .tlog record's timestamp on a replay, and is used for one thing only: noticing link
loss. It works for any MAVLink vehicle (ours, PX4, ArduPilot): it uses the common telemetry
messages and says which it did not get (``missing``).

Its parts, each tracking one thing: ``_Vehicle`` (which system is the vehicle, its type, mode,
arming, failsafe and link), ``_Pose`` (where it is and how it is turned), ``_References``
(home and the references of the local frame; GPS positions without a local one),
``_Motors`` (the motor commands, from whichever message gives them),
``mission.MissionTracker`` (the mission from the protocol), ``_Setpoints``, ``_FlightData``
(VFR_HUD, named values), ``_Text`` (STATUSTEXT, COMMAND_ACK) and ``_Camera`` (where the photos
were taken: CAMERA_IMAGE_CAPTURED, CAMERA_TRIGGER); ``changes.Journal`` collects
what they change, at the vehicle's time, and ``DashboardState`` routes each message to its
part.

Vehicle. The vehicle is ``DashboardOptions.system_id``, or the first system that sends a
HEARTBEAT from an autopilot (not a GCS, not MAV_AUTOPILOT_INVALID) or vehicle telemetry;
other systems' messages are counted and ignored, except mission items addressed to the
vehicle (a ground station's upload). Its mode is named from PX4's custom_mode
(``modes.px4_mode_name``) when the autopilot is PX4, else given as the custom_mode number.
Its body model follows HEARTBEAT.type: a multirotor's arms or a fixed wing's outline.

Time. Every change is at the vehicle's own clock (microseconds since its boot):
``time_boot_ms`` / ``time_usec`` of the message; a message without a time field (HEARTBEAT,
VFR_HUD, STATUSTEXT, MISSION_CURRENT, ...) takes the latest vehicle time seen (0 before the
first). A ``time_usec`` of 0 or one that is a UNIX time (> 1e15 us, 31 years: MAVLink lets a
sender use either) is not a boot time and is treated as "no time field"; SERVO_OUTPUT_RAW's
32-bit ``time_usec`` is unwrapped against the latest vehicle time. The wall clock is only
used for link loss (no HEARTBEAT for ``link_timeout_s`` of vehicle or wall time).

Frames. The world is the vehicle's local NED frame (LOCAL_POSITION_NED: x north, y east,
z down, metres); the body is FRD, so the attitude is the body -> NED rotation
(ATTITUDE_QUATERNION, or ATTITUDE's ZYX Euler angles). Geodetic positions (HOME_POSITION,
GLOBAL_POSITION_INT, mission items) are placed in that frame with pymap3d through
``uautopilot.mission.model.geodetic_to_ned`` from a reference: HOME_POSITION (its geodetic
position is at its local x, y, z), else GPS_GLOBAL_ORIGIN (at 0, 0, 0), else the mission
file's home, else the first GLOBAL_POSITION_INT (at the local position of that moment). A
stream without LOCAL_POSITION_NED gets its positions from GLOBAL_POSITION_INT.

Motors. ACTUATOR_OUTPUT_STATUS.actuator[0..3] (uautopilot sends the raw squared voltages
there); without it (or with values outside 0..u_max), SERVO_OUTPUT_RAW mapped
(pwm - 1000) / 1000 * u_max (uautopilot's 1000 + 10 u us; for another vehicle a percentage of
the PWM range, and a warning says so). Saturated: armed with a motor at a limit
(``DashboardOptions.u_min_v2`` / ``u_max_v2``).

Events. The vehicle found, mode changes, arming, failsafe (MAV_STATE CRITICAL/EMERGENCY),
COMMAND_ACK, mission upload/download, MISSION_CURRENT changes, MISSION_ITEM_REACHED,
STATUSTEXT (chunks joined), link loss and regain, and the dashboard's own notices (``warn``:
what it cannot draw, .tlog damage, what the stream lacks).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mavlink_bridge.dashboard.changes as c
from mavlink_bridge.dashboard.changes import CRITICAL, DEBUG, ERROR, INFO, WARN, Journal, Vec3
from mavlink_bridge.dashboard.fence import FENCE, RALLY, FenceTracker
from mavlink_bridge.dashboard.mission import (
    MissionTracker,
    Reference,
    command_name,
    enum_name,
    items_from_mission,
)
from mavlink_bridge.dashboard.options import DashboardOptions
from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs import modes
from uautopilot.frames import euler_to_quaternion, quaternion_to_euler
from uautopilot.mission.model import HomePosition, Mission

_MULTIROTOR_ARMS = {2: 4, 3: 2, 4: 2, 13: 6, 14: 8, 15: 3}  # MAV_TYPE -> arms
_FIXED_WING_TYPES = frozenset({1, 16, 19, 20, 21, 22, 23, 24, 25})  # fixed wing, VTOLs
_NOT_VEHICLE_TYPES = frozenset({6, 18, 26, 27, 30, 31})  # GCS, onboard ctrl, gimbal, ADSB, ...
# messages only a vehicle sends: the first one locks the vehicle when no HEARTBEAT came first
_VEHICLE_TELEMETRY = frozenset(
    {
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "SERVO_OUTPUT_RAW",
        "ACTUATOR_OUTPUT_STATUS",
        "VFR_HUD",
    }
)
_FAILSAFE_STATES = (mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY)
_ATT_TARGET_IGNORE_RATES = (1, 2, 4)  # ATTITUDE_TARGET type_mask bits
_ATT_TARGET_IGNORE_ATTITUDE = 128
_POS_TARGET_IGNORE_POSITION = 1 | 2 | 4
_STATUSTEXT_CHUNK = 50
_SEVERITY_LEVEL = {
    0: CRITICAL,  # EMERGENCY
    1: CRITICAL,  # ALERT
    2: CRITICAL,
    3: ERROR,
    4: WARN,
    5: INFO,  # NOTICE
    6: INFO,
    7: DEBUG,
}
_ALPHA_NAMES = ("alpha", "aoa", "alpha_deg")
_GPI_WAIT_US = 1_000_000  # GPS positions if no LOCAL_POSITION_NED by then (vehicle time)
_PAIR_US = 150_000  # a GLOBAL_POSITION_INT this close to a LOCAL_POSITION_NED pairs with it
_MOTOR_SERVO_WAIT_US = 2_000_000  # SERVO_OUTPUT_RAW feeds the motors if no ACTUATOR_OUTPUT_STATUS
# by then (vehicle time after the first SERVO_OUTPUT_RAW)


def _text(value) -> str:
    if isinstance(value, bytes | bytearray):
        value = bytes(value).split(b"\0", 1)[0].decode("ascii", errors="replace")
    return str(value).split("\0", 1)[0]


# --- the vehicle: who, what, mode, arming, link -----------------------------------------------


class _Vehicle:
    """Which system is the vehicle (``id``), its type and autopilot, mode, arming, failsafe,
    and whether its HEARTBEATs still come."""

    def __init__(self, journal: Journal, options: DashboardOptions):
        self._j = journal
        self._timeout_s = options.link_timeout_s
        self.id: int | None = options.system_id
        self._component: int | None = None
        self._gcs_systems: set[int] = set()
        self.type: int | None = None
        self.autopilot: int | None = None
        self._mode: str | None = None
        self.armed: bool | None = None
        self._status: int | None = None
        self._last_hb_t_us: int | None = None
        self._last_hb_wall: float | None = None
        self._link_lost = False

    def claim(self, kind: str, msg, src: int) -> bool:
        """True if ``src`` becomes the vehicle (none locked yet and this is vehicle traffic)."""
        if kind == "HEARTBEAT" and (
            msg.type in _NOT_VEHICLE_TYPES or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID
        ):
            if msg.type == mavlink.MAV_TYPE_GCS:
                self._gcs_systems.add(src)
            return False
        if self.id is not None or src in self._gcs_systems:
            return False
        if kind == "HEARTBEAT" or kind in _VEHICLE_TELEMETRY:
            self.id = src
            return True
        return False

    def check_wall(self, now_wall: float) -> None:
        if (
            not self._link_lost
            and self._last_hb_wall is not None
            and now_wall - self._last_hb_wall > self._timeout_s
        ):
            self._lose_link(f"{now_wall - self._last_hb_wall:.1f} s of wall time")

    def check_vehicle_time(self) -> None:
        t_us = self._j.t_us
        if (
            not self._link_lost
            and self._last_hb_t_us is not None
            and t_us is not None
            and t_us - self._last_hb_t_us > self._timeout_s * 1e6
        ):
            self._lose_link(f"{(t_us - self._last_hb_t_us) / 1e6:.1f} s of vehicle time")

    def _lose_link(self, how_long: str) -> None:
        self._link_lost = True
        self._j.event(f"link lost: no HEARTBEAT for {how_long}", ERROR)

    def on_heartbeat(self, msg, now_wall: float) -> None:
        if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID or msg.type in _NOT_VEHICLE_TYPES:
            return  # a camera, gimbal... of the vehicle's system
        comp = msg.get_srcComponent()
        if self._component is None:
            self._component = comp
        elif comp != self._component:
            return
        j = self._j
        self._last_hb_t_us = j.at(None)
        if self._link_lost:
            self._link_lost = False
            gap = (
                ""
                if self._last_hb_wall is None
                else f" after {now_wall - self._last_hb_wall:.1f} s"
            )
            j.event(f"link regained{gap}", INFO)
        self._last_hb_wall = now_wall
        vtype, autopilot = int(msg.type), int(msg.autopilot)
        custom = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        if autopilot == mavlink.MAV_AUTOPILOT_PX4 and custom:
            mode = modes.px4_mode_name(*modes.split_custom_mode(msg.custom_mode))
        else:
            mode = f"custom_mode {int(msg.custom_mode)}"
        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        status = int(msg.system_status)
        if self.type is None:
            j.event(
                f"vehicle: system {self.id}, {enum_name('MAV_TYPE', vtype)}, "
                f"{enum_name('MAV_AUTOPILOT', autopilot)}, mode {mode}, "
                f"{'armed' if armed else 'disarmed'}"
            )
        if vtype != self.type:
            self.type, self.autopilot = vtype, autopilot
            self._new_body(vtype)
        else:
            if mode != self._mode:
                j.event(f"mode {self._mode} -> {mode}")
            if armed != self.armed:
                j.event("armed" if armed else "disarmed", INFO)
        failsafe = status in _FAILSAFE_STATES
        was_failsafe = self._status in _FAILSAFE_STATES
        if failsafe and not was_failsafe:
            j.event(f"failsafe: {enum_name('MAV_STATE', status)}", ERROR)
        elif was_failsafe and not failsafe:
            j.event(f"failsafe cleared: {enum_name('MAV_STATE', status)}")
        self._mode, self.armed, self._status = mode, armed, status

    def _new_body(self, vtype: int) -> None:
        fixed_wing = vtype in _FIXED_WING_TYPES
        arms = 0 if fixed_wing else _MULTIROTOR_ARMS.get(vtype, 0)
        self._j.out.append(c.Body(fixed_wing, arms))
        if not fixed_wing and not arms:
            self._j.warn(
                f"no body model for {enum_name('MAV_TYPE', vtype)}: showing its axes only",
                INFO,
                once_key=f"body {vtype}",
            )

    @property
    def fixed_wing(self) -> bool:
        return self.type in _FIXED_WING_TYPES


# --- where the vehicle is and how it is turned -----------------------------------------------


class _Pose:
    """The vehicle's position (local NED) and attitude (body -> NED): its 3D pose, trajectory and
    attitude plots. With ATTITUDE_QUATERNION in the stream, it sets the pose's rotation and
    ATTITUDE the plots."""

    def __init__(self, journal: Journal, counts: dict[str, int]):
        self._j = journal
        self._counts = counts
        self.position: Vec3 | None = None
        self.local_t_us: int | None = None  # the last LOCAL_POSITION_NED (None: none yet)
        self._xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def _pose(self, t_us: int) -> None:
        if self.position is None:
            return
        self._j.out.append(c.Pose(t_us, self.position, self._xyzw))

    def new_position(self, t_us: int, ned: Vec3) -> None:
        previous = self.position
        self.position = ned
        self._j.out.append(c.Position(t_us, ned, previous))
        self._pose(t_us)

    def _new_attitude(self, t_us: int, xyzw, angles: Vec3, rates: Vec3) -> None:
        """Attitude plots; with ``xyzw`` (body -> NED) also the 3D pose."""
        self._j.out.append(c.Attitude(t_us, angles, rates))
        if xyzw is not None:
            self._xyzw = xyzw
            self._pose(t_us)

    def on_attitude(self, msg, now_wall: float) -> None:
        t = self._j.at_ms(msg.time_boot_ms)
        roll, pitch, yaw = float(msg.roll), float(msg.pitch), float(msg.yaw)
        w, x, y, z = euler_to_quaternion(roll, pitch, yaw)
        rates = (float(msg.rollspeed), float(msg.pitchspeed), float(msg.yawspeed))
        pose = not self._counts.get("ATTITUDE_QUATERNION")
        self._new_attitude(t, (x, y, z, w) if pose else None, (roll, pitch, yaw), rates)

    def on_attitude_quaternion(self, msg, now_wall: float) -> None:
        t = self._j.at_ms(msg.time_boot_ms)
        w, x, y, z = float(msg.q1), float(msg.q2), float(msg.q3), float(msg.q4)
        if (
            not all(math.isfinite(v) for v in (w, x, y, z))
            or (w * w + x * x + y * y + z * z) < 1e-6
        ):
            return
        self._xyzw = (x, y, z, w)
        if self._counts.get("ATTITUDE"):
            self._pose(t)  # ATTITUDE gives the plots
            return
        rates = (float(msg.rollspeed), float(msg.pitchspeed), float(msg.yawspeed))
        self._new_attitude(t, None, quaternion_to_euler(w, x, y, z), rates)
        self._pose(t)

    def on_local_position(self, msg, now_wall: float) -> None:
        t = self._j.at_ms(msg.time_boot_ms)
        self.local_t_us = t
        self.new_position(t, (float(msg.x), float(msg.y), float(msg.z)))


# --- home and the references of the local frame ------------------------------------------------


class _References:
    """Home, GPS_GLOBAL_ORIGIN, the mission file's home and a GLOBAL_POSITION_INT paired with a
    local position: the references that place geodetic points in the local frame
    (``reference()``); and the positions from GPS when the stream has no LOCAL_POSITION_NED.
    ``redraw`` is called when the reference the mission is drawn from may have changed."""

    def __init__(self, journal: Journal, pose: _Pose, mission: Mission | None):
        self._j = journal
        self._pose = pose
        self.redraw: Callable[[], None] = lambda: None
        self._gpi_pending: list[tuple[int, float, float, float]] = []
        self._gpi_frame: Reference | None = None  # the frame of GPS positions (no local one)
        self._home: Reference | None = None
        self._origin: Reference | None = None
        self._gpi_reference: Reference | None = None
        self._mission_home = (
            None
            if mission is None
            else Reference(mission.home, (0.0, 0.0, 0.0), "the mission file's home")
        )

    def reference(self) -> Reference | None:
        return self._home or self._origin or self._mission_home or self._gpi_reference

    @property
    def gps_pending(self) -> bool:
        return bool(self._gpi_pending)

    def on_local_position(self, msg, now_wall: float) -> None:
        self._gpi_pending.clear()  # LOCAL_POSITION_NED gives the position, not GPS
        self._pose.on_local_position(msg, now_wall)

    def on_global_position(self, msg, now_wall: float) -> None:
        t = self._j.at_ms(msg.time_boot_ms)
        lat, lon, alt = msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1e3
        if lat == 0.0 and lon == 0.0:
            return  # no fix
        pose = self._pose
        if pose.local_t_us is not None:
            if (
                self._gpi_reference is None
                and pose.position is not None
                and abs(t - pose.local_t_us) <= _PAIR_US
            ):  # a geodetic point paired with the local position of the same moment
                self._gpi_reference = Reference(
                    HomePosition(lat, lon, alt), pose.position, "GLOBAL_POSITION_INT"
                )
                self.redraw()
            return
        if self._gpi_frame is not None:  # no LOCAL_POSITION_NED in this stream: GPS it is
            pose.new_position(t, self._gpi_frame.to_local(lat, lon, alt))
            return
        self._gpi_pending.append((t, lat, lon, alt))
        if t - self._gpi_pending[0][0] >= _GPI_WAIT_US:
            self.use_gps_positions()

    def use_gps_positions(self) -> None:
        """No LOCAL_POSITION_NED came within _GPI_WAIT_US of the first GLOBAL_POSITION_INT:
        positions from GPS, in a local frame fixed now (home, origin, the mission's home, or
        the first fix at 0, 0, 0)."""
        pending, self._gpi_pending = self._gpi_pending, []
        _, lat, lon, alt = pending[0]
        if self._gpi_reference is None:
            self._gpi_reference = Reference(
                HomePosition(lat, lon, alt), (0.0, 0.0, 0.0), "the first GLOBAL_POSITION_INT"
            )
        ref = self.reference()
        self._gpi_frame = Reference(ref.geodetic, (0.0, 0.0, 0.0), ref.source)
        if self._home is not None:
            self._home = self._local_home(self._home)
            self._j.out.append(c.Home(self._j.now(), self._home.local))
        self.redraw()
        for t, lat, lon, alt in pending:
            self._pose.new_position(t, self._gpi_frame.to_local(lat, lon, alt))

    def _local_home(self, home: Reference) -> Reference:
        """Home in our frame: its own local x, y, z, or placed from GPS without a local frame."""
        if self._gpi_frame is None:
            return home
        g = home.geodetic
        return Reference(
            g, self._gpi_frame.to_local(g.lat_deg, g.lon_deg, g.alt_amsl_m), home.source
        )

    def on_home(self, msg, now_wall: float) -> None:
        t = self._j.at_usec(msg.time_usec)
        home = self._local_home(
            Reference(
                HomePosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3),
                (float(msg.x), float(msg.y), float(msg.z)),
                "HOME_POSITION",
            )
        )
        if self._home is not None and home == self._home:
            return
        self._home = home
        self._j.out.append(c.Home(t, home.local))
        g = home.geodetic
        self._j.event(f"home {g.lat_deg:.7f}, {g.lon_deg:.7f}, {g.alt_amsl_m:.2f} m AMSL")
        self.redraw()

    def on_origin(self, msg, now_wall: float) -> None:
        self._j.at_usec(msg.time_usec)
        self._origin = Reference(
            HomePosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3),
            (0.0, 0.0, 0.0),
            "GPS_GLOBAL_ORIGIN",
        )


# --- the motors -------------------------------------------------------------------------------


class _Motors:
    """The motor commands, from ACTUATOR_OUTPUT_STATUS or else SERVO_OUTPUT_RAW (held back
    for ``_MOTOR_SERVO_WAIT_US`` while an ACTUATOR_OUTPUT_STATUS may still come)."""

    def __init__(self, journal: Journal, options: DashboardOptions, vehicle: _Vehicle):
        self._j = journal
        self._u_min, self._u_max = options.u_min_v2, options.u_max_v2
        self._vehicle = vehicle
        self._source: str | None = None  # "actuator" | "servo"
        self._servo_pending: list[tuple[int, list[float]]] = []
        self._servo_first_us: int | None = None

    @property
    def pending(self) -> bool:
        """SERVO_OUTPUT_RAW samples held back, no source chosen yet."""
        return self._source is None and bool(self._servo_pending)

    def _motors(self, t_us: int, values: list[float]) -> None:
        # saturated: flying (armed, a motor running) with a motor at an end of the range; armed
        # idle on the ground (every motor at u_min: the gate's off) is not, as in the summary
        at_limit = any(v <= self._u_min or v >= self._u_max for v in values)
        running = any(v > self._u_min for v in values)
        saturated = bool(self._vehicle.armed) and running and at_limit
        self._j.out.append(c.Motors(t_us, values, saturated))

    def on_actuator_output(self, msg, now_wall: float) -> None:
        t = self._j.at_usec(msg.time_usec)
        if self._source == "servo" or int(msg.active) < 4:
            return
        values = [float(v) for v in msg.actuator[0:4]]
        if not all(math.isfinite(v) and -1e-9 <= v <= self._u_max + 1e-9 for v in values):
            self._j.warn(
                "ACTUATOR_OUTPUT_STATUS values outside 0..u_max V^2 (not uautopilot's squared "
                "voltages): motors from SERVO_OUTPUT_RAW instead",
                once_key="actuator scale",
            )
            self._source = "servo"
            self._flush_servo_pending()
            return
        self._source = "actuator"
        self._servo_pending.clear()
        self._motors(t, values)

    def on_servo_output(self, msg, now_wall: float) -> None:
        t = self._j.at_usec32(msg.time_usec)
        if self._source == "actuator":
            return
        raw = (msg.servo1_raw, msg.servo2_raw, msg.servo3_raw, msg.servo4_raw)
        u_max = self._u_max
        values = [min(u_max, max(0.0, (int(p) - 1000) / 1000.0 * u_max)) for p in raw]
        if self._source == "servo":
            self._motors(t, values)
            return
        self._servo_pending.append((t, values))
        if self._servo_first_us is None:
            self._servo_first_us = t
        if t - self._servo_first_us >= _MOTOR_SERVO_WAIT_US:
            self.use_servo()

    def use_servo(self) -> None:
        self._source = "servo"
        self._j.warn(
            "motors from SERVO_OUTPUT_RAW (no ACTUATOR_OUTPUT_STATUS): PWM 1000..2000 us mapped "
            f"linearly to 0..{self._u_max:g} (V^2 for uautopilot; for another vehicle "
            "a percentage of its PWM range)",
            INFO,
            once_key="servo motors",
        )
        self._flush_servo_pending()

    def _flush_servo_pending(self) -> None:
        pending, self._servo_pending = self._servo_pending, []
        for t, values in pending:
            self._motors(t, values)


# --- setpoints, flight data, the vehicle's text ----------------------------------------------


class _Setpoints:
    """What the vehicle is asked to do: POSITION_TARGET_LOCAL_NED (drawn in MAV_FRAME_LOCAL_NED
    only) and ATTITUDE_TARGET (the parts its type_mask gives)."""

    def __init__(self, journal: Journal):
        self._j = journal

    def on_position_target(self, msg, now_wall: float) -> None:
        t = self._j.at_ms(msg.time_boot_ms)
        if msg.type_mask & _POS_TARGET_IGNORE_POSITION:
            return
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            self._j.warn(
                f"POSITION_TARGET_LOCAL_NED in {enum_name('MAV_FRAME', msg.coordinate_frame)}: "
                "only MAV_FRAME_LOCAL_NED setpoints are drawn",
                once_key="setpoint frame",
            )
            return
        self._j.out.append(c.Setpoint(t, (float(msg.x), float(msg.y), float(msg.z))))

    def on_attitude_target(self, msg, now_wall: float) -> None:
        t = self._j.at_ms(msg.time_boot_ms)
        mask = int(msg.type_mask)
        angles = None
        if not mask & _ATT_TARGET_IGNORE_ATTITUDE:
            w, x, y, z = (float(v) for v in msg.q)
            if all(math.isfinite(v) for v in (w, x, y, z)) and w * w + x * x + y * y + z * z > 1e-6:
                angles = quaternion_to_euler(w, x, y, z)
        rates = tuple(
            rate if not mask & bit and math.isfinite(rate) else None
            for bit, rate in zip(
                _ATT_TARGET_IGNORE_RATES,
                (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate),
                strict=True,
            )
        )
        self._j.out.append(c.AttitudeTarget(t, angles, rates))


class _FlightData:
    """VFR_HUD, and NAMED_VALUE_FLOAT: any name; "alpha" / "AOA" (degrees) is the angle of
    attack (``alpha_seen``): the common dialect has no AoA message (AOA_SSA is ArduPilot's)."""

    def __init__(self, journal: Journal):
        self._j = journal
        self.alpha_seen = False

    def on_vfr_hud(self, msg, now_wall: float) -> None:
        t = self._j.at(None)
        self._j.out.append(
            c.Hud(
                t,
                float(msg.airspeed),
                float(msg.groundspeed),
                float(msg.alt),
                float(msg.climb),
                float(msg.throttle),
            )
        )

    def on_battery_status(self, msg, now_wall: float) -> None:
        """The pack's remaining charge (%), voltage (V) and current (A) as named values
        (plotted beside the F-16's fuel); unknown fields (-1, UINT16_MAX) are left out."""
        t = self._j.at(None)
        out = self._j.out
        if msg.battery_remaining >= 0:
            out.append(c.NamedValue(t, "battery_pct", float(msg.battery_remaining), False))
        if msg.voltages[0] != 0xFFFF:
            out.append(c.NamedValue(t, "battery_v", msg.voltages[0] / 1000.0, False))
        if msg.current_battery >= 0:
            out.append(c.NamedValue(t, "battery_a", msg.current_battery / 100.0, False))

    def on_named_value_float(self, msg, now_wall: float) -> None:
        t = self._j.at_ms(msg.time_boot_ms)
        name = _text(msg.name).strip()
        value = float(msg.value)
        if not name or not math.isfinite(value):
            return
        alpha = name.lower() in _ALPHA_NAMES
        self.alpha_seen = self.alpha_seen or alpha
        self._j.out.append(c.NamedValue(t, name, value, alpha))


class _Text:
    """What the vehicle says: STATUSTEXT (the chunks of a long text joined; ``finish`` logs
    the incomplete ones) and COMMAND_ACK."""

    def __init__(self, journal: Journal):
        self._j = journal
        self._chunks: dict[int, list[str]] = {}

    def on_statustext(self, msg, now_wall: float) -> None:
        j = self._j
        j.at(None)
        text = _text(msg.text)
        level = _SEVERITY_LEVEL.get(int(msg.severity), INFO)
        text_id = int(getattr(msg, "id", 0))
        if text_id == 0:
            j.event(text, level)
            return
        chunks = self._chunks.setdefault(text_id, [])
        chunks.append(text)
        if len(text) < _STATUSTEXT_CHUNK:
            j.event("".join(chunks), level)
            del self._chunks[text_id]

    def on_command_ack(self, msg, now_wall: float) -> None:
        self._j.at(None)
        result = int(msg.result)
        level = INFO if result == mavlink.MAV_RESULT_ACCEPTED else WARN
        if result == mavlink.MAV_RESULT_IN_PROGRESS:
            return
        self._j.event(
            f"command {command_name(msg.command)}: {enum_name('MAV_RESULT', result)[11:]}",
            level,
        )

    def finish(self) -> None:
        for chunks in self._chunks.values():
            if chunks:
                self._j.event("STATUSTEXT (incomplete): " + "".join(chunks), INFO)
        self._chunks.clear()


# --- the camera ------------------------------------------------------------------------------


class _Camera:
    """Where the photos were taken: CAMERA_IMAGE_CAPTURED's position (placed in the local frame
    from ``reference()``), or a CAMERA_TRIGGER's at the vehicle's latest position. Keyed by
    the photo's number (image_index, the trigger's seq: PX4 gives a capture its trigger's seq),
    so a trigger and its capture are one photo, drawn where the capture says."""

    def __init__(self, journal: Journal, pose: _Pose, reference: Callable[[], Reference | None]):
        self._j = journal
        self._pose = pose
        self._reference = reference
        self._photos: dict[int, Vec3] = {}

    def on_image_captured(self, msg, now_wall: float) -> None:
        t = self._j.at_ms(msg.time_boot_ms)
        ref = self._reference()
        if ref is None:
            self._j.warn(
                "CAMERA_IMAGE_CAPTURED without a home or origin: its photos are not drawn",
                INFO,
                once_key="photo reference",
            )
            return
        self._add(
            t, int(msg.image_index), ref.to_local(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1e3)
        )

    def on_trigger(self, msg, now_wall: float) -> None:
        t = self._j.at_usec(msg.time_usec)
        seq = int(msg.seq)
        if seq not in self._photos and self._pose.position is not None:
            self._add(t, seq, self._pose.position)

    def _add(self, t: int, index: int, point: Vec3) -> None:
        self._photos[index] = tuple(float(v) for v in point)
        ordered = sorted(self._photos)
        self._j.out.append(
            c.Photos(t, [self._photos[k] for k in ordered], [f"photo {k}" for k in ordered])
        )


# --- the state ---------------------------------------------------------------------------------


class DashboardState:
    """The vehicle as its MAVLink messages tell it. ``handle`` and ``check_link`` return the
    changes they made (in order), ``warn`` a notice's, ``finish`` the last ones (pending
    STATUSTEXT chunks, motor and GPS samples held back, the event of what the stream lacks).
    Read the rest as attributes: ``vehicle_id``, ``counts``, ``others``, ``journal``
    (warnings, events, time span), ``missing()``."""

    def __init__(self, options: DashboardOptions | None = None):
        self.options = options if options is not None else DashboardOptions()
        mission = self.options.mission
        self.journal = j = Journal()
        self.counts: dict[str, int] = {}
        self.others: set[int] = set()
        self.vehicle = v = _Vehicle(j, self.options)
        self.pose = p = _Pose(j, self.counts)
        self.references = r = _References(j, p, mission)
        self.mission = m = MissionTracker(
            j, r.reference, None if mission is None else items_from_mission(mission)
        )
        self.fence = fe = FenceTracker(
            j,
            r.reference,
            None if mission is None else mission.fence,
            () if mission is None else mission.rally_points,
        )
        r.redraw = lambda: (m.draw(), fe.draw())
        self.motors = mo = _Motors(j, self.options, v)
        self.setpoints = sp = _Setpoints(j)
        self.flight = fl = _FlightData(j)
        self.text = tx = _Text(j)
        self.camera = cam = _Camera(j, p, r.reference)
        self._handlers: dict[str, Callable] = {
            "HEARTBEAT": v.on_heartbeat,
            "ATTITUDE": p.on_attitude,
            "ATTITUDE_QUATERNION": p.on_attitude_quaternion,
            "LOCAL_POSITION_NED": r.on_local_position,
            "GLOBAL_POSITION_INT": r.on_global_position,
            "HOME_POSITION": r.on_home,
            "GPS_GLOBAL_ORIGIN": r.on_origin,
            "POSITION_TARGET_LOCAL_NED": sp.on_position_target,
            "ATTITUDE_TARGET": sp.on_attitude_target,
            "ACTUATOR_OUTPUT_STATUS": mo.on_actuator_output,
            "SERVO_OUTPUT_RAW": mo.on_servo_output,
            "VFR_HUD": fl.on_vfr_hud,
            "NAMED_VALUE_FLOAT": fl.on_named_value_float,
            "BATTERY_STATUS": fl.on_battery_status,
            "MISSION_CURRENT": m.on_current,
            "MISSION_ITEM_REACHED": m.on_reached,
            "STATUSTEXT": tx.on_statustext,
            "COMMAND_ACK": tx.on_command_ack,
            "CAMERA_IMAGE_CAPTURED": cam.on_image_captured,
            "CAMERA_TRIGGER": cam.on_trigger,
        }

    @property
    def vehicle_id(self) -> int | None:
        return self.vehicle.id

    def vehicle_type_name(self) -> str | None:
        vtype = self.vehicle.type
        return None if vtype is None else enum_name("MAV_TYPE", vtype)

    def autopilot_name(self) -> str | None:
        autopilot = self.vehicle.autopilot
        return None if autopilot is None else enum_name("MAV_AUTOPILOT", autopilot)

    def handle(self, msg, now_wall: float) -> list[c.Change]:
        """One decoded MAVLink message; ``now_wall``: wall time (live) or the .tlog stamp, s."""
        kind = msg.get_type()
        src = msg.get_srcSystem()
        if kind == "MISSION_ITEM_INT" or kind == "MISSION_COUNT":
            self._route_mission(kind, msg, src)
        elif src == self.vehicle.id or self.vehicle.claim(kind, msg, src):
            self.counts[kind] = self.counts.get(kind, 0) + 1
            handler = self._handlers.get(kind)
            if handler is not None:
                handler(msg, now_wall)
            self.vehicle.check_vehicle_time()
        else:
            self.others.add(src)
        return self.journal.take()

    def _route_mission(self, kind: str, msg, src: int) -> None:
        """Mission, fence and rally items from the vehicle (a download) or to it (an upload)."""
        mission_type = int(getattr(msg, "mission_type", 0))
        if mission_type not in (0, FENCE, RALLY):
            return
        vehicle = self.vehicle.id
        to_vehicle = vehicle is not None and msg.target_system == vehicle
        from_vehicle = vehicle is not None and src == vehicle
        if not (to_vehicle or from_vehicle):
            self.others.add(src)
            return
        self.counts[kind] = self.counts.get(kind, 0) + 1
        tracker = self.mission if mission_type == 0 else self.fence
        tracker.on_transfer(kind, msg, from_vehicle)

    def check_link(self, now_wall: float) -> list[c.Change]:
        """Link loss on wall time: no vehicle HEARTBEAT for ``link_timeout_s``."""
        self.vehicle.check_wall(now_wall)
        return self.journal.take()

    def warn(self, text: str, level: str = WARN) -> list[c.Change]:
        """A notice of the dashboard's own: an event, listed in the warnings."""
        self.journal.warn(text, level)
        return self.journal.take()

    def finish(self) -> list[c.Change]:
        """What was held back, and the event that says what the stream lacks."""
        self.text.finish()
        if self.motors.pending:
            self.motors.use_servo()
        if self.references.gps_pending:
            self.references.use_gps_positions()
        missing = self.missing()
        if missing:
            text = "this stream lacks: " + "; ".join(f"{m.what} (needs {m.needs})" for m in missing)
            self.journal.event(text, WARN)
        return self.journal.take()

    def missing(self) -> list[c.Lack]:
        """What the stream did not carry so far."""
        n = self.counts
        lacks = [
            (not n.get("HEARTBEAT"), c.NO_HEARTBEAT),
            (not (n.get("LOCAL_POSITION_NED") or n.get("GLOBAL_POSITION_INT")), c.NO_POSITION),
            (not (n.get("ATTITUDE") or n.get("ATTITUDE_QUATERNION")), c.NO_ATTITUDE),
            (not n.get("HOME_POSITION"), c.NO_HOME),
            (self.mission.items is None, c.NO_MISSION),
            (not n.get("MISSION_CURRENT"), c.NO_PROGRESS),
            (not n.get("POSITION_TARGET_LOCAL_NED"), c.NO_SETPOINT),
            (not n.get("ATTITUDE_TARGET"), c.NO_TARGET),
            (not (n.get("ACTUATOR_OUTPUT_STATUS") or n.get("SERVO_OUTPUT_RAW")), c.NO_MOTORS),
            (not n.get("VFR_HUD"), c.NO_HUD),
            (self.vehicle.fixed_wing and not self.flight.alpha_seen, c.NO_ALPHA),
        ]
        return [lack for lacking, lack in lacks if lacking]
