"""The commander: COMMAND_LONG / COMMAND_INT, their ACKs, the mode / arming state machine,
repeat idempotence, against a fake vehicle. Messages go through pack + decode_frame so the
sender ids and the float32 rounding are those of the wire."""

import math

import numpy as np
import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.commander import FORCE_MAGIC, Commander
from mavlink_bridge.gcs.failsafe import FailsafeAction
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.offboard import OffboardReceiver
from mavlink_bridge.gcs.telemetry import LandedState, Telemetry, VehicleSnapshot
from tests.support.common import HOME
from tests.support.wire import GCS, wire

NAN = math.nan
PEER = ("127.0.0.1", 14550)


class FakeVehicle:
    """Records every call; each request_* answers from ``answers`` (default ok)."""

    def __init__(self):
        self.calls = []
        self.landed = True
        self.arm_ok = (True, "")
        self.answers = {}

    def _answer(self, name, *args):
        self.calls.append((name, *args))
        return self.answers.get(name, (True, ""))

    def is_landed(self):
        return self.landed

    def can_arm(self, force):
        self.calls.append(("can_arm", force))
        return self.arm_ok

    def set_armed(self, armed):
        self.calls.append(("set_armed", armed))

    def request_takeoff(self, alt_m):
        return self._answer("request_takeoff", alt_m)

    def request_land(self):
        return self._answer("request_land")

    def request_rtl(self):
        return self._answer("request_rtl")

    def request_hold(self):
        return self._answer("request_hold")

    def start_mission(self):
        return self._answer("start_mission")

    def request_offboard(self):
        return self._answer("request_offboard")

    def set_speed(self, speed_m_s):
        return self._answer("set_speed", speed_m_s)

    def set_mission_current(self, seq):
        return self._answer("set_mission_current", seq)

    def named(self, name):
        return [c for c in self.calls if c[0] == name]


def long(command, p=(NAN,) * 7, target=(1, 1), confirmation=0, src=GCS):
    msg = mavlink.MAVLink_command_long_message(target[0], target[1], command, confirmation, *p)
    return wire(msg, src)


def cint(command, frame, p=(NAN,) * 4, x=0, y=0, z=NAN, target=(1, 1)):
    msg = mavlink.MAVLink_command_int_message(
        target[0], target[1], frame, command, 0, 0, *p, x, y, z
    )
    return wire(msg)


def params(*given):
    """param1.. given, the rest NaN (PX4 style)."""
    return tuple(given) + (NAN,) * (7 - len(given))


@pytest.fixture
def rig():
    vehicle = FakeVehicle()
    telemetry = Telemetry()
    offboard = OffboardReceiver()
    return vehicle, telemetry, offboard, Commander(vehicle, telemetry, offboard)


def acks(out):
    return [m for m in out if m.get_type() == "COMMAND_ACK"]


def texts(out):
    """The STATUSTEXTs of ``out``, chunked ones reassembled, joined with " | "."""
    whole, last_id = [], None
    for m in out:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id != 0 and m.id == last_id:
            whole[-1] += m.text
        else:
            whole.append(m.text)
        last_id = m.id
    return " | ".join(whole)


def only_ack(out, command, result):
    (ack,) = acks(out)
    assert ack.command == command
    assert ack.result == result, texts(out)
    assert (ack.target_system, ack.target_component) == GCS  # addressed to the requester
    return ack


ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED


def arm(commander, t=0.0):
    return commander.handle(long(ARM, params(1)), PEER, t)


# --- arming --------------------------------------------------------------------------------------


def test_arm_and_disarm_on_the_ground(rig):
    vehicle, _, _, cmd = rig
    assert cmd.mode is FlightMode.HOLD and not cmd.armed
    only_ack(arm(cmd), ARM, ACCEPTED)
    assert cmd.armed
    assert vehicle.calls == [("can_arm", False), ("set_armed", True)]
    only_ack(cmd.handle(long(ARM, params(0)), PEER, 5.0), ARM, ACCEPTED)
    assert not cmd.armed
    assert vehicle.named("set_armed") == [("set_armed", True), ("set_armed", False)]


