"""``fly`` and ``sitl`` agree: on a 5,000-item mission both refuse it, naming the one limit
(``uautopilot.mission.feasibility.MAX_MISSION_ITEMS``; before, ``fly`` flew it and ``sitl``'s
upload was refused at 500); on a .plan with a waypoint outside its own geoFence both refuse it,
naming the item and the shape (``sitl`` uploads the fence first, the vehicle denies the
mission)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.support.common import HOME
from uautopilot.mission.feasibility import MAX_MISSION_ITEMS
from uautopilot.mission.formats import dump_plan, parse_wpl


def _wpl(n: int) -> str:
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME.lat_deg}\t{HOME.lon_deg}\t488\t1"]
    lines.append(f"1\t0\t3\t22\t0\t0\t0\tnan\t{HOME.lat_deg}\t{HOME.lon_deg}\t5\t1")
    for k in range(2, n + 1):  # hops of ~1 m north and back
        lat = HOME.lat_deg + (k % 2) * 1e-5
        lines.append(f"{k}\t0\t3\t16\t0\t0\t0\tnan\t{lat:.7f}\t{HOME.lon_deg}\t5\t1")
    return "\n".join(lines) + "\n"


def _refused(command: str, path) -> subprocess.CompletedProcess:
    """``uautopilot COMMAND PATH``, which must fail."""
    out = subprocess.run(
        [sys.executable, "-m", "uautopilot", command, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0, out.stdout
    return out


@pytest.mark.slow
@pytest.mark.parametrize("command", ["fly", "sitl"])
def test_a_5000_item_mission_is_refused_by_fly_and_sitl_alike(command, tmp_path):
    path = tmp_path / "big.waypoints"
    path.write_text(_wpl(5000))
    out = _refused(command, path)
    said = out.stderr + out.stdout
    assert f"at most {MAX_MISSION_ITEMS}" in said, said[-2000:]


@pytest.mark.slow
@pytest.mark.parametrize("command", ["fly", "sitl"])
def test_a_waypoint_outside_the_plans_geofence_is_refused_by_fly_and_sitl_alike(command, tmp_path):
    doc = json.loads(dump_plan(parse_wpl(_wpl(3))))  # takeoff, then hops of ~1 m
    doc["geoFence"] = {
        "circles": [
            {"circle": {"center": [HOME.lat_deg, HOME.lon_deg], "radius": 50.0},
             "inclusion": True, "version": 1},
            {"circle": {"center": [HOME.lat_deg + 1e-5, HOME.lon_deg], "radius": 0.5},
             "inclusion": False, "version": 1},
        ],
        "polygons": [],
        "version": 2,
    }  # fmt: skip
    path = tmp_path / "fenced.plan"
    path.write_text(json.dumps(doc))
    out = _refused(command, path)
    said = " ".join((out.stderr + out.stdout).split())
    assert "item 3 (MAV_CMD_NAV_WAYPOINT (16)) is outside the geofence: inside exclusion " \
        "circle 2 (0.5 m)" in said, said[-2000:]  # fmt: skip
