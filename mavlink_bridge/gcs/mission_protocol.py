"""The vehicle side of the MAVLink mission protocol, sans-IO (no socket, no clock).

``MissionProtocol.handle(msg, peer, now_wall)`` takes a decoded message and returns the messages
to send; ``tick(now_sim, now_wall)`` runs the upload re-request timer. Times are wall-clock
seconds given by the caller (ground stations time the protocol on their wall clock).

Upload (ground station -> vehicle): MISSION_COUNT, then the vehicle asks for each item in order
with MISSION_REQUEST_INT (never the old MISSION_REQUEST: MAVSDK refuses it), re-asking after
``request_timeout_s`` up to ``max_requests_per_item`` times (MAVSDK gives up on the 6th request
for one item and after 2.5 s without a request, so the defaults 0.3 s x 5 stay inside both).
MISSION_ITEM_INT and the legacy MISSION_ITEM (float degrees, rounded to 1e-7 deg) are accepted.
Each item is validated as it arrives (``uautopilot.mission.model``); an invalid one ends the upload
with a MISSION_ACK carrying that item's MAV_MISSION_RESULT (UNSUPPORTED_FRAME, UNSUPPORTED,
INVALID_PARAMn, ...) and a STATUSTEXT saying why. An item with a later seq than expected is
answered by re-requesting the expected one; an earlier seq (a retransmission) is ignored.
A second MISSION_COUNT from the uploader restarts the upload; one from another station while
an upload is in progress gets MISSION_ACK DENIED and a STATUSTEXT naming the uploader, and the
first upload goes on (when it times out, anyone may start one). A retransmitted last item
after the final ACK gets the same ACK again (the ACK was lost). MISSION_COUNT 0 is a clear.

Double buffer: the uploaded mission replaces the active one only when the last item has been
validated and the MISSION_ACK ACCEPTED is sent. An upload that times out, is cancelled by the
ground station (MISSION_ACK from the uploader) or fails validation leaves the previous mission
active, and a STATUSTEXT says so. ``validator`` (the runtime's vehicle check, e.g. the F-16's
``check_f16_mission``: reach, fuel, altitudes) runs on the complete mission before it is
accepted; its MissionError is the MISSION_ACK's result and the STATUSTEXT's reason.

Download: MISSION_REQUEST_LIST -> MISSION_COUNT; every MISSION_REQUEST_INT (and legacy
MISSION_REQUEST) is answered with MISSION_ITEM_INT, statelessly, so a lost message only costs
the client a retry, and a client that sends no final ACK (MAVProxy) leaves nothing pending. The
items go back exactly as they were uploaded (same wire numbering, same integers and floats).

Mission types: MAV_MISSION_TYPE_MISSION (0), _FENCE (1) and _RALLY (2), each with its own
list, uploaded, downloaded and cleared the same way (one upload at a time, of any type). Fence
items are MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION (5001 / 5002, param1 the
polygon's vertex count) and MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION (5003 / 5004,
param1 the radius), checked as a whole when the last one arrives
(``uautopilot.mission.geofence.fence_from_items``: counts, >= 3 vertices, no crossing edges);
rally items are MAV_CMD_NAV_RALLY_POINT (5100). Double-buffered like the mission: the new
fence or rally list replaces the active one only with the final MISSION_ACK ACCEPTED
(``fence`` / ``rally_points``, ``fence_version`` / ``rally_version`` change then). A mission
with an item outside the active fence is refused at upload with MAV_MISSION_DENIED and a
STATUSTEXT naming the item (PX4's feasibility check); a fence uploaded later does not unload
a mission already accepted (PX4 neither). MISSION_CLEAR_ALL with MAV_MISSION_TYPE_ALL (255)
clears all three. Partial lists (MISSION_WRITE_PARTIAL_LIST, MISSION_REQUEST_PARTIAL_LIST) are
answered MAV_MISSION_UNSUPPORTED.

Numbering. ``uautopilot.mission.model.Mission`` keeps home apart and numbers items 1..N. On the wire
two conventions arrive:
- PX4 / MAVSDK / QGroundControl-for-PX4: wire seq 0 is the first item; item seq = wire seq + 1.
- WPL uploads (MAVProxy ``wp load`` sends a QGC WPL 110 file line by line, Mission Planner,
  ArduPilot): wire seq 0 is the home position; item seq = wire seq.
Rule: wire item 0 is a WPL home item when it is MAV_CMD_NAV_WAYPOINT (16, or 0 as Mission
Planner writes home) in MAV_FRAME_GLOBAL (0) with param1..param4 all exactly 0 (no hold time,
acceptance radius, pass radius or yaw: a home line carries none; MAVSDK sends relative-altitude
frames and QGroundControl a NaN yaw, so neither matches). A PX4-numbered mission whose first
item is such a waypoint would lose that item; upload it with a NaN yaw (param4) to avoid that.
The home item is not flown and does not move the vehicle's home, which comes from the runtime
(``set_home``), as ArduPilot does; it is kept verbatim and downloaded again at wire seq 0, so a
MAVProxy ``wp load`` / ``wp save`` round trip and a MAVSDK upload / download round trip both
give back what was sent. MISSION_CURRENT, MISSION_ITEM_REACHED and MISSION_SET_CURRENT use the
wire numbering of the active mission: ``to_wire_seq`` / ``from_wire_seq`` convert.

Addressing: only messages whose target_system is ours or 0 and target_component ours or 0 are
handled; every reply carries the requester's system and component ids as its target.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.telemetry import statustext
from uautopilot.errors import InvalidInputError
from uautopilot.mission.feasibility import MAX_MISSION_ITEMS, NO_LIMITS, check_feasibility
from uautopilot.mission.geofence import FenceItem, LocalFence, fence_from_items, fence_to_items
from uautopilot.mission.model import (
    GLOBAL_FRAMES,
    GeoFence,
    HomePosition,
    MavCmd,
    MavFrame,
    MavMissionResult,
    Mission,
    MissionError,
    MissionItem,
    RallyPoint,
    check_item_in_mission,
)
from uautopilot.mission.rally import RALLY_POINT_CMD, rally_point_from_item

#: MISSION_ITEM_INT x / y value meaning "not given" (MAVLink); read as NaN.
INT32_MAX = 2**31 - 1
_UINT16_MAX = 65535

MISSION_TYPE = mavlink.MAV_MISSION_TYPE_MISSION
FENCE_TYPE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY_TYPE = mavlink.MAV_MISSION_TYPE_RALLY
_TYPES = (MISSION_TYPE, FENCE_TYPE, RALLY_TYPE)
_TYPE_NAMES = {MISSION_TYPE: "Mission", FENCE_TYPE: "Fence", RALLY_TYPE: "Rally"}
#: the most fence items and rally points an upload may have (ours: PX4 sizes them by board)
MAX_FENCE_ITEMS = 256
MAX_RALLY_POINTS = 64


def addressed_to(msg, system_id: int, component_id: int) -> bool:
    """True if ``msg`` targets this system and component (0 is broadcast, MAVLink's rule)."""
    target_system = getattr(msg, "target_system", 0)
    target_component = getattr(msg, "target_component", 0)
    return target_system in (0, system_id) and target_component in (0, component_id)


def sender_of(msg) -> tuple[int, int]:
    """(system id, component id) that sent a decoded message."""
    return (msg.get_srcSystem(), msg.get_srcComponent())


def _nan_key(value: float):
    return ("nan",) if math.isnan(value) else value


@dataclass(frozen=True, eq=False)
class WireItem:
    """One mission item as MISSION_ITEM_INT carries it (without seq and the target fields).

    x, y: the int32 fields (degrees * 1e7 in global frames; INT32_MAX = not given).
    Equality treats NaN parameters as equal (NaN means "not given").
    """

    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    @classmethod
    def from_message(cls, msg) -> WireItem:
        """From MISSION_ITEM_INT, or MISSION_ITEM (x, y in float degrees: rounded to 1e-7)."""
        if msg.get_type() == "MISSION_ITEM_INT":
            x, y = int(msg.x), int(msg.y)
        else:
            x = _legacy_coordinate(msg.x, msg.frame, "x", msg.seq)
            y = _legacy_coordinate(msg.y, msg.frame, "y", msg.seq)
        return cls(
            frame=int(msg.frame),
            command=int(msg.command),
            current=int(msg.current),
            autocontinue=int(msg.autocontinue),
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            x=x,
            y=y,
            z=float(msg.z),
        )

    def to_message(self, seq: int, target: tuple[int, int], mission_type: int = MISSION_TYPE):
        """MISSION_ITEM_INT at wire ``seq`` addressed to ``target`` (system, component)."""
        return mavlink.MAVLink_mission_item_int_message(
            target[0],
            target[1],
            seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            mission_type,
        )

    def coordinates(self) -> tuple[float, float]:
        """(x, y) as ``MissionItem`` holds them: degrees in global frames, NaN if not given."""
        scale = 1e7 if self.frame in GLOBAL_FRAMES else 1.0
        return tuple(math.nan if v == INT32_MAX else v / scale for v in (self.x, self.y))

    def to_item(self, seq: int, *, item_offset: int = 0) -> MissionItem:
        """The validated ``MissionItem`` with item number ``seq`` (raises MissionError).

        item_offset: item number minus wire seq (1 in PX4 numbering, 0 in WPL numbering): a
        DO_JUMP's param1 is a wire seq and becomes the item number it jumps to.
        """
        x, y = self.coordinates()
        param1 = self.param1
        if self.command == MavCmd.DO_JUMP:
            param1 += item_offset
        return MissionItem(
            seq=seq,
            frame=self.frame,
            command=self.command,
            current=self.current,
            autocontinue=self.autocontinue,
            param1=param1,
            param2=self.param2,
            param3=self.param3,
            param4=self.param4,
            x=x,
            y=y,
            z=self.z,
        )

    def to_fence_item(self, seq: int) -> FenceItem:
        """This fence item (its x, y read as degrees whatever the frame says)."""
        lat, lon = (math.nan if v == INT32_MAX else v / 1e7 for v in (self.x, self.y))
        return FenceItem(seq, self.command, self.param1, lat, lon)

    def to_rally_point(self, seq: int) -> RallyPoint:
        """This rally item as RallyPoint (MissionError if it is not one)."""
        lat, lon = (math.nan if v == INT32_MAX else v / 1e7 for v in (self.x, self.y))
        return rally_point_from_item(seq, self.command, self.frame, lat, lon, self.z)

    @classmethod
    def fence(cls, item: FenceItem) -> WireItem:
        """The wire form of a fence item (MAV_FRAME_GLOBAL, as QGroundControl sends them)."""
        return cls(MavFrame.GLOBAL, item.command, 0, 1, item.param1, 0.0, 0.0, 0.0,
                   round(item.lat_deg * 1e7), round(item.lon_deg * 1e7), 0.0)  # fmt: skip

    @classmethod
    def rally(cls, point: RallyPoint) -> WireItem:
        """The wire form of a rally point."""
        return cls(point.frame, RALLY_POINT_CMD, 0, 1, 0.0, 0.0, 0.0, 0.0,
                   round(point.lat_deg * 1e7), round(point.lon_deg * 1e7), point.alt_m)  # fmt: skip

    def is_home(self) -> bool:
        """True if this item, at wire seq 0, is a WPL home line (see the module docstring)."""
        return (
            self.command in (0, MavCmd.NAV_WAYPOINT)
            and self.frame == MavFrame.GLOBAL
            and (self.param1, self.param2, self.param3, self.param4) == (0.0, 0.0, 0.0, 0.0)
        )

    def _key(self) -> tuple:
        return tuple(_nan_key(v) if isinstance(v, float) else v for v in self._values())

    def _values(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, WireItem):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())


