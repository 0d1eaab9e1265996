"""Fixed-wing mission navigation for the F-16 (pure core), flown by a kinematic aircraft.

The aircraft here is a point that turns at g tan(bank) / V with the autopilot's course law
(turn rate 0.25 x course error + feed-forward, bank within 60 deg), changes altitude at most
at 10 deg up / 5 deg down and its airspeed with a 5 s lag: enough to exercise the navigation
logic in milliseconds (the JSBSim flights are in tests/sim/test_f16_flight.py).
"""

import math

import numpy as np
import pytest

from tests.support.common import EDWARDS as HOME
from uautopilot.mission.model import (
    MavCmd,
    MavFrame,
    MavMissionResult,
    Mission,
    MissionError,
    MissionItem,
    ned_to_geodetic,
)
from uautopilot.vehicles.events import CurrentItemChanged, ItemReached, MissionComplete
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.model import G0
from uautopilot.vehicles.f16.navigation import (
    F16Navigator,
    F16NavParams,
    F16NavPhase,
    OrbitEstablished,
    check_f16_mission,
    equivalent_airspeed,
    isa_density,
    speed_of_sound,
)

DT = 0.1
FT = 0.3048
NAN = math.nan


def wp(seq: int, north_m: float, east_m: float, height_m: float, radius: float = 0.0):
    lat, lon, _ = ned_to_geodetic(north_m, east_m, 0.0, HOME)
    return MissionItem(
        seq=seq,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        command=MavCmd.NAV_WAYPOINT,
        param2=radius,
        x=lat,
        y=lon,
        z=height_m,
    )


def speed(seq: int, value: float, kind: float = 0.0):
    return MissionItem(
        seq=seq,
        frame=MavFrame.MISSION,
        command=MavCmd.DO_CHANGE_SPEED,
        param1=kind,
        param2=value,
        param3=-1.0,
    )


def loiter(seq: int, north_m, east_m, height_m, *, radius=0.0, seconds=None):
    lat, lon, _ = ned_to_geodetic(north_m, east_m, 0.0, HOME)
    cmd = MavCmd.NAV_LOITER_UNLIM if seconds is None else MavCmd.NAV_LOITER_TIME
    return MissionItem(
        seq=seq,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        command=cmd,
        param1=0.0 if seconds is None else seconds,
        param3=radius,
        x=lat,
        y=lon,
        z=height_m,
    )


def rtl(seq: int):
    return MissionItem(seq=seq, frame=MavFrame.MISSION, command=MavCmd.NAV_RETURN_TO_LAUNCH)


BOX = Mission(
    HOME,
    (
        wp(1, 8000.0, 0.0, 11000 * FT),
        wp(2, 8000.0, 8000.0, 13000 * FT),
        speed(3, 200.0),
        wp(4, 0.0, 8000.0, 12000 * FT),
        wp(5, 0.0, 1000.0, 11000 * FT),
    ),
)


class Kinematic:
    """A point aircraft flying the navigator's setpoints (see the module docstring)."""

    def __init__(self, height_m=3048.0, speed_m_s=180.0, course=0.0, fuel_kg=1360.0):
        self.n, self.e, self.h = 0.0, 0.0, height_m
        self.v, self.course, self.bank = speed_m_s, course, 0.0
        self.fuel = fuel_kg

    def state(self) -> np.ndarray:
        x = np.zeros(S.N_STATE)
        x[S.N], x[S.E], x[S.D] = self.n, self.e, -self.h
        x[S.VN] = self.v * math.cos(self.course)
        x[S.VE] = self.v * math.sin(self.course)
        x[S.PHI], x[S.PSI] = self.bank, self.course
        x[S.AIRSPEED], x[S.ALT], x[S.AGL] = self.v, HOME.alt_amsl_m + self.h, self.h
        x[S.FUEL], x[S.NZ] = self.fuel, 1.0
        return x

    def step(self, sp, dt: float) -> None:
        eta = math.remainder(sp.course_rad - self.course, 2 * math.pi)
        omega = sp.course_rate_rad_s + 0.25 * eta
        lim = math.radians(60.0)
        self.bank = max(-lim, min(lim, math.atan(self.v * omega / G0)))
        self.course += G0 * math.tan(self.bank) / self.v * dt
        rate = (-sp.down_m - self.h) / 6.0
        rate = max(
            -self.v * math.sin(math.radians(5)), min(self.v * math.sin(math.radians(10)), rate)
        )
        self.h += rate * dt
        self.v += (sp.airspeed_m_s - self.v) / 5.0 * dt
        self.n += self.v * math.cos(self.course) * dt
        self.e += self.v * math.sin(self.course) * dt


