"""Benchmark of the MAVLink -> rerun dashboard (``mavlink_bridge.dashboard``).

The streams are built with the autopilot's own telemetry (``Telemetry`` on a
``VehicleSnapshot`` of a synthetic flight: a 20 m circle at 10 m, 5 m/s, motors moving), so the
messages, their fields and their schedule are what the vehicle sends.

(a) In-process: ``Dashboard.handle`` (+ the column flushes) on pre-decoded messages of a
    250 Hz telemetry stream (ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED,
    GLOBAL_POSITION_INT and ACTUATOR_OUTPUT_STATUS at 250 Hz, the rest at their defaults;
    ~1,270 messages per second of flight): messages/s, and the share of a core that 250 Hz
    telemetry costs.
(b) Live over UDP loopback: a child process sends that 250 Hz stream through a ``Link`` in
    real time for ``--live-s`` seconds; this process runs ``run_live`` (Link.recv, handle,
    flush every 0.2 s) into an .rrd. Reported: messages sent / logged (all of them, or the
    dashboard fell behind and UDP dropped some), messages/s, CPU time / wall time of the
    dashboard. Then the same stream flat out (no pacing): the logged rate is the most the
    live dashboard sustains.
(c) Replay of a 10-minute .tlog to .rrd: the default telemetry rates (``DEFAULT_RATES_HZ``,
    close to PX4's normal link, ~77 messages/s) and a PX4 "onboard"-like profile (ATTITUDE
    100 Hz, ATTITUDE_QUATERNION and GLOBAL_POSITION_INT 50 Hz, LOCAL_POSITION_NED 30 Hz,
    ACTUATOR_OUTPUT_STATUS 50 Hz, VFR_HUD 10 Hz: ~300 messages/s). Target: < 10 s each
    (TlogReader decoding, the dashboard and rerun writing the file, all included).

Shared 2-core machine: the medians over ``--runs`` repeats are shown with the fastest run.

Run: .venv/bin/python bench/bench_dashboard.py [--runs 3] [--live-s 5]
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from mavlink_bridge import dashboard as d
from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.telemetry import LandedState, MissionState, Telemetry, VehicleSnapshot
from mavlink_bridge.link import Link
from mavlink_bridge.tlog import TlogWriter
from uautopilot.cli.sitl import free_port
from uautopilot.frames import wrap_angle
from uautopilot.mission.model import HomePosition

HOME = HomePosition(47.397742, 8.545594, 488.0)
TICK_HZ = 250.0
T0_WALL_US = 1_700_000_000_000_000
M = mavlink
FAST_250 = {
    M.MAVLINK_MSG_ID_ATTITUDE: 250.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 250.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 250.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 250.0,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 250.0,
}
ONBOARD = {
    M.MAVLINK_MSG_ID_ATTITUDE: 100.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 50.0,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
}


def snapshot(t: float) -> VehicleSnapshot:
    """A circle of 20 m radius at 10 m, 5 m/s (yaw along the path, banked), motors moving."""
    w = 5.0 / 20.0
    a = w * t
    state = np.array(
        [
            20.0 * math.cos(a),
            20.0 * math.sin(a),
            -10.0,
            -5.0 * math.sin(a),
            5.0 * math.cos(a),
            0.0,
            0.13,
            0.01 * math.sin(3 * t),
            wrap_angle(a + math.pi / 2),
            0.0,
            0.0,
            w,
        ]
    )
    u = 45.0 + 5.0 * np.sin(t + np.arange(4))
    return VehicleSnapshot(
        sim_time_s=t,
        state=state,
        home=HOME,
        armed=True,
        mode=FlightMode.MISSION,
        landed_state=LandedState.IN_AIR,
        u_v2=u,
        mission_current=1 + int(t // 30) % 4,
        mission_total=6,
        mission_state=MissionState.ACTIVE,
    )


def telemetry_frames(seconds: float, rates: dict[int, float]):
    """(sim time s, frame bytes) of the vehicle's telemetry, ticked at 250 Hz."""
    tel = Telemetry(rates_hz=rates)
    mav = mavlink.MAVLink(None, 1, 1)
    for k in range(round(seconds * TICK_HZ)):
        t = k / TICK_HZ
        tel.update(snapshot(t))
        for msg in tel.tick(t, t):
            yield t, msg.pack(mav)


def write_tlog(path: Path, seconds: float, rates: dict[int, float]) -> int:
    n = 0
    with TlogWriter(path) as log:
        for t, raw in telemetry_frames(seconds, rates):
            log.write(raw, T0_WALL_US + round(t * 1e6))
            n += 1
    return n


def median_best(values: list[float]) -> tuple[float, float]:
    return statistics.median(values), max(values)


# --- (a) in-process --------------------------------------------------------------------------


def bench_handle(tmp: Path, runs: int, seconds: float) -> None:
    msgs = [decode_frame(raw) for _, raw in telemetry_frames(seconds, FAST_250)]
    rates = []
    for r in range(runs):
        rec = d.new_recording(recording_id=f"a{r}")
        rec.save(str(tmp / f"a{r}.rrd"))
        dash = d.Dashboard(rec)
        t0 = time.perf_counter()
        for k, msg in enumerate(msgs):
            dash.handle(msg, k * 1e-3)
        dash.finish()
        rec.flush()
        rates.append(len(msgs) / (time.perf_counter() - t0))
        rec.disconnect()
    med, best = median_best(rates)
    per_s = len(msgs) / seconds
    print(
        f"(a) Dashboard.handle, 250 Hz stream ({per_s:,.0f} msg per s of flight): "
        f"{med:,.0f} msg/s median, {best:,.0f} best -> 250 Hz telemetry uses "
        f"{100 * per_s / med:.0f} % of a core"
    )