def _legacy_coordinate(value: float, frame: int, name: str, seq: int) -> int:
    if math.isnan(value):
        return INT32_MAX
    scaled = value * 1e7 if frame in GLOBAL_FRAMES else value
    if not math.isfinite(scaled) or abs(scaled) >= INT32_MAX:
        raise MissionError(f"{name} = {value} is out of range", seq=seq, field=name)
    return round(scaled)


@dataclass(frozen=True)
class SetCurrentResult:
    """What ``set_current`` did: accepted (the item exists) and the messages to send."""

    accepted: bool
    messages: list


def fence_wire(fence: GeoFence) -> list[WireItem]:
    """A GeoFence as the fence items a ground station uploads."""
    return [WireItem.fence(item) for item in fence_to_items(fence)]


def rally_wire(points) -> list[WireItem]:
    """Rally points as the rally items a ground station uploads."""
    return [WireItem.rally(p) for p in points]


@dataclass
class _Upload:
    sender: tuple[int, int]
    count: int
    wire: list[WireItem]
    items: list[MissionItem]
    mission_type: int = MISSION_TYPE
    has_home_item: bool = False
    requests: int = 0  # requests sent for the expected seq
    last_request_wall: float = 0.0

    @property
    def expected(self) -> int:
        return len(self.wire)


