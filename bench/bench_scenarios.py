"""Every controller x every scenario: the control-quality table of bench/README.md (issue 13).

Controllers (each built from the nominal thesis vehicle at 250 Hz, through the same flight
stack, motor gate and plant):

- ``cascade``: the product's U-state-space cascade (``QuadrotorCascade``, default gains);
- ``cascade-no-d``: the same with its disturbance estimate off (``disturbance_cutoff_hz=None``:
  the position integral alone against unmodelled forces), to show what the estimate does;
- ``se3+i+drag``: ``bench.strong_baselines.Se3Controller`` (Lee et al., integral, drag
  feed-forward; the cascade's gains);
- ``indi``: ``bench.strong_baselines.IndiController`` (Tal & Karaman; the cascade's P/D gains);
- ``lqr``: ``bench.baselines.LinearLqrBaseline`` (hover LQR, naive clamp);
- ``px4-pid``: ``bench.baselines.Px4StylePid`` (PX4's cascaded PID, PX4's default gains).

Scenarios. Mission flights (``sim.flight.fly_mission``: from the ground, the navigator's
trapezoidal carrot, ``missions/box_20m.plan``): the box at 2, 4 and 8 m/s (its
DO_CHANGE_SPEED); at 2 m/s with the plant 30 % heavier and 30 % more / less inertia; in a 3
m/s wind from the north with 1 m/s gusts and an 8 m/s wind with 2 m/s gusts (std, 1 s
correlation); with a 20 ms motor lag and the campaigns' sensor noise at level 1 (2 cm, 2
cm/s, 0.2 deg, 0.5 deg/s; ``campaign.dispersions.NOISE_STD_1``). Trajectory flights (an
offboard reference of position, velocity, acceleration and yaw for every control step, in
the air from rest at its start, the speed ramped up over 2 s with a quintic smoothstep):
circle r = 5 m at 2 and 5 m/s; a figure-eight (lemniscate of Gerono, 10 m by 5 m, 3.5 m/s at
the crossing); a minimum-snap path through 7 waypoints (degree-7 polynomials, continuity to the
6th derivative, at rest at both ends) with yaw turns of up to 135 deg; the 5 m/s circle in a
5 m/s wind with 1.5 m/s gusts; 45 deg roll recovery from 1 m above and 1 m below a hover
point (6 s).

Columns: ``done`` (missions: the summary's ``completed``; trajectories: the state stayed
finite and the 3-D error below 2 m, the navigator's ``max_tracking_error_m``); ``3-D RMS``,
``3-D max``: the tracking error against the timed reference (``metrics.tracking_errors``),
missions over the whole flight, trajectories after the 2 s ramp; ``lag``: the mean and largest
along-track lag (positive: behind); ``sat``, ``tilt``, ``acc``, ``vel``: the percentage of
control steps in which the allocation saturated, the tilt / horizontal-acceleration limit
bound (``-``: the controller has no such limit), the reference's speed limit bound;
``recover s``: the recovery scenarios' time until the vehicle stays within 2 cm of the hover
point. Run from the repository root:

    nice .venv/bin/python bench/bench_scenarios.py [--quick] [--jobs 2] [--markdown]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from anywhere: import bench.* and sim.*
    sys.path.insert(0, str(ROOT))

from bench.baselines import LinearLqrBaseline, LqrWeights, Px4Gains, Px4StylePid  # noqa: E402
from bench.strong_baselines import GeometricGains, IndiController, Se3Controller  # noqa: E402
from mavlink_bridge.hil.messages import measure  # noqa: E402
from mavlink_bridge.hil.quadrotor import measure_actuators  # noqa: E402
from sim.flight import FlightConfig, fly_mission  # noqa: E402
from sim.quadrotor import QuadrotorSim, WindModel  # noqa: E402
from uautopilot.campaign.dispersions import NOISE_STD_1  # noqa: E402
from uautopilot.cli.mission_files import load_mission  # noqa: E402
from uautopilot.mission.metrics import limit_shares, tracking_errors  # noqa: E402
from uautopilot.mission.model import DEFAULT_HOME, MavCmd, Mission  # noqa: E402
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade  # noqa: E402
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams  # noqa: E402
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed  # noqa: E402
from uautopilot.vehicles.quadrotor.stack import QuadrotorStack  # noqa: E402

DT = 0.004  # 250 Hz control
SUBSTEPS = 4  # 1 kHz physics
RAMP_S = 2.0  # the trajectories' speed ramp
RECOVERY_TOL_M = 0.02
MAX_ERROR_M = 2.0
NOISE_STD = tuple(s for s in NOISE_STD_1 for _ in range(3))
CONTROLLERS = ("cascade", "cascade-no-d", "se3+i+drag", "indi", "lqr", "px4-pid")


def controller(name: str, params: QuadrotorParams = THESIS_QUADROTOR):
    """A fresh controller by its table name, built from what it believes (``params``)."""
    if name == "cascade":
        return QuadrotorCascade(params, CascadeGains(dt=DT))
    if name == "cascade-no-d":
        return QuadrotorCascade(params, CascadeGains(dt=DT, disturbance_cutoff_hz=None))
    if name == "se3+i+drag":
        return Se3Controller(params, GeometricGains.from_cascade(CascadeGains(dt=DT)))
    if name == "indi":
        return IndiController(params, GeometricGains.from_cascade(CascadeGains(dt=DT)))
    if name == "lqr":
        return LinearLqrBaseline(params, LqrWeights(dt=DT))
    if name == "px4-pid":
        return Px4StylePid(params, Px4Gains(dt=DT))
    raise ValueError(f"unknown controller {name!r}: one of {', '.join(CONTROLLERS)}")


# --- references --------------------------------------------------------------------------


def _ramp(t: float) -> tuple[float, float, float]:
    """(phase, rate, acceleration) of a phase whose rate rises from 0 to 1 over RAMP_S with
    a quintic smoothstep (continuous acceleration), then stays 1."""
    if t >= RAMP_S:
        s_end = RAMP_S * 0.5  # the integral of the smoothstep over the ramp
        return s_end + (t - RAMP_S), 1.0, 0.0
    x = t / RAMP_S
    rate = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
    accel = 30.0 * x * x * (1.0 - x) ** 2 / RAMP_S
    phase = RAMP_S * x**4 * (2.5 - 3.0 * x + x * x)
    return phase, rate, accel


@dataclass(frozen=True)
class Curve:
    """A closed curve c(theta) at the altitude ``down_m``, flown at theta_dot = ``rate``."""

    point: Callable[[float], np.ndarray]  # c, c', c'' stacked (3, 3)
    rate: float
    duration_s: float
    down_m: float = -10.0

    def __call__(self, t: float) -> PositionSetpointNed:
        phase, r, dr = _ramp(t)
        c = self.point(self.rate * phase)
        theta_dot = self.rate * r
        pos = c[0] + np.array([0.0, 0.0, self.down_m])
        vel = c[1] * theta_dot
        acc = c[2] * theta_dot**2 + c[1] * self.rate * dr
        return PositionSetpointNed(pos, vel, acc, yaw_rad=0.0)


def circle(radius: float, speed: float, turns: float = 2.0) -> Curve:
    def point(th: float) -> np.ndarray:
        s, c = math.sin(th), math.cos(th)
        return radius * np.array([[c - 1.0, s, 0.0], [-s, c, 0.0], [-c, -s, 0.0]])

    rate = speed / radius
    return Curve(point, rate, RAMP_S + turns * 2.0 * math.pi / rate)


def figure_eight(a: float = 5.0, speed: float = 3.5) -> Curve:
    """x = a sin(th), y = a sin(th) cos(th): 2a by a; speed at the crossing a sqrt(2) th'."""

    def point(th: float) -> np.ndarray:
        s, c = math.sin(th), math.cos(th)
        s2, c2 = math.sin(2 * th), math.cos(2 * th)
        return a * np.array([[s, 0.5 * s2, 0.0], [c, c2, 0.0], [-s, -2.0 * s2, 0.0]])

    rate = speed / (a * math.sqrt(2.0))
    return Curve(point, rate, RAMP_S + 2.0 * 2.0 * math.pi / rate)


