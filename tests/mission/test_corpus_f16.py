"""The corpus's fixed-wing missions (and the others) for the F-16 from an airborne start: each
is checked as the F-16 loads it (``check_f16_mission``: start 3,048 m above home, its fuel) and
refused naming the item, the command by name and number and the reason, or flown. These
files are written for small aircraft: legs of a few hundred metres at 20-100 m, which the F-16
(turn radius ~1.9 km at 180 m/s, 1,000 ft floor) cannot fly; the one with an F-16-sized leg
(QGC's 13.5 km takeoff mission) is flown with JSBSim when the floor allows its 90 m."""

from __future__ import annotations

from pathlib import Path

import pytest

from uautopilot.cli.mission_files import load_mission
from uautopilot.mission.model import MissionError
from uautopilot.vehicles.f16.navigation import F16NavParams, check_f16_mission
from uautopilot.vehicles.f16.state import DEFAULT_FUEL_KG

CORPUS = Path(__file__).resolve().parents[1] / "data" / "missions"
_LOW = "is too low"
# file -> (item, command, reason) the F-16's refusal names
REFUSED = {
    "ardupilot_AVC2013.txt": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "ardupilot_copter_do_change_speed.txt": ("item 3", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "ardupilot_copter_inf_loop.txt": ("item 1", "MAV_CMD_NAV_LOITER_TIME (19)", _LOW),
    "ardupilot_copter_loiterturns_mission.txt": ("item 2", "MAV_CMD_NAV_LOITER_TURNS (18)", _LOW),
    "ardupilot_copter_nav_delay.txt": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "ardupilot_copter_spline_mission.txt": (
        "item 12",
        "MAV_CMD_NAV_SPLINE_WAYPOINT (82)",
        "a waypoint needs a position",
    ),
    "ardupilot_plane_CMAC-bigloop.txt": ("item 1", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "ardupilot_plane_ap-circuit.txt": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "ardupilot_plane_do_change_speed.txt": ("item 1", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "mavsdk_mission_planner_sample.txt": ("item 1", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "mavsdk_qgroundcontrol_sample.plan": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "mavsdk_qgroundcontrol_sample_with_survey.plan": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "px4_FW_mission_1.plan": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "px4_MC_mission_box.plan": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "px4_fw_mission.plan": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "qgc_MissionPlanner.waypoints": ("item 1", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "qgc_SectionTest.plan": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "qgc_simple_square.plan": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
    "qgc_takeoff_mission_crlf.waypoints": ("item 2", "MAV_CMD_NAV_WAYPOINT (16)", _LOW),
}


def _check(name: str, params: F16NavParams | None = None, height_m: float = 3048.0):
    return check_f16_mission(
        load_mission(CORPUS / name),
        params or F16NavParams(),
        start_ned=(0.0, 0.0, -height_m),
        fuel_kg=DEFAULT_FUEL_KG,
    )


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_f16_refusals_name_the_item_the_command_and_the_reason(name):
    item, command, reason = REFUSED[name]
    with pytest.raises(MissionError) as info:
        _check(name)
    assert str(info.value).startswith(f"{item}: {command}: "), str(info.value)
    assert reason in str(info.value)


def test_small_aircraft_legs_are_refused_for_the_f16s_turn_not_for_their_items():
    # with the floor lowered to 20 m, what is left is the geometry: legs shorter than the turn
    low = F16NavParams(min_height_m=20.0)
    with pytest.raises(MissionError, match="from the previous one; the F-16 at 180 m/s needs"):
        _check("ardupilot_plane_ap-circuit.txt", low, height_m=100.0)


@pytest.mark.slow
def test_f16_flies_qgcs_takeoff_mission_from_an_airborne_start():
    from sim.f16_flight import F16FlightConfig, fly_f16_mission

    mission = load_mission(CORPUS / "qgc_takeoff_mission_crlf.waypoints")
    config = F16FlightConfig(height_m=300.0, nav=F16NavParams(min_height_m=50.0))
    s = fly_f16_mission(mission, config).summary
    assert s.completed and (s.items_reached, s.items_total) == (2, 2)  # the takeoff: passed
    assert s.max_waypoint_altitude_error_m < 5.0 and s.min_height_agl_m > 80.0
