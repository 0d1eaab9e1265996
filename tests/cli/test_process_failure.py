"""Killing either SITL process: the other names it within 2 s and exits non-zero.

The simulator (``uautopilot sim``) and the autopilot (``uautopilot run``) run as the processes
users start, on free 127.0.0.1 ports; our ground station uploads a mission, arms and starts
it, and once the vehicle reports itself in the air one process gets SIGKILL. The time from
the kill to the other process naming the dead peer with its address on stderr is measured
(polled every 2 ms) and must be < 2 s; it must then exit with status 1 (within 10 s: the
interpreter's teardown after importing python-control and SciPy alone takes ~0.8 s, 2-3 s on
a loaded machine). A stalled peer (SIGSTOP) is named after the configured timeout, counted
from the last message the other process had from it: for that test the autopilot reaches the
simulator through a relay in the test process, which notes when it passed each state (or
actuator) message on. Every process is ended at the end of each test.
"""

from __future__ import annotations

import itertools
import os
import re
import signal
import socket
import threading
import time

import pytest

from mavlink_bridge.framing import FrameParser, mavlink
from mavlink_bridge.gcs_client import GroundStation
from sim import server as sim_server
from tests.support.sitl_processes import Processes, free_udp_port, wait_exit, wait_exit_at
from uautopilot.cli.sitl import free_port
from uautopilot.mission.formats import parse_wpl

MISSION = parse_wpl(
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1\n"
    "1\t0\t3\t22\t0\t0\t0\tnan\t47.397742\t8.545594\t5.0\t1\n"
    "2\t0\t3\t19\t30.0\t0\t0\t0\t47.397742\t8.545594\t5.0\t1\n"
    "3\t0\t3\t21\t0\t0\t0\tnan\t47.397742\t8.545594\t0.0\t1\n"
)
REPORT_LIMIT_S = 2.0  # from the kill or stop to the other process naming its peer
EXIT_LIMIT_S = 10.0  # from the kill or stop to its exit: the report, then the teardown
ODOMETRY = mavlink.MAVLINK_MSG_ID_ODOMETRY  # the quadrotor's state message: a step is complete
HIL_ACTUATOR_CONTROLS = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS


class _Relay:
    """A TCP relay from the autopilot (it connects to ``port``) to the simulator, in threads
    of the test process. It passes every chunk on as it comes and notes in ``last[msgid]``
    the ``time.monotonic()`` at which a chunk completing a frame of that message arrived,
    read before the chunk goes on: the receiver cannot have had the message before then."""

    def __init__(self, sim_port: int):
        self._sim_port = sim_port
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.port = self._listener.getsockname()[1]
        self.last: dict[int, float] = {}
        self._socks: list[socket.socket] = []
        self._threads = [threading.Thread(target=self._accept, daemon=True)]
        self._threads[0].start()

    def _accept(self) -> None:
        self._listener.settimeout(30.0)
        try:
            autopilot, _ = self._listener.accept()
        except OSError:
            return
        deadline = time.monotonic() + 30.0
        while True:  # the simulator process may not listen yet (as the autopilot, retry)
            try:
                sim = socket.create_connection(("127.0.0.1", self._sim_port), timeout=5.0)
                break
            except OSError:
                if time.monotonic() > deadline:
                    autopilot.close()
                    return
                time.sleep(0.05)
        for s in (autopilot, sim):
            s.settimeout(None)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._socks += [autopilot, sim]
        for src, dst in ((sim, autopilot), (autopilot, sim)):
            thread = threading.Thread(target=self._pump, args=(src, dst), daemon=True)
            self._threads.append(thread)
            thread.start()

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        parser = FrameParser()
        try:
            while data := src.recv(65536):
                now = time.monotonic()
                for _, raw in parser.feed(data, decode=False):
                    msgid = raw[7] | raw[8] << 8 | raw[9] << 16 if raw[0] == 0xFD else raw[5]
                    self.last[msgid] = now
                dst.sendall(data)
            dst.shutdown(socket.SHUT_WR)  # the peer closed: so does the relay
        except OSError:
            pass

    def close(self) -> None:
        self._listener.close()
        for s in self._socks:
            s.close()
        for thread in self._threads:
            thread.join(5.0)


