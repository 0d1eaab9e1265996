"""Anywhere on Earth (issue 12, deliverable 3): ``uautopilot fly`` and ``uautopilot sitl`` from
homes in all four hemispheres, on the antimeridian and near the poles, with first legs in
every direction, for the quadrotor and the F-16.

Each mission is written in tmp_path as a QGC WPL 110 file whose waypoints are local offsets
from its home turned into latitude and longitude (``uautopilot.geodesy.ned_to_geodetic``), so
the same mission is flown from every home: in the local frame every flight must be the same
flight, whatever the home. A mission on the antimeridian crosses it (home at 179.99995 E, the
waypoints at 179.9999x W; the F-16 from 179.99 W westwards): flown the long way round it would
be 40,000 km and fail.

SITL used to fail for every home south of the equator (``--home -33.8,151.2,50`` passed as two
arguments: argparse took the value for an option) and the F-16 for a first leg due north
(``--heading-deg -1.4e-12``); every value now goes to the child processes as --option=value.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from uautopilot.cli.main import main
from uautopilot.cli.mission_files import load_mission
from uautopilot.cli.sitl import fly_sitl
from uautopilot.geodesy import geodetic_to_ned, ned_to_geodetic
from uautopilot.mission.model import HomePosition

#: name -> (home, first leg's direction)
HOMES = {
    "NE Tokyo": (HomePosition(35.6762, 139.6503, 40.0), "north"),
    "NW New York": (HomePosition(40.7128, -74.006, 10.0), "west"),
    "SE Sydney": (HomePosition(-33.8, 151.2, 50.0), "north"),  # the home
    "SW Buenos Aires": (HomePosition(-34.6037, -58.3816, 25.0), "south"),
    "antimeridian Taveuni": (HomePosition(-16.8, 179.99999, 10.0), "east"),  # 1 m west of it
    "78N Svalbard": (HomePosition(78.2232, 15.6469, 10.0), "east"),
    "77S McMurdo": (HomePosition(-77.846, 166.676, 10.0), "north"),
}
UNIT = {"north": (1.0, 0.0), "east": (0.0, 1.0), "south": (-1.0, 0.0), "west": (0.0, -1.0)}
REFERENCE = HomePosition(47.397742, 8.545594, 488.0)  # PX4's Zurich home: the reference flight


def _turn(d: tuple[float, float]) -> tuple[float, float]:
    """90 degrees clockwise seen from above (north -> east)."""
    return (-d[1], d[0])


def _waypoint(seq: int, frame: int, cmd: int, lat: float, lon: float, z: float, p1=0.0, p2=0.0):
    return f"{seq}\t0\t{frame}\t{cmd}\t{p1!r}\t{p2!r}\t0\t0\t{lat!r}\t{lon!r}\t{z!r}\t1\n"


def _at(home: HomePosition, north: float, east: float, digits: int = 12) -> tuple[float, float]:
    """Latitude and longitude of a local point, rounded to ``digits`` decimals (7: what the
    wire carries, 1e-7 deg in MISSION_ITEM_INT)."""
    lat, lon, _ = ned_to_geodetic(north, east, 0.0, home)
    return round(lat, digits), round(lon, digits)


def quadrotor_box(path, home: HomePosition, first: str, side_m: float = 10.0) -> str:
    """Takeoff to 5 m, a square of ``side_m`` whose first leg heads ``first``, land."""
    h = home
    text = "QGC WPL 110\n" + (
        f"0\t1\t0\t16\t0\t0\t0\t0\t{h.lat_deg!r}\t{h.lon_deg!r}\t{h.alt_amsl_m!r}\t1\n"
    )
    text += f"1\t0\t3\t22\t0\t0\t0\tnan\t{h.lat_deg!r}\t{h.lon_deg!r}\t5.0\t1\n"
    d = UNIT[first]
    n = e = 0.0
    seq = 2
    for _ in range(4):
        n, e = n + side_m * d[0], e + side_m * d[1]
        text += _waypoint(seq, 3, 16, *_at(home, n, e), 5.0)
        d = _turn(d)
        seq += 1
    text += f"{seq}\t0\t3\t21\t0\t0\t0\tnan\t{h.lat_deg!r}\t{h.lon_deg!r}\t0.0\t1\n"
    path.write_text(text)
    return str(path)


def quadrotor_hop(path, home: HomePosition, first: str) -> str:
    """Takeoff to 3 m, one 5 m leg heading ``first``, land: a short SITL flight. The
    waypoint has 7 decimals, as the wire carries it, so the SITL flight and the in-process
    one fly to the same point."""
    h = home
    text = "QGC WPL 110\n" + (
        f"0\t1\t0\t16\t0\t0\t0\t0\t{h.lat_deg!r}\t{h.lon_deg!r}\t{h.alt_amsl_m!r}\t1\n"
    )
    text += f"1\t0\t3\t22\t0\t0\t0\tnan\t{h.lat_deg!r}\t{h.lon_deg!r}\t3.0\t1\n"
    d = UNIT[first]
    text += _waypoint(2, 3, 16, *_at(home, 5.0 * d[0], 5.0 * d[1], digits=7), 3.0)
    text += "3\t0\t3\t21\t0\t0\t0\tnan\tnan\tnan\t0.0\t1\n"
    path.write_text(text)
    return str(path)


def f16_leg_and_turn(path, home: HomePosition, first: str, leg_m: float = 8000.0) -> str:
    """Two waypoints 10,000 ft above home: ``leg_m`` heading ``first``, then a right turn."""
    h = home
    text = "QGC WPL 110\n" + (
        f"0\t1\t0\t16\t0\t0\t0\t0\t{h.lat_deg!r}\t{h.lon_deg!r}\t{h.alt_amsl_m!r}\t1\n"
    )
    d = UNIT[first]
    n, e = leg_m * d[0], leg_m * d[1]
    text += _waypoint(1, 3, 16, *_at(home, n, e), 3048.0, p2=300.0)
    d = _turn(d)
    text += _waypoint(2, 3, 16, *_at(home, n + leg_m * d[0], e + leg_m * d[1]), 3048.0, p2=300.0)
    path.write_text(text)
    return str(path)


def _fly_json(capsys, argv: list[str]) -> dict:
    code = main(argv)
    out = capsys.readouterr().out
    summary = json.loads(out.strip().splitlines()[-1])
    assert code == (0 if summary["completed"] else 1)
    return summary


def test_the_missions_are_where_they_are_meant_to_be(tmp_path):
    # the antimeridian mission really crosses it, and its waypoints are 10 m apart locally
    home, first = HOMES["antimeridian Taveuni"]
    mission = load_mission(quadrotor_box(tmp_path / "am.waypoints", home, first))
    lons = [it.y for it in mission.items if it.command == 16]
    assert any(lon < 0 for lon in lons) and any(lon > 0 for lon in lons)
    corners = [geodetic_to_ned(it.x, it.y, home.alt_amsl_m, home) for it in mission.items[1:5]]
    for (n0, e0, _), (n1, e1, _) in itertools.pairwise(corners):
        assert math.hypot(n1 - n0, e1 - e0) == pytest.approx(10.0, abs=1e-6)


@pytest.fixture(scope="module")
def reference_box(tmp_path_factory):
    """The box flown in process from Zurich, first leg north."""
    from sim.flight import fly_mission

    path = quadrotor_box(tmp_path_factory.mktemp("ref") / "box.waypoints", REFERENCE, "north")
    return fly_mission(load_mission(path)).summary


@pytest.mark.parametrize("name", list(HOMES))
def test_fly_quadrotor_flies_the_same_box_from_every_home(name, tmp_path, capsys, reference_box):
    home, _ = HOMES[name]
    path = quadrotor_box(tmp_path / "box.waypoints", home, "north")
    s = _fly_json(capsys, ["fly", path, "--json"])
    assert s["completed"] and s["items_reached"] == s["items_total"] == 6
    # the same flight in the local frame: the same figures as from Zurich
    ref = reference_box
    assert s["flight_time_s"] == pytest.approx(ref.flight_time_s, abs=0.01)
    assert s["cross_track_rms_m"] == pytest.approx(ref.cross_track_rms_m, abs=1e-4)
    assert s["cross_track_max_m"] == pytest.approx(ref.cross_track_max_m, abs=1e-3)


@pytest.mark.parametrize("first", ["south", "west", "east"])
def test_fly_quadrotor_any_first_heading(first, tmp_path, capsys, reference_box):
    home, _ = HOMES["SE Sydney"]
    path = quadrotor_box(tmp_path / "box.waypoints", home, first)
    s = _fly_json(capsys, ["fly", path, "--json"])
    assert s["completed"] and s["items_reached"] == 6
    assert s["flight_time_s"] == pytest.approx(reference_box.flight_time_s, abs=0.5)
    assert s["cross_track_rms_m"] < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("name", list(HOMES))
def test_fly_f16_from_every_home(name, tmp_path, capsys):
    home, first = HOMES[name]
    path = f16_leg_and_turn(tmp_path / "f16.waypoints", home, first)
    s = _fly_json(capsys, ["fly", "--vehicle", "f16", path, "--json"])
    assert s["completed"], s
    assert s["waypoints_reached"] == s["waypoints_total"] == 2
    assert s["max_waypoint_distance_m"] <= 300.0
    assert s["max_waypoint_altitude_error_m"] <= 50 * 0.3048
    assert s["min_height_agl_m"] >= 1000 * 0.3048


# --- SITL: the two processes, values passed on as --option=value ---------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["NE Tokyo", "NW New York", "SE Sydney", "SW Buenos Aires", "antimeridian Taveuni"]
)
def test_sitl_quadrotor_from_every_quadrant_matches_fly(name, tmp_path):
    from sim.flight import fly_mission

    home, first = HOMES[name]
    mission = load_mission(quadrotor_hop(tmp_path / "hop.waypoints", home, first))
    if name.startswith("antimeridian"):
        assert mission.items[1].y < 0 < home.lon_deg  # the hop crosses it
    result = fly_sitl(mission, timeout_s=120)
    flight = fly_mission(mission)
    sitl, local = result.summary, flight.summary
    assert sitl.completed and sitl.items_reached == sitl.items_total == 3
    # the same trajectory, aligned on the first step with the motors running (as test_sitl)
    k0 = int(np.argmax(flight.commands.any(axis=1)))
    j0 = int(np.argmax(result.sim_record["commands"].any(axis=1)))
    n = len(flight.states) - k0
    sim_states = result.sim_record["states"][j0 + 1 : j0 + 1 + n]
    assert len(sim_states) == n
    np.testing.assert_allclose(sim_states[:, :3], flight.states[k0:, :3], rtol=0, atol=1e-6)
    assert sitl.cross_track_rms_m == pytest.approx(local.cross_track_rms_m, abs=1e-9)
    # it ends at the disarm, not when the ground station stopped the processes (on a loaded
    # machine the lockstep ran on for 15 steps and the flight time came out 60 ms longer)
    assert sitl.flight_time_s == pytest.approx(local.flight_time_s, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("home", "first"),
    [
        (HOMES["SE Sydney"][0], "north"),  # --heading-deg=-1.4e-12: taken for an option before
        (HomePosition(-16.8, -179.99, 10.0), "west"),  # westwards across the antimeridian
    ],
    ids=["SE Sydney due north", "antimeridian westwards"],
)
def test_sitl_f16_south_due_north_and_across_the_antimeridian(home, first, tmp_path):
    mission = load_mission(f16_leg_and_turn(tmp_path / "f16.waypoints", home, first))
    if first == "west":
        assert all(it.y > 179.0 for it in mission.items[1:])  # both across, in the east
    s = fly_sitl(mission, vehicle="f16", timeout_s=240).summary
    assert s.completed and s.waypoints_reached == s.waypoints_total == 2
    assert s.max_waypoint_distance_m <= 300.0
    assert s.max_waypoint_altitude_error_m <= 50 * 0.3048


@pytest.mark.parametrize(
    ("vehicle", "home", "first"),
    [
        # 1 m from the North Pole: the box's first leg goes over it
        ("quadrotor", HomePosition(89.99999, 0.0, 10.0), "north"),
        # 5.5 km from the pole, the 8 km first leg over it: JSBSim's velocities and heading
        # are in the aircraft's own north, which there is far from home's north (meridians
        # converge); the aircraft circled and reached nothing before they were turned
        ("f16", HomePosition(89.95, 0.0, 10.0), "north"),
        # (at 10 m: over the 2,800 m plateau the cruise speed is below the flap limit)
        ("f16", HomePosition(-89.95, 120.0, 10.0), "east"),
    ],
    ids=["quadrotor north pole", "f16 north pole", "f16 south pole"],
)
def test_fly_over_a_pole(vehicle, home, first, tmp_path, capsys):
    if vehicle == "quadrotor":
        path = quadrotor_box(tmp_path / "pole.waypoints", home, first)
    else:
        path = f16_leg_and_turn(tmp_path / "pole.waypoints", home, first)
    lons = [home.lon_deg] + [it.y for it in load_mission(path).items if it.command == 16]
    assert max(lons) - min(lons) > 90.0  # home and the waypoints on several sides of the pole
    s = _fly_json(capsys, ["fly", "--vehicle", vehicle, path, "--json"])
    assert s["completed"] and s["items_reached"] == s["items_total"], s
    if vehicle == "f16":
        assert s["max_waypoint_distance_m"] <= 300.0
        assert s["max_waypoint_altitude_error_m"] <= 50 * 0.3048


@pytest.mark.parametrize("lon", [180.0, -180.0])
def test_fly_quadrotor_from_a_home_on_the_antimeridian_itself(lon, tmp_path, capsys, reference_box):
    # home's longitude exactly +-180 (both are valid): the box's first leg heads west, into
    # longitudes just below 180 E
    home = HomePosition(-16.8, lon, 10.0)
    path = quadrotor_box(tmp_path / "box.waypoints", home, "west")
    lons = [it.y for it in load_mission(path).items if it.command == 16]
    assert all(179.9 < v < 180.0 for v in lons[:2])
    s = _fly_json(capsys, ["fly", path, "--json"])
    assert s["completed"] and s["items_reached"] == 6
    assert s["flight_time_s"] == pytest.approx(reference_box.flight_time_s, abs=0.5)
    assert s["cross_track_rms_m"] < 0.05