@dataclass(frozen=True)
class _FinalAck:
    sender: tuple[int, int]
    seq: int
    result: int
    mission_type: int = MISSION_TYPE


class MissionProtocol:
    """Mission upload / download / clear / set-current for one vehicle (see module docstring).

    system_id, component_id: ours (messages for others are ignored).
    home: the vehicle's home if already known (``set_home`` later otherwise).
    request_timeout_s: wall time before an unanswered MISSION_REQUEST_INT is sent again.
    max_requests_per_item: requests for one item before the upload is abandoned.
    max_items: the most wire items a mission upload may have (more: MAV_MISSION_NO_SPACE);
        MAX_FENCE_ITEMS and MAX_RALLY_POINTS for the other types.

    For the runtime: ``active_mission`` (None when there is no mission or no home yet),
    ``mission_version`` (changes whenever the active mission does), ``set_home``,
    ``take_requested_current`` (an item the ground station asked to fly next), the progress
    messages ``mission_current_msg`` / ``item_reached_msg``, and ``set_current`` for the
    commander's MAV_CMD_DO_SET_MISSION_CURRENT; ``fence`` / ``fence_version`` and
    ``rally_points`` / ``rally_version`` for the geofence and RTL.
    """

    HANDLES = frozenset(
        {
            "MISSION_COUNT",
            "MISSION_ITEM_INT",
            "MISSION_ITEM",
            "MISSION_REQUEST_LIST",
            "MISSION_REQUEST_INT",
            "MISSION_REQUEST",
            "MISSION_ACK",
            "MISSION_CLEAR_ALL",
            "MISSION_SET_CURRENT",
            "MISSION_WRITE_PARTIAL_LIST",
            "MISSION_REQUEST_PARTIAL_LIST",
        }
    )

    def __init__(
        self,
        *,
        system_id: int = 1,
        component_id: int = 1,
        home: HomePosition | None = None,
        request_timeout_s: float = 0.3,
        max_requests_per_item: int = 5,
        max_items: int = MAX_MISSION_ITEMS,
        validator: Callable[[Mission], None] | None = None,
    ):
        if not (isinstance(request_timeout_s, int | float) and request_timeout_s > 0):
            raise InvalidInputError(
                f"request_timeout_s = {request_timeout_s!r}: give a wall time in s > 0"
            )
        if not (isinstance(max_requests_per_item, int) and max_requests_per_item >= 1):
            raise InvalidInputError(
                f"max_requests_per_item = {max_requests_per_item!r}: give an integer >= 1"
            )
        if not (isinstance(max_items, int) and 1 <= max_items <= _UINT16_MAX):
            raise InvalidInputError(f"max_items = {max_items!r}: give an integer in [1, 65535]")
        if home is not None and not isinstance(home, HomePosition):
            raise InvalidInputError(f"home must be a HomePosition or None, got {home!r}")
        self.system_id = system_id
        self.component_id = component_id
        self.request_timeout_s = float(request_timeout_s)
        self.max_requests_per_item = max_requests_per_item
        self.max_items = max_items
        self._home = home
        self.validator = validator
        self._wire: tuple[WireItem, ...] = ()
        self._items: tuple[MissionItem, ...] = ()
        self._has_home_item = False
        self._mission: Mission | None = None
        self._version = 0
        self._upload: _Upload | None = None
        self._final_ack: _FinalAck | None = None
        self._current: int | None = None
        self._state = mavlink.MISSION_STATE_NOT_STARTED
        self._requested_current: int | None = None
        self._lists: dict[int, tuple[WireItem, ...]] = {FENCE_TYPE: (), RALLY_TYPE: ()}
        self._fence = GeoFence()
        self._rally: tuple[RallyPoint, ...] = ()
        self._list_versions = {FENCE_TYPE: 0, RALLY_TYPE: 0}

    # -- what the runtime reads -----------------------------------------------------------

    @property
    def active_mission(self) -> Mission | None:
        """The mission to fly, or None (no items, or no home position known yet)."""
        return self._mission

    @property
    def mission_version(self) -> int:
        """Increments on every accepted upload, clear, or home change that changes the mission."""
        return self._version

    @property
    def item_count(self) -> int:
        """Number of mission items (home excluded); can be > 0 while active_mission is None
        because the home is not known yet."""
        return len(self._items)

    @property
    def wire_count(self) -> int:
        """MISSION_COUNT of a download: the items plus the WPL home item if one was uploaded."""
        return len(self._wire)

    @property
    def has_home_item(self) -> bool:
        """True if the active mission came in WPL numbering (wire seq 0 = home)."""
        return self._has_home_item

    @property
    def home(self) -> HomePosition | None:
        return self._home

    @property
    def fence(self) -> GeoFence:
        """The active geofence (no shapes: none)."""
        return self._fence

    @property
    def fence_version(self) -> int:
        """Increments on every accepted fence upload or clear."""
        return self._list_versions[FENCE_TYPE]

    @property
    def rally_points(self) -> tuple[RallyPoint, ...]:
        """The active rally points."""
        return self._rally

    @property
    def rally_version(self) -> int:
        """Increments on every accepted rally upload or clear."""
        return self._list_versions[RALLY_TYPE]

    @property
    def upload_in_progress(self) -> bool:
        return self._upload is not None

    @property
    def current_seq(self) -> int | None:
        """The current item (1..N) as last reported or requested; None without a mission."""
        return self._current

    def to_wire_seq(self, seq: int) -> int:
        """Wire seq of mission item ``seq`` (1..N; 0 = home only in WPL numbering)."""
        low = 0 if self._has_home_item else 1
        if isinstance(seq, bool) or not isinstance(seq, int) or not low <= seq <= len(self._items):
            raise InvalidInputError(
                f"mission item {seq!r} does not exist: the mission has items 1..{len(self._items)}"
            )
        return seq if self._has_home_item else seq - 1

    def from_wire_seq(self, wire_seq: int) -> int:
        """Mission item number of wire ``wire_seq`` (0 = home in WPL numbering)."""
        if (
            isinstance(wire_seq, bool)
            or not isinstance(wire_seq, int)
            or not 0 <= wire_seq < len(self._wire)
        ):
            raise InvalidInputError(
                f"wire seq {wire_seq!r} does not exist: the mission has wire items "
                f"0..{len(self._wire) - 1}"
            )
        return wire_seq if self._has_home_item else wire_seq + 1

    def set_home(self, home: HomePosition) -> list:
        """The vehicle's home (origin of the local frame); rebuilds the active mission.

        Returns messages to send: a STATUSTEXT if the mission does not fit the new home (an
        absolute-altitude takeoff not above it) and was therefore cleared.
        """
        if not isinstance(home, HomePosition):
            raise InvalidInputError(f"set_home needs a HomePosition, got {home!r}")
        if home == self._home:
            return []
        self._home = home
        if not self._items:
            return []
        try:
            self._mission = Mission(home=home, items=self._items)
        except MissionError as exc:
            self._install((), (), has_home_item=False)
            return statustext(
                mavlink.MAV_SEVERITY_ERROR, f"Mission cleared: it does not fit the new home: {exc}"
            )
        self._version += 1
        return []

    def take_requested_current(self) -> int | None:
        """The item (1..N) a ground station asked to fly next, once; None if none asked."""
        seq, self._requested_current = self._requested_current, None
        return seq

    def mission_current_msg(
        self, seq: int | None = None, state: int | None = None, mission_mode: int = 0
    ):
        """MISSION_CURRENT for the progress report; records ``seq`` (1..N) and ``state``.

        state: a MISSION_STATE (NOT_STARTED, ACTIVE, PAUSED, COMPLETE); None keeps the last.
        total is the number of items (home excluded, as MAVLink asks). Without a mission:
        seq 0, total 65535, MISSION_STATE_NO_MISSION.
        """
        if seq is not None:
            self.to_wire_seq(seq)  # validates
            self._current = seq
        if state is not None:
            self._state = int(state)
        if not self._items:
            return mavlink.MAVLink_mission_current_message(
                0, _UINT16_MAX, mavlink.MISSION_STATE_NO_MISSION, mission_mode
            )
        current = self._current if self._current is not None else 1
        return mavlink.MAVLink_mission_current_message(
            self.to_wire_seq(current), len(self._items), self._state, mission_mode
        )

    def item_reached_msg(self, seq: int):
        """MISSION_ITEM_REACHED for mission item ``seq`` (1..N), in wire numbering."""
        return mavlink.MAVLink_mission_item_reached_message(self.to_wire_seq(seq))

    def set_current(self, wire_seq: int, requester: tuple[int, int] = (0, 0)) -> SetCurrentResult:
        """Make wire item ``wire_seq`` the next to fly (MISSION_SET_CURRENT, MAV_CMD 224).

        WPL numbering: wire 0 (home) means the first item, as ArduPilot reads it. Accepted:
        ``take_requested_current`` returns it and the reply is a MISSION_CURRENT with it. Not
        accepted (no mission, no such item): the reply is a STATUSTEXT and the unchanged
        MISSION_CURRENT. ``requester`` is unused on the wire (MISSION_CURRENT has no target).
        """
        del requester
        if not self._items:
            text = f"MISSION_SET_CURRENT {wire_seq}: no mission on the vehicle"
            return SetCurrentResult(False, [*self._warn(text), self.mission_current_msg()])
        if not (isinstance(wire_seq, int) and 0 <= wire_seq < len(self._wire)):
            text = (
                f"MISSION_SET_CURRENT {wire_seq}: no such item; the mission has wire items "
                f"0..{len(self._wire) - 1}"
            )
            return SetCurrentResult(False, [*self._warn(text), self.mission_current_msg()])
        seq = max(self.from_wire_seq(wire_seq), 1)
        self._current = seq
        self._requested_current = seq
        return SetCurrentResult(True, [self.mission_current_msg()])

    # -- protocol ---------------------------------------------------------------------------

    def handle(self, msg, peer, now_wall: float) -> list:
        """Messages to send in answer to ``msg`` (one of HANDLES).

        ``peer`` (the address it came from) is not used: transfers are told apart by the
        sender's system and component ids, which the replies target.
        """
        del peer
        kind = msg.get_type()
        if kind not in self.HANDLES or not addressed_to(msg, self.system_id, self.component_id):
            return []
        sender = sender_of(msg)
        if kind == "MISSION_COUNT":
            return self._on_count(msg, sender, now_wall)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._on_item(msg, sender, now_wall)
        if kind == "MISSION_REQUEST_LIST":
            return self._on_request_list(msg, sender)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._on_request(msg, sender)
        if kind == "MISSION_ACK":
            return self._on_ack(msg, sender)
        if kind == "MISSION_CLEAR_ALL":
            return self._on_clear(msg, sender)
        if kind == "MISSION_SET_CURRENT":
            return self.set_current(int(msg.seq), sender).messages
        return [
            self._ack(sender, MavMissionResult.UNSUPPORTED, getattr(msg, "mission_type", 0)),
            *self._warn(f"{kind} is not supported; transfer the whole mission"),
        ]

    def tick(self, now_sim: float, now_wall: float) -> list:
        """Re-request an unanswered item, or abandon the upload after the last retry."""
        del now_sim
        up = self._upload
        if up is None or now_wall - up.last_request_wall < self.request_timeout_s:
            return []
        if up.requests < self.max_requests_per_item:
            return [self._request(up, now_wall)]
        self._upload = None
        return [
            self._ack(up.sender, MavMissionResult.OPERATION_CANCELLED, up.mission_type),
            *self._warn(
                f"{_TYPE_NAMES[up.mission_type]} upload timed out ({self._kept(up.mission_type)})"
                f": no item {up.expected} of {up.count} after {up.requests} requests"
            ),
        ]

    # -- handlers -------------------------------------------------------------------------

    def _on_count(self, msg, sender, now_wall: float) -> list:
        mission_type = msg.mission_type
        count = int(msg.count)
        if mission_type not in _TYPES:
            return [
                self._ack(sender, MavMissionResult.UNSUPPORTED, mission_type),
                *self._warn(f"mission type {mission_type} is not supported: 0, 1 or 2"),
            ]
        name = _TYPE_NAMES[mission_type]
        busy = self._upload
        if busy is not None and busy.sender != sender:
            # another station is mid-upload: refuse the newcomer, say why, leave the first
            # transfer alone (PX4 answers a second partner the same way)
            return [
                self._ack(sender, MavMissionResult.DENIED, mission_type),
                *self._warn(
                    f"mission upload refused: system {busy.sender[0]} is uploading "
                    f"({busy.expected}/{busy.count} items); try again when it is done"
                ),
            ]
        # a MISSION_COUNT repeated before any item came (our request was lost) is no restart
        restarted = self._upload is not None and self._upload.expected > 0
        self._upload = None
        if count == 0:
            self._clear(mission_type)
            return [self._ack(sender, MavMissionResult.ACCEPTED, mission_type)]
        limit = {MISSION_TYPE: self.max_items, FENCE_TYPE: MAX_FENCE_ITEMS}.get(
            mission_type, MAX_RALLY_POINTS
        )
        if count > limit:
            return [
                self._ack(sender, MavMissionResult.NO_SPACE, mission_type),
                *self._warn(f"{name} of {count} items refused: at most {limit}"),
            ]
        self._final_ack = None
        self._upload = _Upload(
            sender=sender, count=count, wire=[], items=[], mission_type=mission_type
        )
        out = [self._request(self._upload, now_wall)]
        if restarted:
            out += statustext(mavlink.MAV_SEVERITY_INFO, f"{name} upload restarted")
        return out

    def _on_item(self, msg, sender, now_wall: float) -> list:
        up = self._upload
        seq = int(msg.seq)
        mission_type = getattr(msg, "mission_type", MISSION_TYPE)
        if up is None or sender != up.sender or mission_type != up.mission_type:
            last = self._final_ack
            if (
                up is None
                and last is not None
                and (last.sender, last.seq, last.mission_type) == (sender, seq, mission_type)
            ):
                return [self._ack(sender, last.result, mission_type)]  # our final ACK was lost
            return []
        if seq < up.expected:
            return []  # a retransmission of an item we have
        if seq > up.expected:
            if up.requests >= self.max_requests_per_item:
                return []  # tick abandons the upload
            return [self._request(up, now_wall)]
        try:
            wire = WireItem.from_message(msg)
            if mission_type == FENCE_TYPE:
                wire.to_fence_item(seq)  # the whole fence is checked at the end
            elif mission_type == RALLY_TYPE:
                wire.to_rally_point(seq)
            elif seq == 0 and wire.is_home():
                x, y = wire.coordinates()
                HomePosition(lat_deg=x, lon_deg=y, alt_amsl_m=wire.z)  # validates
                up.has_home_item = True
            else:
                offset = 0 if up.has_home_item else 1
                item = wire.to_item(seq + offset, item_offset=offset)
                if self._home is not None:
                    check_item_in_mission(item, len(up.items), self._home)
                up.items.append(item)
        except MissionError as exc:
            return self._fail(up, seq, exc)
        up.wire.append(wire)
        if up.expected < up.count:
            up.requests = 0
            return [self._request(up, now_wall)]
        return self._finish(up)

    def _finish(self, up: _Upload) -> list:
        if up.mission_type != MISSION_TYPE:
            return self._finish_list(up)
        items = tuple(up.items)
        last = up.count - 1
        if self._home is not None and items:
            try:
                mission = Mission(home=self._home, items=items)
            except MissionError as exc:
                return self._fail(up, last, exc)
            if self.validator is not None:
                try:
                    self.validator(mission)
                except MissionError as exc:  # the vehicle cannot fly it: the item and reason
                    return self._fail(up, last, exc, whole=True)
            if self._fence.shapes:
                try:  # PX4's checkGeofence: every item inside the active fence
                    check_feasibility(mission, NO_LIMITS, LocalFence(self._fence, self._home))
                except MissionError as exc:
                    return self._fail(up, last, exc, whole=True)
        self._upload = None
        self._install(tuple(up.wire), items, up.has_home_item)
        self._final_ack = _FinalAck(up.sender, last, MavMissionResult.ACCEPTED)
        note = " (home item at 0 kept for download)" if up.has_home_item else ""
        return [
            self._ack(up.sender, MavMissionResult.ACCEPTED),
            *statustext(mavlink.MAV_SEVERITY_INFO, f"Mission accepted: {len(items)} items{note}"),
        ]

    def _finish_list(self, up: _Upload) -> list:
        """The end of a fence or rally upload: checked as a whole, then made active."""
        kind, wire = up.mission_type, tuple(up.wire)
        try:
            if kind == FENCE_TYPE:
                fence = fence_from_items([w.to_fence_item(k) for k, w in enumerate(wire)])
                what = f"{fence.shapes} shapes"
            else:
                rally = tuple(w.to_rally_point(k) for k, w in enumerate(wire))
                what = f"{len(rally)} points"
        except MissionError as exc:
            return self._fail(up, exc.seq if exc.seq is not None else up.count - 1, exc)
        self._upload = None
        self._install_list(kind, wire)
        if kind == FENCE_TYPE:
            self._fence = fence
        else:
            self._rally = rally
        self._final_ack = _FinalAck(up.sender, up.count - 1, MavMissionResult.ACCEPTED, kind)
        return [
            self._ack(up.sender, MavMissionResult.ACCEPTED, kind),
            *statustext(mavlink.MAV_SEVERITY_INFO, f"{_TYPE_NAMES[kind]} accepted: {what}"),
        ]

    def _fail(self, up: _Upload, seq: int, exc: MissionError, whole: bool = False) -> list:
        self._upload = None
        result = exc.mav_mission_result
        kind = up.mission_type
        self._final_ack = _FinalAck(up.sender, seq, result, kind)
        name, kept = _TYPE_NAMES[kind], self._kept(kind)
        if whole:  # the vehicle's check of the whole mission (its text names the item)
            text = f"{name} rejected ({kept}): {exc}"
        else:
            detail = exc.detail if exc.seq is not None else str(exc)
            text = f"{name} rejected ({kept}): wire item {seq}: {detail}"
        # the reason first: a ground station that stops at the ACK has already read it
        return [*self._warn(text), self._ack(up.sender, result, kind)]

    def _on_request_list(self, msg, sender) -> list:
        mission_type = msg.mission_type
        if mission_type == MISSION_TYPE:
            count = len(self._wire)
        elif mission_type in self._lists:
            count = len(self._lists[mission_type])
        else:
            return [self._ack(sender, MavMissionResult.UNSUPPORTED, mission_type)]
        return [mavlink.MAVLink_mission_count_message(sender[0], sender[1], count, mission_type)]

    def _on_request(self, msg, sender) -> list:
        mission_type = msg.mission_type
        seq = int(msg.seq)
        if mission_type == MISSION_TYPE and seq < len(self._wire):
            return [self._wire[seq].to_message(seq, sender)]
        stored = self._lists.get(mission_type, ())
        if seq < len(stored):
            return [stored[seq].to_message(seq, sender, mission_type)]
        return [self._ack(sender, MavMissionResult.INVALID_SEQUENCE, mission_type)]

    def _on_ack(self, msg, sender) -> list:
        up = self._upload
        if up is None or sender != up.sender or msg.type == MavMissionResult.ACCEPTED:
            return []  # the end of a download, or nothing to do
        self._upload = None
        name, kept = _TYPE_NAMES[up.mission_type], self._kept(up.mission_type)
        return self._warn(
            f"{name} upload cancelled by the ground station ({kept}), result {msg.type}"
        )

    def _on_clear(self, msg, sender) -> list:
        mission_type = msg.mission_type
        every = mission_type == mavlink.MAV_MISSION_TYPE_ALL
        if mission_type not in _TYPES and not every:
            return [self._ack(sender, MavMissionResult.UNSUPPORTED, mission_type)]
        out = []
        busy = self._upload
        if busy is not None and (every or busy.mission_type == mission_type):
            if busy.sender != sender:  # the uploader is told, not ignored
                out.append(
                    self._ack(busy.sender, MavMissionResult.OPERATION_CANCELLED, busy.mission_type)
                )
                out += self._warn(f"upload of system {busy.sender[0]} cancelled: cleared")
            self._upload = None
            self._final_ack = None
        for kind in _TYPES if every else (mission_type,):
            self._clear(kind)
        return [*out, self._ack(sender, MavMissionResult.ACCEPTED, mission_type)]

    # -- helpers --------------------------------------------------------------------------

    def _install(
        self, wire: tuple[WireItem, ...], items: tuple[MissionItem, ...], has_home_item: bool
    ) -> None:
        self._wire = wire
        self._items = items
        self._has_home_item = has_home_item
        self._mission = (
            Mission(home=self._home, items=items) if items and self._home is not None else None
        )
        self._current = 1 if items else None
        self._state = mavlink.MISSION_STATE_NOT_STARTED
        self._requested_current = None
        self._version += 1

    def _install_list(self, mission_type: int, wire: tuple[WireItem, ...]) -> None:
        self._lists[mission_type] = wire
        self._list_versions[mission_type] += 1

    def _clear(self, mission_type: int = MISSION_TYPE) -> None:
        if mission_type == MISSION_TYPE:
            self._install((), (), has_home_item=False)
            return
        self._install_list(mission_type, ())
        if mission_type == FENCE_TYPE:
            self._fence = GeoFence()
        else:
            self._rally = ()

    def _kept(self, mission_type: int = MISSION_TYPE) -> str:
        if mission_type == MISSION_TYPE:
            n = len(self._items)
        else:
            n = len(self._lists[mission_type])
        name = _TYPE_NAMES[mission_type].lower()
        return f"previous {name} ({n} items) kept" if n else f"no {name} loaded"

    def _request(self, up: _Upload, now_wall: float):
        up.requests += 1
        up.last_request_wall = now_wall
        return mavlink.MAVLink_mission_request_int_message(
            up.sender[0], up.sender[1], up.expected, up.mission_type
        )

    @staticmethod
    def _ack(target: tuple[int, int], result: int, mission_type: int = MISSION_TYPE):
        return mavlink.MAVLink_mission_ack_message(target[0], target[1], int(result), mission_type)

    @staticmethod
    def _warn(text: str) -> list:
        return statustext(mavlink.MAV_SEVERITY_WARNING, text)
