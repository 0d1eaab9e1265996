"""`uautopilot fly --vehicle f16`: JSBSim's F-16 flies a mission from the command line."""

import json
import subprocess
import sys

from tests.support.common import MISSIONS


def test_fly_f16_box_from_the_cli():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "uautopilot",
            "fly",
            "--vehicle",
            "f16",
            str(MISSIONS / "f16_edwards_box.plan"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)  # nothing but the JSON: JSBSim's console output is kept out
    assert s["completed"] and s["waypoints_reached"] == s["waypoints_total"] >= 4
    assert s["max_waypoint_altitude_error_m"] <= 50 * 0.3048
    assert s["max_alpha_deg"] <= 15.0 and s["min_height_agl_m"] >= 1000 * 0.3048


def test_fly_f16_refuses_a_waypoint_below_terrain(tmp_path):
    bad = tmp_path / "low.waypoints"
    bad.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t34.905\t-117.884\t702\t1\n"
        "1\t0\t3\t16\t0\t300\t0\t0\t34.955\t-117.884\t-200\t1\n"
    )
    out = subprocess.run(
        [sys.executable, "-m", "uautopilot", "fly", "--vehicle", "f16", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2
    assert "item 1" in out.stderr or "waypoint" in out.stderr.lower()
