"""The new mission items over MAVLink: a mission with a jump, an orbit, a spline, an ROI and
camera items, uploaded through the mission protocol and flown in SITL (two processes, lockstep),
follows the same trajectory as the in-process flight of the same mission."""

import math

import numpy as np
import pytest

from sim.flight import fly_mission
from tests.support.common import same_trajectory
from uautopilot.cli.sitl import fly_sitl
from uautopilot.mission.model import (
    DEFAULT_HOME,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
    ned_to_geodetic,
)

REL, MIS = MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.MISSION
NAN = math.nan


def _latlon(north, east):  # degE7, as MISSION_ITEM_INT carries them, so both fly the same
    lat, lon, _ = ned_to_geodetic(north, east, 0.0, DEFAULT_HOME)
    return round(lat, 7), round(lon, 7)


def _at(seq, cmd, north, east, alt=5.0, **params):
    lat, lon = _latlon(north, east)
    return MissionItem(seq, REL, cmd, param4=NAN, x=lat, y=lon, z=alt, **params)


def test_jump_orbit_spline_roi_and_camera_items_fly_the_same_over_mavlink(tmp_path):
    roi_lat, roi_lon = _latlon(0.0, 15.0)
    items = (
        MissionItem(1, REL, MavCmd.NAV_TAKEOFF, param4=NAN, x=NAN, y=NAN, z=5.0),
        MissionItem(2, MIS, MavCmd.DO_SET_CAM_TRIGG_DIST, param1=4.0, param3=1.0),
        _at(3, MavCmd.NAV_WAYPOINT, 6.0, 0.0),
        _at(4, MavCmd.NAV_SPLINE_WAYPOINT, 6.0, 6.0),
        MissionItem(5, MIS, MavCmd.DO_JUMP, param1=3.0, param2=1.0),
        MissionItem(6, REL, MavCmd.DO_SET_ROI_LOCATION, x=roi_lat, y=roi_lon, z=0.0),
        _at(7, MavCmd.NAV_LOITER_TURNS, 0.0, 6.0, param1=1.0, param3=3.0),
        MissionItem(8, MIS, MavCmd.NAV_RETURN_TO_LAUNCH),
    )
    mission = Mission(DEFAULT_HOME, items)
    local = fly_mission(mission)
    tlog = tmp_path / "items.tlog"
    sitl = fly_sitl(mission, timeout_s=300, tlog_path=str(tlog))
    assert local.summary.completed and sitl.summary.completed
    assert sitl.summary.items_reached == local.summary.items_reached == len(items)
    assert local.summary.jumps == sitl.summary.jumps == ((5, 1),)
    assert len(local.summary.photos) >= 6
    assert sitl.summary.payload_actions == local.summary.payload_actions
    # the same photos (the autopilot's record), at the same places (the same trajectory)
    assert len(sitl.summary.photos) == len(local.summary.photos)
    for ours, theirs in zip(sitl.summary.photos, local.summary.photos, strict=True):
        assert ours["seq"] == theirs["seq"] and ours["trigger"] == theirs["trigger"]
        for key in ("t_s", "north_m", "east_m", "down_m", "lat_deg", "lon_deg"):
            assert ours[key] == pytest.approx(theirs[key], abs=1e-6), key
    # and they reach the ground station: the tlog's CAMERA_IMAGE_CAPTURED, drawn by the dashboard
    from mavlink_bridge.dashboard import (
        PHOTOS,
        DashboardOptions,
        new_recording,
        read_recording,
        replay_tlog,
    )

    rrd = tmp_path / "items.rrd"
    rec = new_recording()
    rec.save(str(rrd))
    replay_tlog(str(tlog), rec, DashboardOptions(mission=mission))
    rec.flush()
    rec.disconnect()
    drawn = np.array(read_recording(rrd)[PHOTOS].rows("Points3D:positions")[-1][1])
    want = [(p["north_m"], p["east_m"], p["down_m"]) for p in sitl.summary.photos]
    np.testing.assert_allclose(drawn, want, atol=0.01)
    same_trajectory(local, sitl)


def test_a_plans_hover_speed_is_flown_in_sitl_as_in_fly():
    # the mission protocol has no hoverSpeed: `sitl` sends it (DO_CHANGE_SPEED) after the
    # upload; it flew such a plan at the vehicle's own 2 m/s, `fly` at the plan's 4 m/s
    items = (
        MissionItem(1, REL, MavCmd.NAV_TAKEOFF, param4=NAN, x=NAN, y=NAN, z=5.0),
        _at(2, MavCmd.NAV_WAYPOINT, 24.0, 0.0),
        MissionItem(3, REL, MavCmd.NAV_LAND, param4=NAN, x=NAN, y=NAN, z=0.0),
    )
    mission = Mission(DEFAULT_HOME, items, hover_speed_m_s=4.0)
    local = fly_mission(mission)
    sitl = fly_sitl(mission, timeout_s=300)
    assert local.summary.completed and sitl.summary.completed
    sim_states = same_trajectory(local, sitl)
    for states in (local.states, sim_states):
        horizontal = np.hypot(states[:, 3], states[:, 4])  # NED velocity, m/s
        assert 3.8 <= horizontal.max() <= 4.5  # the plan's 4 m/s (its overshoot), not 2


@pytest.mark.slow  # 177 s of flight: ~45 s of wall time in two processes
def test_a_real_ardupilot_mission_flies_the_same_over_mavlink():
    """ArduPilot's DO_CHANGE_SPEED autotest mission (tests/data/missions): uploaded, flown in
    SITL, on the in-process trajectory (its coordinates are whole degE7, as the wire carries)."""
    from pathlib import Path

    from uautopilot.cli.mission_files import load_mission

    corpus = Path(__file__).resolve().parents[1] / "data" / "missions"
    mission = load_mission(corpus / "ardupilot_copter_do_change_speed.txt")
    local = fly_mission(mission)
    sitl = fly_sitl(mission, timeout_s=600)
    assert sitl.summary.completed and sitl.summary.items_reached == 10
    same_trajectory(local, sitl)
