"""Killing either SITL process: the other names it within 2 s and exits non-zero.

The simulator (``uautopilot sim``) and the autopilot (``uautopilot run``) run as the processes
users start, on free 127.0.0.1 ports; our ground station uploads a mission, arms and starts
it, and once the vehicle reports itself in the air one process gets SIGKILL. The time from
the kill to the other process's exit is measured (polled every 2 ms) and must be < 2 s; its
stderr must name the dead peer with its address. A stalled peer (SIGSTOP) is named after the
configured timeout. Every process is ended at the end of each test.
"""

from __future__ import annotations

import os
import re
import signal
import time

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs_client import GroundStation
from sim import server as sim_server
from tests.support.sitl_processes import Processes, free_udp_port, wait_exit
from uautopilot.cli.sitl import free_port
from uautopilot.mission.formats import parse_wpl

MISSION = parse_wpl(
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1\n"
    "1\t0\t3\t22\t0\t0\t0\tnan\t47.397742\t8.545594\t5.0\t1\n"
    "2\t0\t3\t19\t30.0\t0\t0\t0\t47.397742\t8.545594\t5.0\t1\n"
    "3\t0\t3\t21\t0\t0\t0\tnan\t47.397742\t8.545594\t0.0\t1\n"
)
REPORT_LIMIT_S = 2.0


def _flying(tmp_path, *, stall_timeout_s: float | None = None):
    """Both processes up, the mission started and the vehicle in the air; returns
    (processes, ground station, simulator port)."""
    sim_port, gcs_port = free_port(), free_udp_port()
    procs = Processes(tmp_path)
    gs = None
    try:
        procs.start_sim(sim_port, speed_factor=2.0, timeout_s=stall_timeout_s)
        gs = GroundStation(f"udpin:127.0.0.1:{gcs_port}", timeout_s=5.0)
        procs.start_autopilot(sim_port, gcs_port, timeout_s=stall_timeout_s)
        gs.wait_heartbeat(30.0)
        gs.upload(MISSION)
        gs.arm()
        gs.start_mission()
        deadline = time.monotonic() + 20.0
        while gs.progress.landed_state != mavlink.MAV_LANDED_STATE_IN_AIR:
            assert time.monotonic() < deadline, "the vehicle did not report itself in the air"
            procs.check_running()
            gs.watch_mission(len(MISSION.items), 0.1)
        procs.check_running()
    except BaseException:
        procs.stop_all()
        if gs is not None:
            gs.close()
        raise
    return procs, gs, sim_port


@pytest.mark.slow
def test_killing_the_simulator_is_reported_by_the_autopilot_by_name_within_2_s(tmp_path):
    procs, gs, sim_port = _flying(tmp_path)
    try:
        os.kill(procs.procs["sim"].pid, signal.SIGKILL)
        said, elapsed = wait_exit(procs, "autopilot", 5.0)
        err = procs.stderr("autopilot")
        print(f"\nSIGKILL sim: autopilot said so at {said} s, exited at {elapsed} s: {err}")
        assert elapsed is not None and elapsed < REPORT_LIMIT_S, err
        assert procs.procs["autopilot"].returncode == 1
        assert f"simulator at 127.0.0.1:{sim_port} closed the connection" in err
        assert "Traceback" not in err
    finally:
        procs.stop_all()
        gs.close()


@pytest.mark.slow
def test_killing_the_autopilot_is_reported_by_the_simulator_by_name_within_2_s(tmp_path):
    procs, gs, _ = _flying(tmp_path)
    try:
        os.kill(procs.procs["autopilot"].pid, signal.SIGKILL)
        said, elapsed = wait_exit(procs, "sim", 5.0)
        err = procs.stderr("sim")
        print(f"\nSIGKILL autopilot: sim said so at {said} s, exited at {elapsed} s: {err}")
        assert elapsed is not None and elapsed < REPORT_LIMIT_S, err
        assert procs.procs["sim"].returncode == 1
        assert re.search(r"autopilot at 127\.0\.0\.1:\d+ closed the connection", err), err
        assert "Traceback" not in err
    finally:
        procs.stop_all()
        gs.close()


@pytest.mark.slow
@pytest.mark.parametrize("stalled", ["sim", "autopilot"])
def test_a_stalled_process_is_named_by_the_other_after_its_timeout(tmp_path, stalled):
    timeout_s = 0.5
    procs, gs, sim_port = _flying(tmp_path, stall_timeout_s=timeout_s)
    other = "autopilot" if stalled == "sim" else "sim"
    try:
        os.kill(procs.procs[stalled].pid, signal.SIGSTOP)
        said, elapsed = wait_exit(procs, other, timeout_s + 5.0)
        err = procs.stderr(other)
        print(f"\nSIGSTOP {stalled}: {other} said so at {said} s, exited at {elapsed} s: {err}")
        # named once its timeout has passed (plus scheduling on this shared machine)
        # the waiting side's clock starts at its last message, up to one paced step (plus
        # scheduling) before the stop: allow 50 ms before the nominal timeout
        assert said is not None and timeout_s - 0.05 <= said < timeout_s + REPORT_LIMIT_S, err
        assert elapsed is not None
        assert procs.procs[other].returncode == 1
        if stalled == "sim":
            assert f"simulator at 127.0.0.1:{sim_port} sent no state" in err
        else:
            assert re.search(r"autopilot at 127\.0\.0\.1:\d+ sent no HIL_ACTUATOR_CONTROLS", err)
        assert "Traceback" not in err
    finally:
        procs.stop_all()
        gs.close()


def test_the_simulator_names_a_missing_autopilot_and_exits_1_without_a_traceback(capsys):
    # the record of a run that never started has no states: it must still be writable
    status = sim_server.main(["--port", str(free_port()), "--accept-timeout", "0.2"])
    err = capsys.readouterr().err
    assert status == 1
    assert "no autopilot connected to the simulator at 127.0.0.1:" in err
    assert "within 0.2 s; start `uautopilot run`" in err


def test_an_empty_simulator_record_has_the_state_and_command_widths():
    rec = sim_server.SimulatorServer(port=0).record
    assert rec.states.shape == (0, 12)
    assert rec.commands.shape == (0, 4)
    assert rec.steps == 0
