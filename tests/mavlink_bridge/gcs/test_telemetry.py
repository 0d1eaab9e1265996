"""Telemetry: rates on simulation time, SET_MESSAGE_INTERVAL / REQUEST_MESSAGE, the builders
(GLOBAL_POSITION_INT against pymap3d, SYS_STATUS health bits, motor outputs), STATUSTEXT."""

import math

import numpy as np
import pymap3d
import pytest
from scipy.spatial.transform import Rotation

from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.gcs import telemetry as tm
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.telemetry import (
    LandedState,
    MissionState,
    Telemetry,
    VehicleSnapshot,
)
from tests.support.common import HOME
from uautopilot.errors import InvalidInputError

ATT = mavlink.MAVLINK_MSG_ID_ATTITUDE
HB = mavlink.MAVLINK_MSG_ID_HEARTBEAT
GPI = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT


def snapshot(t=0.0, state=None, **changes):
    fields = dict(
        sim_time_s=t,
        state=np.zeros(12) if state is None else state,
        home=HOME,
        armed=False,
        mode=FlightMode.HOLD,
        landed_state=LandedState.ON_GROUND,
        u_v2=np.zeros(4),
    )
    fields.update(changes)
    return VehicleSnapshot(**fields)


def on_wire(msg):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return decode_frame(msg.pack(mav))


def run(telemetry, seconds, dt=0.004, wall_speed=20.0, t0=0.0):
    """Tick at 1/dt Hz of sim time for ``seconds``; wall time runs ``wall_speed`` x slower."""
    out = []
    for k in range(round(seconds / dt)):
        t = t0 + k * dt
        telemetry.update(snapshot(t))
        out += telemetry.tick(t, t / wall_speed)
    return out


def count(out, name):
    return sum(1 for m in out if m.get_type() == name)


# --- rates ---------------------------------------------------------------------------------------


def test_50_hz_over_10_s_of_sim_time_gives_500_messages():
    telemetry = Telemetry(rates_hz={ATT: 50.0})
    out = run(telemetry, 10.0)
    assert abs(count(out, "ATTITUDE") - 500) <= 1
    assert abs(count(out, "GLOBAL_POSITION_INT") - 100) <= 1  # the 10 Hz default
    assert abs(count(out, "SYS_STATUS") - 10) <= 1


def test_rates_follow_sim_time_not_wall_time():
    fast, slow = Telemetry(rates_hz={ATT: 50.0}), Telemetry(rates_hz={ATT: 50.0})
    assert count(run(fast, 4.0, wall_speed=100.0), "ATTITUDE") == count(
        run(slow, 4.0, wall_speed=0.5), "ATTITUDE"
    )


def test_set_message_interval_changes_the_rate_and_minus_one_disables():
    telemetry = Telemetry(rates_hz={ATT: 50.0})
    assert telemetry.set_message_interval(ATT, 100_000) == (mavlink.MAV_RESULT_ACCEPTED, "")
    assert telemetry.interval_us(ATT) == 100_000
    assert abs(count(run(telemetry, 10.0), "ATTITUDE") - 100) <= 1
    assert telemetry.set_message_interval(ATT, -1)[0] == mavlink.MAV_RESULT_ACCEPTED
    assert telemetry.interval_us(ATT) == -1
    assert count(run(telemetry, 5.0, t0=10.0), "ATTITUDE") == 0
    assert telemetry.set_message_interval(ATT, 0)[0] == mavlink.MAV_RESULT_ACCEPTED  # default
    assert telemetry.interval_us(ATT) == 20_000
    assert abs(count(run(telemetry, 2.0, t0=15.0), "ATTITUDE") - 100) <= 1


def test_set_message_interval_refusals():
    telemetry = Telemetry()
    result, reason = telemetry.set_message_interval(9999, 100_000)
    assert result == mavlink.MAV_RESULT_DENIED and "not streamed" in reason
    assert telemetry.set_message_interval(HB, -1)[0] == mavlink.MAV_RESULT_DENIED
    assert telemetry.set_message_interval(ATT, -5)[0] == mavlink.MAV_RESULT_DENIED
    for huge in (60_000_001, 1e38):  # a stream stopped in all but name
        result, reason = telemetry.set_message_interval(ATT, huge)
        assert result == mavlink.MAV_RESULT_DENIED and "give -1 to stop" in reason
    assert telemetry.set_message_interval(ATT, 60_000_000)[0] == mavlink.MAV_RESULT_ACCEPTED
    assert telemetry.set_message_interval(HB, 2_000_000)[0] == mavlink.MAV_RESULT_DENIED
    assert telemetry.interval_us(9999) == 0  # MESSAGE_INTERVAL: not available


