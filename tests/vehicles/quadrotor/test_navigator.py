"""The mission navigator, flown with a perfect point-mass follower and a lagging tracker."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tests.support.common import HOME, MISSIONS
from uautopilot.errors import InvalidInputError
from uautopilot.mission.formats import parse_plan, parse_wpl
from uautopilot.mission.model import (
    LocalMission,
    MavCmd,
    MavFrame,
    Mission,
    MissionError,
    MissionItem,
    ned_to_geodetic,
    to_local,
)
from uautopilot.vehicles.events import (
    CurrentItemChanged,
    DisarmRequested,
    ItemReached,
    Landed,
    MissionComplete,
)
from uautopilot.vehicles.quadrotor.navigator import (
    Navigator,
    NavigatorParams,
    NavMode,
    NavPhase,
    VehicleStateNed,
)

NAN = math.nan
DT = 0.02
REL = MavFrame.GLOBAL_RELATIVE_ALT


def box() -> LocalMission:
    return to_local(parse_plan((MISSIONS / "box_20m.plan").read_text()))


def survey() -> LocalMission:
    return to_local(parse_wpl((MISSIONS / "survey_multi_alt.waypoints").read_text()))


def hover() -> LocalMission:
    return to_local(parse_wpl((MISSIONS / "takeoff_hover_land.waypoints").read_text()))


def local_mission(*specs) -> LocalMission:
    """specs: (command, north, east, alt_above_home, param1, param2, param3, param4)."""
    items = []
    for k, spec in enumerate(specs):
        cmd, n, e, alt, *params = spec
        params = [*params, 0.0, 0.0, 0.0, 0.0][:4]
        if n is None:
            lat = lon = NAN
        else:
            lat, lon, _ = ned_to_geodetic(n, e, 0.0, HOME)
        frame = MavFrame.MISSION if cmd == MavCmd.DO_CHANGE_SPEED else REL
        p1, p2, p3, p4 = params
        items.append(
            MissionItem(
                k + 1, frame, cmd, param1=p1, param2=p2, param3=p3, param4=p4, x=lat, y=lon, z=alt
            )
        )
    return to_local(Mission(HOME, tuple(items)))


def ground_state(pos=(0.0, 0.0, 0.0), yaw=0.0, **kw) -> VehicleStateNed:
    return VehicleStateNed(np.array(pos, float), np.zeros(3), yaw, **kw)


class Flight:
    """Runs a navigator against a follower and keeps every output."""

    def __init__(self, mission, params=None, start=(0.0, 0.0, 0.0), tau=None, ground=None):
        self.nav = Navigator(mission, params)
        self.pos = np.array(start, float)
        self.vel = np.zeros(3)
        self.yaw = 0.0
        self.tau = tau  # None: perfect follower; else a first-order tracker with feed-forward
        self.ground = ground  # down coordinate of a hard ground with a contact flag, or None
        self.outputs = []
        self.states = []

    def state(self) -> VehicleStateNed:
        landed = None
        if self.ground is not None:
            landed = bool(self.pos[2] >= self.ground - 1e-9)
        return VehicleStateNed(self.pos.copy(), self.vel.copy(), self.yaw, landed=landed)

    def step(self):
        state = self.state()
        out = self.nav.step(state, DT)
        sp = out.setpoint
        if self.tau is None:
            new = sp.position_ned.copy()
        else:
            new = self.pos + DT * (sp.velocity_ned + (sp.position_ned - self.pos) / self.tau)
        if self.ground is not None:
            new[2] = min(new[2], self.ground)
        self.vel = (new - self.pos) / DT
        self.pos = new
        self.yaw = sp.yaw_rad
        self.states.append(state)
        self.outputs.append(out)
        return out

    def run(self, t_max: float, until=lambda out: out.phase == NavPhase.LANDED):
        for _ in range(round(t_max / DT)):
            out = self.step()
            if until(out):
                return self
        raise AssertionError(f"not done after {t_max} s: phase {self.outputs[-1].phase}")

    def events(self):
        return [ev for out in self.outputs for ev in out.events]

    def positions(self):
        return np.array([o.setpoint.position_ned for o in self.outputs])


def targets(mission: LocalMission) -> dict[int, np.ndarray]:
    """The point each navigation item's leg ends at, for a flight starting at home."""
    out, here = {}, np.zeros(3)
    for li in mission.items:
        if li.command in (MavCmd.DO_CHANGE_SPEED, MavCmd.CONDITION_YAW):
            continue
        p = here.copy()
        for axis, value in enumerate((li.north_m, li.east_m, li.down_m)):
            if value is not None:
                p[axis] = value
        out[li.seq] = here = p
    return out


