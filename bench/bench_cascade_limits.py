"""The cascade where its limits bind: a windy fast circle, 45 deg recovery, the 2 m/s box.

Three in-process flights of the product controller (``QuadrotorCascade`` with its default
gains) on the thesis plant at 250 Hz control / 1 kHz physics:

- ``circle``: a circle of radius 5 m at 5 m/s (centripetal 5 m/s^2) 10 m up, in a 5 m/s wind
  from the south (towards +north) with 1.5 m/s gusts per horizontal axis (tau 2 s, seed 0). The
  reference is the exact circle (position, velocity, acceleration and jerk); the vehicle starts
  on it at the reference's velocity. 3-D tracking RMS and max after the first 2 s, and the share
  of steps the cascade's tilt limit bound.
- ``recover +1`` / ``recover -1``: hold a point; the vehicle starts 1 m above (+1) or below (-1)
  it, at rest, rolled 45 deg. Time until
  |position error| < 2 cm for good (inf if not within 10 s), and the largest error.
- ``box``: ``missions/box_20m.plan`` through the navigator (``sim.flight.fly_mission``): max
  tilt, cross-track RMS (the summary's), and the 3-D error against the navigator's setpoint
  (each tree's own: the reference differs between trees); nominal, then with a 30 % heavier
  plant (inertia +/-30 %), in 8 m/s wind with gusts, with 20 ms motor lag, with sensor noise.

Compare two checkouts by running the same script on each (the machine's load does not matter,
nothing is timed):

    PYTHONPATH=/work/main .venv/bin/python bench/bench_cascade_limits.py   # before
    PYTHONPATH=$PWD .venv/bin/python bench/bench_cascade_limits.py         # after
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from anywhere; PYTHONPATH picks the tree
    sys.path.append(str(ROOT))

from sim.flight import FlightConfig, fly_mission  # noqa: E402
from sim.quadrotor import QuadrotorSim, WindModel  # noqa: E402
from uautopilot.cli.mission_files import load_mission  # noqa: E402
from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade  # noqa: E402
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR  # noqa: E402
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed  # noqa: E402

DT = 0.004
SUBSTEPS = 4


def circle_reference(t: float, radius: float, speed: float, alt: float) -> PositionSetpointNed:
    """The circle at time t: position, velocity, acceleration and jerk (the jerk only where
    the setpoint has the field: a tree from before issue 13 has none)."""
    w = speed / radius
    c, s = math.cos(w * t), math.sin(w * t)
    jerk = {}
    if "jerk_ned" in PositionSetpointNed.__dataclass_fields__:
        jerk["jerk_ned"] = np.array([speed * w * w * s, -speed * w * w * c, 0.0])
    return PositionSetpointNed(
        position_ned=np.array([radius * c, radius * s, -alt]),
        velocity_ned=np.array([-speed * s, speed * c, 0.0]),
        acceleration_ned=np.array([-speed * w * c, -speed * w * s, 0.0]),
        yaw_rad=0.0,
        **jerk,
    )


def fly_circle(duration_s: float = 20.0, settle_s: float = 2.0) -> dict:
    """The windy circle (see the module docstring); returns rms, max, tilt share."""
    wind = WindModel(mean_ned_mps=(5.0, 0.0, 0.0), gust_std_ned_mps=(1.5, 1.5, 0.0), seed=0)
    plant = QuadrotorSim(substeps=SUBSTEPS, wind=wind)
    ctl = QuadrotorCascade()
    sp0 = circle_reference(0.0, 5.0, 5.0, 10.0)
    x = np.zeros(12)
    x[0:3], x[3:6] = sp0.position_ned, sp0.velocity_ned
    errors, tilt_bound = [], 0
    n = round(duration_s / DT)
    for k in range(n):
        t = k * DT
        sp = circle_reference(t, 5.0, 5.0, 10.0)
        u = ctl.step(x, sp, DT)
        tilt_bound += bool(ctl.last.tilt_limited[0])
        x = plant.step(x, u, DT)
        if t >= settle_s:
            errors.append(
                float(np.linalg.norm(x[0:3] - circle_reference(t + DT, 5, 5, 10).position_ned))
            )
    e = np.array(errors)
    return {"rms": float(np.sqrt(np.mean(e**2))), "max": float(e.max()), "tilt": tilt_bound / n}


def fly_recovery(offset_down_m: float, tol_m: float = 0.02, duration_s: float = 10.0) -> dict:
    """Hold (0, 0, -10 m) from 45 deg roll and ``offset_down_m`` (NED) off it, at rest."""
    plant = QuadrotorSim(substeps=SUBSTEPS)
    ctl = QuadrotorCascade()
    target = np.array([0.0, 0.0, -10.0])
    sp = PositionSetpointNed(target, np.zeros(3), np.zeros(3), 0.0)
    x = np.zeros(12)
    x[0:3] = target + np.array([0.0, 0.0, offset_down_m])
    x[6] = math.radians(45.0)
    last_out, worst = 0.0, 0.0
    n = round(duration_s / DT)
    for k in range(n):
        x = plant.step(x, ctl.step(x, sp, DT), DT)
        err = float(np.linalg.norm(x[0:3] - target))
        worst = max(worst, err)
        if err >= tol_m:
            last_out = (k + 1) * DT
    settled = last_out < duration_s - 1.0  # inside for the last second at least
    return {"time": last_out if settled else math.inf, "max": worst}


def fly_box(config: FlightConfig | None = None) -> dict:
    mission = load_mission(ROOT / "missions" / "box_20m.plan")
    result = fly_mission(mission, FlightConfig() if config is None else config)
    s = result.summary
    flying = result.states[:, 2] < -0.5
    err = np.linalg.norm(result.states[flying, 0:3] - result.setpoints[flying], axis=1)
    return {
        "tilt": s.max_tilt_deg,
        "xtrack": s.cross_track_rms_m,
        "rms3d": float(np.sqrt(np.mean(err**2))),
        "max3d": float(err.max()),
        "done": f"{s.items_reached}/{s.items_total}",
    }


def main() -> int:
    c = fly_circle()
    print(
        f"circle r=5 m 5 m/s, wind 5 + gusts 1.5: rms {c['rms']:.3f} m  max {c['max']:.3f} m  "
        f"tilt limit bound {100 * c['tilt']:.0f} % of steps"
    )
    for off, label in ((-1.0, "above"), (1.0, "below")):
        r = fly_recovery(off)
        print(
            f"recovery 45 deg roll, 1 m {label}: {r['time']:.2f} s to |e| < 2 cm  "
            f"max |e| {r['max']:.3f} m"
        )
    for label, config in box_cases().items():
        b = fly_box(config)
        print(
            f"box 2 m/s{label}: max tilt {b['tilt']:.1f} deg  cross-track rms "
            f"{b['xtrack']:.5f} m  3-D rms {b['rms3d']:.4f} m  max {b['max3d']:.4f} m  "
            f"items {b['done']}"
        )
    return 0


def box_cases() -> dict[str, FlightConfig]:
    """The box nominal, then with the plant off the controller's model, wind, lag, noise."""
    t = THESIS_QUADROTOR
    return {
        "": FlightConfig(),
        ", mass +30 % inertia +30 %": FlightConfig(
            plant_params=t.with_mismatch(mass_scale=1.3, inertia_scale=(1.3,) * 3)
        ),
        ", mass +30 % inertia -30 %": FlightConfig(
            plant_params=t.with_mismatch(mass_scale=1.3, inertia_scale=(0.7,) * 3)
        ),
        ", wind 8 m/s + gusts 1.5": FlightConfig(
            wind=WindModel(mean_ned_mps=(8.0, 0.0, 0.0), gust_std_ned_mps=(1.5, 1.5, 0.5))
        ),
        ", motor lag 20 ms": FlightConfig(plant_params=replace(t, motor_time_constant_s=0.02)),
        ", sensor noise": FlightConfig(
            sensor_noise_std=(0.01,) * 3 + (0.02,) * 3 + (0.002,) * 3 + (0.01,) * 3
        ),
    }


if __name__ == "__main__":
    raise SystemExit(main())