def test_arm_with_arducopter_style_zero_params(rig):
    vehicle, _, _, cmd = rig
    only_ack(cmd.handle(long(ARM, (1.0, 0, 0, 0, 0, 0, 0)), PEER, 0.0), ARM, ACCEPTED)
    assert cmd.armed
    assert vehicle.calls == [("can_arm", False), ("set_armed", True)]  # param2 0: not forced


def test_pre_arm_check_failure_is_denied_with_reason(rig):
    vehicle, _, _, cmd = rig
    vehicle.arm_ok = (False, "no simulator state yet")
    out = arm(cmd)
    only_ack(out, ARM, DENIED)
    assert "no simulator state yet" in texts(out)
    assert not cmd.armed and not vehicle.named("set_armed")


def test_no_arming_in_failsafe_unless_forced(rig):
    vehicle, _, _, cmd = rig
    cmd.apply_failsafe(FailsafeAction.HOLD)
    out = arm(cmd)
    only_ack(out, ARM, DENIED)
    assert "failsafe" in texts(out)
    out = cmd.handle(long(ARM, params(1, FORCE_MAGIC)), PEER, 0.1)
    only_ack(out, ARM, ACCEPTED)
    assert vehicle.named("can_arm") == [("can_arm", True)]
    cmd.clear_failsafe()
    assert not cmd.failsafe


def test_disarm_in_the_air_needs_force(rig):
    vehicle, _, _, cmd = rig
    arm(cmd)
    vehicle.landed = False
    out = cmd.handle(long(ARM, params(0)), PEER, 1.0)
    only_ack(out, ARM, DENIED)
    assert "in the air" in texts(out) and cmd.armed
    only_ack(cmd.handle(long(ARM, params(0, FORCE_MAGIC)), PEER, 1.1), ARM, ACCEPTED)
    assert not cmd.armed


def test_arm_param1_must_be_0_or_1(rig):
    vehicle, _, _, cmd = rig
    out = cmd.handle(long(ARM, params(NAN)), PEER, 0.0)
    only_ack(out, ARM, DENIED)
    assert "param1" in texts(out) and "nan" in texts(out)
    only_ack(cmd.handle(long(ARM, params(2.0)), PEER, 0.0), ARM, DENIED)
    assert vehicle.calls == []


# --- takeoff, land, return ----------------------------------------------------------------------


def test_takeoff_px4_flavour_uses_mis_takeoff_alt(rig):
    vehicle, _, _, cmd = rig
    arm(cmd)
    only_ack(cmd.handle(long(TAKEOFF), PEER, 1.0), TAKEOFF, ACCEPTED)
    assert vehicle.named("request_takeoff") == [("request_takeoff", None)]
    assert cmd.mode is FlightMode.TAKEOFF


@pytest.mark.parametrize(("param7", "expected"), [(12.5, 12.5), (0.0, None)])
def test_takeoff_generic_flavour_altitude(rig, param7, expected):
    vehicle, _, _, cmd = rig
    arm(cmd)
    p = (0.0,) * 6 + (param7,)
    only_ack(cmd.handle(long(TAKEOFF, p), PEER, 1.0), TAKEOFF, ACCEPTED)
    assert vehicle.named("request_takeoff") == [("request_takeoff", expected)]


def test_takeoff_refusals(rig):
    vehicle, _, _, cmd = rig
    out = cmd.handle(long(TAKEOFF), PEER, 0.0)
    only_ack(out, TAKEOFF, DENIED)
    assert "not armed" in texts(out)
    arm(cmd)
    out = cmd.handle(long(TAKEOFF, params(NAN, NAN, NAN, NAN, NAN, NAN, math.inf)), PEER, 1.0)
    only_ack(out, TAKEOFF, DENIED)
    assert "param7" in texts(out)
    only_ack(cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, -3.0)), PEER, 1.1), TAKEOFF, DENIED)
    vehicle.answers["request_takeoff"] = (False, "already flying a mission")
    out = cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, 5.0)), PEER, 1.2)
    only_ack(out, TAKEOFF, DENIED)
    assert "already flying a mission" in texts(out)
    assert cmd.mode is FlightMode.HOLD


