"""`uautopilot sitl --vehicles N MISSION`: N lockstep SITL vehicles fly at once (processes)."""

import json
import subprocess
import sys

import pytest

from uautopilot.geodesy import geodetic_to_ned
from uautopilot.mission.model import HomePosition

# takeoff to 4 m, 6 m north, land: a short flight, so the two vehicles cost little
SHORT = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t-33.8688\t151.2093\t20.0\t1
1\t0\t3\t22\t0\t0\t0\tnan\t-33.8688\t151.2093\t4.0\t1
2\t0\t3\t16\t0\t0\t0\tnan\t-33.868746\t151.2093\t4.0\t1
3\t0\t3\t21\t0\t0\t0\tnan\t-33.868746\t151.2093\t0.0\t1
"""


def _sitl(*args, timeout=240):
    return subprocess.run(
        [sys.executable, "-m", "uautopilot", "sitl", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_two_vehicles_fly_one_mission_from_homes_3_m_apart(tmp_path):
    plan = tmp_path / "short.waypoints"
    plan.write_text(SHORT)
    out = _sitl("--vehicles", "2", "--json", str(plan))
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)["vehicles"]
    assert [r["system_id"] for r in rows] == [1, 2]
    assert all(r["error"] is None and r["summary"]["completed"] for r in rows)
    assert all(r["summary"]["items_reached"] == 3 for r in rows)
    h0, h1 = (HomePosition(*r["home"]) for r in rows)
    assert geodetic_to_ned(h1.lat_deg, h1.lon_deg, h1.alt_amsl_m, h0)[:2] == pytest.approx(
        (3.0, 0.0), abs=1e-6
    )
    # the same mission in each home's frame: the same flight, to the mission protocol's
    # 1e-7 deg (~1 cm) waypoint quantisation, which falls differently at the two homes
    a, b = rows[0]["summary"], rows[1]["summary"]
    for key, tol in (("cross_track_rms_m", 2e-3), ("tracking_rms_m", 2e-3), ("max_tilt_deg", 0.2)):
        assert b[key] == pytest.approx(a[key], abs=tol), key
    assert b["flight_time_s"] == pytest.approx(a["flight_time_s"], abs=0.5)


def test_mission_counts_that_do_not_match_are_refused_at_once(tmp_path):
    plan = tmp_path / "short.waypoints"
    plan.write_text(SHORT)
    out = _sitl("--vehicles", "3", str(plan), str(plan), timeout=60)
    assert out.returncode == 2
    assert "2 missions for 3 vehicles" in out.stderr
    out = _sitl("--vehicles", "2", "--tlog", str(tmp_path / "a.tlog"), str(plan), timeout=60)
    assert out.returncode == 2 and "--tlog records one vehicle's flight" in out.stderr


def test_a_vehicle_that_fails_is_named_and_the_others_fly_on(tmp_path):
    plan = tmp_path / "short.waypoints"
    plan.write_text(SHORT)
    high = tmp_path / "high.waypoints"  # a waypoint 150 m up: over GF_MAX_VER_DIST (120 m)
    high.write_text(SHORT.replace("-33.868746\t151.2093\t4.0", "-33.868746\t151.2093\t150.0"))
    assert "150.0" in high.read_text()
    out = _sitl("--json", str(plan), str(high))
    assert out.returncode == 1, out.stderr
    ok, bad = json.loads(out.stdout)["vehicles"]
    assert ok["error"] is None and ok["summary"]["completed"]
    assert bad["summary"] is None and "GF_MAX_VER_DIST" in bad["error"], bad