def test_bad_configured_rates_are_refused():
    with pytest.raises(InvalidInputError, match="ATTITUDE"):
        Telemetry(rates_hz={ATT: -1.0})
    with pytest.raises(InvalidInputError, match="not a streamed message"):
        Telemetry(rates_hz={9999: 1.0})


def test_a_stream_due_twice_between_ticks_is_sent_once():
    telemetry = Telemetry(rates_hz={ATT: 50.0})
    out = run(telemetry, 10.0, dt=0.1)  # 10 Hz ticks
    assert count(out, "ATTITUDE") == 100


def test_heartbeat_1_hz_of_sim_time_and_at_least_1_hz_of_wall_time():
    telemetry = Telemetry()
    assert count(run(telemetry, 10.0, wall_speed=20.0), "HEARTBEAT") == 10
    # the simulation stalls at t = 10 s: wall time still gets its heartbeat every second
    beats = []
    for k in range(51):
        wall = 0.5 + k * 0.1
        beats += [wall for m in telemetry.tick(10.0, wall) if m.get_type() == "HEARTBEAT"]
    assert beats == pytest.approx([0.5, 1.5, 2.5, 3.5, 4.5, 5.5], abs=0.11)  # 0.5: sim t = 10


def test_heartbeat_at_once_when_mode_or_arming_changes():
    telemetry = Telemetry()
    telemetry.update(snapshot(0.0))
    assert count(telemetry.tick(0.0, 0.0), "HEARTBEAT") == 1
    telemetry.update(snapshot(0.1))
    assert count(telemetry.tick(0.1, 0.1), "HEARTBEAT") == 0
    telemetry.update(snapshot(0.2, armed=True))
    (hb,) = [m for m in telemetry.tick(0.2, 0.2) if m.get_type() == "HEARTBEAT"]
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    telemetry.update(snapshot(0.3, armed=True, mode=FlightMode.TAKEOFF))
    (hb,) = [m for m in telemetry.tick(0.3, 0.3) if m.get_type() == "HEARTBEAT"]
    assert hb.custom_mode == FlightMode.TAKEOFF.custom_mode
    telemetry.update(snapshot(0.4, armed=True, mode=FlightMode.TAKEOFF))
    assert count(telemetry.tick(0.4, 0.4), "HEARTBEAT") == 0


def test_heartbeat_before_any_simulator_state():
    telemetry = Telemetry()
    out = telemetry.tick(None, 100.0) + telemetry.tick(None, 100.5) + telemetry.tick(None, 101.0)
    assert [m.get_type() for m in out] == ["HEARTBEAT", "HEARTBEAT"]
    hb = on_wire(out[0])
    assert hb.system_status == mavlink.MAV_STATE_BOOT
    assert hb.custom_mode == FlightMode.HOLD.custom_mode
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR


def test_heartbeat_from_the_snapshot():
    telemetry = Telemetry(vehicle_type=mavlink.MAV_TYPE_FIXED_WING)
    telemetry.update(snapshot(armed=True, mode=FlightMode.RTL, failsafe=True))
    hb = on_wire(telemetry.heartbeat())
    assert hb.type == mavlink.MAV_TYPE_FIXED_WING
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == FlightMode.RTL.custom_mode
    assert hb.system_status == mavlink.MAV_STATE_CRITICAL


def test_mission_current_is_sent_at_once_on_change():
    telemetry = Telemetry()
    telemetry.update(snapshot(0.0))
    telemetry.tick(0.0, 0.0)
    telemetry.update(snapshot(0.004))
    assert count(telemetry.tick(0.004, 0.0002), "MISSION_CURRENT") == 0
    telemetry.update(
        snapshot(0.008, mission_current=1, mission_total=4, mission_state=MissionState.ACTIVE)
    )
    out = telemetry.tick(0.008, 0.0004)
    (mc,) = [on_wire(m) for m in out if m.get_type() == "MISSION_CURRENT"]
    assert (mc.seq, mc.total, mc.mission_state) == (1, 4, 3)
    assert mc.mission_mode == 2  # not in MISSION mode: suspended
    assert count(telemetry.tick(0.012, 0.0006), "MISSION_CURRENT") == 0


