"""In-process flight: simulator + navigator + controller in one loop, no sockets.

The same loop the MAVLink runtime runs, with direct calls: read state, navigator, controller
(its allocation inside), safety gate, plant. Used by ``uautopilot fly``, the tests and the
benchmarks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mavlink_bridge.hil.messages import measure
from mavlink_bridge.hil.quadrotor import measure_actuators
from sim.quadrotor import QuadrotorSim, WindModel
from uautopilot.errors import InvalidInputError
from uautopilot.mission.metrics import FlightSummary, nominal_duration_s, summarise
from uautopilot.mission.model import Mission
from uautopilot.vehicles.events import ItemReached, MissionComplete
from uautopilot.vehicles.quadrotor.dynamics import POS
from uautopilot.vehicles.quadrotor.navigator import NavigatorParams, NavPhase
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.vehicles.quadrotor.stack import QuadrotorStack


@dataclass(frozen=True)
class FlightConfig:
    """How to fly: rates, the true plant, the controller's belief, weather, time limit.

    plant_params: the simulated vehicle (may differ from controller_params: mismatch).
    timeout_s: simulated-time limit, or None for 3x the mission's nominal duration + 60 s.
    sensor_noise_std: None (the state as the link reports it, exactly) or 12 standard
    deviations (state units) of white Gaussian noise added to the state the flight stack reads,
    drawn from ``default_rng(sensor_noise_seed)`` (the campaigns' ``noise`` dispersion).
    """

    control_hz: float = 250.0
    physics_hz: float = 1000.0
    plant_params: QuadrotorParams = THESIS_QUADROTOR
    controller_params: QuadrotorParams = THESIS_QUADROTOR
    wind: WindModel | None = None
    navigator: NavigatorParams = field(default_factory=NavigatorParams)
    timeout_s: float | None = None
    sensor_noise_std: tuple[float, ...] | None = None
    sensor_noise_seed: int = 0

    def __post_init__(self) -> None:
        if self.sensor_noise_std is not None:
            std = np.asarray(self.sensor_noise_std, dtype=float)
            if std.shape != (12,) or not np.all(np.isfinite(std)) or np.any(std < 0.0):
                raise InvalidInputError(
                    f"sensor_noise_std = {self.sensor_noise_std!r}: give 12 finite numbers >= 0 "
                    "(one per state: position, velocity, angles, rates)"
                )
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
    limits: np.ndarray  # (K, 3) tilt, acceleration, velocity limit bound: 1.0 / 0.0 / NaN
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
    return nominal_duration_s(mission, nav.cruise_speed_m_s) + 60.0


#: steps the in-process record holds before it first grows (~16 s of flight at 250 Hz)
_FIRST_CAPACITY = 4096


class _Record:
    """The per-step arrays of an in-process flight, doubled when full; with ``n``, of a batch
    of n vehicles (step, vehicle, ...; ``sim.batch``)."""

    _FIELDS = (
        ("states", (12,), float),
        ("commands", (4,), float),
        ("setpoints", (3,), float),
        ("saturated", (), bool),
        ("limits", (3,), float),
        ("cruising", (), bool),
        ("item_index", (), int),
    )

    def __init__(self, capacity: int, n: int | None = None):
        self.capacity = max(int(capacity), 1)
        self._lead = () if n is None else (n,)
        for name, shape, dtype in self._FIELDS:
            setattr(self, name, np.zeros((self.capacity, *self._lead, *shape), dtype=dtype))

    def grow(self) -> None:
        new = 2 * self.capacity
        for name, shape, dtype in self._FIELDS:
            bigger = np.zeros((new, *self._lead, *shape), dtype=dtype)
            bigger[: self.capacity] = getattr(self, name)
            setattr(self, name, bigger)
        self.capacity = new


def fly_mission(
    mission: Mission, config: FlightConfig | None = None, controller=None, observer=None
) -> FlightResult:
    """Fly ``mission`` from the ground at home; ``controller`` defaults to the U-state-space
    cascade built from ``config.controller_params`` (any ``step(state, setpoint, dt) -> u``).

    The loop is the MAVLink runtime's (``mavlink_bridge.runtime``) with direct calls: the same
    flight stack (``QuadrotorStack``: guidance, controller, motor gate), the state as the
    simulator link reports it (``hil.messages.measure``: float32) and the command as the
    simulator applies it (``hil.quadrotor.measure_actuators``), so an in-process flight and a SITL
    flight over MAVLink are the same simulation.
    ``observer(t, state, u, guidance_output, controller, dt)``, if given, is called each step
    after the controller (``mavlink_bridge.dashboard.flight_recording`` records a flight with it).
    """
    cfg = config if config is not None else FlightConfig()
    dt = cfg.dt
    stack = QuadrotorStack(
        mission.home,
        dt,
        params=cfg.controller_params,
        navigator=cfg.navigator,
        controller=controller,
    )
    controller = stack.controller
    guidance = stack.guidance
    plant = QuadrotorSim(cfg.plant_params, substeps=cfg.substeps, ground_z_m=0.0, wind=cfg.wind)
    stack.validate(mission)  # PX4's feasibility checks (and the plan's fence), as the upload
    guidance.set_mission(mission)
    guidance.set_rally_points(mission.rally_points)  # RTL lands at the nearest (a .plan's)
    timeout = (
        cfg.timeout_s
        if cfg.timeout_s is not None
        else 3.0 * _nominal_duration(mission, cfg.navigator)
    )
    n_steps = math.ceil(timeout / dt)
    # the record grows with the flight (doubling), so memory follows the flight's real length,
    # not its timeout: arrays sized for 3x the nominal duration of a 1,000 km mission (or for
    # --timeout 1e7) asked numpy for 66.9 GiB before the first step
    rec = _Record(min(n_steps, _FIRST_CAPACITY))
    events: list[tuple[float, str]] = []
    reached: list[int] = []

    x = np.zeros(12)
    noise_std = None if cfg.sensor_noise_std is None else np.asarray(cfg.sensor_noise_std)
    noise_rng = np.random.default_rng(cfg.sensor_noise_seed)
    takeoff_t = math.nan
    completed = False
    reason = "timeout"
    k = -1
    for k in range(n_steps):
        # --- the main loop: state -> flight stack (guidance, controller, gate) -> plant ------
        t = k * dt
        if noise_std is None:
            y = measure(x)  # the state as the vehicle link reports it
        else:  # a noisy sensor, rounded as the link carries it
            y = measure(x + noise_std * noise_rng.standard_normal(12))
        if k == 1:  # the ground station arms and starts the mission (after a first state)
            for ok, why in (guidance.can_arm(False), guidance.start_mission()):
                if not ok:
                    raise InvalidInputError(f"the mission cannot start: {why}")
            guidance.set_armed(True)
            events.append((t, "armed"))
        u, g = stack.step(y, dt)
        flying = stack.flying
        if flying and math.isnan(takeoff_t):
            takeoff_t = t
        u = measure_actuators(u)
        if observer is not None:
            observer(t, y, u, g, controller, dt)
        x = plant.step(x, u, dt)
        # --- record --------------------------------------------------------------------------
        if k == rec.capacity:
            rec.grow()
        rec.states[k], rec.commands[k] = x, u
        rec.setpoints[k] = g.setpoint.position_ned if g.setpoint is not None else y[POS]
        rec.saturated[k] = stack.saturated(u)
        rec.limits[k] = stack.limit_flags(g)
        rec.cruising[k] = g.phase == NavPhase.CRUISE
        rec.item_index[k] = -1 if g.mission_seq is None else g.mission_seq
        for ev in g.events:
            if isinstance(ev, ItemReached):
                reached.append(ev.seq)
            label = type(ev).__name__ + (f" {ev.seq}" if hasattr(ev, "seq") else "")
            events.append((t + dt, label))
        if not np.isfinite(x).all():
            reason = "state became NaN or Inf"
            break
        if any(isinstance(ev, MissionComplete) for ev in g.events):
            completed = True
            reason = "mission complete"
            break
    n = k + 1
    states, commands, setpoints = rec.states, rec.commands, rec.setpoints
    saturated, cruising, item_index = rec.saturated, rec.cruising, rec.item_index
    summary = summarise(
        states=states[:n],
        commands=commands[:n],
        setpoints=setpoints[:n],
        saturated=saturated[:n],
        cruising=cruising[:n],
        item_index=item_index[:n],
        dt=dt,
        reached=reached,
        items_total=len(mission.items),
        completed=completed,
        reason=reason,
        takeoff_time_s=takeoff_t,
        limits=rec.limits[:n],
        record=guidance.mission_record,
        mission=mission,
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
        limits=rec.limits[:n],
        events=tuple(events),
    )