@pytest.mark.parametrize("alt", [120.5, 1e4, 1e7, 1e20, 1e38, 3.4e38])
def test_takeoff_above_the_ceiling_is_refused_naming_it(rig, alt):
    vehicle, _, _, cmd = rig
    arm(cmd)
    out = cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, alt)), PEER, 1.0)
    only_ack(out, TAKEOFF, DENIED)
    assert "above GF_MAX_VER_DIST 120 m" in texts(out)
    out = cmd.handle(cint(TAKEOFF, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, z=alt), PEER, 1.1)
    only_ack(out, TAKEOFF, DENIED)
    assert vehicle.named("request_takeoff") == []
    cmd.max_altitude_m = 0.0  # no limit, as PX4's default
    only_ack(cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, 150.0)), PEER, 1.2), TAKEOFF, ACCEPTED)


def test_takeoff_command_int_relative_frame_only(rig):
    vehicle, _, _, cmd = rig
    arm(cmd)
    out = cmd.handle(cint(TAKEOFF, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, z=15.0), PEER, 1.0)
    only_ack(out, TAKEOFF, ACCEPTED)
    assert vehicle.named("request_takeoff") == [("request_takeoff", 15.0)]
    out = cmd.handle(cint(TAKEOFF, mavlink.MAV_FRAME_GLOBAL_INT, z=500.0), PEER, 1.1)
    only_ack(out, TAKEOFF, DENIED)
    assert "frame 5" in texts(out)


@pytest.mark.parametrize(
    ("command", "call", "mode"),
    [
        (mavlink.MAV_CMD_NAV_LAND, "request_land", FlightMode.LAND),
        (mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, "request_rtl", FlightMode.RTL),
    ],
)
def test_land_and_return(rig, command, call, mode):
    vehicle, _, _, cmd = rig
    # disarmed on the ground: nothing to do, accepted as PX4 does (MAVSDK sends RTL after a
    # mission that has already landed); the vehicle is not asked and the mode stays
    only_ack(cmd.handle(long(command), PEER, 0.0), command, ACCEPTED)
    assert vehicle.named(call) == [] and cmd.mode is FlightMode.HOLD
    vehicle.landed = False  # disarmed in the air (falling): refused
    only_ack(cmd.handle(long(command), PEER, 5.0), command, DENIED)
    vehicle.landed = True
    arm(cmd)
    vehicle.landed = False
    only_ack(cmd.handle(long(command), PEER, 1.0), command, ACCEPTED)
    assert vehicle.named(call) == [(call,)]
    assert cmd.mode is mode


# --- missions ----------------------------------------------------------------------------------


def test_mission_start(rig):
    vehicle, _, _, cmd = rig
    start = mavlink.MAV_CMD_MISSION_START
    only_ack(cmd.handle(long(start), PEER, 0.0), start, ACCEPTED)
    assert cmd.mode is FlightMode.MISSION
    assert vehicle.calls == [("start_mission",)]
    only_ack(cmd.handle(long(start, params(2.0, 0.0)), PEER, 3.0), start, ACCEPTED)
    assert vehicle.calls[1:] == [("set_mission_current", 2)]  # already in MISSION


def test_mission_start_refused_without_mission(rig):
    vehicle, _, _, cmd = rig
    vehicle.answers["start_mission"] = (False, "no mission: upload one first")
    out = cmd.handle(long(mavlink.MAV_CMD_MISSION_START), PEER, 0.0)
    only_ack(out, mavlink.MAV_CMD_MISSION_START, DENIED)
    assert "upload one first" in texts(out)
    assert cmd.mode is FlightMode.HOLD