def test_extended_sys_state_on_landed_state_change():
    telemetry = Telemetry()
    telemetry.update(snapshot(0.0))
    telemetry.tick(0.0, 0.0)
    telemetry.update(snapshot(0.004, landed_state=LandedState.TAKEOFF))
    (ess,) = [m for m in telemetry.tick(0.004, 0.0) if m.get_type() == "EXTENDED_SYS_STATE"]
    assert ess.landed_state == mavlink.MAV_LANDED_STATE_TAKEOFF == 3
    assert ess.vtol_state == mavlink.MAV_VTOL_STATE_UNDEFINED


def test_a_restarted_simulation_restarts_the_schedule():
    telemetry = Telemetry(rates_hz={ATT: 50.0})
    run(telemetry, 2.0)
    assert abs(count(run(telemetry, 1.0), "ATTITUDE") - 50) <= 1


# --- REQUEST_MESSAGE ---------------------------------------------------------------------------


def test_request_message_answers_once():
    telemetry = Telemetry(rates_hz={GPI: 0.0})
    telemetry.update(snapshot(1.0))
    result, msgs = telemetry.request_message(GPI)
    assert result == mavlink.MAV_RESULT_ACCEPTED
    assert [m.get_type() for m in msgs] == ["GLOBAL_POSITION_INT"]
    assert count(run(telemetry, 3.0, t0=1.0), "GLOBAL_POSITION_INT") == 0  # no stream started


def test_request_message_cases():
    telemetry = Telemetry()
    assert telemetry.request_message(GPI) == (mavlink.MAV_RESULT_TEMPORARILY_REJECTED, [])
    result, (version,) = telemetry.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert result == mavlink.MAV_RESULT_ACCEPTED and version.get_type() == "AUTOPILOT_VERSION"
    assert telemetry.request_message(12345) == (mavlink.MAV_RESULT_UNSUPPORTED, [])
    result, (interval,) = telemetry.request_message(mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL, ATT)
    assert (interval.message_id, interval.interval_us) == (ATT, 50_000)  # the 20 Hz default
    assert telemetry.request_message(mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL)[0] == (
        mavlink.MAV_RESULT_DENIED
    )


def test_autopilot_version():
    v = on_wire(tm.AutopilotInfo().message())
    caps = v.capabilities
    for bit in (
        mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
        mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
        mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
        mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
        mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    ):
        assert caps & bit
    assert v.flight_sw_version == 0x000100FF
    assert v.uid == 0x75617574_6F000001


# --- builders ------------------------------------------------------------------------------------

STATE = np.array([120.0, -45.0, -30.0, 3.0, -4.0, 0.5, 0.1, -0.2, 2.5, 0.01, -0.02, 0.3])


def test_global_position_int_matches_pymap3d():
    s = snapshot(12.3456, STATE)
    m = on_wire(tm.global_position_int(s))
    assert m.time_boot_ms == 12346
    # back to NED with pymap3d on the home altitude surface: 1e-7 deg is ~1.1 cm
    n, e, _ = pymap3d.geodetic2ned(
        m.lat * 1e-7, m.lon * 1e-7, 488.0, HOME.lat_deg, HOME.lon_deg, HOME.alt_amsl_m
    )
    assert n == pytest.approx(120.0, abs=0.015)
    assert e == pytest.approx(-45.0, abs=0.015)
    assert m.alt == 518_000  # mm AMSL: 488 m + 30 m
    assert m.relative_alt == 30_000
    assert (m.vx, m.vy, m.vz) == (300, -400, 50)
    assert m.hdg == round(math.degrees(2.5) * 100)


@pytest.mark.parametrize(
    ("yaw", "hdg"), [(0.0, 0), (-1e-4, 35999), (math.pi, 18000), (-math.pi / 2, 27000)]
)
def test_heading_in_centidegrees_0_to_35999(yaw, hdg):
    state = np.zeros(12)
    state[8] = yaw
    assert tm.global_position_int(snapshot(0.0, state)).hdg == hdg


