"""The U-state-space cascade against two baselines on one mission, nominal and mismatched.

Flies a mission (the 20 m box by default) in process (``sim.flight.fly_mission``: plant,
navigator, controller in one loop, from the ground at home) with three controllers on the same
plant and prints one table row per flight:

- ``cascade``: the product controller, ``uautopilot.vehicles.quadrotor.cascade.QuadrotorCascade``;
- ``lqr``: ``bench.baselines.LinearLqrBaseline`` (hover LQR, naive clamp);
- ``px4-pid``: ``bench.baselines.Px4StylePid`` (PX4-style cascaded PID, PX4 default gains).

Every controller is built from the nominal thesis vehicle; the plant is the nominal vehicle,
then a 30 % heavier one with 30 % more inertia, then a 30 % heavier one with 30 % less inertia
(``QuadrotorParams.with_mismatch``). Columns: mission completed, cross-track RMS and maximum
on the straight legs (m), settle time (the summary's ``settle_time_s``: the longest, over the
waypoint arrivals the vehicle settled at within 0.1 m before the reference left, nan if it
settled at none), the share of flying steps with a saturated command, the maximum tilt and
the flight time. One column is not in the flight summary: ``lag m``, the largest distance,
over the legs, between the vehicle and the leg's end at the moment the setpoint arrives there.
``bench/bench_scenarios.py`` compares more controllers (SE(3), INDI) on more scenarios with
the summary's 3-D tracking error and along-track lag.

Saturation is the cascade's own allocation flag (the request did not fit the 0..100 V^2
box); the baselines have no such flag, so for them it is "a motor command at 0 or 100 V^2"
(their clamp acted, or the PX4 mixer's collective shift put a motor on a limit).

Run from the repository root (about a minute on one core):

    .venv/bin/python bench/compare_quadrotor.py [--mission missions/box_20m.plan] [--nominal]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from anywhere: import bench.* and sim.*
    sys.path.insert(0, str(ROOT))

from bench.baselines import LinearLqrBaseline, LqrWeights, Px4Gains, Px4StylePid  # noqa: E402
from sim.flight import FlightConfig, FlightResult, fly_mission  # noqa: E402
from uautopilot.cli.mission_files import load_mission  # noqa: E402
from uautopilot.mission.metrics import straight_legs  # noqa: E402
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade  # noqa: E402
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams  # noqa: E402


@dataclass(frozen=True)
class PlantCase:
    name: str
    plant: QuadrotorParams


def plant_cases(nominal_only: bool) -> list[PlantCase]:
    cases = [PlantCase("nominal", THESIS_QUADROTOR)]
    if not nominal_only:
        cases += [
            PlantCase(
                "mass +30 %, inertia +30 %",
                THESIS_QUADROTOR.with_mismatch(mass_scale=1.3, inertia_scale=(1.3, 1.3, 1.3)),
            ),
            PlantCase(
                "mass +30 %, inertia -30 %",
                THESIS_QUADROTOR.with_mismatch(mass_scale=1.3, inertia_scale=(0.7, 0.7, 0.7)),
            ),
        ]
    return cases


def controllers(params: QuadrotorParams, dt: float) -> list[tuple[str, object]]:
    """The three controllers, each built from what it believes about the vehicle."""
    return [
        ("cascade", QuadrotorCascade(params, CascadeGains(dt=dt))),
        ("lqr", LinearLqrBaseline(params, LqrWeights(dt=dt))),
        ("px4-pid", Px4StylePid(params, Px4Gains(dt=dt))),
    ]


HEADER = (
    f"{'plant':<26} {'controller':<9} {'done':<4} {'xt RMS m':>8} {'xt max m':>8} "
    f"{'settle s':>8} {'lag m':>6} {'sat %':>6} {'tilt deg':>8} {'time s':>7}"
)


def arrival_lag(result: FlightResult, min_length_m: float = 1.0) -> float:
    """Largest distance (m) from a leg's end when the setpoint arrives there (legs >= 1 m)."""
    legs = straight_legs(result.cruising, result.item_index, result.setpoints)
    worst = math.nan
    for first, last in legs:
        end = result.setpoints[last]
        if math.dist(result.setpoints[first], end) < min_length_m:
            continue
        lag = math.dist(result.states[last, :3], end)
        worst = lag if math.isnan(worst) else max(worst, lag)
    return worst


def row(case: str, name: str, result: FlightResult) -> str:
    s = result.summary
    return (
        f"{case:<26} {name:<9} {'yes' if s.completed else 'no':<4} "
        f"{s.cross_track_rms_m:8.3f} {s.cross_track_max_m:8.3f} {s.settle_time_s:8.2f} "
        f"{arrival_lag(result):6.3f} "
        f"{100.0 * s.saturation_share:6.2f} {s.max_tilt_deg:8.1f} {s.flight_time_s:7.1f}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mission", default=str(ROOT / "missions" / "box_20m.plan"))
    parser.add_argument("--nominal", action="store_true", help="only the nominal plant")
    args = parser.parse_args(argv)
    mission = load_mission(args.mission)
    print(f"mission {args.mission}: {len(mission.items)} items")
    print(HEADER)
    print("-" * len(HEADER))
    for case in plant_cases(args.nominal):
        config = FlightConfig(plant_params=case.plant, controller_params=THESIS_QUADROTOR)
        for name, ctrl in controllers(THESIS_QUADROTOR, config.dt):
            t0 = time.perf_counter()
            result = fly_mission(mission, config, controller=ctrl)
            print(row(case.name, name, result), f"  ({time.perf_counter() - t0:.1f} s wall)")
            if not result.summary.completed:
                print(f"{'':<26} {name} did not complete: {result.summary.reason}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
