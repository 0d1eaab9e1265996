"""The offboard autopilot runtime: one loop, on simulation time, spoken to only over MAVLink.

Each step of the lockstep simulator (``sim.server``):

1. receive the vehicle state (ODOMETRY) from the simulator link;
2. serve the ground stations: commands, mission protocol, parameters, offboard setpoints,
   failsafe, telemetry (``GroundStationEndpoint``; none of its pieces reads a clock: simulation
   and wall time are passed in);
3. guidance: what the ground station asked -> a position setpoint
   (``uautopilot.vehicles.quadrotor.guidance``:
   the navigator for missions, holds, takeoff, land, RTL, offboard);
4. controller: the U-state-space cascade and its torque-priority allocation -> four V^2;
5. safety gate: motors off unless armed and a setpoint is being flown;
6. send HIL_ACTUATOR_CONTROLS for this step, then report what happened.

Steps 1 and 3-6 are the vehicle's: a flight stack (``RuntimeConfig.vehicle``) turns the
simulator's step into the vehicle's state, and ``step(state, dt, offboard) -> (command,
guidance output)`` runs its guidance, controller and gate. ``QuadrotorStack`` (here) is the
quadrotor's guidance and U-state-space cascade; ``mavlink_bridge.f16_stack.F16Stack`` is the
F-16's navigator and autopilot (HEARTBEAT MAV_TYPE_FIXED_WING, missions checked at upload
with ``check_f16_mission``). The stack's ``guidance`` is the commander's ``Vehicle``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from mavlink_bridge.f16_stack import F16Stack
from mavlink_bridge.gcs.commander import Commander
from mavlink_bridge.gcs.endpoint import DEFAULT_GCS_URLS, GroundStationEndpoint
from mavlink_bridge.gcs.failsafe import FailsafeAction, GcsFailsafe, GcsLinkLost, GcsLinkRegained
from mavlink_bridge.gcs.mission_protocol import MissionProtocol
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.offboard import OffboardReceiver
from mavlink_bridge.gcs.parameters import (
    DataLinkLossAction,
    ParameterTable,
    default_specs,
    to_cascade_gains,
    to_navigator_params,
)
from mavlink_bridge.gcs.telemetry import Telemetry, VehicleSnapshot, statustext
from mavlink_bridge.link import LinkError, LossModel, mavlink
from mavlink_bridge.sim_link import SimulatorLink, SimulatorLinkError
from mavlink_bridge.tlog import TlogWriter
from uautopilot.errors import DesignError, InvalidInputError, UAutopilotError
from uautopilot.mission.model import HomePosition
from uautopilot.vehicles.events import (
    CurrentItemChanged,
    ItemReached,
    MissionComplete,
    MissionState,
    ModeChanged,
)
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.vehicles.quadrotor.guidance import Guidance
from uautopilot.vehicles.quadrotor.navigator import NavigatorParams, NavPhase
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

#: PX4 SITL's default home (Zurich), the simulator's default too.
DEFAULT_HOME = HomePosition(47.397742, 8.545594, 488.0)
_ACTIONS = {
    DataLinkLossAction.DISABLED: FailsafeAction.NONE,
    DataLinkLossAction.HOLD: FailsafeAction.HOLD,
    DataLinkLossAction.RETURN: FailsafeAction.RETURN,
    DataLinkLossAction.LAND: FailsafeAction.LAND,
}


@dataclass(frozen=True)
class RuntimeConfig:
    """Where to connect and how to fly. Every address is configurable."""

    sim_url: str = "tcp:127.0.0.1:4560"
    gcs_urls: tuple[str, ...] = DEFAULT_GCS_URLS
    home: HomePosition = DEFAULT_HOME
    control_hz: float = 250.0
    sim_timeout_s: float = 2.0
    connect_timeout_s: float = 10.0
    controller_params: QuadrotorParams = THESIS_QUADROTOR
    navigator: NavigatorParams = field(default_factory=NavigatorParams)
    tlog_path: str | None = None
    record_path: str | None = None
    rrd_path: str | None = None  # rerun recording of the controller's internals (quadrotor)
    duration_s: float | None = None
    #: test option: drop this fraction of the ground-station frames each way (seeded)
    gcs_loss: float = 0.0
    gcs_loss_seed: int = 0
    #: "quadrotor" (the thesis quadrotor) or "f16" (JSBSim's F-16, airborne; control_hz 100)
    vehicle: str = "quadrotor"

    def __post_init__(self) -> None:
        if self.vehicle not in VEHICLES:
            raise InvalidInputError(
                f"vehicle = {self.vehicle!r}: give one of {', '.join(VEHICLES)}"
            )


VEHICLES = ("quadrotor", "f16")


class QuadrotorStack:
    """The quadrotor's flight stack: guidance (the commander's Vehicle), the U-state-space
    cascade with its torque-priority allocation, and the motor gate."""

    n_command = 4
    mav_type = mavlink.MAV_TYPE_QUADROTOR

    def __init__(self, cfg: RuntimeConfig, dt: float):
        self._cfg = cfg
        self._nav_base = cfg.navigator
        self.gains_base = CascadeGains(dt=dt)
        self.controller = QuadrotorCascade(cfg.controller_params, self.gains_base)
        self.guidance = Guidance(cfg.home, cfg.navigator)
        self._was_flying = False
        self._flying = False
        self._zeros = np.zeros(4)

    validate = None  # missions are checked by uautopilot.mission.model alone

    def state_of(self, step) -> np.ndarray:
        return step.state

    def step(self, x: np.ndarray, dt: float, offboard) -> tuple[np.ndarray, object]:
        g = self.guidance.step(x, dt, offboard)  # 3. guidance
        flying = g.armed and g.setpoint is not None
        if flying and not self._was_flying:
            self.controller.reset()
        self._was_flying = self._flying = flying
        u = self.controller.step(x, g.setpoint, dt) if flying else self._zeros  # 4.
        return self._gate(u, g.armed, flying), g  # 5. safety gate

    def _gate(self, u: np.ndarray, armed: bool, flying: bool) -> np.ndarray:
        if not (armed and flying):
            return np.zeros(4)
        if len(u) == 4:  # the common case without numpy calls: all four within [0, 100]
            a, b, c, d = u.tolist()
            if 0.0 <= a <= 100.0 and 0.0 <= b <= 100.0 and 0.0 <= c <= 100.0 and 0.0 <= d <= 100.0:
                return u.copy()  # what np.clip returns for it (-0.0 stays -0.0); NaN fails
        if not np.all(np.isfinite(u)):
            return np.zeros(4)
        return np.clip(u, 0.0, 100.0)

    def apply_params(self, values) -> list:
        self.guidance.set_navigator_params(to_navigator_params(values, self._nav_base))
        gains = to_cascade_gains(values, self.gains_base)
        if gains != self.controller.gains:
            try:
                self.controller = QuadrotorCascade(self._cfg.controller_params, gains)
            except DesignError as exc:
                return statustext(mavlink.MAV_SEVERITY_ERROR, f"controller not changed: {exc}")
        return []

    def snapshot_u(self, u: np.ndarray) -> np.ndarray:
        return u

    def attitude_target(self):
        """For ATTITUDE_TARGET: a callable reading the cascade's desired attitude and rates of
        its last step (built only when telemetry sends it), or None when not flying."""
        return _cascade_target(self.controller) if self._flying else None

    def send_actuators(self, sim: SimulatorLink, u: np.ndarray, time_usec: int, armed: bool):
        sim.send_actuators(u, time_usec, armed)

    def record_row(self, g, x: np.ndarray) -> tuple:
        sp = g.setpoint.position_ned if g.setpoint is not None else x[:3]
        return sp, g.phase == NavPhase.CRUISE, self._flying and self.controller.last_saturated


def _cascade_target(controller: QuadrotorCascade):
    def read() -> tuple[float, ...]:
        last = controller.last
        return (
            *(float(v) for v in last.attitude_desired[0]),
            *(float(v) for v in last.rate_desired[0]),
        )

    return read


class _Vehicle:
    """The commander's Vehicle: the guidance, with the wire numbering of the mission protocol."""

    def __init__(self, guidance: Guidance, missions: MissionProtocol):
        self._g = guidance
        self._m = missions

    def __getattr__(self, name):
        return getattr(self._g, name)

    def set_mission_current(self, seq: int) -> tuple[bool, str]:
        try:
            item_seq = self._m.from_wire_seq(seq)
        except InvalidInputError as exc:  # no such item (or no mission): refused, not a crash
            return False, str(exc)
        return self._g.set_mission_current(item_seq)


