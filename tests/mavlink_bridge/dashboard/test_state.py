"""The dashboard's parts: the state is pure (messages in, change records out, no rerun), the sink
logs those records, and the motor limits it draws are the vehicle's parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mavlink_bridge.dashboard.changes as ch
from mavlink_bridge import dashboard as d
from mavlink_bridge.dashboard import fence, mission, sink, state
from mavlink_bridge.framing import decode_frame, mavlink
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

PX4_MISSION_MODE = (4 << 16) | (4 << 24)  # AUTO/MISSION


def decoded(msg, system: int = 1, component: int = 1):
    return decode_frame(msg.pack(mavlink.MAVLink(None, system, component)))


def heartbeat(armed: bool = False, vtype: int = mavlink.MAV_TYPE_QUADROTOR):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    )
    return decoded(
        mavlink.MAVLink_heartbeat_message(
            vtype, mavlink.MAV_AUTOPILOT_PX4, base, PX4_MISSION_MODE, 4, 3
        )
    )


def actuators(t_s: float, u: float):
    return decoded(mavlink.MAVLink_actuator_output_status_message(round(t_s * 1e6), 4, [u] * 32))


def test_the_state_is_pure_and_returns_what_each_message_changed():
    for module in (state, ch, mission, fence):
        assert not any(name.startswith("rerun") for name in _imported(module)), module.__name__
    st = state.DashboardState()
    hb = st.handle(heartbeat(armed=True), 0.0)
    assert [type(c) for c in hb] == [ch.Event, ch.Body]
    assert hb[0].text.startswith("vehicle: system 1, MAV_TYPE_QUADROTOR")
    assert hb[1] == ch.Body(fixed_wing=False, arms=4)
    roll = 0.5  # exact in float32
    att = decoded(mavlink.MAVLink_attitude_message(1000, roll, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert st.handle(att, 0.0) == [ch.Attitude(1_000_000, (roll, 0.0, 0.0), (0.0, 0.0, 0.0))]
    pos = decoded(mavlink.MAVLink_local_position_ned_message(1000, 1.0, 2.0, -3.0, 0, 0, 0))
    position, pose = st.handle(pos, 0.0)
    assert position == ch.Position(1_000_000, (1.0, 2.0, -3.0), None)
    assert pose.t_us == 1_000_000 and pose.position == (1.0, 2.0, -3.0)
    np.testing.assert_allclose(pose.xyzw, [math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2)])
    assert st.handle(actuators(1.0, 100.0), 0.0) == [ch.Motors(1_000_000, [100.0] * 4, True)]
    (lost,) = st.check_link(10.0)
    assert lost == ch.Event(1_000_000, "link lost: no HEARTBEAT for 10.0 s of wall time", ch.ERROR)
    assert st.handle(decoded(mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0), 2), 0) == []
    assert st.others == {2}
    lacks = st.missing()
    assert ch.NO_HOME in lacks and ch.NO_MOTORS not in lacks


def _imported(module) -> set[str]:
    import ast
    from pathlib import Path

    names = set()
    for node in ast.walk(ast.parse(Path(module.__file__).read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add(node.module or "")
    return names


def test_the_sink_knows_the_entities_of_everything_the_state_can_lack():
    lacks = {v for v in vars(ch).values() if isinstance(v, ch.Lack)}
    assert set(sink.LACKING) == lacks
    assert all(sink.LACKING[lack] for lack in lacks)


def test_motor_limits_are_the_vehicle_parameters_unless_given(tmp_path):
    options = d.DashboardOptions()
    assert (options.u_min_v2, options.u_max_v2) == (
        THESIS_QUADROTOR.u_min_v2,
        THESIS_QUADROTOR.u_max_v2,
    )
    data = {}
    for name, opts in (("default", None), ("given", d.DashboardOptions(u_min_v2=10, u_max_v2=80))):
        path = tmp_path / f"{name}.rrd"
        rec = d.new_recording(recording_id=name)
        rec.save(str(path))
        dash = d.Dashboard(rec, opts)
        dash.handle(heartbeat(armed=True), 0.0)
        for k, u in enumerate((10.0, 40.0, 80.0)):
            dash.handle(actuators(0.1 * k, u), 0.1 * k)
        dash.finish()
        rec.flush()
        rec.disconnect()
        data[name] = d.read_recording(path)

    def values(name: str, entity: str) -> list[float]:
        return [v[0] for _, v in data[name][entity].rows("Scalars:scalars")]

    assert set(values("default", d.LIMIT_MIN)) == {THESIS_QUADROTOR.u_min_v2}
    assert set(values("default", d.LIMIT_MAX)) == {THESIS_QUADROTOR.u_max_v2}
    assert values("default", d.SATURATED) == [0.0, 0.0, 0.0]
    assert set(values("given", d.LIMIT_MIN)) == {10.0}
    assert set(values("given", d.LIMIT_MAX)) == {80.0}
    # all four at the minimum is armed idle (the gate's off), not saturation; at 80 it is
    assert values("given", d.SATURATED) == [0.0, 0.0, 1.0]
    names = data["given"][d.LIMIT_MAX].rows("SeriesLines:names")
    assert [v for _, v in names] == [["80 V^2"]]


def test_motor_limit_options_are_checked():
    with pytest.raises(ValueError, match="u_min_v2"):
        d.DashboardOptions(u_min_v2=100.0)
    with pytest.raises(ValueError, match="u_min_v2"):
        d.DashboardOptions(u_min_v2=-1.0)
    with pytest.raises(ValueError, match="u_max_v2"):
        d.DashboardOptions(u_max_v2=0.0)


def test_saturated_means_flying_with_a_motor_at_a_limit_not_idling_armed():
    st = state.DashboardState()
    st.handle(heartbeat(armed=True), 0.0)
    idle = decoded(mavlink.MAVLink_actuator_output_status_message(1_000_000, 4, [0.0] * 32))
    assert st.handle(idle, 0.0) == [ch.Motors(1_000_000, [0.0] * 4, False)]
    one_off = [0.0, 60.0, 60.0, 60.0] + [0.0] * 28  # flying, motor 1 cut to its minimum
    msg = decoded(mavlink.MAVLink_actuator_output_status_message(2_000_000, 4, one_off))
    assert st.handle(msg, 0.0) == [ch.Motors(2_000_000, [0.0, 60.0, 60.0, 60.0], True)]
    inside = decoded(mavlink.MAVLink_actuator_output_status_message(3_000_000, 4, [50.0] * 32))
    assert st.handle(inside, 0.0) == [ch.Motors(3_000_000, [50.0] * 4, False)]
    st.handle(heartbeat(armed=False), 0.0)
    assert st.handle(msg, 0.0)[0].saturated is False  # disarmed: nothing is saturated


def test_the_battery_is_plotted_as_named_values():
    st = state.DashboardState()
    st.handle(heartbeat(armed=True), 0.0)
    st.handle(decoded(mavlink.MAVLink_attitude_message(2000, 0, 0, 0, 0, 0, 0)), 0.0)
    status = mavlink.MAVLink_battery_status_message(
        0, 0, 3, 32767, [11_850] + [65535] * 9, 1_420, 1_234, -1, 42, 0, 2
    )
    got = [c for c in st.handle(decoded(status), 0.0) if isinstance(c, ch.NamedValue)]
    assert [(c.name, c.value) for c in got] == [
        ("battery_pct", 42.0),
        ("battery_v", 11.85),
        ("battery_a", 14.2),
    ]
    unknown = mavlink.MAVLink_battery_status_message(
        0, 0, 3, 32767, [65535] * 10, -1, -1, -1, -1, 0, 0
    )
    assert [c for c in st.handle(decoded(unknown), 0.0) if isinstance(c, ch.NamedValue)] == []


def test_photos_are_drawn_at_the_capture_geotag_or_the_trigger_position():
    from uautopilot.mission.model import DEFAULT_HOME, geodetic_to_ned
    from uautopilot.mission.model import ned_to_geodetic as n2g

    st = state.DashboardState(d.DashboardOptions(mission=None))
    st.handle(heartbeat(armed=True), 0.0)
    home = mavlink.MAVLink_home_position_message(
        round(DEFAULT_HOME.lat_deg * 1e7),
        round(DEFAULT_HOME.lon_deg * 1e7),
        round(DEFAULT_HOME.alt_amsl_m * 1e3),
        0.0, 0.0, 0.0, [1, 0, 0, 0], 0, 0, 0, 1_000_000,
    )  # fmt: skip
    st.handle(decoded(home), 0.0)
    pos = decoded(mavlink.MAVLink_local_position_ned_message(2000, 1.0, 2.0, -3.0, 0, 0, 0))
    st.handle(pos, 0.0)
    # photo 0: a trigger alone (an older PX4 without camera feedback): where the vehicle is
    (trig,) = st.handle(decoded(mavlink.MAVLink_camera_trigger_message(2_000_000, 0)), 0.0)
    assert trig == ch.Photos(2_000_000, [(1.0, 2.0, -3.0)], ["photo 0"])
    # photo 1: its trigger, then its capture with the geotag 10 m north, 5 m east, 4 m up
    lat, lon, alt = n2g(10.0, 5.0, -4.0, DEFAULT_HOME)
    st.handle(decoded(mavlink.MAVLink_camera_trigger_message(2_100_000, 1)), 0.0)
    captured = mavlink.MAVLink_camera_image_captured_message(
        2100, 0, 0, round(lat * 1e7), round(lon * 1e7), round(alt * 1e3), 4000,
        [1, 0, 0, 0], 1, 1, b"",
    )  # fmt: skip
    (photos,) = st.handle(decoded(captured), 0.0)
    assert photos.t_us == 2_100_000 and photos.labels == ["photo 0", "photo 1"]
    want = geodetic_to_ned(round(lat * 1e7) / 1e7, round(lon * 1e7) / 1e7, alt, DEFAULT_HOME)
    np.testing.assert_allclose(photos.points[1], want, atol=1e-9)
    np.testing.assert_allclose(photos.points[1], (10.0, 5.0, -4.0), atol=0.01)
    # the trigger of a photo already placed by its capture does not move it
    assert st.handle(decoded(mavlink.MAVLink_camera_trigger_message(2_200_000, 1)), 0.0) == []


def test_a_fence_and_rally_points_uploaded_on_the_link_are_drawn_and_logged(tmp_path):
    from mavlink_bridge.gcs.mission_protocol import fence_wire, rally_wire
    from tests.support.common import HOME
    from uautopilot.geodesy import local_to_geodetic
    from uautopilot.mission.model import FenceCircle, FencePolygon, GeoFence, RallyPoint

    corners = [(-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0)]
    square = FencePolygon(tuple(local_to_geodetic(n, e, 0.0, HOME)[:2] for n, e in corners))
    fence = GeoFence(polygons=(square,), circles=(FenceCircle(HOME.lat_deg, HOME.lon_deg, 10.0,
                                                               False),))  # fmt: skip
    rally_lat, rally_lon, _ = local_to_geodetic(20.0, -30.0, 0.0, HOME)
    rally = [RallyPoint(rally_lat, rally_lon, 15.0)]

    path = tmp_path / "fence.rrd"
    rec = d.new_recording(recording_id="fence")
    rec.save(str(path))
    dash = d.Dashboard(rec)
    st = dash.state
    dash.handle(heartbeat(), 0.0)
    home = mavlink.MAVLink_home_position_message(
        round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7), round(HOME.alt_amsl_m * 1e3),
        0.0, 0.0, 0.0, [1, 0, 0, 0], 0, 0, 0, 1000,
    )  # fmt: skip
    dash.handle(decoded(home), 0.0)
    drawn = []
    for kind, wire in ((1, fence_wire(fence)), (2, rally_wire(rally))):
        count = mavlink.MAVLink_mission_count_message(1, 1, len(wire), kind)
        for msg in [count] + [w.to_message(k, (1, 1), kind) for k, w in enumerate(wire)]:
            changes = st.handle(decoded(msg, 255, 190), 0.0)  # what Dashboard.handle does
            dash.sink.log(changes)
            drawn += [c for c in changes if isinstance(c, ch.FenceDrawing | ch.Event)]
    dash.finish()
    rec.flush()
    rec.disconnect()
    events = [c.text for c in drawn if isinstance(c, ch.Event)]
    assert "geofence uploaded to the vehicle: 2 shapes" in events
    assert "rally points uploaded to the vehicle: 1" in events
    drawn = [c for c in drawn if isinstance(c, ch.FenceDrawing)]
    assert len(drawn) == 2  # once the fence is complete, again with the rally point
    last = drawn[-1]
    (inclusion,) = last.inclusion
    assert len(inclusion) == 5 and inclusion[0] == inclusion[-1]  # closed
    np.testing.assert_allclose([p[:2] for p in inclusion[:4]], corners, atol=0.02)
    (hole,) = last.exclusion
    radii = [math.hypot(n, e) for n, e, _ in hole]
    np.testing.assert_allclose(radii, 10.0, atol=0.01)
    ((n, e, down),) = last.rally
    assert (n, e, down) == pytest.approx((20.0, -30.0, -15.0), abs=0.02)
    logged = d.read_recording(path)
    assert d.FENCE_INCLUSION in logged and d.FENCE_EXCLUSION in logged and d.RALLY in logged