def min_snap(points: np.ndarray, times: np.ndarray) -> Callable[[float], np.ndarray]:
    """Minimum-snap polynomial through ``points`` (M, d) at ``times`` (M,): degree 7 per
    segment, continuous to the 6th derivative, velocity to jerk zero at both ends (the KKT
    system of min sum int snap^2 under those constraints). Returns t -> (4, d): position
    and its first three derivatives."""
    m = len(points) - 1
    n = 8  # coefficients per segment
    durations = np.diff(times)

    def basis(tau: float, k: int) -> np.ndarray:
        out = np.zeros(n)
        for i in range(k, n):
            out[i] = math.factorial(i) / math.factorial(i - k) * tau ** (i - k)
        return out

    q = np.zeros((m * n, m * n))
    for j, h in enumerate(durations):
        for a in range(4, n):
            for b in range(4, n):
                ca = math.factorial(a) / math.factorial(a - 4)
                cb = math.factorial(b) / math.factorial(b - 4)
                q[j * n + a, j * n + b] = ca * cb * h ** (a + b - 7) / (a + b - 7)
    rows, rhs = [], []

    def row(j: int, tau: float, k: int) -> np.ndarray:
        r = np.zeros(m * n)
        r[j * n : (j + 1) * n] = basis(tau, k)
        return r

    for j, h in enumerate(durations):
        rows += [row(j, 0.0, 0), row(j, h, 0)]
        rhs += [points[j], points[j + 1]]
    for k in range(1, 4):  # rest at both ends
        rows += [row(0, 0.0, k), row(m - 1, durations[-1], k)]
        rhs += [np.zeros(points.shape[1])] * 2
    for j in range(m - 1):  # continuity at the interior points
        for k in range(1, 7):
            rows.append(row(j, durations[j], k) - row(j + 1, 0.0, k))
            rhs.append(np.zeros(points.shape[1]))
    a_eq, b_eq = np.array(rows), np.array(rhs)
    kkt = np.block([[2.0 * q, a_eq.T], [a_eq, np.zeros((len(a_eq), len(a_eq)))]])
    sol = np.linalg.lstsq(kkt, np.vstack([np.zeros((m * n, points.shape[1])), b_eq]), rcond=None)
    coeffs = sol[0][: m * n].reshape(m, n, -1)

    def evaluate(t: float) -> np.ndarray:
        t = min(max(t, times[0]), times[-1])
        j = min(int(np.searchsorted(times, t, side="right")) - 1, m - 1)
        tau = t - times[j]
        return np.array([basis(tau, k) @ coeffs[j] for k in range(4)])

    return evaluate


