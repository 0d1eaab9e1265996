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
    """MAV_CMD numbers of the mission commands this autopilot flies."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    CONDITION_YAW = 115
    DO_CHANGE_SPEED = 178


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

#: Commands that carry a position (x = latitude, y = longitude, z = altitude).
POSITION_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
    }
)
#: Navigation commands: the mission waits for them to finish.
NAV_COMMANDS = POSITION_COMMANDS | {MavCmd.NAV_RETURN_TO_LAUNCH}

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


def _frame_name(frame: int) -> str:
    try:
        return f"MAV_FRAME_{MavFrame(frame).name} ({frame})"
    except ValueError:
        return str(frame)


def _cmd_name(command: int) -> str:
    try:
        return f"MAV_CMD_{MavCmd(command).name} ({command})"
    except ValueError:
        return str(command)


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
        if self.command not in POSITION_COMMANDS:
            return False
        return not _is_here(self.x, self.y)


def _is_here(lat: float, lon: float) -> bool:
    return (math.isnan(lat) and math.isnan(lon)) or (lat == 0.0 and lon == 0.0)


_SUPPORTED_CMDS = ", ".join(_cmd_name(c) for c in MavCmd)


def _validate_command(item: MissionItem) -> None:
    seq = item.seq
    try:
        cmd = MavCmd(item.command)
    except ValueError:
        raise MissionError(
            f"command {item.command} is not supported; supported: {_SUPPORTED_CMDS}",
            seq=seq,
            field="command",
        ) from None

    def fail(field: str, text: str) -> None:
        raise MissionError(text, seq=seq, field=field)

    def need(field: str, meaning: str) -> float:
        value = getattr(item, field)
        if math.isnan(value):
            fail(field, f"{field} ({meaning}) is NaN; {cmd.name} needs a number here")
        return value

    # Frame.
    if cmd in POSITION_COMMANDS:
        if item.frame not in GLOBAL_FRAMES:
            fail(
                "frame",
                f"frame {_frame_name(item.frame)} is not supported for {cmd.name}; use "
                "MAV_FRAME_GLOBAL_RELATIVE_ALT (3), MAV_FRAME_GLOBAL (0), "
                "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6) or MAV_FRAME_GLOBAL_INT (5)",
            )
    elif item.frame not in GLOBAL_FRAMES | {MavFrame.MISSION}:
        fail(
            "frame",
            f"frame {_frame_name(item.frame)} is not supported for {cmd.name}; use "
            "MAV_FRAME_MISSION (2), MAV_FRAME_GLOBAL_RELATIVE_ALT (3) or MAV_FRAME_GLOBAL (0)",
        )

    # Position.
    if cmd in POSITION_COMMANDS:
        if math.isnan(item.x) != math.isnan(item.y):
            fail(
                "x" if math.isnan(item.x) else "y",
                "only one of latitude (x) and longitude (y) is NaN; give both, or both NaN "
                "for 'where the vehicle is'",
            )
        if not math.isnan(item.x):
            _check_lat_lon(item.x, item.y, seq)

    # Parameters.
    if cmd == MavCmd.NAV_WAYPOINT:
        if item.param1 < 0:
            fail("param1", f"hold time param1 = {item.param1} s is negative; use >= 0")
        if item.param2 < 0:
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
    elif cmd == MavCmd.NAV_TAKEOFF:
        if item.frame in RELATIVE_FRAMES and item.z <= 0:
            fail(
                "z",
                f"takeoff altitude {item.z} m is not above home; give a positive altitude "
                "above home, or nan for the MIS_TAKEOFF_ALT parameter",
            )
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
class Mission:
    """A home position and the items after it (seq 1, 2, ... in order; home is seq 0).

    An empty item list is a valid mission (a file can be empty); the navigator refuses to fly it.
    """

    home: HomePosition
    items: tuple[MissionItem, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.home, HomePosition):
            raise MissionError(f"home must be a HomePosition, got {type(self.home).__name__}")
        items = tuple(self.items)
        object.__setattr__(self, "items", items)
        for index, item in enumerate(items):
            if not isinstance(item, MissionItem):
                raise MissionError(
                    f"items[{index}] must be a MissionItem, got {type(item).__name__}"
                )
            check_item_in_mission(item, index, self.home)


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
    """A mission in the local NED frame, as the navigator flies it."""

    home: HomePosition
    items: tuple[LocalItem, ...]


_Z_USED = frozenset(
    {MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TIME, MavCmd.NAV_TAKEOFF}
)


def _local_item(item: MissionItem, home: HomePosition) -> LocalItem:
    north = east = down = None
    if item.has_position:
        north, east, _ = geodetic_to_ned(item.x, item.y, home.alt_amsl_m, home)
    if item.command in _Z_USED and not math.isnan(item.z):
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
        home=mission.home, items=tuple(_local_item(item, mission.home) for item in mission.items)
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
    return Mission(home=local.home, items=tuple(items))
