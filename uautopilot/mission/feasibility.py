"""Is a mission flyable from here? PX4's mission feasibility checks, for a multicopter (pure).

PX4's ``MissionFeasibilityChecker`` refuses, at upload, a mission whose first waypoint is
farther than MIS_DIST_1WP from the vehicle (default 900 m: a mission planned somewhere else,
or for another home), and items below home or above the geofence's maximum altitude. The same
checks here, run by both ``uautopilot fly`` (before the flight) and the MAVLink upload (the
quadrotor stack's ``validate``, before the MISSION_ACK), so the two never disagree:

- the first item with a position at most ``max_first_waypoint_m`` from home (0: no limit);
- every item altitude at least 0 m above home (a waypoint or loiter at -50 m was flown and the
  flight sat there until its timeout) and at most ``max_altitude_m`` above home (0: no limit);
- every item with a position at most ``max_distance_m`` from home horizontally (0: no limit;
  PX4's GF_MAX_HOR_DIST, 0 by default there and here);
- every item with a position inside the geofence, if one is given (``LocalFence``: PX4's
  ``checkGeofence`` refuses a mission with an item outside it);
- at most MAX_MISSION_ITEMS items (else MAV_MISSION_NO_SPACE).

MAX_MISSION_ITEMS is the one item limit: the MAVLink upload refuses a MISSION_COUNT above it
(``mavlink_bridge.gcs.mission_protocol``) and ``uautopilot fly`` refuses a file with more (a
5,000-item file was flown by ``fly`` and refused by ``sitl``). 2,000 is PX4's
NUM_MISSIONS_SUPPORTED on a flight controller (navigation.h: 50 on memory-constrained boards,
65,534 in PX4's own POSIX SITL); a real vehicle's limit, not the simulator's.

Every problem is listed in one MissionError, each naming the item, its command and the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uautopilot.mission.geofence import LocalFence
from uautopilot.mission.model import (
    MavCmd,
    MavMissionResult,
    Mission,
    MissionError,
    command_name,
    to_local,
)

#: the most items a mission may have, in ``fly`` and over MAVLink alike (module docstring)
MAX_MISSION_ITEMS = 2000

#: the items the vehicle flies to (a region of interest or a home may lie anywhere)
_FLOWN = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_SPLINE_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_LAND,
    }
)


@dataclass(frozen=True)
class FeasibilityLimits:
    """MIS_DIST_1WP, GF_MAX_VER_DIST and GF_MAX_HOR_DIST, metres (0: no limit)."""

    max_first_waypoint_m: float = 900.0
    max_altitude_m: float = 120.0
    max_distance_m: float = 0.0


DEFAULT_LIMITS = FeasibilityLimits()
#: no distance or altitude limit (a check of the fence alone)
NO_LIMITS = FeasibilityLimits(0.0, 0.0, 0.0)


def check_item_count(mission: Mission) -> None:
    """MissionError (MAV_MISSION_NO_SPACE) for a mission of more than MAX_MISSION_ITEMS items:
    every vehicle's check calls it (the F-16's ``check_f16_mission`` too)."""
    if len(mission.items) > MAX_MISSION_ITEMS:
        raise MissionError(
            f"mission of {len(mission.items)} items: at most {MAX_MISSION_ITEMS}; split it",
            result=MavMissionResult.NO_SPACE,
        )


def check_feasibility(
    mission: Mission, limits: FeasibilityLimits = DEFAULT_LIMITS, fence: LocalFence | None = None
) -> None:
    """Raise MissionError listing every reason ``mission`` cannot be flown from its home
    (inside ``fence``, if given: its result is then MAV_MISSION_DENIED, as PX4's)."""
    check_item_count(mission)
    problems: list[str] = []
    fenced = False
    first_seen = False
    for local in to_local(mission).items:
        item = local.item
        if item.command not in _FLOWN:
            continue
        what = f"item {item.seq} ({command_name(item.command)})"
        if local.north_m is not None and local.east_m is not None:
            distance = math.hypot(local.north_m, local.east_m)
            if not first_seen:
                first_seen = True
                if 0 < limits.max_first_waypoint_m < distance:
                    problems.append(
                        f"{what} is {distance:,.0f} m from home, over MIS_DIST_1WP "
                        f"{limits.max_first_waypoint_m:g} m (a mission planned for another "
                        "place? set the home, or raise MIS_DIST_1WP)"
                    )
            if 0 < limits.max_distance_m < distance:
                problems.append(
                    f"{what} is {distance:,.0f} m from home, over GF_MAX_HOR_DIST "
                    f"{limits.max_distance_m:g} m"
                )
        if fence is not None and local.north_m is not None and local.east_m is not None:
            reason = fence.shape_violation(local.north_m, local.east_m)
            if reason is not None:
                fenced = True
                problems.append(f"{what} is outside the geofence: {reason}")
        if local.down_m is not None:
            height = -local.down_m
            if height < 0:
                problems.append(f"{what} is {-height:g} m below home; give an altitude >= 0")
            elif 0 < limits.max_altitude_m < height:
                problems.append(
                    f"{what} is {height:,.0f} m above home, over GF_MAX_VER_DIST "
                    f"{limits.max_altitude_m:g} m"
                )
    if problems:
        shown = problems[:5] + ([f"and {len(problems) - 5} more"] if len(problems) > 5 else [])
        raise MissionError(
            "mission not flyable from its home: " + "; ".join(shown),
            result=MavMissionResult.DENIED if fenced else None,
        )