# ------------------------------------------------------------------ the box, flown perfectly


@pytest.fixture(scope="module")
def box_flight():
    return Flight(box()).run(120.0)


def test_box_items_reached_in_order_once_then_complete_and_disarm(box_flight):
    events = box_flight.events()
    reached = [ev.seq for ev in events if isinstance(ev, ItemReached)]
    assert reached == [1, 2, 3, 4, 5, 6, 7, 8]
    current = [ev.seq for ev in events if isinstance(ev, CurrentItemChanged)]
    assert current == [1, 2, 3, 4, 5, 6, 7, 8]
    tail = events[-4:]
    assert tail == [ItemReached(8), Landed(), MissionComplete(), DisarmRequested()]
    assert sum(isinstance(ev, MissionComplete) for ev in events) == 1
    last = box_flight.outputs[-1]
    assert last.disarm_request and not last.arm_request
    assert all(o.arm_request and not o.disarm_request for o in box_flight.outputs[:-1])
    np.testing.assert_allclose(last.setpoint.position_ned, [0, 0, 0], atol=1e-9)
    # 10 m up at 3 m/s, 80 m at 2 m/s, 10 m down, 1 s of landing detection: about 62 s.
    assert 55.0 < len(box_flight.outputs) * DT < 70.0


def test_box_setpoint_increments_are_speed_limited(box_flight):
    p = NavigatorParams()
    steps = np.diff(np.vstack([[0, 0, 0], box_flight.positions()]), axis=0)
    horizontal = np.hypot(steps[:, 0], steps[:, 1])
    assert horizontal.max() <= 2.0 * DT + 1e-9  # the box is flown at 2 m/s
    assert horizontal.max() >= 2.0 * DT - 1e-9  # and it does reach 2 m/s
    vz_max = max(p.max_climb_speed_m_s, p.max_descent_speed_m_s)
    assert np.abs(steps[:, 2]).max() <= vz_max * DT + 1e-9
    speeds = np.array([np.linalg.norm(o.setpoint.velocity_ned) for o in box_flight.outputs])
    accels = np.array([np.linalg.norm(o.setpoint.acceleration_ned) for o in box_flight.outputs])
    assert speeds.max() <= p.max_climb_speed_m_s + 1e-9
    # the acceleration limit holds on every step but the arrival step, where the last
    # fraction of a step's deceleration and the stop fall together (less than 2 a)
    a_max = max(p.accel_xy_m_s2, p.accel_z_m_s2)
    arrival = np.array([not o.setpoint.velocity_ned.any() for o in box_flight.outputs])
    assert accels[~arrival].max() <= a_max + 1e-9
    assert accels.max() < 2 * a_max


def _cross_track(points, a, b):
    u = (b - a) / np.linalg.norm(b - a)
    rel = points - a
    along = rel @ u
    return np.linalg.norm(rel - np.outer(along, u), axis=1), along


@pytest.mark.parametrize("which", ["box", "survey"])
def test_setpoint_lies_on_the_leg_line(which, box_flight):
    mission = box() if which == "box" else survey()
    flight = box_flight if which == "box" else Flight(survey()).run(200.0)
    ends = targets(mission)
    seqs = sorted(ends)
    checked = 0
    for prev, seq in zip([None, *seqs], seqs, strict=False):
        a = np.zeros(3) if prev is None else ends[prev]
        b = ends[seq]
        if np.linalg.norm(b - a) < 1e-6 or mission.items[seq - 1].command == 20:
            continue
        pts = np.array(
            [
                o.setpoint.position_ned
                for o in flight.outputs
                if o.current_seq == seq and o.phase in (NavPhase.CRUISE, NavPhase.TAKEOFF)
            ]
        )
        xt, along = _cross_track(pts, a, b)
        assert xt.max() < 1e-9, f"item {seq}: setpoint {xt.max()} m off the leg line"
        assert along.min() >= -1e-9 and along.max() <= np.linalg.norm(b - a) + 1e-9
        checked += 1
    assert checked >= 5


