"""Benchmark of a lockstep SITL flight: the simulator and the autopilot as two processes.

Runs ``uautopilot.cli.sitl.fly_sitl`` on the 20 m box mission ``--runs`` times (>= 3): the
simulator server (``sim.server``) and the autopilot runtime (``mavlink_bridge.runtime``) as two
processes over MAVLink lockstep on 127.0.0.1 TCP, 250 Hz control with 1 kHz physics, plus the
ground station that uploads the mission, arms and watches it (UDP). For each run it reads the
simulator's own figure of its stepping loop (the line ``simulated S s (K steps) in W s wall``
it prints at the end: from the autopilot's connection to the end of the flight) and times the
whole ``fly_sitl`` call (process start-up, imports, mission upload included).

Prints the median over the runs of the lockstep loop's real-time factor (sim time / wall time)
and control steps/s, with the issue's target (>= 20x real time, i.e. 5,000 steps/s at 250 Hz)
and the ratio measured / target; the whole command's factor (flight sim time / wall time of the
call); and, for comparison, the in-process ``sim.flight.fly_mission`` flight of the same
mission (same guidance, controller and plant, no sockets). Every SITL flight must complete and
give the in-process flight's summary numbers (cross-track, tilt, motor range, items reached;
``sim_time_s`` and ``flight_time_s`` count the steps before the ground station's arm command
and after the landing, which depend on wall time, so they are shown but not compared), so a
fast wrong flight cannot show up as a win.

The machine is shared: run it when it is quiet, and compare figures of the same session.

By default the two processes run on one CPU, as ``uautopilot sitl`` runs them
(``uautopilot.cli.sitl.lockstep_cpu``); ``--spread`` leaves their placement to the OS.

It also measures, in the same run, the transport floor: two processes placed as the SITL
places them, exchanging exactly one step's bytes (the simulator's state frames, the
autopilot's actuator frame) over TCP loopback and doing nothing else; with the in-process
step's compute it bounds what lockstep can reach (1 / (1/floor + 1/in-process)).

Run: .venv/bin/python bench/bench_sitl.py [--runs 3] [--spread]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import statistics
import tempfile
import time
from pathlib import Path

from mavlink_bridge.gcs_client import VehicleError
from sim.flight import fly_mission
from uautopilot.cli.mission_files import load_mission
from uautopilot.cli.sitl import fly_sitl, lockstep_cpu

BOX_MISSION = Path(__file__).resolve().parents[1] / "missions" / "box_20m.plan"
DT = 0.004  # 250 Hz control, the SITL default
TARGET_FACTOR = 20.0  # real-time factor of the lockstep flight (issue 4)
TARGET_STEPS = TARGET_FACTOR / DT  # 5,000 control steps/s
#: summary fields that depend on wall time in SITL (steps before arming and after landing)
WALL_DEPENDENT = ("sim_time_s", "flight_time_s")
_SIM_LINE = re.compile(
    r"simulated (?P<sim>[0-9.]+) s \((?P<steps>\d+) steps\) in (?P<wall>[0-9.]+) s wall"
)


@dataclasses.dataclass(frozen=True)
class SitlRun:
    loop_steps: int  # lockstep steps the simulator ran
    loop_wall_s: float  # wall time of its stepping loop
    call_wall_s: float  # wall time of the whole fly_sitl call
    flight_sim_s: float  # the summary's sim_time_s

    @property
    def loop_factor(self) -> float:
        return self.loop_steps * DT / self.loop_wall_s

    @property
    def loop_rate(self) -> float:
        return self.loop_steps / self.loop_wall_s

    @property
    def call_factor(self) -> float:
        return self.flight_sim_s / self.call_wall_s


def compared(summary) -> dict:
    """The summary numbers a SITL flight must share with the in-process flight."""
    return {k: v for k, v in dataclasses.asdict(summary).items() if k not in WALL_DEPENDENT}


def sitl_run(mission, reference: dict, one_cpu: bool = True) -> SitlRun:
    with tempfile.TemporaryFile("w+") as log:
        t0 = time.perf_counter()
        try:
            result = fly_sitl(mission, log=log, one_cpu=one_cpu)
        except VehicleError as exc:
            log.seek(0)
            text = log.read()
            raise SystemExit(f"the SITL flight failed: {exc}; the processes said:\n{text}") from exc
        wall = time.perf_counter() - t0
        log.seek(0)
        text = log.read()
    got = compared(result.summary)
    if got != reference:
        diff = {k: (got[k], reference[k]) for k in got if got[k] != reference[k]}
        raise SystemExit(f"the SITL flight differs from the in-process one (sitl, fly): {diff}")
    found = _SIM_LINE.search(text)
    if found is None:
        raise SystemExit(f"the simulator printed no 'simulated ... wall' line:\n{text}")
    return SitlRun(
        loop_steps=int(found["steps"]),
        loop_wall_s=float(found["wall"]),
        call_wall_s=wall,
        flight_sim_s=result.summary.sim_time_s,
    )


def fly_factor(mission, runs: int) -> tuple[float, dict]:
    """Median real-time factor of the in-process flight, and its compared summary."""
    factors = []
    summary = None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = fly_mission(mission)
        wall = time.perf_counter() - t0
        if not result.summary.completed:
            raise SystemExit(f"the in-process box flight did not complete: {result.summary}")
        factors.append(result.summary.sim_time_s / wall)
        summary = result.summary
    return statistics.median(factors), compared(summary)


def step_bytes() -> tuple[bytes, bytes]:
    """One lockstep step's bytes as the SITL sends them: the simulator's state frames of a
    step without GPS (HIL_SENSOR, HIL_STATE_QUATERNION, ODOMETRY) and the autopilot's
    HIL_ACTUATOR_CONTROLS."""
    from mavlink_bridge.framing import mavlink
    from mavlink_bridge.hil.quadrotor import encode_actuators
    from sim.server import QuadrotorVehicle

    vehicle = QuadrotorVehicle()
    x = vehicle.initial_state()
    x[2] = -5.0
    sim_mav = mavlink.MAVLink(None, 1, 200)
    state = b"".join(m.pack(sim_mav) for m in vehicle.state_messages(4000, x, x, DT, False))
    ap_mav = mavlink.MAVLink(None, 1, 1)
    actuators = encode_actuators([40.9] * 4, 4000, True).pack(ap_mav)
    return state, actuators


def _recv_exactly(sock, n: int) -> None:
    got = 0
    while got < n:
        chunk = sock.recv(n - got)
        if not chunk:
            raise ConnectionError("the other side closed")
        got += len(chunk)


def _floor_peer(port: int, cpu, n_state: int, actuators: bytes, steps: int) -> None:
    import socket

    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    sock = socket.create_connection(("127.0.0.1", port))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    for _ in range(steps):
        _recv_exactly(sock, n_state)
        sock.sendall(actuators)
    sock.close()


def transport_floor(steps: int = 20_000, one_cpu: bool = True) -> float:
    """Round trips/s of two processes placed as the SITL places them, exchanging exactly one
    step's bytes over TCP loopback with no other work: the most lockstep can do."""
    import multiprocessing
    import socket

    state, actuators = step_bytes()
    cpu = lockstep_cpu() if one_cpu else None
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    port = listener.getsockname()[1]
    ctx = multiprocessing.get_context("fork")
    peer = ctx.Process(target=_floor_peer, args=(port, cpu, len(state), actuators, steps))
    peer.start()
    if cpu is not None:
        old = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {cpu})
    try:
        conn, _ = listener.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        t0 = time.perf_counter()
        for _ in range(steps):
            conn.sendall(state)
            _recv_exactly(conn, len(actuators))
        wall = time.perf_counter() - t0
        conn.close()
    finally:
        if cpu is not None:
            os.sched_setaffinity(0, old)
        listener.close()
        peer.join(10)
    return steps / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="SITL flights (>= 3)")
    parser.add_argument(
        "--spread",
        action="store_true",
        help="let the OS place the two processes (default: both on one CPU, as uautopilot sitl)",
    )
    args = parser.parse_args()
    if args.runs < 3:
        parser.error("--runs must be >= 3 (the median of at least three flights)")
    mission = load_mission(BOX_MISSION)
    state, actuators = step_bytes()
    floors = [transport_floor(one_cpu=not args.spread) for _ in range(3)]
    floor = statistics.median(floors)
    print(
        f"  transport floor: {floor:,.0f} round trips/s ({len(state)} bytes one way, "
        f"{len(actuators)} back; median of {len(floors)})",
        flush=True,
    )
    fly_rtf, reference = fly_factor(mission, 3)
    runs = []
    for i in range(args.runs):
        run = sitl_run(mission, reference, one_cpu=not args.spread)
        runs.append(run)
        print(
            f"  run {i + 1}: lockstep loop {run.loop_steps} steps in {run.loop_wall_s:.2f} s "
            f"({run.loop_factor:.1f}x, {run.loop_rate:,.0f} steps/s); whole call "
            f"{run.call_wall_s:.2f} s ({run.call_factor:.1f}x)",
            flush=True,
        )
    factor = statistics.median(r.loop_factor for r in runs)
    rate = statistics.median(r.loop_rate for r in runs)
    call = statistics.median(r.call_factor for r in runs)
    where = "placed by the OS" if args.spread else "both on one CPU"
    print(
        f"medians over {args.runs} SITL flights of {BOX_MISSION.name} (250 Hz control; "
        f"the two processes {where}):"
    )
    print(
        f"  lockstep SITL (2 processes): {factor:6.1f}x real time, {rate:7,.0f} steps/s; "
        f"target {TARGET_FACTOR:.0f}x ({TARGET_STEPS:,.0f} steps/s): "
        f"ratio {factor / TARGET_FACTOR:.2f}"
    )
    print(f"  whole `fly_sitl` call:       {call:6.1f}x real time (start-up, upload included)")
    print(
        f"  in-process fly_mission:      {fly_rtf:6.1f}x real time "
        f"({fly_rtf / DT:,.0f} steps/s; SITL / in-process {factor / fly_rtf:.2f})"
    )
    inproc = fly_rtf / DT
    bound = 1.0 / (1.0 / floor + 1.0 / inproc)  # the transport's time plus the work's
    print(
        f"  transport floor:             {floor * DT:6.1f}x real time ({floor:7,.0f} steps/s; "
        f"SITL / floor {rate / floor:.2f})"
    )
    print(
        f"  floor + in-process work:     {bound * DT:6.1f}x real time ({bound:7,.0f} steps/s; "
        f"SITL / that bound {rate / bound:.2f})"
    )


if __name__ == "__main__":
    main()
