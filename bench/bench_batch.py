"""Benchmark of the batched flight (sim.batch): numpy rows vs the numba-compiled kernels.

Prints medians (over ``--repeats``) of vehicle-steps/s, 250 Hz control, 4 RK4 substeps (1 kHz
physics), numpy and compiled measured in the same run, with their ratio:

(1) the plant alone (``BatchPlant``: per-vehicle constants, motor lag for half the vehicles,
    gusts for a third), N = ``--n`` (10,000), hover commands;
(2) plant + cascade (``BatchCascade`` on a setpoint 0.5 m away, then the plant), N = ``--n``;
(3) whole batched missions (``fly_batch``: each vehicle's navigator, the link rounding, the
    record and the summaries) of the 20 m box with the default campaign's dispersions, N =
    ``--mission-n`` (memory: the record of every step of every vehicle), the first
    ``--mission-s`` simulated seconds (take-off and the first leg), against ``fly_mission`` of
    the same runs one by one (the per-run path).

Before timing, (1) and (2) check the compiled rows equal the numpy rows (1e-12 relative), so
a fast wrong answer cannot show up as a win. The target: >= 2,000,000 vehicle-steps/s for
(2) at N = 10,000 (issue 14). ``bench/README.md`` has the figures of one run.

Run: .venv/bin/python bench/bench_batch.py [--repeats 5] [--n 10000] [--mission-n 256]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np
from bench_quadrotor import flying_states

from sim.batch import BatchCascade, BatchPlant, fly_batch
from sim.compiled import kernels
from sim.flight import fly_mission
from sim.quadrotor import WindModel
from uautopilot.campaign.dispersions import (
    DEFAULT_DISPERSIONS,
    CampaignSpec,
    draw_run,
    parse_distribution,
)
from uautopilot.cli.campaign import FlyOptions, flight_config
from uautopilot.cli.mission_files import load_mission
from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

DT = 0.004
SUBSTEPS = 4
TARGET = 2_000_000.0
BOX = Path(__file__).resolve().parents[1] / "missions" / "box_20m.plan"


def median_time(fn, repeats: int) -> float:
    fn()  # warm-up (numba loads or compiles its kernels)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def vehicles(n: int, rng: np.random.Generator):
    """Dispersed plants (mass, inertia, lag for half), wind with gusts for a third, and
    states near hover at 10 m."""
    p = THESIS_QUADROTOR
    params, winds = [], []
    for k in range(n):
        s = float(rng.uniform(0.8, 1.2))
        q = p.with_mismatch(mass_scale=float(rng.uniform(0.8, 1.2)), inertia_scale=(s, s, s))
        if k % 2:
            q = dataclasses.replace(q, motor_time_constant_s=0.015)
        params.append(q)
        winds.append(WindModel((1.0, 0.5, 0.0), (0.3, 0.3, 0.15), seed=k) if k % 3 == 0 else None)
    return params, winds, flying_states(n, rng)


def loop(n: int, steps: int, with_cascade: bool, use_numba: bool, setup):
    params, winds, x0 = setup
    rows = np.arange(n)
    refs = np.zeros((n, 12))
    refs[:, :3] = x0[:, :3] + 0.5
    yaw = np.zeros(n)
    hover = np.full((n, 4), THESIS_QUADROTOR.hover_u_per_motor_v2)
    ctl = QuadrotorCascade()

    # built once (10,000 plants' constants take ~0.7 s): the timing is of the steps
    plant = BatchPlant(params, winds, substeps=SUBSTEPS, ground_z_m=0.0, compiled=use_numba)
    cascade = BatchCascade(ctl, n, compiled=use_numba)

    def fly():
        x = x0
        for _ in range(steps):
            u = cascade.step(rows, x, refs, yaw)[0] if with_cascade else hover
            x, _ = plant.step(rows, x, np.clip(u, 0.0, 100.0), DT)
        return x

    return fly


def check(n: int, setup) -> None:
    a = loop(n, 3, True, True, setup)()
    b = loop(n, 3, True, False, setup)()  # fresh plants: the same gusts and motor states
    if not np.allclose(a, b, rtol=1e-12, atol=1e-12):
        raise SystemExit("the compiled rows differ from the numpy rows: fix sim.compiled")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=20, help="control periods per timing, (1)-(2)")
    ap.add_argument("--mission-n", type=int, default=256, help="vehicles in (3); 0: skip it")
    ap.add_argument("--mission-s", type=float, default=4.0)
    args = ap.parse_args()
    kernels()
    setup = vehicles(args.n, np.random.default_rng(0))
    check(min(args.n, 500), vehicles(min(args.n, 500), np.random.default_rng(1)))
    vs = args.n * args.steps
    print(f"N = {args.n:,}, {SUBSTEPS} RK4 substeps, 250 Hz control; medians of "
          f"{args.repeats}; vehicle-steps/s")  # fmt: skip
    print(f"{'':34s} {'numpy':>12s} {'compiled':>12s} {'ratio':>7s} {'target':>10s}")
    for label, with_cascade in (("(1) plant alone", False), ("(2) plant + cascade", True)):
        rates = [
            vs / median_time(loop(args.n, args.steps, with_cascade, use, setup), args.repeats)
            for use in (False, True)
        ]
        target = f"{rates[1] / TARGET:9.2f}x" if with_cascade else f"{'':10s}"
        print(f"{label:34s} {rates[0]:12,.0f} {rates[1]:12,.0f} {rates[1] / rates[0]:6.1f}x "
              f"{target}")  # fmt: skip

    if args.mission_n < 1:
        return
    mission = load_mission(BOX)
    spec = CampaignSpec({n: parse_distribution(t, n) for n, t in DEFAULT_DISPERSIONS.items()}, 0)
    options = FlyOptions(timeout_s=args.mission_s)
    configs = [flight_config(draw_run(spec, k), options) for k in range(args.mission_n)]
    steps = round(args.mission_s / DT)
    mvs = args.mission_n * steps
    rates = []
    for use in (False, True):
        t = median_time(lambda u=use: fly_batch(mission, configs, compiled=u), args.repeats)
        rates.append(mvs / t)
    per_run = configs[: max(4, args.mission_n // 32)]
    t = median_time(lambda: [fly_mission(mission, c) for c in per_run], args.repeats)
    single = len(per_run) * steps / t
    print(f"(3) box mission, N = {args.mission_n}, first {args.mission_s:g} s "
          f"(navigator per vehicle)")  # fmt: skip
    print(f"{'    fly_batch':34s} {rates[0]:12,.0f} {rates[1]:12,.0f} {rates[1] / rates[0]:6.1f}x")
    print(f"{'    fly_mission one by one':34s} {single:12,.0f} "
          f"{'':12s} batched compiled / per run: {rates[1] / single:.1f}x")  # fmt: skip


if __name__ == "__main__":
    main()
