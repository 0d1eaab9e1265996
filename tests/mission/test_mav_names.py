"""The core's MAV_CMD / MAV_FRAME name table (data, no pymavlink) against pymavlink's enums."""

from pymavlink.dialects.v20 import ardupilotmega, common

from uautopilot.mission.mav_names import ARDUPILOT_CMD_NAMES, MAV_CMD_NAMES, MAV_FRAME_NAMES
from uautopilot.mission.model import MavCmd, command_name, frame_name


def _names(dialect, enum: str) -> dict[int, str]:
    return {n: e.name for n, e in dialect.enums[enum].items() if not e.name.endswith("_ENUM_END")}


def test_command_names_are_pymavlinks():
    assert MAV_CMD_NAMES == _names(common, "MAV_CMD")
    apm = _names(ardupilotmega, "MAV_CMD")
    assert ARDUPILOT_CMD_NAMES == {n: v for n, v in apm.items() if n not in MAV_CMD_NAMES}


def test_frame_names_are_pymavlinks():
    assert MAV_FRAME_NAMES == _names(common, "MAV_FRAME")


def test_every_supported_command_is_named_as_mavlink_names_it():
    for cmd in MavCmd:
        assert command_name(cmd) == f"MAV_CMD_{cmd.name} ({int(cmd)})"
    assert command_name(84) == "MAV_CMD_NAV_VTOL_TAKEOFF (84)"
    assert command_name(42) == "command 42 (not a MAVLink MAV_CMD)"
    assert frame_name(11) == "MAV_FRAME_GLOBAL_TERRAIN_ALT_INT (11)"
