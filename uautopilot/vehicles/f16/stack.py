"""The F-16's flight stack: fixed-wing navigation, the U-state-space autopilot and the gate,
behind the interface of ``uautopilot.vehicles.stack`` (the runtime runs it in its one loop in
place of the quadrotor's guidance and cascade).

The aircraft is airborne and trimmed from time 0 (``sim.server.F16Vehicle``), so:

- armed = autopilot engaged. Disengaged (the start, or after a disarm), the controls are held at
  the design trim (the surfaces and throttle JSBSim trimmed the design condition with); on
  engaging, the autopilot is reset and flies whatever the navigator asks: before a mission is
  started, an orbit through where the aircraft is (HOLD). Disarming in the air needs force,
  as for the quadrotor (``is_landed`` is False).
- start mission: the validated mission from its first item (PX4's fixed-wing MISSION); after
  the last item the aircraft orbits in MISSION.
- hold: orbit where the aircraft is now; RTL: fly home and orbit it; land, takeoff and
  offboard are refused with the reason (no runway model, no offboard setpoints for the F-16).
- mission upload: ``validate(mission)`` runs ``check_f16_mission`` for the aircraft as last
  seen (position, speed, fuel): an unreachable waypoint is a MissionError with the item, the
  reason and the MAV_MISSION_RESULT, which the mission protocol sends back in MISSION_ACK and a
  STATUSTEXT.
- the gate: a command that is not finite is replaced by the trim; every command is clipped to
  ``state.COMMAND_MIN`` .. ``COMMAND_MAX``.

The autopilot is designed on a linearisation at the trim of the first state the stack sees
(its height above home, airspeed and heading): ``linearise`` is given by the caller (the
application layer passes ``sim.f16.linearise_trim``, JSBSim's own linearisation; this package
imports no JSBSim), as ``sim.f16_flight`` designs it at the start. The fuel on board is the
state's (``state.FUEL``); ``fuel_kg`` is the start fuel the design trim is computed with.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import HomePosition, Mission, MissionError
from uautopilot.vehicles.events import (
    CurrentItemChanged,
    GuidanceMode,
    ItemReached,
    LandedState,
    MissionState,
    ModeChanged,
)
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.autopilot import F16Autopilot, F16Gains, F16Limits, F16Setpoint
from uautopilot.vehicles.f16.model import F16LinearModel
from uautopilot.vehicles.f16.navigation import (
    F16Navigator,
    F16NavParams,
    F16NavPhase,
    check_f16_mission,
)

_NO_STATE = "no state from the simulator yet"


@dataclass(frozen=True)
class F16GuidanceOutput:
    """One step of the F-16's guidance (the fields the runtime reads of ``GuidanceOutput``).

    setpoint: the autopilot's setpoint this step, or None: disengaged (trim held).
    armed: the autopilot is engaged. phase: the navigator's. mission_seq: the uploaded
    mission's current item (1..N), None without a mission. target_ned: the point flown to or
    orbited.
    """

    setpoint: F16Setpoint | None
    armed: bool
    mode: GuidanceMode
    landed: bool
    landed_state: LandedState
    phase: F16NavPhase
    mission_seq: int | None
    mission_state: MissionState
    events: tuple
    target_ned: tuple[float, float, float]


class F16Stack:
    """The F-16's guidance (the commander's Vehicle), autopilot and gate (module docstring).

    home: the NED origin (the simulator's). dt: control period, s. linearise: the design
    model, ``linearise(home=, height_m=, airspeed_m_s=, heading_rad=, fuel_kg=,
    terrain_amsl_m=, physics_hz=) -> F16LinearModel`` (module docstring). fuel_kg: the fuel
    of the design trim. terrain_amsl_m: flat terrain altitude (None: home's).
    """

    n_command = S.N_COMMAND

    def __init__(
        self,
        home: HomePosition,
        dt: float,
        *,
        linearise: Callable[..., F16LinearModel],
        nav: F16NavParams | None = None,
        limits: F16Limits | None = None,
        gains: F16Gains | None = None,
        fuel_kg: float = S.DEFAULT_FUEL_KG,
        terrain_amsl_m: float | None = None,
    ) -> None:
        if not isinstance(home, HomePosition):
            raise InvalidInputError(f"home: {type(home).__name__} given, a HomePosition expected")
        if not callable(linearise):
            raise InvalidInputError(
                "linearise: give the F-16's design model, e.g. sim.f16.linearise_trim"
            )
        self.home = home
        self.dt = float(dt)
        self._linearise = linearise
        self.nav_params = nav if nav is not None else F16NavParams()
        self.limits = limits if limits is not None else F16Limits()
        self.gains = gains if gains is not None else F16Gains()
        self.fuel_kg = float(fuel_kg)
        self.terrain_amsl_m = terrain_amsl_m
        self.nav = F16Navigator(self.nav_params)
        self.autopilot: F16Autopilot | None = None
        self.trim_command: np.ndarray | None = None
        self.mission: Mission | None = None
        self.current = 1
        self._state: np.ndarray | None = None
        self._armed = False
        self._engaged = False  # the autopilot flew the previous step (reset on engaging)
        self._mode = GuidanceMode.HOLD
        self._started = False
        self._events: list = []

    # --- the design ------------------------------------------------------------------------

    def _design(self, x: np.ndarray) -> None:
        """The autopilot on JSBSim's linearisation at the trim of the first state."""
        model = self._linearise(
            home=self.home,
            height_m=-float(x[S.D]),
            airspeed_m_s=float(x[S.AIRSPEED]),
            heading_rad=float(x[S.PSI]),
            fuel_kg=self.fuel_kg,
            terrain_amsl_m=self.terrain_amsl_m,
            physics_hz=1.0 / self.dt,
        )
        self.autopilot = F16Autopilot(model, dt=self.dt, limits=self.limits, gains=self.gains)
        self.trim_command = np.array(model.u_trim, dtype=float)

    # --- the Vehicle requests (commander) --------------------------------------------------

    @property
    def guidance(self) -> F16Stack:
        """The commander's Vehicle (this object)."""
        return self

    def is_landed(self) -> bool:
        return False  # airborne from time 0; reaching the ground ends the simulation

    def can_arm(self, force: bool) -> tuple[bool, str]:
        if self._state is None:
            return False, _NO_STATE
        return True, ""

    def set_armed(self, armed: bool) -> None:
        self._armed = bool(armed)

    def request_takeoff(self, alt_m: float | None) -> tuple[bool, str]:
        return False, "the F-16 is airborne (it starts in flight): no takeoff"

    def request_land(self) -> tuple[bool, str]:
        return False, "the F-16 cannot land (no runway model): use RTL to orbit home"

    def request_offboard(self) -> tuple[bool, str]:
        return False, "no offboard setpoints for the F-16: fly a mission"

    def request_hold(self) -> tuple[bool, str]:
        if self._state is None:
            return False, _NO_STATE
        self.nav = F16Navigator(self.nav_params)  # idle: an orbit through where it is
        self._started = False
        self._mode = GuidanceMode.HOLD
        return True, ""

    def request_rtl(self) -> tuple[bool, str]:
        if self._state is None:
            return False, _NO_STATE
        self.nav.return_to_launch()
        self._started = False
        self._mode = GuidanceMode.RTL
        return True, ""

    def set_rally_points(self, points) -> None:
        """Kept for download only: the F-16's RTL orbits home (it does not land)."""
        del points

    def start_mission(self) -> tuple[bool, str]:
        if self.mission is None:
            return False, "no mission: upload one first"
        if self._state is None:
            return False, _NO_STATE
        if self.current != 1:
            return False, (
                f"item {self.current}: the F-16 flies a mission from its first item; set the "
                "current item to 1"
            )
        try:
            self.nav.load(self.mission, self._state, terrain_amsl_m=self.terrain_amsl_m)
        except MissionError as exc:  # the aircraft has moved since the upload
            return False, str(exc)
        self.nav.start()
        self._started = True
        self._mode = GuidanceMode.MISSION
        self._events.append(CurrentItemChanged(1))
        return True, ""

    @property
    def mission_record(self):
        """What the mission did besides flying, as the quadrotor's ``NavigatorRecord``: the
        DO_JUMPs taken (no photos or camera actions: the aircraft carries no camera)."""
        from uautopilot.vehicles.quadrotor.navigator import NavigatorRecord

        return NavigatorRecord(photos=(), actions=(), jumps=dict(self.nav.jumps), endless=None)

    def set_speed(self, speed_m_s: float | None) -> tuple[bool, str]:
        return False, "speed changes: put a DO_CHANGE_SPEED item in the mission"

    def set_mission_current(self, seq: int) -> tuple[bool, str]:
        if self.mission is None:
            return False, "no mission: upload one first"
        n = len(self.mission.items)
        if isinstance(seq, bool) or not isinstance(seq, int | np.integer) or not 1 <= seq <= n:
            return False, f"item {seq!r} does not exist: the mission has items 1..{n}"
        if self._started and int(seq) != self.current:
            return False, "the F-16 flies its mission in order: restart it from item 1"
        self.current = int(seq)
        return True, ""

    # --- the mission ------------------------------------------------------------------------

    def validate(self, mission: Mission) -> None:
        """MissionError (with the reason and MAV_MISSION_RESULT) if the aircraft, as last seen,
        cannot fly ``mission``."""
        if self._state is None:
            raise MissionError(f"cannot check the mission: {_NO_STATE}")
        x = self._state
        check_f16_mission(
            mission,
            self.nav_params,
            start_ned=(float(x[S.N]), float(x[S.E]), float(x[S.D])),
            fuel_kg=float(x[S.FUEL]),
            terrain_amsl_m=self.terrain_amsl_m,
        )

    def set_mission(self, mission: Mission | None) -> None:
        """The uploaded (validated) mission; a new one stops the one flown (HOLD)."""
        self.mission = mission if mission is not None and mission.items else None
        self.current = 1
        if self._started:
            self._started = False
            self.request_hold()
            self._events.append(ModeChanged(GuidanceMode.HOLD, "new mission: HOLD"))

    # --- the step ---------------------------------------------------------------------------

    def step(self, x: np.ndarray, dt: float, offboard=None) -> tuple[np.ndarray, F16GuidanceOutput]:
        """Navigation -> autopilot -> gate: the command (4,) and what the guidance did."""
        first = self._state is None
        self._state = x
        if first:
            self._design(x)
        out = self.nav.step(x, dt)
        events = self._events
        self._events = []
        for ev in out.events:
            if isinstance(ev, ItemReached | CurrentItemChanged) and ev.seq < 1:
                continue  # the return-home orbit (seq 0): not a mission item
            if isinstance(ev, CurrentItemChanged):
                self.current = ev.seq
            events.append(ev)
        engaged = self._armed
        if engaged and not self._engaged:
            self.autopilot.reset()
        self._engaged = engaged
        u = self.autopilot.step(x, out.setpoint, dt) if engaged else self.trim_command
        if not np.isfinite(u).all():  # the gate: never hand the simulator a NaN
            u = self.trim_command
        u = np.clip(u, S.COMMAND_MIN, S.COMMAND_MAX)
        if self.mission is None:
            state = MissionState.NO_MISSION
        elif self.nav.complete:
            state = MissionState.COMPLETE
        elif self._started:
            state = MissionState.ACTIVE
        else:
            state = MissionState.NOT_STARTED
        return u, F16GuidanceOutput(
            setpoint=out.setpoint if engaged else None,
            armed=self._armed,
            mode=self._mode,
            landed=False,
            landed_state=LandedState.IN_AIR,
            phase=out.phase,
            mission_seq=self.current if self.mission is not None else None,
            mission_state=state,
            events=tuple(events),
            target_ned=out.target_ned,
        )

    def alpha_deg(self, x: np.ndarray) -> float:
        """Angle of attack for telemetry (NAMED_VALUE_FLOAT "alpha"), degrees."""
        return math.degrees(float(x[S.ALPHA]))

    def attitude_target(self) -> None:
        return None  # the autopilot's setpoint is speed, flight path and course, not attitude

    @property
    def flying(self) -> bool:
        """The autopilot flew the last step (engaged)."""
        return self._engaged

    #: the top of ``telemetry_command``'s range: throttle in percent
    telemetry_max = 100.0

    def telemetry_command(self, u: np.ndarray) -> np.ndarray:
        """The four 'motor' values of the telemetry snapshot: the throttle (0..100 %) on each,
        so VFR_HUD's throttle is the F-16's."""
        return np.full(4, 100.0 * float(u[S.THROTTLE]))

    @property
    def controller(self) -> F16Autopilot | None:
        """The autopilot (None before the first state: it is designed at that trim)."""
        return self.autopilot

    def apply_params(self, values: Mapping[str, float]) -> list[str]:
        """The parameter table is the quadrotor's: nothing in it applies to the F-16."""
        return []

    def record_row(self, g: F16GuidanceOutput, x: np.ndarray) -> tuple:
        """(setpoint row, cruising, saturated, limit flags) for the runtime's record: the
        setpoint as (airspeed, down, course, course rate), or NaN disengaged; cruising = on a
        leg; no limit flags (the quadrotor's tilt / acceleration / velocity: NaN)."""
        sp = g.setpoint
        row = (
            (sp.airspeed_m_s, sp.down_m, sp.course_rad, sp.course_rate_rad_s)
            if sp is not None
            else (math.nan,) * 4
        )
        return row, g.phase is F16NavPhase.LEG, False, (math.nan,) * 3
