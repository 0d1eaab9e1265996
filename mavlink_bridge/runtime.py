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

Steps 1 and 3-6 are the vehicle's (``RuntimeConfig.vehicle``, a name of
``uautopilot.vehicles.registry``): its HIL codec (``mavlink_bridge.hil.vehicles``) turns the
simulator's step into the vehicle's state and the command into HIL_ACTUATOR_CONTROLS, and its
flight stack (``uautopilot.vehicles.stack``) runs guidance, controller and gate in
``step(state, dt, offboard) -> (command, guidance output)``: the quadrotor's guidance and
U-state-space cascade, or the F-16's navigator and autopilot (HEARTBEAT MAV_TYPE_FIXED_WING,
missions checked at upload with ``check_f16_mission``). The stack's ``guidance`` is the
commander's ``Vehicle``. ``uautopilot run`` (``uautopilot.cli.run``) is the command line.

Geofence (``uautopilot.mission.geofence``): the fence the mission protocol holds (mission type
1) with GF_MAX_HOR_DIST / GF_MAX_VER_DIST is checked every step while armed and in the air
(``GeofenceMonitor``, GF_PREDICT: the braking point at MPC_ACC_HOR); a breach is told
(STATUSTEXT CRITICAL) and answered with GF_ACTION through the commander (hold, return, land;
warn: the text only), and SYS_STATUS's MAV_SYS_STATUS_GEOFENCE health bit is cleared while
outside. Offboard targets outside it are ignored (``OffboardReceiver.fence``). Rally points
(mission type 2) go to the guidance, whose RTL lands at the nearest one if it is nearer
than home.

Observers: ``observers`` are called after each step with ``(time_usec, state, command,
guidance output, stack, dt)`` (the controller log of ``--rrd`` is one, built by the caller).

Photos: each photo the mission's camera takes goes to the ground stations as CAMERA_TRIGGER and
CAMERA_IMAGE_CAPTURED (``mavlink_bridge.gcs.camera``); the record file (``record_path``) also
holds the last mission's photos, camera actions and jumps (``mission_record_arrays``), which
``uautopilot sitl``'s summary reads.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.authority import Authority, AuthorityConfig
from mavlink_bridge.gcs.camera import photo_messages
from mavlink_bridge.gcs.commander import Commander
from mavlink_bridge.gcs.endpoint import DEFAULT_GCS_URLS, GroundStationEndpoint
from mavlink_bridge.gcs.failsafe import FailsafeAction, GcsFailsafe, GcsLinkLost, GcsLinkRegained
from mavlink_bridge.gcs.mission_protocol import MissionProtocol
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.offboard import OffboardLimits, OffboardReceiver
from mavlink_bridge.gcs.parameters import (
    DataLinkLossAction,
    ParameterTable,
    battery_levels,
    default_specs,
    geofence_action,
)
from mavlink_bridge.gcs.telemetry import Telemetry, VehicleSnapshot, statustext
from mavlink_bridge.hil.vehicles import CODECS
from mavlink_bridge.link import LossModel
from mavlink_bridge.signing import Signing, SignMode
from mavlink_bridge.sim_link import SimulatorLink, SimulatorLinkError
from mavlink_bridge.tlog import TlogWriter
from uautopilot.errors import InvalidInputError
from uautopilot.mission.geofence import GeofenceAction, GeofenceMonitor, LocalFence
from uautopilot.mission.model import DEFAULT_HOME, GeoFence, HomePosition
from uautopilot.mission.payload import PayloadAction, PhotoRecord
from uautopilot.vehicles.events import (
    CurrentItemChanged,
    ItemReached,
    MissionComplete,
    MissionState,
    ModeChanged,
    PhotoTaken,
)
from uautopilot.vehicles.quadrotor.battery import Battery, BatteryLevel, BatteryLevels
from uautopilot.vehicles.quadrotor.cascade import CascadeGains
from uautopilot.vehicles.quadrotor.navigator import NavigatorParams
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed
from uautopilot.vehicles.quadrotor.smoothing import stop_distance
from uautopilot.vehicles.registry import DEFAULT, vehicle

#: a simulator silent this long is named to the ground stations (STATUSTEXT, MAV_STATE_CRITICAL)
STALL_NOTICE_S = 2.0
#: while the simulator is silent, the ground stations are served this often
_STALL_POLL_S = 0.05

