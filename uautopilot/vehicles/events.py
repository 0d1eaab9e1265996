"""What a flight stack reports, whatever the vehicle: its mode, its landed and mission
states, and the events of a step.

Both stacks (``uautopilot.vehicles.quadrotor.stack`` and ``uautopilot.vehicles.f16.stack``)
speak this vocabulary, and the runtime (``mavlink_bridge.runtime``) turns it into MAVLink:
the enums' values are MAVLink's own (MAV_LANDED_STATE, MISSION_STATE) and the mode names are
those of ``mavlink_bridge.gcs.modes.FlightMode``. Navigation events (``NavEvent``) come from a
vehicle's mission navigator; guidance events (``GuidanceEvent``) from its guidance.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum, IntEnum

# --- modes and states ------------------------------------------------------------------------


class GuidanceMode(Enum):
    """What the guidance flies; the names are those of ``mavlink_bridge.gcs.modes.FlightMode``."""

    HOLD = "hold"  # hold the position; on the ground: idle (PX4 AUTO/LOITER)
    TAKEOFF = "takeoff"
    MISSION = "mission"
    RTL = "rtl"
    LAND = "land"
    OFFBOARD = "offboard"


class LandedState(IntEnum):
    """For EXTENDED_SYS_STATE; the values are MAVLink's MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class MissionState(IntEnum):
    """For MISSION_CURRENT.mission_state; the values are MAVLink's MISSION_STATE."""

    UNKNOWN = 0
    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


# --- navigation events -----------------------------------------------------------------------


@dataclass(frozen=True)
class NavEvent:
    """Something that happened this step; the runtime turns events into MAVLink messages."""


@dataclass(frozen=True)
class CurrentItemChanged(NavEvent):
    """The mission's current item is now ``seq`` (send MISSION_CURRENT)."""

    seq: int


@dataclass(frozen=True)
class ItemReached(NavEvent):
    """Item ``seq`` is done (send MISSION_ITEM_REACHED). Emitted once per item, DO items too."""

    seq: int


@dataclass(frozen=True)
class PhotoTaken(NavEvent):
    """The mission's camera took photo ``index`` (0, 1, ... in the mission): ``photo`` is the
    ``uautopilot.mission.payload.PhotoRecord`` (item, time, local NED position, trigger,
    gimbal). The runtime sends CAMERA_TRIGGER and CAMERA_IMAGE_CAPTURED."""

    photo: object
    index: int


@dataclass(frozen=True)
class Landed(NavEvent):
    """The vehicle has landed."""


@dataclass(frozen=True)
class MissionComplete(NavEvent):
    """The mission has been flown to its end and the vehicle has landed."""


@dataclass(frozen=True)
class DisarmRequested(NavEvent):
    """The navigator is done with the motors: disarm."""


# --- guidance events -------------------------------------------------------------------------


class GuidanceEvent:
    """Something the guidance itself did this step (besides the navigator's ``NavEvent``)."""


@dataclass(frozen=True)
class ModeChanged(GuidanceEvent):
    """The guidance changed the mode by itself (takeoff done, landed, offboard lost, ...):
    ``Commander.notify_mode(FlightMode[mode.name], reason)``."""

    mode: GuidanceMode
    reason: str


@dataclass(frozen=True)
class TakeoffComplete(GuidanceEvent):
    """A commanded takeoff reached its altitude (m above home); the vehicle now holds."""

    alt_m: float
