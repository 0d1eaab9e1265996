"""In-process F-16 flight: JSBSim's f16 + fixed-wing navigation + U-state-space autopilot.

One visible loop, no sockets (``sim.flight`` is the quadrotor's)::

    state -> F16Navigator.step -> F16Autopilot.step -> safety gate -> F16Sim.step

The aircraft starts trimmed over home (``F16FlightConfig``: height, airspeed, heading towards
the first waypoint unless given), the mission is validated for it at load
(``uautopilot.vehicles.f16.navigation.check_f16_mission``: a MissionError with the reason, before
anything flies), the autopilot is designed on JSBSim's linearisation at that trim, and the
flight ends ``orbit_after_s`` after the mission is complete (the aircraft orbits), or at the
time limit, or if the aircraft reaches the ground.

The autopilot reads the simulator's true state; the MAVLink path (the HIL codec's rounding) is
for the SITL flight.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from sim.f16 import DEFAULT_FUEL_KG, F16InitialCondition, F16Sim, linearise
from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import MavCmd, Mission, to_local
from uautopilot.vehicles.events import ItemReached, MissionComplete
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.autopilot import F16Autopilot, F16Gains, F16Limits
from uautopilot.vehicles.f16.navigation import F16Navigator, F16NavParams, F16NavPhase

FT = 0.3048


@dataclass(frozen=True)
class F16FlightConfig:
    """How to fly: rates, start, parameters, limits.

    control_hz, physics_hz: the autopilot's and JSBSim's rates (physics a whole multiple).
    height_m: start height above home. airspeed_m_s: start airspeed (None: the cruise speed).
    heading_rad: start heading (None: towards the first waypoint). fuel_kg: fuel on board.
    orbit_after_s: how long the final orbit is flown before the flight ends.
    timeout_s: simulated-time limit (None: twice the plan's flight time + 300 s).
    cruise_window_s: the airspeed setpoint must have been constant this long, and the aircraft
    wings level and not climbing, for a sample to count as steady cruise.
    """

    control_hz: float = 100.0
    physics_hz: float = 100.0
    height_m: float = 3048.0
    airspeed_m_s: float | None = None
    heading_rad: float | None = None
    fuel_kg: float = DEFAULT_FUEL_KG
    nav: F16NavParams = field(default_factory=F16NavParams)
    limits: F16Limits = field(default_factory=F16Limits)
    gains: F16Gains = field(default_factory=F16Gains)
    orbit_after_s: float = 60.0
    timeout_s: float | None = None
    cruise_window_s: float = 30.0

    def __post_init__(self) -> None:
        for name in ("control_hz", "physics_hz"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} = {value!r}: give a rate in Hz > 0")
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise InvalidInputError(
                f"physics_hz = {self.physics_hz} must be a whole multiple of control_hz = "
                f"{self.control_hz}"
            )

    @property
    def dt(self) -> float:
        return 1.0 / self.control_hz


@dataclass(frozen=True)
class WaypointReach:
    """The aircraft at the step a waypoint was reached (SI; errors against the item)."""

    seq: int
    t_s: float
    distance_m: float  # horizontal, from the waypoint
    acceptance_radius_m: float
    altitude_error_m: float  # aircraft altitude - waypoint altitude
    airspeed_m_s: float


@dataclass(frozen=True)
class F16FlightSummary:
    """What an F-16 flight did (the figures of the issue's acceptance, SI and degrees)."""

    completed: bool
    reason: str
    items_reached: int
    items_total: int
    waypoints_reached: int
    waypoints_total: int
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    max_waypoint_distance_m: float
    max_waypoint_altitude_error_m: float
    max_cruise_airspeed_error_pct: float
    cruise_samples: int
    max_alpha_deg: float
    max_bank_deg: float
    max_nz_g: float
    min_nz_g: float
    min_height_agl_m: float
    max_throttle: float
    fuel_start_kg: float
    fuel_end_kg: float
    fuel_planned_kg: float
    jumps: tuple = ()  # (DO_JUMP / DO_JUMP_TAG seq, times taken), as FlightSummary's

    def as_dict(self) -> dict:
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        return out


@dataclass(frozen=True)
class F16FlightResult:
    """The summary and the recorded arrays (one row per control step, after the step)."""

    summary: F16FlightSummary
    t: np.ndarray  # (K,) s
    states: np.ndarray  # (K, N_STATE)
    commands: np.ndarray  # (K, 4)
    setpoints: np.ndarray  # (K, 4) airspeed m/s, down m, course rad, course rate rad/s
    phase: np.ndarray  # (K,) F16NavPhase values as str
    current_seq: np.ndarray  # (K,)
    targets: np.ndarray  # (K, 3) NED point flown to or orbited (the navigator's target_ned)
    cruising: np.ndarray  # (K,) bool: steady cruise samples
    reaches: tuple[WaypointReach, ...]
    events: tuple[tuple[float, str], ...]


def _first_target(mission: Mission) -> tuple[float, float] | None:
    for li in to_local(mission).items:
        if li.north_m is not None and li.east_m is not None:
            return li.north_m, li.east_m
    return None


def fly_f16_mission(
    mission: Mission, config: F16FlightConfig | None = None, observer=None
) -> F16FlightResult:
    """Fly ``mission`` with JSBSim's F-16 from a trimmed start over home (see the docstring).
    ``observer(t, state, u, nav_output, autopilot, dt)``, if given, is called each step after
    the autopilot, as ``sim.flight.fly_mission``'s (the command line's progress bar).

    Raises MissionError (from the validation) if the mission cannot be flown, TrimError if the
    start condition cannot be trimmed.
    """
    if not isinstance(mission, Mission):
        raise InvalidInputError(f"mission: {type(mission).__name__} given, a Mission expected")
    cfg = config if config is not None else F16FlightConfig()
    dt = cfg.dt
    nav = F16Navigator(cfg.nav)
    speed = cfg.airspeed_m_s if cfg.airspeed_m_s is not None else cfg.nav.cruise_speed_m_s
    heading = cfg.heading_rad
    if heading is None:
        target = _first_target(mission)
        heading = 0.0 if target is None else math.atan2(target[1], target[0])
    initial = F16InitialCondition(
        mission.home,
        height_m=cfg.height_m,
        airspeed_m_s=speed,
        heading_rad=heading,
        fuel_kg=cfg.fuel_kg,
    )
    sim = F16Sim(initial, physics_hz=cfg.physics_hz)
    x = sim.initial_state()
    nav.load(mission, x)  # MissionError here: rejected before anything flies
    # designed on JSBSim's linearisation at the start's trim (a separate instance: the
    # linearisation leaves traces in the one it runs on)
    model = linearise(initial, physics_hz=cfg.physics_hz)
    autopilot = F16Autopilot(model, dt=dt, limits=cfg.limits, gains=cfg.gains)
    nav.start()
    plan = nav.plan
    timeout = cfg.timeout_s if cfg.timeout_s is not None else 2.0 * plan.flight_time_s + 300.0
    n_steps = math.ceil(timeout / dt)
    items = {it.seq: it for it in mission.items}
    local = {li.seq: li for li in to_local(mission).items}

    states = np.zeros((n_steps, S.N_STATE))
    commands = np.zeros((n_steps, S.N_COMMAND))
    setpoints = np.zeros((n_steps, 4))
    phase = np.empty(n_steps, dtype=object)
    current_seq = np.zeros(n_steps, dtype=int)
    targets = np.zeros((n_steps, 3))
    reaches: list[WaypointReach] = []
    events: list[tuple[float, str]] = []
    reached: set[int] = set()
    completed_at = math.inf
    reason = "timeout"
    completed = False
    wall0 = time.perf_counter()
    k = -1
    for k in range(n_steps):
        # --- the main loop: state -> navigation -> autopilot -> safety gate -> plant ---------
        out = nav.step(x, dt)
        u = autopilot.step(x, out.setpoint, dt)
        if not np.isfinite(u).all():  # the gate: never hand JSBSim a NaN
            raise InvalidInputError(f"the autopilot returned {u} at t = {k * dt:.2f} s")
        if observer is not None:
            observer(k * dt, x, u, out, autopilot, dt)
        x_before = x
        x = sim.step(x, u, dt)
        # --- record --------------------------------------------------------------------------
        t = (k + 1) * dt
        states[k], commands[k] = x, u
        sp = out.setpoint
        setpoints[k] = (sp.airspeed_m_s, sp.down_m, sp.course_rad, sp.course_rate_rad_s)
        phase[k] = out.phase.value
        current_seq[k] = out.current_seq
        targets[k] = out.target_ned
        for ev in out.events:
            label = type(ev).__name__ + (f" {ev.seq}" if hasattr(ev, "seq") else "")
            events.append((k * dt, label))
            if isinstance(ev, ItemReached):
                reached.add(ev.seq)
                item = items.get(ev.seq)
                if item is not None and item.command == MavCmd.NAV_WAYPOINT:
                    li = local[ev.seq]
                    radius = item.param2 if item.param2 > 0 else cfg.nav.acceptance_radius_m
                    reaches.append(
                        WaypointReach(
                            seq=ev.seq,
                            t_s=k * dt,
                            distance_m=math.hypot(
                                x_before[S.N] - li.north_m, x_before[S.E] - li.east_m
                            ),
                            acceptance_radius_m=radius,
                            altitude_error_m=float(li.down_m - x_before[S.D]),
                            airspeed_m_s=float(x_before[S.AIRSPEED]),
                        )
                    )
            if isinstance(ev, MissionComplete):
                completed = True
                completed_at = k * dt
        if x[S.AGL] <= 0.0:
            reason = "the aircraft reached the ground"
            break
        if x[S.FUEL] <= 0.0:
            reason = "out of fuel"
            break
        if t >= completed_at + cfg.orbit_after_s:
            reason = "mission complete"
            break
    wall = time.perf_counter() - wall0
    n = k + 1
    st = states[:n]
    cruising = _steady_cruise(st, setpoints[:n], phase[:n], dt, cfg.cruise_window_s)
    vc = setpoints[:n, 0]
    speed_err = np.abs(st[:, S.AIRSPEED] - vc) / vc * 100.0
    waypoints_total = sum(1 for it in mission.items if it.command == MavCmd.NAV_WAYPOINT)
    summary = F16FlightSummary(
        completed=completed and reason == "mission complete",
        reason=reason,
        items_reached=len(reached),
        items_total=len(mission.items),
        waypoints_reached=len({r.seq for r in reaches}),  # a jump's repeats count once
        waypoints_total=waypoints_total,
        sim_time_s=n * dt,
        wall_time_s=wall,
        real_time_factor=n * dt / max(wall, 1e-9),
        max_waypoint_distance_m=max((r.distance_m for r in reaches), default=math.nan),
        max_waypoint_altitude_error_m=max(
            (abs(r.altitude_error_m) for r in reaches), default=math.nan
        ),
        max_cruise_airspeed_error_pct=float(speed_err[cruising].max())
        if cruising.any()
        else math.nan,
        cruise_samples=int(cruising.sum()),
        max_alpha_deg=math.degrees(float(st[:, S.ALPHA].max())),
        max_bank_deg=math.degrees(float(np.abs(st[:, S.PHI]).max())),
        max_nz_g=float(st[:, S.NZ].max()),
        min_nz_g=float(st[:, S.NZ].min()),
        min_height_agl_m=float(st[:, S.AGL].min()),
        max_throttle=float(commands[:n, S.THROTTLE].max()),
        fuel_start_kg=float(sim.initial_state()[S.FUEL]),
        fuel_end_kg=float(st[-1, S.FUEL]),
        fuel_planned_kg=plan.fuel_needed_kg,
        jumps=tuple(sorted(nav.jumps.items())),
    )
    return F16FlightResult(
        summary=summary,
        t=np.arange(1, n + 1) * dt,
        states=st,
        commands=commands[:n],
        setpoints=setpoints[:n],
        phase=phase[:n],
        current_seq=current_seq[:n],
        targets=targets[:n],
        cruising=cruising,
        reaches=tuple(reaches),
        events=tuple(events),
    )


def _steady_cruise(states, setpoints, phase, dt: float, window_s: float) -> np.ndarray:
    """Samples of steady cruise: on a leg, the airspeed and altitude setpoints unchanged for
    ``window_s``, within 3 m of the altitude setpoint, wings level (|bank| < 5 deg)."""
    n = len(states)
    w = max(1, round(window_s / dt))
    steady = np.zeros(n, dtype=bool)
    same_since = 0
    for k in range(n):
        if k and (setpoints[k, 0] != setpoints[k - 1, 0] or setpoints[k, 1] != setpoints[k - 1, 1]):
            same_since = k
        steady[k] = k - same_since >= w
    on_leg = phase == F16NavPhase.LEG.value
    level = np.abs(states[:, S.PHI]) < math.radians(5.0)
    at_alt = np.abs(states[:, S.D] - setpoints[:, 1]) < 3.0
    return steady & on_leg & level & at_alt
