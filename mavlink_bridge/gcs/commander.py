"""The vehicle's command handler and its mode / arming state machine (sans-IO).

``Commander.handle`` takes COMMAND_LONG and COMMAND_INT, answers each with a COMMAND_ACK
addressed to the requester (target_system / target_component = the sender's ids) and acts on
the vehicle through the small ``Vehicle`` protocol the runtime implements. The commander owns
the flight mode and the armed flag (``Commander.mode`` / ``.armed`` / ``.failsafe``: the
runtime copies them into the telemetry ``VehicleSnapshot`` each step); the runtime owns
everything that flies.

Commands (PX4 semantics; unused parameters may be NaN, PX4 style, or 0.0, ArduPilot style):

    400 COMPONENT_ARM_DISARM  param1 1 arm / 0 disarm; param2 21196 forces (arming: the
                              vehicle's can_arm(force=True) decides what still applies;
                              disarming: allowed in the air). Arming is refused in a failsafe
                              and when the vehicle's pre-arm checks fail; disarming is refused
                              in the air. The reason goes out as a STATUSTEXT.
    22  NAV_TAKEOFF           param7 altitude above home, m (ArduPilot / MAVSDK generic
                              flavour); NaN or 0 -> the vehicle's MIS_TAKEOFF_ALT (PX4
                              flavour: all NaN). COMMAND_INT: z in MAV_FRAME_GLOBAL_RELATIVE_ALT
                              (_INT). The takeoff position (param5/6, x/y) is ignored: the
                              vehicle climbs where it is. Needs armed. Mode -> TAKEOFF.
    21  NAV_LAND              lands where the vehicle is (position params ignored). Needs
                              armed. Mode -> LAND.
    20  NAV_RETURN_TO_LAUNCH  Needs armed. Mode -> RTL.
    300 MISSION_START         param1 first item, wire seq: NaN keeps the current item, any
                              finite value >= 0 selects that item (as PX4). Mode -> MISSION.
    176 DO_SET_MODE           param1 base mode with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (the
                              SAFETY_ARMED bit is ignored, as PX4), param2 PX4 main mode,
                              param3 AUTO sub mode: AUTO/LOITER 4/3 (HOLD), AUTO/TAKEOFF 4/2,
                              AUTO/MISSION 4/4, AUTO/RTL 4/5, AUTO/LAND 4/6, OFFBOARD 6/x.
                              ACCEPTED only if the mode is entered (or already active);
                              OFFBOARD only while setpoints stream (PX4 rule), else
                              TEMPORARILY_REJECTED. TAKEOFF / LAND / RTL need armed; HOLD,
                              MISSION, OFFBOARD may be selected on the ground, disarmed.
    178 DO_CHANGE_SPEED       param1 speed type 0 airspeed / 1 ground speed (both: the
                              horizontal cruise speed of a multicopter), param2 speed m/s
                              (-1 no change, -2 the default speed); param3 throttle ignored.
    224 DO_SET_MISSION_CURRENT param1 wire seq (-1: no change).
    511 SET_MESSAGE_INTERVAL, 512 REQUEST_MESSAGE, 520 REQUEST_AUTOPILOT_CAPABILITIES
                              (answered with AUTOPILOT_VERSION) -> ``Telemetry``.
    anything else             MAV_RESULT_UNSUPPORTED.

A NaN or infinite value where a number is required is DENIED with a STATUSTEXT naming the
parameter. Commands addressed to another system or component are ignored (no ACK; 0 is
broadcast).

Repeats. MAVSDK resends an unanswered command every 0.5 s and gives up at 2 s. A command with
the same command id, kind (LONG / INT), frame and parameters from the same sender (peer
address, system and component id) within ``repeat_window_s`` (2 s) of its first arrival --
or later with COMMAND_LONG.confirmation > 0 -- is a repeat: it gets the same ACK and nothing
is done again. A repeat only matches while the commander's state (mode, armed, failsafe) is
what the command left it: after any other change the command is new again (arm, disarm, arm
within 2 s arms twice). Two exceptions, both without side effects: a TEMPORARILY_REJECTED
command is evaluated again when it comes again (that result invites a retry), and the pure
reads REQUEST_MESSAGE / REQUEST_AUTOPILOT_CAPABILITIES are answered afresh every time (a
repeat may have lost the reply message, not only the ACK).

Runtime-initiated changes go through ``notify_mode`` (e.g. takeoff altitude reached -> HOLD),
``notify_armed`` (auto-disarm after landing), ``apply_failsafe`` / ``clear_failsafe`` (the GCS
link failsafe events); ``tick`` leaves OFFBOARD for HOLD when the setpoints stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.failsafe import FailsafeAction
from mavlink_bridge.gcs.modes import (
    SETTABLE_MODES,
    FlightMode,
    Px4MainMode,
    decode_mode,
    px4_mode_name,
)
from mavlink_bridge.gcs.telemetry import Telemetry, statustext

FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: force arming / disarming
REPEAT_WINDOW_S = 2.0
_CONFIRMATION_WINDOW_S = 10.0  # how long a confirmation > 0 can still match its original
_CACHE_LIMIT = 128
# Pure reads: answered afresh every time (a repeat may also have lost its reply message).
_READ_ONLY = frozenset(
    {mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES}
)


class Vehicle(Protocol):
    """What the commander needs from the runtime. Every ``request_*`` returns (ok, reason):
    ok False refuses the command (MAV_RESULT_DENIED) and ``reason`` becomes the STATUSTEXT, so
    say what is wrong and what to do ("no mission: upload one first").

    The commander calls these only for real changes (never twice for one repeated command) and
    updates its mode / armed flag after an ok.
    """

    def is_landed(self) -> bool:
        """The vehicle is on the ground (disarming without force is allowed only then)."""
        ...

    def can_arm(self, force: bool) -> tuple[bool, str]:
        """Pre-arm checks (e.g. a simulator state has arrived, the estimator is valid). With
        ``force`` (param2 21196) skip what may be skipped; the runtime decides what stays."""
        ...

    def set_armed(self, armed: bool) -> None:
        """Arm or disarm the motors (after the checks passed)."""
        ...

    def request_takeoff(self, alt_m: float | None) -> tuple[bool, str]:
        """Climb to ``alt_m`` above home, or to MIS_TAKEOFF_ALT when None, then hold
        (the runtime reports the end with ``Commander.notify_mode(FlightMode.HOLD)``)."""
        ...

    def request_land(self) -> tuple[bool, str]:
        """Land where the vehicle is."""
        ...

    def request_rtl(self) -> tuple[bool, str]:
        """Return to home and land."""
        ...

    def request_hold(self) -> tuple[bool, str]:
        """Hold the current position (in the air) / stay (on the ground)."""
        ...

    def start_mission(self) -> tuple[bool, str]:
        """Fly the uploaded mission from its current item (on the ground: once armed)."""
        ...

    def request_offboard(self) -> tuple[bool, str]:
        """Fly ``OffboardReceiver.setpoint`` from now on (the stream is already checked)."""
        ...

    def set_speed(self, speed_m_s: float | None) -> tuple[bool, str]:
        """Horizontal cruise speed, m/s; None: back to the default (parameter) speed."""
        ...

    def set_mission_current(self, seq: int) -> tuple[bool, str]:
        """Make ``seq`` (wire numbering, as the ground station uploaded it) the current item."""
        ...


class _OffboardStream(Protocol):
    def streaming(self, now_wall: float) -> bool: ...

    def begin(self) -> None: ...


class _Refused(Exception):
    """A command not done: its MAV_RESULT and the STATUSTEXT (``name_command``: prefix the
    command's name, for texts that do not say what they refer to)."""

    def __init__(self, result: int, text: str, name_command: bool = False):
        super().__init__(text)
        self.result = result
        self.text = text
        self.name_command = name_command


@dataclass(frozen=True)
class _Command:
    kind: str  # "COMMAND_LONG" or "COMMAND_INT"
    command: int
    params: tuple[float, ...]  # param1..param7 (COMMAND_INT: param5 = x, param6 = y, param7 = z)
    frame: int | None
    confirmation: int


@dataclass
class _Answered:
    result: int
    first_wall: float
    epoch: int


def _key_float(value: float):
    return "nan" if math.isnan(value) else value


def _unused(value: float) -> bool:
    """NaN (PX4) and 0.0 (ArduPilot) both mean "not given"."""
    return math.isnan(value) or value == 0.0


_NAMES = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "arm/disarm",
    mavlink.MAV_CMD_NAV_TAKEOFF: "takeoff",
    mavlink.MAV_CMD_NAV_LAND: "land",
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: "return",
    mavlink.MAV_CMD_MISSION_START: "mission start",
    mavlink.MAV_CMD_DO_SET_MODE: "set mode",
    mavlink.MAV_CMD_DO_CHANGE_SPEED: "change speed",
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: "set mission current",
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "set message interval",
    mavlink.MAV_CMD_REQUEST_MESSAGE: "request message",
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "request capabilities",
}


