"""A long hover over MAVLink ends in the low-battery action (PX4's COM_LOW_BAT_ACT 3: return
at BAT_CRIT_THR, land at BAT_EMERGEN_THR), told by STATUSTEXT and BATTERY_STATUS: the
simulator as a process running as fast as lockstep goes, the runtime in a thread, a 100 mAh
pack (set over MAVLink) a quarter full, so that the hover drains it in seconds."""

from __future__ import annotations

import time

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.parameters import ParamType, encode_param_value
from tests.support.sitl_processes import autopilot_and_station
from uautopilot.mission.formats import parse_wpl

pytestmark = pytest.mark.slow
HOVER_FOREVER = parse_wpl(
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1\n"
    "1\t0\t3\t22\t0\t0\t0\tnan\t47.397742\t8.545594\t5.0\t1\n"
    "2\t0\t3\t17\t0\t0\t0\tnan\t47.397742\t8.545594\t5.0\t1\n"  # LOITER_UNLIM
)


def test_a_long_hover_returns_then_lands_on_a_draining_battery(tmp_path):
    with autopilot_and_station(tmp_path) as (rt, gs):
        value = encode_param_value(100.0, ParamType.REAL32)
        gs.link.send(mavlink.MAVLink_param_set_message(1, 1, b"BAT1_CAPACITY", value, 9))
        deadline = time.monotonic() + 5.0
        while rt.battery.params.capacity_ah != 0.1:
            assert time.monotonic() < deadline, "BAT1_CAPACITY was not set"
            gs.wait_heartbeat(1.0)
        rt.battery.soc = 0.25  # a quarter full: the whole descent takes ~10 simulated s
        gs.upload(HOVER_FOREVER)
        gs.arm()
        gs.start_mission()
        statuses, modes, texts = [], [], list(gs.progress.statustext)
        beat = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)  # we are a GCS
        last_beat = 0.0
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and (rt.commander.armed or not modes):
            if time.monotonic() - last_beat > 0.5:  # no link-loss failsafe
                gs.link.send(beat)
                last_beat = time.monotonic()
            for rx in gs.link.recv(0.05):
                if rx.msg.get_type() == "BATTERY_STATUS":
                    statuses.append(rx.msg)
                elif rx.msg.get_type() == "STATUSTEXT":
                    texts.append(rx.msg.text)
            if not modes or modes[-1] is not rt.commander.mode:
                modes.append(rt.commander.mode)
        assert any(t.startswith("battery low: 15 %") for t in texts), texts
        assert any(t.startswith("battery critical: 7 %") for t in texts), texts
        assert any(t.startswith("battery emergency: 5 %") for t in texts), texts
        i_rtl = modes.index(FlightMode.RTL)
        assert FlightMode.LAND in modes[i_rtl:], modes
        assert not rt.commander.armed and rt.guidance.is_landed()
        remaining = [m.battery_remaining for m in statuses]
        assert remaining[0] > 15 and remaining[-1] <= 5
        assert remaining == sorted(remaining, reverse=True)
        flying = [m for m in statuses if m.current_battery > 1000]  # > 10 A: hovering
        assert flying and all(m.voltages[0] < 12_600 for m in flying)
        assert statuses[-1].charge_state == mavlink.MAV_BATTERY_CHARGE_STATE_EMERGENCY