def fly(nav: F16Navigator, ac: Kinematic, seconds: float, stop=None):
    """Fly for ``seconds``; return (outputs, events as (t, event), states)."""
    outs, events, states = [], [], []
    for k in range(round(seconds / DT)):
        x = ac.state()
        out = nav.step(x, DT)
        outs.append(out)
        states.append(x)
        events.extend((k * DT, ev) for ev in out.events)
        ac.step(out.setpoint, DT)
        if stop is not None and stop(out):
            break
    return outs, events, np.array(states)


def reached(events) -> list[int]:
    return [ev.seq for _, ev in events if isinstance(ev, ItemReached)]


def test_the_box_is_flown_to_its_end_and_ends_in_an_orbit_around_the_last_waypoint():
    nav = F16Navigator()
    ac = Kinematic()
    nav.load(BOX, ac.state())
    nav.start()
    outs, events, states = fly(nav, ac, 900.0)
    assert reached(events) == [1, 2, 3, 4, 5]
    assert [ev.seq for _, ev in events if isinstance(ev, CurrentItemChanged)] == [1, 2, 3, 4, 5]
    assert sum(isinstance(ev, MissionComplete) for _, ev in events) == 1
    assert nav.complete
    # each waypoint was reached within its acceptance radius (300 m default)
    targets = {1: (8000.0, 0.0), 2: (8000.0, 8000.0), 4: (0.0, 8000.0), 5: (0.0, 1000.0)}
    for t, ev in events:
        if isinstance(ev, ItemReached) and ev.seq in targets:
            k = round(t / DT)
            n, e = targets[ev.seq]
            assert math.hypot(states[k, S.N] - n, states[k, S.E] - e) <= 300.0
    # DO_CHANGE_SPEED: 180 m/s before item 3, 200 after
    k3 = round(next(t for t, ev in events if isinstance(ev, ItemReached) and ev.seq == 3) / DT)
    assert outs[k3 - 1].setpoint.airspeed_m_s == 180.0
    assert outs[k3].setpoint.airspeed_m_s == 200.0
    # the final orbit: a clockwise 4,000 m circle through where waypoint 5 was reached,
    # tangent to the course there: established at once, then flown
    k5 = round(next(t for t, ev in events if isinstance(ev, ItemReached) and ev.seq == 5) / DT)
    assert any(
        isinstance(ev, OrbitEstablished) and ev.seq == 0 and t == k5 * DT for t, ev in events
    )
    cn, ce, cd = outs[-1].target_ned
    assert math.hypot(cn - states[k5, S.N], ce - states[k5, S.E]) == pytest.approx(4000.0)
    assert math.hypot(cn - 0.0, ce - 1000.0) <= 4000.0 + 300.0
    radius = np.hypot(states[k5:, S.N] - cn, states[k5:, S.E] - ce)
    assert np.abs(radius - 4000.0).max() < 150.0
    assert all(o.setpoint.course_rate_rad_s > 0.0 for o in outs[k5:])  # clockwise
    assert outs[-1].phase == F16NavPhase.ORBIT
    assert cd == pytest.approx(-11000 * FT)


