"""The command line says what is wrong, and says it before it flies: output paths checked
before the flight, a failed child process reported at once with its own message and exit
code, empty or unreadable tlogs refused by ``dashboard``, and usage hints that match their
option (issue 12, deliverable 4)."""

from __future__ import annotations

import time

import pytest

import sim.flight
import uautopilot.cli.sitl as sitl_module
from mavlink_bridge.gcs_client import VehicleError
from tests.support.common import MISSIONS
from uautopilot.cli import dashboard
from uautopilot.cli.main import main
from uautopilot.cli.mission_files import load_mission

BOX = str(MISSIONS / "box_20m.plan")
HOVER = str(MISSIONS / "takeoff_hover_land.waypoints")


@pytest.fixture
def no_flight(monkeypatch):
    """Any flight started fails the test: the checks must come before it."""

    def flew(*args, **kwargs):
        raise AssertionError("the flight started before the options were checked")

    monkeypatch.setattr(sim.flight, "fly_mission", flew)
    monkeypatch.setattr(sitl_module, "fly_sitl", flew)


def test_inertia_scale_hint_names_its_own_axes(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["fly", BOX, "--inertia-scale", "a,b,c"])
    error = capsys.readouterr().err.strip().splitlines()[-1]  # after the usage lines
    assert exit_.value.code == 2
    assert "--inertia-scale" in error and "X,Y,Z" in error and "N,E,D" not in error


def test_wind_hint_keeps_ned(capsys):
    with pytest.raises(SystemExit):
        main(["fly", BOX, "--wind", "1,2"])
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--wind" in error and "N,E,D" in error


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["fly", BOX, "--trajectory", "/missing/dir/t.csv"], "--trajectory"),
        (["fly", BOX, "--trajectory", "{tmp}/t.txt"], "--trajectory"),  # not .csv / .npz
        (["fly", BOX, "--trajectory", "{tmp}"], "--trajectory"),  # a folder
        (["fly", BOX, "--rrd", "/missing/dir/f.rrd"], "--rrd"),
        (["sitl", HOVER, "--tlog", "/missing/dir/x.tlog"], "--tlog"),
        (["sitl", HOVER, "--rrd", "/missing/dir/f.rrd"], "--rrd"),
        (["sitl", HOVER, "--tlog", "{tmp}/x.log"], "--tlog"),  # not .tlog
    ],
)
def test_output_paths_are_checked_before_the_flight(argv, option, tmp_path, capsys, no_flight):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err


@pytest.mark.parametrize("run", ["0", "3"])
def test_run_without_from_campaign_is_an_error_naming_both(run, capsys, no_flight):
    # `fly MISSION --run 3` flew the nominal mission and said nothing of the --run
    assert main(["fly", BOX, "--run", run]) == 2
    err = capsys.readouterr().err
    assert f"--run {run}" in err and "--from-campaign" in err and "Traceback" not in err


def test_dashboard_save_into_a_missing_folder_is_refused(tmp_path, capsys):
    tlog = tmp_path / "x.tlog"
    tlog.write_bytes(b"")
    assert dashboard.main(["--tlog", str(tlog), "--save", "/missing/dir/x.rrd"]) == 2
    err = capsys.readouterr().err
    assert "--save" in err and "/missing/dir" in err


@pytest.mark.parametrize("content", [b"", bytes(range(256)) * 20], ids=["empty", "garbage"])
def test_dashboard_refuses_a_tlog_without_mavlink(content, tmp_path, capsys):
    tlog, rrd = tmp_path / "x.tlog", tmp_path / "x.rrd"
    tlog.write_bytes(content)
    assert dashboard.main(["--tlog", str(tlog), "--save", str(rrd)]) == 1
    err = capsys.readouterr().err
    assert str(tlog) in err and "no MAVLink" in err
    assert not rrd.exists()  # nothing written for it


def test_a_failing_child_is_reported_at_once_with_its_message_and_status(tmp_path):
    # fly_sitl itself does not check paths (the CLI does): the autopilot process cannot open
    # its tlog and exits 2; that is what the user must read, not a 30 s HEARTBEAT timeout
    mission = load_mission(HOVER)
    missing = tmp_path / "missing" / "x.tlog"
    t0 = time.monotonic()
    with pytest.raises(VehicleError) as err:
        sitl_module.fly_sitl(mission, tlog_path=str(missing), timeout_s=60)
    elapsed = time.monotonic() - t0
    text = str(err.value)
    assert "the autopilot process (uautopilot run) exited with status 2" in text
    assert f"uautopilot run: --tlog {missing}" in text  # its own message
    # not after the 30 s HEARTBEAT wait: the start-ups took up to ~15 s on a machine loaded
    # to 6 (two processes' imports on one CPU)
    assert elapsed < 28.0


@pytest.mark.parametrize(
    ("program", "argv", "option"),
    [
        ("sim", ["--record=/missing/dir/s.npz"], "--record"),
        ("run", ["--record=/missing/dir/a.npz"], "--record"),
        ("run", ["--rrd=/missing/dir/c.rrd"], "--rrd"),
        ("run", ["--tlog=/missing/dir/a.tlog"], "--tlog"),
    ],
)
def test_sim_and_run_check_their_output_paths_before_they_start(program, argv, option, capsys):
    # `sim --record` into a missing folder served the whole flight, then raised a traceback
    from sim import server
    from uautopilot.cli import run

    # a free port each: nothing here may talk to another test's simulator on 4560
    peer = (
        ["--port=0", "--accept-timeout=1"]
        if program == "sim"
        else [
            f"--sim=tcp:127.0.0.1:{sitl_module.free_port()}",
            "--timeout=1",
        ]
    )
    t0 = time.monotonic()
    code = {"sim": server.main, "run": run.main}[program]([*argv, *peer])
    err = capsys.readouterr().err
    assert code == 2 and option in err and "/missing/dir" in err and "does not exist" in err
    assert time.monotonic() - t0 < 5.0  # no waiting for a peer first


@pytest.mark.parametrize("value", ["-1", "nan", "x"])
def test_gust_std_hint_names_the_option(value, capsys):
    # it answered with WindModel's internals ("gust_std_ned_mps = [-1.0, -1.0, -0.5]") or a
    # hint for another input ("check the sensor or estimator feeding it")
    with pytest.raises(SystemExit) as exit_:
        main(["fly", BOX, "--gust-std", value])
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert exit_.value.code == 2
    assert "--gust-std" in error and ">= 0" in error and "sensor" not in error
