"""Micro-benchmark of the quadrotor plant (sim.quadrotor.QuadrotorSim.step).

Prints median timings over several runs:
- one vehicle, one control step of 4 RK4 substeps (250 Hz control, 1 kHz physics): steps/s;
- a batch of N = 1,000 and 10,000 vehicles: vehicle-steps/s, with 4 substeps and with 1.

Run: .venv/bin/python bench/bench_quadrotor_sim.py [--runs 7]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from sim.quadrotor import QuadrotorSim
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR


def _flying_state(n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    x = np.zeros((n, 12))
    x[:, 2] = -10.0
    x[:, 6:9] = rng.uniform(-0.3, 0.3, size=(n, 3))
    x[:, 9:12] = rng.uniform(-0.5, 0.5, size=(n, 3))
    return x


def _median_seconds_per_call(fn, calls: int, runs: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t0) / calls)
    return statistics.median(times)


def bench_single(runs: int, calls: int = 5000) -> float:
    sim = QuadrotorSim(THESIS_QUADROTOR, substeps=4)
    x = _flying_state(1)[0]
    u = np.full(4, THESIS_QUADROTOR.hover_u_per_motor_v2)
    return _median_seconds_per_call(lambda: sim.step(x, u, 0.004), calls, runs)


def bench_batch(n: int, substeps: int, runs: int) -> float:
    sim = QuadrotorSim(THESIS_QUADROTOR, n_vehicles=n, substeps=substeps)
    x = _flying_state(n)
    u = np.full((n, 4), THESIS_QUADROTOR.hover_u_per_motor_v2)
    calls = max(3, 200_000 // (n * substeps))
    return _median_seconds_per_call(lambda: sim.step(x, u, 0.004), calls, runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="runs to take the median of")
    args = parser.parse_args()
    t = bench_single(args.runs)
    print(
        f"single vehicle, 4 RK4 substeps: {t * 1e6:8.2f} us/step  "
        f"{1 / t:12,.0f} control steps/s  {4 / t:12,.0f} physics steps/s"
    )
    for substeps in (4, 1):
        for n in (1_000, 10_000):
            t = bench_batch(n, substeps, args.runs)
            print(
                f"batch N={n:6d}, {substeps} RK4 substep(s): {t * 1e3:8.3f} ms/step  "
                f"{n / t:12,.0f} vehicle-steps/s"
            )


if __name__ == "__main__":
    main()
