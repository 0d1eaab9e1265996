"""In-process flight: simulator + navigator + controller in one loop, no sockets.

The same loop the MAVLink runtime runs, with direct calls: read state, navigator, controller
(its allocation inside), safety gate, plant. Used by ``uautopilot fly``, the tests and the
benchmarks.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from sim.quadrotor import QuadrotorSim, WindModel
from uautopilot.errors import InvalidInputError
from uautopilot.flight_metrics import (
    FlightSummary,
    cross_track_errors,
    settle_time,
    straight_legs,
    tilt_deg,
)
from uautopilot.mission import Mission, to_local
from uautopilot.navigator import (
    ItemReached,
    MissionComplete,
    Navigator,
    NavigatorParams,
    NavPhase,
    VehicleStateNed,
)
from uautopilot.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.quadrotor.dynamics import ATT, POS, PSI, VEL
from uautopilot.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams


@dataclass(frozen=True)
class FlightConfig:
    """How to fly: rates, the true plant, the controller's belief, weather, time limit.

    plant_params: the simulated vehicle (may differ from controller_params: mismatch).
    timeout_s: simulated-time limit, or None for 3x the mission's nominal duration + 60 s.
    """

    control_hz: float = 250.0
    physics_hz: float = 1000.0
    plant_params: QuadrotorParams = THESIS_QUADROTOR
    controller_params: QuadrotorParams = THESIS_QUADROTOR
    wind: WindModel | None = None
    navigator: NavigatorParams = field(default_factory=NavigatorParams)
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("control_hz", "physics_hz"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} = {value!r}: give a rate in Hz > 0")
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise InvalidInputError(
                f"physics_hz = {self.physics_hz} must be a whole multiple of control_hz = "
                f"{self.control_hz} (e.g. 1000 and 250)"
            )

    @property
    def dt(self) -> float:
        return 1.0 / self.control_hz

    @property
    def substeps(self) -> int:
        return round(self.physics_hz / self.control_hz)


@dataclass(frozen=True)
class FlightResult:
    """The summary and the recorded arrays (one row per control step)."""

    summary: FlightSummary
    t: np.ndarray  # (K,) s
    states: np.ndarray  # (K, 12) state after the step
    commands: np.ndarray  # (K, 4) V^2
    setpoints: np.ndarray  # (K, 3) NED m
    saturated: np.ndarray  # (K,) bool
    cruising: np.ndarray  # (K,) bool: the navigator was flying a leg
    item_index: np.ndarray  # (K,) index of the navigator's current item
    events: tuple[tuple[float, str], ...]

    def save(self, path: str) -> None:
        """Write the trajectory as .npz or .csv (by extension)."""
        if path.endswith(".npz"):
            np.savez(
                path,
                t=self.t,
                states=self.states,
                commands=self.commands,
                setpoints=self.setpoints,
                saturated=self.saturated,
            )
        elif path.endswith(".csv"):
            names = "t,x,y,z,vx,vy,vz,phi,theta,psi,p,q,r,u1,u2,u3,u4,sp_x,sp_y,sp_z,saturated"
            table = np.column_stack(
                [self.t, self.states, self.commands, self.setpoints, self.saturated]
            )
            np.savetxt(path, table, delimiter=",", header=names, comments="", fmt="%.9g")
        else:
            raise InvalidInputError(f"{path}: trajectory files are .csv or .npz")


def _nominal_duration(mission: Mission, nav: NavigatorParams) -> float:
    local = to_local(mission)
    pts = [np.zeros(3)]
    total_hold = 0.0
    for li in local.items:
        if li.north_m is not None and li.east_m is not None:
            pts.append(np.array([li.north_m, li.east_m, li.down_m or pts[-1][2]]))
        total_hold += max(li.item.param1, 0.0) if li.command in (16, 19) else 0.0
    path = sum(float(np.linalg.norm(b - a)) for a, b in itertools.pairwise(pts))
    return path / nav.cruise_speed_m_s + total_hold + 60.0


def _saturated(controller, u: np.ndarray, armed: bool) -> bool:
    """Did the controller's allocation change its command this step?

    The cascade says so without building its step record; another controller through its
    ``last.allocation`` if it has one; otherwise: a motor at a limit of the box while armed.
    """
    if isinstance(controller, QuadrotorCascade) and controller.last_saturated is not None:
        return controller.last_saturated
    alloc = getattr(getattr(controller, "last", None), "allocation", None)
    if alloc is not None:
        return bool(np.any(alloc.saturated))
    return bool(np.any((u <= 0.0) | (u >= 100.0)) and armed)


def fly_mission(
    mission: Mission, config: FlightConfig | None = None, controller=None
) -> FlightResult:
    """Fly ``mission`` from the ground at home; ``controller`` defaults to the U-state-space
    cascade built from ``config.controller_params`` (any ``step(state, setpoint, dt) -> u``)."""
    cfg = config if config is not None else FlightConfig()
    dt = cfg.dt
    if controller is None:
        controller = QuadrotorCascade(cfg.controller_params, CascadeGains(dt=dt))
    plant = QuadrotorSim(cfg.plant_params, substeps=cfg.substeps, ground_z_m=0.0, wind=cfg.wind)
    nav = Navigator(to_local(mission), cfg.navigator)
    timeout = (
        cfg.timeout_s
        if cfg.timeout_s is not None
        else 3.0 * _nominal_duration(mission, cfg.navigator)
    )
    n_steps = math.ceil(timeout / dt)
    n_items = len(mission.items)

    states = np.zeros((n_steps, 12))
    commands = np.zeros((n_steps, 4))
    setpoints = np.zeros((n_steps, 3))
    saturated = np.zeros(n_steps, dtype=bool)
    cruising = np.zeros(n_steps, dtype=bool)
    item_index = np.zeros(n_steps, dtype=int)
    events: list[tuple[float, str]] = []
    reached: set[int] = set()

    x = np.zeros(12)
    armed = False
    takeoff_t = math.nan
    completed = False
    reason = "timeout"
    k = -1
    for k in range(n_steps):
        # --- the main loop: state -> navigator -> controller -> safety gate -> plant ----------
        t = k * dt
        view = VehicleStateNed(x[POS], x[VEL], float(x[PSI]), landed=None, armed=armed)
        out = nav.step(view, dt)
        if out.arm_request and not out.disarm_request and not armed:
            armed = True
            takeoff_t = t
            events.append((t, "armed"))
        u = controller.step(x, out.setpoint, dt) if armed else np.zeros(4)
        if out.disarm_request:
            armed = False
            u = np.zeros(4)
        x = plant.step(x, u, dt)
        # --- record --------------------------------------------------------------------------
        states[k], commands[k], setpoints[k] = x, u, out.setpoint.position_ned
        saturated[k] = _saturated(controller, u, armed)
        cruising[k] = out.phase == NavPhase.CRUISE
        item_index[k] = out.item_index
        for ev in out.events:
            if isinstance(ev, ItemReached):
                reached.add(ev.seq)
            label = type(ev).__name__ + (f" {ev.seq}" if hasattr(ev, "seq") else "")
            events.append((t + dt, label))
        if not np.isfinite(x).all():
            reason = "state became NaN or Inf"
            break
        if any(isinstance(ev, MissionComplete) for ev in out.events):
            completed = True
            reason = "mission complete"
            break
    n = k + 1
    pos = states[:n, POS]
    legs = straight_legs(cruising[:n], item_index[:n], setpoints[:n])
    xt = cross_track_errors(pos, setpoints[:n], legs)
    flying = commands[:n].any(axis=1)
    summary = FlightSummary(
        completed=completed,
        reason=reason,
        items_reached=len(reached),
        items_total=n_items,
        flight_time_s=(n * dt - takeoff_t) if math.isfinite(takeoff_t) else 0.0,
        sim_time_s=n * dt,
        cross_track_rms_m=float(np.sqrt(np.mean(xt**2))) if xt.size else math.nan,
        cross_track_max_m=float(xt.max()) if xt.size else math.nan,
        max_tilt_deg=float(tilt_deg(states[:n, ATT]).max()),
        saturation_share=float(saturated[:n][flying].mean()) if flying.any() else 0.0,
        u_min_v2=float(commands[:n][flying].min()) if flying.any() else 0.0,
        u_max_v2=float(commands[:n][flying].max()) if flying.any() else 0.0,
        settle_time_s=settle_time(pos, setpoints[:n], legs, dt),
    )
    return FlightResult(
        summary=summary,
        t=np.arange(1, n + 1) * dt,
        states=states[:n],
        commands=commands[:n],
        setpoints=setpoints[:n],
        saturated=saturated[:n],
        cruising=cruising[:n],
        item_index=item_index[:n],
        events=tuple(events),
    )
