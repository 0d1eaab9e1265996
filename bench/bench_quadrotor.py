"""Benchmark of the in-process quadrotor loop against the issue's speed targets.

Prints medians (over ``--runs`` repeats, each timing many periods with time.perf_counter) of:

(a) one vehicle, sim + cascade controller, 250 Hz control with 1 kHz physics (4 RK4 substeps),
    on a hover setpoint and on a moving one (a 5 m circle at 2 m/s with feed-forward velocity
    and acceleration; the setpoints are built before timing): control steps/s;
(b) the same loop with the navigator: whole ``fly_mission`` flights of the 20 m box mission
    (navigator, controller, plant, recording and the summary): control steps/s and the
    real-time factor (simulated time / wall time);
(c) N = 1,000 and 10,000 vehicles: plant alone and plant + ``step_batch`` controller, with 4
    substeps (1 kHz physics) and with 1 (the plant's cost per substep): vehicle-steps/s.

Each figure is shown with its target and the ratio measured / target: >= 20,000 steps/s for
(a) (the single-vehicle target; also applied to (b), which does more), >= 2,000,000
vehicle-steps/s for (c); and, for (a) and (b), the ratio to RotorPy's ~600 steps/s (a reference
figure for a Python quadrotor simulation with its controller on this kind of machine, not
measured here). Before timing, the batch controller is checked against single-vehicle steps
and the box flight must complete, so a fast wrong answer cannot show up as a win.

Run: .venv/bin/python bench/bench_quadrotor.py [--runs 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.flight import fly_mission
from sim.quadrotor import QuadrotorSim
from uautopilot.cli.mission_files import load_mission
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

DT = 0.004  # 250 Hz control
SUBSTEPS = 4  # 1 kHz physics
SINGLE_TARGET = 20_000.0  # in-process control steps/s, sim + controller, one vehicle
BATCH_TARGET = 2_000_000.0  # vehicle-steps/s, sim + controller, N = 10,000
ROTORPY_STEPS_PER_S = 600.0  # reference figure, not measured here
BOX_MISSION = Path(__file__).resolve().parents[1] / "missions" / "box_20m.plan"


@dataclass(frozen=True)
class Row:
    label: str
    rate: float  # median steps/s or vehicle-steps/s
    best: float  # the fastest run's
    unit: str
    target: float | None
    rotorpy: bool = False  # show the ratio to RotorPy's figure
    note: str = ""


def timed(fn: Callable[[], object], runs: int) -> tuple[float, float]:
    """(median, fastest) wall time of ``fn()`` over ``runs`` repeats, after one warm-up call.

    The runs are short (a fraction of a second), so the median shrugs off the bursts of a
    shared machine; the fastest run shows what the code does when it has a core to itself.
    """
    fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def circle_setpoints(steps: int) -> list[PositionSetpointNed]:
    """A 5 m circle at 2 m/s, 5 m up, facing north: position, velocity and acceleration."""
    radius, speed = 5.0, 2.0
    omega = speed / radius
    out = []
    for k in range(steps):
        a = omega * k * DT
        c, s = math.cos(a), math.sin(a)
        out.append(
            PositionSetpointNed(
                [radius * c, radius * s, -5.0],
                [-speed * s, speed * c, 0.0],
                [-speed * omega * c, -speed * omega * s, 0.0],
                yaw_rad=0.0,
            )
        )
    return out


def single_vehicle(setpoints: list[PositionSetpointNed], runs: int) -> tuple[float, float]:
    """Control steps/s of plant + controller, one vehicle, one period per setpoint."""
    x0 = np.zeros(12)
    x0[:3] = setpoints[0].position_ned

    def fly() -> None:
        ctrl = QuadrotorCascade(THESIS_QUADROTOR, CascadeGains(dt=DT))
        plant = QuadrotorSim(THESIS_QUADROTOR, substeps=SUBSTEPS)
        x = x0
        for sp in setpoints:
            u = ctrl.step(x, sp, DT)
            x = plant.step(x, u, DT)
        if not np.all(np.isfinite(x)) or np.linalg.norm(x[:3] - setpoints[-1].position_ned) > 0.5:
            raise SystemExit("single-vehicle benchmark flight did not track its setpoint")

    median, fastest = timed(fly, runs)
    return len(setpoints) / median, len(setpoints) / fastest


def box_flight(runs: int) -> tuple[float, float, float]:
    """(median control steps/s, fastest, median real-time factor) of box-mission flights."""
    mission = load_mission(BOX_MISSION)
    steps, sim_time = [], []

    def fly() -> None:
        result = fly_mission(mission)
        if not result.summary.completed:
            raise SystemExit(f"box flight did not complete: {result.summary.reason}")
        steps.append(len(result.t))
        sim_time.append(result.summary.sim_time_s)

    median, fastest = timed(fly, runs)
    return steps[-1] / median, steps[-1] / fastest, sim_time[-1] / median


def flying_states(n: int, rng: np.random.Generator) -> np.ndarray:
    """N vehicles near hover at 10 m: small attitude, rates and velocities."""
    x = np.zeros((n, 12))
    x[:, :3] = rng.normal(0.0, 0.5, (n, 3))
    x[:, 2] -= 10.0
    x[:, 3:6] = rng.normal(0.0, 0.3, (n, 3))
    x[:, 6:9] = rng.uniform(-0.2, 0.2, (n, 3))
    x[:, 9:12] = rng.uniform(-0.3, 0.3, (n, 3))
    return x


def check_batch_controller(rng: np.random.Generator) -> None:
    """step_batch equals the single-vehicle step (10 vehicles) to 1e-12."""
    n = 10
    x = flying_states(n, rng)
    ref = x[:, :3] + rng.normal(0.0, 1.0, (n, 3))
    zeros = np.zeros((n, 3))
    u = QuadrotorCascade(n_vehicles=n).step_batch(x, ref, zeros, zeros, np.zeros(n), DT)
    for i in range(n):
        one = QuadrotorCascade().step(x[i], PositionSetpointNed(ref[i], yaw_rad=0.0), DT)
        if not np.allclose(one, u[i], rtol=1e-12, atol=1e-12):
            raise SystemExit(f"step_batch differs from step for vehicle {i}: fix the controller")


def batch(
    n: int, substeps: int, with_controller: bool, runs: int, steps: int
) -> tuple[float, float]:
    """Vehicle-steps/s of ``steps`` periods of N vehicles (plant, or plant + controller)."""
    rng = np.random.default_rng(0)
    x0 = flying_states(n, rng)
    ref = x0[:, :3] + rng.normal(0.0, 0.5, (n, 3))
    zeros = np.zeros((n, 3))
    yaw = np.zeros(n)
    hover = np.full((n, 4), THESIS_QUADROTOR.hover_u_per_motor_v2)

    def fly() -> None:
        plant = QuadrotorSim(THESIS_QUADROTOR, n_vehicles=n, substeps=substeps)
        ctrl = QuadrotorCascade(THESIS_QUADROTOR, CascadeGains(dt=DT), n_vehicles=n)
        x = x0
        for _ in range(steps):
            u = ctrl.step_batch(x, ref, zeros, zeros, yaw, DT) if with_controller else hover
            x = plant.step(x, u, DT)

    median, fastest = timed(fly, runs)
    return n * steps / median, n * steps / fastest


def print_table(rows: list[Row]) -> None:
    head = f"{'':56s} {'median':>11s} {'fastest':>11s} {'target':>11s} {'ratio':>6s}"
    print(head + f" {'/RotorPy':>8s}")
    for r in rows:
        target = f"{r.target:11,.0f}" if r.target else f"{'-':>11s}"
        ratio = f"{r.rate / r.target:6.2f}" if r.target else f"{'-':>6s}"
        rotorpy = f"{r.rate / ROTORPY_STEPS_PER_S:7.0f}x" if r.rotorpy else f"{'':8s}"
        print(
            f"{r.label:56s} {r.rate:11,.0f} {r.best:11,.0f} {target} {ratio} {rotorpy}"
            f"  {r.unit}{r.note}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="repeats to take the median of")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    check_batch_controller(np.random.default_rng(1))

    rows: list[Row] = []
    single = "(a) 1 vehicle, sim + controller"
    hover = [PositionSetpointNed([0.0, 0.0, -5.0], yaw_rad=0.0)] * 1000
    rate, best = single_vehicle(hover, args.runs)
    rows.append(Row(f"{single}, hover", rate, best, "steps/s", SINGLE_TARGET, True))
    rate, best = single_vehicle(circle_setpoints(1000), args.runs)
    rows.append(Row(f"{single}, 5 m circle", rate, best, "steps/s", SINGLE_TARGET, True))
    rate, best, rtf = box_flight(args.runs)
    note = f", real-time factor {rtf:.0f}x"
    label = "(b) fly_mission box (+ navigator, recording)"
    rows.append(Row(label, rate, best, "steps/s", SINGLE_TARGET, True, note))
    for substeps in (SUBSTEPS, 1):
        for n in (1_000, 10_000):
            for with_ctrl in (False, True):
                what = "sim + controller" if with_ctrl else "sim alone"
                rate, best = batch(n, substeps, with_ctrl, args.runs, max(5, 50_000 // n))
                target = BATCH_TARGET if with_ctrl else None
                label = f"(c) N = {n:,}, {substeps} substep(s), {what}"
                rows.append(Row(label, rate, best, "vehicle-steps/s", target))
    print(
        f"medians over {args.runs} runs; {1 / DT:.0f} Hz control; targets: "
        f">= {SINGLE_TARGET:,.0f} steps/s (one vehicle), >= {BATCH_TARGET:,.0f} "
        f"vehicle-steps/s (N = 10,000); RotorPy reference ~{ROTORPY_STEPS_PER_S:.0f} steps/s"
    )
    print_table(rows)


if __name__ == "__main__":
    main()