def test_yaw_is_rate_limited_and_faces_along_the_box_legs(box_flight):
    p = NavigatorParams()
    yaws = np.array([0.0] + [o.setpoint.yaw_rad for o in box_flight.outputs])
    dyaw = np.abs(np.angle(np.exp(1j * np.diff(yaws))))
    assert dyaw.max() <= p.yaw_rate_max_rad_s * DT + 1e-12
    reached_yaw = {
        ev.seq: o.setpoint.yaw_rad
        for o in box_flight.outputs
        for ev in o.events
        if isinstance(ev, ItemReached)
    }
    for seq, heading in ((4, 0.0), (5, math.pi / 2), (6, math.pi), (7, -math.pi / 2)):
        assert abs(math.remainder(reached_yaw[seq] - heading, 2 * math.pi)) < 1e-3


def test_landing_slows_to_land_speed_near_the_ground(box_flight):
    p = NavigatorParams()
    descent = [o.setpoint.velocity_ned[2] for o in box_flight.outputs if o.phase == NavPhase.LAND]
    assert max(descent) <= p.max_descent_speed_m_s + 1e-9
    assert max(descent) > 1.0  # fast above land_alt2 ...
    lows = [
        o.setpoint.velocity_ned[2]
        for o in box_flight.outputs
        if o.phase == NavPhase.LAND and -o.setpoint.position_ned[2] < p.land_alt2_m - 0.5
    ]
    assert max(lows) == pytest.approx(p.land_speed_m_s, abs=1e-9)  # ... land speed below
    # landing is detected land_detect_time after the vehicle came within land_detect_height
    # of the ground moving slower than land_detect_speed (and stayed so)
    quiet = [
        -s.position_ned[2] <= p.land_detect_height_m
        and np.abs(s.velocity_ned).max() <= p.land_detect_speed_m_s
        for s in box_flight.states
    ]
    first = len(quiet) - quiet[::-1].index(False)
    assert all(quiet[first:])
    assert (len(quiet) - first) * DT == pytest.approx(p.land_detect_time_s, abs=DT + 1e-9)


def test_box_with_a_lagging_tracker():
    flight = Flight(box(), tau=0.3).run(150.0)
    reached = [ev.seq for ev in flight.events() if isinstance(ev, ItemReached)]
    assert reached == [1, 2, 3, 4, 5, 6, 7, 8]
    assert flight.events()[-1] == DisarmRequested()
    assert np.linalg.norm(flight.pos) < 0.1


def test_deterministic(box_flight):
    again = Flight(box()).run(120.0)
    assert len(again.outputs) == len(box_flight.outputs)
    np.testing.assert_array_equal(again.positions(), box_flight.positions())


# ------------------------------------------------------------------ speed, yaw, loiter


def test_do_change_speed_takes_effect():
    flight = Flight(survey()).run(200.0)

    def peak(seq):
        return max(
            np.hypot(*o.setpoint.velocity_ned[:2]) for o in flight.outputs if o.current_seq == seq
        )

    assert peak(4) == pytest.approx(3.0, abs=1e-9)  # 40 m leg after "3 m/s"
    assert peak(9) == pytest.approx(1.5, abs=1e-9)  # 40 m leg after "1.5 m/s"
    reached = [ev.seq for ev in flight.events() if isinstance(ev, ItemReached)]
    assert reached == list(range(1, 12))


