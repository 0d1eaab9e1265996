"""MAVProxy 1.8.75, headless, against the simulator and the autopilot as processes.

MAVProxy is driven through its stdin, one command at a time, each sent only when the output
of the previous one has appeared (the commands are asynchronous: ``wp load`` returns before
the upload is done); that is the reliable way found here (``--cmd`` runs every command at
start-up, before the vehicle is even seen). It runs with its default modules, its state in
the test's tmp dir, no ``--out`` and no map or console. One setting differs from the default:
``param_ftp`` is off, because MAVProxy first tries to fetch the parameters with MAVLink FTP,
which our vehicle does not serve, and falls back to PARAM_REQUEST_LIST only after a 12 s
timeout (measured; the outcome is the same, only later).

Round trip: a QGC WPL 110 file already in the form ``wp save`` writes (``%f``: 6 decimals;
altitudes and params exact in float32, as they travel) is loaded, listed and saved back; the
saved file must equal the loaded one byte for byte.
"""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.support.sitl_processes import Processes, free_udp_port
from uautopilot.cli.sitl import free_port

pytestmark = pytest.mark.slow  # three processes and MAVProxy per test
MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
# every number as "%f" prints it, altitudes and params exact in float32
WPL = (
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0.000000\t0.000000\t0.000000\t0.000000\t47.397742\t8.545594\t488.000000\t1\n"
    "1\t0\t3\t22\t0.000000\t0.000000\t0.000000\tnan\t47.397742\t8.545594\t10.000000\t1\n"
    "2\t0\t2\t178\t1.000000\t3.000000\t-1.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1\n"
    "3\t0\t3\t16\t0.000000\t2.500000\t0.000000\t90.000000\t47.398102\t8.545594\t10.000000\t1\n"
    "4\t0\t3\t16\t1.500000\t0.000000\t0.000000\t180.000000\t47.398102\t8.545727\t12.500000\t1\n"
    "5\t0\t0\t16\t0.000000\t0.000000\t0.000000\tnan\t47.397742\t8.545727\t500.250000\t1\n"
    "6\t0\t3\t19\t4.000000\t0.000000\t0.000000\t0.000000\t47.397742\t8.545594\t12.500000\t1\n"
    "7\t0\t3\t21\t0.000000\t0.000000\t0.000000\tnan\t47.397742\t8.545594\t0.000000\t1\n"
)
N_WP = WPL.count("\n") - 1