_CHARGE_STATES = {
    BatteryLevel.OK: mavlink.MAV_BATTERY_CHARGE_STATE_OK,
    BatteryLevel.LOW: mavlink.MAV_BATTERY_CHARGE_STATE_LOW,
    BatteryLevel.CRITICAL: mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL,
    BatteryLevel.EMERGENCY: mavlink.MAV_BATTERY_CHARGE_STATE_EMERGENCY,
}

#: GF_ACTION -> what the commander does (WARN: the STATUSTEXT only)
_FENCE_ACTIONS = {
    GeofenceAction.HOLD: FailsafeAction.HOLD,
    GeofenceAction.RETURN: FailsafeAction.RETURN,
    GeofenceAction.LAND: FailsafeAction.LAND,
}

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
    #: the flight stack's rate; None: the vehicle's (quadrotor 250 Hz, F-16 100 Hz)
    control_hz: float | None = None
    #: wall time without a simulator state before the autopilot gives up (a stall is named
    #: to the ground stations after STALL_NOTICE_S and waited out until then)
    sim_timeout_s: float = 10.0
    connect_timeout_s: float = 10.0
    controller_params: QuadrotorParams = THESIS_QUADROTOR
    navigator: NavigatorParams = field(default_factory=NavigatorParams)
    tlog_path: str | None = None
    record_path: str | None = None
    duration_s: float | None = None
    #: test option: drop this fraction of the ground-station frames each way (seeded)
    gcs_loss: float = 0.0
    gcs_loss_seed: int = 0
    #: a name of ``uautopilot.vehicles.registry`` ("quadrotor", "f16")
    vehicle: str = DEFAULT
    #: the design model of a vehicle that needs one (the F-16: ``sim.f16.linearise_trim``)
    linearise: Callable | None = None
    #: called after each step: ``observer(time_usec, state, command, output, stack, dt)``
    observers: Sequence[Callable] = ()
    #: who is obeyed: ground-station system ids, signing key file and mode
    authority: AuthorityConfig = field(default_factory=AuthorityConfig)
    #: this vehicle's MAVLink system id (1..N for the vehicles of a multi-vehicle SITL)
    system_id: int = 1

    def __post_init__(self) -> None:
        sid = self.system_id
        if isinstance(sid, bool) or not isinstance(sid, int) or not 1 <= sid <= 250:
            raise InvalidInputError(
                f"RuntimeConfig.system_id = {sid!r}: give 1..250 (above are ground stations)"
            )
        try:
            vehicle(self.vehicle)
        except InvalidInputError as exc:
            raise InvalidInputError(f"RuntimeConfig.vehicle = {self.vehicle!r}: {exc}") from None

    @property
    def rate_hz(self) -> float:
        return self.control_hz if self.control_hz is not None else vehicle(self.vehicle).control_hz


