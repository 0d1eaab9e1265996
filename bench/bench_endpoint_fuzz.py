"""Fuzz benchmark: 1,000,000 frames at the ground-station endpoint of a running autopilot.

The simulator and the autopilot run as processes (``uautopilot sim`` at real time,
``uautopilot run`` with the default authority: ground-station ids 245..255, udpout to our
socket), as a user runs them. This script is the ground station: its socket gets the vehicle's
stream, and it sends, in batches of 200 frames, 8 to a datagram, paced so that the autopilot
keeps up (a batch every 2 ms of wall time at most):

- from its own address (the address the vehicle obeys): garbage, damaged frames, frames of
  types the endpoint does not handle, frames addressed elsewhere, and well-formed requests with
  invalid content (NaN / out-of-range commands, bad parameter sets, bad setpoints, missing
  mission items), half of them with the ground station's system id 255, half with random ids
  (refused by the authority);
- from a second local port (a stranger): the same mix, all refused by address.

It sends a GCS heartbeat every 0.5 s throughout. Measured, printed at the end: crashes (the
autopilot must still run, nothing on its stderr), state changes (read back over MAVLink: the
armed flag and mode of its heartbeat, the mission count, every parameter's value: all must be
unchanged), the longest gap between the vehicle's heartbeats at the ground station (target
<= 1.2 s), the most STATUSTEXT received in any one second (target <= 10), the refusal
summaries, and the growth of the autopilot's RSS from the first 50,000 frames to the end
(target <= 5 MB).

Run: .venv/bin/python bench/bench_endpoint_fuzz.py [--frames 1000000] [--seed 1]
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import random
import socket
import subprocess
import sys
import tempfile
import time
from collections import deque
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mavlink_bridge.framing import FrameParser, mavlink  # noqa: E402
from mavlink_bridge.gcs.parameters import ParameterTable, default_specs  # noqa: E402
from tests.mavlink_bridge.gcs.test_endpoint_fuzz import Fuzzer  # noqa: E402
from uautopilot.cli.sitl import free_port  # noqa: E402

BATCH = 200  # frames per batch (then wait until the runtime has read them)
PER_DATAGRAM = 8  # frames packed into one datagram
GCS_IDS = (255, 190)


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid``."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


class Receiver:
    """The ground station's socket: the vehicle's heartbeats and STATUSTEXT, timed."""

    def __init__(self, sock: socket.socket):
        self.sock = sock
        self.parser = FrameParser()
        self.heartbeats: list[float] = []
        self.statustext: deque[float] = deque()
        self.max_statustext_per_s = 0
        self.statustext_total = 0
        self.refusal_reports = 0
        self.last_heartbeat = None
        self.params: dict[str, float] = {}
        self.mission_count: int | None = None

    def drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return
            now = time.monotonic()
            for msg, _ in self.parser.parse_datagram(data):
                kind = msg.get_type()
                if kind == "HEARTBEAT" and msg.get_srcSystem() == 1:
                    self.heartbeats.append(now)
                    self.last_heartbeat = (msg.base_mode & 0x80, msg.custom_mode)
                elif kind == "PARAM_VALUE":
                    self.params[msg.param_id] = msg.param_value
                elif kind == "MISSION_COUNT":
                    self.mission_count = msg.count
                elif kind == "STATUSTEXT" and (msg.id == 0 or msg.chunk_seq == 0):
                    self.statustext_total += 1
                    self.refusal_reports += msg.text.startswith("refused ")
                    self.statustext.append(now)
                    while now - self.statustext[0] >= 1.0:
                        self.statustext.popleft()
                    self.max_statustext_per_s = max(self.max_statustext_per_s, len(self.statustext))

    @property
    def longest_gap_s(self) -> float:
        h = self.heartbeats
        return max((b - a for a, b in itertools.pairwise(h)), default=math.inf)


def frames_for(fuzz: Fuzzer, rng: random.Random, handled_targeted, unhandled) -> bytes:
    k = rng.random()
    ids = GCS_IDS if rng.random() < 0.5 else None
    if k < 0.15:
        return fuzz.random_bytes()
    if k < 0.25:
        return fuzz.truncated()
    if k < 0.40:
        return fuzz.pack(fuzz.unhandled_type(unhandled), ids)
    if k < 0.50:
        return fuzz.pack(fuzz.wrong_target(handled_targeted), ids)
    if k < 0.75:
        msg, _ = fuzz.invalid_command(ids or fuzz_ids(rng))
    elif k < 0.85:
        msg, _ = fuzz.invalid_param_set()
    elif k < 0.95:
        msg = fuzz.invalid_setpoint()
    else:
        msg, _ = fuzz.invalid_mission_request(ids or fuzz_ids(rng))
    return fuzz.pack(msg, ids)


def fuzz_ids(rng: random.Random) -> tuple[int, int]:
    return rng.randint(2, 250), rng.randint(0, 250)


class Vehicle:
    """What the ground station reads back: heartbeat state, mission count, parameters."""

    def __init__(self, gcs: socket.socket, to: tuple[str, int], receiver: Receiver):
        self.gcs, self.to, self.rx = gcs, to, receiver
        self.mav = mavlink.MAVLink(None, *GCS_IDS)

    def _send(self, msg) -> None:
        self.gcs.sendto(msg.pack(self.mav), self.to)

    def state(self) -> dict:
        rx = self.rx
        rx.params.clear()
        rx.mission_count = None
        n_params = len(default_specs())
        deadline = time.monotonic() + 20.0
        while (len(rx.params) < n_params or rx.mission_count is None) and (
            time.monotonic() < deadline
        ):
            self._send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
            if len(rx.params) < n_params:
                self._send(mavlink.MAVLink_param_request_list_message(1, 1))
            if rx.mission_count is None:
                self._send(mavlink.MAVLink_mission_request_list_message(1, 1, 0))
            t = time.monotonic()
            while time.monotonic() - t < 0.5:
                rx.drain()
                time.sleep(0.01)
        return {
            "heartbeat (armed, mode)": rx.last_heartbeat,
            "mission count": rx.mission_count,
            "parameters": dict(sorted(rx.params.items())),
        }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=1_000_000)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    rng = random.Random(args.seed)

    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    gcs.setblocking(False)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.1", 0))
    stranger.setblocking(False)
    sim_port = free_port()
    logs = Path(tempfile.mkdtemp(prefix="fuzz_"))
    py = [sys.executable, "-m", "uautopilot"]
    sim = subprocess.Popen(
        [*py, "sim", f"--port={sim_port}", "--speed-factor=1"],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=open(logs / "sim.err", "w"),
    )
    ap_err = logs / "autopilot.err"
    ap = subprocess.Popen(
        [
            *py,
            "run",
            f"--sim=tcp:127.0.0.1:{sim_port}",
            f"--gcs=udpout:127.0.0.1:{gcs.getsockname()[1]}",
        ],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=open(ap_err, "w"),
    )
    receiver = Receiver(gcs)
    try:
        vehicle_addr = None
        deadline = time.monotonic() + 30.0
        while vehicle_addr is None:  # the autopilot's port: where its heartbeats come from
            if ap.poll() is not None or time.monotonic() > deadline:
                print(f"the autopilot did not start: {ap_err.read_text()}", file=sys.stderr)
                return 1
            try:
                data, addr = gcs.recvfrom(65535)
            except BlockingIOError:
                time.sleep(0.01)
                continue
            if any(m.get_type() == "HEARTBEAT" for m, _ in receiver.parser.parse_datagram(data)):
                vehicle_addr = addr
        vehicle = Vehicle(gcs, vehicle_addr, receiver)
        before = vehicle.state()
        table = ParameterTable()
        handled = {"COMMAND_LONG", "COMMAND_INT", "MISSION_COUNT", "MISSION_ITEM_INT",
                   "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST",
                   "MISSION_ACK", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ITEM",
                   "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "HEARTBEAT",
                   "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
                   "REQUEST_DATA_STREAM", "SETUP_SIGNING"}  # fmt: skip
        classes = list(mavlink.mavlink_map.values())
        unhandled = [c for c in classes if c.msgname not in handled]
        handled_targeted = [
            c for c in classes if c.msgname in handled and "target_system" in c.fieldnames
        ]
        fuzz = Fuzzer(rng, table, before["mission count"] or 0)
        gcs_mav = mavlink.MAVLink(None, *GCS_IDS)
        receiver.heartbeats.clear()
        sent = 0
        rss_warm = None
        last_hb = -math.inf
        t0 = time.monotonic()
        cpu0 = cpu_s(ap.pid)
        while sent < args.frames and ap.poll() is None:
            batch_start = time.monotonic()
            if batch_start - last_hb >= 0.5:
                hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(gcs_mav)
                gcs.sendto(hb, vehicle_addr)
                last_hb = batch_start
            n = min(BATCH, args.frames - sent)
            frames = []
            for k in range(n):
                frames.append(frames_for(fuzz, rng, handled_targeted, unhandled))
                if k % 16 == 0:
                    receiver.drain()  # arrival times within ~5 ms: generating a batch is slow
            for i in range(0, n, PER_DATAGRAM):
                data = b"".join(frames[i : i + PER_DATAGRAM])
                sock = stranger if rng.random() < 0.2 else gcs
                try:
                    sock.sendto(data, vehicle_addr)
                except BlockingIOError:
                    pass  # a full socket buffer loses it, as the wire would
            sent += n
            receiver.drain()
            while time.monotonic() - batch_start < 0.002:
                time.sleep(0.0005)
            if rss_warm is None and sent >= 50_000:
                rss_warm = rss_kb(ap.pid)
            if sent % 100_000 < BATCH:
                rate = sent / (time.monotonic() - t0)
                print(f"{sent:>9,} frames, {rate:,.0f}/s", flush=True)
        wall = time.monotonic() - t0
        alive = ap.poll() is None
        cpu = cpu_s(ap.pid) - cpu0 if alive else math.nan
        rss_end = rss_kb(ap.pid) if alive else 0
        gap = receiver.longest_gap_s
        after = vehicle.state() if alive else {}
    finally:
        for proc in (ap, sim):
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
        gcs.close()
        stranger.close()
    stderr = ap_err.read_text()
    changed = sorted(k for k in before if before.get(k) != after.get(k))
    growth_mb = (rss_end - (rss_warm or rss_end)) / 1024
    print(f"frames: {sent:,} in {wall:.1f} s ({sent / wall:,.0f}/s)")
    print(f"crashes: {0 if alive else 1} (autopilot alive to the end: {alive})")
    print(f"autopilot CPU: {cpu:.1f} s in {wall:.1f} s wall ({100 * cpu / wall:.0f} % of a core)")
    print(f"autopilot stderr: {stderr.strip()[-300:] or '(empty)'}")
    hb = before["heartbeat (armed, mode)"]
    print(
        f"state changes: {len(changed)} {changed} (read back: {len(before['parameters'])} "
        f"parameters, mission count {before['mission count']}, heartbeat {hb})"
    )
    print(f"longest heartbeat gap at the ground station: {gap:.2f} s (<= 1.2)")
    print(
        f"STATUSTEXT: {receiver.statustext_total} received, at most "
        f"{receiver.max_statustext_per_s} in one second (<= 10), "
        f"{receiver.refusal_reports} refusal summaries"
    )
    print(f"autopilot RSS: {rss_warm} kB after 50,000 frames, {rss_end} kB at the end: "
          f"growth {growth_mb:.1f} MB (<= 5)")  # fmt: skip
    ok = (
        alive
        and not stderr.strip()
        and not changed
        and gap <= 1.2
        and receiver.max_statustext_per_s <= 10
        and growth_mb <= 5.0
    )
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
