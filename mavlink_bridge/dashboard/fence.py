"""The geofence and rally points as the MAVLink protocol tells them (no rerun here): the
MISSION_COUNT and MISSION_ITEM_INT of a fence (mission type 1) or rally (2) transfer to or
from the vehicle, or the mission file's geoFence and rallyPoints; drawn in the local NED frame
from the mission's ``Reference`` at home's altitude (the fence has no altitude: GF_MAX_VER_DIST
is a parameter), polygons closed and circles as 72-sided polygons."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from mavlink_bridge.dashboard.changes import INFO, FenceDrawing, Journal, Vec3
from mavlink_bridge.dashboard.mission import Reference
from mavlink_bridge.framing import mavlink
from uautopilot.mission.geofence import FenceItem, fence_from_items
from uautopilot.mission.model import GeoFence, MissionError, RallyPoint
from uautopilot.mission.rally import rally_local, rally_point_from_item

FENCE, RALLY = mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY
_CIRCLE_SIDES = 72


@dataclass
class _Transfer:
    count: int
    from_vehicle: bool
    items: dict[int, object] = field(default_factory=dict)


def fence_lines(fence: GeoFence, ref: Reference) -> tuple[list[list[Vec3]], list[list[Vec3]]]:
    """(inclusion, exclusion) closed polylines in local NED at home's altitude."""
    alt = ref.geodetic.alt_amsl_m
    inclusion: list[list[Vec3]] = []
    exclusion: list[list[Vec3]] = []
    for polygon in fence.polygons:
        line = [ref.to_local(lat, lon, alt) for lat, lon in polygon.vertices]
        (inclusion if polygon.inclusion else exclusion).append([*line, line[0]])
    for circle in fence.circles:
        n, e, d = ref.to_local(circle.lat_deg, circle.lon_deg, alt)
        r = circle.radius_m
        line = [
            (n + r * math.cos(a), e + r * math.sin(a), d)
            for a in (2 * math.pi * k / _CIRCLE_SIDES for k in range(_CIRCLE_SIDES + 1))
        ]
        (inclusion if circle.inclusion else exclusion).append(line)
    return inclusion, exclusion


def rally_points_local(points: tuple[RallyPoint, ...], ref: Reference) -> list[Vec3]:
    """Rally points in the drawing's local NED (``uautopilot.mission.rally.rally_local``
    from the reference's home, moved to where that home is drawn)."""
    n0, e0, d0 = ref.local
    return [(n + n0, e + e0, d + d0) for n, e, d in rally_local(points, ref.geodetic)]


class FenceTracker:
    """The fence and rally points known (from the options' mission, then the link); ``draw``
    (re)draws them from ``reference()`` when one is known."""

    def __init__(
        self,
        journal: Journal,
        reference: Callable[[], Reference | None],
        fence: GeoFence | None = None,
        rally: tuple[RallyPoint, ...] = (),
    ):
        self._j = journal
        self._reference = reference
        self.fence = fence if fence is not None else GeoFence()
        self.rally = tuple(rally)
        self._transfers: dict[int, _Transfer] = {}

    def on_transfer(self, kind: str, msg, from_vehicle: bool) -> None:
        """A MISSION_COUNT or MISSION_ITEM_INT of a fence or rally transfer."""
        mission_type = int(msg.mission_type)
        if kind == "MISSION_COUNT":
            self._transfers[mission_type] = _Transfer(int(msg.count), from_vehicle)
            if msg.count == 0:
                self._transfers.pop(mission_type)
            return
        up = self._transfers.get(mission_type)
        if up is None or up.from_vehicle != from_vehicle or not 0 <= msg.seq < up.count:
            return
        up.items[int(msg.seq)] = msg
        if len(up.items) < up.count:
            return
        del self._transfers[mission_type]
        wire = [up.items[s] for s in range(up.count)]
        way = "downloaded from" if from_vehicle else "uploaded to"
        try:
            if mission_type == FENCE:
                self.fence = fence_from_items(
                    [FenceItem(m.seq, m.command, m.param1, m.x / 1e7, m.y / 1e7) for m in wire]
                )
                self._j.event(f"geofence {way} the vehicle: {self.fence.shapes} shapes")
            else:
                self.rally = tuple(
                    rally_point_from_item(m.seq, m.command, m.frame, m.x / 1e7, m.y / 1e7, m.z)
                    for m in wire
                )
                self._j.event(f"rally points {way} the vehicle: {len(self.rally)}")
        except MissionError as exc:
            self._j.warn(f"a fence or rally transfer not drawn: {exc}", INFO)
            return
        self.draw()

    def draw(self) -> None:
        ref = self._reference()
        if ref is None or not (self.fence.shapes or self.rally):
            return
        inclusion, exclusion = fence_lines(self.fence, ref)
        self._j.out.append(
            FenceDrawing(self._j.now(), inclusion, exclusion, rally_points_local(self.rally, ref))
        )
