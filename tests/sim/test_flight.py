"""In-process mission flights: outcomes, not code paths (issue acceptance for the quadrotor)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from sim.flight import FlightConfig, fly_mission
from tests.support.common import MISSIONS
from uautopilot.cli.mission_files import load_mission
from uautopilot.mission.model import to_local
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR


@pytest.fixture(scope="module")
def box_flight(box_20m_flight):
    return box_20m_flight


def _reached(result):
    return [int(label.split()[1]) for _, label in result.events if label.startswith("ItemReached")]


def test_box_mission_completes_within_the_cross_track_bounds(box_flight):
    s = box_flight.summary
    mission = load_mission(MISSIONS / "box_20m.plan")
    assert s.completed, s.reason
    assert _reached(box_flight) == [item.seq for item in mission.items]
    assert s.cross_track_rms_m <= 0.10
    assert s.cross_track_max_m <= 0.30
    assert box_flight.commands.min() >= 0.0 and box_flight.commands.max() <= 100.0
    # it ends on the ground at home (the box closes where it started)
    np.testing.assert_allclose(box_flight.states[-1, :3], 0.0, atol=0.6)


def test_box_corners_are_flown_within_the_acceptance_radius(box_flight):
    mission = to_local(load_mission(MISSIONS / "box_20m.plan"))
    corners = [
        np.array([li.north_m, li.east_m, li.down_m])
        for li in mission.items
        if li.command == 16 and li.north_m is not None
    ]
    assert len(corners) >= 4
    for corner in corners:
        closest = np.linalg.norm(box_flight.states[:, :3] - corner, axis=1).min()
        assert closest <= 0.3


def test_box_mission_with_unknown_mass_and_inertia_mismatch():
    plant = THESIS_QUADROTOR.with_mismatch(mass_scale=1.3, inertia_scale=(1.3, 0.7, 1.3))
    result = fly_mission(load_mission(MISSIONS / "box_20m.plan"), FlightConfig(plant_params=plant))
    assert result.summary.completed, result.summary.reason
    assert result.summary.cross_track_rms_m <= 0.3


def test_timeout_is_reported_as_not_completed():
    result = fly_mission(load_mission(MISSIONS / "box_20m.plan"), FlightConfig(timeout_s=5.0))
    assert not result.summary.completed
    assert result.summary.reason == "timeout"
    assert result.summary.items_reached < result.summary.items_total


def _cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "uautopilot", "fly", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


def test_cli_fly_json_and_trajectory(tmp_path):
    traj = tmp_path / "traj.npz"
    out = _cli(
        str(MISSIONS / "takeoff_hover_land.waypoints"),
        "--json",
        "--trajectory",
        str(traj),
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["completed"] is True
    assert summary["items_reached"] == summary["items_total"]
    assert {"cross_track_rms_m", "max_tilt_deg", "saturation_share", "u_min_v2"} <= set(summary)
    data = np.load(traj)
    assert data["states"].shape[1] == 12 and data["commands"].max() <= 100.0


def test_cli_refuses_an_invalid_mission_and_flies_nothing(tmp_path):
    bad = tmp_path / "bad.waypoints"
    bad.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t47.3977\t8.5456\t488\t1\n"
        "1\t0\t3\t22\t0\t0\t0\t0\t47.3977\t8.5456\t10\t1\n"
        "2\t0\t3\t16\t0\t0\t0\t0\t147.3977\t8.5456\t10\t1\n"
    )
    traj = tmp_path / "traj.csv"
    out = _cli(str(bad), "--trajectory", str(traj), cwd=tmp_path)
    assert out.returncode == 2
    assert "line 4" in out.stderr and "lat" in out.stderr.lower()
    assert not traj.exists()


def test_cli_names_a_missing_file(tmp_path):
    out = _cli(str(tmp_path / "nope.plan"), cwd=tmp_path)
    assert out.returncode == 2 and "nope.plan" in out.stderr


def test_a_huge_timeout_costs_no_memory_up_front_and_changes_nothing(box_20m, box_20m_flight):
    """The record grows with the flight: --timeout 1e7 asked numpy for 66.9 GiB up front."""
    result = fly_mission(box_20m, FlightConfig(timeout_s=1e7))
    assert result.summary == box_20m_flight.summary
    np.testing.assert_array_equal(result.states, box_20m_flight.states)
    assert len(result.states) == len(box_20m_flight.states) < 20_000
