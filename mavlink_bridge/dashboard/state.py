"""MAVLink -> rerun dashboard: a flight seen in a 3D view, plots and an event log.

``Dashboard`` consumes decoded MAVLink messages, from a live ``Link`` (``run_live``) or a .tlog
(``replay_tlog``), and logs them to the ``rerun.RecordingStream`` it is given (no global
recording). It is sans-IO: ``handle(msg, now_wall)`` and ``flush()`` read no clock and no
socket; ``now_wall`` is the wall clock of a live link or the .tlog record's timestamp on a
replay, and is used for one thing only: noticing link loss. It works for any MAVLink vehicle
(ours, PX4, ArduPilot): it uses the common telemetry messages and says which it did not get.

Timeline. Everything is logged on one timeline, ``vehicle_time`` (a duration), the vehicle's
own clock: ``time_boot_ms`` / ``time_usec`` of the message; a message without a time field
(HEARTBEAT, VFR_HUD, STATUSTEXT, MISSION_CURRENT, ...) takes the latest vehicle time seen
(0 before the first). A ``time_usec`` of 0 or one that is a UNIX time (> 1e15 us, 31 years:
MAVLink lets a sender use either) is not a boot time and is treated as "no time field";
SERVO_OUTPUT_RAW's 32-bit ``time_usec`` is unwrapped against the latest vehicle time. The
wall clock is never logged (rerun's automatic ``log_time`` timeline is switched off by
``new_recording``).

Frames. The world is the vehicle's local NED frame (LOCAL_POSITION_NED: x north, y east,
z down, metres). ``world`` carries ``rr.ViewCoordinates.FRD`` (x forward = north, y right =
east, z down), logged once as static: a right-handed frame whose up is -z, so the 3D view
shows altitude up. (rerun's ``RIGHT_HAND_Z_DOWN`` is RBD, x right / y back: the same up
axis but a viewer eye that takes east for "back"; FRD names NED as it is.) The body is FRD
too, so the vehicle's transform is the body -> NED rotation (ATTITUDE_QUATERNION, or
ATTITUDE's ZYX Euler angles) and its NED position. Geodetic positions (HOME_POSITION,
GLOBAL_POSITION_INT, mission items) are placed in that frame with pymap3d through
``uautopilot.mission.model.geodetic_to_ned`` from a reference: HOME_POSITION (its geodetic
position is at its local x, y, z), else GPS_GLOBAL_ORIGIN (at 0, 0, 0), else the mission
file's home, else the first GLOBAL_POSITION_INT (at the local position of that moment).

Entity paths (``vehicle_time`` timeline unless static):

=================================  ==========================================================
``world``                          ViewCoordinates FRD (static)
``world/vehicle``                  Transform3D: NED position + body->NED quaternion; axes
``world/vehicle/body``             LineStrips3D body model (static): a plus quadrotor's arms
                                   (motor 1 left, 2 front, 3 right, 4 back, as the allocation
                                   matrix of thesis eqs. 5.14-5.15 implies; front arm red) or
                                   an aircraft outline (F-16 size) for a fixed wing / VTOL,
                                   chosen by HEARTBEAT.type; a hexa/octo has 6/8 arms
``world/vehicle/rotors``           LineStrips3D rotor discs (static, multirotors)
``world/trajectory``               LineStrips3D, one segment per position sample (the view
                                   shows all segments up to the time cursor)
``world/home``                     Points3D: HOME_POSITION's local x, y, z
``world/setpoint``                 Points3D: POSITION_TARGET_LOCAL_NED (when sent)
``world/mission/waypoints``        Points3D labelled "seq COMMAND" (wire numbering)
``world/mission/legs``             LineStrips3D home -> items in order (RTL -> home)
``world/mission/current``          Points3D: the MISSION_CURRENT item
``plots/position/{north,east,down}/actual``     LOCAL_POSITION_NED, m
``plots/position/{north,east,down}/setpoint``   POSITION_TARGET_LOCAL_NED, m
``plots/attitude/{roll,pitch,yaw}_deg/actual``  ATTITUDE, degrees (yaw wrapped to +-180)
``plots/attitude/{roll,pitch,yaw}_deg/desired`` ATTITUDE_TARGET quaternion, degrees
``plots/rates/{p,q,r}_deg_s/actual``            ATTITUDE body rates, deg/s
``plots/rates/{p,q,r}_deg_s/desired``           ATTITUDE_TARGET body rates, deg/s
``plots/motors/m1`` .. ``m4``      motor commands, V^2: ACTUATOR_OUTPUT_STATUS.actuator[0..3]
                                   (uautopilot sends the raw squared voltages there); without
                                   it, SERVO_OUTPUT_RAW mapped (pwm - 1000) / 1000 * u_max
                                   (uautopilot's 1000 + 10 u us; for another vehicle this is
                                   a percentage of the PWM range, and a warning says so)
``plots/motors/limit_min``, ``limit_max``  the 0 and u_max (100) V^2 limits
``plots/motors/saturated``         1 while armed with a motor at a limit, else 0
``plots/flight/airspeed``, ``groundspeed`` (m/s), ``altitude_amsl`` (m), ``climb`` (m/s),
``throttle_pct``                   VFR_HUD
``plots/flight/alpha_deg``         angle of attack: NAMED_VALUE_FLOAT "alpha" or "AOA", in
                                   degrees (the common dialect has no AoA message)
``plots/named/<name>``             every NAMED_VALUE_FLOAT
``events``                         TextLog: vehicle found, mode changes, arming, failsafe
                                   (MAV_STATE CRITICAL/EMERGENCY), COMMAND_ACK, mission
                                   upload/download, MISSION_CURRENT changes,
                                   MISSION_ITEM_REACHED, STATUSTEXT (chunks joined), link loss
                                   (no HEARTBEAT for ``link_timeout_s`` of vehicle or wall
                                   time) and regain, and the dashboard's own notices: .tlog
                                   damage (with its byte offset), what the stream lacks
=================================  ==========================================================

The layout is built in code (``blueprint``): the 3D view and the event log on the left, tabs
of plots on the right (position, attitude, rates, motors, flight), on the ``vehicle_time``
timeline; a fixed-wing vehicle gets its aircraft outline and the flight tab in front.

Vehicle. The vehicle is ``DashboardOptions.system_id``, or the first system that sends a
HEARTBEAT from an autopilot (not a GCS, not MAV_AUTOPILOT_INVALID) or vehicle telemetry;
other systems' messages are counted and ignored, except mission items addressed to the
vehicle (a ground station's upload). Its mode is named from PX4's custom_mode
(``modes.px4_mode_name``) when the autopilot is PX4, else given as the custom_mode number.

``finish()`` flushes and returns a ``DashboardReport``: which messages came, which entity
paths got data, what is missing and which message would give it (also logged to ``events``).

Controller internals are not on the MAVLink stream: ``ControllerLog`` logs the cascade's
``CascadeStep`` (``QuadrotorCascade.last``) under ``controller/...`` for a runtime or an
in-process flight that owns the controller (see its docstring for the paths).

Reading back: ``read_recording(path)`` uses rerun's own reader (``rerun.chunk.RrdReader``;
rerun 0.41 has no ``rerun.dataframe``) and returns each entity's rows on ``vehicle_time``.
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mavlink_bridge.gcs import modes
from mavlink_bridge.gcs.telemetry import euler_to_quaternion
from mavlink_bridge.link import Link, mavlink
from mavlink_bridge.tlog import TlogDamage, TlogReader
from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import HomePosition, Mission, geodetic_to_ned

__all__ = [
    "TIMELINE",
    "ControllerLog",
    "Dashboard",
    "DashboardOptions",
    "DashboardReport",
    "EntityData",
    "MissingData",
    "blueprint",
    "new_recording",
    "read_recording",
    "replay_tlog",
    "run_live",
]

TIMELINE = "vehicle_time"

# --- entity paths ---------------------------------------------------------------------------
WORLD = "world"
VEHICLE = "world/vehicle"
BODY = "world/vehicle/body"
ROTORS = "world/vehicle/rotors"
TRAJECTORY = "world/trajectory"
HOME = "world/home"
SETPOINT = "world/setpoint"
WAYPOINTS = "world/mission/waypoints"
LEGS = "world/mission/legs"
CURRENT_ITEM = "world/mission/current"
EVENTS = "events"
AXES = ("north", "east", "down")
ANGLES = ("roll_deg", "pitch_deg", "yaw_deg")
RATES = ("p_deg_s", "q_deg_s", "r_deg_s")
MOTORS = tuple(f"plots/motors/m{i}" for i in range(1, 5))
LIMIT_MIN = "plots/motors/limit_min"
LIMIT_MAX = "plots/motors/limit_max"
SATURATED = "plots/motors/saturated"
FLIGHT = "plots/flight"
ALPHA = "plots/flight/alpha_deg"
NAMED = "plots/named"


def position_path(axis: str, kind: str = "actual") -> str:
    return f"plots/position/{axis}/{kind}"


def attitude_path(angle: str, kind: str = "actual") -> str:
    return f"plots/attitude/{angle}/{kind}"


def rate_path(rate: str, kind: str = "actual") -> str:
    return f"plots/rates/{rate}/{kind}"


# --- constants --------------------------------------------------------------------------------
_UNIX_TIME_US = 10**15  # a time_usec above this is a UNIX time (> 31 years), not a boot time
_U32 = 1 << 32
_INT32_MAX = 0x7FFFFFFF
_GLOBAL_AMSL_FRAMES = frozenset({0, 5})  # MAV_FRAME_GLOBAL, GLOBAL_INT
_GLOBAL_TERRAIN_FRAMES = frozenset({10, 11})  # GLOBAL_TERRAIN_ALT(_INT)
_LOCAL_NED_FRAME = 1
# MAV_CMD NAV commands with a position (x, y, z) that the legs go through.
_POSITION_COMMANDS = frozenset({16, 17, 18, 19, 21, 22, 31, 82, 84, 85})
_RTL = 20
_LAND_COMMANDS = frozenset({21, 85})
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
_ATT_TARGET_IGNORE_RATES = (1, 2, 4)  # ATTITUDE_TARGET type_mask bits
_ATT_TARGET_IGNORE_ATTITUDE = 128
_POS_TARGET_IGNORE_POSITION = 1 | 2 | 4
_STATUSTEXT_CHUNK = 50
_SEVERITY_LEVEL = {
    0: rr.TextLogLevel.CRITICAL,  # EMERGENCY
    1: rr.TextLogLevel.CRITICAL,  # ALERT
    2: rr.TextLogLevel.CRITICAL,
    3: rr.TextLogLevel.ERROR,
    4: rr.TextLogLevel.WARN,
    5: rr.TextLogLevel.INFO,  # NOTICE
    6: rr.TextLogLevel.INFO,
    7: rr.TextLogLevel.DEBUG,
}
_KINDS = ("actual", "desired", "setpoint")
_KIND_COLORS = {"actual": [70, 140, 255], "desired": [255, 150, 40], "setpoint": [255, 150, 40]}
_ALPHA_NAMES = ("alpha", "aoa", "alpha_deg")
_GPI_WAIT_US = 1_000_000  # GPS positions if no LOCAL_POSITION_NED by then (vehicle time)
_PAIR_US = 150_000  # a GLOBAL_POSITION_INT this close to a LOCAL_POSITION_NED pairs with it
_MOTOR_SERVO_WAIT_US = 2_000_000  # SERVO_OUTPUT_RAW feeds the motors if no ACTUATOR_OUTPUT_STATUS
# by then (vehicle time after the first SERVO_OUTPUT_RAW)


def _enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums.get(enum, {}).get(int(value))
    return entry.name if entry is not None else f"{enum} {int(value)}"


def _command_name(command: int) -> str:
    name = _enum_name("MAV_CMD", command)
    for prefix in ("MAV_CMD_NAV_", "MAV_CMD_DO_", "MAV_CMD_"):
        if name.startswith(prefix):
            return name[len(prefix) :]
    return name


def _wrap_deg(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


def _quaternion_to_euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw), rad, of a body -> NED quaternion."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def _text(value) -> str:
    if isinstance(value, bytes | bytearray):
        value = bytes(value).split(b"\0", 1)[0].decode("ascii", errors="replace")
    return str(value).split("\0", 1)[0]


# --- options, report --------------------------------------------------------------------------


@dataclass(frozen=True)
class DashboardOptions:
    """How the dashboard reads the stream.

    system_id: the vehicle's MAVLink system id (None: the first autopilot seen).
    mission: a planned mission to draw (e.g. ``mission_files.load_mission``); items are
        numbered as a PX4-style upload puts them on the wire (file seq 1 -> wire seq 0), like
        MISSION_CURRENT. A mission seen on the link replaces it.
    link_timeout_s: no HEARTBEAT for this long (vehicle or wall time) is a link loss, s.
    u_max_v2: the motors' upper limit, V^2 (100 for the thesis vehicle).
    model_scale: size factor of the body model (1 = true size: 0.25 m arms).
    flush_rows: rows buffered per entity before they are sent as columns.
    controller_tab: add the controller-internals tab to the layout (a ``ControllerLog``
        logs into the same recording).
    """

    system_id: int | None = None
    mission: Mission | None = None
    link_timeout_s: float = 3.0
    u_max_v2: float = 100.0
    model_scale: float = 1.0
    flush_rows: int = 4096
    controller_tab: bool = False

    def __post_init__(self) -> None:
        if self.system_id is not None and not (
            isinstance(self.system_id, int) and 1 <= self.system_id <= 255
        ):
            raise InvalidInputError(
                f"DashboardOptions.system_id = {self.system_id!r}; give 1..255 or None"
            )
        if self.mission is not None and not isinstance(self.mission, Mission):
            raise InvalidInputError("DashboardOptions.mission: give a mission.model.Mission")
        for name in ("link_timeout_s", "u_max_v2", "model_scale"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InvalidInputError(f"DashboardOptions.{name} = {value!r}; give a number > 0")
        if not (isinstance(self.flush_rows, int) and self.flush_rows >= 1):
            raise InvalidInputError(
                f"DashboardOptions.flush_rows = {self.flush_rows!r}; give an integer >= 1"
            )


@dataclass(frozen=True)
class MissingData:
    """Something the dashboard shows but this stream did not carry."""

    what: str  # "setpoint"
    entities: tuple[str, ...]  # the entity paths that stay empty
    needs: str  # the message(s) that would give it


@dataclass(frozen=True)
class DashboardReport:
    """What a dashboard run saw and logged.

    messages: (message type, count) of the vehicle's messages, sorted by type.
    entities: entity paths that got data (besides ``events``), sorted.
    other_systems: system ids seen besides the vehicle (ground stations included).
    first_time_s / last_time_s: the vehicle time span, s (None without any time field).
    """

    vehicle_system_id: int | None
    vehicle_type: str | None
    autopilot: str | None
    messages: tuple[tuple[str, int], ...]
    entities: tuple[str, ...]
    missing: tuple[MissingData, ...]
    warnings: tuple[str, ...]
    damage: tuple[TlogDamage, ...]
    other_systems: tuple[int, ...]
    first_time_s: float | None
    last_time_s: float | None
    events: int

    def count(self, message_type: str) -> int:
        return dict(self.messages).get(message_type, 0)

    def lacks(self, what: str) -> bool:
        return any(m.what == what for m in self.missing)


# --- the recording and the layout -------------------------------------------------------------


def new_recording(
    application_id: str = "uautopilot_dashboard", recording_id: str | None = None
) -> rr.RecordingStream:
    """A RecordingStream for the dashboard: its own (not rerun's global one), no wall-clock
    ``log_time`` timeline, no automatic properties (``replay_tlog`` / ``run_live`` set the
    start time and name). Attach a sink (``save``, ``connect_grpc``, ``serve_grpc``)."""
    rec = rr.RecordingStream(
        application_id,
        recording_id=recording_id if recording_id is not None else uuid.uuid4().hex,
        send_properties=False,
    )
    rec.set_log_time_enabled(False)
    return rec


def _series_view(origin: str, name: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(origin=origin, name=name)


def blueprint(fixed_wing: bool = False, controller: bool = False) -> rrb.Blueprint:
    """The dashboard layout: 3D view + event log | tabs of plots, on ``vehicle_time``; with
    ``controller`` a tab of the cascade's internals (``ControllerLog``)."""
    trail = rrb.VisibleTimeRanges(
        rrb.VisibleTimeRange(
            TIMELINE,
            start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        )
    )
    view_3d = rrb.Spatial3DView(
        origin=WORLD,
        name="3D (NED, up is up)",
        overrides={TRAJECTORY: trail},
    )
    tabs = [
        rrb.Vertical(
            *(_series_view(f"plots/position/{a}", f"{a} (m)") for a in AXES), name="position"
        ),
        rrb.Vertical(
            *(_series_view(f"plots/attitude/{a}", a.replace("_deg", " (deg)")) for a in ANGLES),
            name="attitude",
        ),
        rrb.Vertical(
            *(_series_view(f"plots/rates/{r}", r.replace("_deg_s", " (deg/s)")) for r in RATES),
            name="rates",
        ),
        rrb.Vertical(
            rrb.TimeSeriesView(
                origin="plots/motors",
                contents=["$origin/m*", f"/{LIMIT_MIN}", f"/{LIMIT_MAX}"],
                name="motors (V^2)",
            ),
            rrb.TimeSeriesView(origin=SATURATED, name="saturated (1 = a motor at a limit)"),
            row_shares=[3, 1],
            name="motors",
        ),
        rrb.Grid(
            _series_view(f"{FLIGHT}/airspeed", "airspeed (m/s)"),
            _series_view(f"{FLIGHT}/altitude_amsl", "altitude AMSL (m)"),
            _series_view(ALPHA, "alpha (deg)"),
            _series_view(attitude_path("roll_deg"), "bank (deg)"),
            _series_view(f"{FLIGHT}/throttle_pct", "throttle (%)"),
            _series_view(f"{FLIGHT}/climb", "climb (m/s)"),
            grid_columns=2,
            name="flight",
        ),
    ]
    if controller:
        c = "controller"
        tabs.append(
            rrb.Grid(
                *(
                    _series_view(f"{c}/velocity/{a}", f"v {a}: desired next / achieved")
                    for a in AXES
                ),
                *(
                    _series_view(f"{c}/rates/{r}", f"{r[0]}: desired next / achieved")
                    for r in RATES
                ),
                _series_view(f"{c}/lambda0", "lambda0 (rad/s)"),
                _series_view(f"{c}/lambda1", "lambda1 (rad/s per N m)"),
                _series_view(f"{c}/wrench", "wrench asked"),
                _series_view(f"{c}/allocation/requested", "motors requested (V^2)"),
                _series_view(f"{c}/allocation/applied", "motors applied (V^2)"),
                _series_view(f"{c}/allocation/saturated", "saturated"),
                grid_columns=3,
                name="controller",
            )
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(view_3d, rrb.TextLogView(origin=EVENTS, name="events"), row_shares=[3, 1]),
            rrb.Tabs(*tabs, active_tab=4 if fixed_wing else 0),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE),
    )