class _Vehicle:
    """The commander's Vehicle: the guidance, with the wire numbering of the mission protocol."""

    def __init__(self, guidance, missions: MissionProtocol):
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
        self.spec = spec = vehicle(cfg.vehicle)
        self.dt = 1.0 / cfg.rate_hz
        self.stack = spec.make_stack(
            cfg.home,
            self.dt,
            params=cfg.controller_params,
            navigator=cfg.navigator,
            linearise=cfg.linearise,
        )
        self.hil = CODECS[spec.name](cfg.home, params=cfg.controller_params)
        sid = cfg.system_id
        self.missions = MissionProtocol(home=cfg.home, validator=self.stack.validate, system_id=sid)
        self.params = ParameterTable(
            default_specs(cfg.navigator, CascadeGains(dt=self.dt), cfg.authority), system_id=sid
        )
        self.telemetry = Telemetry(vehicle_type=spec.mav_type)
        self.offboard = OffboardReceiver(home=cfg.home, system_id=sid)
        self.failsafe = GcsFailsafe(system_id=sid)
        self.commander = Commander(
            _Vehicle(self.guidance, self.missions), self.telemetry, self.offboard, system_id=sid
        )
        auth = cfg.authority
        key_path = auth.signing_key_path
        if key_path is not None and Path(key_path).exists():
            self.signing = Signing.from_key_file(
                key_path, auth.sign_mode, allow_unsigned=auth.allow_unsigned
            )
        else:  # no key until a SETUP_SIGNING on a trusted link (saved to key_path, if any)
            self.signing = Signing(
                None, auth.sign_mode, allow_unsigned=auth.allow_unsigned, key_path=key_path
            )
        self.authority = Authority(auth, system_id=sid)
        self.battery = Battery(spec.battery) if spec.battery is not None else None
        self.battery_levels = BatteryLevels()
        self._battery_level = BatteryLevel.OK
        self.fence_action = GeofenceAction.HOLD
        self.geofence = GeofenceMonitor(LocalFence(self.missions.fence, cfg.home))
        self._fence_version = self.missions.fence_version
        self._rally_version = self.missions.rally_version
        self._apply_params(self.params.take_changes())
        self._tlog = TlogWriter(cfg.tlog_path) if cfg.tlog_path else None
        self._observers = tuple(cfg.observers)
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
            authority=self.authority,
            signing=self.signing,
            may_change_key=lambda: not self.commander.armed,
            system_id=sid,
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
                "limits",
                "armed",
            )
        }
        self.reached: list[int] = []
        self.reached_usec: list[int] = []  # the time_usec of the state each item was reached at
        self.steps = 0
        self._time_usec = 0
        self._last_state_wall: float | None = None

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
            step = self._receive_state()  # 1. state
            t_sim, t_wall, x = step.time_s, time.monotonic(), self.hil.state_of(step)
            self._time_usec = step.time_usec
            self.endpoint.poll(t_sim, t_wall)  # 2. ground stations
            out = self._sync()
            u, g = stack.step(x, self.dt, self.offboard.setpoint)  # 3.-5. guidance, control, gate
            self.sim.send(self.hil.encode_actuators(u, step.time_usec, g.armed))  # 6. actuators
            out += self._report(g)
            out += self._check_fence(x, g)
            if self.battery is not None:
                out += self._drain(u)
            self.telemetry.update(self._snapshot(t_sim, x, u, g))
            self.endpoint.send(out)
            self._log(step.time_usec, x, u, g)
            self.steps += 1
            if cfg.duration_s is not None and t_sim >= cfg.duration_s:
                return

    def _receive_state(self):
        """The next state; while the simulator is silent, the ground stations are still
        served (heartbeats, commands), told after STALL_NOTICE_S, and told before the
        autopilot gives up (after ``sim_timeout_s``, or at once if the simulator is gone)."""
        sim = self.sim
        try:
            step = sim.receive_state(wait_s=_STALL_POLL_S)
            if step is None:
                step = self._wait_out_stall()
        except SimulatorLinkError as exc:
            self._tell_lost(exc)
            raise
        self._last_state_wall = time.monotonic()
        return step

    def _wait_out_stall(self):
        sim = self.sim
        limit = self.config.sim_timeout_s
        since = self._last_state_wall if self._last_state_wall is not None else time.monotonic()
        noticed = False
        while True:
            now = time.monotonic()
            silent = now - since
            if silent >= limit:
                raise sim.silence_error(silent)
            if not noticed and silent >= STALL_NOTICE_S:
                noticed = True
                self.telemetry.system_status = mavlink.MAV_STATE_CRITICAL
                self.endpoint.send(
                    statustext(
                        mavlink.MAV_SEVERITY_WARNING,
                        f"simulator silent {silent:.1f} s; waiting up to {limit:g} s",
                    )
                )
            self.endpoint.poll(None, now)  # heartbeats and answers go on
            step = sim.receive_state(wait_s=_STALL_POLL_S)
            if step is not None:
                if noticed:
                    self.telemetry.system_status = None
                    self.endpoint.send(
                        statustext(
                            mavlink.MAV_SEVERITY_NOTICE,
                            f"simulator back after {time.monotonic() - since:.1f} s",
                        )
                    )
                return step

    def _tell_lost(self, exc: SimulatorLinkError) -> None:
        """Tell the ground stations the vehicle is lost before the autopilot exits."""
        self.telemetry.system_status = mavlink.MAV_STATE_EMERGENCY
        try:
            self.endpoint.send([self.telemetry.heartbeat()])
            self.endpoint.send(
                statustext(mavlink.MAV_SEVERITY_CRITICAL, f"autopilot stopping: {exc}")
            )
        except OSError:  # pragma: no cover - the ground-station socket itself failed
            pass

    # --- keeping the pieces in step ------------------------------------------------------------

    def _sync(self) -> list:
        out: list = []
        changes = self.params.take_changes()
        if changes:
            out += self._apply_params(changes)
        if self.missions.mission_version != self._mission_version:
            self._mission_version = self.missions.mission_version
            self.guidance.set_mission(self.missions.active_mission)
        if self.missions.fence_version != self._fence_version:
            self._fence_version = self.missions.fence_version
            self._build_fence()
        if self.missions.rally_version != self._rally_version:
            self._rally_version = self.missions.rally_version
            self.guidance.set_rally_points(self.missions.rally_points)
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
        self.authority.gcs_sysids = (int(values["MAV_GCS_SYSID"]), int(values["MAV_GCS_SYSID_HI"]))
        self.signing.mode = SignMode(int(values["MAV_SIGN_MODE"]))
        self.commander.max_altitude_m = float(values["GF_MAX_VER_DIST"])
        self.fence_action = geofence_action(values)
        self._build_fence()
        self.offboard.limits = OffboardLimits(
            xy_speed_m_s=float(values["MPC_XY_VEL_MAX"]),
            up_speed_m_s=float(values["MPC_Z_VEL_MAX_UP"]),
            down_speed_m_s=float(values["MPC_Z_VEL_MAX_DN"]),
            accel_m_s2=float(values["MPC_ACC_HOR"]),
        )
        self.battery_levels = battery_levels(values)
        if self.battery is not None:
            capacity_ah = float(values["BAT1_CAPACITY"]) / 1000.0
            if capacity_ah != self.battery.params.capacity_ah:  # the charge left stays
                self.battery.params = replace(self.battery.params, capacity_ah=capacity_ah)
        return [
            m
            for text in self.stack.apply_params(values)
            for m in statustext(mavlink.MAV_SEVERITY_ERROR, text)
        ]

    def _build_fence(self) -> None:
        """The fence monitor from the active fence and the GF_* parameters (none: GF_ACTION 0)."""
        values = self.params.values
        on = self.fence_action is not GeofenceAction.NONE
        limits = on and self.spec.fence_distance_limits
        fence = LocalFence(
            self.missions.fence if on else GeoFence(),
            self.config.home,
            max_hor_dist_m=float(values["GF_MAX_HOR_DIST"]) if limits else 0.0,
            max_ver_dist_m=float(values["GF_MAX_VER_DIST"]) if limits else 0.0,
        )
        accel = float(values["MPC_ACC_HOR"])
        jerk = values["MPC_JERK_AUTO"] if "MPC_JERK_AUTO" in values.names else None
        self.geofence = GeofenceMonitor(
            fence,
            predict=bool(int(values["GF_PREDICT"])),
            brake_accel_m_s2=accel,
            # the navigator brakes jerk-limited (MPC_JERK_AUTO): longer than v^2 / 2a
            stop_distance_m=None
            if jerk is None
            else (lambda v, a=accel, j=float(jerk): stop_distance(v, 0.0, a, j)),
        )
        self.offboard.fence = fence if fence.active else None

    def _check_fence(self, x, g) -> list:
        """A new breach: told, and GF_ACTION taken (module docstring)."""
        breach = self.geofence.step(x[0:3], x[3:6], self.commander.armed and not g.landed)
        if breach is None:
            return []
        what = "geofence breach predicted" if breach.predicted else "geofence breached"
        out = statustext(mavlink.MAV_SEVERITY_CRITICAL, f"{what}: {breach.reason}")
        action = _FENCE_ACTIONS.get(self.fence_action)
        if action is not None:
            out += self.commander.take_action(action, "geofence")
        return out

    def _drain(self, u) -> list:
        """The battery drawn by this step's command; a new low-battery level is told and, in
        the air, acted on (COM_LOW_BAT_ACT) through the commander's failsafe."""
        self.battery.step(u, self.dt)
        level = self.battery_levels.level(self.battery.remaining)
        if level <= self._battery_level:
            return []
        self._battery_level = level
        pct = 100.0 * self.battery.remaining
        severity = (
            mavlink.MAV_SEVERITY_WARNING
            if level is BatteryLevel.LOW
            else (mavlink.MAV_SEVERITY_CRITICAL)
        )
        out = statustext(severity, f"battery {level.name.lower()}: {pct:.0f} % remaining")
        response = self.battery_levels.response(level)
        if response is not None:
            action = FailsafeAction.RETURN if response == "return" else FailsafeAction.LAND
            out += self.commander.apply_failsafe(action)
        return out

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
            elif isinstance(ev, PhotoTaken):  # PX4's camera_trigger and camera_feedback
                out += photo_messages(ev, self.config.home, self._time_usec)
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
            u_v2=self.stack.telemetry_command(u),
            u_max_v2=self.stack.telemetry_max,
            mission_current=self.missions.to_wire_seq(seq) if seq is not None else 0,
            mission_total=len(mission.items) if mission is not None else 0,
            mission_state=int(g.mission_state if mission is not None else MissionState.NO_MISSION),
            failsafe=self.commander.failsafe,
            setpoint=sp if isinstance(sp := g.setpoint, PositionSetpointNed) else None,
            attitude_target=self.stack.attitude_target(),
            alpha_deg=self.stack.alpha_deg(x),
            geofence=self.geofence.fence.active,
            geofence_breached=self.geofence.breached,
            **self._battery_fields(),
        )

    def _battery_fields(self) -> dict:
        b = self.battery
        if b is None:
            return {}
        return {
            "battery_voltage_v": b.voltage_v,
            "battery_remaining_pct": round(100.0 * b.remaining),
            "battery_current_a": b.current_a,
            "battery_consumed_mah": b.consumed_mah,
            "battery_charge_state": _CHARGE_STATES[self._battery_level],
        }

    def _log(self, time_usec: int, x, u, g) -> None:
        for observer in self._observers:
            observer(time_usec, x, u, g, self.stack, self.dt)
        if self.config.record_path is None:
            return
        r = self._record
        setpoint, cruising, saturated, limits = self.stack.record_row(g, x)
        r["time_usec"].append(time_usec)
        r["state"].append(x)
        r["u"].append(u)
        r["setpoint"].append(setpoint)
        r["cruising"].append(cruising)
        r["mission_seq"].append(-1 if g.mission_seq is None else g.mission_seq)
        r["saturated"].append(saturated)
        r["limits"].append(limits)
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
                **mission_record_arrays(getattr(self.guidance, "mission_record", None)),
            )
        for observer in self._observers:
            if hasattr(observer, "close"):
                observer.close()
        self.sim.close()
        self.endpoint.close()
        if self._tlog is not None:
            self._tlog.close()