def _flying(tmp_path, *, stall_timeout_s: float | None = None, relayed: bool = False):
    """Both processes up (``relayed``: the autopilot connected through a _Relay), the mission
    started and the vehicle in the air; returns (processes, ground station, the port the
    autopilot connected to, the relay or None)."""
    sim_port, gcs_port = free_port(), free_udp_port()
    procs = Processes(tmp_path)
    gs = relay = None
    try:
        procs.start_sim(sim_port, speed_factor=2.0, timeout_s=stall_timeout_s)
        gs = GroundStation(f"udpin:127.0.0.1:{gcs_port}", timeout_s=5.0)
        if relayed:
            relay = _Relay(sim_port)
            sim_port = relay.port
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
        if relay is not None:
            relay.close()
        raise
    return procs, gs, sim_port, relay


@pytest.mark.slow
def test_killing_the_simulator_is_reported_by_the_autopilot_by_name_within_2_s(tmp_path):
    procs, gs, sim_port, _ = _flying(tmp_path)
    try:
        os.kill(procs.procs["sim"].pid, signal.SIGKILL)
        said, elapsed = wait_exit(procs, "autopilot", EXIT_LIMIT_S)
        err = procs.stderr("autopilot")
        print(f"\nSIGKILL sim: autopilot said so at {said} s, exited at {elapsed} s: {err}")
        assert elapsed is not None, err
        assert said < REPORT_LIMIT_S, (said, err)
        assert procs.procs["autopilot"].returncode == 1
        assert f"simulator at 127.0.0.1:{sim_port} closed the connection" in err
        assert "Traceback" not in err
    finally:
        procs.stop_all()
        gs.close()


@pytest.mark.slow
def test_killing_the_autopilot_is_reported_by_the_simulator_by_name_within_2_s(tmp_path):
    procs, gs, _, _ = _flying(tmp_path)
    try:
        os.kill(procs.procs["autopilot"].pid, signal.SIGKILL)
        said, elapsed = wait_exit(procs, "sim", EXIT_LIMIT_S)
        err = procs.stderr("sim")
        print(f"\nSIGKILL autopilot: sim said so at {said} s, exited at {elapsed} s: {err}")
        assert elapsed is not None, err
        assert said < REPORT_LIMIT_S, (said, err)
        assert procs.procs["sim"].returncode == 1
        assert re.search(r"autopilot at 127\.0\.0\.1:\d+ closed the connection", err), err
        # as a real vehicle: the motors stop and it falls from its 5 m to the ground
        fell = re.search(r"motors cut: the vehicle fell ([0-9.]+) m in ([0-9.]+) s and hit", err)
        assert fell, err
        assert 3.0 < float(fell.group(1)) < 7.0 and 0.5 < float(fell.group(2)) < 2.0, err
        assert "Traceback" not in err
    finally:
        procs.stop_all()
        gs.close()


@pytest.mark.slow
def test_the_autopilot_tells_the_ground_station_before_it_exits(tmp_path):
    procs, gs, _, _ = _flying(tmp_path)
    try:
        os.kill(procs.procs["sim"].pid, signal.SIGKILL)
        texts, states = [], []
        deadline = time.monotonic() + EXIT_LIMIT_S
        while procs.procs["autopilot"].poll() is None and time.monotonic() < deadline:
            for rx in gs.link.recv(0.05):
                if rx.msg.get_type() == "STATUSTEXT":
                    texts.append((rx.msg.severity, rx.msg.text))
                elif rx.msg.get_type() == "HEARTBEAT":
                    states.append(rx.msg.system_status)
        for rx in gs.link.recv(0.2):  # what it sent just before exiting
            if rx.msg.get_type() == "STATUSTEXT":
                texts.append((rx.msg.severity, rx.msg.text))
            elif rx.msg.get_type() == "HEARTBEAT":
                states.append(rx.msg.system_status)
        critical = [t for sev, t in texts if sev == mavlink.MAV_SEVERITY_CRITICAL]
        assert any(t.startswith("autopilot stopping: simulator at 127.0.0.1:") for t in critical), (
            texts
        )
        assert states and states[-1] == mavlink.MAV_STATE_EMERGENCY, states
    finally:
        procs.stop_all()
        gs.close()