def v_landed(commander: Commander) -> bool:
    """The commander's vehicle is on the ground."""
    return bool(commander.vehicle.is_landed())


class Commander:
    """COMMAND_LONG / COMMAND_INT handling and the flight mode / arming state.

    vehicle: the runtime's ``Vehicle``; telemetry: answers REQUEST_MESSAGE and
    SET_MESSAGE_INTERVAL; offboard: the ``OffboardReceiver`` (its ``streaming`` gates OFFBOARD).
    """

    HANDLES = frozenset({"COMMAND_LONG", "COMMAND_INT"})

    def __init__(
        self,
        vehicle: Vehicle,
        telemetry: Telemetry,
        offboard: _OffboardStream,
        *,
        system_id: int = 1,
        component_id: int = 1,
        repeat_window_s: float = REPEAT_WINDOW_S,
        initial_mode: FlightMode = FlightMode.HOLD,
    ):
        self.vehicle = vehicle
        self.telemetry = telemetry
        self.offboard = offboard
        self.system_id = int(system_id)
        self.component_id = int(component_id)
        self.repeat_window_s = float(repeat_window_s)
        self._mode = initial_mode
        self._armed = False
        self._failsafe = False
        self._epoch = 0  # bumped on every change of mode / armed / failsafe
        self._answered: dict[tuple, _Answered] = {}
        self.ignored_not_for_us = 0
        #: highest takeoff target above home, m (GF_MAX_VER_DIST; 0: no limit)
        self.max_altitude_m = 120.0

    # --- state ------------------------------------------------------------------------------

    @property
    def mode(self) -> FlightMode:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def failsafe(self) -> bool:
        """A GCS-link failsafe is active (MAV_STATE_CRITICAL; arming refused)."""
        return self._failsafe

    def _set_mode(self, mode: FlightMode) -> None:
        if mode is not self._mode:
            self._mode = mode
            self._epoch += 1
            if mode is FlightMode.OFFBOARD:
                self.offboard.begin()

    def _set_armed(self, armed: bool) -> None:
        if armed != self._armed:
            self._armed = armed
            self._epoch += 1

    # --- runtime-initiated changes -------------------------------------------------------------

    def notify_mode(self, mode: FlightMode, text: str | None = None) -> list:
        """The runtime changed the mode itself (takeoff done -> HOLD, ...): record it."""
        if not isinstance(mode, FlightMode):
            raise TypeError(f"notify_mode: {mode!r} is not a FlightMode")
        self._set_mode(mode)
        return statustext(mavlink.MAV_SEVERITY_INFO, text) if text else []

    def notify_armed(self, armed: bool, text: str | None = None) -> list:
        """The runtime armed / disarmed by itself (auto-disarm after landing): record it."""
        self._set_armed(bool(armed))
        return statustext(mavlink.MAV_SEVERITY_INFO, text) if text else []

    def apply_failsafe(self, action: FailsafeAction) -> list:
        """Enter the GCS-link failsafe: mark it (CRITICAL, no arming) and, if armed and in the
        air, do ``action``, falling back RETURN -> LAND -> HOLD if the vehicle refuses.
        Already in the action's mode, or landing: stay."""
        action = FailsafeAction.parse(action)
        if not self._failsafe:
            self._failsafe = True
            self._epoch += 1
        return self.take_action(action)

    def take_action(self, action: FailsafeAction, label: str = "failsafe") -> list:
        """Do ``action`` if armed and in the air (RETURN -> LAND -> HOLD fallbacks, a landing
        never interrupted), without marking a failsafe: the geofence's breach action.
        ``label`` starts the STATUSTEXT."""
        action = FailsafeAction.parse(action)
        if action is FailsafeAction.NONE:
            return []
        if not self._armed or self.vehicle.is_landed():
            return statustext(mavlink.MAV_SEVERITY_WARNING, f"{label}: on the ground, no action")
        chain = {
            FailsafeAction.RETURN: (FlightMode.RTL, FlightMode.LAND, FlightMode.HOLD),
            FailsafeAction.LAND: (FlightMode.LAND, FlightMode.HOLD),
            FailsafeAction.HOLD: (FlightMode.HOLD,),
        }[action]
        if self._mode in (chain[0], FlightMode.LAND):  # a landing is never interrupted
            return statustext(
                mavlink.MAV_SEVERITY_CRITICAL, f"{label}: staying in {self._mode.name}"
            )
        reasons = []
        for mode in chain:
            ok, reason = self._request(mode)
            if ok:
                self._set_mode(mode)
                return statustext(mavlink.MAV_SEVERITY_CRITICAL, f"{label}: {mode.name}")
            reasons.append(f"{mode.name} refused ({reason})")
        return statustext(mavlink.MAV_SEVERITY_EMERGENCY, f"{label}: " + "; ".join(reasons))

    def clear_failsafe(self) -> list:
        """The link is back: the failsafe ends (the mode stays; the ground station decides)."""
        if self._failsafe:
            self._failsafe = False
            self._epoch += 1
        return []

    # --- the sans-IO interface -----------------------------------------------------------------

    def tick(self, now_sim: float | None, now_wall: float) -> list:
        """Leave OFFBOARD for HOLD when the setpoints stop; forget old answered commands."""
        out = []
        if self._mode is FlightMode.OFFBOARD and not self.offboard.streaming(now_wall):
            ok, reason = self.vehicle.request_hold()
            self._set_mode(FlightMode.HOLD)
            text = "offboard setpoints stopped: HOLD"
            if not ok:
                text += f" (vehicle: {reason})"
            out += statustext(mavlink.MAV_SEVERITY_WARNING, text)
        stale = [
            k
            for k, a in self._answered.items()
            if not 0.0 <= now_wall - a.first_wall <= _CONFIRMATION_WINDOW_S
        ]
        for k in stale:
            del self._answered[k]
        return out

    def handle(self, msg, peer, now_wall: float) -> list:
        kind = msg.get_type()
        if kind not in self.HANDLES:
            return []
        if msg.target_system not in (0, self.system_id) or msg.target_component not in (
            0,
            self.component_id,
        ):
            self.ignored_not_for_us += 1
            return []
        cmd = self._parse(msg, kind)
        key = (
            tuple(peer) if peer is not None else None,
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            kind,
            cmd.command,
            cmd.frame,
            tuple(_key_float(p) for p in cmd.params),
        )
        ack_to = (msg.get_srcSystem(), msg.get_srcComponent())
        answered = None if cmd.command in _READ_ONLY else self._answered.get(key)
        if answered is not None and answered.epoch == self._epoch:
            age = now_wall - answered.first_wall
            window = _CONFIRMATION_WINDOW_S if cmd.confirmation > 0 else self.repeat_window_s
            if 0.0 <= age <= window:
                return [self._ack(cmd.command, answered.result, ack_to)]
        texts: list = []
        replies: list = []
        try:
            result, replies = self._dispatch(cmd, now_wall)
        except _Refused as refusal:
            result = refusal.result
            text = refusal.text
            if refusal.name_command:
                text = f"{_NAMES.get(cmd.command, f'command {cmd.command}')}: {text}"
            texts = statustext(mavlink.MAV_SEVERITY_WARNING, text)
        if cmd.command not in _READ_ONLY and result != mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
            # insertion order is first_wall order (a re-answered key moves to the end), so the
            # oldest is the first: O(1), where min() over the cache cost ~0.1 ms a command
            self._answered.pop(key, None)
            if len(self._answered) >= _CACHE_LIMIT:
                del self._answered[next(iter(self._answered))]
            self._answered[key] = _Answered(result, now_wall, self._epoch)
        return [*texts, self._ack(cmd.command, result, ack_to), *replies]

    # --- parsing ---------------------------------------------------------------------------

    @staticmethod
    def _parse(msg, kind: str) -> _Command:
        if kind == "COMMAND_LONG":
            params = (
                msg.param1,
                msg.param2,
                msg.param3,
                msg.param4,
                msg.param5,
                msg.param6,
                msg.param7,
            )
            floats = tuple(float(p) for p in params)
            return _Command(kind, int(msg.command), floats, None, int(msg.confirmation))
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        return _Command(kind, int(msg.command), tuple(float(p) for p in params), int(msg.frame), 0)

    def _ack(self, command: int, result: int, to: tuple[int, int]):
        return mavlink.MAVLink_command_ack_message(
            command=command,
            result=int(result),
            progress=0,
            result_param2=0,
            target_system=to[0],
            target_component=to[1],
        )

    @staticmethod
    def _number(cmd: _Command, index: int, meaning: str) -> float:
        value = cmd.params[index - 1]
        if not math.isfinite(value):
            raise _Refused(mavlink.MAV_RESULT_DENIED, f"param{index} ({meaning}) is {value}", True)
        return value

    @classmethod
    def _integer(cls, cmd: _Command, index: int, meaning: str, low: int, high: int) -> int:
        value = cls._number(cmd, index, meaning)
        if value != round(value) or not low <= value <= high:
            raise _Refused(
                mavlink.MAV_RESULT_DENIED,
                f"param{index} ({meaning}) is {value}; give {low}..{high}",
                True,
            )
        return int(value)

    # --- the commands --------------------------------------------------------------------------

    def _dispatch(self, cmd: _Command, now_wall: float) -> tuple[int, list]:
        c = cmd.command
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(cmd), []
        if c == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(cmd), []
        if c == mavlink.MAV_CMD_NAV_LAND:
            return self._enter(FlightMode.LAND, now_wall), []
        if c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._enter(FlightMode.RTL, now_wall), []
        if c == mavlink.MAV_CMD_MISSION_START:
            return self._mission_start(cmd, now_wall), []
        if c == mavlink.MAV_CMD_DO_SET_MODE:
            return self._set_mode_command(cmd, now_wall), []
        if c == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            return self._change_speed(cmd), []
        if c == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            return self._set_mission_current(cmd), []
        if c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            message_id = self._integer(cmd, 1, "message id", 0, 16_777_215)
            interval = self._number(cmd, 2, "interval us")
            result, reason = self.telemetry.set_message_interval(message_id, interval)
            if result != mavlink.MAV_RESULT_ACCEPTED:
                raise _Refused(result, reason)
            return result, []
        if c == mavlink.MAV_CMD_REQUEST_MESSAGE:
            message_id = self._integer(cmd, 1, "message id", 0, 16_777_215)
            return self.telemetry.request_message(message_id, cmd.params[1])
        if c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return mavlink.MAV_RESULT_ACCEPTED, [self.telemetry.info.message()]
        return mavlink.MAV_RESULT_UNSUPPORTED, []

    def _arm_disarm(self, cmd: _Command) -> int:
        arm = self._integer(cmd, 1, "1 arm / 0 disarm", 0, 1) == 1
        force = cmd.params[1] == FORCE_MAGIC
        if arm:
            if self._armed:
                return mavlink.MAV_RESULT_ACCEPTED
            if self._failsafe and not force:
                raise _Refused(
                    mavlink.MAV_RESULT_DENIED, "arming refused: failsafe active (GCS link lost)"
                )
            ok, reason = self.vehicle.can_arm(force)
            if not ok:
                raise _Refused(mavlink.MAV_RESULT_DENIED, f"arming refused: {reason}")
            self.vehicle.set_armed(True)
            self._set_armed(True)
            return mavlink.MAV_RESULT_ACCEPTED
        if not self._armed:
            return mavlink.MAV_RESULT_ACCEPTED
        if not force and not self.vehicle.is_landed():
            raise _Refused(
                mavlink.MAV_RESULT_DENIED,
                f"disarm refused: in the air (land first, or force with param2 {FORCE_MAGIC})",
            )
        self.vehicle.set_armed(False)
        self._set_armed(False)
        return mavlink.MAV_RESULT_ACCEPTED

    def _takeoff(self, cmd: _Command) -> int:
        alt = cmd.params[6]
        if math.isinf(alt):
            raise _Refused(mavlink.MAV_RESULT_DENIED, f"param7 (altitude) is {alt}", True)
        if _unused(alt):
            alt_m = None  # PX4 flavour: MIS_TAKEOFF_ALT
        else:
            relative = (
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            )
            if cmd.frame is not None and cmd.frame not in relative:
                raise _Refused(
                    mavlink.MAV_RESULT_DENIED,
                    f"takeoff: frame {cmd.frame} not supported; give z above home in "
                    "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6)",
                )
            if alt < 0:
                raise _Refused(
                    mavlink.MAV_RESULT_DENIED,
                    f"takeoff: altitude {alt} m is below home",
                )
            ceiling = self.max_altitude_m
            if ceiling > 0 and alt > ceiling:
                raise _Refused(
                    mavlink.MAV_RESULT_DENIED,
                    f"takeoff: altitude {alt:g} m is above GF_MAX_VER_DIST {ceiling:g} m",
                )
            alt_m = float(alt)
        self._need_armed("takeoff")
        ok, reason = self.vehicle.request_takeoff(alt_m)
        if not ok:
            raise _Refused(mavlink.MAV_RESULT_DENIED, f"takeoff refused: {reason}")
        self._set_mode(FlightMode.TAKEOFF)
        return mavlink.MAV_RESULT_ACCEPTED

    def _need_armed(self, what: str) -> None:
        if not self._armed:
            raise _Refused(mavlink.MAV_RESULT_DENIED, f"{what} refused: not armed; arm first")

    def _request(self, mode: FlightMode) -> tuple[bool, str]:
        v = self.vehicle
        if mode is FlightMode.HOLD:
            return v.request_hold()
        if mode is FlightMode.LAND:
            return v.request_land()
        if mode is FlightMode.RTL:
            return v.request_rtl()
        if mode is FlightMode.MISSION:
            return v.start_mission()
        if mode is FlightMode.TAKEOFF:
            return v.request_takeoff(None)
        if mode is FlightMode.OFFBOARD:
            return v.request_offboard()
        return False, f"mode {mode.name} cannot be entered"

    def _enter(self, mode: FlightMode, now_wall: float) -> int:
        """Enter ``mode`` (ACCEPTED if entered or already active; raises _Refused)."""
        if mode is self._mode:
            return mavlink.MAV_RESULT_ACCEPTED
        if mode in (FlightMode.LAND, FlightMode.RTL) and not self._armed and v_landed(self):
            # PX4 accepts RTL / LAND on the ground (its land detector ends them at once), and
            # MAVSDK's examples send RTL after a mission that has already landed: nothing to do
            return mavlink.MAV_RESULT_ACCEPTED
        if mode in (FlightMode.TAKEOFF, FlightMode.LAND, FlightMode.RTL):
            self._need_armed(mode.name)
        if mode is FlightMode.OFFBOARD and not self.offboard.streaming(now_wall):
            raise _Refused(
                mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
                "OFFBOARD refused: no setpoints streaming; send SET_POSITION_TARGET_* first",
            )
        ok, reason = self._request(mode)
        if not ok:
            raise _Refused(mavlink.MAV_RESULT_DENIED, f"{mode.name} refused: {reason}")
        self._set_mode(mode)
        return mavlink.MAV_RESULT_ACCEPTED

    def _set_mode_command(self, cmd: _Command, now_wall: float) -> int:
        base = self._integer(cmd, 1, "base mode", 0, 255)
        if not base & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            raise _Refused(
                mavlink.MAV_RESULT_DENIED,
                f"set mode: param1 {base} lacks MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; "
                "give PX4 custom modes (param1 1, param2 main, param3 sub)",
            )
        main = self._integer(cmd, 2, "PX4 main mode", 0, 255)
        sub = 0
        if main == Px4MainMode.AUTO:
            sub = self._integer(cmd, 3, "PX4 sub mode", 0, 255)
        mode = decode_mode(main, sub)
        if mode not in SETTABLE_MODES:
            supported = ", ".join(sorted(m.name for m in SETTABLE_MODES))
            raise _Refused(
                mavlink.MAV_RESULT_DENIED,
                f"mode {px4_mode_name(main, sub)} not supported; supported: {supported}",
            )
        return self._enter(mode, now_wall)

    def _mission_start(self, cmd: _Command, now_wall: float) -> int:
        first = cmd.params[0]
        if math.isinf(first):
            raise _Refused(mavlink.MAV_RESULT_DENIED, f"param1 (first item) is {first}", True)
        if not math.isnan(first):
            seq = self._integer(cmd, 1, "first item", 0, 65534)
            ok, reason = self.vehicle.set_mission_current(seq)
            if not ok:
                raise _Refused(mavlink.MAV_RESULT_DENIED, reason, True)
        if self._mode is FlightMode.MISSION:
            return mavlink.MAV_RESULT_ACCEPTED
        return self._enter(FlightMode.MISSION, now_wall)

    def _change_speed(self, cmd: _Command) -> int:
        kind = self._integer(cmd, 1, "speed type", 0, 3)
        speed = self._number(cmd, 2, "speed m/s")
        if kind not in (0, 1):
            raise _Refused(
                mavlink.MAV_RESULT_DENIED,
                f"change speed: speed type {kind} (climb/descent) not supported; give 1",
            )
        if speed == -1:
            return mavlink.MAV_RESULT_ACCEPTED
        if speed == -2:
            target = None
        elif speed > 0:
            target = float(speed)
        else:
            raise _Refused(
                mavlink.MAV_RESULT_DENIED,
                f"change speed: {speed} m/s; give > 0, -1 (no change) or -2 (default)",
            )
        ok, reason = self.vehicle.set_speed(target)
        if not ok:
            raise _Refused(mavlink.MAV_RESULT_DENIED, reason, True)
        return mavlink.MAV_RESULT_ACCEPTED

    def _set_mission_current(self, cmd: _Command) -> int:
        seq = self._integer(cmd, 1, "mission item seq", -1, 65534)
        if seq == -1:
            return mavlink.MAV_RESULT_ACCEPTED
        ok, reason = self.vehicle.set_mission_current(seq)
        if not ok:
            raise _Refused(mavlink.MAV_RESULT_DENIED, reason, True)
        return mavlink.MAV_RESULT_ACCEPTED