def mission_record_arrays(record) -> dict:
    """The photos, actions and jumps of a ``NavigatorRecord`` (None: none) as the record file's
    arrays: photo_seq, photo_t_s, photo_ned (K, 3), photo_trigger, photo_gimbal_deg (K, 2: pitch,
    yaw; NaN: none given), action_seq, action_t_s, action_text, jumps (J, 2: seq, times)."""
    photos = () if record is None else record.photos
    actions = () if record is None else record.actions
    jumps = {} if record is None else record.jumps

    def deg(value):
        return np.nan if value is None else value

    return {
        "photo_seq": np.array([p.seq for p in photos], dtype=int),
        "photo_t_s": np.array([p.t_s for p in photos], dtype=float),
        "photo_ned": np.array([(p.north_m, p.east_m, p.down_m) for p in photos]).reshape(-1, 3),
        "photo_trigger": np.array([p.trigger for p in photos], dtype=str),
        "photo_gimbal_deg": np.array(
            [(deg(p.gimbal_pitch_deg), deg(p.gimbal_yaw_deg)) for p in photos]
        ).reshape(-1, 2),
        "action_seq": np.array([a.seq for a in actions], dtype=int),
        "action_t_s": np.array([a.t_s for a in actions], dtype=float),
        "action_text": np.array([a.text for a in actions], dtype=str),
        "jumps": np.array(sorted(jumps.items()), dtype=int).reshape(-1, 2),
    }


def mission_record_from_arrays(arrays):
    """(photos, actions, jumps) as ``mission_record_arrays`` wrote them (none in a record file
    without them): PhotoRecord and PayloadAction tuples, {seq: times taken}."""
    if "photo_seq" not in arrays:
        return (), (), {}

    def deg(value):
        return None if np.isnan(value) else float(value)

    photos = tuple(
        PhotoRecord(int(seq), float(t), float(n), float(e), float(d), str(kind), deg(gp), deg(gy))
        for seq, t, (n, e, d), kind, (gp, gy) in zip(
            arrays["photo_seq"],
            arrays["photo_t_s"],
            arrays["photo_ned"],
            arrays["photo_trigger"],
            arrays["photo_gimbal_deg"],
            strict=True,
        )
    )
    actions = tuple(
        PayloadAction(int(seq), float(t), str(text))
        for seq, t, text in zip(
            arrays["action_seq"], arrays["action_t_s"], arrays["action_text"], strict=True
        )
    )
    return photos, actions, {int(s): int(k) for s, k in arrays["jumps"]}
