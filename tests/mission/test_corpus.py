"""The corpus of real mission files (tests/data/missions, sources in its SOURCES.md): each is
loaded and flown by the quadrotor in process (``sim.flight.fly_mission``, what ``uautopilot
fly`` runs), or refused with a message naming the item, the command by name and number, and
the reason.

Flights: short missions are flown to completion here; longer ones are flown for a bounded
simulated time here (their first items reached, in order, on track), and those with items the
short ones lack (a jump, splines, orbits, camera shots) to completion in the slow-marked test
(measured on the 2-core VM: 12-40 s of wall time each). Plain waypoint tours of 10-30 min of
flight (ArduPlane's speed test, QGC's Mission Planner file, the circuit, the 13.5 km leg) are
only flown for the bounded time, to keep the suite short.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from sim.flight import FlightConfig, fly_mission
from uautopilot.cli.mission_files import load_mission
from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import MissionError
from uautopilot.vehicles.quadrotor.cascade import CascadeGains

CORPUS = Path(__file__).resolve().parents[1] / "data" / "missions"
FILES = sorted(p.name for p in CORPUS.iterdir() if p.name != "SOURCES.md")

# Flown to completion here: (file, items it has, photos it takes).
#: the cascade's tilt limit (MPC_TILTMAX_AIR) and 1 deg of attitude overshoot: the MAVSDK
#: sample's items are at 15 m AMSL (frame 5), below home, so it flies along the ground, where
#: the limit binds
TILT_BOUND_DEG = math.degrees(CascadeGains().tilt_max_rad) + 1.0

COMPLETE = {
    "px4_MC_mission_box.plan": (6, 0),
    "qgc_SectionTest.plan": (5, 0),
    "ardupilot_copter_do_change_speed.txt": (10, 0),
    "ardupilot_copter_nav_delay.txt": (4, 0),
    "mavsdk_qgroundcontrol_sample.plan": (6, 1),
    "px4_FW_mission_1.plan": (5, 0),
    "px4_fw_mission.plan": (5, 0),
    "qgc_simple_square.plan": (5, 0),
    "mavsdk_mission_planner_sample.txt": (3, 0),
    "mavsdk_qgroundcontrol_sample_with_survey.plan": (13, 7),
}
# Flown for `bound` simulated seconds here, to completion in the slow test: (items, bound s,
# items reached by then at least; 0 for those climbing 50-100 m to a first point far away).
LONG = {
    "ardupilot_AVC2013.txt": (8, 60.0, 1),
    "ardupilot_copter_loiterturns_mission.txt": (5, 60.0, 2),
    "ardupilot_copter_spline_mission.txt": (13, 60.0, 1),
    "ardupilot_plane_ap-circuit.txt": (7, 60.0, 1),
    "ardupilot_copter_inf_loop.txt": (3, 60.0, 1),
    "qgc_MissionPlanner.waypoints": (5, 60.0, 0),
    "ardupilot_plane_do_change_speed.txt": (8, 60.0, 0),
    "ardupilot_plane_CMAC-bigloop.txt": (6, 60.0, 0),
}
SLOW_COMPLETE = [
    "ardupilot_AVC2013.txt",
    "ardupilot_copter_loiterturns_mission.txt",
    "ardupilot_copter_spline_mission.txt",
    "ardupilot_copter_inf_loop.txt",
]

# Refused when the file is read: what the message must say (item, command or frame, reason).
REFUSED_AT_LOAD = {
    "ardupilot_copter_gripper_mission.txt": (
        "line 4 (item 2): MAV_CMD_DO_GRIPPER (211) is not supported: this vehicle carries no "
        "gripper"
    ),
    "ardupilot_copter_parachute_mission.txt": (
        "line 4 (item 2): MAV_CMD_DO_PARACHUTE (208) is not supported: this vehicle carries no "
        "parachute"
    ),
    "ardupilot_copter_loiter_to_alt.txt": (
        "line 5 (item 3): frame MAV_FRAME_GLOBAL_TERRAIN_ALT (10) (altitude above terrain) is "
        "not supported for MAV_CMD_NAV_LOITER_TO_ALT (31): this autopilot has no terrain data"
    ),
    "ardupilot_plane_loiter_to_alt.txt": (
        "line 3 (item 1): MAV_CMD_NAV_VTOL_TAKEOFF (84) is not supported: this vehicle is not a "
        "VTOL"
    ),
    "px4_VTOL_mission_1.plan": (
        "item 1 (mission.items[0]): MAV_CMD_NAV_VTOL_TAKEOFF (84) is not supported: this "
        "vehicle is not a VTOL"
    ),
    "ardupilot_plane_items.txt": (
        "line 16 (item 6): MAV_CMD_NAV_ARC_WAYPOINT (36) is not supported: arc waypoints are "
        "not flown by this autopilot"
    ),
    "qgc_ArduPilotSITL-ArduCopter.plan": (
        "item 6 (mission.items[5]): MAV_CMD_NAV_WAYPOINT (16) has QGC AltitudeMode 3 "
        "(calculated above terrain) and no calculated altitude"
    ),
    "qgc_PX4SITL-PX4-MultiRotor.plan": (
        "item 6 (mission.items[5]): MAV_CMD_NAV_WAYPOINT (16) has QGC AltitudeMode 3 "
        "(calculated above terrain) and no calculated altitude"
    ),
    "dronekit_mpmission.txt": (
        "line 3 (item 1): takeoff altitude 100.0 m AMSL is not above home (584.0 m AMSL)"
    ),
    "mavsdk_qgroundcontrol_sample_with_structured_scan.plan": (
        "item 2 (mission.items[1]): ComplexItem 'StructureScan' stores no generated items"
    ),
    "mavsdk_qgroundcontrol_sample_with_survey_missing_items.plan": (
        "item 2 (mission.items[1]): ComplexItem 'survey' stores no generated items "
        "(TransectStyleComplexItem.Items is missing or empty)"
    ),
    "mavsdk_qgroundcontrol_sample_with_survey_wrong_version.plan": (
        "item 2 (mission.items[1]): ComplexItem 'survey' version 9 is not a layout this "
        "reader knows"
    ),
    "mavsdk_qgroundcontrol_sample_wrong_mission_version.plan": (
        "mission version 7 is not supported; only version 2"
    ),
    "mavsdk_qgroundcontrol_sample_wrong_overall_version.plan": (
        "plan version 42 is not supported; only version 1 is"
    ),
}
# Loaded, refused when the flight starts: there is nothing to fly (a camera-only plan, a
# fence-only plan), or PX4's feasibility check fails (uautopilot.mission.feasibility).
# Missions without a takeoff (the fixed-wing ones) climb vertically to their first item
# first, as PX4 does.
REFUSED_AT_START = {
    "mavsdk_qgroundcontrol_sample_with_digicam_control.plan": (
        "the mission has no navigation item; add a MAV_CMD_NAV_TAKEOFF (22)"
    ),
    "mavsdk_qgroundcontrol_sample_without_mission.plan": "no mission: upload one first",
    # QGC's test text: its first waypoint is 13.4 km from its home line (PX4 refuses it too)
    "qgc_takeoff_mission_crlf.waypoints": (
        "item 2 (MAV_CMD_NAV_WAYPOINT (16)) is 13,438 m from home, over MIS_DIST_1WP 900 m"
    ),
}


def test_every_file_is_in_the_sources_table_with_repository_path_and_commit():
    rows = {}
    for line in (CORPUS / "SOURCES.md").read_text().splitlines():
        m = re.fullmatch(r"\| `([^`]+)` \| ([\w.-]+/[\w.-]+) \| `([^`]+)` \| (.+) \|", line)
        if m:
            rows[m[1]] = (m[2], m[3], m[4])
    assert sorted(rows) == FILES
    for repo, path, commit in rows.values():
        assert path and (re.fullmatch(r"[0-9a-f]{40}", commit) or "not given" in commit)
        assert repo.split("/")[0] in {"PX4", "ArduPilot", "mavlink", "dronekit"}
    assert len(FILES) >= 25


def test_the_corpus_covers_what_the_issue_asks_for():
    raw = {name: (CORPUS / name).read_bytes() for name in FILES}
    wpl = [n for n in FILES if raw[n].startswith(b"QGC WPL 110")]
    assert any(b"\r\n" in raw[n] for n in wpl) and any(b"\r\n" not in raw[n] for n in wpl)
    missions = {n: load_mission(CORPUS / n) for n in COMPLETE | LONG | REFUSED_AT_START}
    commands = {it.command for m in missions.values() for it in m.items}
    # jumps, loiters, spline, delay, speed, land start, camera / gimbal items
    assert {177, 18, 19, 31, 82, 93, 178, 189, 203, 205, 206, 530, 2000} <= commands
    plans = [n for n in FILES if n.endswith(".plan")]
    assert any(b'"command": 195' in raw[n] for n in plans)  # ROI (in the terrain-refused
    assert any(b'"command": 201' in raw[n] for n in plans)  # QGC plans)
    assert any(b'"coordinate"' in raw[n] for n in plans)  # the older item layout
    assert any(b'"complexItemType": "survey"' in raw[n] for n in plans)
    assert any(b'"complexItemType": "StructureScan"' in raw[n] for n in plans)
    fenced = load_mission(CORPUS / "px4_fw_mission.plan")  # fence sections, empty
    assert fenced.fence.shapes == 0


def test_refusals_at_load_name_the_item_the_command_and_the_reason():
    for name, text in REFUSED_AT_LOAD.items():
        with pytest.raises(MissionError) as info:
            load_mission(CORPUS / name)
        assert text in str(info.value), name


def test_refusals_at_start_name_the_item_the_command_and_the_reason():
    for name, text in REFUSED_AT_START.items():
        mission = load_mission(CORPUS / name)
        with pytest.raises(InvalidInputError) as info:
            fly_mission(mission, FlightConfig(timeout_s=1.0))
        assert text in str(info.value), name


def test_every_file_is_classified():
    assert sorted([*COMPLETE, *LONG, *REFUSED_AT_LOAD, *REFUSED_AT_START]) == FILES


@pytest.mark.parametrize("name", sorted(COMPLETE))
def test_short_missions_fly_to_completion(name):
    items, photos = COMPLETE[name]
    mission = load_mission(CORPUS / name)
    s = fly_mission(mission).summary
    assert s.completed and s.reason == "mission complete", name
    assert (s.items_reached, s.items_total) == (items, items)
    assert len(s.photos) == photos
    assert s.max_tilt_deg < TILT_BOUND_DEG


@pytest.mark.parametrize("name", sorted(LONG))
def test_long_missions_fly_their_first_items_in_a_bounded_time(name):
    items, bound, at_least = LONG[name]
    mission = load_mission(CORPUS / name)
    result = fly_mission(mission, FlightConfig(timeout_s=bound))
    s = result.summary
    assert s.items_total == items and s.reason == "timeout"
    order = [int(label.split()[1]) for _, label in result.events if label.startswith("ItemR")]
    assert len(order) >= at_least and order[:at_least] == list(range(1, at_least + 1))
    assert s.max_tilt_deg < TILT_BOUND_DEG


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW_COMPLETE)
def test_long_missions_fly_to_completion(name):
    items, _, _ = LONG[name]
    s = fly_mission(load_mission(CORPUS / name)).summary
    assert s.completed and (s.items_reached, s.items_total) == (items, items), name


def _expected_distance_photos(local) -> list[tuple[float, float]]:
    """Where the distance trigger fires along the ideal path (the waypoints' polyline, 1 cm
    steps): at a trigger item with param3 1, and each time the path is D metres (horizontal)
    from the last photo, as uautopilot.mission.payload's rule says."""
    import numpy as np

    photos, dist, last, here = [], None, None, None
    for li in local.items:
        if li.command == 206:
            dist = li.item.param1 if li.item.param1 > 0 else None
            last = here
            if li.item.param3 == 1:
                photos.append(tuple(here))
        elif li.north_m is not None:
            there = np.array([li.north_m, li.east_m])
            if here is not None and dist is not None:
                steps = max(1, int(np.linalg.norm(there - here) / 0.01))
                for f in np.linspace(0.0, 1.0, steps + 1)[1:]:
                    p = here + (there - here) * f
                    if np.linalg.norm(p - last) >= dist:
                        photos.append(tuple(p))
                        last = p
            here = there
    return photos


