"""A geofence breach over MAVLink ends in GF_ACTION (SITL: the simulator as a process, the
runtime in a thread, a pymavlink ground station): with GF_PREDICT 0 the vehicle holds just
outside the line and SYS_STATUS's geofence health bit is cleared; with GF_PREDICT 1 and
GF_ACTION 3 the predicted breach returns, and RTL lands at the rally point nearer than home."""

from __future__ import annotations

import math
import time

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.mission_protocol import fence_wire, rally_wire
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.parameters import ParamType, encode_param_value
from tests.support.common import HOME
from tests.support.sitl_processes import autopilot_and_station
from uautopilot.geodesy import local_to_geodetic
from uautopilot.mission.formats import parse_wpl
from uautopilot.mission.model import FenceCircle, GeoFence, RallyPoint

pytestmark = pytest.mark.slow
NORTH_80 = local_to_geodetic(80.0, 0.0, 0.0, HOME)
OUT_AND_HOVER = parse_wpl(
    "QGC WPL 110\n"
    f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME.lat_deg}\t{HOME.lon_deg}\t488.0\t1\n"
    f"1\t0\t3\t22\t0\t0\t0\tnan\t{HOME.lat_deg}\t{HOME.lon_deg}\t5.0\t1\n"
    f"2\t0\t3\t16\t0\t0\t0\tnan\t{NORTH_80[0]!r}\t{NORTH_80[1]!r}\t5.0\t1\n"
    f"3\t0\t3\t17\t0\t0\t0\tnan\t{NORTH_80[0]!r}\t{NORTH_80[1]!r}\t5.0\t1\n"
)
CIRCLE_40 = GeoFence(circles=(FenceCircle(HOME.lat_deg, HOME.lon_deg, 40.0),))
GEOFENCE_BIT = mavlink.MAV_SYS_STATUS_GEOFENCE


class Watch:
    """What the ground station hears: texts, the commander's modes, SYS_STATUS, positions."""

    def __init__(self, gs, rt):
        self.gs, self.rt = gs, rt
        self.texts = list(gs.progress.statustext)
        self.modes: list[FlightMode] = []
        self.status: list = []
        self.positions: list[tuple[float, float, float]] = []
        self._last_beat = 0.0

    def until(self, done, limit_s: float = 60.0) -> None:
        deadline = time.monotonic() + limit_s
        beat = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)  # we are a GCS
        while time.monotonic() < deadline and not done():
            if time.monotonic() - self._last_beat > 0.5:  # no link-loss failsafe
                self.gs.link.send(beat)
                self._last_beat = time.monotonic()
            for rx in self.gs.link.recv(0.05):
                kind = rx.msg.get_type()
                if kind == "STATUSTEXT":
                    self.texts.append(rx.msg.text)
                elif kind == "SYS_STATUS":
                    self.status.append(rx.msg)
                elif kind == "LOCAL_POSITION_NED":
                    self.positions.append((rx.msg.x, rx.msg.y, rx.msg.z))
            if not self.modes or self.modes[-1] is not self.rt.commander.mode:
                self.modes.append(self.rt.commander.mode)
        assert done(), f"timed out: modes {self.modes}, texts {self.texts[-6:]}"

    def for_s(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        self.until(lambda: time.monotonic() >= end, seconds + 1.0)


def _set(gs, rt, name: str, value: int) -> None:
    raw = encode_param_value(value, ParamType.INT32)
    gs.link.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), raw, 6))
    deadline = time.monotonic() + 5.0
    while int(rt.params.values[name]) != value:
        assert time.monotonic() < deadline, f"{name} was not set"
        gs.wait_heartbeat(1.0)


def test_a_breach_holds_outside_and_clears_the_geofence_health_bit(tmp_path):
    with autopilot_and_station(tmp_path) as (rt, gs):
        _set(gs, rt, "GF_PREDICT", 0)
        gs.upload(OUT_AND_HOVER)  # before the fence: an accepted mission stays (PX4)
        gs.upload_list(fence_wire(CIRCLE_40), mavlink.MAV_MISSION_TYPE_FENCE)
        watch = Watch(gs, rt)
        watch.until(lambda: bool(watch.status))
        assert watch.status[-1].onboard_control_sensors_health & GEOFENCE_BIT  # inside
        gs.arm()
        gs.start_mission()
        watch.until(lambda: rt.commander.mode is FlightMode.HOLD and rt.geofence.breached)
        watch.for_s(3.0)  # the hold settles, SYS_STATUS goes on
        heard = "".join(watch.texts)  # 50-character chunks joined
        assert "geofence breached: outside inclusion circle 1 (40 m)" in heard, heard
        assert "geofence: HOLD" in heard, heard
        assert FlightMode.MISSION in watch.modes and watch.modes[-1] is FlightMode.HOLD
        north, east, _ = watch.positions[-1]
        assert 40.0 < math.hypot(north, east) < 50.0, watch.positions[-1]  # past the line
        assert rt.commander.armed
        last = watch.status[-1]
        assert last.onboard_control_sensors_present & GEOFENCE_BIT
        assert last.onboard_control_sensors_enabled & GEOFENCE_BIT
        assert not last.onboard_control_sensors_health & GEOFENCE_BIT


def test_a_predicted_breach_returns_to_the_nearer_rally_point_and_lands_there(tmp_path):
    rally_lat, rally_lon, _ = local_to_geodetic(25.0, 15.0, 0.0, HOME)
    with autopilot_and_station(tmp_path) as (rt, gs):
        _set(gs, rt, "GF_ACTION", 3)
        gs.upload(OUT_AND_HOVER)
        gs.upload_list(fence_wire(CIRCLE_40), mavlink.MAV_MISSION_TYPE_FENCE)
        rally = [RallyPoint(rally_lat, rally_lon, 10.0)]
        gs.upload_list(rally_wire(rally), mavlink.MAV_MISSION_TYPE_RALLY)
        watch = Watch(gs, rt)
        gs.arm()
        gs.start_mission()
        watch.until(lambda: FlightMode.RTL in watch.modes and not rt.commander.armed, 90.0)
        heard = "".join(watch.texts)
        assert "geofence breach predicted: outside inclusion circle 1 (40 m)" in heard, heard
        assert "geofence: RTL" in heard, heard
        farthest = max(math.hypot(n, e) for n, e, _ in watch.positions)
        # the prediction stopped it at the line (the controller's lag: centimetres past it;
        # without prediction it went 40-50 m, the test above)
        assert farthest < 40.5, farthest
        north, east, _ = watch.positions[-1]
        assert math.hypot(north - 25.0, east - 15.0) < 1.5, watch.positions[-1]