# --- body models ------------------------------------------------------------------------------


def _circle(center: np.ndarray, radius: float, n: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    return np.column_stack(
        [center[0] + radius * np.cos(a), center[1] + radius * np.sin(a), np.full(n + 1, center[2])]
    )


def multirotor_model(arms: int, arm_length_m: float) -> tuple[list, list, list]:
    """(arm strips, arm colours, rotor discs) in FRD. A quadrotor is our plus frame: motor 1 at
    -y (left), 2 at +x (front), 3 at +y (right), 4 at -x (back): thesis eqs. (5.14)-(5.15)
    tau_x = L k cm (u1 - u3), tau_y = L k cm (u2 - u4) with thrust along -z."""
    if arms == 4:
        angles = [-math.pi / 2, 0.0, math.pi / 2, math.pi]
    else:
        angles = [2.0 * math.pi * k / arms for k in range(arms)]
    strips, colors, rotors = [], [], []
    for angle in angles:
        tip = np.array([arm_length_m * math.cos(angle), arm_length_m * math.sin(angle), 0.0])
        strips.append(np.array([[0.0, 0.0, 0.0], tip]))
        front = abs(angle) < 1e-9
        colors.append([230, 60, 50] if front else [200, 200, 200])
        rotors.append(_circle(tip, 0.4 * arm_length_m))
    return strips, colors, rotors


def aircraft_model(scale: float = 1.0) -> list[np.ndarray]:
    """An aircraft outline in FRD at F-16 size (15.0 m long, 9.96 m span; x forward, y right,
    z down): the planform in the x-y plane (nose, wing, horizontal tail) and the fin above the
    tail (-z). ``scale`` multiplies every length."""
    right = [
        (7.5, 0.0),
        (2.0, 0.55),
        (0.5, 0.9),
        (-3.0, 4.98),  # wing tip (half span 4.98 m)
        (-4.0, 4.98),
        (-3.8, 0.9),
        (-5.2, 0.9),
        (-7.0, 2.75),  # horizontal tail tip
        (-7.5, 2.75),
        (-7.4, 0.6),
        (-7.5, 0.0),
    ]
    planform = right + [(x, -y) for x, y in reversed(right[:-1])]
    outline = np.array([[x, y, 0.0] for x, y in planform]) * scale
    fin = np.array([[-3.8, 0.0, 0.0], [-6.9, 0.0, -3.1], [-7.5, 0.0, -3.1], [-7.4, 0.0, 0.0]])
    return [outline, fin * scale]


# --- column buffers ---------------------------------------------------------------------------


class _Buffer:
    __slots__ = ("kind", "times", "values")

    def __init__(self, kind: str):
        self.kind = kind
        self.times: list[int] = []
        self.values: list = []


class _Columns:
    """Per-entity column buffers on ``TIMELINE``, sent with ``send_columns`` when an entity has
    ``flush_rows`` rows or on ``flush`` (one call per entity and batch: rerun's per-call cost
    is ~200 us, a row in a column ~0.1 us). ``styled``: entities whose static style (series
    name, colour) is logged; ``logged``: entities that got data."""

    def __init__(self, rec: rr.RecordingStream, flush_rows: int):
        self.rec = rec
        self.flush_rows = flush_rows
        self.buffers: dict[str, _Buffer] = {}
        self.styled: set[str] = set()
        self.logged: set[str] = set()

    def append(self, path: str, kind: str, t_us: int, value) -> None:
        buf = self.buffers.get(path)
        if buf is None:
            buf = self.buffers[path] = _Buffer(kind)
        buf.times.append(t_us)
        buf.values.append(value)
        if len(buf.times) >= self.flush_rows:
            self.flush_path(path)

    def style(self, path: str, style) -> None:
        self.styled.add(path)
        self.rec.log(path, style, static=True)

    def scalar(self, path: str, t_us: int, value: float) -> None:
        buf = self.buffers.get(path)
        if buf is None:  # first sample: the series' name and colour, then its buffer
            if path not in self.styled:
                parts = path.split("/")
                leaf = parts[-1] if parts[-1] not in _KINDS else f"{parts[-2]} {parts[-1]}"
                self.style(path, rr.SeriesLines(names=leaf, colors=_KIND_COLORS.get(parts[-1])))
            buf = self.buffers[path] = _Buffer("scalar")
        buf.times.append(t_us)
        buf.values.append(float(value))
        if len(buf.times) >= self.flush_rows:
            self.flush_path(path)

    def flush_path(self, path: str) -> None:
        buf = self.buffers.get(path)
        if buf is None or not buf.times:
            return
        times = np.asarray(buf.times, dtype=np.int64) * 1000
        index = [rr.TimeColumn(TIMELINE, duration=times.astype("timedelta64[ns]"))]
        if buf.kind == "scalar":
            columns = rr.Scalars.columns(scalars=np.asarray(buf.values, dtype=np.float64))
        elif buf.kind == "pose":
            arr = np.asarray(buf.values, dtype=np.float64)
            columns = rr.Transform3D.columns(translation=arr[:, 0:3], quaternion=arr[:, 3:7])
        elif buf.kind == "segment":
            columns = rr.LineStrips3D.columns(strips=list(np.asarray(buf.values)))
        else:  # "point"
            columns = rr.Points3D.columns(positions=np.asarray(buf.values, dtype=np.float64))
        self.rec.send_columns(path, indexes=index, columns=columns)
        self.logged.add(path)
        buf.times = []
        buf.values = []

    def flush(self) -> None:
        for path in list(self.buffers):
            self.flush_path(path)


@dataclass(frozen=True)
class _Item:
    """A mission item as the dashboard draws it (wire numbering)."""

    seq: int
    command: int
    frame: int
    lat_deg: float | None  # None: "here" (where the vehicle is) or no position
    lon_deg: float | None
    alt_m: float | None  # in the frame's reference (AMSL or above home); None: not given
    local_ned: tuple[float, float, float] | None = None  # MAV_FRAME_LOCAL_NED items


def _item_from_wire(msg) -> _Item:
    frame, command = int(msg.frame), int(msg.command)
    z = float(msg.z)
    alt = z if math.isfinite(z) else None
    if frame == _LOCAL_NED_FRAME:
        local = (int(msg.x) / 1e4, int(msg.y) / 1e4, z if math.isfinite(z) else 0.0)
        return _Item(int(msg.seq), command, frame, None, None, None, local)
    x, y = int(msg.x), int(msg.y)
    here = x == _INT32_MAX or y == _INT32_MAX or (x == 0 and y == 0)
    lat, lon = (None, None) if here else (x / 1e7, y / 1e7)
    return _Item(int(msg.seq), command, frame, lat, lon, alt)


def _items_from_mission(mission: Mission) -> list[_Item]:
    items = []
    for item in mission.items:
        lat, lon = float(item.x), float(item.y)
        here = (math.isnan(lat) or math.isnan(lon)) or (lat == 0.0 and lon == 0.0)
        z = float(item.z)
        items.append(
            _Item(
                seq=item.seq - 1,  # PX4 / MAVSDK wire numbering: the first item is seq 0
                command=int(item.command),
                frame=int(item.frame),
                lat_deg=None if here else lat,
                lon_deg=None if here else lon,
                alt_m=z if math.isfinite(z) else None,
            )
        )
    return items


@dataclass(frozen=True)
class _Reference:
    """A geodetic point and where it is in the local NED frame."""

    geodetic: HomePosition
    local: tuple[float, float, float]
    source: str

    def to_local(self, lat: float, lon: float, alt_amsl: float) -> tuple[float, float, float]:
        n, e, d = geodetic_to_ned(lat, lon, alt_amsl, self.geodetic)
        return (n + self.local[0], e + self.local[1], d + self.local[2])


@dataclass
class _Upload:
    count: int
    items: dict[int, object] = field(default_factory=dict)
    from_vehicle: bool = False


# --- the dashboard ----------------------------------------------------------------------------


class Dashboard:
    """MAVLink messages in, rerun entities out (see the module docstring for the paths).

    ``handle(msg, now_wall)`` for every decoded message (any system: the dashboard picks the
    vehicle); ``check_link(now_wall)`` between messages on a live link; ``flush()`` sends
    buffered columns (``run_live`` calls it a few times per second); ``finish()`` flushes and
    returns the report. ``now_wall`` (s, any origin) is only used for link loss.
    """

    def __init__(self, rec: rr.RecordingStream, options: DashboardOptions | None = None):
        if not isinstance(rec, rr.RecordingStream):
            raise InvalidInputError("Dashboard: give a rerun.RecordingStream (new_recording())")
        self.rec = rec
        self.options = options if options is not None else DashboardOptions()
        self._cols = _Columns(rec, self.options.flush_rows)
        self._styled = self._cols.styled
        self._logged = self._cols.logged
        self._append = self._cols.append
        self._scalar = self._cols.scalar
        self._style = self._cols.style
        self._counts: dict[str, int] = {}
        self._warnings: list[str] = []
        self._warned: set[str] = set()
        self._damage: list[TlogDamage] = []
        self._events = 0
        self._others: set[int] = set()
        self._gcs_systems: set[int] = set()
        self.vehicle_id: int | None = self.options.system_id
        self._vehicle_component: int | None = None
        self._vehicle_type: int | None = None
        self._autopilot: int | None = None
        # time
        self._t_us: int | None = None
        self._first_us: int | None = None
        self._max_us: int | None = None
        # state
        self._mode: str | None = None
        self._armed: bool | None = None
        self._system_status: int | None = None
        self._last_hb_t_us: int | None = None
        self._last_hb_wall: float | None = None
        self._link_lost = False
        self._position: tuple[float, float, float] | None = None
        self._quaternion_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
        self._have_local = False
        self._local_t_us = 0
        self._gpi_pending: list[tuple[int, float, float, float]] = []
        self._gpi_frame: _Reference | None = None  # the frame of GPS positions (no local one)
        self._home: _Reference | None = None
        self._origin: _Reference | None = None
        self._gpi_reference: _Reference | None = None
        self._items: list[_Item] | None = None
        self._upload: _Upload | None = None
        self._mission_current: int | None = None
        self._mission_state: int | None = None
        self._statustext: dict[int, list[str]] = {}
        self._motor_source: str | None = None  # "actuator" | "servo"
        self._servo_pending: list[tuple[int, list[float]]] = []
        self._servo_first_us: int | None = None
        self._handlers: dict[str, Callable] = {
            "HEARTBEAT": self._on_heartbeat,
            "ATTITUDE": self._on_attitude,
            "ATTITUDE_QUATERNION": self._on_attitude_quaternion,
            "LOCAL_POSITION_NED": self._on_local_position,
            "GLOBAL_POSITION_INT": self._on_global_position,
            "HOME_POSITION": self._on_home,
            "GPS_GLOBAL_ORIGIN": self._on_origin,
            "POSITION_TARGET_LOCAL_NED": self._on_position_target,
            "ATTITUDE_TARGET": self._on_attitude_target,
            "ACTUATOR_OUTPUT_STATUS": self._on_actuator_output,
            "SERVO_OUTPUT_RAW": self._on_servo_output,
            "VFR_HUD": self._on_vfr_hud,
            "NAMED_VALUE_FLOAT": self._on_named_value_float,
            "MISSION_CURRENT": self._on_mission_current,
            "MISSION_ITEM_REACHED": self._on_item_reached,
            "STATUSTEXT": self._on_statustext,
            "COMMAND_ACK": self._on_command_ack,
        }
        rec.log(WORLD, rr.ViewCoordinates.FRD, static=True)
        rec.log(
            TRAJECTORY,
            rr.LineStrips3D.from_fields(colors=[[70, 140, 255]], radii=[0.03]),
            static=True,
        )
        rec.log(
            SETPOINT, rr.Points3D.from_fields(colors=[[255, 150, 40]], radii=[0.12]), static=True
        )
        rec.send_blueprint(
            blueprint(False, self.options.controller_tab), make_active=True, make_default=True
        )
        if self.options.mission is not None:
            self._items = _items_from_mission(self.options.mission)
            h = self.options.mission.home
            self._mission_home = _Reference(h, (0.0, 0.0, 0.0), "the mission file's home")
        else:
            self._mission_home = None

    # --- input -------------------------------------------------------------------------------

    def handle(self, msg, now_wall: float) -> None:
        """One decoded MAVLink message; ``now_wall``: wall time (live) or the .tlog stamp, s."""
        kind = msg.get_type()
        src = msg.get_srcSystem()
        if kind == "MISSION_ITEM_INT" or kind == "MISSION_COUNT":
            self._route_mission(kind, msg, src)
            return
        if src != self.vehicle_id:
            if not self._claim(kind, msg, src):
                self._others.add(src)
                return
        self._counts[kind] = self._counts.get(kind, 0) + 1
        handler = self._handlers.get(kind)
        if handler is not None:
            handler(msg, now_wall)
        self._check_vehicle_time()

    def check_link(self, now_wall: float) -> None:
        """Link loss on wall time: no vehicle HEARTBEAT for ``link_timeout_s``."""
        if (
            not self._link_lost
            and self._last_hb_wall is not None
            and now_wall - self._last_hb_wall > self.options.link_timeout_s
        ):
            self._lose_link(f"{now_wall - self._last_hb_wall:.1f} s of wall time")

    def note_damage(self, damage: TlogDamage) -> None:
        """A damaged .tlog region (``replay_tlog`` calls this where it is met)."""
        self._damage.append(damage)
        text = (
            f".tlog damaged at byte offset {damage.offset} ({damage.length} bytes skipped): "
            f"{damage.reason}"
        )
        self._warn(text, rr.TextLogLevel.WARN)

    # --- output ------------------------------------------------------------------------------

    def flush(self) -> None:
        """Send every buffered column to the recording."""
        self._cols.flush()

    def finish(self) -> DashboardReport:
        """Flush (and pending STATUSTEXT chunks, pending motor samples), log what the stream
        lacks, and return the report."""
        for chunks in self._statustext.values():
            if chunks:
                self._event("STATUSTEXT (incomplete): " + "".join(chunks), rr.TextLogLevel.INFO)
        self._statustext.clear()
        if self._motor_source is None and self._servo_pending:
            self._use_servo_motors()
        if self._gpi_pending:
            self._use_gpi_positions()
        missing = self._missing()
        if missing:
            text = "this stream lacks: " + "; ".join(f"{m.what} (needs {m.needs})" for m in missing)
            self._event(text, rr.TextLogLevel.WARN)
        self.flush()
        first = None if self._first_us is None else self._first_us / 1e6
        last = None if self._max_us is None else self._max_us / 1e6
        return DashboardReport(
            vehicle_system_id=self.vehicle_id,
            vehicle_type=None
            if self._vehicle_type is None
            else _enum_name("MAV_TYPE", self._vehicle_type),
            autopilot=None
            if self._autopilot is None
            else _enum_name("MAV_AUTOPILOT", self._autopilot),
            messages=tuple(sorted(self._counts.items())),
            entities=tuple(sorted(self._logged)),
            missing=tuple(missing),
            warnings=tuple(self._warnings),
            damage=tuple(self._damage),
            other_systems=tuple(sorted(self._others - {self.vehicle_id})),
            first_time_s=first,
            last_time_s=last,
            events=self._events,
        )

    # --- vehicle identification --------------------------------------------------------------

    def _claim(self, kind: str, msg, src: int) -> bool:
        """True if ``src`` becomes the vehicle (none locked yet and this is vehicle traffic)."""
        if kind == "HEARTBEAT" and (
            msg.type in _NOT_VEHICLE_TYPES or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID
        ):
            if msg.type == mavlink.MAV_TYPE_GCS:
                self._gcs_systems.add(src)
            return False
        if self.vehicle_id is not None or src in self._gcs_systems:
            return False
        if kind == "HEARTBEAT" or kind in _VEHICLE_TELEMETRY:
            self.vehicle_id = src
            return True
        return False

    # --- time ----------------------------------------------------------------------------------

    def _at(self, t_us: int | None) -> int:
        """Set the vehicle time from a message's time (None: no time field) and return it."""
        if t_us is not None:
            if self._t_us is not None and t_us < self._t_us - 1_000_000:
                self._event(
                    f"vehicle time went back from {self._t_us / 1e6:.3f} s to {t_us / 1e6:.3f} s "
                    "(vehicle rebooted?)",
                    rr.TextLogLevel.WARN,
                )
            self._t_us = t_us
            if self._first_us is None:
                self._first_us = t_us
            if self._max_us is None or t_us > self._max_us:
                self._max_us = t_us
        return self._t_us if self._t_us is not None else 0

    def _at_ms(self, time_boot_ms: int) -> int:
        return self._at(int(time_boot_ms) * 1000)

    def _at_usec(self, time_usec: int) -> int:
        t = int(time_usec)
        return self._at(t if 0 < t < _UNIX_TIME_US else None)

    def _at_usec32(self, time_usec: int) -> int:
        """A uint32 time_usec (SERVO_OUTPUT_RAW): unwrapped near the latest vehicle time."""
        t = int(time_usec)
        if t == 0:
            return self._at(None)
        ref = self._t_us if self._t_us is not None else 0
        t += ((ref - t + _U32 // 2) // _U32) * _U32
        return self._at(t)

    def _check_vehicle_time(self) -> None:
        if (
            not self._link_lost
            and self._last_hb_t_us is not None
            and self._t_us is not None
            and self._t_us - self._last_hb_t_us > self.options.link_timeout_s * 1e6
        ):
            self._lose_link(f"{(self._t_us - self._last_hb_t_us) / 1e6:.1f} s of vehicle time")

    def _lose_link(self, how_long: str) -> None:
        self._link_lost = True
        self._event(f"link lost: no HEARTBEAT for {how_long}", rr.TextLogLevel.ERROR)

    # --- logging primitives --------------------------------------------------------------------

    def _log_now(self, path: str, archetype, *, static: bool = False) -> None:
        if not static:
            self.rec.set_time(TIMELINE, duration=np.timedelta64(self._at(None) * 1000, "ns"))
        self.rec.log(path, archetype, static=static)
        self._logged.add(path)

    def _event(self, text: str, level: str = rr.TextLogLevel.INFO) -> None:
        self.rec.set_time(TIMELINE, duration=np.timedelta64(self._at(None) * 1000, "ns"))
        self.rec.log(EVENTS, rr.TextLog(text, level=level))
        self._events += 1

    def _warn(self, text: str, level: str = rr.TextLogLevel.WARN, once_key: str | None = None):
        if once_key is not None:
            if once_key in self._warned:
                return
            self._warned.add(once_key)
        self._warnings.append(text)
        self._event(text, level)

    # --- pose ------------------------------------------------------------------------------------

    def _pose(self, t_us: int) -> None:
        if self._position is None:
            return
        self._append(VEHICLE, "pose", t_us, (*self._position, *self._quaternion_xyzw))

    def _new_position(self, t_us: int, ned: tuple[float, float, float]) -> None:
        previous = self._position
        self._position = ned
        if previous is not None:
            self._append(TRAJECTORY, "segment", t_us, (previous, ned))
        for axis, value in zip(AXES, ned, strict=True):
            self._scalar(position_path(axis), t_us, value)
        self._pose(t_us)

    def _new_attitude(self, t_us: int, xyzw, roll: float, pitch: float, yaw: float, rates):
        """Attitude plots; with ``xyzw`` (body -> NED) also the 3D pose."""
        for name, angle in zip(ANGLES, (roll, pitch, yaw), strict=True):
            value = math.degrees(angle)
            self._scalar(
                attitude_path(name), t_us, _wrap_deg(value) if name == "yaw_deg" else value
            )
        for name, rate in zip(RATES, rates, strict=True):
            self._scalar(rate_path(name), t_us, math.degrees(rate))
        if xyzw is not None:
            self._quaternion_xyzw = xyzw
            self._pose(t_us)

    # --- handlers --------------------------------------------------------------------------------

    def _on_heartbeat(self, msg, now_wall: float) -> None:
        if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID or msg.type in _NOT_VEHICLE_TYPES:
            return  # a camera, gimbal... of the vehicle's system
        comp = msg.get_srcComponent()
        if self._vehicle_component is None:
            self._vehicle_component = comp
        elif comp != self._vehicle_component:
            return
        self._at(None)
        self._last_hb_t_us = self._t_us if self._t_us is not None else 0
        if self._link_lost:
            self._link_lost = False
            gap = (
                ""
                if self._last_hb_wall is None
                else f" after {now_wall - self._last_hb_wall:.1f} s"
            )
            self._event(f"link regained{gap}", rr.TextLogLevel.INFO)
        self._last_hb_wall = now_wall
        vtype, autopilot = int(msg.type), int(msg.autopilot)
        custom = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        if autopilot == mavlink.MAV_AUTOPILOT_PX4 and custom:
            mode = modes.px4_mode_name(*modes.split_custom_mode(msg.custom_mode))
        else:
            mode = f"custom_mode {int(msg.custom_mode)}"
        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        status = int(msg.system_status)
        if self._vehicle_type is None:
            self._event(
                f"vehicle: system {self.vehicle_id}, {_enum_name('MAV_TYPE', vtype)}, "
                f"{_enum_name('MAV_AUTOPILOT', autopilot)}, mode {mode}, "
                f"{'armed' if armed else 'disarmed'}"
            )
        if vtype != self._vehicle_type:
            self._vehicle_type, self._autopilot = vtype, autopilot
            self._log_body(vtype)
        else:
            if mode != self._mode:
                self._event(f"mode {self._mode} -> {mode}")
            if armed != self._armed:
                self._event("armed" if armed else "disarmed", rr.TextLogLevel.INFO)
        failsafe = status in (mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY)
        was_failsafe = self._system_status in (
            mavlink.MAV_STATE_CRITICAL,
            mavlink.MAV_STATE_EMERGENCY,
        )
        if failsafe and not was_failsafe:
            self._event(f"failsafe: {_enum_name('MAV_STATE', status)}", rr.TextLogLevel.ERROR)
        elif was_failsafe and not failsafe:
            self._event(f"failsafe cleared: {_enum_name('MAV_STATE', status)}")
        self._mode, self._armed, self._system_status = mode, armed, status

    def _log_body(self, vtype: int) -> None:
        scale = self.options.model_scale
        self.rec.log(VEHICLE, rr.TransformAxes3D(0.3 * scale), static=True)
        if vtype in _FIXED_WING_TYPES:
            self.rec.log(
                BODY,
                rr.LineStrips3D(aircraft_model(scale), colors=[[80, 170, 255]], radii=0.04 * scale),
                static=True,
            )
            self.rec.log(ROTORS, rr.Clear(recursive=False), static=True)
            self.rec.send_blueprint(
                blueprint(True, self.options.controller_tab), make_active=True, make_default=True
            )
        elif vtype in _MULTIROTOR_ARMS:
            strips, colors, rotors = multirotor_model(_MULTIROTOR_ARMS[vtype], 0.25 * scale)
            self.rec.log(
                BODY, rr.LineStrips3D(strips, colors=colors, radii=0.015 * scale), static=True
            )
            self.rec.log(
                ROTORS,
                rr.LineStrips3D(rotors, colors=[[255, 200, 60]], radii=0.006 * scale),
                static=True,
            )
            self._logged.add(ROTORS)
        else:
            self._warn(
                f"no body model for {_enum_name('MAV_TYPE', vtype)}: showing its axes only",
                rr.TextLogLevel.INFO,
                once_key=f"body {vtype}",
            )
            return
        self._logged.add(BODY)

    def _on_attitude(self, msg, now_wall: float) -> None:
        t = self._at_ms(msg.time_boot_ms)
        roll, pitch, yaw = float(msg.roll), float(msg.pitch), float(msg.yaw)
        w, x, y, z = euler_to_quaternion(roll, pitch, yaw)
        rates = (float(msg.rollspeed), float(msg.pitchspeed), float(msg.yawspeed))
        # With ATTITUDE_QUATERNION in the stream, it sets the 3D pose; ATTITUDE the plots.
        pose = not self._counts.get("ATTITUDE_QUATERNION")
        self._new_attitude(t, (x, y, z, w) if pose else None, roll, pitch, yaw, rates)

    def _on_attitude_quaternion(self, msg, now_wall: float) -> None:
        t = self._at_ms(msg.time_boot_ms)
        w, x, y, z = float(msg.q1), float(msg.q2), float(msg.q3), float(msg.q4)
        if (
            not all(math.isfinite(v) for v in (w, x, y, z))
            or (w * w + x * x + y * y + z * z) < 1e-6
        ):
            return
        self._quaternion_xyzw = (x, y, z, w)
        if self._counts.get("ATTITUDE"):
            self._pose(t)  # ATTITUDE gives the plots
            return
        roll, pitch, yaw = _quaternion_to_euler(w, x, y, z)
        rates = (float(msg.rollspeed), float(msg.pitchspeed), float(msg.yawspeed))
        self._new_attitude(t, None, roll, pitch, yaw, rates)
        self._pose(t)

    def _on_local_position(self, msg, now_wall: float) -> None:
        t = self._at_ms(msg.time_boot_ms)
        self._have_local = True
        self._local_t_us = t
        self._gpi_pending.clear()  # LOCAL_POSITION_NED gives the position, not GPS
        self._new_position(t, (float(msg.x), float(msg.y), float(msg.z)))

    def _reference(self) -> _Reference | None:
        return self._home or self._origin or self._mission_home or self._gpi_reference

    def _on_global_position(self, msg, now_wall: float) -> None:
        t = self._at_ms(msg.time_boot_ms)
        lat, lon, alt = msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1e3
        if lat == 0.0 and lon == 0.0:
            return  # no fix
        if self._have_local:
            if (
                self._gpi_reference is None
                and self._position is not None
                and abs(t - self._local_t_us) <= _PAIR_US
            ):  # a geodetic point paired with the local position of the same moment
                self._gpi_reference = _Reference(
                    HomePosition(lat, lon, alt), self._position, "GLOBAL_POSITION_INT"
                )
                if self._items is not None:
                    self._draw_mission()
            return
        if self._gpi_frame is not None:  # no LOCAL_POSITION_NED in this stream: GPS it is
            self._new_position(t, self._gpi_frame.to_local(lat, lon, alt))
            return
        self._gpi_pending.append((t, lat, lon, alt))
        if t - self._gpi_pending[0][0] >= _GPI_WAIT_US:
            self._use_gpi_positions()

    def _use_gpi_positions(self) -> None:
        """No LOCAL_POSITION_NED came within _GPI_WAIT_US of the first GLOBAL_POSITION_INT:
        positions from GPS, in a local frame fixed now (home, origin, the mission's home, or
        the first fix at 0, 0, 0)."""
        pending, self._gpi_pending = self._gpi_pending, []
        _, lat, lon, alt = pending[0]
        if self._gpi_reference is None:
            self._gpi_reference = _Reference(
                HomePosition(lat, lon, alt), (0.0, 0.0, 0.0), "the first GLOBAL_POSITION_INT"
            )
        ref = self._reference()
        self._gpi_frame = _Reference(ref.geodetic, (0.0, 0.0, 0.0), ref.source)
        if self._home is not None:
            self._home = self._local_home(self._home)
            self._log_home()
        if self._items is not None:
            self._draw_mission()
        for t, lat, lon, alt in pending:
            self._new_position(t, self._gpi_frame.to_local(lat, lon, alt))

    def _local_home(self, home: _Reference) -> _Reference:
        """Home in our frame: its own local x, y, z, or placed from GPS without a local frame."""
        if self._gpi_frame is None:
            return home
        g = home.geodetic
        return _Reference(
            g, self._gpi_frame.to_local(g.lat_deg, g.lon_deg, g.alt_amsl_m), home.source
        )

    def _on_home(self, msg, now_wall: float) -> None:
        self._at_usec(msg.time_usec)
        home = self._local_home(
            _Reference(
                HomePosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3),
                (float(msg.x), float(msg.y), float(msg.z)),
                "HOME_POSITION",
            )
        )
        if self._home is not None and home == self._home:
            return
        self._home = home
        self._log_home()
        g = home.geodetic
        self._event(f"home {g.lat_deg:.7f}, {g.lon_deg:.7f}, {g.alt_amsl_m:.2f} m AMSL")
        if self._items is not None:
            self._draw_mission()

    def _log_home(self) -> None:
        self._log_now(
            HOME,
            rr.Points3D([self._home.local], labels=["home"], colors=[[60, 220, 90]], radii=0.15),
        )

    def _on_origin(self, msg, now_wall: float) -> None:
        self._at_usec(msg.time_usec)
        self._origin = _Reference(
            HomePosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3),
            (0.0, 0.0, 0.0),
            "GPS_GLOBAL_ORIGIN",
        )

    def _on_position_target(self, msg, now_wall: float) -> None:
        t = self._at_ms(msg.time_boot_ms)
        if msg.type_mask & _POS_TARGET_IGNORE_POSITION:
            return
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            self._warn(
                f"POSITION_TARGET_LOCAL_NED in {_enum_name('MAV_FRAME', msg.coordinate_frame)}: "
                "only MAV_FRAME_LOCAL_NED setpoints are drawn",
                once_key="setpoint frame",
            )
            return
        sp = (float(msg.x), float(msg.y), float(msg.z))
        for axis, value in zip(AXES, sp, strict=True):
            self._scalar(position_path(axis, "setpoint"), t, value)
        self._append(SETPOINT, "point", t, sp)

    def _on_attitude_target(self, msg, now_wall: float) -> None:
        t = self._at_ms(msg.time_boot_ms)
        mask = int(msg.type_mask)
        if not mask & _ATT_TARGET_IGNORE_ATTITUDE:
            w, x, y, z = (float(v) for v in msg.q)
            if all(math.isfinite(v) for v in (w, x, y, z)) and w * w + x * x + y * y + z * z > 1e-6:
                angles = _quaternion_to_euler(w, x, y, z)
                for name, angle in zip(ANGLES, angles, strict=True):
                    value = math.degrees(angle)
                    value = _wrap_deg(value) if name == "yaw_deg" else value
                    self._scalar(attitude_path(name, "desired"), t, value)
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        for name, bit, rate in zip(RATES, _ATT_TARGET_IGNORE_RATES, rates, strict=True):
            if not mask & bit and math.isfinite(rate):
                self._scalar(rate_path(name, "desired"), t, math.degrees(rate))

    def _log_motors(self, t_us: int, values: list[float]) -> None:
        u_max = self.options.u_max_v2
        if LIMIT_MIN not in self._styled:  # the limit and flag series' styles, once
            grey = [150, 150, 150]
            self._style(LIMIT_MIN, rr.SeriesLines(names="0 V^2", colors=grey))
            self._style(LIMIT_MAX, rr.SeriesLines(names=f"{u_max:g} V^2", colors=grey))
            self._style(
                SATURATED,
                rr.SeriesLines(
                    names="saturated", colors=[230, 60, 50], interpolation_mode="StepAfter"
                ),
            )
        for path, value in zip(MOTORS, values, strict=True):
            self._scalar(path, t_us, value)
        self._scalar(LIMIT_MIN, t_us, 0.0)
        self._scalar(LIMIT_MAX, t_us, u_max)
        at_limit = any(v <= 0.0 or v >= u_max for v in values)
        self._scalar(SATURATED, t_us, 1.0 if (self._armed and at_limit) else 0.0)

    def _on_actuator_output(self, msg, now_wall: float) -> None:
        t = self._at_usec(msg.time_usec)
        if self._motor_source == "servo" or int(msg.active) < 4:
            return
        values = [float(v) for v in msg.actuator[0:4]]
        if not all(math.isfinite(v) and -1e-9 <= v <= self.options.u_max_v2 + 1e-9 for v in values):
            self._warn(
                "ACTUATOR_OUTPUT_STATUS values outside 0..u_max V^2 (not uautopilot's squared "
                "voltages): motors from SERVO_OUTPUT_RAW instead",
                once_key="actuator scale",
            )
            self._motor_source = "servo"
            self._flush_servo_pending()
            return
        self._motor_source = "actuator"
        self._servo_pending.clear()
        self._log_motors(t, values)

    def _on_servo_output(self, msg, now_wall: float) -> None:
        t = self._at_usec32(msg.time_usec)
        if self._motor_source == "actuator":
            return
        raw = (msg.servo1_raw, msg.servo2_raw, msg.servo3_raw, msg.servo4_raw)
        u_max = self.options.u_max_v2
        values = [min(u_max, max(0.0, (int(p) - 1000) / 1000.0 * u_max)) for p in raw]
        if self._motor_source == "servo":
            self._log_motors(t, values)
            return
        self._servo_pending.append((t, values))
        if self._servo_first_us is None:
            self._servo_first_us = t
        if t - self._servo_first_us >= _MOTOR_SERVO_WAIT_US:
            self._use_servo_motors()

    def _use_servo_motors(self) -> None:
        self._motor_source = "servo"
        self._warn(
            "motors from SERVO_OUTPUT_RAW (no ACTUATOR_OUTPUT_STATUS): PWM 1000..2000 us mapped "
            f"linearly to 0..{self.options.u_max_v2:g} (V^2 for uautopilot; for another vehicle "
            "a percentage of its PWM range)",
            rr.TextLogLevel.INFO,
            once_key="servo motors",
        )
        self._flush_servo_pending()

    def _flush_servo_pending(self) -> None:
        pending, self._servo_pending = self._servo_pending, []
        for t, values in pending:
            self._log_motors(t, values)

    def _on_vfr_hud(self, msg, now_wall: float) -> None:
        t = self._at(None)
        for name, value in (
            ("airspeed", msg.airspeed),
            ("groundspeed", msg.groundspeed),
            ("altitude_amsl", msg.alt),
            ("climb", msg.climb),
            ("throttle_pct", msg.throttle),
        ):
            self._scalar(f"{FLIGHT}/{name}", t, float(value))

    def _on_named_value_float(self, msg, now_wall: float) -> None:
        """Any NAMED_VALUE_FLOAT under plots/named/<name>; "alpha" / "AOA" (degrees) is the
        angle of attack: the common dialect has no AoA message (AOA_SSA is ArduPilot's)."""
        t = self._at_ms(msg.time_boot_ms)
        name = _text(msg.name).strip()
        value = float(msg.value)
        if not name or not math.isfinite(value):
            return
        if name.lower() in _ALPHA_NAMES:
            self._scalar(ALPHA, t, value)
        safe = "".join(c if c.isalnum() or c in "_-." else "_" for c in name)
        self._scalar(f"{NAMED}/{safe}", t, value)

    def _on_mission_current(self, msg, now_wall: float) -> None:
        self._at(None)
        seq = int(msg.seq)
        state = int(getattr(msg, "mission_state", 0))
        total = int(getattr(msg, "total", 0xFFFF))
        if seq != self._mission_current:
            if total != 0xFFFF and self._mission_current is not None:
                self._event(f"current item {self._mission_current} -> {seq} (of {total})")
            elif total != 0xFFFF:
                self._event(f"current item {seq} (of {total})")
            self._mission_current = seq
            self._draw_current()
        if state != self._mission_state and state != 0:
            if self._mission_state is not None or state != 1:  # not "no mission" at the start
                name = _enum_name("MISSION_STATE", state).removeprefix("MISSION_STATE_")
                notable = state in (4, 5)  # PAUSED, COMPLETE
                level = rr.TextLogLevel.INFO if notable else rr.TextLogLevel.DEBUG
                self._event(f"mission {name}", level)
            self._mission_state = state

    def _on_item_reached(self, msg, now_wall: float) -> None:
        self._at(None)
        seq = int(msg.seq)
        name = ""
        if self._items is not None:
            match = [i for i in self._items if i.seq == seq]
            if match:
                name = f" ({_command_name(match[0].command)})"
        self._event(f"reached item {seq}{name}")

    def _on_statustext(self, msg, now_wall: float) -> None:
        self._at(None)
        text = _text(msg.text)
        level = _SEVERITY_LEVEL.get(int(msg.severity), rr.TextLogLevel.INFO)
        text_id = int(getattr(msg, "id", 0))
        if text_id == 0:
            self._event(text, level)
            return
        chunks = self._statustext.setdefault(text_id, [])
        chunks.append(text)
        if len(text) < _STATUSTEXT_CHUNK:
            self._event("".join(chunks), level)
            del self._statustext[text_id]

    def _on_command_ack(self, msg, now_wall: float) -> None:
        self._at(None)
        result = int(msg.result)
        level = (
            rr.TextLogLevel.INFO if result == mavlink.MAV_RESULT_ACCEPTED else rr.TextLogLevel.WARN
        )
        if result == mavlink.MAV_RESULT_IN_PROGRESS:
            return
        self._event(
            f"command {_command_name(msg.command)}: {_enum_name('MAV_RESULT', result)[11:]}",
            level,
        )

    # --- mission ---------------------------------------------------------------------------------

    def _route_mission(self, kind: str, msg, src: int) -> None:
        """Mission items from the vehicle (a download) or to it (an upload)."""
        if int(getattr(msg, "mission_type", 0)) != 0:
            return
        to_vehicle = self.vehicle_id is not None and msg.target_system == self.vehicle_id
        from_vehicle = self.vehicle_id is not None and src == self.vehicle_id
        if not (to_vehicle or from_vehicle):
            self._others.add(src)
            return
        self._counts[kind] = self._counts.get(kind, 0) + 1
        if kind == "MISSION_COUNT":
            self._upload = _Upload(int(msg.count), from_vehicle=from_vehicle)
            if msg.count == 0:
                self._upload = None
            return
        up = self._upload
        if up is None or up.from_vehicle != from_vehicle or not 0 <= msg.seq < up.count:
            return
        up.items[int(msg.seq)] = msg
        if len(up.items) == up.count:
            wire = [_item_from_wire(up.items[s]) for s in range(up.count)]
            self._upload = None
            if wire and wire[0].seq == 0 and wire[0].frame == 0 and wire[0].command == 16:
                wire = wire[1:]  # a WPL home item at seq 0 (MAVProxy): home, not a waypoint
            self._items = wire
            way = "downloaded from" if from_vehicle else "uploaded to"
            self._event(f"mission {way} the vehicle: {len(wire)} items")
            self._draw_mission()

    def _mission_points(self) -> tuple[list, list, list] | None:
        """(waypoint positions, labels, leg polyline) in local NED, or None without a reference."""
        ref = self._reference()
        if self._items is None:
            return None
        needs_ref = any(
            i.local_ned is None and i.command in _POSITION_COMMANDS for i in self._items
        )
        if ref is None and needs_ref:
            return None
        home_local = ref.local if ref is not None else (0.0, 0.0, 0.0)
        home_alt = ref.geodetic.alt_amsl_m if ref is not None else 0.0
        points, labels = [], []
        legs = [home_local]
        north, east, down = home_local
        for item in self._items:
            if item.command == _RTL:
                legs.append(home_local)
                north, east, down = home_local
                continue
            if item.command not in _POSITION_COMMANDS:
                continue
            if item.local_ned is not None:
                north, east, down = item.local_ned
            else:
                if item.lat_deg is not None and item.lon_deg is not None:
                    n, e, _ = ref.to_local(item.lat_deg, item.lon_deg, home_alt)
                    north, east = n, e
                if item.command in _LAND_COMMANDS and not item.alt_m:
                    down = home_local[2]  # no landing altitude: the ground at home
                elif item.alt_m is not None:
                    if item.frame in _GLOBAL_AMSL_FRAMES:
                        above_home = item.alt_m - home_alt
                    else:  # relative (and terrain frames, drawn as relative)
                        if item.frame in _GLOBAL_TERRAIN_FRAMES:
                            self._warn(
                                "mission items in a terrain frame are drawn above home",
                                rr.TextLogLevel.INFO,
                                once_key="terrain frame",
                            )
                        above_home = item.alt_m
                    down = home_local[2] - above_home
            points.append((north, east, down))
            labels.append(f"{item.seq} {_command_name(item.command)}")
            legs.append((north, east, down))
        return points, labels, legs

    def _draw_mission(self) -> None:
        drawn = self._mission_points()
        if drawn is None:
            return
        points, labels, legs = drawn
        if points:
            self._log_now(
                WAYPOINTS, rr.Points3D(points, labels=labels, colors=[[255, 160, 40]], radii=0.2)
            )
        self._log_now(LEGS, rr.LineStrips3D([legs], colors=[[255, 160, 40]], radii=0.03))
        self._draw_current()

    def _draw_current(self) -> None:
        if self._items is None or self._mission_current is None:
            return
        drawn = self._mission_points()
        if drawn is None:
            return
        positioned = [i for i in self._items if i.command in _POSITION_COMMANDS]
        for item, point in zip(positioned, drawn[0], strict=True):
            if item.seq == self._mission_current:
                self._log_now(
                    CURRENT_ITEM, rr.Points3D([point], colors=[[255, 60, 200]], radii=0.35)
                )
                return

    # --- what is missing -------------------------------------------------------------------------

    def _missing(self) -> list[MissingData]:
        c = self._counts
        out = []

        def lack(what: str, entities: Iterable[str], needs: str) -> None:
            out.append(MissingData(what, tuple(entities), needs))

        if not c.get("HEARTBEAT"):
            lack("vehicle type, mode and arming", [BODY, EVENTS], "HEARTBEAT")
        if not (c.get("LOCAL_POSITION_NED") or c.get("GLOBAL_POSITION_INT")):
            lack(
                "vehicle position",
                [VEHICLE, TRAJECTORY, *(position_path(a) for a in AXES)],
                "LOCAL_POSITION_NED or GLOBAL_POSITION_INT",
            )
        if not (c.get("ATTITUDE") or c.get("ATTITUDE_QUATERNION")):
            lack(
                "attitude and body rates",
                [*(attitude_path(a) for a in ANGLES), *(rate_path(r) for r in RATES)],
                "ATTITUDE or ATTITUDE_QUATERNION",
            )
        if not c.get("HOME_POSITION"):
            lack("home", [HOME], "HOME_POSITION")
        if self._items is None:
            lack("mission", [WAYPOINTS, LEGS], "MISSION_ITEM_INT (an upload or download seen)")
        if not c.get("MISSION_CURRENT"):
            lack("mission progress", [CURRENT_ITEM], "MISSION_CURRENT")
        if not c.get("POSITION_TARGET_LOCAL_NED"):
            lack(
                "setpoint",
                [SETPOINT, *(position_path(a, "setpoint") for a in AXES)],
                "POSITION_TARGET_LOCAL_NED",
            )
        if not c.get("ATTITUDE_TARGET"):
            lack(
                "desired attitude and rates",
                [
                    *(attitude_path(a, "desired") for a in ANGLES),
                    *(rate_path(r, "desired") for r in RATES),
                ],
                "ATTITUDE_TARGET",
            )
        if not (c.get("ACTUATOR_OUTPUT_STATUS") or c.get("SERVO_OUTPUT_RAW")):
            lack(
                "motor commands", [*MOTORS, SATURATED], "ACTUATOR_OUTPUT_STATUS or SERVO_OUTPUT_RAW"
            )
        if not c.get("VFR_HUD"):
            lack(
                "airspeed, altitude, throttle",
                [
                    f"{FLIGHT}/{n}"
                    for n in ("airspeed", "groundspeed", "altitude_amsl", "climb", "throttle_pct")
                ],
                "VFR_HUD",
            )
        if self._vehicle_type in _FIXED_WING_TYPES and ALPHA not in self._styled:
            lack("angle of attack", [ALPHA], 'NAMED_VALUE_FLOAT "alpha" (degrees)')
        return out


# --- controller internals ----------------------------------------------------------------------

CONTROLLER = "controller"
_WRENCH = ("thrust_n", "tau_x_nm", "tau_y_nm", "tau_z_nm")
_RATE_AXES = ("p", "q", "r")


class ControllerLog:
    """What the U-state-space cascade did each step (``QuadrotorCascade.last``, a
    ``CascadeStep`` the pure core returns) logged to ``rec`` on ``TIMELINE``, for a runtime
    or an in-process flight that owns the controller (the MAVLink stream does not carry it).

    ``log(time_s, step, state, dt)`` once per control step, ``flush()`` at the end. The desired
    next values are logged at ``time_s + dt``, the sample they are for, and the achieved ones
    from ``state`` at ``time_s``, so the two series meet where the inversion delivered what it
    asked for (the body-rate rows w(k+1) = lambda0 + lambda1 tau are exact on the thesis
    model: the lines coincide). Entity paths (``controller/...``):

    - ``velocity/{north,east,down}/desired_next`` v_d(k+1) and ``/achieved``, m/s;
    - ``rates/{p,q,r}_deg_s/desired_next`` w_d(k+1) and ``/achieved``, deg/s;
    - ``attitude/{roll,pitch,yaw}_deg/desired``, degrees;
    - ``lambda0/{p,q,r}`` (rad/s) and ``lambda1/{p,q,r}`` (rad/s per N m): the inverted rate
      rows (thesis U-model w(k+1) = lambda0 + lambda1 u);
    - ``wrench/{thrust_n,tau_x_nm,tau_y_nm,tau_z_nm}``: what the rows asked for;
    - ``allocation/requested/m1..m4`` (M^-1 wrench) and ``allocation/applied/m1..m4`` (after
      the torque-priority saturation), V^2; ``allocation/saturated`` 0/1;
    - ``tilt_limited`` 0/1.

    Add the layout's tab with ``blueprint(controller=True)`` (or
    ``DashboardOptions(controller_tab=True)`` when a Dashboard shares the recording).
    """

    def __init__(self, rec: rr.RecordingStream, *, vehicle: int = 0, flush_rows: int = 4096):
        if not isinstance(rec, rr.RecordingStream):
            raise InvalidInputError("ControllerLog: give a rerun.RecordingStream")
        if not (isinstance(vehicle, int) and vehicle >= 0):
            raise InvalidInputError(f"ControllerLog: vehicle = {vehicle!r}; give an index >= 0")
        self.vehicle = vehicle
        self._cols = _Columns(rec, flush_rows)

    def log(self, time_s: float, step, state, dt: float) -> None:
        """One control step: ``step`` the controller's ``last`` after it computed the command
        for ``state`` ((12,) or (N, 12)) at ``time_s``; ``dt`` the control period, s."""
        if not (math.isfinite(time_s) and time_s >= 0 and math.isfinite(dt) and dt > 0):
            raise InvalidInputError(
                f"ControllerLog.log: time_s = {time_s}, dt = {dt}; give a time >= 0 and dt > 0 s"
            )
        k = self.vehicle
        x = np.atleast_2d(np.asarray(state, dtype=float))[k]
        t = round(time_s * 1e6)
        t_next = round((time_s + dt) * 1e6)
        scalar = self._cols.scalar
        c = CONTROLLER

        def row(value) -> np.ndarray:
            return np.atleast_2d(np.asarray(value, dtype=float))[k]

        for axis, vd, v in zip(AXES, row(step.v_desired), x[3:6], strict=True):
            scalar(f"{c}/velocity/{axis}/desired_next", t_next, vd)
            scalar(f"{c}/velocity/{axis}/achieved", t, v)
        for axis, wd, w in zip(RATES, row(step.rate_desired), x[9:12], strict=True):
            scalar(f"{c}/rates/{axis}/desired_next", t_next, math.degrees(wd))
            scalar(f"{c}/rates/{axis}/achieved", t, math.degrees(w))
        for name, angle in zip(ANGLES, row(step.attitude_desired), strict=True):
            scalar(f"{c}/attitude/{name}/desired", t, math.degrees(angle))
        for axis, l0, l1 in zip(
            _RATE_AXES, row(step.lambda0_rate), row(step.lambda1_rate), strict=True
        ):
            scalar(f"{c}/lambda0/{axis}", t, l0)
            scalar(f"{c}/lambda1/{axis}", t, l1)
        for name, value in zip(_WRENCH, row(step.wrench), strict=True):
            scalar(f"{c}/wrench/{name}", t, value)
        alloc = step.allocation
        for i, (req, u) in enumerate(zip(row(alloc.u_request), row(alloc.u), strict=True), 1):
            scalar(f"{c}/allocation/requested/m{i}", t, req)
            scalar(f"{c}/allocation/applied/m{i}", t, u)
        saturated = np.atleast_1d(alloc.saturated)[k]
        scalar(f"{c}/allocation/saturated", t, 1.0 if saturated else 0.0)
        scalar(f"{c}/tilt_limited", t, 1.0 if np.atleast_1d(step.tilt_limited)[k] else 0.0)

    def flush(self) -> None:
        self._cols.flush()


# --- replay and live ----------------------------------------------------------------------------


def replay_tlog(
    path: str | Path,
    rec: rr.RecordingStream,
    options: DashboardOptions | None = None,
    *,
    stop_at_damage: bool = False,
) -> DashboardReport:
    """Log a .tlog to ``rec``. Damage (TlogReader.damage) is reported in ``events`` at the
    vehicle time where it was met, with its byte offset; the replay carries on after it
    (TlogReader resynchronises) unless ``stop_at_damage``."""
    reader = TlogReader(path)
    dash = Dashboard(rec, options)
    rec.send_recording_name(Path(path).name)
    seen = 0
    started = False
    for record in reader.records():
        if len(reader.damage) > seen:
            for damage in reader.damage[seen:]:
                dash.note_damage(damage)
            seen = len(reader.damage)
            if stop_at_damage:
                break
        if not started:
            rec.send_recording_start_time_nanos(record.time_usec * 1000)
            started = True
        now = record.time_usec / 1e6
        dash.check_link(now)
        dash.handle(record.msg, now)
    else:
        for damage in reader.damage[seen:]:
            dash.note_damage(damage)
    return dash.finish()


def run_live(
    link: Link,
    rec: rr.RecordingStream,
    options: DashboardOptions | None = None,
    *,
    duration_s: float | None = None,
    should_stop: Callable[[], bool] | None = None,
    heartbeat: bool = False,
    flush_interval_s: float = 0.2,
    clock: Callable[[], float] = time.monotonic,
) -> DashboardReport:
    """Log what arrives on ``link`` until ``duration_s`` of wall time, ``should_stop()`` or
    Ctrl-C; flush every ``flush_interval_s``. ``heartbeat``: send a MAV_TYPE_GCS HEARTBEAT
    each second (some vehicles stream only to a peer they have heard; note that a GCS
    heartbeat arms the vehicle's GCS-loss failsafe)."""
    dash = Dashboard(rec, options)
    rec.send_recording_name(link.name)
    rec.send_recording_start_time_nanos(time.time_ns())
    start = clock()
    last_flush = last_hb = start - 10.0
    gcs_heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )
    try:
        while True:
            now = clock()
            if duration_s is not None and now - start >= duration_s:
                break
            if should_stop is not None and should_stop():
                break
            if heartbeat and now - last_hb >= 1.0:
                link.send(gcs_heartbeat)
                last_hb = now
            for received in link.recv(0.05):
                dash.handle(received.msg, clock())
            now = clock()
            dash.check_link(now)
            if now - last_flush >= flush_interval_s:
                dash.flush()
                last_flush = now
    except KeyboardInterrupt:
        pass
    return dash.finish()