def test_set_params_changes_speed_in_flight():
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0),
        (MavCmd.NAV_WAYPOINT, 60.0, 0.0, 5.0, 0.0, 0.0, 0.0, NAN),
    )
    flight = Flight(mission)
    flight.run(60.0, until=lambda o: o.current_seq == 2 and o.setpoint.position_ned[0] > 10.0)
    assert np.hypot(*flight.outputs[-1].setpoint.velocity_ned[:2]) == pytest.approx(2.0)
    flight.nav.set_params(replace(flight.nav.params, cruise_speed_m_s=1.0))
    # decelerating from 2 to 1 m/s, jerk-limited: 1 m/s < a^2 / J, a triangle of
    # deceleration of 2 sqrt(1 / J) = 1 s
    for _ in range(round(2.0 * math.sqrt(1.0 / flight.nav.params.jerk_m_s3) / DT) + 1):
        flight.step()
    speed = np.hypot(*flight.outputs[-1].setpoint.velocity_ned[:2])
    assert speed == pytest.approx(1.0, abs=1e-9)
    flight.run(120.0)
    xt, _ = _cross_track(
        np.array(
            [
                o.setpoint.position_ned
                for o in flight.outputs
                if o.current_seq == 2 and o.phase == NavPhase.CRUISE
            ]
        ),
        np.array([0, 0, -5.0]),
        targets(mission)[2],
    )
    assert xt.max() < 1e-9


def test_waypoint_yaw_and_condition_yaw():
    flight = Flight(survey()).run(200.0)
    yaw_at = {
        ev.seq: o.setpoint.yaw_rad
        for o in flight.outputs
        for ev in o.events
        if isinstance(ev, ItemReached)
    }
    assert yaw_at[5] == pytest.approx(math.pi / 2, abs=1e-12)  # param4 = 90 deg
    assert abs(yaw_at[6]) == pytest.approx(math.pi, abs=1e-12)  # 180 deg
    assert yaw_at[9] == pytest.approx(0.0, abs=1e-12)
    # CONDITION_YAW 270 deg absolute, counter-clockwise, 30 deg/s: from 0 down to -90 in 3 s
    turning = [o.setpoint.yaw_rad for o in flight.outputs if o.current_seq == 10]
    assert len(turning) * DT == pytest.approx(3.0, abs=DT + 1e-9)
    assert np.all(np.diff(turning) < 0) and yaw_at[10] == pytest.approx(-math.pi / 2, abs=1e-12)
    # the hold time of item 6 (2 s) is kept
    held = [o for o in flight.outputs if o.current_seq == 6 and o.phase == NavPhase.HOLD]
    assert len(held) * DT == pytest.approx(2.0, abs=DT + 1e-9)


def test_loiter_holds_for_its_time():
    flight = Flight(hover()).run(60.0)
    held = [o for o in flight.outputs if o.current_seq == 2 and o.phase == NavPhase.HOLD]
    assert len(held) * DT == pytest.approx(5.0, abs=DT + 1e-9)
    for o in held:
        np.testing.assert_allclose(o.setpoint.position_ned, [0, 0, -5.0], atol=1e-9)
        assert not o.setpoint.velocity_ned.any()
    reached = [ev.seq for ev in flight.events() if isinstance(ev, ItemReached)]
    assert reached == [1, 2, 3]


def test_takeoff_nan_altitude_uses_mis_takeoff_alt():
    mission = local_mission((MavCmd.NAV_TAKEOFF, None, None, NAN))
    flight = Flight(mission).run(30.0)
    top = min(o.setpoint.position_ned[2] for o in flight.outputs)
    assert top == pytest.approx(-NavigatorParams().takeoff_alt_m, abs=1e-12)
    assert flight.events()[-3:] == [Landed(), MissionComplete(), DisarmRequested()]


# ------------------------------------------------------------------ RTL, land, hold