def test_a_timed_counter_clockwise_loiter_then_rtl_orbits_home():
    mission = Mission(
        HOME,
        (
            wp(1, 9000.0, 0.0, 3400.0),
            loiter(2, 9000.0, 9000.0, 3600.0, radius=-3500.0, seconds=60.0),
            rtl(3),
        ),
    )
    nav = F16Navigator()
    ac = Kinematic()
    nav.load(mission, ac.state())
    nav.start()
    outs, events, states = fly(nav, ac, 1200.0)
    assert reached(events) == [1, 2, 3]
    established = [t for t, ev in events if isinstance(ev, OrbitEstablished) and ev.seq == 2]
    done = [t for t, ev in events if isinstance(ev, ItemReached) and ev.seq == 2]
    assert done[0] - established[0] == pytest.approx(60.0, abs=DT)
    # counter-clockwise seen from above: the turn rate feed-forward is negative
    in_loiter = [o for o in outs if o.current_seq == 2 and o.phase == F16NavPhase.ORBIT]
    assert all(o.setpoint.course_rate_rad_s <= 0.0 for o in in_loiter)
    assert max(abs(o.setpoint.course_rate_rad_s) for o in in_loiter) == pytest.approx(
        180.0 / 3500.0, rel=0.05
    )
    # RTL: home at the altitude it began at, then an orbit of home (the mission's end)
    assert outs[-1].target_ned[:2] == (0.0, 0.0)
    assert outs[-1].setpoint.down_m == pytest.approx(-3600.0, abs=1.0)
    assert nav.complete
    r = np.hypot(states[-300:, S.N], states[-300:, S.E])
    assert np.abs(r - 4000.0).max() < 150.0


def test_a_waypoint_inside_the_turn_circle_is_reached_by_a_go_around_not_circled():
    # waypoint 2 is 2 km to the right of waypoint 1, reached heading north: inside the
    # circle the aircraft turns on at 60 deg bank (1.9 km radius); the validation's shortest
    # leg is relaxed to allow it
    params = F16NavParams(min_leg_turn_radii=0.1)
    mission = Mission(HOME, (wp(1, 6000.0, 0.0, 3048.0), wp(2, 6000.0, 2000.0, 3048.0)))
    nav = F16Navigator(params)
    ac = Kinematic()
    nav.load(mission, ac.state())
    nav.start()
    outs, events, states = fly(nav, ac, 400.0, stop=lambda o: o.complete)
    assert reached(events) == [1, 2]
    leg2 = [k for k, o in enumerate(outs) if o.current_seq == 2 and o.phase == F16NavPhase.LEG]
    # it first flew straight on (the course setpoint is its own course: a go-around) ...
    held = [
        k
        for k in leg2
        if abs(outs[k].setpoint.course_rad - math.atan2(states[k, S.VE], states[k, S.VN])) < 1e-9
    ]
    assert held[0] == leg2[0] and len(held) > 50
    # ... then turned onto it and reached it, without circling
    assert len(leg2) * DT < 150.0


def test_before_start_the_aircraft_orbits_where_it_was_and_rtl_flies_home():
    nav = F16Navigator()
    ac = Kinematic()
    outs, events, _ = fly(nav, ac, 200.0)
    assert reached(events) == [] and not nav.complete
    assert all(o.phase == F16NavPhase.IDLE for o in outs)
    # a clockwise circle through where it was, tangent to its course (north): centre 4 km east
    assert outs[0].target_ned == pytest.approx((0.0, 4000.0, -3048.0))
    ac.n, ac.e = 20000.0, -5000.0  # somewhere else
    nav.return_to_launch()
    outs, events, _ = fly(nav, ac, 600.0)
    assert reached(events) == [0]
    assert outs[-1].target_ned[:2] == (0.0, 0.0) and nav.complete


# --- validation at load --------------------------------------------------------------------


def _check(items, **kwargs):
    start = kwargs.pop("start_ned", (0.0, 0.0, -3048.0))
    fuel = kwargs.pop("fuel_kg", 1360.0)
    return check_f16_mission(
        Mission(HOME, tuple(items)), F16NavParams(), start_ned=start, fuel_kg=fuel, **kwargs
    )


def test_the_box_is_accepted_with_a_plan():
    plan = _check(BOX.items)
    assert plan.route_length_m == pytest.approx(
        8000.0 + math.hypot(8000.0, 610.0) + math.hypot(8000.0, 305.0) + 7000.0, rel=1e-3
    )
    assert plan.return_length_m == pytest.approx(1000.0, abs=1.0)
    assert plan.fuel_needed_kg < plan.fuel_available_kg


def test_a_waypoint_below_the_terrain_or_below_1000_ft_is_rejected():
    with pytest.raises(MissionError, match="below the terrain") as exc:
        _check([wp(1, 9000.0, 0.0, -50.0)])
    assert exc.value.seq == 1 and exc.value.field == "z"
    assert exc.value.mav_mission_result == MavMissionResult.INVALID_PARAM7
    with pytest.raises(MissionError, match=r"too low: 200\.0 m above the terrain.*1000 ft"):
        _check([wp(1, 9000.0, 0.0, 200.0)])
    # terrain higher than home: 500 m above home is 100 m above a 400 m plateau
    with pytest.raises(MissionError, match="too low"):
        _check([wp(1, 9000.0, 0.0, 500.0)], terrain_amsl_m=HOME.alt_amsl_m + 400.0)


