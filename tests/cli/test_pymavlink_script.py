"""missions/sitl_pymavlink.py end to end: the user's plain-pymavlink script flies a mission
against the simulator and the autopilot as processes (free 127.0.0.1 ports, all ended)."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import pytest

from tests.support.sitl_processes import REPO, Processes, free_udp_port
from uautopilot.cli.sitl import free_port

SCRIPT = REPO / "missions" / "sitl_pymavlink.py"


@pytest.mark.slow
def test_the_pymavlink_script_uploads_arms_flies_and_waits_for_the_landing(tmp_path):
    sim_port, gcs_port = free_port(), free_udp_port()
    mission = REPO / "missions" / "takeoff_hover_land.waypoints"  # 3 items, ~16 s of flight
    with Processes(tmp_path) as procs:
        procs.start_sim(sim_port, speed_factor=4.0)
        procs.start_autopilot(sim_port, gcs_port)
        argv = [sys.executable, str(SCRIPT), str(mission), "--url", f"udpin:127.0.0.1:{gcs_port}"]
        t0 = time.monotonic()
        script = procs.start("script", [*argv, "--timeout", "60"])
        try:
            status = script.wait(90.0)
        except subprocess.TimeoutExpired:
            status = None
        took = time.monotonic() - t0
        out = procs.output("script")
        print(f"\nscript exited {status} after {took:.1f} s:\n{out}")
        for name in ("sim", "autopilot"):  # the vehicle is still up: the script ends alone
            assert procs.procs[name].poll() is None, procs.output(name)
    assert status == 0, out
    lines = out.splitlines()
    assert "mission uploaded: 3 items" in lines
    assert "arm: accepted" in lines
    assert "start the mission (AUTO/MISSION): accepted" in lines
    reached = re.findall(r"^MISSION_ITEM_REACHED (\d+)$", out, re.MULTILINE)
    assert reached == ["0", "1", "2"]  # every item, the last (the landing) included
    assert lines[-1] == "landed and disarmed: reached [0, 1, 2]"
    assert any(line.startswith("vehicle: ") for line in lines)  # STATUSTEXT shown


def test_the_pymavlink_script_names_a_bad_mission_file_and_exits_2(tmp_path):
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t95.0\t8.5\t488.0\t1\n")
    run = subprocess.run(
        [sys.executable, str(SCRIPT), str(bad)], capture_output=True, text=True, timeout=60
    )
    assert run.returncode == 2
    assert str(bad) in run.stderr and "latitude" in run.stderr
