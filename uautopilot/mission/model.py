"""Mission items as MAVLink models them, their validation, and geodetic <-> local NED.

A mission is what a ground station uploads (MISSION_ITEM_INT) or saves (QGC WPL 110, QGC
.plan): a home position and a list of items, each a MAV_CMD with seven parameters in a MAV_FRAME.
This module keeps the MAVLink fields as they are (degrees, metres, the MAVLink numbers) so that
an item read from a file or received over the link round-trips exactly; the navigator reads the
local form (``to_local``), which is in SI units in the NED frame with its origin at home.

Numbering: item ``seq`` counts from 1; seq 0 is home. That is the WPL file and ArduPilot
upload convention (MAVProxy uploads a WPL file as it is, home included). A PX4-style upload
(MAVSDK: first item at seq 0, no home item) maps as ``seq = wire_seq + 1``.

Supported frames: MAV_FRAME_GLOBAL (0), MAV_FRAME_GLOBAL_RELATIVE_ALT (3), MAV_FRAME_GLOBAL_INT (5),
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6); MAV_FRAME_MISSION (2) for items without a position
(RTL, DO_CHANGE_SPEED, CONDITION_YAW). Terrain and local frames are rejected.

Conventions the navigator relies on (MAVLink's, and where MAVLink leaves a choice, PX4's):
- NaN in a parameter means "not given" where the command allows it (yaw NaN: default heading).
- A position with latitude and longitude both NaN (PX4) or both exactly 0 (ArduPilot) means
  "where the vehicle is when the item starts". A mission at Null Island cannot be flown.
- Altitudes in relative frames are above home; in global frames above mean sea level. The
  ground is assumed flat at home altitude (no terrain model).
- ``autocontinue`` is carried and round-tripped but not acted on: every item continues, as PX4
  and ArduPilot multicopters do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import IntEnum

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.geodesy import geodetic_to_ned, ned_to_geodetic
from uautopilot.mission.mav_names import ARDUPILOT_CMD_NAMES, MAV_CMD_NAMES, MAV_FRAME_NAMES


class MavFrame(IntEnum):
    """MAV_FRAME numbers (MAVLink common.xml)."""

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    LOCAL_OFFSET_NED = 7
    BODY_NED = 8
    BODY_OFFSET_NED = 9
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


class MavCmd(IntEnum):
    """MAV_CMD numbers of the mission commands this autopilot accepts (README: mission items).

    Names as MAVLink's without the ``MAV_CMD_`` prefix; ``command_name`` names any number.
    """

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    NAV_LOITER_TO_ALT = 31
    NAV_SPLINE_WAYPOINT = 82
    NAV_DELAY = 93
    CONDITION_DELAY = 112
    CONDITION_DISTANCE = 114
    CONDITION_YAW = 115
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    DO_SET_HOME = 179
    DO_LAND_START = 189
    DO_SET_ROI_LOCATION = 195
    DO_SET_ROI_NONE = 197
    DO_SET_ROI = 201
    DO_DIGICAM_CONFIGURE = 202
    DO_DIGICAM_CONTROL = 203
    DO_MOUNT_CONFIGURE = 204
    DO_MOUNT_CONTROL = 205
    DO_SET_CAM_TRIGG_DIST = 206
    DO_SET_CAM_TRIGG_INTERVAL = 214
    SET_CAMERA_MODE = 530
    SET_CAMERA_ZOOM = 531
    SET_CAMERA_FOCUS = 532
    JUMP_TAG = 600
    DO_JUMP_TAG = 601
    DO_GIMBAL_MANAGER_PITCHYAW = 1000
    DO_GIMBAL_MANAGER_CONFIGURE = 1001
    IMAGE_START_CAPTURE = 2000
    IMAGE_STOP_CAPTURE = 2001
    VIDEO_START_CAPTURE = 2500
    VIDEO_STOP_CAPTURE = 2501


def command_name(command: int) -> str:
    """``"MAV_CMD_NAV_LOITER_TURNS (18)"``: MAVLink's name and the number (the number alone
    when MAVLink has no such command)."""
    name = MAV_CMD_NAMES.get(command) or ARDUPILOT_CMD_NAMES.get(command)
    return f"{name} ({command})" if name else f"command {command} (not a MAVLink MAV_CMD)"


#: Commands a file or an upload may carry that this autopilot refuses, and why: what the
#: vehicle would need and does not have. Any other command not in MavCmd is refused as not
#: supported, named the same way.
REFUSED_COMMANDS: dict[int, str] = {
    3000: "this vehicle is not a VTOL: it has no transition to make",
    84: "this vehicle is not a VTOL; use MAV_CMD_NAV_TAKEOFF (22)",
    85: "this vehicle is not a VTOL; use MAV_CMD_NAV_LAND (21)",
    208: "this vehicle carries no parachute",
    211: "this vehicle carries no gripper",
    94: "this vehicle carries no payload release (it has no gripper or winch)",
    183: "this vehicle has no servo outputs for the mission to drive",
    184: "this vehicle has no servo outputs for the mission to drive",
    181: "this vehicle has no relays for the mission to switch",
    182: "this vehicle has no relays for the mission to switch",
    36: "arc waypoints are not flown by this autopilot; split the arc into waypoints",
}


class MavMissionResult(IntEnum):
    """MAV_MISSION_RESULT numbers, the answer a MISSION_ACK carries."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


