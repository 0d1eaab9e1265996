"""PX4's mission feasibility checks (uautopilot.mission.feasibility): far first waypoint,
below home, above the ceiling, beyond the horizontal fence; each problem named."""

from __future__ import annotations

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.mission_protocol import MissionProtocol
from tests.support.common import HOME
from tests.support.wire import MAVSDK, VEHICLE, wire
from uautopilot.mission.feasibility import FeasibilityLimits, check_feasibility
from uautopilot.mission.formats import parse_wpl
from uautopilot.mission.model import MavMissionResult, MissionError
from uautopilot.vehicles.quadrotor.stack import QuadrotorStack

LAT, LON = HOME.lat_deg, HOME.lon_deg
DEG_PER_M = 1.0 / 111_195.0  # one metre of latitude, about


def wpl(*rows: tuple[int, float, float, float]) -> str:
    """WPL with home at HOME and items (command, north m, east m, alt m above home)."""
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{LAT}\t{LON}\t{HOME.alt_amsl_m}\t1"]
    for seq, (cmd, north, east, alt) in enumerate(rows, start=1):
        lat = LAT + north * DEG_PER_M
        lon = LON + east * DEG_PER_M / 0.6769  # cos(47.4 deg)
        lines.append(f"{seq}\t0\t3\t{cmd}\t0\t0\t0\tnan\t{lat:.7f}\t{lon:.7f}\t{alt}\t1")
    return "\n".join(lines) + "\n"


def test_a_mission_near_home_within_the_limits_passes():
    check_feasibility(parse_wpl(wpl((22, 0, 0, 10), (16, 100, 50, 30), (16, 800, 0, 119))))


@pytest.mark.parametrize(
    ("rows", "words"),
    [
        (((16, 1200, 0, 10),), "is 1,200 m from home, over MIS_DIST_1WP 900 m"),
        (((16, 2_000_000, 0, 10),), "over MIS_DIST_1WP"),  # a mission for another continent
        (
            ((22, 0, 0, 10), (16, 10, 0, -50)),
            "item 2 (MAV_CMD_NAV_WAYPOINT (16)) is 50 m below home",
        ),
        (((22, 0, 0, 10), (19, 10, 0, -50)), "MAV_CMD_NAV_LOITER_TIME (19)) is 50 m below home"),
        (
            ((22, 0, 0, 10), (16, 10, 0, 50_000)),
            "is 50,000 m above home, over GF_MAX_VER_DIST 120 m",
        ),
    ],
)
def test_each_problem_is_named(rows, words):
    with pytest.raises(MissionError, match=words.replace("(", r"\(").replace(")", r"\)")):
        check_feasibility(parse_wpl(wpl(*rows)))


def test_limits_of_zero_switch_a_check_off_and_the_fence_is_checked_when_set():
    far = parse_wpl(wpl((16, 5000, 0, 10)))
    check_feasibility(far, FeasibilityLimits(max_first_waypoint_m=0.0))
    with pytest.raises(MissionError, match="over GF_MAX_HOR_DIST 1000 m"):
        check_feasibility(far, FeasibilityLimits(max_first_waypoint_m=0.0, max_distance_m=1000.0))


def test_the_upload_refuses_what_fly_refuses():
    proto = MissionProtocol(home=HOME, validator=QuadrotorStack(HOME, 0.004).validate)
    mission = parse_wpl(wpl((16, 1200, 0, 10)))
    items = [wire(m, MAVSDK) for m in _item_msgs(mission)]
    out = [
        wire(m, VEHICLE)
        for m in proto.handle(
            wire(mavlink.MAVLink_mission_count_message(1, 1, len(items), 0), MAVSDK),
            ("127.0.0.1", 14550),
            0.0,
        )
    ]
    for item in items:
        out += [wire(m, VEHICLE) for m in proto.handle(item, ("127.0.0.1", 14550), 0.1)]
    (ack,) = [m for m in out if m.get_type() == "MISSION_ACK"]
    assert ack.type != MavMissionResult.ACCEPTED
    texts = " ".join(m.text for m in out if m.get_type() == "STATUSTEXT")
    assert "MIS_DIST_1WP" in texts


def _item_msgs(mission):
    from mavlink_bridge.gcs_client import _item_int

    return [_item_int(item, seq) for seq, item in enumerate(mission.items)]


def test_the_parameters_set_the_stacks_limits():
    from mavlink_bridge.gcs.parameters import ParameterTable

    table = ParameterTable()
    stack = QuadrotorStack(HOME, 0.004)
    table.set("MIS_DIST_1WP", 2000.0)
    table.set("GF_MAX_VER_DIST", 300.0)
    assert stack.apply_params(table.values) == []
    assert stack.feasibility == FeasibilityLimits(2000.0, 300.0, 0.0)
    stack.validate(parse_wpl(wpl((16, 1500, 0, 250))))  # now within both


def test_one_item_limit_for_fly_and_the_upload_alike():
    from uautopilot.mission.feasibility import MAX_MISSION_ITEMS

    rows = [(22, 0, 0, 10)] + [(16, 1 + k % 50, 0, 10) for k in range(MAX_MISSION_ITEMS)]
    big = parse_wpl(wpl(*rows))  # 2,001 items: refused by fly's check
    with pytest.raises(MissionError, match="mission of 2001 items: at most 2000") as err:
        check_feasibility(big)
    assert err.value.mav_mission_result == MavMissionResult.NO_SPACE
    check_feasibility(parse_wpl(wpl(*rows[:MAX_MISSION_ITEMS])))  # 2,000: fine
    proto = MissionProtocol(home=HOME)  # and the upload's MISSION_COUNT, by the same constant
    count = mavlink.MAVLink_mission_count_message(1, 1, MAX_MISSION_ITEMS + 1, 0)
    (ack, *_) = [wire(m, VEHICLE) for m in proto.handle(wire(count, MAVSDK), None, 0.0)]
    assert ack.get_type() == "MISSION_ACK" and ack.type == MavMissionResult.NO_SPACE
    count = mavlink.MAVLink_mission_count_message(1, 1, MAX_MISSION_ITEMS, 0)
    (request,) = [wire(m, VEHICLE) for m in proto.handle(wire(count, MAVSDK), None, 0.0)]
    assert request.get_type() == "MISSION_REQUEST_INT"


def test_a_plan_item_outside_its_own_geofence_is_refused_by_the_stack():
    import json

    from uautopilot.mission.formats import dump_plan, parse_plan

    mission = parse_wpl(wpl((22, 0, 0, 10), (16, 100, 0, 10), (16, 300, 0, 10)))
    doc = json.loads(dump_plan(mission))
    doc["geoFence"] = {
        "circles": [{"circle": {"center": [LAT, LON], "radius": 200.0}, "inclusion": True,
                     "version": 1}],
        "polygons": [],
        "version": 2,
    }  # fmt: skip
    fenced = parse_plan(json.dumps(doc))
    stack = QuadrotorStack(HOME, 0.004)
    with pytest.raises(MissionError, match=r"item 3 .* is outside the geofence: outside "
                       r"inclusion circle 1 \(200 m\)") as err:  # fmt: skip
        stack.validate(fenced)
    assert err.value.mav_mission_result == MavMissionResult.DENIED
    stack.validate(mission)  # the same mission without the fence
