"""`uautopilot fly --rrd` and `uautopilot sitl --rrd`: the same dashboard, flown either way."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mavlink_bridge.dashboard as d
from tests.support.common import MISSIONS

MISSION = MISSIONS / "takeoff_hover_land.waypoints"


def _record(command: str, path: Path) -> dict:
    out = subprocess.run(
        [sys.executable, "-m", "uautopilot", command, str(MISSION), "--rrd", str(path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    return d.read_recording(path)


@pytest.fixture(scope="module")
def fly_rrd(tmp_path_factory):
    return _record("fly", tmp_path_factory.mktemp("fly") / "fly.rrd")


def _scalars(data, path):
    e = data[path]
    return e.times_s("Scalars:scalars"), np.array(
        [v[0] for v in e.values("Scalars:scalars") if v is not None]
    )


def test_fly_rrd_has_the_dashboard_and_the_controller_internals(fly_rrd):
    for path in (
        d.VEHICLE,
        d.WAYPOINTS,
        "plots/motors/m1",
        d.position_path("down"),
        "controller/rates/p_deg_s/desired_next",
        "controller/allocation/applied/m1",
        "controller/lambda1/p",
    ):
        assert path in fly_rrd, path
    # the telemetry rate on vehicle time: ~20 Hz attitude over a ~16 s flight
    t, roll = _scalars(fly_rrd, d.attitude_path("roll_deg"))
    assert 0.9 * 20 * (t[-1] - t[0]) <= len(roll) <= 1.1 * 20 * (t[-1] - t[0]) + 2
    for m in ("m1", "m2", "m3", "m4"):
        _, u = _scalars(fly_rrd, f"plots/motors/{m}")
        assert u.min() >= 0.0 and u.max() <= 100.0 and u.max() > 20.0
    # it hovered at 5 m and ended on the ground at the LAND item (home)
    _, down = _scalars(fly_rrd, d.position_path("down"))
    assert down.min() == pytest.approx(-5.0, abs=0.3)
    final = np.array(fly_rrd[d.VEHICLE].rows("Transform3D:translation")[-1][1][0])
    np.testing.assert_allclose(final, [0.0, 0.0, 0.0], atol=0.3)


def test_fly_rrd_controller_rows_deliver_the_desired_rates(fly_rrd):
    t_d, desired = _scalars(fly_rrd, "controller/rates/q_deg_s/desired_next")
    t_a, achieved = _scalars(fly_rrd, "controller/rates/q_deg_s/achieved")
    common, i_d, i_a = np.intersect1d(np.round(t_d, 6), np.round(t_a, 6), return_indices=True)
    assert len(common) > 1000
    # the rate rows are inverted exactly on the model; the plant (RK4, 4 substeps) is close
    assert np.max(np.abs(desired[i_d] - achieved[i_a])) < 0.5


@pytest.mark.slow
def test_sitl_rrd_has_the_same_dashboard_entities(fly_rrd, tmp_path):
    sitl = _record("sitl", tmp_path / "sitl.rrd")
    dashboard_paths = {p for p in fly_rrd if not p.startswith("controller/")}
    assert dashboard_paths - set(sitl) <= {"__properties"}
    _, down_fly = _scalars(fly_rrd, d.position_path("down"))
    _, down_sitl = _scalars(sitl, d.position_path("down"))
    assert down_sitl.min() == pytest.approx(down_fly.min(), abs=0.05)
    # the setpoint the autopilot flies comes over MAVLink (POSITION_TARGET_LOCAL_NED)
    t_sp, down_sp = _scalars(sitl, d.position_path("down", "setpoint"))
    assert len(t_sp) > 50 and down_sp.min() == pytest.approx(-5.0, abs=1e-3)
    # and the controller's desired attitude and rates (ATTITUDE_TARGET)
    t_roll, roll_d = _scalars(sitl, d.attitude_path("roll_deg", "desired"))
    assert len(t_roll) > 50 and np.all(np.abs(roll_d) < 45.0)
    # the autopilot process logged its controller's internals every flying step (250 Hz)
    ctrl = d.read_recording(tmp_path / "sitl.controller.rrd")
    t_q, _ = _scalars(ctrl, "controller/rates/q_deg_s/desired_next")
    assert len(t_q) == pytest.approx(250 * (t_q[-1] - t_q[0]), rel=0.02)
    assert {p for p in fly_rrd if p.startswith("controller/")} <= set(ctrl)


def test_fly_rrd_has_the_setpoint_series(fly_rrd):
    _, down_sp = _scalars(fly_rrd, d.position_path("down", "setpoint"))
    assert down_sp.min() == pytest.approx(-5.0, abs=1e-3)


@pytest.mark.slow
def test_sitl_f16_rrd_has_the_fixed_wing_series(tmp_path):
    path = tmp_path / "f16.rrd"
    mission = MISSION.parent / "f16_edwards_box.plan"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "uautopilot",
            "sitl",
            "--vehicle",
            "f16",
            str(mission),
            "--rrd",
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    data = d.read_recording(path)
    for name in ("airspeed", "altitude_amsl", "throttle_pct", "alpha_deg"):
        assert f"plots/flight/{name}" in data, name
    t, alpha = _scalars(data, "plots/flight/alpha_deg")
    assert len(alpha) == pytest.approx(10 * (t[-1] - t[0]), rel=0.05)  # 10 Hz on vehicle time
    assert 0.0 < alpha.max() <= 15.0
    _, bank = _scalars(data, d.attitude_path("roll_deg"))
    assert 20.0 < np.abs(bank).max() <= 61.0  # it turned at the corners, within 60 deg


def test_fly_rrd_draws_each_photo_where_the_summary_says(tmp_path):
    import json
    import math

    from uautopilot.mission.formats import dump_plan
    from uautopilot.mission.model import (
        DEFAULT_HOME,
        MavCmd,
        MavFrame,
        Mission,
        MissionItem,
        ned_to_geodetic,
    )

    rel, nan = MavFrame.GLOBAL_RELATIVE_ALT, math.nan
    # 8.5 m: a photo every 2 m gives 4 (at 8 m only an overshooting controller reached)
    lat, lon, _ = ned_to_geodetic(8.5, 0.0, 0.0, DEFAULT_HOME)
    mission = Mission(
        DEFAULT_HOME,
        (
            MissionItem(seq=1, frame=rel, command=MavCmd.NAV_TAKEOFF, x=nan, y=nan, z=5.0),
            MissionItem(
                seq=2, frame=MavFrame.MISSION, command=MavCmd.DO_SET_CAM_TRIGG_DIST, param1=2.0
            ),
            MissionItem(seq=3, frame=rel, command=MavCmd.NAV_WAYPOINT, x=lat, y=lon, z=5.0),
            MissionItem(seq=4, frame=rel, command=MavCmd.NAV_LAND, x=nan, y=nan, z=0.0),
        ),
    )
    plan, rrd = tmp_path / "photos.plan", tmp_path / "photos.rrd"
    plan.write_text(dump_plan(mission))
    out = subprocess.run(
        [sys.executable, "-m", "uautopilot", "fly", str(plan), "--rrd", str(rrd), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    photos = json.loads(out.stdout)["photos"]
    assert len(photos) >= 4  # every 2 m of the 8.5 m leg
    data = d.read_recording(rrd)
    rows = data[d.PHOTOS].rows("Points3D:positions")
    times = [t for t, _ in rows]
    assert times == sorted(times) and len(rows) >= len(photos)
    last = np.array(rows[-1][1])  # all of them, by the end
    want = np.array([(p["north_m"], p["east_m"], p["down_m"]) for p in photos])
    np.testing.assert_allclose(last, want, atol=0.01)  # the geotag's 1e-7 deg and mm
    labels = data[d.PHOTOS].rows("Points3D:labels")[-1][1]
    assert labels == [f"photo {k}" for k in range(len(photos))]
    # each photo appears at the time it was taken (vehicle time = mission time + the arming step)
    first_seen = [next(t for t, pts in rows if len(pts) > k) / 1e9 for k in range(len(photos))]
    t_taken = [p["t_s"] for p in photos]
    assert np.all(np.diff(first_seen) > 0)
    np.testing.assert_allclose(np.diff(first_seen), np.diff(t_taken), atol=0.005)
