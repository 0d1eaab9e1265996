"""Rally points (pure): where RTL may go instead of home.

PX4's RTL with RTL_TYPE 0 (its default) returns to the closest safe destination: home or a
rally point ("safe point"), whichever is nearest to the vehicle, and lands there. A rally
point is a MAV_MISSION_TYPE_RALLY (2) item MAV_CMD_NAV_RALLY_POINT (5100), or one of a
.plan's rallyPoints; its altitude is above home in a relative frame, AMSL otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from uautopilot.geodesy import north_east
from uautopilot.mission.model import (
    RELATIVE_FRAMES,
    HomePosition,
    MavMissionResult,
    MissionError,
    RallyPoint,
)

#: MAV_CMD_NAV_RALLY_POINT
RALLY_POINT_CMD = 5100


def rally_point_from_item(
    seq: int, command: int, frame: int, lat_deg: float, lon_deg: float, alt_m: float
) -> RallyPoint:
    """A rally item as RallyPoint (MissionError naming item ``seq`` and the field at fault)."""
    if command != RALLY_POINT_CMD:
        raise MissionError(
            f"command {command} is not a rally point; use MAV_CMD_NAV_RALLY_POINT (5100)",
            seq=seq,
            field="command",
            result=MavMissionResult.UNSUPPORTED,
        )
    if not math.isfinite(alt_m):
        raise MissionError(f"rally point altitude z = {alt_m}: give a number", seq=seq, field="z")
    try:
        return RallyPoint(lat_deg, lon_deg, alt_m, frame)
    except MissionError as exc:
        raise MissionError(exc.detail, seq=seq, field="x") from None


def rally_local(
    points: Sequence[RallyPoint], home: HomePosition
) -> tuple[tuple[float, float, float], ...]:
    """The rally points as local NED (north, east, down) from ``home``, m."""
    out = []
    for p in points:
        n, e = north_east(p.lat_deg, p.lon_deg, home)
        height = p.alt_m if p.frame in RELATIVE_FRAMES else p.alt_m - home.alt_amsl_m
        out.append((n, e, -height))
    return tuple(out)


def nearest_return(
    position_ne: tuple[float, float],
    home_ne: tuple[float, float],
    rally: Sequence[tuple[float, float, float]],
) -> tuple[float, float] | None:
    """RTL_TYPE 0: the rally point nearest to the vehicle if it is nearer than home, else
    None (go home). Horizontal distances."""
    best, best_d = None, math.dist(position_ne, home_ne)
    for point in rally:
        d = math.dist(position_ne, point[:2])
        if d < best_d:
            best, best_d = (point[0], point[1]), d
    return best
