"""Real-time factor of the F-16 lockstep SITL at 100 Hz: ``uautopilot sitl --vehicle f16``.

The simulator server (JSBSim's F-16, ``sim.server.F16Vehicle``) and the offboard autopilot
(``mavlink_bridge.runtime`` with the F-16 stack: navigator, U-state-space autopilot, the
ground-station endpoint and its telemetry) run as two processes over TCP in lockstep, a ground
station uploads missions/f16_edwards_box.plan, arms and starts it; the flight ends 0.5 s (wall)
after the last item. Printed per run: the simulated time over the simulator's stepping-loop
wall time (the whole lockstep run, including the few seconds flown with the trim held before
the ground station engages the autopilot), the wall time per step, and the flight's figures
(it must complete with every waypoint reached, or the run is not counted).

The issue's target is >= 30x real time. The in-process flight (bench/bench_f16.py (d)) is the
upper bound: 106-133x.

Measured on the 2-vCPU VM shared with other work (load average 1-2): 12.6x and 14.6x (793 and
684 us/step) with the two processes left to the scheduler; 17.1x, 16.9x and 15.4x (585-649
us/step) since ``fly_sitl`` runs both on one CPU (``sitl.lockstep_cpu``). The target is missed
by about 2x. A profile of the autopilot process (cProfile, 60 s) put 237 us a step in the socket
send of HIL_ACTUATOR_CONTROLS (the woken simulator runs in that time: lockstep is serial) and
72 us waiting in poll; the F-16's own parts are small (the state rebuild 6 us since it builds a
list, the sensor decode for nz 8 us, the autopilot ~30 us, JSBSim ~22 us in the simulator).

Run: .venv/bin/python bench/bench_f16_sitl.py [--runs 3]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from uautopilot.cli.mission_files import load_mission
from uautopilot.cli.sitl import fly_sitl

TARGET = 30.0
BOX = Path(__file__).resolve().parents[1] / "missions" / "f16_edwards_box.plan"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="flights (3)")
    args = parser.parse_args(argv)
    mission = load_mission(BOX)
    factors = []
    for k in range(args.runs):
        result = fly_sitl(mission, vehicle="f16", timeout_s=600)
        s = result.summary
        if not (s.completed and s.waypoints_reached == s.waypoints_total):
            print(f"run {k + 1}: the flight did not complete ({s.reason}); not counted")
            continue
        steps = len(result.sim_record["commands"])
        wall = float(result.sim_record["wall_time_s"])
        factors.append(s.real_time_factor)
        print(
            f"run {k + 1}: {steps * 0.01:.1f} s simulated in {wall:.2f} s wall: "
            f"{steps * 0.01 / wall:.1f}x real time, {wall / steps * 1e6:.0f} us/step "
            f"(waypoints {s.waypoints_reached}/{s.waypoints_total}, worst "
            f"{s.max_waypoint_distance_m:.0f} m, altitude error "
            f"{s.max_waypoint_altitude_error_m:.2f} m, alpha <= {s.max_alpha_deg:.1f} deg)"
        )
    if not factors:
        return 1
    med = statistics.median(factors)
    verdict = "meets" if med >= TARGET else "misses"
    print(f"F-16 lockstep SITL at 100 Hz: median {med:.1f}x real time ({verdict} >= {TARGET:.0f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