RELATIVE_FRAMES = frozenset({MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})
ABSOLUTE_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT})
GLOBAL_FRAMES = RELATIVE_FRAMES | ABSOLUTE_FRAMES

TERRAIN_FRAMES = frozenset({MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.GLOBAL_TERRAIN_ALT_INT})

#: Navigation commands that carry a position (x = latitude, y = longitude, z = altitude).
POSITION_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_SPLINE_WAYPOINT,
    }
)
#: DO commands whose x, y, z are a location (a region of interest, a new home).
LOCATION_DO_COMMANDS = frozenset(
    {MavCmd.DO_SET_ROI_LOCATION, MavCmd.DO_SET_ROI, MavCmd.DO_SET_HOME}
)
#: Navigation commands: the mission waits for them to finish.
NAV_COMMANDS = POSITION_COMMANDS | {MavCmd.NAV_RETURN_TO_LAUNCH, MavCmd.NAV_DELAY}
#: Condition commands: they hold back the DO commands after them (ArduPilot's rule).
CONDITION_COMMANDS = frozenset({MavCmd.CONDITION_DELAY, MavCmd.CONDITION_DISTANCE})
#: Camera and gimbal commands: accepted, acted on where a camera would be, and recorded.
CAMERA_COMMANDS = frozenset(
    {
        MavCmd.DO_DIGICAM_CONFIGURE,
        MavCmd.DO_DIGICAM_CONTROL,
        MavCmd.DO_MOUNT_CONFIGURE,
        MavCmd.DO_MOUNT_CONTROL,
        MavCmd.DO_SET_CAM_TRIGG_DIST,
        MavCmd.DO_SET_CAM_TRIGG_INTERVAL,
        MavCmd.SET_CAMERA_MODE,
        MavCmd.SET_CAMERA_ZOOM,
        MavCmd.SET_CAMERA_FOCUS,
        MavCmd.DO_GIMBAL_MANAGER_PITCHYAW,
        MavCmd.DO_GIMBAL_MANAGER_CONFIGURE,
        MavCmd.IMAGE_START_CAPTURE,
        MavCmd.IMAGE_STOP_CAPTURE,
        MavCmd.VIDEO_START_CAPTURE,
        MavCmd.VIDEO_STOP_CAPTURE,
    }
)
#: Commands that use z (an altitude in the item's frame).
ALTITUDE_COMMANDS = POSITION_COMMANDS | LOCATION_DO_COMMANDS

# MAV_ROI modes (DO_SET_ROI param1).
ROI_NONE, ROI_WPNEXT, ROI_WPINDEX, ROI_LOCATION, ROI_TARGET = 0, 1, 2, 3, 4

# DO_CHANGE_SPEED param2 special values (MAVLink): -1 keeps the speed, -2 restores the default.
SPEED_NO_CHANGE = -1.0
SPEED_DEFAULT = -2.0

_FIELD_RESULT = {
    "param1": MavMissionResult.INVALID_PARAM1,
    "param2": MavMissionResult.INVALID_PARAM2,
    "param3": MavMissionResult.INVALID_PARAM3,
    "param4": MavMissionResult.INVALID_PARAM4,
    "x": MavMissionResult.INVALID_PARAM5_X,
    "y": MavMissionResult.INVALID_PARAM6_Y,
    "z": MavMissionResult.INVALID_PARAM7,
    "frame": MavMissionResult.UNSUPPORTED_FRAME,
    "command": MavMissionResult.UNSUPPORTED,
    "seq": MavMissionResult.INVALID_SEQUENCE,
}