def snap_path() -> Callable[[float], PositionSetpointNed]:
    """7 waypoints over 18 s (NED, 10 m up), yaw 0 -> 90 -> -45 -> 180 deg (turns of 90 and
    135 deg)."""
    pts = np.array(
        [
            [0.0, 0.0, -10.0, 0.0],
            [6.0, 2.0, -11.0, 90.0],
            [10.0, 8.0, -12.0, 90.0],
            [6.0, 12.0, -10.0, -45.0],
            [0.0, 10.0, -9.0, -45.0],
            [-4.0, 5.0, -10.0, 180.0],
            [0.0, 0.0, -10.0, 180.0],
        ]
    )
    pts[:, 3] = np.unwrap(np.radians(pts[:, 3]))  # -45 -> 180 deg: turn 135 deg, not 225
    times = np.array([0.0, 3.0, 6.0, 9.0, 12.0, 15.0, 18.0])
    path = min_snap(pts, times)

    def reference(t: float) -> PositionSetpointNed:
        d = path(t)
        yaw = math.atan2(math.sin(d[0, 3]), math.cos(d[0, 3]))
        return PositionSetpointNed(d[0, :3], d[1, :3], d[2, :3], yaw_rad=yaw)

    reference.duration_s = times[-1] + 2.0  # and 2 s at rest at the end
    return reference


