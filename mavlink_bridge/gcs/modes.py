"""PX4 flight modes as data: custom_mode encoding, base_mode flags, MAV_STATE, HEARTBEAT.

Ground stations read the flight mode of an autopilot that says MAV_AUTOPILOT_PX4 from the
HEARTBEAT's ``custom_mode``: ``custom_mode = (main << 16) | (sub << 24)`` (PX4's
``px4_custom_mode`` union: byte 2 main mode, byte 3 sub mode), and only when ``base_mode`` has
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (docs/mavlink.md §3). The sub mode is used by AUTO only; the
other main modes send sub 0.

This autopilot flies without an RC transmitter, so it supports the autonomous modes only
(``FlightMode``): HOLD, TAKEOFF, MISSION, RTL, LAND (PX4 AUTO sub modes) and OFFBOARD. READY
(AUTO/READY) is decoded so that a request for it gets a precise refusal, but it is never
entered. The manual main modes (MANUAL, ALTCTL, POSCTL, ACRO, STABILIZED) are named for
messages only.

On the ground, disarmed, a PX4 multicopter without RC reports AUTO/LOITER ("Hold" in MAVSDK and
QGroundControl); so does this autopilot (``GROUND_IDLE_MODE``). A fixed wing later uses the same
modes with MAV_TYPE_FIXED_WING.
"""

from __future__ import annotations

from enum import Enum, IntEnum

from mavlink_bridge.framing import mavlink
from uautopilot.errors import InvalidInputError

SYSTEM_ID = 1
COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1  # MAVSDK ignores an autopilot at another id
AUTOPILOT = mavlink.MAV_AUTOPILOT_PX4
MAVLINK_VERSION = 3  # HEARTBEAT.mavlink_version: the protocol version field, always 3


class Px4MainMode(IntEnum):
    """PX4_CUSTOM_MAIN_MODE (byte 2 of custom_mode)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class Px4AutoSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO (byte 3 of custom_mode, with main mode AUTO)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3  # "Hold" in MAVSDK / QGroundControl
    MISSION = 4
    RTL = 5
    LAND = 6


def encode_custom_mode(main: int, sub: int = 0) -> int:
    """custom_mode = (main << 16) | (sub << 24) (PX4's px4_custom_mode union)."""
    if not (0 <= int(main) <= 255 and 0 <= int(sub) <= 255):
        raise InvalidInputError(f"PX4 main mode {main} / sub mode {sub}: each must be in 0..255")
    return (int(main) << 16) | (int(sub) << 24)


def split_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom_mode; the low 16 bits are unused by PX4 and ignored."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


class FlightMode(Enum):
    """The flight modes of this autopilot; value = (PX4 main mode, PX4 sub mode)."""

    READY = (Px4MainMode.AUTO, Px4AutoSubMode.READY)  # decoded only, never entered
    HOLD = (Px4MainMode.AUTO, Px4AutoSubMode.LOITER)
    TAKEOFF = (Px4MainMode.AUTO, Px4AutoSubMode.TAKEOFF)
    MISSION = (Px4MainMode.AUTO, Px4AutoSubMode.MISSION)
    RTL = (Px4MainMode.AUTO, Px4AutoSubMode.RTL)
    LAND = (Px4MainMode.AUTO, Px4AutoSubMode.LAND)
    OFFBOARD = (Px4MainMode.OFFBOARD, 0)

    @property
    def main(self) -> int:
        return int(self.value[0])

    @property
    def sub(self) -> int:
        return int(self.value[1])

    @property
    def custom_mode(self) -> int:
        return encode_custom_mode(self.main, self.sub)


# The modes a ground station may ask for (DO_SET_MODE); READY is decoded but refused.
SETTABLE_MODES = frozenset(
    {
        FlightMode.HOLD,
        FlightMode.TAKEOFF,
        FlightMode.MISSION,
        FlightMode.RTL,
        FlightMode.LAND,
        FlightMode.OFFBOARD,
    }
)
GROUND_IDLE_MODE = FlightMode.HOLD

_BY_MAIN_SUB = {(m.main, m.sub): m for m in FlightMode}


def decode_mode(main: int, sub: int = 0) -> FlightMode | None:
    """The FlightMode of a PX4 (main, sub) pair, or None if this autopilot has no such mode.

    Non-AUTO main modes carry no sub mode: PX4 ignores the sub byte for them, so do we
    (OFFBOARD with any sub is OFFBOARD).
    """
    main = int(main)
    if main != Px4MainMode.AUTO:
        sub = 0
    return _BY_MAIN_SUB.get((main, int(sub)))


def decode_custom_mode(custom_mode: int) -> FlightMode | None:
    """The FlightMode of a HEARTBEAT custom_mode, or None if it is not one of ours."""
    return decode_mode(*split_custom_mode(custom_mode))


def px4_mode_name(main: int, sub: int = 0) -> str:
    """A readable name for any PX4 (main, sub) pair, for messages: "AUTO/LOITER", "POSCTL"."""
    try:
        main_name = Px4MainMode(int(main)).name
    except ValueError:
        return f"main mode {int(main)}"
    if main_name != "AUTO":
        return main_name
    try:
        return f"AUTO/{Px4AutoSubMode(int(sub)).name}"
    except ValueError:
        return f"AUTO/sub mode {int(sub)}"


# --- base_mode and MAV_STATE -----------------------------------------------------------------

_AUTO_FLAGS = (
    mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
)


def base_mode(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT base_mode as PX4 sets it.

    CUSTOM_MODE_ENABLED always (without it MAVSDK reads the mode as UNKNOWN); SAFETY_ARMED when
    armed; AUTO | GUIDED | STABILIZE for the AUTO modes and OFFBOARD (PX4's
    ``get_mavlink_navigation_mode``).
    """
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if mode.main in (Px4MainMode.AUTO, Px4MainMode.OFFBOARD):  # every FlightMode, today
        flags |= _AUTO_FLAGS
    return flags


def mav_state(armed: bool, failsafe: bool = False, ready: bool = True) -> int:
    """HEARTBEAT system_status: BOOT before the first simulator state (not ``ready``),
    CRITICAL in a failsafe, ACTIVE armed, STANDBY disarmed (as PX4)."""
    if not ready:
        return mavlink.MAV_STATE_BOOT
    if failsafe:
        return mavlink.MAV_STATE_CRITICAL
    return mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY


def heartbeat(vehicle_type: int, mode: FlightMode, armed: bool, state: int):
    """The vehicle's HEARTBEAT (send it from component 1: see ``COMPONENT_ID``).

    vehicle_type: MAV_TYPE (MAV_TYPE_QUADROTOR, MAV_TYPE_FIXED_WING); state: MAV_STATE
    (``mav_state``).
    """
    return mavlink.MAVLink_heartbeat_message(
        type=int(vehicle_type),
        autopilot=AUTOPILOT,
        base_mode=base_mode(mode, armed),
        custom_mode=mode.custom_mode,
        system_status=int(state),
        mavlink_version=MAVLINK_VERSION,
    )
