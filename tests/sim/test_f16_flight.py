"""F-16 flights in process: JSBSim's f16, the fixed-wing navigation and the U-state-space
autopilot through the missions in missions/ (the issue's acceptance figures)."""

import itertools
import math

import numpy as np
import pytest

from sim.f16 import F16InitialCondition, F16Sim, linearise
from sim.f16_flight import F16FlightConfig, fly_f16_mission
from tests.support.common import MISSIONS
from uautopilot.cli.mission_files import load_mission
from uautopilot.mission.model import MavCmd, MavFrame, Mission, MissionError, MissionItem, to_local
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.autopilot import F16Autopilot, F16Setpoint
from uautopilot.vehicles.f16.model import F16LinearModel

FT = 0.3048


@pytest.fixture(scope="module")
def box(f16_box, f16_box_flight):
    return f16_box, f16_box_flight


def test_the_box_mission_is_what_the_acceptance_asks_for(box):
    mission, _ = box
    points = [(0.0, 0.0, -3048.0)]  # the start: 10,000 ft above home
    for li in to_local(mission).items:
        if li.command == MavCmd.NAV_WAYPOINT:
            points.append((li.north_m, li.east_m, li.down_m))
    assert len(points) - 1 >= 4
    for (n0, e0, d0), (n1, e1, d1) in itertools.pairwise(points):
        assert math.hypot(n1 - n0, e1 - e0) >= 5000.0
        assert abs(d1 - d0) >= 1000.0 * FT - 1e-6


@pytest.mark.slow
def test_the_box_is_flown_within_the_acceptance(box):
    _, result = box
    s = result.summary
    assert s.completed and s.reason == "mission complete"
    assert s.waypoints_reached == s.waypoints_total == 4
    for r in result.reaches:
        assert r.distance_m <= r.acceptance_radius_m
        assert abs(r.altitude_error_m) <= 50.0 * FT
    assert s.cruise_samples > 1000  # the airspeed check is over real cruise
    assert s.max_cruise_airspeed_error_pct <= 5.0
    assert s.max_alpha_deg <= 15.0
    assert s.min_height_agl_m >= 1000.0 * FT
    assert 0.0 < s.fuel_end_kg < s.fuel_start_kg
    assert s.fuel_start_kg - s.fuel_end_kg < s.fuel_planned_kg
    assert s.max_bank_deg <= 61.0  # the 60 deg limit, and what the roll overshoots
    assert -1.0 <= s.min_nz_g and s.max_nz_g <= 4.0
    assert s.max_throttle <= 0.5  # MIL: no afterburner asked for
    # the DO_CHANGE_SPEED to 200 m/s was flown
    assert result.reaches[-1].airspeed_m_s == pytest.approx(200.0, rel=0.01)
    # it ends in a 4,000 m orbit through the last waypoint, on it at once
    t_done = next(t for t, e in result.events if e == "MissionComplete")
    assert next(t for t, e in result.events if e == "OrbitEstablished 0") == t_done
    orbit = result.t > t_done + 5.0
    assert orbit.sum() > 5000
    centre = result.targets[-1]
    assert np.all(result.targets[orbit] == centre)
    radius = np.hypot(result.states[orbit, S.N] - centre[0], result.states[orbit, S.E] - centre[1])
    assert np.abs(radius - 4000.0).max() < 150.0
    assert s.as_dict()["completed"] is True


@pytest.mark.slow
def test_the_triangle_loiters_counter_clockwise_then_returns_home_and_orbits():
    result = fly_f16_mission(load_mission(MISSIONS / "f16_edwards_triangle.waypoints"))
    s = result.summary
    assert s.completed and s.items_reached == s.items_total == 5
    for r in result.reaches:
        assert r.distance_m <= r.acceptance_radius_m
        assert abs(r.altitude_error_m) <= 50.0 * FT
    labels = [e for _, e in result.events]
    assert labels.index("OrbitEstablished 4") < labels.index("ItemReached 4")
    assert labels[-2:] == ["ItemReached 5", "MissionComplete"]
    t_est = next(t for t, e in result.events if e == "OrbitEstablished 4")
    t_done = next(t for t, e in result.events if e == "ItemReached 4")
    assert t_done - t_est == pytest.approx(120.0, abs=0.02)  # LOITER_TIME 120 s
    # the loiter (param3 < 0) turned counter-clockwise: negative angular momentum about it
    loiter = result.states[(result.t > t_est) & (result.t <= t_done)]
    home = load_mission(MISSIONS / "f16_edwards_triangle.waypoints")
    li = to_local(home).items[3]
    rn, re = loiter[:, S.N] - li.north_m, loiter[:, S.E] - li.east_m
    assert np.all(rn * loiter[:, S.VE] - re * loiter[:, S.VN] < 0.0)
    # RTL: orbit home at the altitude RTL began at (item 4's, 12,000 ft above home)
    t_home = next(t for t, e in result.events if e == "OrbitEstablished 5")
    tail = result.states[result.t > t_home + 5.0]
    assert len(tail) > 3000
    assert np.abs(np.hypot(tail[:, S.N], tail[:, S.E]) - 4000.0).max() < 400.0
    assert np.abs(-tail[:, S.D] - 12000.0 * FT).max() < 15.0
    assert s.max_alpha_deg <= 15.0 and s.min_height_agl_m >= 1000.0 * FT