def test_attitude_and_quaternion():
    s = snapshot(1.0, STATE)
    a = on_wire(tm.attitude(s))
    assert (a.roll, a.pitch, a.yaw) == pytest.approx((0.1, -0.2, 2.5), abs=1e-7)
    assert (a.rollspeed, a.pitchspeed, a.yawspeed) == pytest.approx((0.01, -0.02, 0.3), abs=1e-7)
    q = on_wire(tm.attitude_quaternion(s))
    x, y, z, w = Rotation.from_euler("ZYX", [2.5, -0.2, 0.1]).as_quat()
    expected = np.array([w, x, y, z]) * np.sign(w)
    assert np.array([q.q1, q.q2, q.q3, q.q4]) == pytest.approx(expected, abs=1e-7)


def test_local_position_and_home():
    s = snapshot(2.0, STATE)
    lp = on_wire(tm.local_position_ned(s))
    assert (lp.x, lp.y, lp.z, lp.vx, lp.vy, lp.vz) == pytest.approx(tuple(STATE[:6]), abs=1e-5)
    h = on_wire(tm.home_position(s))
    assert (h.latitude, h.longitude, h.altitude) == (473977420, 85455940, 488000)
    assert (h.x, h.y, h.z) == (0.0, 0.0, 0.0)
    assert h.time_usec == 2_000_000


def test_gps_raw_int():
    g = on_wire(tm.gps_raw_int(snapshot(1.0, STATE)))
    assert g.fix_type == 3 and g.satellites_visible >= 8
    assert g.vel == 500  # |(3, -4)| = 5 m/s
    assert g.cog == round((math.degrees(math.atan2(-4.0, 3.0)) % 360) * 100)
    assert g.alt == 518_000


def test_sys_status_health_bits_mavsdk_reads():
    needed = (
        mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
        | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
        | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    )
    prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    ok = on_wire(tm.sys_status(snapshot(armable=True, battery_voltage_v=11.1)))
    for field in ("present", "enabled", "health"):
        assert (
            getattr(ok, f"onboard_control_sensors_{field}") & (needed | prearm) == needed | prearm
        )
    assert ok.voltage_battery == 11_100 and ok.battery_remaining == 100
    not_ok = on_wire(tm.sys_status(snapshot(armable=False)))
    assert not_ok.onboard_control_sensors_present & prearm
    assert not not_ok.onboard_control_sensors_health & prearm
    assert not_ok.onboard_control_sensors_health & needed == needed


def test_motor_outputs_scaling():
    s = snapshot(1.5, u_v2=np.array([0.0, 40.875, 100.0, 50.0]))
    servo = on_wire(tm.servo_output_raw(s))
    assert (servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw) == (
        1000,
        1409,  # 1000 + 10 * 40.875
        2000,
        1500,
    )
    assert servo.servo5_raw == 0
    status = on_wire(tm.actuator_output_status(s))
    assert status.active == 4
    assert status.actuator[:4] == pytest.approx([0.0, 40.875, 100.0, 50.0])
    hud = on_wire(tm.vfr_hud(s))
    assert hud.throttle == round(100 * (190.875 / 4) / 100)


def test_vfr_hud_and_battery():
    s = snapshot(1.0, STATE, battery_voltage_v=12.0, battery_remaining_pct=42)
    hud = on_wire(tm.vfr_hud(s))
    assert hud.groundspeed == pytest.approx(5.0) and hud.airspeed == pytest.approx(5.0)
    assert hud.climb == pytest.approx(-0.5)
    assert hud.alt == pytest.approx(518.0)
    assert hud.heading == int(math.degrees(2.5))
    b = on_wire(tm.battery_status(s))
    assert b.voltages[0] == 12_000 and all(v == 65535 for v in b.voltages[1:])
    assert b.battery_remaining == 42


def test_mission_current_without_mission():
    mc = on_wire(tm.mission_current(snapshot(mode=FlightMode.MISSION)))
    assert mc.total == 65535 and mc.mission_state == 1 and mc.mission_mode == 1


def test_extreme_values_still_pack():
    state = np.array([4e4, -4e4, -9e3, 900.0, -900.0, 900.0, 3.0, -1.5, -3.14, 50.0, -50.0, 50.0])
    s = snapshot(5000.0, state, u_v2=np.array([-5.0, 0.0, 150.0, 100.0]))
    for builder in tm.BUILDERS.values():
        msg = builder(s)
        if msg is not None:  # POSITION_TARGET_LOCAL_NED: nothing without a setpoint
            on_wire(msg)
    assert on_wire(tm.global_position_int(s)).vx == 32767
    servo = on_wire(tm.servo_output_raw(s))
    assert (servo.servo1_raw, servo.servo3_raw) == (1000, 2000)


