"""The geofence, in home's local NED frame (pure): where the vehicle may be, and a breach.

PX4's ``Geofence`` (src/modules/navigator/geofence.cpp) is the reference:

- Shapes: inclusion and exclusion polygons and circles (a .plan's geoFence, or the fence
  mission type's MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION 5001 / _EXCLUSION 5002 and
  MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION 5003 / _EXCLUSION 5004 items). A position is inside the
  fence when it is inside at least one inclusion shape (if there is any) and inside no
  exclusion shape, as PX4's ``isInsidePolygonOrCircle``.
- GF_MAX_HOR_DIST (horizontal distance from home) and GF_MAX_VER_DIST (height above home)
  are part of the fence too (0: no limit), as in PX4's ``checkAll``.
- A breach is the step the vehicle goes from inside to outside (PX4's commander acts once per
  violation; back inside, the next violation acts again). With ``predict`` (PX4's
  GF_PREDICT) the point checked is where the vehicle would stop: its position plus its
  braking distance ``v |v| / (2 a)`` along its velocity, so the action comes before the line.

Shapes are placed in the local frame with ``uautopilot.geodesy.north_east`` (home's tangent
plane, so also across the antimeridian and in the southern hemisphere); a point is in a
polygon by the even-odd crossing rule in that plane. Polygons are checked when the fence is
built: at least 3 vertices, finite, distinct consecutive vertices, no two edges crossing.

Where this departs from PX4: no GF_ALTMODE / GF_SOURCE choice (the one position is the
simulator's), and altitude is only bounded by GF_MAX_VER_DIST (PX4 fence polygons carry no
altitude either).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum

from uautopilot.geodesy import north_east
from uautopilot.mission.model import (
    FenceCircle,
    FencePolygon,
    GeoFence,
    HomePosition,
    MavMissionResult,
    MissionError,
)


class GeofenceAction(IntEnum):
    """GF_ACTION, PX4's numbering (4, flight termination, is not offered: PX4 keeps it behind
    a circuit breaker, and a simulated vehicle has nothing to terminate to)."""

    NONE = 0
    WARN = 1
    HOLD = 2
    RETURN = 3
    LAND = 5


class FenceCmd(IntEnum):
    """The commands of MAV_MISSION_TYPE_FENCE (1) items."""

    POLYGON_VERTEX_INCLUSION = 5001
    POLYGON_VERTEX_EXCLUSION = 5002
    CIRCLE_INCLUSION = 5003
    CIRCLE_EXCLUSION = 5004


_VERTEX = (FenceCmd.POLYGON_VERTEX_INCLUSION, FenceCmd.POLYGON_VERTEX_EXCLUSION)
_CIRCLE = (FenceCmd.CIRCLE_INCLUSION, FenceCmd.CIRCLE_EXCLUSION)


@dataclass(frozen=True)
class FenceItem:
    """One fence item as the mission protocol carries it (seq: its wire number).

    A polygon vertex: param1 = the polygon's vertex count (every vertex of one polygon says
    the same). A circle: param1 = radius in m. lat_deg, lon_deg: the vertex or the centre.
    """

    seq: int
    command: int
    param1: float
    lat_deg: float
    lon_deg: float


def fence_from_items(items: Sequence[FenceItem]) -> GeoFence:
    """The GeoFence a list of fence items describes (raises MissionError naming the item).

    Vertices come in runs of param1 vertices of one kind (PX4's rule); a run cut short, a
    vertex count that changes within a run, or a count below 3 is refused.
    """
    polygons: list[FencePolygon] = []
    circles: list[FenceCircle] = []
    k = 0
    while k < len(items):
        it = items[k]
        if it.command in _CIRCLE:
            inclusion = it.command == FenceCmd.CIRCLE_INCLUSION
            try:
                circles.append(FenceCircle(it.lat_deg, it.lon_deg, it.param1, inclusion))
            except MissionError as exc:
                raise MissionError(
                    f"{exc.detail} (param1 is the radius)", seq=it.seq, field="param1"
                ) from None
            k += 1
            continue
        if it.command not in _VERTEX:
            raise MissionError(
                f"command {it.command} is not a fence item; use 5001/5002 (polygon vertex, "
                "inclusion/exclusion) or 5003/5004 (circle)",
                seq=it.seq,
                field="command",
                result=MavMissionResult.UNSUPPORTED,
            )
        count = it.param1
        if not (math.isfinite(count) and count == int(count) and count >= 3):
            raise MissionError(
                f"polygon vertex param1 = {count:g}: give the polygon's vertex count (>= 3)",
                seq=it.seq,
                field="param1",
            )
        run = items[k : k + int(count)]
        for v in run:
            if v.command != it.command or v.param1 != count:
                raise MissionError(
                    f"polygon starting at item {it.seq} has {int(count)} vertices "
                    f"(param1) but item {v.seq} is command {v.command} with param1 "
                    f"{v.param1:g}; every vertex of a polygon repeats its kind and count",
                    seq=v.seq,
                    field="param1",
                )
        if len(run) < count:
            raise MissionError(
                f"polygon starting at item {it.seq} has {int(count)} vertices (param1) but "
                f"the fence ends after {len(run)}",
                seq=it.seq,
                field="param1",
            )
        polygon = FencePolygon(
            tuple((v.lat_deg, v.lon_deg) for v in run),
            inclusion=it.command == FenceCmd.POLYGON_VERTEX_INCLUSION,
        )
        try:
            check_polygon(polygon)
        except MissionError as exc:
            raise MissionError(exc.detail, seq=it.seq, field="x") from None
        polygons.append(polygon)
        k += int(count)
    return GeoFence(polygons=tuple(polygons), circles=tuple(circles))


def fence_to_items(fence: GeoFence) -> list[FenceItem]:
    """The fence items of ``fence``, polygons first (the inverse of ``fence_from_items``)."""
    out: list[FenceItem] = []
    for polygon in fence.polygons:
        command = _VERTEX[0] if polygon.inclusion else _VERTEX[1]
        n = float(len(polygon.vertices))
        out += [FenceItem(len(out) + j, command, n, lat, lon) for j, (lat, lon) in
                enumerate(polygon.vertices)]  # fmt: skip
    for circle in fence.circles:
        command = _CIRCLE[0] if circle.inclusion else _CIRCLE[1]
        out.append(FenceItem(len(out), command, circle.radius_m, circle.lat_deg, circle.lon_deg))
    return out


def _plane(polygon: FencePolygon) -> list[tuple[float, float]]:
    """The vertices in the tangent plane at the first vertex (north, east in m)."""
    lat0, lon0 = polygon.vertices[0]
    origin = HomePosition(lat_deg=lat0, lon_deg=lon0, alt_amsl_m=0.0)
    return [north_east(lat, lon, origin) for lat, lon in polygon.vertices]


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segments_cross(p1, p2, q1, q2) -> bool:
    """True if segments p1p2 and q1q2 intersect (touching included)."""
    d1, d2 = _cross(q1, q2, p1), _cross(q1, q2, p2)
    d3, d4 = _cross(p1, p2, q1), _cross(p1, p2, q2)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and 0 not in (d1, d2, d3, d4):
        return True

    def on(a, b, c) -> bool:  # c on segment ab, given collinear
        return min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= c[1] <= max(
            a[1], b[1]
        )

    return (
        (d1 == 0 and on(q1, q2, p1))
        or (d2 == 0 and on(q1, q2, p2))
        or (d3 == 0 and on(p1, p2, q1))
        or (d4 == 0 and on(p1, p2, q2))
    )


def check_polygon(polygon: FencePolygon) -> None:
    """MissionError if the polygon is not a simple polygon: repeated consecutive vertices,
    zero area, or two edges that cross (O(n^2): fences have tens of vertices)."""
    pts = _plane(polygon)
    n = len(pts)
    for k in range(n):
        a, b = pts[k], pts[(k + 1) % n]
        if math.dist(a, b) < 1e-3:
            raise MissionError(
                f"fence polygon vertices {k + 1} and {(k + 1) % n + 1} are the same point; "
                "remove the repeated vertex"
            )
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # adjacent through the closing edge
            if _segments_cross(pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n]):
                raise MissionError(
                    f"fence polygon edges {i + 1}-{i + 2} and {j + 1}-{(j + 1) % n + 1} cross; "
                    "give the vertices in order around the polygon"
                )
    area = 0.5 * sum(_cross((0.0, 0.0), pts[k], pts[(k + 1) % n]) for k in range(n))
    if abs(area) < 1e-3:
        raise MissionError("fence polygon has no area (its vertices are on one line)")


def inside_polygon(north: float, east: float, vertices: Sequence[tuple[float, float]]) -> bool:
    """Even-odd rule: is (north, east) inside the polygon of local (north, east) vertices?"""
    inside = False
    n = len(vertices)
    for k in range(n):
        (n1, e1), (n2, e2) = vertices[k], vertices[k - 1]
        if (e1 > east) != (e2 > east) and north < n1 + (east - e1) * (n2 - n1) / (e2 - e1):
            inside = not inside
    return inside


@dataclass(frozen=True)
class _Shape:
    name: str
    inclusion: bool
    vertices: tuple[tuple[float, float], ...] = ()
    centre: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0

    def contains(self, north: float, east: float) -> bool:
        if self.vertices:
            return inside_polygon(north, east, self.vertices)
        return math.hypot(north - self.centre[0], east - self.centre[1]) <= self.radius_m


class LocalFence:
    """A GeoFence placed around ``home``, with GF_MAX_HOR_DIST / GF_MAX_VER_DIST (m, 0: none).

    ``violation(n, e, d)`` names why a local NED point is outside (None: inside);
    ``contains`` is its yes/no. Every polygon is checked (``check_polygon``) on the way in.
    """

    def __init__(
        self,
        fence: GeoFence,
        home: HomePosition,
        *,
        max_hor_dist_m: float = 0.0,
        max_ver_dist_m: float = 0.0,
    ) -> None:
        self.fence = fence
        self.home = home
        self.max_hor_dist_m = float(max_hor_dist_m)
        self.max_ver_dist_m = float(max_ver_dist_m)
        shapes = []
        for k, polygon in enumerate(fence.polygons, start=1):
            check_polygon(polygon)
            kind = "inclusion" if polygon.inclusion else "exclusion"
            verts = tuple(north_east(lat, lon, home) for lat, lon in polygon.vertices)
            shapes.append(_Shape(f"{kind} polygon {k}", polygon.inclusion, vertices=verts))
        for k, circle in enumerate(fence.circles, start=1):
            kind = "inclusion" if circle.inclusion else "exclusion"
            centre = north_east(circle.lat_deg, circle.lon_deg, home)
            name = f"{kind} circle {k} ({circle.radius_m:g} m)"
            shapes.append(_Shape(name, circle.inclusion, centre=centre, radius_m=circle.radius_m))
        self.shapes = tuple(shapes)
        self._inclusions = tuple(s for s in shapes if s.inclusion)
        self._exclusions = tuple(s for s in shapes if not s.inclusion)

    @property
    def active(self) -> bool:
        """Anything to check: a shape or a distance limit."""
        return bool(self.shapes) or self.max_hor_dist_m > 0 or self.max_ver_dist_m > 0

    def violation(self, north: float, east: float, down: float) -> str | None:
        """Why the point is outside the fence, or None if it is inside."""
        distance = math.hypot(north, east)
        if 0 < self.max_hor_dist_m < distance:
            return f"{distance:.0f} m from home, over GF_MAX_HOR_DIST {self.max_hor_dist_m:g} m"
        return self.height_violation(down) or self.shape_violation(north, east)

    def height_violation(self, down: float) -> str | None:
        """Why a point ``down`` m below home is too high (GF_MAX_VER_DIST), or None."""
        if 0 < self.max_ver_dist_m < -down:
            return f"{-down:.0f} m above home, over GF_MAX_VER_DIST {self.max_ver_dist_m:g} m"
        return None

    def shape_violation(self, north: float, east: float) -> str | None:
        """Why the point is outside the fence's shapes (not its distance limits), or None."""
        for shape in self._exclusions:
            if shape.contains(north, east):
                return f"inside {shape.name}"
        if self._inclusions and not any(s.contains(north, east) for s in self._inclusions):
            names = ", ".join(s.name for s in self._inclusions)
            return f"outside {names}"
        return None

    def contains(self, position_ned: Iterable[float]) -> bool:
        """True if the local NED point (m) is inside the fence."""
        n, e, d = (float(v) for v in position_ned)
        return self.violation(n, e, d) is None


@dataclass(frozen=True)
class Breach:
    """A new fence violation: why, and whether it was the predicted stopping point."""

    reason: str
    predicted: bool


class GeofenceMonitor:
    """Breach detection, once per violation (module docstring).

    predict: check where the vehicle would stop braking at ``brake_accel_m_s2`` (GF_PREDICT).
    ``step(position, velocity, airborne)`` returns a Breach on the step a violation starts
    (only while airborne: on the ground nothing is checked, and the state is reset).
    ``breached`` says whether the vehicle is outside now (for SYS_STATUS's health bit).
    """

    def __init__(
        self,
        fence: LocalFence,
        *,
        predict: bool = False,
        brake_accel_m_s2: float = 3.0,
        stop_distance_m: Callable[[float], float] | None = None,
    ) -> None:
        if not (math.isfinite(brake_accel_m_s2) and brake_accel_m_s2 > 0):
            raise MissionError(f"brake_accel_m_s2 = {brake_accel_m_s2}: give > 0 m/s^2")
        self.fence = fence
        self.predict = bool(predict)
        self.brake_accel_m_s2 = float(brake_accel_m_s2)
        #: the distance a vehicle at this speed needs to stop (the vehicle's own braking, e.g.
        #: its jerk-limited reference's); None: v^2 / (2 brake_accel_m_s2)
        self.stop_distance_m = stop_distance_m
        self.breached = False

    def step(
        self, position: Sequence[float], velocity: Sequence[float], airborne: bool
    ) -> Breach | None:
        if not airborne or not self.fence.active:
            self.breached = False
            return None
        n, e, d = (float(v) for v in position[:3])
        reason = self.fence.violation(n, e, d)
        predicted = False
        if reason is None and self.predict:
            vn, ve, vd = (float(v) for v in velocity[:3])
            speed = math.sqrt(vn * vn + ve * ve + vd * vd)
            if self.stop_distance_m is None:
                k = speed / (2.0 * self.brake_accel_m_s2)
            else:  # k: the stop distance over the speed, along the velocity
                k = self.stop_distance_m(speed) / speed if speed > 0.0 else 0.0
            reason = self.fence.violation(n + vn * k, e + ve * k, d + vd * k)
            predicted = reason is not None
        was, self.breached = self.breached, reason is not None
        if reason is not None and not was:
            return Breach(reason, predicted)
        return None