def hover_at(point) -> Callable[[float], PositionSetpointNed]:
    sp = PositionSetpointNed(np.asarray(point, float), np.zeros(3), np.zeros(3), yaw_rad=0.0)
    return lambda t: sp


# --- scenarios ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    name: str
    kind: str  # "mission", "trajectory" or "recovery"
    speed_m_s: float = 2.0  # missions: the box's DO_CHANGE_SPEED
    plant: QuadrotorParams = THESIS_QUADROTOR
    wind: WindModel | None = None
    noise: bool = False
    reference: str = ""  # trajectories: circle2, circle5, eight, snap; recovery: above, below


def _gusty(mean_n: float, gust: float, seed: int) -> WindModel:
    return WindModel(
        mean_ned_mps=(mean_n, 0.0, 0.0),
        gust_std_ned_mps=(gust, gust, 0.5 * gust),
        gust_time_constant_s=1.0,
        seed=seed,
    )


def scenarios() -> list[Scenario]:
    lag = replace(THESIS_QUADROTOR, motor_time_constant_s=0.02)
    return [
        Scenario("box 2 m/s", "mission", 2.0),
        Scenario("box 4 m/s", "mission", 4.0),
        Scenario("box 8 m/s", "mission", 8.0),
        Scenario("circle r5 2 m/s", "trajectory", reference="circle2"),
        Scenario("circle r5 5 m/s", "trajectory", reference="circle5"),
        Scenario("figure-eight", "trajectory", reference="eight"),
        Scenario("min-snap 7 wp + yaw", "trajectory", reference="snap"),
        Scenario("45 deg, 1 m above", "recovery", reference="above"),
        Scenario("45 deg, 1 m below", "recovery", reference="below"),
        Scenario(
            "box, mass +30 % I +30 %",
            "mission",
            plant=THESIS_QUADROTOR.with_mismatch(mass_scale=1.3, inertia_scale=(1.3,) * 3),
        ),
        Scenario(
            "box, mass +30 % I -30 %",
            "mission",
            plant=THESIS_QUADROTOR.with_mismatch(mass_scale=1.3, inertia_scale=(0.7,) * 3),
        ),
        Scenario("box, wind 3 m/s + gusts", "mission", wind=_gusty(3.0, 1.0, 1)),
        Scenario("box, wind 8 m/s + gusts", "mission", wind=_gusty(8.0, 2.0, 2)),
        Scenario(
            "circle 5 m/s, wind 5 m/s",
            "trajectory",
            wind=_gusty(5.0, 1.5, 3),
            reference="circle5",
        ),
        Scenario("box, motor lag + noise", "mission", plant=lag, noise=True),
    ]


QUICK = ("box 2 m/s", "circle 5 m/s, wind 5 m/s", "45 deg, 1 m below", "box, mass +30 % I +30 %")


@dataclass(frozen=True)
class Row:
    scenario: str
    controller: str
    completed: bool
    rms_m: float
    max_m: float
    lag_mean_m: float
    lag_max_m: float
    saturation: float
    tilt: float
    accel: float
    velocity: float
    recovery_s: float
    wall_s: float


def _box(speed: float) -> Mission:
    mission = load_mission(ROOT / "missions" / "box_20m.plan")
    items = tuple(
        replace(it, param2=speed) if it.command == MavCmd.DO_CHANGE_SPEED else it
        for it in mission.items
    )
    return replace(mission, items=items)


