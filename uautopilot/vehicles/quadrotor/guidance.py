"""Guidance: where the vehicle should be each control step, given what the ground station asked.

Pure and sans-IO (no MAVLink, no clock): the runtime's implementation of the commander's
``Vehicle`` requests (``mavlink_bridge.gcs.commander``) and, each control period,
``step(state, dt, offboard_setpoint) -> GuidanceOutput``: the position setpoint for the
controller (None = motors off / idle), the armed flag, the mode, what happened (events), the
current mission item and the landed state for telemetry. The behaviour is PX4's for a
multicopter, simplified; the flying itself is ``uautopilot.vehicles.quadrotor.navigator``'s.

Modes (``GuidanceMode``; the names are ``mavlink_bridge.gcs.modes.FlightMode``'s, so the runtime
maps
with ``FlightMode[mode.name]`` and ``GuidanceMode[flight_mode.name]``): HOLD (also the idle mode
on the ground, as a PX4 multicopter without RC reports AUTO/LOITER), TAKEOFF, MISSION, RTL,
LAND, OFFBOARD.

Requests (each returns ``(ok, reason)``; a refusal's reason says what to do, and becomes the
ground station's STATUSTEXT). The commander records the mode a successful request asked for;
changes the guidance makes by itself come out as ``ModeChanged`` events (forward them with
``Commander.notify_mode(FlightMode[ev.mode.name], ev.reason)``).

- Before the first vehicle state every request that needs the vehicle's position is refused
  ("no vehicle state yet"); ``request_hold`` is accepted (nothing moves).
- ``can_arm(force)``: refused before the first state; refused when the vehicle is disarmed but
  not on the ground (falling, carried: arming would start from an unknown state) unless forced.
- ``set_armed(armed)``: arming on the ground leaves the motors idle (setpoint None) until a
  takeoff, a mission or offboard setpoints; arming in the air (forced) holds where it is.
  Disarming stops the motors at once (setpoint None) and drops the navigator (a flying mission
  becomes PAUSED at its current item); TAKEOFF / LAND / RTL / a flying MISSION fall back to HOLD
  (``ModeChanged``). OFFBOARD stays selected, and so does a MISSION still waiting for arming
  (its navigator is kept: arming again starts it). (The commander refuses a disarm in the air
  unless forced.)
- ``request_takeoff(alt_m)``: needs armed ("arm first"). Flies a two-item mission: NAV_TAKEOFF
  where the vehicle is to ``alt_m`` above home (None: the navigator's ``takeoff_alt_m``,
  MIS_TAKEOFF_ALT), then NAV_LOITER_UNLIM there. When the takeoff item is reached:
  ``TakeoffComplete`` and ``ModeChanged(HOLD)``; the loiter holds. In the air it is accepted
  too: the vehicle climbs (or descends) vertically to ``alt_m`` and holds.
- ``start_mission()``: needs an uploaded mission with items ("no mission: upload one first")
  and a mission that can start from here (the navigator's ``check_start``: on the ground the
  first navigation item must be a NAV_TAKEOFF or an item it climbs to vertically first, not a
  LAND or RTL; its MissionError text is the reason). A mission
  paused by HOLD (or RTL / LAND still in the air) resumes from its current item
  (``Navigator.command_resume``); otherwise a new navigator starts on the uploaded mission from
  the current item (see ``set_mission_current``). On the ground disarmed the start is accepted
  and waits for arming (PX4: arming in AUTO/MISSION takes off); armed, it climbs at once. The
  mission is flown with the vehicle's home (``home``) as the local origin, whatever home the
  upload carried (as ArduPilot, and the mission protocol, keep the vehicle's home).
  After MissionComplete the next start flies the mission from item 1 again (unless an item
  was chosen since); ``mission_seq`` stays at the last item until then, so MAVSDK sees the
  mission finished.
- ``set_mission_current(seq)`` (mission numbering 1..N; the runtime converts the wire seq):
  the next start begins at that item; while MISSION is flying, the vehicle goes to it at once
  (a new navigator from where the vehicle is). The navigator has no start index, so the
  guidance flies the items from ``seq`` on and puts the DO_CHANGE_SPEED items before ``seq``
  ahead of them (their speeds stay in force, as PX4 replays them); their events are not
  reported, being before the current item. Events keep the uploaded numbering.
- ``set_mission(mission | None)``: the uploaded mission (None / no items: no mission). A
  mission being flown keeps flying until the next start (or ``set_mission_current``) switches
  to the new one; meanwhile its progress (ItemReached, CurrentItemChanged, MissionComplete) is
  not reported, since MISSION_CURRENT and MISSION_ITEM_REACHED refer to the mission on the
  vehicle, the new one (NOT_STARTED at item 1). A mission waiting for arming switches at once.
- ``request_hold()``: in the air, a flying navigator brakes to a stop on its leg and holds
  (``command_hold``); without one (offboard, a fixed hold) the vehicle holds the position
  where hold started (zero velocity, the yaw it had). On the ground: accepted, nothing moves
  (a mission waiting for arming is dropped).
- ``request_land()`` / ``request_rtl()``: need armed. In the air, a flying navigator is told
  ``command_land`` / ``command_rtl``; otherwise a one-item navigator (NAV_LAND here /
  NAV_RETURN_TO_LAUNCH) flies it. On the ground they are accepted and end at once, as PX4's
  land detector and auto-disarm do ("already landed"): the next step reports Landed and
  DisarmRequested and goes to HOLD.
- ``request_offboard()``: OFFBOARD; each step the setpoint comes from the ``offboard_setpoint``
  callable given to ``step`` (the ``OffboardReceiver.setpoint`` method: called with the
  vehicle's position, yaw and dt, only while OFFBOARD and armed). When it gives None (or no
  callable is given) the vehicle holds where the setpoints stopped. The commander leaves
  OFFBOARD with ``request_hold`` when the stream stops; ``offboard_lost()`` does the same for
  the runtime and reports ``ModeChanged(HOLD)``. A flying mission is dropped (PAUSED).
- ``set_speed(speed_m_s | None)``: the horizontal cruise speed, capped at
  ``max_speed_xy_m_s``; None: back to the parameter. It stays in force (over later
  ``set_navigator_params``) until ``set_speed(None)``, and applies to the flying navigator at
  once. A mission's own DO_CHANGE_SPEED item still wins over it for the rest of that mission
  (the navigator's rule; it has no command to override its mission speed).
- ``set_navigator_params(params)``: takes effect in flight (``Navigator.set_params``).

Landing and disarming. The ground is taken to be at home altitude (no landed flag; the
navigator detects landing itself and the guidance uses the same test, ``on_ground``: within
``land_detect_height_m`` of home, slower than ``land_detect_speed_m_s``, for
``land_detect_time_s``). A navigator that lands ends with Landed and DisarmRequested: the
guidance disarms itself in that step (``armed`` False, setpoint None; forward with
``Commander.notify_armed(False)``) and goes to HOLD (``ModeChanged``). A mission flown to its
end also reports MissionComplete before DisarmRequested. (Not modelled: PX4's auto-disarm of a
vehicle armed on the ground that never takes off, and of a landing in OFFBOARD.)

Events, in order within a step: the mission navigator's CurrentItemChanged / ItemReached (seq in
the mission's 1..N numbering) / PhotoTaken / MissionComplete, Landed, DisarmRequested (classes of
``uautopilot.vehicles.quadrotor.navigator``; the one-item navigators of takeoff / land / RTL report
only Landed
and DisarmRequested), then the guidance's own TakeoffComplete and ModeChanged. Events caused
by a request between two steps come out with the next step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import (
    HomePosition,
    MavCmd,
    MavFrame,
    Mission,
    MissionError,
    MissionItem,
    RallyPoint,
    to_local,
)
from uautopilot.mission.rally import rally_local
from uautopilot.validate import finite_array
from uautopilot.vehicles.events import (
    CurrentItemChanged,
    DisarmRequested,
    GuidanceEvent,
    GuidanceMode,
    ItemReached,
    Landed,
    LandedState,
    MissionComplete,
    MissionState,
    ModeChanged,
    NavEvent,
    PhotoTaken,
    TakeoffComplete,
)
from uautopilot.vehicles.quadrotor.navigator import (
    Navigator,
    NavigatorParams,
    NavigatorRecord,
    NavPhase,
    VehicleStateNed,
    check_start,
    on_ground,
)
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

_NAN = math.nan
_REL = MavFrame.GLOBAL_RELATIVE_ALT
_NO_STATE = "no vehicle state yet: wait for the simulator's first state"

#: ``offboard_setpoint(position_ned (3,), yaw_rad, dt) -> PositionSetpointNed | None``
OffboardSetpointSource = Callable[[np.ndarray, float, float], PositionSetpointNed | None]


@dataclass(frozen=True)
class GuidanceOutput:
    """One step's result.

    setpoint: for the position controller, or None: motors off (disarmed) or idle (armed on
        the ground with nothing to fly).
    armed: the motors may run (False from the step that disarmed after a landing).
    mode: the current mode. landed: on the ground (``is_landed``).
    landed_state: for EXTENDED_SYS_STATE. phase: the active navigator's phase, or None.
    mission_seq: the uploaded mission's current item (1..N), or None without a mission.
    mission_state: for MISSION_CURRENT.
    events: what happened since the previous step, in order (see the module docstring).
    speed_limited: the navigator's reference moved at its speed limit this step
        (``NavigatorOutput.speed_limited``; False without a navigator).
    """

    setpoint: PositionSetpointNed | None
    armed: bool
    mode: GuidanceMode
    landed: bool
    landed_state: LandedState
    phase: NavPhase | None
    mission_seq: int | None
    mission_state: MissionState
    events: tuple[NavEvent | GuidanceEvent, ...]
    speed_limited: bool = False


class _NavKind(Enum):
    MISSION = "mission"  # the uploaded mission
    TAKEOFF = "takeoff"  # one-item navigators for commands: their events are not mission progress
    LAND = "land"
    RTL = "rtl"


def _read_state(state) -> np.ndarray:
    if (
        type(state) is np.ndarray
        and state.dtype == np.float64
        and state.shape == (12,)
        and math.isfinite(sum(state.tolist()))
    ):
        return state.copy()
    return finite_array(state, "state", (12,)).copy()


def _read_dt(dt) -> float:
    if not (type(dt) is float and math.isfinite(dt)):
        dt = float(finite_array(dt, "dt", ()))
    if dt <= 0:
        raise InvalidInputError(f"dt = {dt} s must be > 0")
    return dt


def _hold_setpoint(state: VehicleStateNed) -> PositionSetpointNed:
    return PositionSetpointNed(
        position_ned=state.position_ned.copy(),
        velocity_ned=np.zeros(3),
        acceleration_ned=np.zeros(3),
        yaw_rad=state.yaw_rad,
    )


class Guidance:
    """The runtime's ``Vehicle`` (see ``mavlink_bridge.gcs.commander``) and its per-step guidance.

    home: the vehicle's home, the origin of the local NED frame (state positions are relative
    to it). params: the navigator parameters (default ``NavigatorParams()``).
    See the module docstring for the behaviour.
    """

    def __init__(self, home: HomePosition, params: NavigatorParams | None = None):
        if not isinstance(home, HomePosition):
            raise InvalidInputError(
                f"home must be a uautopilot.mission.model.HomePosition, got {type(home).__name__}"
            )
        params = NavigatorParams() if params is None else params
        if not isinstance(params, NavigatorParams):
            raise InvalidInputError(f"params must be NavigatorParams, got {type(params).__name__}")
        self._home = home
        self._base_params = params
        self._speed: float | None = None  # set_speed override
        self._params = params
        self._armed = False
        self._mode = GuidanceMode.HOLD
        self._state: VehicleStateNed | None = None  # the last one seen
        self._landed = True
        self._ground_time = 0.0
        self._nav: Navigator | None = None
        self._mission_nav: Navigator | None = None  # the last mission flown (its record)
        self._nav_kind: _NavKind | None = None
        self._takeoff_alt = 0.0
        self._ground_landing = False  # land / RTL requested on the ground: end it next step
        self._hold: PositionSetpointNed | None = None  # fixed hold (no navigator)
        self._offboard_hold: PositionSetpointNed | None = None
        # the uploaded mission and its progress
        self._mission: Mission | None = None
        self._current = 1
        self._current_chosen = False  # set_mission_current since the last start
        self._start_seq = 1  # first item of the flying mission navigator
        self._superseded = False  # the flying mission navigator flies a replaced upload
        self._mission_started = False
        self._mission_complete = False
        self._events: list[NavEvent | GuidanceEvent] = []
        self._speed_limited = False  # the navigator's, this step
        self._rally_points: tuple[RallyPoint, ...] = ()

    # --- state ------------------------------------------------------------------------------

    @property
    def home(self) -> HomePosition:
        return self._home

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> GuidanceMode:
        return self._mode

    @property
    def mission_record(self) -> NavigatorRecord | None:
        """What the last mission flown did besides flying: its photos, camera, gimbal and ROI
        actions and jumps (``Navigator.record``); None before a mission started."""
        return None if self._mission_nav is None else self._mission_nav.record

    @property
    def mission(self) -> Mission | None:
        """The uploaded mission (what ``start_mission`` flies next)."""
        return self._mission

    @property
    def params(self) -> NavigatorParams:
        """The navigator parameters in effect (``set_navigator_params`` with ``set_speed``)."""
        return self._params

    def is_landed(self) -> bool:
        """On the ground (True before the first state: nothing is flying)."""
        return self._landed

    # --- configuration ----------------------------------------------------------------------

    def set_home(self, home: HomePosition) -> tuple[bool, str]:
        """Move home (the local origin); refused while armed."""
        if not isinstance(home, HomePosition):
            raise InvalidInputError(
                f"home must be a uautopilot.mission.model.HomePosition, got {type(home).__name__}"
            )
        if self._armed:
            return False, "home cannot move while armed: disarm first"
        self._home = home
        self.set_rally_points(self._rally_points)  # placed around the new home
        return True, ""

    def set_rally_points(self, points) -> None:
        """Rally points (``RallyPoint``s) every RTL from now on may land at (the nearest, if
        nearer than home: ``uautopilot.mission.rally``)."""
        self._rally_points = tuple(points)
        if self._nav is not None:
            self._nav.set_rally_points(rally_local(self._rally_points, self._home))

    def set_navigator_params(self, params: NavigatorParams) -> None:
        """New navigator parameters, in effect from the next step (in flight too)."""
        if not isinstance(params, NavigatorParams):
            raise InvalidInputError(f"params must be NavigatorParams, got {type(params).__name__}")
        self._base_params = params
        self._apply_params()

    def set_speed(self, speed_m_s: float | None) -> tuple[bool, str]:
        """Horizontal cruise speed, m/s, capped at max_speed_xy_m_s; None: the parameter's."""
        reason = ""
        if speed_m_s is not None:
            if isinstance(speed_m_s, bool) or not isinstance(speed_m_s, int | float):
                return False, f"speed {speed_m_s!r} is not a number; give m/s > 0"
            speed_m_s = float(speed_m_s)
            if not (math.isfinite(speed_m_s) and speed_m_s > 0):
                return False, f"speed {speed_m_s} m/s: give a finite speed > 0"
            cap = self._base_params.max_speed_xy_m_s
            if speed_m_s > cap:
                reason = f"speed {speed_m_s} m/s capped at {cap} m/s (max_speed_xy_m_s)"
        self._speed = speed_m_s
        self._apply_params()
        return True, reason

    def _apply_params(self) -> None:
        p = self._base_params
        if self._speed is not None:
            p = replace(p, cruise_speed_m_s=min(self._speed, p.max_speed_xy_m_s))
        self._params = p
        if self._nav is not None:
            self._nav.set_params(p)

    def set_mission(self, mission: Mission | None) -> None:
        """The uploaded mission (None: cleared). See the module docstring for a mission in
        flight."""
        if mission is not None and not isinstance(mission, Mission):
            raise InvalidInputError(
                f"mission must be a uautopilot.mission.model.Mission or None, got "
                f"{type(mission).__name__}"
            )
        self._mission = mission if mission is not None and mission.items else None
        self._current = 1
        self._current_chosen = False
        self._mission_started = False
        self._mission_complete = False
        if self._nav_kind is not _NavKind.MISSION:
            return
        if self._nav.flying and self._mission is None:
            # cleared in flight (MISSION_CLEAR_ALL): stop flying it and hold here, as PX4 does;
            # it was flown to its end although a download showed 0 items
            self._drop_nav()
            self._hold = _hold_setpoint(self._state) if self._state is not None else None
            self._change_mode(GuidanceMode.HOLD, "mission cleared in flight: HOLD")
            return
        if self._nav.flying:
            self._superseded = True
            return
        # a mission still waiting for arming switches to the new one now
        self._drop_nav()
        if self._mission is None:
            self._change_mode(GuidanceMode.HOLD, "mission cleared: HOLD")
            return
        ok, reason = self._start_mission_at(1)
        if not ok:
            self._change_mode(GuidanceMode.HOLD, f"new mission: {reason}")

    # --- the Vehicle requests ---------------------------------------------------------------

    def can_arm(self, force: bool) -> tuple[bool, str]:
        if self._state is None:
            return False, _NO_STATE
        if not self._armed and not self._landed and not force:
            height = -float(self._state.position_ned[2])
            speed = float(np.linalg.norm(self._state.velocity_ned))
            return False, (
                f"not on the ground ({height:.1f} m above home, {speed:.1f} m/s): land it "
                "first, or force arming"
            )
        return True, ""

    def set_armed(self, armed: bool) -> None:
        armed = bool(armed)
        if armed == self._armed:
            return
        self._armed = armed
        if armed:
            if self._state is not None and not self._landed and self._nav is None:
                if self._mode is not GuidanceMode.OFFBOARD:
                    self._hold = _hold_setpoint(self._state)
                    self._change_mode(GuidanceMode.HOLD, "armed in the air: HOLD")
            return
        self._hold = None
        self._offboard_hold = None
        self._ground_landing = False
        waiting = self._nav_kind is _NavKind.MISSION and not self._nav.flying
        if not waiting:
            self._drop_nav()  # a mission still waiting for arming stays (re-arming starts it)
        if self._mode in (GuidanceMode.TAKEOFF, GuidanceMode.LAND, GuidanceMode.RTL) or (
            self._mode is GuidanceMode.MISSION and self._nav is None
        ):
            self._change_mode(GuidanceMode.HOLD, "disarmed: HOLD")

    def request_takeoff(self, alt_m: float | None) -> tuple[bool, str]:
        if self._state is None:
            return False, _NO_STATE
        if not self._armed:
            return False, "not armed: arm first"
        if alt_m is None:
            alt = self._params.takeoff_alt_m
        else:
            if isinstance(alt_m, bool) or not isinstance(alt_m, int | float):
                return False, f"takeoff altitude {alt_m!r} is not a number"
            alt = float(alt_m)
            if not (math.isfinite(alt) and alt > 0):
                return False, (
                    f"takeoff altitude {alt} m: give a finite altitude > 0 m above home "
                    "(or none for MIS_TAKEOFF_ALT)"
                )
        items = (
            MissionItem(1, _REL, MavCmd.NAV_TAKEOFF, param4=_NAN, x=_NAN, y=_NAN, z=alt),
            MissionItem(2, _REL, MavCmd.NAV_LOITER_UNLIM, param4=_NAN, x=_NAN, y=_NAN, z=alt),
        )
        ok, reason = self._start_synthetic(_NavKind.TAKEOFF, items)
        if ok:
            self._takeoff_alt = alt
            self._mode = GuidanceMode.TAKEOFF
        return ok, reason

    def request_land(self) -> tuple[bool, str]:
        return self._land_or_return(GuidanceMode.LAND)

    def request_rtl(self) -> tuple[bool, str]:
        return self._land_or_return(GuidanceMode.RTL)

    def request_hold(self) -> tuple[bool, str]:
        self._ground_landing = False
        self._mode = GuidanceMode.HOLD
        self._offboard_hold = None
        nav = self._nav
        if nav is not None and nav.flying:
            nav.command_hold()
            return True, ""
        self._drop_nav()
        if self._state is not None and self._armed and not self._landed:
            self._hold = _hold_setpoint(self._state)
        else:
            self._hold = None  # on the ground: nothing moves
        return True, ""

    def start_mission(self) -> tuple[bool, str]:
        if self._mission is None:
            return False, "no mission: upload one first"
        if self._state is None:
            return False, _NO_STATE
        nav = self._nav
        if (
            self._nav_kind is _NavKind.MISSION
            and not self._superseded
            and not self._current_chosen
            and nav.flying
        ):
            nav.command_resume()
            self._mode = GuidanceMode.MISSION
            self._hold = None
            return True, ""
        first = 1 if self._mission_complete and not self._current_chosen else self._current
        return self._start_mission_at(first)

    def request_offboard(self) -> tuple[bool, str]:
        if self._state is None:
            return False, _NO_STATE
        self._drop_nav()
        self._ground_landing = False
        self._hold = None
        self._offboard_hold = None
        self._mode = GuidanceMode.OFFBOARD
        return True, ""

    def offboard_lost(self) -> tuple[bool, str]:
        """The offboard stream stopped: HOLD (reported as ``ModeChanged``). No-op outside
        OFFBOARD."""
        if self._mode is not GuidanceMode.OFFBOARD:
            return True, ""
        ok, reason = self.request_hold()
        self._events.append(ModeChanged(GuidanceMode.HOLD, "offboard setpoints stopped: HOLD"))
        return ok, reason

    def set_mission_current(self, seq: int) -> tuple[bool, str]:
        """Make mission item ``seq`` (1..N) the current one (see the module docstring)."""
        if self._mission is None:
            return False, "no mission: upload one first"
        n = len(self._mission.items)
        if isinstance(seq, bool) or not isinstance(seq, int | np.integer) or not 1 <= seq <= n:
            return False, f"item {seq!r} does not exist: the mission has items 1..{n}"
        seq = int(seq)
        if self._mode is GuidanceMode.MISSION and self._nav_kind is _NavKind.MISSION:
            return self._start_mission_at(seq)
        self._current = seq
        self._current_chosen = True
        self._mission_complete = False
        return True, ""

    # --- the step ---------------------------------------------------------------------------

    def step(
        self, state, dt: float, offboard_setpoint: OffboardSetpointSource | None = None
    ) -> GuidanceOutput:
        """One control period. state: (12,) quadrotor state [x y z | vx vy vz | roll pitch yaw
        | p q r] in the NED frame with its origin at home; dt: s. offboard_setpoint: the
        ``OffboardReceiver.setpoint`` method (called only while OFFBOARD and armed)."""
        x = _read_state(state)
        dt = _read_dt(dt)
        vs = VehicleStateNed(x[0:3], x[3:6], float(x[8]), landed=None, armed=self._armed)
        self._update_landed(vs, dt)
        setpoint: PositionSetpointNed | None = None
        phase: NavPhase | None = None
        self._speed_limited = False
        if self._ground_landing:
            self._ground_landing = False
            self._events += [Landed(), DisarmRequested()]
            self._landed = True
            self._disarmed_by_landing("already landed: disarmed")
        if self._nav is not None:
            setpoint, phase = self._step_nav(vs, dt)
        elif self._mode is GuidanceMode.OFFBOARD and self._armed:
            setpoint = self._step_offboard(vs, dt, offboard_setpoint)
        elif self._hold is not None:
            setpoint = self._hold
        if not self._armed:
            setpoint = None
            self._offboard_hold = None
        events, self._events = tuple(self._events), []
        return GuidanceOutput(
            setpoint=setpoint,
            armed=self._armed,
            mode=self._mode,
            landed=self._landed,
            landed_state=self._landed_state(phase),
            phase=phase,
            mission_seq=self._current if self._mission is not None else None,
            mission_state=self._mission_state(),
            events=events,
            speed_limited=self._speed_limited,
        )

    def _update_landed(self, vs: VehicleStateNed, dt: float) -> None:
        first = self._state is None
        self._state = vs
        p = self._params
        if not on_ground(vs, p):
            self._landed = False
            self._ground_time = 0.0
        elif first:
            self._landed = True
            self._ground_time = p.land_detect_time_s
        else:
            self._ground_time += dt
            if self._ground_time >= p.land_detect_time_s - 1e-9:
                self._landed = True

    def _step_nav(self, vs: VehicleStateNed, dt: float):
        nav = self._nav
        try:
            out = nav.step(vs, dt)
        except MissionError as exc:  # the ground state changed since the request
            self._drop_nav()
            self._hold = _hold_setpoint(vs) if self._armed and not self._landed else None
            self._change_mode(GuidanceMode.HOLD, f"cannot fly: {exc}; HOLD")
            return self._hold, None
        self._speed_limited = out.speed_limited
        kind = self._nav_kind
        report = kind is _NavKind.MISSION and not self._superseded
        if report and nav.flying and self._mode is GuidanceMode.MISSION:
            self._mission_started = True
        for ev in out.events:
            if isinstance(ev, CurrentItemChanged | ItemReached):
                if report and ev.seq >= self._start_seq:
                    self._events.append(ev)
                    if isinstance(ev, CurrentItemChanged):
                        self._current = ev.seq
                elif (
                    kind is _NavKind.TAKEOFF
                    and isinstance(ev, ItemReached)
                    and ev.seq == 1
                    and self._mode is GuidanceMode.TAKEOFF
                ):
                    self._events.append(TakeoffComplete(self._takeoff_alt))
                    self._change_mode(
                        GuidanceMode.HOLD, f"takeoff complete at {self._takeoff_alt:g} m: HOLD"
                    )
            elif isinstance(ev, MissionComplete):
                if report:
                    self._events.append(ev)
                    self._mission_complete = True
            elif isinstance(ev, PhotoTaken):
                if report:
                    self._events.append(ev)
            elif isinstance(ev, Landed):
                self._events.append(ev)
                self._landed = True
                self._ground_time = self._params.land_detect_time_s
            elif isinstance(ev, DisarmRequested):
                self._events.append(ev)
        if out.disarm_request:
            done = report and self._mission_complete
            self._disarmed_by_landing(
                "mission complete: landed and disarmed" if done else "landed: disarmed"
            )
            return None, out.phase
        return out.setpoint, out.phase

    def _step_offboard(self, vs: VehicleStateNed, dt: float, source) -> PositionSetpointNed:
        sp = None
        if source is not None:
            sp = source(vs.position_ned.copy(), vs.yaw_rad, dt)
            if sp is not None and not isinstance(sp, PositionSetpointNed):
                raise InvalidInputError(
                    f"offboard_setpoint returned {type(sp).__name__}; it must return a "
                    "PositionSetpointNed or None"
                )
        if sp is None:
            if self._offboard_hold is None:
                self._offboard_hold = _hold_setpoint(vs)
            return self._offboard_hold
        self._offboard_hold = None
        return sp

    def _landed_state(self, phase: NavPhase | None) -> LandedState:
        if phase is NavPhase.TAKEOFF and self._armed:
            return LandedState.TAKEOFF
        if self._landed:
            return LandedState.ON_GROUND
        if phase is NavPhase.LAND:
            return LandedState.LANDING
        return LandedState.IN_AIR

    def _mission_state(self) -> MissionState:
        if self._mission is None:
            return MissionState.NO_MISSION
        if (
            self._nav_kind is _NavKind.MISSION
            and not self._superseded
            and self._mode is GuidanceMode.MISSION
            and self._nav.flying
        ):
            return MissionState.ACTIVE
        if self._mission_complete:
            return MissionState.COMPLETE
        if self._mission_started:
            return MissionState.PAUSED
        return MissionState.NOT_STARTED

    # --- helpers ----------------------------------------------------------------------------

    def _change_mode(self, mode: GuidanceMode, reason: str) -> None:
        if mode is not self._mode:
            self._mode = mode
            self._events.append(ModeChanged(mode, reason))

    def _drop_nav(self) -> None:
        self._nav = None
        self._nav_kind = None
        self._superseded = False

    def _set_nav(self, nav: Navigator, kind: _NavKind) -> None:
        self._drop_nav()
        self._nav = nav
        self._nav_kind = kind
        nav.set_rally_points(rally_local(self._rally_points, self._home))
        if kind is _NavKind.MISSION:
            self._mission_nav = nav
        self._hold = None
        self._offboard_hold = None
        self._ground_landing = False

    def _disarmed_by_landing(self, reason: str) -> None:
        self._drop_nav()
        self._armed = False
        self._hold = None
        self._offboard_hold = None
        self._change_mode(GuidanceMode.HOLD, reason)

    def _start_synthetic(self, kind: _NavKind, items: tuple[MissionItem, ...]) -> tuple[bool, str]:
        local = to_local(Mission(self._home, items))
        try:
            check_start(local, self._state, self._params)
            nav = Navigator(local, self._params)
        except MissionError as exc:
            return False, str(exc)
        self._set_nav(nav, kind)
        return True, ""

    def _start_mission_at(self, seq: int) -> tuple[bool, str]:
        try:
            local = to_local(replace(self._mission, home=self._home))
            k = seq - 1
            carried = tuple(li for li in local.items[:k] if li.command == MavCmd.DO_CHANGE_SPEED)
            flown = replace(local, items=carried + local.items[k:])
            check_start(flown, self._state, self._params)
            nav = Navigator(flown, self._params)
        except MissionError as exc:
            where = "" if exc.seq is not None or seq == 1 else f" from item {seq}"
            return False, f"mission cannot start{where}: {exc}"
        self._set_nav(nav, _NavKind.MISSION)
        self._mode = GuidanceMode.MISSION
        self._start_seq = seq
        self._current = seq
        self._current_chosen = False
        self._mission_complete = False
        return True, ""

    def _land_or_return(self, mode: GuidanceMode) -> tuple[bool, str]:
        if self._state is None:
            return False, _NO_STATE
        if not self._armed:
            return False, "not armed: nothing to land (arm and take off first)"
        nav = self._nav
        if nav is not None and nav.flying:
            if mode is GuidanceMode.LAND:
                nav.command_land()
            else:
                nav.command_rtl()
            self._mode = mode
            self._hold = None
            return True, ""
        if self._landed or on_ground(self._state, self._params):
            self._drop_nav()
            self._hold = None
            self._ground_landing = True  # ends next step, as PX4's land detector
            self._mode = mode
            return True, ""
        if mode is GuidanceMode.LAND:
            item = MissionItem(1, _REL, MavCmd.NAV_LAND, param4=_NAN, x=_NAN, y=_NAN, z=0.0)
            kind = _NavKind.LAND
        else:
            item = MissionItem(1, MavFrame.MISSION, MavCmd.NAV_RETURN_TO_LAUNCH)
            kind = _NavKind.RTL
        ok, reason = self._start_synthetic(kind, (item,))
        if ok:
            self._mode = mode
        return ok, reason