def frame_name(frame: int) -> str:
    """``"MAV_FRAME_GLOBAL_INT (5)"``: MAVLink's name and the number."""
    name = MAV_FRAME_NAMES.get(frame)
    return f"{name} ({frame})" if name else f"frame {frame} (not a MAVLink MAV_FRAME)"


_frame_name = frame_name
_cmd_name = command_name


class MissionError(InvalidInputError):
    """A mission item, a mission or a mission file is not valid.

    seq: the item's number (0 = home), or None if the error is not about one item.
    line: the 1-based line in a WPL file, or None.
    field: the MAVLink field at fault ("frame", "command", "param1".."param4", "x", "y", "z",
        "seq", "current", "autocontinue"), or None.
    where: extra location text, e.g. "mission.items[2]" in a .plan file, or None.
    mav_mission_result: the MAV_MISSION_RESULT number a MISSION_ACK should carry.
    detail: the message without the location prefix.
    """

    def __init__(
        self,
        detail: str,
        *,
        seq: int | None = None,
        line: int | None = None,
        field: str | None = None,
        where: str | None = None,
        result: int | None = None,
    ):
        self.detail = detail
        self.seq = seq
        self.line = line
        self.field = field
        self.where = where
        if result is None:
            result = _FIELD_RESULT.get(field or "", MavMissionResult.INVALID)
        self.mav_mission_result = MavMissionResult(result)
        super().__init__(f"{self._prefix()}: {detail}" if self._prefix() else detail)

    def _prefix(self) -> str:
        parts = []
        if self.seq is not None:
            parts.append("home (item 0)" if self.seq == 0 else f"item {self.seq}")
        if self.where is not None:
            parts.append(self.where)
        if self.line is not None:
            return f"line {self.line}" + (f" ({', '.join(parts)})" if parts else "")
        if len(parts) == 2:
            return f"{parts[0]} ({parts[1]})"
        return parts[0] if parts else ""

    def located(
        self, *, line: int | None = None, where: str | None = None, seq: int | None = None
    ) -> MissionError:
        """Return a copy of this error with a file location added."""
        return MissionError(
            self.detail,
            seq=self.seq if seq is None else seq,
            line=self.line if line is None else line,
            field=self.field,
            where=self.where if where is None else where,
            result=self.mav_mission_result,
        )