def test_rtl_item_climbs_goes_home_and_lands():
    params = NavigatorParams(rtl_alt_m=15.0)
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0),
        (MavCmd.NAV_WAYPOINT, 30.0, 10.0, 5.0, 0.0, 0.0, 0.0, NAN),
        (MavCmd.NAV_RETURN_TO_LAUNCH, None, None, 0.0),
    )
    flight = Flight(mission, params).run(120.0)
    rtl = [o for o in flight.outputs if o.current_seq == 3]
    pts = np.array([o.setpoint.position_ned for o in rtl])
    assert pts[:, 2].min() == pytest.approx(-15.0, abs=1e-12)
    # the horizontal move home happens at 15 m: every setpoint off the start column and off
    # home is at RTL altitude
    horizontal = np.hypot(pts[:, 0], pts[:, 1])
    moving = (horizontal > 1e-6) & (np.hypot(pts[:, 0] - 30.0, pts[:, 1] - 10.0) > 1e-6)
    np.testing.assert_allclose(pts[moving, 2], -15.0, atol=1e-12)
    np.testing.assert_allclose(flight.pos, [0, 0, 0], atol=1e-9)
    assert flight.events()[-4:] == [ItemReached(3), Landed(), MissionComplete(), DisarmRequested()]


def test_rtl_lands_at_the_nearest_rally_point_when_it_is_nearer_than_home():
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0),
        (MavCmd.NAV_WAYPOINT, 30.0, 10.0, 5.0, 0.0, 0.0, 0.0, NAN),
        (MavCmd.NAV_RETURN_TO_LAUNCH, None, None, 0.0),
    )
    # (40, 0) is 14.1 m from (30, 10), (-5, 0) 36.4 m, home 31.6 m: the first
    flight = Flight(mission)
    flight.nav.set_rally_points([(-5.0, 0.0, -10.0), (40.0, 0.0, -10.0)])
    flight.run(120.0)
    np.testing.assert_allclose(flight.pos, [40.0, 0, 0], atol=1e-8)
    assert flight.events()[-3:] == [Landed(), MissionComplete(), DisarmRequested()]
    # a rally point farther than home: home
    far = Flight(mission)
    far.nav.set_rally_points([(100.0, 0.0, -10.0)])
    far.run(120.0)
    np.testing.assert_allclose(far.pos, [0, 0, 0], atol=1e-8)


def test_rtl_over_home_does_not_climb():
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0), (MavCmd.NAV_RETURN_TO_LAUNCH, None, None, 0.0)
    )
    flight = Flight(mission).run(60.0)
    assert min(o.setpoint.position_ned[2] for o in flight.outputs) == pytest.approx(-5.0)


def test_mission_ending_in_the_air_lands_where_it_is():
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0),
        (MavCmd.NAV_WAYPOINT, 10.0, 0.0, 5.0, 0.0, 0.0, 0.0, NAN),
    )
    flight = Flight(mission).run(60.0)
    np.testing.assert_allclose(flight.pos, [10.0, 0, 0], atol=1e-8)
    events = flight.events()
    assert events[-4:] == [ItemReached(2), Landed(), MissionComplete(), DisarmRequested()]
    assert flight.outputs[-1].item_index == 2 and flight.outputs[-1].current_seq == 2


def test_hold_brakes_on_the_line_and_resume_finishes():
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0),
        (MavCmd.NAV_WAYPOINT, 40.0, 0.0, 5.0, 0.0, 0.0, 0.0, NAN),
    )
    flight = Flight(mission)
    flight.run(60.0, until=lambda o: o.setpoint.position_ned[0] > 15.0)
    assert flight.nav.command_hold()
    x_at_command = flight.outputs[-1].setpoint.position_ned[0]
    for _ in range(int(5.0 / DT)):
        out = flight.step()
    assert out.mode == NavMode.HOLD and out.phase == NavPhase.HOLD
    # the jerk-limited stop from 2 m/s (2 < a^2 / J: a triangle): v sqrt(v / J) = 1.414 m
    stop = 2.0 * math.sqrt(2.0 / flight.nav.params.jerk_m_s3)
    assert out.setpoint.position_ned[0] - x_at_command == pytest.approx(stop, abs=0.01)
    np.testing.assert_allclose(out.setpoint.position_ned[1:], [0, -5.0], atol=1e-9)
    assert flight.nav.command_resume()
    flight.run(60.0)
    assert [ev.seq for ev in flight.events() if isinstance(ev, ItemReached)] == [1, 2]
    np.testing.assert_allclose(flight.pos, [40.0, 0, 0], atol=1e-8)