# --- (b) live over UDP -----------------------------------------------------------------------

SENDER = r"""
import sys, time
sys.path.insert(0, {repo!r})
from bench.bench_dashboard import FAST_250, telemetry_frames
seconds, port, speed = float(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
import socket
frames = list(telemetry_frames(seconds, FAST_250))
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
print(len(frames), flush=True)
sys.stdin.readline()
start = time.perf_counter()
for t, raw in frames:
    delay = start + t / speed - time.perf_counter()
    if delay > 0:
        time.sleep(delay)
    s.sendto(raw, ("127.0.0.1", port))
print(time.perf_counter() - start, flush=True)
"""


def live_run(tmp: Path, seconds: float, speed: float, tag: str) -> dict:
    port = free_port(socket.SOCK_DGRAM)
    repo = str(Path(__file__).resolve().parents[1])
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            SENDER.format(repo=repo),
            str(seconds),
            str(port),
            str(speed),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    sent = int(child.stdout.readline())
    rec = d.new_recording(recording_id=tag)
    rec.save(str(tmp / f"{tag}.rrd"))
    with Link.open(f"udpin:127.0.0.1:{port}", system_id=255, component_id=25, name=tag) as link:
        done = []

        def should_stop() -> bool:
            return bool(done) and time.monotonic() > done[0]

        child.stdin.write("go\n")
        child.stdin.flush()
        cpu0, wall0 = time.process_time(), time.perf_counter()

        def wait_child() -> None:
            child.stdout.readline()
            done.append(time.monotonic() + 0.5)  # let the last datagrams in

        waiter = threading.Thread(target=wait_child)
        waiter.start()
        report = d.run_live(link, rec, should_stop=should_stop, duration_s=seconds * 3 + 30)
        wall = time.perf_counter() - wall0 - 0.5
        cpu = time.process_time() - cpu0
        waiter.join()
    child.wait()
    rec.flush()
    rec.disconnect()
    logged = sum(n for _, n in report.messages)
    return {"sent": sent, "logged": logged, "wall": wall, "cpu": cpu}


def bench_live(tmp: Path, runs: int, seconds: float) -> None:
    for speed in (1.0, 4.0, 16.0, 64.0):
        results = [live_run(tmp, seconds, speed, f"s{r}") for r in range(runs)]
        lost = [r["sent"] - r["logged"] for r in results]
        rates = [r["logged"] / r["wall"] for r in results]
        load = [r["cpu"] / r["wall"] for r in results]
        label = "real time" if speed == 1.0 else f"{speed:g}x real time"
        print(
            f"(b) live, 250 Hz stream over UDP at {label} ({results[0]['sent']:,} messages, "
            f"{results[0]['sent'] * speed / seconds:,.0f} msg/s sent): "
            f"{statistics.median(rates):,.0f} msg/s logged, not logged {lost}, dashboard CPU "
            f"{100 * statistics.median(load):.0f} % of a core"
        )


# --- (c) replay ---------------------------------------------------------------------------------


def bench_replay(tmp: Path, runs: int, minutes: float) -> None:
    for name, rates in (("default rates", {}), ("onboard profile", ONBOARD)):
        tlog = tmp / f"{name.split()[0]}.tlog"
        t0 = time.perf_counter()
        n = write_tlog(tlog, minutes * 60.0, rates)
        made = time.perf_counter() - t0
        times = []
        for r in range(runs):
            out = tmp / f"replay{r}.rrd"
            rec = d.new_recording(recording_id=f"r{r}")
            rec.save(str(out))
            t0 = time.perf_counter()
            report = d.replay_tlog(tlog, rec)
            rec.flush()
            times.append(time.perf_counter() - t0)
            rec.disconnect()
        med = statistics.median(times)
        size = os.path.getsize(tmp / "replay0.rrd") / 1e6
        print(
            f"(c) replay {minutes:g} min .tlog, {name}: {n:,} messages "
            f"({os.path.getsize(tlog) / 1e6:.1f} MB, made in {made:.0f} s) -> "
            f"{med:.2f} s median, {min(times):.2f} s best (target < 10 s), "
            f"{n / med:,.0f} msg/s, .rrd {size:.1f} MB, {len(report.entities)} entities"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="repeats per row (median is shown)")
    ap.add_argument("--live-s", type=float, default=5.0, help="seconds of live stream")
    ap.add_argument("--minutes", type=float, default=10.0, help="length of the replayed tlog")
    ap.add_argument("--only", choices=("a", "b", "c"), default=None, help="one row only")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        if args.only in (None, "a"):
            bench_handle(tmp, args.runs, 10.0)
        if args.only in (None, "b"):
            bench_live(tmp, args.runs, args.live_s)
        if args.only in (None, "c"):
            bench_replay(tmp, args.runs, args.minutes)


if __name__ == "__main__":
    main()