class AutopilotRuntime:
    """The offboard autopilot: a simulator link, a ground-station endpoint and the one loop."""

    def __init__(self, config: RuntimeConfig | None = None):
        self.config = cfg = config if config is not None else RuntimeConfig()
        self.dt = 1.0 / cfg.control_hz
        self.stack: QuadrotorStack | F16Stack
        if cfg.vehicle == "f16":
            self.stack = F16Stack(cfg.home, self.dt)
        else:
            self.stack = QuadrotorStack(cfg, self.dt)
        self.missions = MissionProtocol(home=cfg.home, validator=self.stack.validate)
        self.params = ParameterTable(default_specs(cfg.navigator, CascadeGains(dt=self.dt)))
        self.telemetry = Telemetry(vehicle_type=self.stack.mav_type)
        self.offboard = OffboardReceiver(home=cfg.home)
        self.failsafe = GcsFailsafe()
        self.commander = Commander(
            _Vehicle(self.guidance, self.missions), self.telemetry, self.offboard
        )
        self._apply_params(self.params.take_changes())
        self._tlog = TlogWriter(cfg.tlog_path) if cfg.tlog_path else None
        self._controller_log = None
        if cfg.rrd_path is not None and cfg.vehicle == "quadrotor":
            from mavlink_bridge.dashboard import ControllerLog, blueprint, new_recording

            self._controller_rec = new_recording("uautopilot_controller")
            self._controller_rec.save(cfg.rrd_path)
            self._controller_rec.send_blueprint(blueprint(controller=True), make_active=True)
            self._controller_log = ControllerLog(self._controller_rec)
        self.endpoint = GroundStationEndpoint.open(
            cfg.gcs_urls,
            [
                self.commander,
                self.telemetry,
                self.missions,
                self.params,
                self.offboard,
                self.failsafe,
            ],
            tlog=self._tlog,
            loss=LossModel(cfg.gcs_loss, cfg.gcs_loss_seed) if cfg.gcs_loss else None,
        )
        self.sim = SimulatorLink(
            cfg.sim_url, cfg.sim_timeout_s, connect_timeout_s=cfg.connect_timeout_s, home=cfg.home
        )
        self._mission_version = self.missions.mission_version
        self._record: dict[str, list] = {
            k: []
            for k in (
                "time_usec",
                "state",
                "u",
                "setpoint",
                "cruising",
                "mission_seq",
                "saturated",
                "armed",
            )
        }
        self.reached: list[int] = []
        self.reached_usec: list[int] = []  # the time_usec of the state each item was reached at
        self.steps = 0
        self._time_usec = 0

    @property
    def guidance(self):
        """The flight stack's guidance: the commander's Vehicle."""
        return self.stack.guidance

    @property
    def controller(self):
        """The quadrotor's cascade (QuadrotorStack) or the F-16's autopilot."""
        return self.stack.controller

    # --- the loop ------------------------------------------------------------------------------

    def run(self) -> None:
        """Fly until the simulator goes away, ``duration_s`` of sim time, or an interrupt."""
        cfg = self.config
        self.sim.connect()
        stack = self.stack
        while True:
            step = self.sim.receive_state()  # 1. state
            t_sim, t_wall, x = step.time_s, time.monotonic(), stack.state_of(step)
            self._time_usec = step.time_usec
            self.endpoint.poll(t_sim, t_wall)  # 2. ground stations
            out = self._sync()
            u, g = stack.step(x, self.dt, self.offboard.setpoint)  # 3.-5. guidance, control, gate
            stack.send_actuators(self.sim, u, step.time_usec, g.armed)  # 6. actuators
            out += self._report(g)
            self.telemetry.update(self._snapshot(t_sim, x, u, g))
            self.endpoint.send(out)
            self._log(step.time_usec, x, u, g)
            self.steps += 1
            if cfg.duration_s is not None and t_sim >= cfg.duration_s:
                return

    # --- keeping the pieces in step ------------------------------------------------------------

    def _sync(self) -> list:
        out: list = []
        changes = self.params.take_changes()
        if changes:
            out += self._apply_params(changes)
        if self.missions.mission_version != self._mission_version:
            self._mission_version = self.missions.mission_version
            self.guidance.set_mission(self.missions.active_mission)
        seq = self.missions.take_requested_current()  # already an item number (1..N)
        if seq is not None:
            ok, reason = self.guidance.set_mission_current(seq)
            if not ok:
                out += statustext(mavlink.MAV_SEVERITY_WARNING, reason)
        for ev in self.failsafe.take_events():
            if isinstance(ev, GcsLinkLost):
                out += self.commander.apply_failsafe(ev.action)
            elif isinstance(ev, GcsLinkRegained):
                out += self.commander.clear_failsafe()
        return out

    def _apply_params(self, changes) -> list:
        values = self.params.values
        self.offboard.loss_timeout_s = float(values["COM_OF_LOSS_T"])
        self.failsafe.timeout_s = float(values["COM_DL_LOSS_T"])
        self.failsafe.action = _ACTIONS[DataLinkLossAction(int(values["NAV_DLL_ACT"]))]
        return self.stack.apply_params(values)

    def _report(self, g) -> list:
        out: list = []
        for ev in g.events:
            if isinstance(ev, ItemReached):
                self.reached.append(ev.seq)
                self.reached_usec.append(self._time_usec)
                out.append(self.missions.item_reached_msg(ev.seq))
            elif isinstance(ev, CurrentItemChanged):  # state and mode as telemetry reports them
                mode = 1 if self.commander.mode is FlightMode.MISSION else 2
                out.append(self.missions.mission_current_msg(ev.seq, g.mission_state, mode))
            elif isinstance(ev, MissionComplete):
                out += statustext(mavlink.MAV_SEVERITY_INFO, "mission complete")
            elif isinstance(ev, ModeChanged):
                out += self.commander.notify_mode(FlightMode[ev.mode.name], ev.reason)
        if not g.armed and self.commander.armed:
            out += self.commander.notify_armed(False, "landed: disarmed")
        return out

    def _snapshot(self, t_sim: float, x: np.ndarray, u: np.ndarray, g) -> VehicleSnapshot:
        mission = self.guidance.mission
        seq = g.mission_seq
        return VehicleSnapshot(
            sim_time_s=t_sim,
            state=x[:12],
            home=self.config.home,
            armed=self.commander.armed,
            mode=self.commander.mode,
            landed_state=int(g.landed_state),
            u_v2=self.stack.snapshot_u(u),
            mission_current=self.missions.to_wire_seq(seq) if seq is not None else 0,
            mission_total=len(mission.items) if mission is not None else 0,
            mission_state=int(g.mission_state if mission is not None else MissionState.NO_MISSION),
            failsafe=self.commander.failsafe,
            setpoint=sp
            if isinstance(sp := getattr(g, "setpoint", None), PositionSetpointNed)
            else None,
            attitude_target=target()
            if (target := getattr(self.stack, "attitude_target", None))
            else None,
            alpha_deg=alpha(x) if (alpha := getattr(self.stack, "alpha_deg", None)) else None,
        )

    def _log(self, time_usec: int, x, u, g) -> None:
        if self._controller_log is not None and getattr(self.stack, "_flying", False):
            self._controller_log.log(time_usec * 1e-6, self.stack.controller.last, x, self.dt)
        if self.config.record_path is None:
            return
        r = self._record
        setpoint, cruising, saturated = self.stack.record_row(g, x)
        r["time_usec"].append(time_usec)
        r["state"].append(x)
        r["u"].append(u)
        r["setpoint"].append(setpoint)
        r["cruising"].append(cruising)
        r["mission_seq"].append(-1 if g.mission_seq is None else g.mission_seq)
        r["saturated"].append(saturated)
        r["armed"].append(g.armed)

    def close(self) -> None:
        """Write the record, close the links and the log."""
        if self.config.record_path is not None:
            r = self._record
            np.savez(
                self.config.record_path,
                **{k: np.array(v) for k, v in r.items()},
                reached=np.array(self.reached, dtype=int),
                reached_usec=np.array(self.reached_usec, dtype=np.int64),
            )
        if self._controller_log is not None:
            self._controller_log.flush()
            self._controller_rec.flush()
        self.sim.close()
        self.endpoint.close()
        if self._tlog is not None:
            self._tlog.close()