def test_snapshot_validation():
    with pytest.raises(InvalidInputError, match="state"):
        snapshot(state=np.full(12, np.nan))
    with pytest.raises(InvalidInputError, match="sim_time_s"):
        snapshot(t=-1.0)
    with pytest.raises(InvalidInputError, match="u_v2"):
        snapshot(u_v2=np.zeros(3))
    with pytest.raises(InvalidInputError, match="battery_remaining_pct"):
        snapshot(battery_remaining_pct=101)


# --- STATUSTEXT ----------------------------------------------------------------------------------


def test_statustext_short_is_one_message_with_id_0():
    (m,) = tm.statustext(mavlink.MAV_SEVERITY_INFO, "x" * 50)
    m = on_wire(m)
    assert (m.text, m.id, m.chunk_seq, m.severity) == ("x" * 50, 0, 0, 6)


@pytest.mark.parametrize(("length", "chunks"), [(51, 2), (120, 3), (100, 3)])
def test_statustext_long_is_chunked(length, chunks):
    text = "".join(chr(ord("a") + i % 26) for i in range(length))
    msgs = [on_wire(m) for m in tm.statustext(mavlink.MAV_SEVERITY_WARNING, text)]
    assert len(msgs) == chunks
    assert len({m.id for m in msgs}) == 1 and msgs[0].id != 0
    assert [m.chunk_seq for m in msgs] == list(range(chunks))
    assert "".join(m.text for m in msgs) == text
    assert len(msgs[-1].text) < 50  # NUL-terminated last chunk (empty if length % 50 == 0)


def test_statustext_non_ascii_and_very_long():
    (m,) = tm.statustext(mavlink.MAV_SEVERITY_INFO, "héllo")
    assert on_wire(m).text == "h?llo"
    msgs = tm.statustext(mavlink.MAV_SEVERITY_INFO, "y" * 5000)
    assert len(msgs) == tm.STATUSTEXT_MAX_CHUNKS
    assert on_wire(msgs[-1]).text.endswith("...")


def test_position_target_streams_only_while_a_setpoint_is_flown():
    from dataclasses import replace

    from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

    s = snapshot(12.5, np.zeros(12))
    assert tm.position_target_local_ned(s) is None
    sp = PositionSetpointNed([3.0, -4.0, -10.0], velocity_ned=[1.0, 0.0, 0.0], yaw_rad=0.5)
    msg = on_wire(tm.position_target_local_ned(replace(s, setpoint=sp)))
    assert (msg.x, msg.y, msg.z, msg.vx, msg.yaw) == pytest.approx((3.0, -4.0, -10.0, 1.0, 0.5))
    assert msg.time_boot_ms == 12500 and msg.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
    assert not msg.type_mask & mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    assert msg.type_mask & mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE


def test_attitude_target_reads_the_controller_only_when_due():
    from dataclasses import replace

    calls = []

    def target():
        calls.append(1)
        return (0.1, -0.2, 1.5, 0.01, 0.02, -0.03)

    s = replace(snapshot(2.0, np.zeros(12)), attitude_target=target)
    msg = on_wire(tm.attitude_target(s))
    roll, pitch, yaw = Rotation.from_quat([*msg.q[1:], msg.q[0]]).as_euler("ZYX")[::-1]
    assert (roll, pitch, yaw) == pytest.approx((0.1, -0.2, 1.5))
    assert (msg.body_roll_rate, msg.body_yaw_rate) == pytest.approx((0.01, -0.03))
    assert msg.type_mask == mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
    assert len(calls) == 1
    assert tm.attitude_target(snapshot(2.0, np.zeros(12))) is None


def test_alpha_goes_out_as_named_value_float_for_a_fixed_wing():
    from dataclasses import replace

    s = snapshot(3.0, np.zeros(12))
    assert tm.named_value_alpha(s) is None
    msg = on_wire(tm.named_value_alpha(replace(s, alpha_deg=4.25)))
    assert msg.name.rstrip("\x00") == "alpha" and msg.value == pytest.approx(4.25)
    assert msg.time_boot_ms == 3000