def test_commanded_land_and_rtl():
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0),
        (MavCmd.NAV_WAYPOINT, 40.0, 0.0, 5.0, 0.0, 0.0, 0.0, NAN),
    )
    flight = Flight(mission)
    flight.run(60.0, until=lambda o: o.setpoint.position_ned[0] > 10.0)
    assert flight.nav.command_land()
    flight.run(60.0)
    events = flight.events()
    assert MissionComplete() not in events and events[-2:] == [Landed(), DisarmRequested()]
    assert flight.outputs[-1].mode == NavMode.LAND
    # the jerk-limited stop from 2 m/s: v sqrt(v / J) = 1.414 m on from x = 10 m
    assert 11.4 < flight.pos[0] < 11.5 and flight.pos[2] == pytest.approx(0.0, abs=1e-12)
    assert not flight.nav.command_rtl()  # landed: nothing to return from

    flight = Flight(mission, NavigatorParams(rtl_alt_m=8.0))
    flight.run(60.0, until=lambda o: o.setpoint.position_ned[0] > 10.0)
    assert flight.nav.command_rtl()
    flight.run(90.0)
    assert min(o.setpoint.position_ned[2] for o in flight.outputs) == pytest.approx(-8.0)
    np.testing.assert_allclose(flight.pos, [0, 0, 0], atol=1e-9)
    steps = np.diff(flight.positions(), axis=0)
    assert np.hypot(steps[:, 0], steps[:, 1]).max() <= 2.0 * DT + 1e-9


# ------------------------------------------------------------------ ground, arming, landing


def test_waits_for_arming_on_the_ground():
    nav = Navigator(hover())
    for _ in range(10):
        out = nav.step(ground_state(armed=False), DT)
        assert out.phase == NavPhase.WAIT_ARM and out.arm_request and not out.disarm_request
        np.testing.assert_array_equal(out.setpoint.position_ned, [0, 0, 0])
    out = nav.step(ground_state(armed=True), DT)
    assert out.phase == NavPhase.TAKEOFF and CurrentItemChanged(1) in out.events
    out = nav.step(ground_state(armed=True), DT)
    assert out.setpoint.position_ned[2] < 0  # climbing


def test_landed_flag_from_the_simulator():
    # ground 0.3 m below home: the carrot keeps descending until the contact flag is set
    flight = Flight(hover(), ground=0.3).run(60.0)
    assert flight.events()[-3:] == [Landed(), MissionComplete(), DisarmRequested()]
    assert flight.pos[2] == pytest.approx(0.3)
    # it pushes at most a couple of steps at land speed past the contact point
    land_speed = NavigatorParams().land_speed_m_s
    assert max(o.setpoint.position_ned[2] for o in flight.outputs) < 0.3 + 3 * land_speed * DT


def test_carrot_waits_for_a_stuck_vehicle():
    params = NavigatorParams()
    nav = Navigator(local_mission((MavCmd.NAV_TAKEOFF, None, None, 10.0)))
    for _ in range(500):
        out = nav.step(ground_state(), DT)  # the vehicle never leaves the ground
    assert -out.setpoint.position_ned[2] <= params.max_tracking_error_m + 1e-9
    assert out.phase == NavPhase.TAKEOFF


def test_empty_mission_and_missing_takeoff():
    with pytest.raises(MissionError, match="the mission has no items"):
        Navigator(LocalMission(HOME, ()))
    mission = local_mission(
        (MavCmd.DO_CHANGE_SPEED, None, None, 0.0, 1.0, 3.0, -1.0),
        (MavCmd.NAV_WAYPOINT, 10.0, 0.0, 5.0),
    )
    # on the ground it climbs vertically to the waypoint's altitude first (PX4's rule) ...
    flight = Flight(mission).run(60.0)
    assert [ev.seq for ev in flight.events() if isinstance(ev, ItemReached)] == [1, 2]
    # ... but a mission whose first navigation item is a landing or an RTL cannot start there
    rtl = local_mission((MavCmd.NAV_RETURN_TO_LAUNCH, None, None, 0.0))
    with pytest.raises(MissionError) as info:
        Navigator(rtl).step(ground_state(), DT)
    assert str(info.value).startswith(
        "item 1: the vehicle is on the ground and the first "
        "navigation item is MAV_CMD_NAV_RETURN_TO_LAUNCH (20), not a takeoff"
    )
    # the same mission started in the air is flown
    flight = Flight(mission, start=(0.0, 0.0, -5.0)).run(60.0)
    assert [ev.seq for ev in flight.events() if isinstance(ev, ItemReached)] == [1, 2]