def _fly_mission(sc: Scenario, name: str) -> Row:
    t0 = time.perf_counter()
    config = FlightConfig(
        plant_params=sc.plant,
        wind=sc.wind,
        sensor_noise_std=NOISE_STD if sc.noise else None,
        sensor_noise_seed=4,
    )
    result = fly_mission(_box(sc.speed_m_s), config, controller=controller(name))
    s = result.summary
    flying = result.commands.any(axis=1)
    sat = float(result.saturated[flying].mean()) if flying.any() else math.nan
    return Row(
        sc.name,
        name,
        s.completed,
        s.tracking_rms_m,
        s.tracking_max_m,
        s.along_track_lag_mean_m,
        s.along_track_lag_max_m,
        sat,
        s.tilt_limit_share,
        s.accel_limit_share,
        s.velocity_limit_share,
        math.nan,
        time.perf_counter() - t0,
    )


def _reference(sc: Scenario):
    """(reference(t), duration s, initial state, measured-from step)."""
    x0 = np.zeros(12)
    if sc.kind == "recovery":
        target = np.array([0.0, 0.0, -10.0])
        x0[2] = -11.0 if sc.reference == "above" else -9.0
        x0[6] = math.radians(45.0)
        return hover_at(target), 6.0, x0, 0
    if sc.reference == "snap":
        ref = snap_path()  # at rest at its start: no ramp
        x0[0:3] = ref(0.0).position_ned
        return ref, ref.duration_s, x0, 0
    else:
        ref = {
            "circle2": circle(5.0, 2.0),
            "circle5": circle(5.0, 5.0),
            "eight": figure_eight(),
        }[sc.reference]
        duration = ref.duration_s
    x0[0:3] = ref(0.0).position_ned
    return ref, duration, x0, round(RAMP_S / DT)


def _fly_reference(sc: Scenario, name: str) -> Row:
    """The reference flown through the flight stack in OFFBOARD (the product's path)."""
    t0 = time.perf_counter()
    ref, duration, x, first = _reference(sc)
    ctrl = controller(name)
    stack = QuadrotorStack(DEFAULT_HOME, DT, params=THESIS_QUADROTOR, controller=ctrl)
    guidance = stack.guidance
    plant = QuadrotorSim(sc.plant, substeps=SUBSTEPS, wind=sc.wind)
    stack.step(measure(x), DT)  # a first state for the guidance
    guidance.set_armed(True)
    guidance.request_offboard()
    n = round(duration / DT)
    states = np.zeros((n, 12))
    setpoints = np.zeros((n, 3))
    saturated = np.zeros(n, bool)
    limits = np.zeros((n, 3))
    rng = np.random.default_rng(5)
    finite = True
    k = 0
    for k in range(n):
        t = k * DT
        y = measure(x + (np.asarray(NOISE_STD) * rng.standard_normal(12) if sc.noise else 0.0))
        u, g = stack.step(y, DT, lambda p, yaw, dt, t=t: ref(t))
        u = measure_actuators(u)
        setpoints[k] = g.setpoint.position_ned
        saturated[k] = stack.saturated(u)
        limits[k] = stack.limit_flags(g)
        x = plant.step(x, u, DT)
        states[k] = x
        if not np.isfinite(x).all():
            finite = False
            break
    n = k + 1
    states, setpoints, saturated, limits = states[:n], setpoints[:n], saturated[:n], limits[:n]
    flying = np.zeros(n, bool)
    flying[first:] = True
    err, lag = tracking_errors(states, setpoints, flying, DT)
    tilt, accel, velocity = limit_shares(limits, flying)
    recovery = math.nan
    if sc.kind == "recovery":
        off = np.linalg.norm(states[:, :3] - setpoints, axis=1) > RECOVERY_TOL_M
        outside = np.flatnonzero(off)
        recovery = (
            0.0
            if not outside.size
            else math.inf
            if outside[-1] == n - 1
            else (outside[-1] + 1) * DT
        )
    done = finite and err.size > 0 and float(err.max()) < MAX_ERROR_M
    return Row(
        sc.name,
        name,
        bool(done),
        float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
        float(err.max()) if err.size else math.nan,
        float(lag.mean()) if lag.size else math.nan,
        float(lag.max()) if lag.size else math.nan,
        float(saturated[flying].mean()),
        tilt,
        accel,
        velocity,
        recovery,
        time.perf_counter() - t0,
    )


