"""SITL over MAVLink lockstep (two processes) against the in-process flight of the same mission."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavlink_bridge.tlog import TlogReader
from tests.support.common import same_trajectory
from uautopilot.cli.sitl import fly_sitl, free_port


@pytest.fixture(scope="module")
def sitl_box(box_20m, tmp_path_factory):
    tlog = tmp_path_factory.mktemp("tlog") / "box.tlog"
    return fly_sitl(box_20m, tlog_path=str(tlog), timeout_s=300), tlog


def test_sitl_flies_the_same_trajectory_as_in_process(box_20m, box_20m_flight, sitl_box):
    sitl, _ = sitl_box
    local = box_20m_flight
    assert sitl.summary.completed and local.summary.completed
    assert sitl.summary.items_reached == local.summary.items_reached == len(box_20m.items)
    same_trajectory(local, sitl)
    assert sitl.summary.cross_track_rms_m == pytest.approx(
        local.summary.cross_track_rms_m, abs=1e-9
    )


def test_sitl_writes_a_tlog_that_mavlogdump_reads(sitl_box):
    _, tlog = sitl_box
    types = {msg.get_type() for _, msg in TlogReader(str(tlog))}
    assert {"HEARTBEAT", "MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT", "COMMAND_ACK"} <= types
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pymavlink.tools.mavlogdump",
            "--types",
            "MISSION_ITEM_REACHED",
            str(tlog),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("MISSION_ITEM_REACHED") >= 8


def test_sitl_cli_prints_the_summary_and_refuses_a_bad_mission(tmp_path):
    bad = tmp_path / "bad.plan"
    bad.write_text("{not json")
    out = subprocess.run(
        [sys.executable, "-m", "uautopilot", "sitl", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "bad.plan" in out.stderr


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


@pytest.mark.slow
def test_sitl_without_a_mission_ends_both_processes_on_sigterm(tmp_path):
    # `uautopilot sitl` (no mission) runs until stopped; a SIGTERM (kill, a service manager)
    # used to end only the parent, leaving the simulator and the autopilot running.
    sim_port, gcs_port = free_port(), free_port(socket.SOCK_DGRAM)
    code = (
        "import sys; from uautopilot.cli.sitl import serve; "
        f"sys.exit(serve(sim_port={sim_port}, gcs_urls=('udpout:127.0.0.1:{gcs_port}',)))"
    )
    with open(tmp_path / "serve.log", "w") as log:
        parent = subprocess.Popen([sys.executable, "-c", code], stdout=log, stderr=log)
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 20.0
        while len(kids) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
            kids = _children(parent.pid)
        assert len(kids) == 2, (tmp_path / "serve.log").read_text()
        time.sleep(1.0)  # both up and talking
        assert parent.poll() is None and all(_running(k) for k in kids)
        parent.send_signal(signal.SIGTERM)
        assert parent.wait(20) == 0, (tmp_path / "serve.log").read_text()
        assert not any(_running(k) for k in kids)
    finally:
        for pid in [parent.pid, *kids]:
            if _running(pid):
                os.kill(pid, signal.SIGKILL)
        parent.wait(5)