def _float_field(value, name: str, seq: int | None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise MissionError(f"{name} = {value!r} is not a number", seq=seq, field=name)
    return float(value)


def _int_field(value, name: str, seq: int | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise MissionError(f"{name} = {value!r} is not an integer", seq=seq, field=name)
    return int(value)


@dataclass(frozen=True)
class HomePosition:
    """Home: the origin of the local NED frame and the reference of relative altitudes.

    lat_deg, lon_deg: WGS-84 degrees. alt_amsl_m: altitude above mean sea level, m.
    """

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def __post_init__(self) -> None:
        for name, field in (("lat_deg", "x"), ("lon_deg", "y"), ("alt_amsl_m", "z")):
            value = _float_field(getattr(self, name), field, 0)
            if not math.isfinite(value):
                raise MissionError(
                    f"home {name} is {value}; give a finite number", seq=0, field=field
                )
            object.__setattr__(self, name, value)
        _check_lat_lon(self.lat_deg, self.lon_deg, 0)


def _check_lat_lon(lat: float, lon: float, seq: int | None) -> None:
    if not -90.0 <= lat <= 90.0:
        raise MissionError(f"latitude {lat} out of range [-90, 90]", seq=seq, field="x")
    if not -180.0 <= lon <= 180.0:
        raise MissionError(f"longitude {lon} out of range [-180, 180]", seq=seq, field="y")


#: PX4 SITL's default home (Zurich): the simulator's and the autopilot's when none is given.
DEFAULT_HOME = HomePosition(47.397742, 8.545594, 488.0)


def parse_home(text: str) -> HomePosition:
    """``"LAT,LON,ALT_AMSL_M"`` (degrees, degrees, m) -> HomePosition; InvalidInputError
    naming what is wrong otherwise."""
    parts = str(text).split(",")
    if len(parts) != 3:
        raise InvalidInputError(
            f"home {text!r}: give LAT,LON,ALT_AMSL_M, e.g. 47.397742,8.545594,488"
        )
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InvalidInputError(
            f"home {text!r}: LAT,LON,ALT_AMSL_M must be three numbers, e.g. 47.397742,8.545594,488"
        ) from None
    try:
        return HomePosition(*values)
    except MissionError as exc:
        raise InvalidInputError(f"home {text!r}: {exc}") from None


def _key(value: float):
    # NaN means "not given" in a mission item: two NaNs are the same value here.
    return ("nan",) if math.isnan(value) else value


_PARAM_FIELDS = ("param1", "param2", "param3", "param4", "x", "y", "z")


@dataclass(frozen=True, eq=False)
class MissionItem:
    """One mission item with the fields of MAVLink's MISSION_ITEM_INT.

    seq: item number, 1.. (0 is home, see the module docstring).
    frame: MAV_FRAME number. command: MAV_CMD number.
    current: the "current" flag as the file or link gave it (carried, not acted on).
    autocontinue: carried, not acted on (every item continues).
    param1..param4: the command's parameters in MAVLink units (s, m, deg, m/s), NaN = not given.
    x, y: latitude and longitude, degrees (MISSION_ITEM_INT sends them as degE7).
    z: altitude, m (above home in relative frames, above mean sea level in global frames).

    Construction validates the item (``MissionError`` names the item and the field). Equality
    treats NaN as equal to NaN, since NaN means "not given".
    """

    seq: int
    frame: int
    command: int
    current: bool = False
    autocontinue: bool = True
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0

    def __post_init__(self) -> None:
        seq = _int_field(self.seq, "seq", None)
        object.__setattr__(self, "seq", seq)
        if seq < 0 or seq > 65535:
            raise MissionError(f"seq {seq} out of range [0, 65535]", seq=seq, field="seq")
        for name in ("frame", "command"):
            object.__setattr__(self, name, _int_field(getattr(self, name), name, seq))
        for name in ("current", "autocontinue"):
            value = getattr(self, name)
            if isinstance(value, bool):
                continue
            if isinstance(value, int | np.integer) and int(value) in (0, 1):
                object.__setattr__(self, name, bool(value))
                continue
            raise MissionError(f"{name} = {value!r} must be 0 or 1", seq=seq, field=name)
        for name in _PARAM_FIELDS:
            value = _float_field(getattr(self, name), name, seq)
            if math.isinf(value):
                raise MissionError(
                    f"{name} is {value}; write a finite number (or nan for 'not given')",
                    seq=seq,
                    field=name,
                )
            object.__setattr__(self, name, value)
        _validate_command(self)

    def _key(self) -> tuple:
        return tuple(
            _key(getattr(self, f.name)) if f.name in _PARAM_FIELDS else getattr(self, f.name)
            for f in fields(self)
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    @property
    def has_position(self) -> bool:
        """True if x, y give a position; False for "here" (both NaN or both 0) and no-position
        commands."""
        if self.command in LOCATION_DO_COMMANDS:
            if self.frame not in GLOBAL_FRAMES:
                return False
            if self.command == MavCmd.DO_SET_HOME and self.param1 == 1:
                return False  # "use the current location"
        elif self.command not in POSITION_COMMANDS:
            return False
        return not _is_here(self.x, self.y)


def _is_here(lat: float, lon: float) -> bool:
    return (math.isnan(lat) and math.isnan(lon)) or (lat == 0.0 and lon == 0.0)


def _unsupported(command: int) -> str:
    reason = REFUSED_COMMANDS.get(command)
    if reason is not None:
        return f"{command_name(command)} is not supported: {reason}"
    return (
        f"{command_name(command)} is not supported by this autopilot; the mission items it "
        "flies are listed in the README (Mission items)"
    )


_GLOBAL_HINT = (
    "use MAV_FRAME_GLOBAL_RELATIVE_ALT (3), MAV_FRAME_GLOBAL (0), "
    "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6) or MAV_FRAME_GLOBAL_INT (5)"
)


def _validate_command(item: MissionItem) -> None:
    seq = item.seq
    try:
        cmd = MavCmd(item.command)
    except ValueError:
        raise MissionError(_unsupported(item.command), seq=seq, field="command") from None
    name = command_name(cmd)

    def fail(field: str, text: str) -> None:
        raise MissionError(text, seq=seq, field=field)

    def need(field: str, meaning: str) -> float:
        value = getattr(item, field)
        if math.isnan(value):
            fail(field, f"{field} ({meaning}) is NaN; {name} needs a number here")
        return value

    def whole(field: str, meaning: str, low: float) -> int:
        value = need(field, meaning)
        if value != int(value) or value < low:
            fail(field, f"{field} ({meaning}) = {value} must be a whole number >= {low:g}")
        return int(value)

    def not_negative(field: str, meaning: str, *, nan_ok: bool = True) -> None:
        value = getattr(item, field)
        if math.isnan(value) and nan_ok:
            return
        if math.isnan(value) or value < 0:
            fail(field, f"{field} ({meaning}) = {value} must be >= 0")

    # Frame.
    uses_alt = cmd in ALTITUDE_COMMANDS
    if item.frame in TERRAIN_FRAMES and (uses_alt or cmd == MavCmd.DO_SET_HOME):
        fail(
            "frame",
            f"frame {frame_name(item.frame)} (altitude above terrain) is not supported for {name}: "
            "this autopilot has no terrain data, so it cannot know the ground under the "
            f"vehicle; {_GLOBAL_HINT}",
        )
    if cmd in POSITION_COMMANDS or (cmd in LOCATION_DO_COMMANDS and item.frame != 2):
        if item.frame not in GLOBAL_FRAMES:
            fail(
                "frame",
                f"frame {frame_name(item.frame)} is not supported for {name}; {_GLOBAL_HINT}",
            )
    elif item.frame not in GLOBAL_FRAMES | TERRAIN_FRAMES | {MavFrame.MISSION}:
        fail(
            "frame",
            f"frame {frame_name(item.frame)} is not supported for {name}; use "
            "MAV_FRAME_MISSION (2), "
            "MAV_FRAME_GLOBAL_RELATIVE_ALT (3) or MAV_FRAME_GLOBAL (0)",
        )

    # Position.
    if cmd in POSITION_COMMANDS or cmd in LOCATION_DO_COMMANDS:
        if math.isnan(item.x) != math.isnan(item.y):
            fail(
                "x" if math.isnan(item.x) else "y",
                "only one of latitude (x) and longitude (y) is NaN; give both, or both NaN "
                "for 'where the vehicle is'",
            )
        if not math.isnan(item.x):
            _check_lat_lon(item.x, item.y, seq)

    # Parameters.
    if cmd in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_SPLINE_WAYPOINT):
        if item.param1 < 0:
            fail("param1", f"hold time param1 = {item.param1} s is negative; use >= 0")
        if cmd == MavCmd.NAV_WAYPOINT and item.param2 < 0:
            fail(
                "param2",
                f"acceptance radius param2 = {item.param2} m is negative; use > 0, or 0 for "
                "the default",
            )
        need("z", "altitude")
    elif cmd == MavCmd.NAV_LOITER_TIME:
        hold = need("param1", "loiter time, s")
        if hold < 0:
            fail("param1", f"loiter time param1 = {hold} s is negative; use >= 0")
    elif cmd == MavCmd.NAV_LOITER_TURNS:
        turns = need("param1", "number of turns")
        if turns < 0:
            fail("param1", f"turns param1 = {turns} is negative; use >= 0")
    elif cmd == MavCmd.NAV_LOITER_TO_ALT:
        need("z", "altitude to reach")
    elif cmd == MavCmd.NAV_DELAY:
        delay = need("param1", "delay, s")
        if delay == -1:
            fail(
                "param1",
                f"{name} with param1 = -1 waits for a time of day (UTC, params 2-4): this "
                "autopilot's core has no clock of the day, only the flight's time; give the "
                "delay in seconds",
            )
        if delay < 0:
            fail("param1", f"delay param1 = {delay} s is negative; use >= 0 seconds")
    elif cmd == MavCmd.NAV_TAKEOFF:
        if item.frame in RELATIVE_FRAMES and item.z <= 0:
            fail(
                "z",
                f"takeoff altitude {item.z} m is not above home; give a positive altitude "
                "above home, or nan for the MIS_TAKEOFF_ALT parameter",
            )
    elif cmd in (MavCmd.CONDITION_DELAY, MavCmd.CONDITION_DISTANCE):
        meaning = "delay, s" if cmd == MavCmd.CONDITION_DELAY else "distance, m"
        value = need("param1", meaning)
        if value < 0:
            fail("param1", f"param1 ({meaning}) = {value} is negative; use >= 0")
    elif cmd == MavCmd.DO_JUMP:
        whole("param1", "the item number to jump to", 1)
        whole("param2", "repeat count, -1 for ever", -1)
    elif cmd == MavCmd.JUMP_TAG:
        whole("param1", "tag", 0)
    elif cmd == MavCmd.DO_JUMP_TAG:
        whole("param1", "tag to jump to", 0)
        whole("param2", "repeat count, -1 for ever", -1)
    elif cmd == MavCmd.DO_SET_ROI:
        mode = item.param1 if not math.isnan(item.param1) else ROI_LOCATION
        if mode not in (ROI_NONE, ROI_WPNEXT, ROI_WPINDEX, ROI_LOCATION):
            if mode == ROI_TARGET:
                fail(
                    "param1",
                    f"{name} mode 4 (MAV_ROI_TARGET) points at a tracked target: this vehicle "
                    "tracks none; use mode 3 (MAV_ROI_LOCATION) with a position",
                )
            fail("param1", f"ROI mode param1 = {mode} is not 0 (none), 1, 2 or 3 (MAV_ROI)")
        if mode == ROI_WPINDEX:
            whole("param2", "the item number to look at", 1)
    elif cmd == MavCmd.DO_SET_CAM_TRIGG_DIST:
        not_negative("param1", "trigger distance, m", nan_ok=False)
    elif cmd == MavCmd.DO_SET_CAM_TRIGG_INTERVAL:
        not_negative("param1", "trigger interval, ms", nan_ok=False)
    elif cmd == MavCmd.IMAGE_START_CAPTURE:
        not_negative("param2", "interval, s")
        not_negative("param3", "number of images")
    elif cmd == MavCmd.DO_CHANGE_SPEED:
        kind = need("param1", "speed type")
        if kind not in (0.0, 1.0, 2.0, 3.0):
            fail(
                "param1",
                f"speed type param1 = {kind} is not one of 0 (airspeed), 1 (ground speed), "
                "2 (climb speed), 3 (descent speed)",
            )
        speed = need("param2", "speed, m/s")
        if speed <= 0 and speed not in (SPEED_NO_CHANGE, SPEED_DEFAULT):
            fail(
                "param2",
                f"speed param2 = {speed} m/s must be > 0 (or -1 for no change, -2 for the "
                "default speed)",
            )
    elif cmd == MavCmd.CONDITION_YAW:
        angle = need("param1", "target angle, deg")
        if not 0.0 <= angle <= 360.0:
            fail("param1", f"yaw angle param1 = {angle} deg out of range [0, 360]")
        rate = need("param2", "yaw rate, deg/s")
        if rate < 0:
            fail(
                "param2",
                f"yaw rate param2 = {rate} deg/s is negative; use > 0, or 0 for the default",
            )
        direction = need("param3", "direction")
        if direction not in (-1.0, 0.0, 1.0):
            fail(
                "param3", f"direction param3 = {direction} is not -1 (ccw), 0 (shortest) or 1 (cw)"
            )
        relative = need("param4", "relative flag")
        if relative not in (0.0, 1.0):
            fail("param4", f"param4 = {relative} must be 0 (absolute) or 1 (relative)")


@dataclass(frozen=True)
class FencePolygon:
    """A geofence polygon: vertices (lat_deg, lon_deg), WGS-84; inclusion: keep inside
    (True) or outside (False)."""

    vertices: tuple[tuple[float, float], ...]
    inclusion: bool = True

    def __post_init__(self) -> None:
        vertices = tuple((float(lat), float(lon)) for lat, lon in self.vertices)
        if len(vertices) < 3:
            raise MissionError(f"a fence polygon needs 3 or more vertices, got {len(vertices)}")
        for lat, lon in vertices:
            _check_lat_lon(lat, lon, None)
        object.__setattr__(self, "vertices", vertices)


@dataclass(frozen=True)
class FenceCircle:
    """A geofence circle: centre (lat_deg, lon_deg), radius_m > 0, inclusion as FencePolygon."""

    lat_deg: float
    lon_deg: float
    radius_m: float
    inclusion: bool = True

    def __post_init__(self) -> None:
        _check_lat_lon(float(self.lat_deg), float(self.lon_deg), None)
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise MissionError(f"a fence circle needs a radius > 0 m, got {self.radius_m}")


@dataclass(frozen=True)
class GeoFence:
    """The geofence a plan (or the fence mission type) carries, in WGS-84; placed in a home's
    local frame and checked by ``uautopilot.mission.geofence``."""

    polygons: tuple[FencePolygon, ...] = ()
    circles: tuple[FenceCircle, ...] = ()

    @property
    def shapes(self) -> int:
        return len(self.polygons) + len(self.circles)


@dataclass(frozen=True)
class RallyPoint:
    """A rally point: lat_deg, lon_deg, alt_m in ``frame`` (relative: above home)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    frame: int = MavFrame.GLOBAL_RELATIVE_ALT

    def __post_init__(self) -> None:
        _check_lat_lon(float(self.lat_deg), float(self.lon_deg), None)


@dataclass(frozen=True)
class Mission:
    """A home position and the items after it (seq 1, 2, ... in order; home is seq 0).

    An empty item list is a valid mission (a file can be empty); the navigator refuses to fly it.
    fence, rally_points: what a .plan's geoFence and rallyPoints sections hold: the mission is
        checked against the fence (``uautopilot.mission.feasibility``) and RTL lands at the
        nearest rally point (``uautopilot.mission.rally``).
    cruise_speed_m_s, hover_speed_m_s: a .plan's planned speeds (fixed wing, multicopter), or
        None; a vehicle flies its mission at its own one unless the mission changes it.
    """

    home: HomePosition
    items: tuple[MissionItem, ...] = ()
    fence: GeoFence = GeoFence()
    rally_points: tuple[RallyPoint, ...] = ()
    cruise_speed_m_s: float | None = None
    hover_speed_m_s: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.home, HomePosition):
            raise MissionError(f"home must be a HomePosition, got {type(self.home).__name__}")
        items = tuple(self.items)
        object.__setattr__(self, "items", items)
        object.__setattr__(self, "rally_points", tuple(self.rally_points))
        for index, item in enumerate(items):
            if not isinstance(item, MissionItem):
                raise MissionError(
                    f"items[{index}] must be a MissionItem, got {type(item).__name__}"
                )
            check_item_in_mission(item, index, self.home)
        check_jumps(items)
        for name in ("cruise_speed_m_s", "hover_speed_m_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise MissionError(f"{name} = {value} must be a speed > 0 m/s, or None")


def jump_target_index(items: tuple[MissionItem, ...], index: int) -> int:
    """Index (into items) where the DO_JUMP / DO_JUMP_TAG at ``index`` goes."""
    item = items[index]
    if item.command == MavCmd.DO_JUMP:
        return int(item.param1) - 1
    tag = int(item.param1)
    return next(
        k for k, it in enumerate(items) if it.command == MavCmd.JUMP_TAG and int(it.param1) == tag
    )


def check_jumps(items: tuple[MissionItem, ...]) -> None:
    """Every DO_JUMP goes to an item of the mission other than itself, every DO_JUMP_TAG to a
    JUMP_TAG of the mission, and every loop back flies a navigation item (else it would spin
    for ever in no time at all)."""
    tags = {int(it.param1) for it in items if it.command == MavCmd.JUMP_TAG}
    for index, item in enumerate(items):
        name = command_name(item.command)
        if item.command == MavCmd.DO_JUMP:
            target = int(item.param1)
            if not 1 <= target <= len(items) or target == item.seq:
                raise MissionError(
                    f"{name} jumps to item {target}: the mission has items 1..{len(items)} and "
                    "a jump cannot go to itself",
                    seq=item.seq,
                    field="param1",
                )
        elif item.command == MavCmd.DO_JUMP_TAG:
            if int(item.param1) not in tags:
                raise MissionError(
                    f"{name} jumps to tag {int(item.param1)}, which no "
                    f"{command_name(MavCmd.JUMP_TAG)} item of the mission carries",
                    seq=item.seq,
                    field="param1",
                )
        else:
            continue
        target = jump_target_index(items, index)
        if target < index and not any(it.command in NAV_COMMANDS for it in items[target:index]):
            raise MissionError(
                f"{name} loops back to item {items[target].seq} with no navigation item in "
                "between: the loop would run for ever without moving",
                seq=item.seq,
                field="param1",
            )


def check_item_in_mission(item: MissionItem, index: int, home: HomePosition) -> None:
    """Checks that need the item's place in the mission and the home position."""
    if item.seq != index + 1:
        raise MissionError(
            f"seq {item.seq} out of order; expected {index + 1} (home is 0, items follow "
            "as 1, 2, 3, ...)",
            seq=item.seq,
            field="seq",
        )
    if (
        item.command == MavCmd.NAV_TAKEOFF
        and item.frame in ABSOLUTE_FRAMES
        and not math.isnan(item.z)
        and item.z <= home.alt_amsl_m
    ):
        raise MissionError(
            f"takeoff altitude {item.z} m AMSL is not above home ({home.alt_amsl_m} m AMSL); "
            "give an altitude above home",
            seq=item.seq,
            field="z",
        )


# ---------------------------------------------------------------------------------------------
# Geodesy: geodetic (WGS-84) <-> local NED with its origin at home is uautopilot.geodesy
# (geodetic_to_ned, ned_to_geodetic: pymap3d on the home-altitude surface, down = -(alt - home
# alt)); the mission's users import them from here too.


@dataclass(frozen=True)
class LocalItem:
    """A mission item with its position in the local NED frame (origin at home), metres.

    north_m, east_m: None = where the vehicle is when the item starts (or no position).
    down_m: None = not given (takeoff: use MIS_TAKEOFF_ALT; loiter: current altitude) or not
        used (land, RTL, DO items).
    item: the MAVLink item it came from (its parameters in MAVLink units).
    """

    item: MissionItem
    north_m: float | None
    east_m: float | None
    down_m: float | None

    @property
    def seq(self) -> int:
        return self.item.seq

    @property
    def command(self) -> int:
        return self.item.command


@dataclass(frozen=True)
class LocalMission:
    """A mission in the local NED frame, as the navigator flies it (the planned speeds as the
    Mission gives them)."""

    home: HomePosition
    items: tuple[LocalItem, ...]
    cruise_speed_m_s: float | None = None
    hover_speed_m_s: float | None = None


_Z_USED = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_SPLINE_WAYPOINT,
    }
    | LOCATION_DO_COMMANDS
)