def run(job: tuple[Scenario, str]) -> Row:
    sc, name = job
    return _fly_mission(sc, name) if sc.kind == "mission" else _fly_reference(sc, name)


# --- the table ---------------------------------------------------------------------------


def _pct(share: float) -> str:
    return "-" if math.isnan(share) else f"{100.0 * share:.1f}"


def _m(value: float, digits: int = 3) -> str:
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


COLUMNS = (
    "scenario",
    "controller",
    "done",
    "3-D RMS m",
    "3-D max m",
    "lag mean/max m",
    "sat %",
    "tilt %",
    "acc %",
    "vel %",
    "recover s",
)


def cells(r: Row) -> list[str]:
    rec = (
        "-"
        if math.isnan(r.recovery_s)
        else ("inf" if math.isinf(r.recovery_s) else f"{r.recovery_s:.2f}")
    )
    return [
        r.scenario,
        r.controller,
        "yes" if r.completed else "no",
        _m(r.rms_m),
        _m(r.max_m),
        f"{_m(r.lag_mean_m)} / {_m(r.lag_max_m)}",
        _pct(r.saturation),
        _pct(r.tilt),
        _pct(r.accel),
        _pct(r.velocity),
        rec,
    ]


def format_table(rows: list[Row], markdown: bool) -> str:
    table = [list(COLUMNS)] + [cells(r) for r in rows]
    if markdown:
        lines = ["| " + " | ".join(table[0]) + " |", "|" + "---|" * len(COLUMNS)]
        lines += ["| " + " | ".join(c) + " |" for c in table[1:]]
        return "\n".join(lines)
    widths = [max(len(row[i]) for row in table) for i in range(len(COLUMNS))]
    return "\n".join(
        "  ".join(
            c.ljust(w) if i < 2 else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        )
        for row in table
    )


def best_per_scenario(rows: list[Row]) -> list[str]:
    """One line per scenario: the baseline (not a cascade) with the lowest 3-D RMS among those
    that completed, the cascade's RMS and ratio to it, and the cascade's without its
    disturbance estimate."""
    out = []
    for name in dict.fromkeys(r.scenario for r in rows):
        mine = [r for r in rows if r.scenario == name and r.completed and not math.isnan(r.rms_m)]
        bases = [r for r in mine if not r.controller.startswith("cascade")]
        if not bases:
            out.append(f"{name}: no baseline completed")
            continue
        best = min(bases, key=lambda r: r.rms_m)
        line = f"{name}: best baseline {best.controller} {best.rms_m:.3f} m"
        for label, who in (("cascade", "cascade"), ("without the estimate", "cascade-no-d")):
            cas = next((r for r in mine if r.controller == who), None)
            if cas is not None:
                line += f"; {label} {cas.rms_m:.3f} m, {cas.rms_m / best.rms_m:.2f}x"
            elif any(r.scenario == name and r.controller == who for r in rows):
                line += f"; {label} did not complete"
        out.append(line)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"only: {', '.join(QUICK)}")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--markdown", action="store_true", help="the table as Markdown")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    args = parser.parse_args(argv)
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    for name in names:
        controller(name)  # an unknown name fails here, before any flight
    chosen = [s for s in scenarios() if not args.quick or s.name in QUICK]
    jobs = [(s, c) for s in chosen for c in names]
    t0 = time.perf_counter()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(run, jobs))
    else:
        rows = [run(j) for j in jobs]
    print(format_table(rows, args.markdown))
    print()
    for line in best_per_scenario(rows):
        print(("- " if args.markdown else "") + line)
    print(f"\n{len(rows)} flights in {time.perf_counter() - t0:.0f} s wall ({args.jobs} jobs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