def test_set_mission_current(rig):
    vehicle, _, _, cmd = rig
    c = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
    only_ack(cmd.handle(long(c, params(3.0)), PEER, 0.0), c, ACCEPTED)
    only_ack(cmd.handle(long(c, params(-1.0)), PEER, 0.1), c, ACCEPTED)
    only_ack(cmd.handle(long(c, params(1.5)), PEER, 0.2), c, DENIED)
    assert vehicle.calls == [("set_mission_current", 3)]


# --- DO_SET_MODE ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("main", "sub", "mode", "call"),
    [
        (4, 4, FlightMode.MISSION, "start_mission"),
        (4, 5, FlightMode.RTL, "request_rtl"),
        (4, 6, FlightMode.LAND, "request_land"),
        (4, 2, FlightMode.TAKEOFF, "request_takeoff"),
        (4, 3, FlightMode.HOLD, "request_hold"),
    ],
)
def test_set_mode_px4_modes(rig, main, sub, mode, call):
    vehicle, _, _, cmd = rig
    arm(cmd)
    vehicle.landed = False
    if mode is FlightMode.HOLD:  # start elsewhere so that HOLD is a change
        cmd.notify_mode(FlightMode.MISSION)
    out = cmd.handle(long(SET_MODE, params(129.0, main, sub)), PEER, 1.0)  # 129: custom | armed
    only_ack(out, SET_MODE, ACCEPTED)
    assert cmd.mode is mode
    assert [c[0] for c in vehicle.calls[2:]] == [call]


def test_set_mode_to_the_current_mode_is_accepted_without_action(rig):
    vehicle, _, _, cmd = rig
    only_ack(cmd.handle(long(SET_MODE, params(1.0, 4, 3)), PEER, 0.0), SET_MODE, ACCEPTED)
    assert vehicle.calls == []


def test_set_mode_refusals(rig):
    vehicle, _, _, cmd = rig
    out = cmd.handle(long(SET_MODE, params(0.0, 4, 4)), PEER, 0.0)
    only_ack(out, SET_MODE, DENIED)
    assert "CUSTOM_MODE_ENABLED" in texts(out)
    out = cmd.handle(long(SET_MODE, params(1.0, 3, 0)), PEER, 0.1)
    only_ack(out, SET_MODE, DENIED)
    assert "POSCTL" in texts(out)
    out = cmd.handle(long(SET_MODE, params(1.0, 4, 1)), PEER, 0.2)
    only_ack(out, SET_MODE, DENIED)
    assert "AUTO/READY" in texts(out)
    out = cmd.handle(long(SET_MODE, params(1.0, NAN, 4)), PEER, 0.3)
    only_ack(out, SET_MODE, DENIED)
    assert "param2" in texts(out)
    vehicle.answers["start_mission"] = (False, "mission invalid")
    out = cmd.handle(long(SET_MODE, params(1.0, 4, 4)), PEER, 0.4)
    only_ack(out, SET_MODE, DENIED)
    assert "mission invalid" in texts(out)
    assert cmd.mode is FlightMode.HOLD


def _setpoint(x=1.0, y=2.0, z=-3.0):
    msg = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, 2552, x, y, z, 0, 0, 0, 0, 0, 0, 0.5, 0
    )
    return wire(msg)