def test_items_after_a_landing_are_rejected():
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0),
        (MavCmd.NAV_LAND, None, None, 0.0),
        (MavCmd.NAV_WAYPOINT, 10.0, 0.0, 5.0),
    )
    with pytest.raises(
        MissionError,
        match=r"item 3: MAV_CMD_NAV_WAYPOINT \(16\) follows "
        r"MAV_CMD_NAV_LAND \(21\) \(item 2\)",
    ):
        Navigator(mission)


def test_bad_inputs():
    with pytest.raises(InvalidInputError, match="cruise_speed_m_s"):
        NavigatorParams(cruise_speed_m_s=-1.0)
    with pytest.raises(InvalidInputError, match="exceeds max_speed_xy_m_s"):
        NavigatorParams(cruise_speed_m_s=20.0)
    with pytest.raises(InvalidInputError, match="land_alt1_m"):
        NavigatorParams(land_alt1_m=1.0)
    nav = Navigator(hover())
    with pytest.raises(InvalidInputError, match="dt"):
        nav.step(ground_state(), 0.0)
    with pytest.raises(InvalidInputError, match="position_ned"):
        VehicleStateNed(np.array([0, np.nan, 0]), np.zeros(3), 0.0)
    with pytest.raises(InvalidInputError, match="LocalMission"):
        Navigator(parse_wpl((MISSIONS / "takeoff_hover_land.waypoints").read_text()))


def test_hold_during_the_final_landing_then_resume_lands():
    flight = Flight(local_mission((MavCmd.NAV_TAKEOFF, None, None, 8.0)))
    flight.run(60.0, until=lambda o: o.phase == NavPhase.LAND and o.setpoint.position_ned[2] > -6)
    assert flight.nav.command_hold()
    for _ in range(100):
        out = flight.step()
    assert out.phase == NavPhase.HOLD and not out.setpoint.velocity_ned.any()
    assert flight.nav.command_resume()
    flight.run(60.0)
    assert flight.events()[-3:] == [Landed(), MissionComplete(), DisarmRequested()]


def test_the_reference_is_jerk_limited_and_its_feed_forward_consistent():
    # PX4's auto trajectories (MPC_JERK_AUTO): the carrot's acceleration never steps
    mission = local_mission(
        (MavCmd.NAV_TAKEOFF, None, None, 5.0),
        (MavCmd.NAV_WAYPOINT, 20.0, 0.0, 5.0, 0.0, 0.0, 0.0, NAN),
        (MavCmd.NAV_WAYPOINT, 20.0, 20.0, 8.0, 0.0, 0.0, 0.0, NAN),
    )
    flight = Flight(mission).run(200.0)
    assert flight.outputs[-1].phase == NavPhase.LANDED
    p = flight.nav.params
    sps = [o.setpoint for o in flight.outputs]
    pos = np.array([s.position_ned for s in sps])
    vel = np.array([s.velocity_ned for s in sps])
    acc = np.array([s.acceleration_ned for s in sps])
    jerk = np.array([s.jerk_ned for s in sps])
    assert np.linalg.norm(jerk, axis=1).max() <= p.jerk_m_s3 * (1.0 + 1e-9)
    assert np.linalg.norm(acc[:, :2], axis=1).max() <= p.accel_xy_m_s2 + 1e-9
    assert np.abs(acc[:, 2]).max() <= p.accel_z_m_s2 + 1e-9
    # the jerk is the acceleration's rate, and the acceleration is continuous
    np.testing.assert_allclose(np.diff(acc, axis=0) / DT, jerk[1:], atol=1e-6)
    # the velocity is the position's rate (to the jerk term of one period)
    np.testing.assert_allclose(np.diff(pos, axis=0) / DT, vel[1:], atol=p.accel_xy_m_s2 * DT)