class MavProxy:
    """mavproxy.py as a child process: ``send`` a command line, ``expect`` a regex in the
    output after the last match (bounded wait). ``close`` ends it (exit, then terminate)."""

    def __init__(self, master: str, state_dir: Path, log: Path):
        argv = [sys.executable, str(MAVPROXY), f"--master={master}"]
        argv += [f"--state-basedir={state_dir}", "--cmd=set param_ftp false"]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            argv,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=state_dir,
        )
        self.lines: list[str] = []
        self._q: queue.Queue[str | None] = queue.Queue()
        self._log = open(log, "w")  # closed in close()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self._seen = 0

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._log.write(line)
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float) -> re.Match:
        """The first match of ``pattern`` in a line not yet matched against (waits)."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while True:
            while self._seen < len(self.lines):
                line = self.lines[self._seen]
                self._seen += 1
                m = rx.search(line)
                if m:
                    return m
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                tail = "\n".join(self.lines[-30:])
                raise AssertionError(
                    f"MAVProxy did not print {pattern!r} in {timeout_s} s:\n{tail}"
                )
            try:
                line = self._q.get(timeout=remaining)
            except queue.Empty:
                continue
            if line is None:
                self._q.put(None)
                tail = "\n".join(self.lines[-30:])
                raise AssertionError(f"MAVProxy exited before printing {pattern!r}:\n{tail}")
            self.lines.append(line)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.send("exit")
                self.proc.stdin.close()  # its input thread waits for a line or EOF
                self.proc.wait(5.0)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.terminate()
                try:
                    self.proc.wait(5.0)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait(5.0)
        self._reader.join(5.0)
        self._log.close()


@pytest.fixture
def mavproxy(tmp_path):
    """Simulator + autopilot processes and MAVProxy connected to the autopilot's stream,
    with the parameter list received."""
    sim_port, gcs_port = free_port(), free_udp_port()
    state = tmp_path / "mavproxy"
    state.mkdir()
    with Processes(tmp_path) as procs:
        procs.start_sim(sim_port, speed_factor=1.0)
        procs.start_autopilot(sim_port, gcs_port)
        mp = MavProxy(f"udpin:127.0.0.1:{gcs_port}", state, tmp_path / "mavproxy.log")
        try:
            mp.expect(r"Detected vehicle 1:1", 30.0)
            n = mp.expect(r"Received (\d+) parameters", 20.0)
            mp.n_params = int(n.group(1))
            mp.state_dir = state
            yield mp
            procs.check_running()
        finally:
            mp.close()


def test_wp_load_list_save_round_trip_is_byte_equal(mavproxy, tmp_path):
    mp = mavproxy
    source, saved = tmp_path / "mission.waypoints", tmp_path / "saved.waypoints"
    source.write_text(WPL)
    mp.send(f"wp load {source}")
    mp.expect(rf"Loaded {N_WP} waypoints from {re.escape(str(source))}", 10.0)
    mp.expect(rf"Sent all {N_WP} waypoints", 10.0)
    mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 10.0)

    mp.send("wp list")
    mp.expect(rf"Requesting {N_WP} waypoints", 10.0)
    listed = mp.expect(rf"Saved {N_WP} waypoints to (\S+)", 10.0)
    # wp list prints one line per item: "command frame lat lon alt p1=.. p2=.. ..."
    item = re.compile(r"(\d+) (\d+) \S+ \S+ \S+ p1=\S+ p2=\S+ p3=\S+ p4=\S+ cur=")
    commands = [int(m.group(1)) for m in map(item.search, mp.lines) if m]
    assert commands == [16, 22, 178, 16, 16, 16, 19, 21]

    mp.send(f"wp save {saved}")
    mp.expect(rf"Saved {N_WP} waypoints to {re.escape(str(saved))}", 10.0)
    assert saved.read_text() == WPL
    # the file wp list saved in MAVProxy's state dir is the same download
    assert Path(mp.state_dir, listed.group(1)).read_text() == WPL


def test_param_set_is_read_back_and_an_out_of_range_set_is_refused(mavproxy):
    mp = mavproxy
    assert mp.n_params >= 30
    mp.send("param show MIS_TAKEOFF_ALT")
    mp.expect(r"MIS_TAKEOFF_ALT\s+2\.5\b", 5.0)

    mp.send("param set MIS_TAKEOFF_ALT 7")
    # MAVProxy updates its copy from the vehicle's PARAM_VALUE: ask until it shows the value
    deadline = time.monotonic() + 5.0
    while True:
        mp.send("param show MIS_TAKEOFF_ALT")
        value = float(mp.expect(r"MIS_TAKEOFF_ALT\s+(\S+)", 5.0).group(1))
        if value == 7.0 or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert value == 7.0
    mp.send("param fetch MIS_TAKEOFF_ALT")  # a fresh PARAM_REQUEST_READ
    mp.expect(r"MIS_TAKEOFF_ALT = 7\.0+\b", 5.0)

    mp.send("param set MIS_TAKEOFF_ALT 1000")  # the range is 0.5 .. 100 m
    mp.expect(r"AP: MIS_TAKEOFF_ALT: 1000 out of range \[0\.5, 100\] m; unchanged", 5.0)
    # MAVProxy tries 3 times, 1 s apart, then gives up on the vehicle's unchanged value
    mp.expect(r"Failed to set MIS_TAKEOFF_ALT to 1000 \(invalid returned value 7\.0\)", 10.0)
    mp.send("param fetch MIS_TAKEOFF_ALT")
    mp.expect(r"MIS_TAKEOFF_ALT = 7\.0+\b", 5.0)
    mp.send("param show MIS_TAKEOFF_ALT")
    mp.expect(r"MIS_TAKEOFF_ALT\s+7\.0\b", 5.0)
