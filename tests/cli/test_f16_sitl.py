"""The F-16 over MAVLink lockstep (simulator and autopilot as two processes, a ground station
uploading, arming and starting): the box mission within the issue's acceptance, and a mission
the aircraft cannot reach refused at upload with the reason."""

from __future__ import annotations

import pytest

from mavlink_bridge.gcs_client import VehicleError
from tests.support.common import MISSIONS
from uautopilot.cli.mission_files import load_mission
from uautopilot.cli.sitl import fly_sitl
from uautopilot.mission.model import MavCmd, MavFrame, Mission, MissionItem

FT = 0.3048


@pytest.fixture(scope="module")
def box(f16_box):
    return f16_box, fly_sitl(f16_box, vehicle="f16", timeout_s=240)


@pytest.mark.slow
def test_the_box_is_flown_over_mavlink_within_the_acceptance(box):
    mission, result = box
    s = result.summary
    assert s.completed and s.items_reached == s.items_total == len(mission.items)
    assert s.waypoints_reached == s.waypoints_total == 4
    assert s.max_waypoint_distance_m <= 300.0  # every waypoint's acceptance radius
    assert s.max_waypoint_altitude_error_m <= 50.0 * FT
    assert s.cruise_samples > 1000 and s.max_cruise_airspeed_error_pct <= 5.0
    assert s.max_alpha_deg <= 15.0
    assert s.min_height_agl_m >= 1000.0 * FT
    assert s.max_throttle <= 0.5  # no afterburner asked for
    assert 0.0 < s.fuel_start_kg - s.fuel_end_kg < s.fuel_planned_kg
    assert "Mission accepted: 5 items" in result.statustext
    # every item reached over the wire, in order (MISSION_ITEM_REACHED, wire seqs 0..4)
    assert [int(v) for v in result.autopilot_record["reached"]] == [1, 2, 3, 4, 5]


@pytest.mark.slow
def test_the_mavlink_flight_matches_the_in_process_one(box, f16_box_flight):
    _, result = box
    local = f16_box_flight.summary
    s = result.summary
    # the same navigator and autopilot on the float32 wire state: the same figures to a
    # fraction of their limits (the lockstep flight starts a few steps later, trim held)
    assert s.max_waypoint_altitude_error_m == pytest.approx(
        local.max_waypoint_altitude_error_m, abs=0.5
    )
    assert s.max_alpha_deg == pytest.approx(local.max_alpha_deg, abs=0.5)
    assert s.max_bank_deg == pytest.approx(local.max_bank_deg, abs=1.0)


@pytest.mark.slow
def test_a_mission_out_of_reach_is_refused_at_upload_with_the_reason():
    home = load_mission(MISSIONS / "f16_edwards_box.plan").home
    far = MissionItem(
        seq=1,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        command=MavCmd.NAV_WAYPOINT,
        x=home.lat_deg + 4.5,  # 500 km north
        y=home.lon_deg,
        z=3048.0,
    )
    with pytest.raises(VehicleError, match=r"refused the mission: MAV_MISSION_DENIED.*fuel"):
        fly_sitl(Mission(home, (far,)), vehicle="f16", timeout_s=30)


@pytest.mark.slow
def test_the_jumps_taken_over_mavlink_are_in_the_summary():
    from tests.cli.test_summary_text import _do, _wp
    from tests.support.common import EDWARDS

    mission = Mission(
        EDWARDS,
        (
            _wp(1, 9000.0, 0.0, 3048.0, EDWARDS),
            _wp(2, 9000.0, 9000.0, 3048.0, EDWARDS),
            _do(3, MavCmd.DO_JUMP, 1.0, 1.0),  # back to the first waypoint, once
            _wp(4, 0.0, 9000.0, 3048.0, EDWARDS),
        ),
    )
    s = fly_sitl(mission, vehicle="f16", timeout_s=240).summary
    # a jump flies waypoints 1 and 2 twice: each counts once, the jump is in `jumps`
    assert s.completed and s.jumps == ((3, 1),)
    assert s.waypoints_reached == s.waypoints_total == 3