def test_a_waypoint_500_km_away_is_beyond_the_fuel():
    with pytest.raises(MissionError, match="beyond the fuel") as exc:
        _check([wp(1, 500_000.0, 0.0, 3048.0)])
    assert exc.value.seq == 1
    assert exc.value.mav_mission_result == MavMissionResult.DENIED
    assert "return home 500 km" in str(exc.value)
    _check([wp(1, 100_000.0, 0.0, 3048.0)])  # 100 km is within it


def test_legs_climbs_orbits_and_speeds_the_f16_cannot_fly_are_rejected():
    with pytest.raises(MissionError, match="to line up on it"):
        _check([wp(1, 2000.0, 0.0, 3048.0)])
    with pytest.raises(MissionError, match=r"climb of 1452 m.*at most 10 deg"):
        _check([wp(1, 6000.0, 0.0, 4500.0)])
    with pytest.raises(MissionError, match=r"descent of 1548 m.*at most 5 deg"):
        _check([wp(1, 9000.0, 0.0, 1500.0)])
    with pytest.raises(MissionError, match="tighter than the F-16's") as exc:
        _check([loiter(1, 9000.0, 0.0, 3048.0, radius=1000.0)])
    assert exc.value.field == "param3"
    with pytest.raises(MissionError, match="equivalent airspeed") as exc:
        _check([speed(1, 150.0), wp(2, 9000.0, 0.0, 3048.0)])
    assert exc.value.seq == 1 and exc.value.field == "param2"
    with pytest.raises(MissionError, match="Mach"):
        _check([speed(1, 300.0), wp(2, 12000.0, 0.0, 3048.0)])


def test_items_the_f16_does_not_fly_are_rejected_with_the_reason():
    yaw = MissionItem(seq=1, frame=2, command=MavCmd.CONDITION_YAW, param1=90.0, param2=10.0)
    with pytest.raises(MissionError, match="cannot yaw in place"):
        _check([yaw])
    with pytest.raises(MissionError, match="climb and descent speeds"):
        _check([speed(1, 5.0, kind=2.0), wp(2, 9000.0, 0.0, 3048.0)])
    with pytest.raises(MissionError, match="would never run") as exc:
        _check([loiter(1, 9000.0, 0.0, 3048.0), wp(2, 9000.0, 9000.0, 3048.0)])
    assert exc.value.seq == 2
    with pytest.raises(MissionError, match="would never run"):
        _check([rtl(1), wp(2, 9000.0, 9000.0, 3048.0)])
    land = MissionItem(seq=2, frame=3, command=MavCmd.NAV_LAND, x=34.95, y=-117.88)
    with pytest.raises(MissionError, match="would never run"):
        _check([wp(1, 9000.0, 0.0, 3048.0), land, wp(3, 0.0, 9000.0, 3048.0)])
    with pytest.raises(MissionError, match="no navigation item"):
        _check([speed(1, 190.0)])
    # a small aircraft's mission: the refusal names the item, the command and the reason
    with pytest.raises(MissionError) as exc:
        _check([wp(1, 300.0, 0.0, 3048.0)])
    assert str(exc.value).startswith(
        "item 1: MAV_CMD_NAV_WAYPOINT (16): the waypoint is 300 m from the previous one"
    )
    with pytest.raises(MissionError) as exc:
        _check([wp(1, 9000.0, 0.0, 50.0)])
    assert "item 1: MAV_CMD_NAV_WAYPOINT (16): altitude" in str(exc.value)
    assert "too low: 50.0 m above the terrain" in str(exc.value)


def _item(seq, command, frame=MavFrame.MISSION, **fields):
    return MissionItem(seq=seq, frame=frame, command=command, **fields)