# --- uautopilot run --------------------------------------------------------------------------


def _home(text: str) -> HomePosition:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
        return HomePosition(lat, lon, alt)
    except (ValueError, UAutopilotError) as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: give LAT,LON,ALT_AMSL_M ({exc})") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uautopilot run",
        description="The offboard autopilot: connects to the simulator (`uautopilot sim`) "
        "and serves ground stations over MAVLink (UDP to 127.0.0.1:14550 and :14540, "
        "answering whoever talks to it).",
    )
    p.add_argument("--sim", default="tcp:127.0.0.1:4560", help="simulator link URL")
    p.add_argument(
        "--gcs",
        action="append",
        default=None,
        metavar="URL",
        help="ground-station link (repeatable; default udpout:127.0.0.1:14550 "
        "and udpout:127.0.0.1:14540)",
    )
    p.add_argument(
        "--home",
        type=_home,
        default=DEFAULT_HOME,
        help="home LAT,LON,ALT_AMSL_M (must be the simulator's)",
    )
    p.add_argument(
        "--vehicle",
        choices=VEHICLES,
        default="quadrotor",
        help="the vehicle the simulator flies (`uautopilot sim --vehicle`): quadrotor or f16",
    )
    p.add_argument(
        "--rate-hz", type=float, default=None, help="control rate (quadrotor 250 Hz, F-16 100 Hz)"
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=2.0,
        help="seconds without a simulator state before giving up (2)",
    )
    p.add_argument("--tlog", default=None, metavar="FILE.tlog", help="MAVLink telemetry log")
    p.add_argument(
        "--record",
        default=None,
        metavar="FILE.npz",
        help="write the per-step record (state, command, setpoint) at the end",
    )
    p.add_argument(
        "--rrd",
        default=None,
        metavar="FILE.rrd",
        help="record the U-state-space controller's internals each step for rerun (quadrotor)",
    )
    p.add_argument("--duration", type=float, default=None, help="stop after this sim time (s)")
    return p


