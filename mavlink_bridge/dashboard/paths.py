"""The dashboard's names in a recording: its timeline and entity paths (see ``sink`` for what
each one holds). No rerun here: the sink, the layout and the controller log all name them."""

from __future__ import annotations

__all__ = [
    "ALPHA",
    "ANGLES",
    "AXES",
    "BODY",
    "CONTROLLER",
    "CURRENT_ITEM",
    "EVENTS",
    "FENCE_EXCLUSION",
    "FENCE_INCLUSION",
    "FLIGHT",
    "HOME",
    "LEGS",
    "LIMIT_MAX",
    "LIMIT_MIN",
    "MOTORS",
    "NAMED",
    "PHOTOS",
    "RALLY",
    "RATES",
    "ROTORS",
    "SATURATED",
    "SETPOINT",
    "TIMELINE",
    "TRAJECTORY",
    "VEHICLE",
    "WAYPOINTS",
    "WORLD",
    "attitude_path",
    "position_path",
    "rate_path",
]

TIMELINE = "vehicle_time"

WORLD = "world"
VEHICLE = "world/vehicle"
BODY = "world/vehicle/body"
ROTORS = "world/vehicle/rotors"
TRAJECTORY = "world/trajectory"
HOME = "world/home"
SETPOINT = "world/setpoint"
WAYPOINTS = "world/mission/waypoints"
LEGS = "world/mission/legs"
CURRENT_ITEM = "world/mission/current"
PHOTOS = "world/mission/photos"
FENCE_INCLUSION = "world/fence/inclusion"
FENCE_EXCLUSION = "world/fence/exclusion"
RALLY = "world/fence/rally"
EVENTS = "events"
AXES = ("north", "east", "down")
ANGLES = ("roll_deg", "pitch_deg", "yaw_deg")
RATES = ("p_deg_s", "q_deg_s", "r_deg_s")
MOTORS = tuple(f"plots/motors/m{i}" for i in range(1, 5))
LIMIT_MIN = "plots/motors/limit_min"
LIMIT_MAX = "plots/motors/limit_max"
SATURATED = "plots/motors/saturated"
FLIGHT = "plots/flight"
ALPHA = "plots/flight/alpha_deg"
NAMED = "plots/named"
CONTROLLER = "controller"  # ControllerLog's entities


def position_path(axis: str, kind: str = "actual") -> str:
    return f"plots/position/{axis}/{kind}"


def attitude_path(angle: str, kind: str = "actual") -> str:
    return f"plots/attitude/{angle}/{kind}"


def rate_path(rate: str, kind: str = "actual") -> str:
    return f"plots/rates/{rate}/{kind}"