def test_offboard_only_while_setpoints_stream_and_hold_when_they_stop(rig):
    vehicle, _, offboard, cmd = rig
    out = cmd.handle(long(SET_MODE, params(1.0, 6, 0)), PEER, 0.0)
    only_ack(out, SET_MODE, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
    assert "setpoints" in texts(out) and cmd.mode is FlightMode.HOLD
    # MAVSDK: two setpoints, then the mode change ~1 ms later
    assert offboard.handle(_setpoint(), PEER, 10.000) == []
    assert offboard.handle(_setpoint(), PEER, 10.050) == []
    out = cmd.handle(long(SET_MODE, params(1.0, 6, 0)), PEER, 10.051)
    only_ack(out, SET_MODE, ACCEPTED)
    assert cmd.mode is FlightMode.OFFBOARD
    assert vehicle.calls == [("request_offboard",)]
    assert cmd.tick(1.0, 10.9) == []
    out = cmd.tick(1.0, 11.2)  # last setpoint 1.15 s ago > COM_OF_LOSS_T 1 s
    assert cmd.mode is FlightMode.HOLD
    assert vehicle.calls[-1] == ("request_hold",)
    assert "HOLD" in texts(out)


def test_entering_offboard_restarts_the_reference(rig):
    _, _, offboard, cmd = rig
    vel = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, 2503, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0.0, 0
    )
    offboard.handle(wire(vel), PEER, 0.0)
    offboard.setpoint(np.zeros(3), 0.0, 0.1)
    cmd.handle(long(SET_MODE, params(1.0, 6, 0)), PEER, 0.01)
    sp = offboard.setpoint(np.array([5.0, 0.0, -2.0]), 0.0, 0.1)
    assert sp.position_ned[0] == pytest.approx(5.1, abs=1e-12)  # integrated from here, not 0.1


# --- speed, telemetry commands, unsupported ------------------------------------------------------


def test_change_speed(rig):
    vehicle, _, _, cmd = rig
    c = mavlink.MAV_CMD_DO_CHANGE_SPEED
    only_ack(cmd.handle(long(c, params(1.0, 7.5, -1.0, 0.0)), PEER, 0.0), c, ACCEPTED)
    only_ack(cmd.handle(long(c, params(0.0, -2.0)), PEER, 0.1), c, ACCEPTED)
    only_ack(cmd.handle(long(c, params(1.0, -1.0)), PEER, 0.2), c, ACCEPTED)
    assert vehicle.calls == [("set_speed", 7.5), ("set_speed", None)]
    out = cmd.handle(long(c, params(1.0, NAN)), PEER, 0.3)
    only_ack(out, c, DENIED)
    assert "param2" in texts(out)
    only_ack(cmd.handle(long(c, params(2.0, 1.0)), PEER, 0.4), c, DENIED)
    only_ack(cmd.handle(long(c, params(1.0, 0.0)), PEER, 0.5), c, DENIED)
    assert len(vehicle.calls) == 2


def test_request_autopilot_version_two_ways(rig):
    _, _, _, cmd = rig
    req = mavlink.MAV_CMD_REQUEST_MESSAGE
    out = cmd.handle(long(req, params(148.0)), PEER, 0.0)
    only_ack(out, req, ACCEPTED)
    (version,) = [m for m in out if m.get_type() == "AUTOPILOT_VERSION"]
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    cap = mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
    out = cmd.handle(long(cap, params(1.0)), PEER, 0.1)
    only_ack(out, cap, ACCEPTED)
    assert [m.get_type() for m in out] == ["COMMAND_ACK", "AUTOPILOT_VERSION"]


