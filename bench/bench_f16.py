"""Real-time factor of the in-process F-16 at 100 Hz (JSBSim's f16, navigation, autopilot).

Prints medians (over ``--runs`` repeats, after a warm-up) of simulated seconds per wall second,
and the CPU time per control step of each part (``time.process_time``, which a shared
machine's other processes do not inflate as much as wall time):

(a) JSBSim alone: ``FGFDMExec.run()`` with the trim commands (the floor);
(b) the plant: ``sim.f16.F16Sim.step`` (commands in, JSBSim, the SI/NED state out);
(c) the plant + the U-state-space autopilot on a fixed setpoint (a 60 deg-bank turn round
    and a climb, then straight and level: one flight continued from run to run);
(d) the whole in-process flight ``sim.f16_flight.fly_f16_mission`` of missions/
    f16_edwards_box.plan (navigation, autopilot, plant, recording, summary; the trim and the
    linearisation at the start are included): its real-time factor. The flight must complete
    with every waypoint reached, or the figure is not printed.

The issue's target, >= 30x real time, is for the MAVLink lockstep SITL at 100 Hz (the
simulator server and the offboard autopilot as two processes); the in-process loop is its
upper bound. Earlier figures for JSBSim's bare run(): docs/f16.md §11.

Run: .venv/bin/python bench/bench_f16.py [--runs 5]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from pathlib import Path

from sim.f16 import F16InitialCondition, F16Sim, linearise
from sim.f16_flight import fly_f16_mission
from uautopilot.cli.mission_files import load_mission
from uautopilot.vehicles.f16.autopilot import F16Autopilot, F16Setpoint

DT = 0.01  # 100 Hz control and physics
TARGET_SITL = 30.0  # the lockstep SITL target, x real time
BOX = Path(__file__).resolve().parents[1] / "missions" / "f16_edwards_box.plan"
STEPS = 3000  # 30 s of simulated flight per timed run of (a)-(c)


def _timed(fn, runs: int) -> tuple[float, float, float]:
    """(median wall s, fastest wall s, median CPU s) of ``fn()`` after one warm-up call."""
    fn()
    walls, cpus = [], []
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), min(walls), statistics.median(cpus)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="timed repeats per figure (5)")
    args = parser.parse_args(argv)
    mission = load_mission(BOX)
    ic = F16InitialCondition(mission.home, height_m=3048.0, airspeed_m_s=180.0)
    sim = F16Sim(ic)
    autopilot = F16Autopilot(linearise(ic), dt=DT)
    setpoint = F16Setpoint(180.0, -3400.0, math.pi)  # turn round and climb 350 m
    fdm = sim._fdm  # the bare JSBSim instance, for the floor
    state = [sim.initial_state()]
    trim = sim.trim_result.command

    def bare() -> None:
        run = fdm.run
        for _ in range(STEPS):
            run()

    def plant() -> None:
        x = state[0]
        for _ in range(STEPS):
            x = sim.step(x, trim, DT)
        state[0] = x

    looped = F16Sim(ic)
    loop_state = [looped.initial_state()]

    def closed_loop() -> None:  # one flight, continued run after run
        x = loop_state[0]
        for _ in range(STEPS):
            x = looped.step(x, autopilot.step(x, setpoint, DT), DT)
        loop_state[0] = x

    result = fly_f16_mission(mission)  # the flight must fly before it is timed
    summary = result.summary
    if not (summary.completed and summary.waypoints_reached == summary.waypoints_total):
        print(f"the box flight did not complete ({summary.reason}); no figures")
        return 1

    rows = []
    for label, fn, steps in (
        ("(a) JSBSim run() alone", bare, STEPS),
        ("(b) F16Sim.step (plant)", plant, STEPS),
        ("(c) plant + autopilot", closed_loop, STEPS),
    ):
        wall, best, cpu = _timed(fn, args.runs)
        rows.append((label, steps * DT / wall, steps * DT / best, cpu / steps * 1e6))
    flights = []
    for _ in range(args.runs):
        r = fly_f16_mission(mission)
        flights.append(r.summary)
    rtf = statistics.median(s.real_time_factor for s in flights)
    best = max(s.real_time_factor for s in flights)
    sim_t = flights[0].sim_time_s
    steps = round(sim_t / DT)
    wall_med = statistics.median(s.wall_time_s for s in flights)

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    print(f"F-16 in process, 100 Hz control and physics; load average {load:.2f} on "
          f"{os.cpu_count()} CPUs")  # fmt: skip
    print(f"{'':34s} {'x real time':>12s} {'fastest':>9s} {'CPU us/step':>12s}")
    for label, med, fast, cpu_us in rows:
        print(f"{label:34s} {med:12.0f} {fast:9.0f} {cpu_us:12.1f}")
    print(
        f"{'(d) box mission, fly_f16_mission':34s} {rtf:12.0f} {best:9.0f} "
        f"{wall_med / steps * 1e6:12.1f}  ({sim_t:.0f} s simulated, {steps} steps; wall us)"
    )
    print(
        f"issue target (MAVLink lockstep SITL, not measured here): >= {TARGET_SITL:.0f}x; "
        f"the in-process flight is {rtf / TARGET_SITL:.1f}x that"
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
