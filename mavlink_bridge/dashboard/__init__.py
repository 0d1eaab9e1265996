"""MAVLink -> rerun dashboard (a package; the dashboard itself is in ``state`` for now)."""

from mavlink_bridge.dashboard.state import *  # noqa: F403
from mavlink_bridge.dashboard.state import (  # noqa: F401
    ALPHA,
    ANGLES,
    AXES,
    BODY,
    CURRENT_ITEM,
    EVENTS,
    FLIGHT,
    HOME,
    LEGS,
    LIMIT_MAX,
    LIMIT_MIN,
    MOTORS,
    NAMED,
    RATES,
    ROTORS,
    SATURATED,
    SETPOINT,
    TRAJECTORY,
    VEHICLE,
    WAYPOINTS,
    WORLD,
    attitude_path,
    position_path,
    rate_path,
)