def test_request_home_before_and_after_the_first_snapshot(rig):
    _, telemetry, _, cmd = rig
    req = mavlink.MAV_CMD_REQUEST_MESSAGE
    out = cmd.handle(long(req, params(242.0)), PEER, 0.0)
    only_ack(out, req, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
    telemetry.update(
        VehicleSnapshot(
            sim_time_s=0.0,
            state=np.zeros(12),
            home=HOME,
            armed=False,
            mode=FlightMode.HOLD,
            landed_state=LandedState.ON_GROUND,
            u_v2=np.zeros(4),
        )
    )
    out = cmd.handle(long(req, params(242.0)), PEER, 2.0)
    only_ack(out, req, ACCEPTED)
    (home,) = [m for m in out if m.get_type() == "HOME_POSITION"]
    assert home.latitude == 473977420
    only_ack(cmd.handle(long(req, params(12345.0)), PEER, 2.1), req, mavlink.MAV_RESULT_UNSUPPORTED)


def test_request_message_is_answered_on_every_repeat(rig):
    _, _, _, cmd = rig
    req = mavlink.MAV_CMD_REQUEST_MESSAGE
    for t in (0.0, 0.5, 1.0):
        out = cmd.handle(long(req, params(148.0)), PEER, t)
        assert [m.get_type() for m in out] == ["COMMAND_ACK", "AUTOPILOT_VERSION"]


def test_set_message_interval_is_forwarded(rig):
    _, telemetry, _, cmd = rig
    c = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    only_ack(cmd.handle(long(c, params(245.0, 200_000.0)), PEER, 0.0), c, ACCEPTED)
    assert telemetry.interval_us(245) == 200_000
    only_ack(cmd.handle(long(c, params(245.0, -1.0)), PEER, 0.1), c, ACCEPTED)
    assert telemetry.interval_us(245) == -1
    out = cmd.handle(long(c, params(245.0, math.inf)), PEER, 0.2)
    only_ack(out, c, DENIED)
    assert "param2" in texts(out)
    only_ack(cmd.handle(long(c, params(9999.0, 1e5)), PEER, 0.3), c, DENIED)


@pytest.mark.parametrize("command", [mavlink.MAV_CMD_DO_SET_SERVO, 31_000, 519])
def test_unknown_commands_are_unsupported(rig, command):
    vehicle, _, _, cmd = rig
    only_ack(
        cmd.handle(long(command, params(1.0)), PEER, 0.0), command, mavlink.MAV_RESULT_UNSUPPORTED
    )
    out = cmd.handle(cint(command, 0, params(1.0)[:4]), PEER, 0.1)
    only_ack(out, command, mavlink.MAV_RESULT_UNSUPPORTED)
    assert vehicle.calls == []


def test_commands_for_someone_else_are_ignored(rig):
    vehicle, _, _, cmd = rig
    assert cmd.handle(long(ARM, params(1), target=(2, 1)), PEER, 0.0) == []
    assert cmd.handle(long(ARM, params(1), target=(1, 154)), PEER, 0.0) == []
    assert vehicle.calls == [] and cmd.ignored_not_for_us == 2
    only_ack(cmd.handle(long(ARM, params(1), target=(0, 0)), PEER, 0.0), ARM, ACCEPTED)  # broadcast


# --- repeats -------------------------------------------------------------------------------------


def test_same_command_four_times_within_2_s_acts_once(rig):
    vehicle, _, _, cmd = rig
    arm(cmd)
    for t in (1.0, 1.5, 2.0, 2.5):  # MAVSDK: every 0.5 s, gives up at 2 s
        only_ack(cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, 8.0)), PEER, t), TAKEOFF, ACCEPTED)
    assert vehicle.named("request_takeoff") == [("request_takeoff", 8.0)]


def test_repeat_of_a_denied_command_gets_the_same_denial_without_rechecking(rig):
    vehicle, _, _, cmd = rig
    vehicle.arm_ok = (False, "no simulator state yet")
    outs = [arm(cmd, t) for t in (0.0, 0.5, 1.0, 1.5)]
    for out in outs:
        only_ack(out, ARM, DENIED)
    assert vehicle.named("can_arm") == [("can_arm", False)]
    assert texts(outs[0]) and not texts(outs[1])  # the reason once, not four times


def test_after_the_window_the_command_is_new_but_confirmation_still_repeats(rig):
    vehicle, _, _, cmd = rig
    arm(cmd)
    p = params(*(NAN,) * 6, 8.0)
    cmd.handle(long(TAKEOFF, p), PEER, 1.0)
    cmd.handle(long(TAKEOFF, p, confirmation=3), PEER, 4.0)  # a retransmission, late
    assert len(vehicle.named("request_takeoff")) == 1
    cmd.handle(long(TAKEOFF, p), PEER, 4.5)  # confirmation 0, 3.5 s later: a new command
    assert len(vehicle.named("request_takeoff")) == 2