def _local_item(item: MissionItem, home: HomePosition) -> LocalItem:
    north = east = down = None
    if item.has_position:
        north, east, _ = geodetic_to_ned(item.x, item.y, home.alt_amsl_m, home)
    if item.command in _Z_USED and not math.isnan(item.z) and item.frame in GLOBAL_FRAMES:
        if item.frame in RELATIVE_FRAMES:
            down = -item.z
        else:
            down = -(item.z - home.alt_amsl_m)
    return LocalItem(item=item, north_m=north, east_m=east, down_m=down)


def to_local(mission: Mission) -> LocalMission:
    """Convert every item to NED metres relative to home (see LocalItem for None)."""
    if not isinstance(mission, Mission):
        raise InvalidInputError(f"to_local needs a Mission, got {type(mission).__name__}")
    return LocalMission(
        home=mission.home,
        items=tuple(_local_item(item, mission.home) for item in mission.items),
        cruise_speed_m_s=mission.cruise_speed_m_s,
        hover_speed_m_s=mission.hover_speed_m_s,
    )


def from_local(local: LocalMission) -> Mission:
    """Convert back: positions and altitudes from the local fields, the rest from ``item``.

    A None coordinate keeps the original item's value (NaN or 0 for "here"); an altitude is
    written in the original item's frame (relative: above home, global: AMSL).
    """
    items = []
    for li in local.items:
        item = li.item
        x, y, z = item.x, item.y, item.z
        if li.north_m is not None and li.east_m is not None:
            x, y, _ = ned_to_geodetic(li.north_m, li.east_m, 0.0, local.home)
        if li.down_m is not None:
            z = -li.down_m if item.frame in RELATIVE_FRAMES else local.home.alt_amsl_m - li.down_m
        items.append(
            MissionItem(
                seq=item.seq,
                frame=item.frame,
                command=item.command,
                current=item.current,
                autocontinue=item.autocontinue,
                param1=item.param1,
                param2=item.param2,
                param3=item.param3,
                param4=item.param4,
                x=x,
                y=y,
                z=z,
            )
        )
    return Mission(
        home=local.home,
        items=tuple(items),
        cruise_speed_m_s=local.cruise_speed_m_s,
        hover_speed_m_s=local.hover_speed_m_s,
    )
