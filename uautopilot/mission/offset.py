"""One mission for several vehicles: the mission moved with each vehicle's spawn point.

PX4's multi-vehicle SITL spawns instance i a few metres from the others (Gazebo's
``sitl_multiple_run.sh`` puts it at y = 3 i m in the world's ENU frame, i.e. 3 i m north) and
each instance takes its spawn point as home. Flying "one mission with per-vehicle offsets"
therefore means every vehicle flies the same local path from its own home: the home, every
positioned item, the geofence and the rally points all move by the same north/east offset, so
the mission in each vehicle's local NED frame is the original one (to the geodesy's round trip,
micrometres), and the vehicles never share a point of their paths.

Altitudes do not change: the offset is horizontal, the home altitude stays, so relative and
AMSL altitudes keep their meaning.
"""

from __future__ import annotations

import dataclasses
import math

from uautopilot.errors import InvalidInputError
from uautopilot.geodesy import geodetic_to_ned, ned_to_geodetic
from uautopilot.mission.model import (
    FenceCircle,
    FencePolygon,
    GeoFence,
    HomePosition,
    LocalMission,
    Mission,
    RallyPoint,
    from_local,
    to_local,
)

#: metres north between neighbouring vehicles, as PX4's Gazebo multi-vehicle script spawns them
VEHICLE_SPACING_M = 3.0


def offset_mission(mission: Mission, north_m: float, east_m: float) -> Mission:
    """``mission`` flown from a home ``north_m``/``east_m`` metres from its own (see the module
    docstring): the same path in the new home's local frame."""
    if not isinstance(mission, Mission):
        raise InvalidInputError(f"offset_mission needs a Mission, got {type(mission).__name__}")
    for name, value in (("north_m", north_m), ("east_m", east_m)):
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not (number and math.isfinite(value)):
            raise InvalidInputError(f"offset {name} = {value!r}: give a finite number of metres")
    if north_m == 0.0 and east_m == 0.0:
        return mission
    old = mission.home
    lat, lon, _ = ned_to_geodetic(float(north_m), float(east_m), 0.0, old)
    new = HomePosition(lat_deg=lat, lon_deg=lon, alt_amsl_m=old.alt_amsl_m)

    def moved(lat_deg: float, lon_deg: float) -> tuple[float, float]:
        n, e, _ = geodetic_to_ned(lat_deg, lon_deg, old.alt_amsl_m, old)
        la, lo, _ = ned_to_geodetic(n, e, 0.0, new)
        return la, lo

    local = to_local(mission)
    items = from_local(
        LocalMission(
            home=new,
            items=local.items,
            cruise_speed_m_s=local.cruise_speed_m_s,
            hover_speed_m_s=local.hover_speed_m_s,
        )
    ).items
    fence = GeoFence(
        polygons=tuple(
            FencePolygon(tuple(moved(*v) for v in p.vertices), p.inclusion)
            for p in mission.fence.polygons
        ),
        circles=tuple(
            FenceCircle(*moved(c.lat_deg, c.lon_deg), c.radius_m, c.inclusion)
            for c in mission.fence.circles
        ),
    )
    rally = tuple(
        RallyPoint(*moved(r.lat_deg, r.lon_deg), r.alt_m, r.frame) for r in mission.rally_points
    )
    return dataclasses.replace(mission, home=new, items=items, fence=fence, rally_points=rally)


def fleet_missions(missions: list[Mission], vehicles: int) -> list[Mission]:
    """The mission of each of ``vehicles`` vehicles: one mission each as given, or one mission
    for all, vehicle i's moved ``i * VEHICLE_SPACING_M`` north (PX4's spawn spacing)."""
    if isinstance(vehicles, bool) or not isinstance(vehicles, int) or vehicles < 1:
        raise InvalidInputError(f"vehicles = {vehicles!r}: give a whole number >= 1")
    if len(missions) == vehicles:
        return list(missions)
    if len(missions) == 1:
        return [offset_mission(missions[0], i * VEHICLE_SPACING_M, 0.0) for i in range(vehicles)]
    raise InvalidInputError(
        f"{len(missions)} missions for {vehicles} vehicles: give one mission (each vehicle flies "
        f"it from its own spawn point, {VEHICLE_SPACING_M:g} m apart) or one per vehicle"
    )
