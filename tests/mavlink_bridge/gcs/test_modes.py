"""PX4 custom modes, base_mode flags, MAV_STATE and the HEARTBEAT (docs/mavlink.md §3)."""

import pytest

from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.gcs import modes
from mavlink_bridge.gcs.modes import FlightMode
from uautopilot.errors import InvalidInputError

# custom_mode = (main << 16) | (sub << 24), worked out by hand for every mode in docs/mavlink.md §3
DOCUMENTED_MODES = [
    ("MANUAL", 1, 0, 65_536, None),
    ("ALTCTL", 2, 0, 131_072, None),
    ("POSCTL", 3, 0, 196_608, None),
    ("OFFBOARD", 6, 0, 393_216, FlightMode.OFFBOARD),
    ("STABILIZED", 7, 0, 458_752, None),
    ("AUTO/READY", 4, 1, 17_039_360, FlightMode.READY),
    ("AUTO/TAKEOFF", 4, 2, 33_816_576, FlightMode.TAKEOFF),
    ("AUTO/LOITER", 4, 3, 50_593_792, FlightMode.HOLD),
    ("AUTO/MISSION", 4, 4, 67_371_008, FlightMode.MISSION),
    ("AUTO/RTL", 4, 5, 84_148_224, FlightMode.RTL),
    ("AUTO/LAND", 4, 6, 100_925_440, FlightMode.LAND),
]


@pytest.mark.parametrize(("name", "main", "sub", "custom", "mode"), DOCUMENTED_MODES)
def test_encode_decode_every_documented_mode(name, main, sub, custom, mode):
    assert modes.encode_custom_mode(main, sub) == custom
    assert modes.split_custom_mode(custom) == (main, sub)
    assert modes.decode_custom_mode(custom) is mode
    assert modes.px4_mode_name(main, sub) == name
    if mode is not None:
        assert mode.custom_mode == custom
        assert (mode.main, mode.sub) == (main, sub)


def test_sub_mode_ignored_outside_auto_and_unknown_modes():
    assert modes.decode_mode(6, 3) is FlightMode.OFFBOARD  # PX4 ignores the sub byte there
    assert modes.decode_mode(4, 0) is None
    assert modes.decode_mode(4, 9) is None
    assert modes.decode_mode(99, 0) is None
    assert modes.px4_mode_name(99) == "main mode 99"
    assert modes.px4_mode_name(4, 9) == "AUTO/sub mode 9"
    assert modes.split_custom_mode(modes.encode_custom_mode(4, 4) | 0xFFFF) == (4, 4)
    with pytest.raises(InvalidInputError, match=r"0\.\.255"):
        modes.encode_custom_mode(256, 0)


def test_settable_modes_and_ground_idle():
    assert FlightMode.READY not in modes.SETTABLE_MODES
    assert set(modes.SETTABLE_MODES) == set(FlightMode) - {FlightMode.READY}
    assert modes.GROUND_IDLE_MODE is FlightMode.HOLD


def test_base_mode_flags():
    custom, armed = 1, 128
    auto = 4 | 8 | 16  # AUTO_ENABLED | GUIDED_ENABLED | STABILIZE_ENABLED
    for mode in FlightMode:
        assert modes.base_mode(mode, armed=False) == custom | auto
        assert modes.base_mode(mode, armed=True) == custom | auto | armed


def test_mav_state():
    assert modes.mav_state(False) == mavlink.MAV_STATE_STANDBY == 3
    assert modes.mav_state(True) == mavlink.MAV_STATE_ACTIVE == 4
    assert modes.mav_state(True, failsafe=True) == mavlink.MAV_STATE_CRITICAL == 5
    assert modes.mav_state(False, ready=False) == mavlink.MAV_STATE_BOOT == 1


def test_heartbeat_fields_on_the_wire():
    msg = modes.heartbeat(mavlink.MAV_TYPE_QUADROTOR, FlightMode.MISSION, True, 4)
    mav = mavlink.MAVLink(None, srcSystem=modes.SYSTEM_ID, srcComponent=modes.COMPONENT_ID)
    hb = decode_frame(msg.pack(mav))
    assert hb.get_type() == "HEARTBEAT"
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == 2  # MAV_TYPE_QUADROTOR
    assert hb.autopilot == 12  # MAV_AUTOPILOT_PX4
    assert hb.base_mode == 1 | 4 | 8 | 16 | 128 == 157
    assert hb.custom_mode == 67_371_008
    assert hb.system_status == 4
    assert hb.mavlink_version == 3


def test_heartbeat_fixed_wing_disarmed_hold():
    hb = modes.heartbeat(mavlink.MAV_TYPE_FIXED_WING, FlightMode.HOLD, False, 3)
    assert hb.type == 1
    assert hb.base_mode == 29
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED == 0
    assert modes.decode_custom_mode(hb.custom_mode) is FlightMode.HOLD