def test_in_still_air_the_air_data_follow_from_attitude_and_velocity(box):
    _, result = box
    for x in result.states[::100]:
        speed, alpha, beta = S.still_air_data(
            x[S.PHI], x[S.THETA], x[S.PSI], x[S.VN], x[S.VE], x[S.VD]
        )
        assert speed == pytest.approx(x[S.AIRSPEED], abs=1e-6)
        assert alpha == pytest.approx(x[S.ALPHA], abs=1e-9)
        assert beta == pytest.approx(x[S.BETA], abs=1e-9)
    assert np.abs(result.states[:, S.BETA]).max() > 0.01  # beta was not zero: a real check


def test_an_unreachable_mission_is_rejected_before_anything_flies():
    mission = load_mission(MISSIONS / "f16_edwards_box.plan")
    below = MissionItem(
        seq=6,
        frame=MavFrame.GLOBAL,
        command=MavCmd.NAV_WAYPOINT,
        x=mission.items[0].x,
        y=mission.items[0].y,
        z=mission.home.alt_amsl_m - 20.0,  # 20 m below the airfield
    )
    with pytest.raises(MissionError, match="below the terrain") as exc:
        fly_f16_mission(Mission(mission.home, (*mission.items, below)))
    assert exc.value.seq == 6
    far = MissionItem(
        seq=1,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        command=MavCmd.NAV_WAYPOINT,
        x=mission.home.lat_deg + 4.5,  # 500 km north
        y=mission.home.lon_deg,
        z=3048.0,
    )
    with pytest.raises(MissionError, match="beyond the fuel"):
        fly_f16_mission(Mission(mission.home, (far,)))


def _roll_reversals(model: F16LinearModel) -> float:
    """Max altitude error (m) over 40 s of +/-90 deg course reversals at 180 m/s."""
    home = load_mission(MISSIONS / "f16_edwards_box.plan").home
    ic = F16InitialCondition(home, height_m=3048.0, airspeed_m_s=180.0)
    sim = F16Sim(ic)
    ap = F16Autopilot(model, dt=0.01)
    x = sim.initial_state()
    worst = 0.0
    for k in range(4000):
        t = k * 0.01
        course = 0.0 if t < 5 else math.pi / 2 if int((t - 5) // 10) % 2 == 0 else -math.pi / 2
        x = sim.step(x, ap.step(x, F16Setpoint(180.0, -3048.0, course), 0.01), 0.01)
        worst = max(worst, abs(-x[S.D] - 3048.0))
    return worst


def test_modelling_the_flaperon_lift_halves_the_altitude_error_in_roll_reversals():
    home = load_mission(MISSIONS / "f16_edwards_box.plan").home
    model = linearise(F16InitialCondition(home, height_m=3048.0, airspeed_m_s=180.0))
    b = model.B.copy()
    b[[0, 1, 2, 3, 9], 0] = 0.0  # an autopilot that does not know the aileron changes lift
    blind = F16LinearModel(A=model.A, B=b, x_trim=model.x_trim, u_trim=model.u_trim,
                           mass_kg=model.mass_kg)  # fmt: skip
    modelled, ignored = _roll_reversals(model), _roll_reversals(blind)
    assert modelled < 3.0  # m, measured 2.1
    assert modelled < 0.6 * ignored  # measured 2.1 vs 4.5 m


def test_bad_configurations_are_refused():
    with pytest.raises(ValueError, match="whole multiple"):
        F16FlightConfig(control_hz=100.0, physics_hz=150.0)
    with pytest.raises(ValueError, match="Mission expected"):
        fly_f16_mission("missions/f16_edwards_box.plan")