def test_takeoff_jump_turns_to_alt_camera_and_land_are_flown_from_an_airborne_start():
    lat, lon, _ = ned_to_geodetic(12000.0, 12000.0, 0.0, HOME)
    land_lat, land_lon, _ = ned_to_geodetic(-22000.0, 12000.0, 0.0, HOME)
    takeoff = _item(1, MavCmd.NAV_TAKEOFF, MavFrame.GLOBAL_RELATIVE_ALT, param4=NAN, z=100.0)
    mission = Mission(
        HOME,
        (
            takeoff,  # already airborne: passed
            _item(2, MavCmd.DO_SET_CAM_TRIGG_DIST, param1=50.0),  # no camera: passed
            wp(3, 12000.0, 0.0, 3048.0),
            wp(4, 12000.0, 12000.0, 3048.0),
            _item(5, MavCmd.DO_JUMP, param1=3.0, param2=1.0),  # the two legs once more
            _item(
                6,
                MavCmd.NAV_LOITER_TURNS,
                MavFrame.GLOBAL_RELATIVE_ALT,
                param1=1.0,
                param3=4000.0,
                x=lat,
                y=lon,
                z=3048.0,
            ),
            _item(
                7,
                MavCmd.NAV_LOITER_TO_ALT,
                MavFrame.GLOBAL_RELATIVE_ALT,
                param2=-4000.0,
                x=lat,
                y=lon,
                z=2500.0,
            ),
            _item(8, MavCmd.DO_LAND_START),
            _item(9, MavCmd.NAV_LAND, MavFrame.GLOBAL_RELATIVE_ALT, x=land_lat, y=land_lon),
        ),
    )
    nav = F16Navigator()
    ac = Kinematic()
    nav.load(mission, ac.state())
    nav.start()
    outs, events, states = fly(nav, ac, 3000.0, stop=lambda out: out.complete)
    order = reached(events)
    assert order == [1, 2, 3, 4, 5, 3, 4, 5, 6, 7, 8, 9]  # the jump taken once
    assert nav.jumps == {5: 1} and nav.complete
    # one turn of the 4 km circle at 180 m/s: 2 pi 4000 / 180 = 140 s once established
    established = [t for t, ev in events if isinstance(ev, OrbitEstablished) and ev.seq == 6]
    done = [t for t, ev in events if isinstance(ev, ItemReached) and ev.seq == 6]
    assert done[0] - established[0] == pytest.approx(2 * math.pi * 4000.0 / 180.0, rel=0.03)
    # LOITER_TO_ALT: left once within 30 m of 2500 m
    t7 = next(t for t, ev in events if isinstance(ev, ItemReached) and ev.seq == 7)
    assert abs(states[round(t7 / DT), S.AGL] - 2500.0) <= 30.0
    # the landing is an approach to a low pass at the F-16's lowest height, 1,000 ft
    last_leg = [o for o in outs if o.current_seq == 9]
    assert last_leg and last_leg[-1].setpoint.down_m == pytest.approx(-1000 * FT)


def test_a_rejected_load_keeps_the_previous_mission():
    nav = F16Navigator()
    x = Kinematic().state()
    nav.load(BOX, x)
    with pytest.raises(MissionError):
        nav.load(Mission(HOME, (wp(1, 9000.0, 0.0, -10.0),)), x)
    assert nav.mission is BOX


def test_isa_atmosphere():
    assert isa_density(0.0) == pytest.approx(1.225, rel=1e-12)
    assert isa_density(11000.0) == pytest.approx(0.36392, rel=1e-4)
    assert speed_of_sound(0.0) == pytest.approx(340.294, abs=1e-3)
    assert equivalent_airspeed(180.0, 3048.0) == pytest.approx(180.0 * math.sqrt(0.73848), rel=1e-4)


def test_a_plans_cruise_speed_is_flown_and_checked():
    mission = Mission(HOME, (wp(1, 12000.0, 0.0, 3048.0),), cruise_speed_m_s=200.0)
    nav = F16Navigator()
    ac = Kinematic()
    nav.load(mission, ac.state())
    nav.start()
    outs, _, _ = fly(nav, ac, 10.0)
    assert outs[-1].setpoint.airspeed_m_s == 200.0
    slow = Mission(HOME, (wp(1, 12000.0, 0.0, 3048.0),), cruise_speed_m_s=15.0)
    with pytest.raises(MissionError, match="equivalent airspeed"):
        nav.load(slow, ac.state())