# --- reading a recording back -------------------------------------------------------------------


@dataclass(frozen=True)
class EntityData:
    """One entity's data read back from an .rrd: per component, the rows (time_ns, value)
    sorted by time on ``TIMELINE`` (time None for static rows)."""

    path: str
    components: tuple[tuple[str, tuple], ...]

    def rows(self, component: str) -> list:
        return list(dict(self.components).get(component, ()))

    def times_s(self, component: str) -> np.ndarray:
        return np.array([t for t, _ in self.rows(component) if t is not None], dtype=float) / 1e9

    def values(self, component: str) -> list:
        return [v for _, v in self.rows(component)]


def read_recording(path: str | Path, timeline: str = TIMELINE) -> dict[str, EntityData]:
    """Read an .rrd with rerun's own reader (``rerun.chunk.RrdReader``): entity path ->
    EntityData of the first recording store (the blueprint is a store of its own). Rows are
    in time order, rows at the same time in logging order (their RowId); static rows first."""
    reader = rr.chunk.RrdReader(str(path))
    found: dict[str, dict[str, list]] = {}
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        row_ids = batch.column("rerun.controls.RowId").to_pylist()
        times = batch.column(timeline).cast("int64").to_pylist() if timeline in names else None
        comps = found.setdefault(chunk.entity_path.lstrip("/"), {})
        for name in names:
            meta = batch.schema.field(name).metadata or {}
            if meta.get(b"rerun:kind") != b"data":
                continue
            rows = comps.setdefault(name, [])
            for k, value in enumerate(batch.column(name).to_pylist()):
                if value is not None:
                    rows.append((None if times is None else times[k], row_ids[k], value))
    out = {}
    for entity, comps in found.items():
        ordered = []
        for name, rows in sorted(comps.items()):
            rows.sort(key=lambda r: (-1 if r[0] is None else r[0], r[1]))
            ordered.append((name, tuple((t, v) for t, _, v in rows)))
        out[entity] = EntityData(entity, tuple(ordered))
    return out