class _Stopped(Exception):
    """SIGTERM: the process was asked to stop (by `uautopilot sitl` at the end of a flight)."""


def _stop(signum, frame) -> None:
    raise _Stopped


def main(argv: list[str] | None = None) -> int:
    """``uautopilot run``: 0 at --duration, 1 when the simulator stops or closes, 2 bad input."""
    args = build_parser().parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _stop)  # stop cleanly (and write --record)
    try:
        config = RuntimeConfig(
            sim_url=args.sim,
            gcs_urls=tuple(args.gcs) if args.gcs else DEFAULT_GCS_URLS,
            home=args.home,
            control_hz=args.rate_hz
            if args.rate_hz is not None
            else (100.0 if args.vehicle == "f16" else 250.0),
            vehicle=args.vehicle,
            sim_timeout_s=args.timeout,
            tlog_path=args.tlog,
            record_path=args.record,
            rrd_path=args.rrd,
            duration_s=args.duration,
        )
        runtime = AutopilotRuntime(config)
    except (UAutopilotError, LinkError, OSError) as exc:
        print(f"uautopilot run: {exc}", file=sys.stderr)
        return 2
    status = 0
    try:
        print(f"autopilot: connecting to the simulator at {args.sim}", flush=True)
        runtime.run()
    except SimulatorLinkError as exc:
        print(f"uautopilot run: {exc}", file=sys.stderr)
        status = 1
    except _Stopped:
        status = 0
    except KeyboardInterrupt:
        status = 130
    finally:
        runtime.close()
    return status
