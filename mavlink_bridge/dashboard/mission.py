"""The mission as the MAVLink protocol tells it (no rerun here): the MISSION_COUNT and
MISSION_ITEM_INT of an upload to the vehicle or a download from it, assembled into items
(wire numbering; a WPL home item at seq 0 is home, not a waypoint), or the mission file of
the options; MISSION_CURRENT's item and MISSION_STATE; MISSION_ITEM_REACHED. Drawn in the
local NED frame from a ``Reference`` as waypoints and the legs home -> items in order
(RTL -> home)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from mavlink_bridge.dashboard.changes import (
    DEBUG,
    INFO,
    CurrentItem,
    Journal,
    MissionDrawing,
    Vec3,
)
from mavlink_bridge.framing import mavlink
from uautopilot.mission.model import HomePosition, Mission, geodetic_to_ned

_INT32_MAX = 0x7FFFFFFF
_GLOBAL_AMSL_FRAMES = frozenset({0, 5})  # MAV_FRAME_GLOBAL, GLOBAL_INT
_GLOBAL_TERRAIN_FRAMES = frozenset({10, 11})  # GLOBAL_TERRAIN_ALT(_INT)
_LOCAL_NED_FRAME = 1
# MAV_CMD NAV commands with a position (x, y, z) that the legs go through.
_POSITION_COMMANDS = frozenset({16, 17, 18, 19, 21, 22, 31, 82, 84, 85})
_RTL = 20
_LAND_COMMANDS = frozenset({21, 85})


def enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums.get(enum, {}).get(int(value))
    return entry.name if entry is not None else f"{enum} {int(value)}"


def command_name(command: int) -> str:
    name = enum_name("MAV_CMD", command)
    for prefix in ("MAV_CMD_NAV_", "MAV_CMD_DO_", "MAV_CMD_"):
        if name.startswith(prefix):
            return name[len(prefix) :]
    return name


@dataclass(frozen=True)
class Reference:
    """A geodetic point and where it is in the local NED frame."""

    geodetic: HomePosition
    local: Vec3
    source: str

    def to_local(self, lat: float, lon: float, alt_amsl: float) -> Vec3:
        n, e, d = geodetic_to_ned(lat, lon, alt_amsl, self.geodetic)
        return (n + self.local[0], e + self.local[1], d + self.local[2])


@dataclass(frozen=True)
class Item:
    """A mission item as the dashboard draws it (wire numbering)."""

    seq: int
    command: int
    frame: int
    lat_deg: float | None  # None: "here" (where the vehicle is) or no position
    lon_deg: float | None
    alt_m: float | None  # in the frame's reference (AMSL or above home); None: not given
    local_ned: Vec3 | None = None  # MAV_FRAME_LOCAL_NED items


def item_from_wire(msg) -> Item:
    frame, command = int(msg.frame), int(msg.command)
    z = float(msg.z)
    alt = z if math.isfinite(z) else None
    if frame == _LOCAL_NED_FRAME:
        local = (int(msg.x) / 1e4, int(msg.y) / 1e4, z if math.isfinite(z) else 0.0)
        return Item(int(msg.seq), command, frame, None, None, None, local)
    x, y = int(msg.x), int(msg.y)
    here = x == _INT32_MAX or y == _INT32_MAX or (x == 0 and y == 0)
    lat, lon = (None, None) if here else (x / 1e7, y / 1e7)
    return Item(int(msg.seq), command, frame, lat, lon, alt)


def items_from_mission(mission: Mission) -> list[Item]:
    items = []
    for item in mission.items:
        lat, lon = float(item.x), float(item.y)
        here = (math.isnan(lat) or math.isnan(lon)) or (lat == 0.0 and lon == 0.0)
        z = float(item.z)
        items.append(
            Item(
                seq=item.seq - 1,  # PX4 / MAVSDK wire numbering: the first item is seq 0
                command=int(item.command),
                frame=int(item.frame),
                lat_deg=None if here else lat,
                lon_deg=None if here else lon,
                alt_m=z if math.isfinite(z) else None,
            )
        )
    return items


def mission_points(items: list[Item], ref: Reference | None):
    """(waypoint positions, labels, leg polyline, whether an item in a terrain frame was drawn
    above home) in local NED, or None when items need a reference and there is none."""
    needs_ref = any(i.local_ned is None and i.command in _POSITION_COMMANDS for i in items)
    if ref is None and needs_ref:
        return None
    home_local = ref.local if ref is not None else (0.0, 0.0, 0.0)
    home_alt = ref.geodetic.alt_amsl_m if ref is not None else 0.0
    points, labels = [], []
    legs = [home_local]
    terrain = False
    north, east, down = home_local
    for item in items:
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
                    terrain = terrain or item.frame in _GLOBAL_TERRAIN_FRAMES
                    above_home = item.alt_m
                down = home_local[2] - above_home
        points.append((north, east, down))
        labels.append(f"{item.seq} {command_name(item.command)}")
        legs.append((north, east, down))
    return points, labels, legs, terrain


@dataclass
class _Upload:
    count: int
    items: dict[int, object] = field(default_factory=dict)
    from_vehicle: bool = False


class MissionTracker:
    """The mission's items (None: none known), the transfer under way, the current item and
    the mission state; ``draw()`` (re)draws it from ``reference()`` when one is known."""

    def __init__(
        self,
        journal: Journal,
        reference: Callable[[], Reference | None],
        items: list[Item] | None = None,
    ):
        self._j = journal
        self._reference = reference
        self.items = items
        self._upload: _Upload | None = None
        self._current: int | None = None
        self._state: int | None = None

    def on_transfer(self, kind: str, msg, from_vehicle: bool) -> None:
        """A MISSION_COUNT or MISSION_ITEM_INT of a transfer to or from the vehicle."""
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
            wire = [item_from_wire(up.items[s]) for s in range(up.count)]
            self._upload = None
            if wire and wire[0].seq == 0 and wire[0].frame == 0 and wire[0].command == 16:
                wire = wire[1:]  # a WPL home item at seq 0 (MAVProxy): home, not a waypoint
            self.items = wire
            way = "downloaded from" if from_vehicle else "uploaded to"
            self._j.event(f"mission {way} the vehicle: {len(wire)} items")
            self.draw()

    def on_current(self, msg, now_wall: float) -> None:
        j = self._j
        j.at(None)
        seq = int(msg.seq)
        state = int(getattr(msg, "mission_state", 0))
        total = int(getattr(msg, "total", 0xFFFF))
        if seq != self._current:
            if total != 0xFFFF and self._current is not None:
                j.event(f"current item {self._current} -> {seq} (of {total})")
            elif total != 0xFFFF:
                j.event(f"current item {seq} (of {total})")
            self._current = seq
            self._draw_current()
        if state != self._state and state != 0:
            if self._state is not None or state != 1:  # not "no mission" at the start
                name = enum_name("MISSION_STATE", state).removeprefix("MISSION_STATE_")
                notable = state in (4, 5)  # PAUSED, COMPLETE
                j.event(f"mission {name}", INFO if notable else DEBUG)
            self._state = state

    def on_reached(self, msg, now_wall: float) -> None:
        self._j.at(None)
        seq = int(msg.seq)
        name = ""
        if self.items is not None:
            match = [i for i in self.items if i.seq == seq]
            if match:
                name = f" ({command_name(match[0].command)})"
        self._j.event(f"reached item {seq}{name}")

    def draw(self) -> None:
        """The waypoints and legs (and the current item), if the items can be placed."""
        drawn = self._points()
        if drawn is None:
            return
        self._j.out.append(MissionDrawing(self._j.now(), *drawn))
        self._draw_current()

    def _points(self):
        if self.items is None:
            return None
        drawn = mission_points(self.items, self._reference())
        if drawn is None:
            return None
        if drawn[3]:
            self._j.warn(
                "mission items in a terrain frame are drawn above home",
                INFO,
                once_key="terrain frame",
            )
        return drawn[:3]

    def _draw_current(self) -> None:
        if self.items is None or self._current is None:
            return
        drawn = self._points()
        if drawn is None:
            return
        positioned = [i for i in self.items if i.command in _POSITION_COMMANDS]
        for item, point in zip(positioned, drawn[0], strict=True):
            if item.seq == self._current:
                self._j.out.append(CurrentItem(self._j.now(), point))
                return
