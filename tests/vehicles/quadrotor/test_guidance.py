"""Guidance (the runtime's Vehicle requests and per-step setpoint), flown with a point mass.

The follower is perfect (the state is the setpoint each step) unless a test says otherwise;
control runs at 250 Hz as in the runtime.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from tests.support.common import HOME, MISSIONS
from tests.vehicles.quadrotor.test_smoothing import seven_piece_time
from uautopilot.errors import InvalidInputError
from uautopilot.mission.formats import parse_plan
from uautopilot.mission.model import (
    HomePosition,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
    ned_to_geodetic,
)
from uautopilot.vehicles.events import (
    CurrentItemChanged,
    DisarmRequested,
    GuidanceMode,
    ItemReached,
    Landed,
    LandedState,
    MissionComplete,
    MissionState,
    ModeChanged,
    TakeoffComplete,
)
from uautopilot.vehicles.quadrotor.guidance import Guidance, GuidanceOutput
from uautopilot.vehicles.quadrotor.navigator import (
    Navigator,
    NavigatorParams,
    NavPhase,
    VehicleStateNed,
)
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

DT = 1.0 / 250.0
NAN = math.nan
REL = MavFrame.GLOBAL_RELATIVE_ALT
P = NavigatorParams()


def box() -> Mission:
    return parse_plan((MISSIONS / "box_20m.plan").read_text())


def mission(*specs) -> Mission:
    """specs: (command, north, east, alt above home, param1, param2); north None = here."""
    items = []
    for k, (cmd, n, e, alt, *params) in enumerate(specs):
        p1, p2 = [*params, 0.0, 0.0][:2]
        if n is None:
            lat = lon = NAN
        else:
            lat, lon, _ = ned_to_geodetic(n, e, 0.0, HOME)
        frame = MavFrame.MISSION if cmd == MavCmd.DO_CHANGE_SPEED else REL
        items.append(
            MissionItem(k + 1, frame, cmd, param1=p1, param2=p2, param4=NAN, x=lat, y=lon, z=alt)
        )
    return Mission(HOME, tuple(items))


TAKEOFF, WP, LAND, SPEED = MavCmd.NAV_TAKEOFF, MavCmd.NAV_WAYPOINT, MavCmd.NAV_LAND, 178


class Sim:
    """A Guidance driven by a point-mass vehicle; keeps every output and state."""

    def __init__(self, params=None, start=(0.0, 0.0, 0.0), tau=None):
        self.g = Guidance(HOME, params)
        self.x = np.zeros(12)
        self.x[0:3] = start
        self.tau = tau  # None: perfect follower; else first-order tracking with feed-forward
        self.outputs: list[GuidanceOutput] = []
        self.positions: list[np.ndarray] = []

    def step(self, offboard=None) -> GuidanceOutput:
        out = self.g.step(self.x, DT, offboard)
        sp = out.setpoint
        pos = self.x[0:3]
        if sp is None:
            new = pos.copy()
            if out.armed is False and pos[2] < 0:  # motors off in the air: it falls
                new[2] = min(0.0, pos[2] + 5.0 * DT)
        elif self.tau is None:
            new = sp.position_ned.copy()
        else:
            ff = sp.velocity_ned if sp.velocity_ned is not None else np.zeros(3)
            new = pos + DT * (ff + (sp.position_ned - pos) / self.tau)
        new[2] = min(new[2], 0.0)  # the ground at home altitude
        self.x[3:6] = (new - pos) / DT
        self.x[0:3] = new
        if sp is not None and sp.yaw_rad is not None:
            self.x[8] = sp.yaw_rad
        self.outputs.append(out)
        self.positions.append(new.copy())
        return out

    def run(self, t_max: float, until, offboard=None) -> GuidanceOutput:
        for _ in range(round(t_max / DT)):
            out = self.step(offboard)
            if until(out):
                return out
        raise AssertionError(f"not done after {t_max} s: {self.outputs[-1]}")

    def fly(self, seconds: float, offboard=None) -> GuidanceOutput:
        for _ in range(round(seconds / DT)):
            out = self.step(offboard)
        return out

    def events(self, start: int = 0):
        return [ev for out in self.outputs[start:] for ev in out.events]

    def airborne(self, alt: float = 5.0) -> Sim:
        """Arm on the ground at home and take off to ``alt``; return when holding there."""
        self.step()
        assert self.g.can_arm(False) == (True, "")
        self.g.set_armed(True)
        assert self.g.request_takeoff(alt) == (True, "")
        self.run(20.0, lambda o: o.mode is GuidanceMode.HOLD)
        return self


def _mode_changes(events):
    return [ev.mode for ev in events if isinstance(ev, ModeChanged)]


# ------------------------------------------------------------------ takeoff


CLIMB_LIMITS = (P.max_climb_speed_m_s, P.accel_z_m_s2, P.jerk_m_s3)


@pytest.mark.parametrize(
    ("alt", "expected_s"),
    [
        # the jerk-limited rest-to-rest time (the seven-piece closed form)
        (None, seven_piece_time(P.takeoff_alt_m, *CLIMB_LIMITS)),
        (6.0, seven_piece_time(6.0, *CLIMB_LIMITS)),
    ],
)
def test_arm_and_takeoff_reaches_the_altitude_and_reports_hold(alt, expected_s):
    sim = Sim()
    first = sim.step()
    assert first.setpoint is None and first.landed and first.landed_state is LandedState.ON_GROUND
    sim.g.set_armed(True)
    idle = sim.step()
    assert idle.armed and idle.setpoint is None  # armed on the ground: idle until told
    assert sim.g.request_takeoff(alt) == (True, "")
    assert sim.g.mode is GuidanceMode.TAKEOFF
    start = len(sim.outputs)
    done = sim.run(10.0, lambda o: o.mode is GuidanceMode.HOLD)
    target = P.takeoff_alt_m if alt is None else alt
    t = (len(sim.outputs) - start) * DT
    assert abs(t - expected_s) < 0.03
    assert done.events == (
        TakeoffComplete(target),
        ModeChanged(GuidanceMode.HOLD, f"takeoff complete at {target:g} m: HOLD"),
    )
    climbing = sim.outputs[start + 5 : -1]
    assert all(o.mode is GuidanceMode.TAKEOFF for o in climbing)
    assert all(o.landed_state is LandedState.TAKEOFF for o in climbing)
    np.testing.assert_allclose(sim.x[0:3], [0, 0, -target], atol=1e-9)
    # then it holds there, in the air
    for _ in range(500):
        out = sim.step()
    np.testing.assert_allclose(out.setpoint.position_ned, [0, 0, -target], atol=1e-12)
    assert out.landed_state is LandedState.IN_AIR and not out.landed and out.events == ()
    assert sim.g.is_landed() is False


def test_takeoff_with_a_lagging_tracker_then_land_goes_through_every_landed_state():
    sim = Sim(tau=0.3)
    sim.airborne(4.0)
    assert abs(sim.x[2] + 4.0) < P.alt_acceptance_m
    assert sim.g.request_land() == (True, "")
    start = len(sim.outputs)
    sim.run(30.0, lambda o: not o.armed)
    states = [sim.outputs[0].landed_state]
    for o in sim.outputs:
        if o.landed_state is not states[-1]:
            states.append(o.landed_state)
    assert states == [
        LandedState.ON_GROUND,
        LandedState.TAKEOFF,
        LandedState.IN_AIR,
        LandedState.LANDING,
        LandedState.ON_GROUND,
    ]
    assert sim.events(start) == [
        Landed(),
        DisarmRequested(),
        ModeChanged(GuidanceMode.HOLD, "landed: disarmed"),
    ]


# ------------------------------------------------------------------ the box mission


@pytest.fixture(scope="module")
def box_sim():
    sim = Sim()
    sim.step()
    sim.g.set_mission(box())
    sim.g.set_armed(True)
    assert sim.g.start_mission() == (True, "")
    sim.run(120.0, lambda o: not o.armed)
    return sim


def test_box_mission_events_in_order_and_disarm_at_the_end(box_sim):
    events = box_sim.events()
    expected = []
    for seq in range(1, 9):
        expected += [CurrentItemChanged(seq), ItemReached(seq)]
    expected += [
        Landed(),
        MissionComplete(),
        DisarmRequested(),
        ModeChanged(GuidanceMode.HOLD, "mission complete: landed and disarmed"),
    ]
    assert events == expected
    last = box_sim.outputs[-1]
    assert last.setpoint is None and not last.armed and last.mode is GuidanceMode.HOLD
    assert last.mission_state is MissionState.COMPLETE and last.mission_seq == 8
    assert last.landed_state is LandedState.ON_GROUND
    np.testing.assert_allclose(box_sim.x[0:3], [0, 0, 0], atol=1e-9)
    # 10 m up at 3 m/s, 80 m at 2 m/s, 10 m down, 1 s of landing detection
    assert 55.0 < len(box_sim.outputs) * DT < 70.0


def test_box_mission_seq_and_state_follow_the_flight(box_sim):
    assert box_sim.outputs[0].mission_seq is None  # stepped before the upload
    assert box_sim.outputs[0].mission_state is MissionState.NO_MISSION
    seqs = [o.mission_seq for o in box_sim.outputs[1:]]
    assert seqs[0] == 1 and all(b >= a for a, b in itertools.pairwise(seqs))
    # item 2 (DO_CHANGE_SPEED) begins and ends within one step: reported by events only
    assert sorted(set(seqs)) == [1, 3, 4, 5, 6, 7, 8]
    flying = box_sim.outputs[1:-1]
    assert all(o.mission_state is MissionState.ACTIVE for o in flying)
    assert all(o.mode is GuidanceMode.MISSION and o.armed for o in flying)


def test_box_setpoints_are_the_bare_navigators(box_sim):
    """The guidance adds nothing to a mission flight: same setpoints as Navigator alone."""
    from uautopilot.mission.model import to_local

    nav = Navigator(to_local(box()))
    pos, vel, yaw = np.zeros(3), np.zeros(3), 0.0
    ours = [o.setpoint for o in box_sim.outputs[1:-1]]
    for sp in ours:
        out = nav.step(VehicleStateNed(pos, vel, yaw, armed=True), DT)
        assert np.array_equal(out.setpoint.position_ned, sp.position_ned)
        assert np.array_equal(out.setpoint.velocity_ned, sp.velocity_ned)
        assert out.setpoint.yaw_rad == sp.yaw_rad
        vel = (out.setpoint.position_ned - pos) / DT
        pos, yaw = out.setpoint.position_ned, out.setpoint.yaw_rad


def test_second_start_after_completion_flies_from_item_1():
    sim = Sim()
    sim.step()
    sim.g.set_mission(mission((TAKEOFF, None, None, 3.0), (WP, 4.0, 0.0, 3.0)))
    for _ in range(2):
        sim.g.set_armed(True)
        start = len(sim.outputs)
        assert sim.g.start_mission() == (True, "")
        sim.run(60.0, lambda o: not o.armed)
        reached = [ev.seq for ev in sim.events(start) if isinstance(ev, ItemReached)]
        assert reached == [1, 2]
        assert sim.outputs[-1].mission_state is MissionState.COMPLETE


# ------------------------------------------------------------------ hold, RTL, land


def test_hold_mid_leg_brakes_on_the_leg_and_resume_completes():
    sim = Sim()
    sim.step()
    sim.g.set_mission(box())
    sim.g.set_armed(True)
    sim.g.start_mission()
    # on the leg to item 4 (20 m north), cruising at 2 m/s
    sim.run(60.0, lambda o: o.mission_seq == 4 and sim.x[0] > 8.0)
    v = sim.x[3:6].copy()
    speed = float(np.linalg.norm(v))
    assert abs(speed - 2.0) < 1e-9
    at_request = sim.x[0:3].copy()
    assert sim.g.request_hold() == (True, "")
    assert sim.g.mode is GuidanceMode.HOLD
    for _ in range(round(8.0 / DT)):
        out = sim.step()
    assert out.phase is NavPhase.HOLD and out.mission_state is MissionState.PAUSED
    # the jerk-limited stop from 2 m/s cruise: 2 < a^2 / J, a triangle of deceleration of
    # 2 sqrt(v / J) s, so v sqrt(v / J) = 1.414 m further along the leg
    expected = at_request + v / speed * (speed * math.sqrt(speed / P.jerk_m_s3))
    np.testing.assert_allclose(sim.x[0:3], expected, atol=1e-6)
    held = np.array(sim.positions[-round(5.0 / DT) :])
    assert np.ptp(held, axis=0).max() == 0.0  # still for the last 5 s
    assert not any(isinstance(ev, ItemReached) for ev in sim.events(len(sim.outputs) - 2000))
    # resume: the mission goes on from item 4 and completes
    assert sim.g.start_mission() == (True, "")
    start = len(sim.outputs)
    sim.run(80.0, lambda o: not o.armed)
    reached = [ev.seq for ev in sim.events(start) if isinstance(ev, ItemReached)]
    assert reached == [4, 5, 6, 7, 8]
    assert MissionComplete() in sim.events(start)


def test_hold_without_a_navigator_holds_the_position_where_it_started():
    sim = Sim().airborne(5.0)
    sp = PositionSetpointNed(np.array([6.0, 8.0, -5.0]), yaw_rad=0.5)
    sim.g.request_offboard()
    sim.fly(1.0, offboard=lambda p, y, dt: sp)
    here = sim.x[0:3].copy()
    assert sim.g.request_hold() == (True, "")
    out = sim.step()
    assert out.setpoint is not None and out.mode is GuidanceMode.HOLD
    np.testing.assert_array_equal(out.setpoint.position_ned, here)
    np.testing.assert_array_equal(out.setpoint.velocity_ned, np.zeros(3))
    assert out.setpoint.yaw_rad == 0.5


def test_rtl_from_offboard_climbs_flies_home_and_lands():
    params = NavigatorParams(rtl_alt_m=8.0, cruise_speed_m_s=4.0)
    sim = Sim(params).airborne(5.0)
    sp = PositionSetpointNed(np.array([8.0, 6.0, -5.0]), yaw_rad=0.0)
    sim.g.request_offboard()
    sim.fly(1.0, offboard=lambda p, y, dt: sp)
    assert sim.g.request_rtl() == (True, "")
    assert sim.g.mode is GuidanceMode.RTL
    start = len(sim.outputs)
    sim.run(60.0, lambda o: not o.armed)
    path = np.array(sim.positions[start:])
    assert path[:, 2].min() == pytest.approx(-8.0, abs=1e-9)  # climbed to rtl_alt, no higher
    np.testing.assert_allclose(sim.x[0:3], [0, 0, 0], atol=1e-9)
    # it crosses over home horizontally only at rtl_alt (no diagonal descent)
    over_home = path[np.hypot(path[:, 0], path[:, 1]) < 1e-6]
    assert over_home[0, 2] == pytest.approx(-8.0, abs=1e-9)
    assert sim.events(start) == [
        Landed(),
        DisarmRequested(),
        ModeChanged(GuidanceMode.HOLD, "landed: disarmed"),
    ]


def test_rtl_during_a_mission_returns_and_pauses_the_mission():
    m = mission(
        (TAKEOFF, None, None, 5.0), (SPEED, None, None, 0.0, 1.0, 5.0), (WP, 15.0, 0.0, 5.0),
        (WP, 15.0, 10.0, 5.0), (LAND, None, None, 0.0),
    )  # fmt: skip
    sim = Sim(NavigatorParams(rtl_alt_m=6.0))
    sim.step()
    sim.g.set_mission(m)
    sim.g.set_armed(True)
    sim.g.start_mission()
    sim.run(30.0, lambda o: o.mission_seq == 4 and sim.x[1] > 3.0)
    assert sim.g.request_rtl() == (True, "")
    start = len(sim.outputs)
    sim.run(60.0, lambda o: not o.armed)
    events = sim.events(start)
    assert not any(isinstance(ev, ItemReached | MissionComplete) for ev in events)
    assert events[-3:] == [
        Landed(),
        DisarmRequested(),
        ModeChanged(GuidanceMode.HOLD, "landed: disarmed"),
    ]
    np.testing.assert_allclose(sim.x[0:3], [0, 0, 0], atol=1e-9)
    last = sim.outputs[-1]
    assert last.mission_state is MissionState.PAUSED and last.mission_seq == 4


def test_land_lands_where_it_is_at_the_landing_speed():
    sim = Sim().airborne(5.0)
    sp = PositionSetpointNed(np.array([3.0, -4.0, -5.0]), yaw_rad=1.0)
    sim.g.request_offboard()
    sim.fly(1.0, offboard=lambda p, y, dt: sp)
    assert sim.g.request_land() == (True, "")
    start = len(sim.outputs)
    out = sim.run(30.0, lambda o: not o.armed)
    np.testing.assert_allclose(sim.x[0:3], [3.0, -4.0, 0.0], atol=1e-9)
    assert sim.x[8] == 1.0  # yaw kept
    # 5 m at land_speed (below land_alt2), jerk-limited: v < a^2 / J, so the speed-up and
    # the stop are triangles of acceleration of 2 sqrt(v / J) each, t = d / v + 2 sqrt(v /
    # J); the landing detector counts "still" from land_detect_speed on, the last
    # sqrt(2 land_detect_speed / J) of the stop (v = J tau^2 / 2 at tau before the end)
    v, j = P.land_speed_m_s, P.jerk_m_s3
    still = math.sqrt(2.0 * P.land_detect_speed_m_s / j)
    expected = 5.0 / v + 2.0 * math.sqrt(v / j) - still + P.land_detect_time_s
    assert abs((len(sim.outputs) - start) * DT - expected) < 0.03
    assert out.events == (
        Landed(),
        DisarmRequested(),
        ModeChanged(GuidanceMode.HOLD, "landed: disarmed"),
    )
    assert out.setpoint is None and out.landed and sim.g.is_landed()


@pytest.mark.parametrize("request_name", ["request_land", "request_rtl"])
def test_land_or_rtl_on_the_ground_ends_at_once_with_a_disarm(request_name):
    sim = Sim()
    sim.step()
    sim.g.set_armed(True)
    assert getattr(sim.g, request_name)() == (True, "")
    out = sim.step()
    assert out.events == (
        Landed(),
        DisarmRequested(),
        ModeChanged(GuidanceMode.HOLD, "already landed: disarmed"),
    )
    assert not out.armed and out.setpoint is None
    np.testing.assert_array_equal(sim.x[0:3], np.zeros(3))


# ------------------------------------------------------------------ offboard


def test_offboard_follows_the_setpoint_and_offboard_lost_holds():
    sim = Sim().airborne(3.0)
    calls = []
    target = PositionSetpointNed(
        np.array([4.0, -3.0, -6.0]), velocity_ned=np.zeros(3), yaw_rad=-1.0
    )

    def source(position_ned, yaw_rad, dt):
        calls.append((position_ned.copy(), yaw_rad, dt))
        return target

    sim.step(source)
    assert calls == []  # not OFFBOARD yet: never asked
    assert sim.g.request_offboard() == (True, "")
    before = sim.x.copy()
    out = sim.step(source)
    assert out.mode is GuidanceMode.OFFBOARD and out.setpoint is target
    np.testing.assert_array_equal(calls[0][0], before[0:3])
    assert calls[0][1:] == (before[8], DT)
    np.testing.assert_array_equal(sim.x[0:3], [4.0, -3.0, -6.0])
    # the stream gives nothing: hold where it stopped
    sim.x[0:3] = [4.5, -3.0, -6.0]  # drifted a little
    held = sim.step(lambda p, y, dt: None)
    np.testing.assert_array_equal(held.setpoint.position_ned, [4.5, -3.0, -6.0])
    again = sim.step(lambda p, y, dt: None)
    assert again.setpoint is held.setpoint
    # the runtime's loss handling: HOLD, reported
    assert sim.g.offboard_lost() == (True, "")
    out = sim.step(source)
    assert out.mode is GuidanceMode.HOLD
    assert out.events == (ModeChanged(GuidanceMode.HOLD, "offboard setpoints stopped: HOLD"),)
    np.testing.assert_array_equal(out.setpoint.position_ned, [4.5, -3.0, -6.0])
    np.testing.assert_array_equal(out.setpoint.velocity_ned, np.zeros(3))
    assert out.setpoint.yaw_rad == -1.0
    n_calls = len(calls)
    sim.step(source)
    assert len(calls) == n_calls  # HOLD: the stream is not read
    assert sim.g.offboard_lost() == (True, "")  # outside OFFBOARD: nothing to do
    assert sim.step().events == ()


def test_offboard_from_the_ground_takes_off_and_a_bad_source_is_refused():
    sim = Sim()
    sim.step()
    sim.g.set_armed(True)
    assert sim.g.request_offboard() == (True, "")
    up = PositionSetpointNed(np.array([0.0, 0.0, -3.0]))
    out = sim.step(lambda p, y, dt: up)
    assert out.setpoint is up
    out = sim.step(lambda p, y, dt: up)
    assert not out.landed and out.landed_state is LandedState.IN_AIR
    with pytest.raises(InvalidInputError, match="PositionSetpointNed or None"):
        sim.g.step(sim.x, DT, lambda p, y, dt: np.zeros(3))


# ------------------------------------------------------------------ mission handling


def test_start_from_a_chosen_item_keeps_the_earlier_speed_change():
    m = mission(
        (TAKEOFF, None, None, 5.0), (SPEED, None, None, 0.0, 1.0, 4.0), (WP, 20.0, 0.0, 5.0),
        (WP, 20.0, 20.0, 5.0), (LAND, None, None, 0.0),
    )  # fmt: skip
    sim = Sim().airborne(5.0)
    sim.g.set_mission(m)
    assert sim.g.set_mission_current(4) == (True, "")
    assert sim.step().mission_seq == 4
    start = len(sim.outputs)
    assert sim.g.start_mission() == (True, "")
    sim.run(60.0, lambda o: not o.armed)
    events = sim.events(start)
    assert [ev.seq for ev in events if isinstance(ev, ItemReached)] == [4, 5]
    assert [ev.seq for ev in events if isinstance(ev, CurrentItemChanged)] == [4, 5]
    path = np.array(sim.positions[start:])
    horizontal = np.hypot(*np.diff(path[:, :2], axis=0).T) / DT
    assert horizontal.max() == pytest.approx(4.0, abs=1e-9)  # item 2's speed, carried over
    # straight from (0, 0) to (20, 20): item 3 (20, 0) never visited
    assert np.abs(path[:, 0] - path[:, 1]).max() < 1e-6


def test_set_mission_current_while_flying_the_mission_goes_there_now():
    m = mission(
        (TAKEOFF, None, None, 5.0), (WP, 0.0, 30.0, 5.0), (WP, 10.0, 0.0, 5.0),
        (LAND, None, None, 0.0),
    )  # fmt: skip
    sim = Sim(NavigatorParams(cruise_speed_m_s=5.0))
    sim.step()
    sim.g.set_mission(m)
    sim.g.set_armed(True)
    sim.g.start_mission()
    sim.run(30.0, lambda o: o.mission_seq == 2 and sim.x[1] > 5.0)
    assert sim.g.set_mission_current(3) == (True, "")
    start = len(sim.outputs)
    sim.run(60.0, lambda o: not o.armed)
    events = sim.events(start)
    assert events[0] == CurrentItemChanged(3)
    assert [ev.seq for ev in events if isinstance(ev, ItemReached)] == [3, 4]
    assert np.array(sim.positions[start:])[:, 1].max() < 5.5  # item 2 abandoned


def test_a_new_upload_in_flight_keeps_flying_the_old_mission_without_reporting_it():
    old = mission((TAKEOFF, None, None, 4.0), (WP, 10.0, 0.0, 4.0), (WP, 10.0, 10.0, 4.0))
    new = mission((TAKEOFF, None, None, 3.0), (WP, -5.0, 0.0, 3.0))
    sim = Sim(NavigatorParams(cruise_speed_m_s=5.0))
    sim.step()
    sim.g.set_mission(old)
    sim.g.set_armed(True)
    sim.g.start_mission()
    sim.run(30.0, lambda o: o.mission_seq == 2)
    sim.g.set_mission(new)
    start = len(sim.outputs)
    out = sim.step()
    assert out.mission_seq == 1 and out.mission_state is MissionState.NOT_STARTED
    assert out.mode is GuidanceMode.MISSION
    sim.run(60.0, lambda o: not o.armed)
    events = sim.events(start)
    assert events == [
        Landed(),
        DisarmRequested(),
        ModeChanged(GuidanceMode.HOLD, "landed: disarmed"),
    ]
    np.testing.assert_allclose(sim.x[0:3], [10.0, 10.0, 0.0], atol=1e-6)  # the old route
    assert sim.outputs[-1].mission_state is MissionState.NOT_STARTED
    # the next start flies the new one
    sim.g.set_armed(True)
    assert sim.g.start_mission() == (True, "")
    start = len(sim.outputs)
    sim.run(60.0, lambda o: not o.armed)
    assert [ev.seq for ev in sim.events(start) if isinstance(ev, ItemReached)] == [1, 2]
    np.testing.assert_allclose(sim.x[0:3], [-5.0, 0.0, 0.0], atol=1e-6)


def test_a_mission_cleared_in_flight_stops_and_holds_where_it_is():
    """MISSION_CLEAR_ALL in flight: PX4 stops the mission; it was flown to its end here
    (3 waypoints, 41 s) while a download showed 0 items."""
    route = mission((TAKEOFF, None, None, 4.0), (WP, 20.0, 0.0, 4.0), (WP, 20.0, 20.0, 4.0))
    sim = Sim(NavigatorParams(cruise_speed_m_s=3.0))
    sim.step()
    sim.g.set_mission(route)
    sim.g.set_armed(True)
    sim.g.start_mission()
    sim.run(30.0, lambda o: o.mission_seq == 2)
    for _ in range(round(2.0 / DT)):  # on the way to item 2
        sim.step()
    where = sim.x[0:3].copy()
    sim.g.set_mission(None)
    start = len(sim.outputs)
    for _ in range(round(10.0 / DT)):
        sim.step()
    events = sim.events(start)
    assert ModeChanged(GuidanceMode.HOLD, "mission cleared in flight: HOLD") in events
    assert not [ev for ev in events if isinstance(ev, ItemReached)]
    out = sim.outputs[-1]
    assert out.mode is GuidanceMode.HOLD and out.mission_seq is None and out.armed
    # it braked and holds near where it was cleared (at 3 m/s, within a few metres), not at
    # item 2 (20 m north) or the last item
    assert np.linalg.norm(sim.x[0:2] - where[0:2]) < 4.0
    assert sim.x[0] < 19.0


def test_mission_selected_on_the_ground_disarmed_waits_for_arming():
    sim = Sim()
    sim.step()
    sim.g.set_mission(box())
    assert sim.g.start_mission() == (True, "")
    for _ in range(50):
        out = sim.step()
    assert out.mode is GuidanceMode.MISSION and out.setpoint is None
    assert out.mission_state is MissionState.NOT_STARTED and out.phase is NavPhase.WAIT_ARM
    sim.g.set_armed(False)  # disarming a waiting mission keeps it selected
    assert sim.g.mode is GuidanceMode.MISSION
    sim.g.set_armed(True)
    out = sim.step()
    assert out.events == (CurrentItemChanged(1),)
    for _ in range(50):
        out = sim.step()
    assert out.mission_state is MissionState.ACTIVE and out.landed_state is LandedState.TAKEOFF
    # 0.2 s of climb from rest, its acceleration ramping at the jerk limit: J t^3 / 6
    assert sim.x[2] == pytest.approx(-P.jerk_m_s3 * (50 * DT) ** 3 / 6.0, rel=0.05)


def test_a_commanded_speed_and_new_parameters_take_effect_in_flight():
    m = mission((TAKEOFF, None, None, 5.0), (WP, 200.0, 0.0, 5.0))
    sim = Sim()
    sim.step()
    sim.g.set_mission(m)
    sim.g.set_armed(True)
    sim.g.start_mission()

    def speed_after(seconds):
        for _ in range(round(seconds / DT)):
            sim.step()
        return float(np.hypot(*sim.x[3:5]))

    assert speed_after(8.0) == pytest.approx(2.0, abs=1e-9)
    assert sim.g.set_speed(5.0) == (True, "")
    assert speed_after(3.0) == pytest.approx(5.0, abs=1e-9)
    ok, reason = sim.g.set_speed(100.0)
    assert ok and "capped at 12.0 m/s" in reason
    assert sim.g.params.cruise_speed_m_s == P.max_speed_xy_m_s
    assert sim.g.set_speed(None) == (True, "")
    assert speed_after(3.0) == pytest.approx(2.0, abs=1e-9)
    sim.g.set_navigator_params(replace(P, cruise_speed_m_s=3.0))
    assert speed_after(3.0) == pytest.approx(3.0, abs=1e-9)
    sim.g.set_speed(4.0)  # the command stays over the parameter
    sim.g.set_navigator_params(replace(P, cruise_speed_m_s=1.0))
    assert speed_after(3.0) == pytest.approx(4.0, abs=1e-9)


def test_forced_disarm_in_the_air_stops_the_motors_and_falls_back_to_hold():
    sim = Sim()
    sim.step()
    sim.g.set_mission(box())
    sim.g.set_armed(True)
    sim.g.start_mission()
    sim.run(30.0, lambda o: o.mission_seq == 4)
    sim.g.set_armed(False)
    out = sim.step()
    assert out.setpoint is None and not out.armed and out.mode is GuidanceMode.HOLD
    assert out.events == (ModeChanged(GuidanceMode.HOLD, "disarmed: HOLD"),)
    assert out.mission_state is MissionState.PAUSED and out.mission_seq == 4
    ok, reason = sim.g.can_arm(False)  # falling, disarmed
    assert not ok and "not on the ground" in reason and "force" in reason
    assert sim.g.can_arm(True) == (True, "")
    sim.fly(0.5)  # falling at 5 m/s
    sim.g.set_armed(True)  # forced, in the air: hold where it is
    here = sim.positions[-2]  # the last state the guidance was given (input of the last step)
    out = sim.step()
    assert out.armed and out.events == () and out.mode is GuidanceMode.HOLD
    np.testing.assert_array_equal(out.setpoint.position_ned, here)
    np.testing.assert_array_equal(out.setpoint.velocity_ned, np.zeros(3))


# ------------------------------------------------------------------ refusals and bad input


@pytest.mark.parametrize(
    "call",
    [
        lambda g: g.can_arm(False),
        lambda g: g.can_arm(True),
        lambda g: g.request_takeoff(None),
        lambda g: g.request_land(),
        lambda g: g.request_rtl(),
        lambda g: g.request_offboard(),
    ],
)
def test_before_the_first_state_requests_are_refused(call):
    g = Guidance(HOME)
    ok, reason = call(g)
    assert not ok and "no vehicle state yet" in reason
    assert g.request_hold() == (True, "")  # nothing moves anyway


def test_refusals_say_what_to_do():
    sim = Sim()
    sim.step()
    g = sim.g
    assert g.start_mission() == (False, "no mission: upload one first")
    assert g.set_mission_current(1) == (False, "no mission: upload one first")
    assert g.request_takeoff(5.0) == (False, "not armed: arm first")
    ok, reason = g.request_land()
    assert not ok and "not armed" in reason
    ok, reason = g.request_rtl()
    assert not ok and "not armed" in reason
    g.set_mission(Mission(HOME, ()))  # an empty upload is no mission
    assert g.start_mission() == (False, "no mission: upload one first")
    g.set_mission(mission((MavCmd.NAV_RETURN_TO_LAUNCH, None, None, 0.0)))
    ok, reason = g.start_mission()
    assert reason == (
        "mission cannot start: item 1: the vehicle is on the ground and the first navigation "
        "item is MAV_CMD_NAV_RETURN_TO_LAUNCH (20), not a takeoff; put a MAV_CMD_NAV_TAKEOFF "
        "(22) before it"
    )
    assert not ok
    assert g.mode is GuidanceMode.HOLD
    g.set_mission(box())
    ok, reason = g.set_mission_current(9)
    assert (ok, reason) == (False, "item 9 does not exist: the mission has items 1..8")
    assert not g.set_mission_current(0)[0]
    assert g.set_mission_current(4) == (True, "")
    # from item 4 on the ground: the vehicle will climb to it vertically first (PX4's rule)
    assert g.start_mission() == (True, "")
    g.set_armed(True)
    for alt in (NAN, -1.0, 0.0, math.inf):
        ok, reason = g.request_takeoff(alt)
        assert not ok and "give a finite altitude > 0 m above home" in reason
    for speed in (NAN, 0.0, -3.0):
        ok, reason = g.set_speed(speed)
        assert not ok and "give a finite speed > 0" in reason
    assert g.set_home(HOME) == (False, "home cannot move while armed: disarm first")
    g.set_armed(False)
    assert g.set_home(HomePosition(47.0, 8.0, 400.0)) == (True, "")


@pytest.mark.parametrize(
    ("state", "dt", "match"),
    [
        (np.full(12, NAN), DT, "NaN or Inf"),
        (np.r_[np.zeros(11), math.inf], DT, "NaN or Inf"),
        (np.zeros(9), DT, r"shape \(9,\)"),
        (np.zeros(12), 0.0, "must be > 0"),
        (np.zeros(12), NAN, "NaN or Inf"),
    ],
)
def test_bad_state_or_dt_raises(state, dt, match):
    g = Guidance(HOME)
    with pytest.raises(InvalidInputError, match=match):
        g.step(state, dt)


def test_bad_arguments_raise():
    with pytest.raises(InvalidInputError, match="HomePosition"):
        Guidance((47.0, 8.0, 400.0))
    g = Guidance(HOME)
    with pytest.raises(InvalidInputError, match="Mission or None"):
        g.set_mission([1, 2])
    with pytest.raises(InvalidInputError, match="NavigatorParams"):
        g.set_navigator_params({"cruise_speed_m_s": 3.0})


def test_mode_names_are_the_flight_modes():
    from mavlink_bridge.gcs.modes import SETTABLE_MODES, FlightMode

    assert {m.name for m in GuidanceMode} == {m.name for m in SETTABLE_MODES}
    for m in GuidanceMode:
        assert GuidanceMode[FlightMode[m.name].name] is m