def test_qgcs_survey_takes_its_photos_where_the_trigger_distance_says():
    """The MAVSDK survey plan (no takeoff: the vertical climb comes first): its QGC-generated
    transects and DO_SET_CAM_TRIGG_DIST items are flown and the photos are where the trigger
    distance puts them along the path."""
    import numpy as np

    from uautopilot.mission.model import to_local

    mission = load_mission(CORPUS / "mavsdk_qgroundcontrol_sample_with_survey.plan")
    s = fly_mission(mission).summary
    assert s.completed and s.items_reached == s.items_total == 13
    got = [(p["north_m"], p["east_m"]) for p in s.photos]
    want = _expected_distance_photos(to_local(mission))
    assert len(got) == len(want) >= 6
    assert np.abs(np.array(got) - np.array(want)).max() < 0.5  # the vehicle tracks the legs
    assert all(abs(p["down_m"] + 50.0) < 0.5 for p in s.photos)  # at the survey's 50 m


@pytest.mark.slow  # ~20 s of wall time
def test_an_endless_jump_flies_until_the_time_limit_and_is_reported():
    from uautopilot.vehicles.quadrotor.navigator import NavigatorParams

    mission = load_mission(CORPUS / "ardupilot_plane_CMAC-bigloop.txt")  # DO_JUMP -1 at 5
    # its loop is 1.5 km: at 8 m/s instead of 2 the jump comes within 400 s of flight
    fast = NavigatorParams(cruise_speed_m_s=8.0)
    s = fly_mission(mission, FlightConfig(navigator=fast, timeout_s=400.0)).summary
    assert not s.completed
    assert s.reason == "timeout (MAV_CMD_DO_JUMP (177) item 5 repeats for ever)"
    ((seq, taken),) = s.jumps
    assert seq == 5 and taken >= 1
