"""Mission items flown by the quadrotor (in process, sim.flight.fly_mission), each checked
against its closed form: jump repeat counts, orbit radius and turns, ROI yaw, delays,
conditions, speeds, camera trigger positions, new home, planned speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.flight import FlightConfig, fly_mission
from uautopilot.frames import wrap_angle
from uautopilot.mission.model import DEFAULT_HOME, MavCmd, MavFrame, Mission, MissionItem
from uautopilot.mission.model import ned_to_geodetic as _n2g

REL = MavFrame.GLOBAL_RELATIVE_ALT
NAN = math.nan
ALT = 5.0  # m above home


def at(north: float, east: float, cmd=MavCmd.NAV_WAYPOINT, alt=ALT, **params) -> dict:
    lat, lon, _ = _n2g(north, east, 0.0, DEFAULT_HOME)
    return {"frame": REL, "command": cmd, "x": lat, "y": lon, "z": alt, **params}


def do(cmd, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0.0, y=0.0, z=0.0, frame=MavFrame.MISSION) -> dict:
    fields = {"param1": p1, "param2": p2, "param3": p3, "param4": p4, "x": x, "y": y, "z": z}
    return {"frame": frame, "command": cmd, **fields}


TAKEOFF = {"frame": REL, "command": MavCmd.NAV_TAKEOFF, "x": NAN, "y": NAN, "z": ALT}
LAND = {"frame": REL, "command": MavCmd.NAV_LAND, "x": NAN, "y": NAN, "z": 0.0}


def mission(*items: dict, **extra) -> Mission:
    built = [MissionItem(seq=k + 1, **{"param4": NAN, **f}) for k, f in enumerate(items)]
    return Mission(DEFAULT_HOME, tuple(built), **extra)


def fly(m: Mission, timeout_s: float | None = None):
    result = fly_mission(m, FlightConfig(timeout_s=timeout_s))
    return result, result.summary


def reached(result, seq: int) -> list[float]:
    return [t for t, label in result.events if label == f"ItemReached {seq}"]


# ------------------------------------------------------------------ DO_JUMP


def test_do_jump_repeats_param2_times():
    m = mission(TAKEOFF, at(6, 0), at(6, 6), do(MavCmd.DO_JUMP, 2, 2), LAND)
    result, s = fly(m)
    assert s.completed
    assert len(reached(result, 2)) == 3 and len(reached(result, 3)) == 3  # once + 2 repeats
    assert len(reached(result, 4)) == 3 and s.jumps == ((4, 2),)


def test_nested_jumps_count_for_the_whole_mission():
    # 2: A, 3: B, 4: jump to 3 once (inner), 5: C, 6: jump to 2 once (outer).
    # PX4 / ArduPilot never reset a jump's count, so: A B B C A B C.
    m = mission(
        TAKEOFF,
        at(5, 0),
        at(5, 5),
        do(MavCmd.DO_JUMP, 3, 1),
        at(0, 5),
        do(MavCmd.DO_JUMP, 2, 1),
        LAND,
    )
    result, s = fly(m)
    assert s.completed
    order = [int(label.split()[1]) for _, label in result.events if label.startswith("ItemR")]
    flown = [seq for seq in order if seq in (2, 3, 5)]
    assert flown == [2, 3, 3, 5, 2, 3, 5]
    assert s.jumps == ((4, 1), (6, 1))


def test_endless_jump_is_bounded_by_the_timeout_and_reported():
    m = mission(TAKEOFF, at(4, 0), at(4, 4), do(MavCmd.DO_JUMP, 2, -1), LAND)
    result, s = fly(m, timeout_s=40.0)
    assert not s.completed
    assert s.reason == "timeout (MAV_CMD_DO_JUMP (177) item 4 repeats for ever)"
    ((seq, taken),) = s.jumps
    assert seq == 4 and taken >= 2
    assert len(reached(result, 3)) == taken  # each lap reaches item 3, then jumps


# ------------------------------------------------------------------ loiters and delays


def test_loiter_turns_flies_the_circle_radius_and_turns():
    radius, turns = 4.0, 2.0
    m = mission(TAKEOFF, at(10, 0, MavCmd.NAV_LOITER_TURNS, param1=turns, param3=radius), LAND)
    result, s = fly(m)
    assert s.completed
    t_edge = reached(result, 1)[0]
    t_done = reached(result, 2)[0]
    ok = (result.t > t_edge) & (result.t < t_done)
    pos = result.states[ok, 0:3]
    r = np.hypot(pos[:, 0] - 10.0, pos[:, 1])
    on_circle = np.abs(r - radius) < 0.3
    assert on_circle.mean() > 0.8  # most of the item is on the circle (the rest: getting there)
    ang = np.unwrap(np.arctan2(pos[on_circle, 1], pos[on_circle, 0] - 10.0))
    swept = abs(ang[-1] - ang[0]) / (2 * math.pi)
    assert swept == pytest.approx(turns, abs=0.1)
    # ArduCopter faces the centre while circling
    yaw = result.states[ok, 8][on_circle]
    bearing = np.arctan2(-pos[on_circle, 1], 10.0 - pos[on_circle, 0])
    assert np.median(np.abs(wrap_angle(yaw - bearing))) < math.radians(15)  # the yaw loop lags


def test_nav_delay_and_loiter_time_hold_for_their_seconds():
    m = mission(
        TAKEOFF,
        at(3, 0),
        do(MavCmd.NAV_DELAY, 4.0, frame=MavFrame.MISSION),
        at(3, 0, MavCmd.NAV_LOITER_TIME, param1=3.0),
        LAND,
    )
    result, s = fly(m)
    assert s.completed
    assert reached(result, 3)[0] - reached(result, 2)[0] == pytest.approx(4.0, abs=0.02)
    assert reached(result, 4)[0] - reached(result, 3)[0] >= 3.0


def test_loiter_to_alt_reaches_the_altitude_over_the_point():
    m = mission(TAKEOFF, at(6, 0, MavCmd.NAV_LOITER_TO_ALT, alt=9.0), LAND)
    result, s = fly(m)
    assert s.completed
    k = np.searchsorted(result.t, reached(result, 2)[0])
    assert result.states[k, 0] == pytest.approx(6.0, abs=1.0)
    assert -result.states[k, 2] == pytest.approx(9.0, abs=0.8)


# ------------------------------------------------------------------ spline


def test_spline_waypoints_fly_a_smooth_curve_through_the_points():
    pts = [(10, 0), (10, 10), (0, 10)]
    m = mission(TAKEOFF, at(0, 0), *(at(n, e, MavCmd.NAV_SPLINE_WAYPOINT) for n, e in pts), LAND)
    result, s = fly(m)
    assert s.completed
    pos = result.states[:, 0:3]
    for n, e in pts:  # through each point
        assert np.min(np.hypot(pos[:, 0] - n, pos[:, 1] - e)) < 0.5
    # a curve, not the chords: between (10, 0) and (10, 10) it bulges off the line north = 10
    leg = (result.t > reached(result, 3)[0]) & (result.t < reached(result, 4)[0])
    assert np.max(pos[leg, 0]) > 11.0
    # smooth: the direction of the path turns continuously at the middle point (10, 10)
    k = np.argmin(np.hypot(pos[:, 0] - 10, pos[:, 1] - 10))
    before = pos[k] - pos[max(k - 250, 0)]
    after = pos[min(k + 250, len(pos) - 1)] - pos[k]
    cos = float(before[:2] @ after[:2]) / (np.linalg.norm(before[:2]) * np.linalg.norm(after[:2]))
    assert cos > math.cos(math.radians(45))  # a straight-leg corner here turns by 90 deg


# ------------------------------------------------------------------ ROI and yaw


def test_roi_location_turns_the_vehicle_to_look_at_it():
    roi_lat, roi_lon, _ = _n2g(0.0, 20.0, 0.0, DEFAULT_HOME)
    m = mission(
        TAKEOFF,
        do(MavCmd.DO_SET_ROI_LOCATION, x=roi_lat, y=roi_lon, z=0.0, frame=REL),
        at(15, 0),
        do(MavCmd.DO_SET_ROI_NONE),
        at(15, 5),
        LAND,
    )
    result, s = fly(m)
    assert s.completed
    t0, t1 = reached(result, 2)[0] + 3.0, reached(result, 3)[0]
    ok = (result.t > t0) & (result.t < t1)
    pos, yaw = result.states[ok, 0:3], result.states[ok, 8]
    bearing = np.arctan2(20.0 - pos[:, 1], 0.0 - pos[:, 0])
    assert np.max(np.abs(wrap_angle(yaw - bearing))) < math.radians(5)
    # after DO_SET_ROI_NONE the leg east is flown facing along it (east)
    k = np.searchsorted(result.t, reached(result, 5)[0])
    assert abs(wrap_angle(result.states[k, 8] - math.pi / 2)) < math.radians(5)


def test_do_set_roi_mode_0_with_a_location_is_arduPilots_roi():
    roi_lat, roi_lon, _ = _n2g(-20.0, 0.0, 0.0, DEFAULT_HOME)
    m = mission(TAKEOFF, do(MavCmd.DO_SET_ROI, 0, x=roi_lat, y=roi_lon, frame=REL), at(0, 8), LAND)
    result, _ = fly(m)
    k = np.searchsorted(result.t, reached(result, 3)[0])
    pos = result.states[k]
    assert abs(wrap_angle(pos[8] - math.atan2(-pos[1], -20.0 - pos[0]))) < math.radians(5)


# ------------------------------------------------------------------ speeds and home


def test_change_speed_ground_climb_and_descent():
    m = mission(
        do(MavCmd.DO_CHANGE_SPEED, 2, 1.0),
        TAKEOFF,
        do(MavCmd.DO_CHANGE_SPEED, 1, 4.0),
        at(30, 0),
        do(MavCmd.DO_CHANGE_SPEED, 3, 0.5),
        LAND,
    )
    result, s = fly(m)
    assert s.completed
    v = result.states[:, 3:6]
    climb = (result.t > 1.0) & (result.t < reached(result, 2)[0] - 1.0)
    assert np.max(-v[climb, 2]) == pytest.approx(1.0, abs=0.15)
    leg = (result.t > reached(result, 3)[0]) & (result.t < reached(result, 4)[0])
    assert np.max(np.hypot(v[leg, 0], v[leg, 1])) == pytest.approx(4.0, abs=0.3)
    descent = result.t > reached(result, 5)[0]
    assert np.max(v[descent, 2]) == pytest.approx(0.5, abs=0.15)


def test_planned_hover_speed_is_the_missions_cruise_speed():
    result, s = fly(mission(TAKEOFF, at(30, 0), LAND, hover_speed_m_s=4.0))
    assert s.completed
    v = result.states[:, 3:6]
    assert np.max(np.hypot(v[:, 0], v[:, 1])) == pytest.approx(4.0, abs=0.3)


def test_do_set_home_moves_where_rtl_returns():
    lat, lon, _ = _n2g(8.0, 8.0, 0.0, DEFAULT_HOME)
    rtl = {"frame": MavFrame.MISSION, "command": MavCmd.NAV_RETURN_TO_LAUNCH}
    m = mission(TAKEOFF, do(MavCmd.DO_SET_HOME, 0, x=lat, y=lon, z=0, frame=REL), at(0, 8), rtl)
    result, s = fly(m)
    assert s.completed
    assert result.states[-1, 0] == pytest.approx(8.0, abs=0.5)
    assert result.states[-1, 1] == pytest.approx(8.0, abs=0.5)
    assert any("MAV_CMD_DO_SET_HOME (179)" in a for a in s.payload_actions)


# ------------------------------------------------------------------ conditions


def test_condition_delay_holds_the_do_items_after_it():
    m = mission(
        TAKEOFF,
        do(MavCmd.DO_DIGICAM_CONTROL, x=1.0),
        do(MavCmd.CONDITION_DELAY, 3.0),
        do(MavCmd.DO_DIGICAM_CONTROL, x=1.0),
        at(20, 0),
        LAND,
    )
    _, s = fly(m)
    assert s.completed
    now, later = s.photos
    assert (now["seq"], later["seq"]) == (2, 4)
    assert later["t_s"] - now["t_s"] == pytest.approx(3.0, abs=0.01)
    assert later["north_m"] > now["north_m"] + 1.0  # taken on the way to item 5


def test_condition_distance_fires_within_the_distance_of_the_next_waypoint():
    m = mission(
        TAKEOFF,
        do(MavCmd.CONDITION_DISTANCE, 6.0),
        do(MavCmd.DO_DIGICAM_CONTROL, x=1.0),
        at(25, 0),
        LAND,
    )
    _, s = fly(m)
    (photo,) = s.photos
    dist = math.dist((photo["north_m"], photo["east_m"], photo["down_m"]), (25.0, 0.0, -ALT))
    assert dist == pytest.approx(6.0, abs=0.1)


# ------------------------------------------------------------------ camera


def test_trigger_distance_photo_positions_are_every_d_metres():
    # each photo is taken once the vehicle is d from the last one, a few mm further each time,
    # so a leg of exactly 4 d would leave its last photo to overshoot: 40.5 m
    d, length = 10.0, 40.5
    m = mission(
        TAKEOFF,
        at(0, 0),
        do(MavCmd.DO_SET_CAM_TRIGG_DIST, d, 0, 1),
        at(length, 0),
        do(MavCmd.DO_SET_CAM_TRIGG_DIST, 0, 0, 0),
        LAND,
    )
    _, s = fly(m)
    assert s.completed
    norths = [p["north_m"] for p in s.photos]
    assert norths == pytest.approx([0.0, 10.0, 20.0, 30.0, 40.0], abs=0.3)
    assert all(p["trigger"] == "distance" and p["seq"] == 3 for p in s.photos)
    lat, lon, _ = _n2g(20.0, 0.0, 0.0, DEFAULT_HOME)
    assert (s.photos[2]["lat_deg"], s.photos[2]["lon_deg"]) == pytest.approx((lat, lon), abs=3e-6)
    assert s.photos[2]["alt_amsl_m"] == pytest.approx(DEFAULT_HOME.alt_amsl_m + ALT, abs=0.3)


def test_image_capture_interval_count_and_gimbal():
    m = mission(
        TAKEOFF,
        do(MavCmd.DO_MOUNT_CONTROL, -90.0, 0.0, 45.0),
        do(MavCmd.IMAGE_START_CAPTURE, 0, 2.0, 3),
        at(30, 0),
        do(MavCmd.VIDEO_START_CAPTURE),
        do(MavCmd.SET_CAMERA_MODE, 0, 1),
        LAND,
    )
    _, s = fly(m)
    assert s.completed
    times = [p["t_s"] for p in s.photos]
    assert len(times) == 3 and np.diff(times) == pytest.approx([2.0, 2.0], abs=0.01)
    assert all((p["gimbal_pitch_deg"], p["gimbal_yaw_deg"]) == (-90.0, 45.0) for p in s.photos)
    texts = " | ".join(s.payload_actions)
    assert "MAV_CMD_VIDEO_START_CAPTURE (2500): video on" in texts
    assert "MAV_CMD_SET_CAMERA_MODE (530): camera mode video" in texts


def test_a_mission_without_a_takeoff_climbs_vertically_to_its_first_item_first():
    # PX4's rule (ArduCopter refuses such a mission): a fixed-wing style mission flies too
    result, s = fly(mission(at(10, 0, alt=6.0), LAND))
    assert s.completed and s.items_reached == 2
    climbing = result.states[:, 2] > -5.5
    before = result.t < reached(result, 1)[0] - 6.0
    pos = result.states[climbing & before & (result.t > 0.5)]
    assert np.max(np.hypot(pos[:, 0], pos[:, 1])) < 0.2  # straight up where it was
    k = np.searchsorted(result.t, reached(result, 1)[0])
    assert result.states[k, 0] == pytest.approx(10.0, abs=1.0)