def test_other_senders_and_other_params_are_not_repeats(rig):
    vehicle, _, _, cmd = rig
    arm(cmd)
    cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, 8.0)), PEER, 1.0)
    cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, 9.0)), PEER, 1.1)
    cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, 9.0)), ("127.0.0.1", 14540), 1.2)
    cmd.handle(long(TAKEOFF, params(*(NAN,) * 6, 9.0), src=(254, 190)), PEER, 1.3)
    assert [c[1] for c in vehicle.named("request_takeoff")] == [8.0, 9.0, 9.0, 9.0]


def test_arm_disarm_arm_within_2_s_acts_three_times(rig):
    vehicle, _, _, cmd = rig
    arm(cmd, 0.0)
    cmd.handle(long(ARM, params(0)), PEER, 0.5)
    arm(cmd, 1.0)
    assert vehicle.named("set_armed") == [
        ("set_armed", True),
        ("set_armed", False),
        ("set_armed", True),
    ]
    assert cmd.armed


def test_a_state_change_by_the_runtime_ends_the_repeat(rig):
    vehicle, _, _, cmd = rig
    arm(cmd, 0.0)
    cmd.notify_armed(False, "auto-disarm after landing")
    only_ack(arm(cmd, 0.5), ARM, ACCEPTED)
    assert cmd.armed
    assert len(vehicle.named("set_armed")) == 2


# --- failsafe and runtime notifications -----------------------------------------------------------


def test_failsafe_return_falls_back_to_land(rig):
    vehicle, _, _, cmd = rig
    arm(cmd)
    vehicle.landed = False
    vehicle.answers["request_rtl"] = (False, "no home")
    out = cmd.apply_failsafe(FailsafeAction.RETURN)
    assert cmd.failsafe and cmd.mode is FlightMode.LAND
    assert [c[0] for c in vehicle.calls[2:]] == ["request_rtl", "request_land"]
    assert "LAND" in texts(out)


@pytest.mark.parametrize(
    ("mode", "action", "calls", "after"),
    [
        (FlightMode.LAND, FailsafeAction.RETURN, [], FlightMode.LAND),
        (FlightMode.RTL, FailsafeAction.RETURN, [], FlightMode.RTL),
        (FlightMode.LAND, FailsafeAction.HOLD, [], FlightMode.LAND),
        (FlightMode.RTL, FailsafeAction.HOLD, ["request_hold"], FlightMode.HOLD),
        (FlightMode.MISSION, FailsafeAction.HOLD, ["request_hold"], FlightMode.HOLD),
        (FlightMode.OFFBOARD, FailsafeAction.LAND, ["request_land"], FlightMode.LAND),
    ],
)
def test_failsafe_in_flight_modes(rig, mode, action, calls, after):
    vehicle, _, _, cmd = rig
    arm(cmd)
    vehicle.landed = False
    cmd.notify_mode(mode)
    cmd.apply_failsafe(action)
    assert [c[0] for c in vehicle.calls[2:]] == calls
    assert cmd.mode is after and cmd.failsafe


def test_failsafe_on_the_ground_takes_no_action(rig):
    vehicle, _, _, cmd = rig
    out = cmd.apply_failsafe(FailsafeAction.LAND)
    assert cmd.failsafe and cmd.mode is FlightMode.HOLD and vehicle.calls == []
    assert "no action" in texts(out)
    assert cmd.clear_failsafe() == [] and not cmd.failsafe


def test_notify_mode(rig):
    _, _, _, cmd = rig
    out = cmd.notify_mode(FlightMode.HOLD, "takeoff complete")
    assert texts(out) == "takeoff complete"
    with pytest.raises(TypeError):
        cmd.notify_mode("HOLD")