@pytest.mark.slow
@pytest.mark.parametrize("stalled", ["sim", "autopilot"])
def test_a_3_s_pause_of_either_process_is_survived(tmp_path, stalled):
    procs, gs, _, _ = _flying(tmp_path)  # the default timeouts
    try:
        stopped_at = time.monotonic()
        os.kill(procs.procs[stalled].pid, signal.SIGSTOP)
        heartbeats = []
        while time.monotonic() - stopped_at < 3.0:
            gs.watch_mission(len(MISSION.items), 0.05)
            if not heartbeats or gs.progress.last_heartbeat_wall != heartbeats[-1]:
                heartbeats.append(gs.progress.last_heartbeat_wall)
        os.kill(procs.procs[stalled].pid, signal.SIGCONT)
        texts = list(gs.progress.statustext)
        before = gs.progress.time_boot_ms
        deadline = time.monotonic() + 5.0
        while gs.progress.time_boot_ms < before + 1000:  # the vehicle's clock runs again
            assert time.monotonic() < deadline, "the flight did not resume"
            gs.watch_mission(len(MISSION.items), 0.1)
            texts += [t for t in gs.progress.statustext if t not in texts]
        procs.check_running()
        other = "autopilot" if stalled == "sim" else "sim"
        if stalled == "sim":  # the autopilot served the ground station throughout
            assert any(t.startswith("simulator silent 2.") for t in texts), texts
            assert any(t.startswith("simulator back after 3.") for t in texts), texts
            gaps = [b - a for a, b in itertools.pairwise(heartbeats)]
            assert len(heartbeats) >= 3 and max(gaps) < 1.5, heartbeats
        else:  # the simulator named the silent autopilot and kept waiting
            assert "silent for 2." in procs.stderr(other), procs.stderr(other)
        assert "Traceback" not in procs.output(other)
    finally:
        procs.stop_all()
        gs.close()


@pytest.mark.slow
@pytest.mark.parametrize("stalled", ["sim", "autopilot"])
def test_a_stalled_process_is_named_by_the_other_after_its_timeout(tmp_path, stalled):
    timeout_s = 0.5
    procs, gs, sim_port, relay = _flying(tmp_path, stall_timeout_s=timeout_s, relayed=True)
    other = "autopilot" if stalled == "sim" else "sim"
    # what the waiting side waits for: the simulator's state, the autopilot's actuators
    awaited = ODOMETRY if stalled == "sim" else HIL_ACTUATOR_CONTROLS
    try:
        stopped_at = time.monotonic()
        os.kill(procs.procs[stalled].pid, signal.SIGSTOP)
        said_at, exited_at = wait_exit_at(procs, other, timeout_s + EXIT_LIMIT_S)
        err = procs.stderr(other)
        last_at = relay.last[awaited]  # the stalled side is stopped: no later one comes
        print(
            f"\nSIGSTOP {stalled}: {other} had its last message {stopped_at - last_at:.3f} s "
            f"before the stop, said so {said_at and said_at - last_at} s after that message, "
            f"exited {exited_at and exited_at - stopped_at} s after the stop: {err}"
        )
        assert said_at is not None and exited_at is not None, err
        # named once its timeout has passed since the last message it had (the relay's note
        # is taken before it passed that message on, said_at after the words were written:
        # this holds however late either process ran), and soon after the stop
        assert said_at - last_at >= timeout_s, (said_at - last_at, err)
        assert said_at - stopped_at < timeout_s + REPORT_LIMIT_S, (said_at - stopped_at, err)
        assert procs.procs[other].returncode == 1
        if stalled == "sim":
            assert f"simulator at 127.0.0.1:{sim_port} sent no state" in err
        else:
            assert re.search(r"autopilot at 127\.0\.0\.1:\d+ sent no HIL_ACTUATOR_CONTROLS", err)
        assert "Traceback" not in err
    finally:
        procs.stop_all()
        gs.close()
        relay.close()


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
