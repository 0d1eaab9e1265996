"""Mission navigator: turns a mission into a smooth position setpoint for the outer loop.

Pure and deterministic: ``step(state, dt)`` in, ``NavigatorOutput`` out; no clock (time is the
sum of the dt given). One step per control period; the runtime reads the vehicle state, calls
the navigator, hands ``output.setpoint`` to the position controller, and acts on the arm and
disarm requests and the events (MISSION_CURRENT, MISSION_ITEM_REACHED, ...).

How a mission is flown (PX4's multicopter mission behaviour, simplified):
- The setpoint is a "carrot" that moves along the straight line from where the previous item
  ended to the next item's position, with a jerk-limited speed profile (PX4's auto
  trajectories, ``uautopilot.vehicles.quadrotor.smoothing``): its acceleration changes at most
  at jerk_m_s3 (MPC_JERK_AUTO) up to the acceleration limit, it reaches the cruise speed and
  brakes to stop exactly at the item, so the setpoint never jumps, its velocity and
  acceleration are continuous, and it always lies on the leg line. Feed-forward velocity,
  acceleration and jerk are the carrot's own (along the line; on a curve the lateral
  acceleration is left to the controller's feedback). Horizontal speed is limited by the
  cruise speed (DO_CHANGE_SPEED overrides it), vertical speed by the climb and descent
  limits; a sloped leg gets the speed that respects both.
- Like PX4's MPC_XY_ERR_MAX, the carrot waits for a vehicle that falls behind: its progress
  slows linearly from full speed at a tracking error of max_tracking_error/2 to a stop at
  max_tracking_error (PX4 starts slowing at zero error; a dead band keeps a well-tracking
  vehicle at the commanded speed).
- An item is reached when the carrot has arrived, the vehicle is within the acceptance radius
  horizontally and alt_acceptance vertically, and (if the item gives a yaw) the yaw setpoint
  has turned to it; then a hold time (WAYPOINT param1, LOITER_TIME param1) runs.
- Yaw: 0 = north, positive clockwise seen from above (NED), as MAVLink's degrees. A
  WAYPOINT's param4 gives the heading in degrees; NaN faces along the leg (legs shorter than
  0.5 m horizontally keep the heading). 0 means north, as MAVLink says (write nan in a file
  for along-track). The yaw setpoint turns at most yaw_rate_max per second.
- TAKEOFF climbs vertically where the vehicle is (its latitude/longitude are not flown to).
  LAND flies to its position (if given) at the current altitude, then descends: at the
  descent speed above land_alt1, at land_speed below land_alt2, blended in between (PX4's
  MPC_LAND_ALT1/2). RTL climbs to rtl_alt if lower (not when already over its destination),
  flies to home, or to the nearest rally point if one is nearer (``set_rally_points``; PX4's
  RTL_TYPE 0), and lands.
- Landed: if the state carries ``landed`` (the simulator's ground contact, or
  EXTENDED_SYS_STATE), the carrot keeps descending at land speed until it says so. Otherwise
  the ground is taken to be at home altitude: the carrot stops there and landing is detected
  when the vehicle has been within land_detect_height of it, moving slower than
  land_detect_speed, for land_detect_time. Landing on ground higher than home needs the flag.
- The mission ends with a landing: after the last item the vehicle lands where it is (if the
  mission did not land it); a LAND or RTL item must be the last item. Landing ends in Landed,
  MissionComplete and DisarmRequested events and ``disarm_request = True``.
- Starting on the ground (landed flag, or within land_detect_height of home and still) needs a
  NAV_TAKEOFF as the first navigation item, or an item with a position or altitude, which the
  vehicle first climbs to vertically where it is (at least takeoff_alt_m; PX4's rule, where
  ArduCopter refuses the mission); a LAND or RTL first is refused (``check_start``). The
  navigator asks to be armed and waits while ``state.armed`` is False.
- DO_CHANGE_SPEED applies at once (it is not a navigation item): param1 0 or 1 sets the
  horizontal speed, 2 the climb speed, 3 the descent speed; param2 -1 keeps the speed, -2 goes
  back to the parameter. The override is capped by max_speed_xy / max climb / max descent and
  stays in force for the rest of the mission, over a later set_params cruise speed (as in PX4).
- CONDITION_YAW holds the position and turns the yaw setpoint: param1 the angle (absolute from
  north, or relative if param4 = 1), param2 the rate in deg/s (0: yaw_rate_max, never faster),
  param3 -1 counter-clockwise, 1 clockwise, 0 the shortest way (absolute) / clockwise
  (relative). The mission goes on when the turn is done.
- Commands (``command_hold``, ``command_resume``, ``command_rtl``, ``command_land``) brake the
  carrot to a stop on its current line first, so the setpoint stays continuous and on the line.
  A commanded landing ends in Landed and DisarmRequested, without MissionComplete.
- ``autocontinue`` is not acted on; every item continues.
- DO_JUMP / DO_JUMP_TAG: to the target item (tag) param2 times in all, for ever if -1 (the
  mission then never ends; ``record.endless`` names the item). A jump's count is never reset
  (PX4's and ArduPilot's rule), so an inner loop runs its repeats once in the whole mission.
- NAV_LOITER_TURNS (ArduCopter): to the nearest point of the circle of radius |param3| round
  the position, then param1 turns along it (param3 > 0 clockwise), facing the centre; radius 0
  turns on the spot. NAV_LOITER_TO_ALT: to the position, then to altitude z. NAV_DELAY: holds
  param1 s. A loiter "here" at altitude 0 in a relative frame keeps the altitude (ArduPilot).
- NAV_SPLINE_WAYPOINT: the carrot follows a cubic Hermite curve from where the leg starts to the
  point, tangents by Catmull-Rom from the points before and after (so consecutive splines join
  smoothly), altitude straight from point to point; its speed is capped by the curvature
  (v^2 kappa <= accel_xy).
- DO_SET_ROI_LOCATION / DO_SET_ROI / DO_SET_ROI_NONE: while a region of interest is set the yaw
  setpoint points at it (rate limited), over the items' own yaw (PX4).
- CONDITION_DELAY / CONDITION_DISTANCE (ArduPilot): the DO items after it run when param1 s
  have passed, or the vehicle is within param1 m of the next navigation item's point, while that
  item flies; if it ends first they are dropped.
- DO_SET_HOME moves where RTL returns; DO_LAND_START is passed. Camera and gimbal items go to
  ``uautopilot.mission.payload.Camera``; ``record`` has its photos and actions and the jumps;
  each photo is also a PhotoTaken event of its step.
- A .plan's hoverSpeed is the horizontal speed until a DO_CHANGE_SPEED (and what -2 restores).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields
from enum import Enum

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.frames import wrap_angle
from uautopilot.mission.model import (
    CAMERA_COMMANDS,
    CONDITION_COMMANDS,
    NAV_COMMANDS,
    RELATIVE_FRAMES,
    ROI_LOCATION,
    ROI_NONE,
    ROI_WPINDEX,
    ROI_WPNEXT,
    SPEED_DEFAULT,
    SPEED_NO_CHANGE,
    LocalItem,
    LocalMission,
    MavCmd,
    MavMissionResult,
    MissionError,
    command_name,
)
from uautopilot.mission.payload import Camera, PayloadAction, PhotoRecord
from uautopilot.mission.rally import nearest_return
from uautopilot.validate import finite_array
from uautopilot.vehicles.events import (
    CurrentItemChanged,
    DisarmRequested,
    ItemReached,
    Landed,
    MissionComplete,
    NavEvent,
    PhotoTaken,
)
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed
from uautopilot.vehicles.quadrotor.smoothing import advance, stop_distance

_MIN_HEADING_LEG_M = 0.5  # shorter horizontal legs keep the heading instead of facing along
_EPS = 1e-12


@dataclass(frozen=True)
class NavigatorParams:
    """Navigator tuning; SI units. Defaults are PX4's where a PX4 parameter exists.

    cruise_speed_m_s: horizontal speed along legs (PX4 MPC_XY_CRUISE is 5 m/s; 2 m/s here, the
        speed our quadrotor acceptance flights use).
    max_speed_xy_m_s: cap on any horizontal speed, DO_CHANGE_SPEED included (MPC_XY_VEL_MAX).
    max_climb_speed_m_s, max_descent_speed_m_s: vertical speed limits (MPC_Z_VEL_MAX_UP/DN).
    accel_xy_m_s2, accel_z_m_s2: acceleration limits of the carrot (MPC_ACC_HOR, MPC_ACC_DOWN_MAX).
    jerk_m_s3: jerk limit of the carrot along its line (MPC_JERK_AUTO, PX4's default 4 m/s^3).
    acceptance_radius_m: horizontal acceptance radius when an item gives 0 or NaN (PX4's
        NAV_ACC_RAD is 10 m, sized for fixed wings; 1 m here).
    alt_acceptance_m: vertical acceptance (NAV_MC_ALT_RAD).
    takeoff_alt_m: takeoff altitude above home when NAV_TAKEOFF gives NaN (MIS_TAKEOFF_ALT).
    land_speed_m_s: final descent speed (MPC_LAND_SPEED).
    land_alt1_m, land_alt2_m: heights above home between which the descent slows from the
        descent limit to land_speed (MPC_LAND_ALT1, MPC_LAND_ALT2).
    yaw_rate_max_rad_s: yaw setpoint rate limit (MPC_YAWRAUTO_MAX, 45 deg/s).
    rtl_alt_m: return altitude above home (PX4 RTL_RETURN_ALT is 60 m; 30 m here).
    max_tracking_error_m: the carrot stops waiting for the vehicle at this error (MPC_XY_ERR_MAX).
    land_detect_height_m, land_detect_speed_m_s, land_detect_time_s: landing detection without a
        landed flag (see the module docstring).
    """

    cruise_speed_m_s: float = 2.0
    max_speed_xy_m_s: float = 12.0
    max_climb_speed_m_s: float = 3.0
    max_descent_speed_m_s: float = 1.5
    accel_xy_m_s2: float = 3.0
    accel_z_m_s2: float = 3.0
    jerk_m_s3: float = 4.0
    acceptance_radius_m: float = 1.0
    alt_acceptance_m: float = 0.8
    takeoff_alt_m: float = 2.5
    land_speed_m_s: float = 0.7
    land_alt1_m: float = 10.0
    land_alt2_m: float = 5.0
    yaw_rate_max_rad_s: float = math.radians(45.0)
    rtl_alt_m: float = 30.0
    max_tracking_error_m: float = 2.0
    land_detect_height_m: float = 0.5
    land_detect_speed_m_s: float = 0.25
    land_detect_time_s: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InvalidInputError(f"NavigatorParams.{f.name} = {value!r} is not a number")
            value = float(value)
            if not math.isfinite(value) or value <= 0:
                raise InvalidInputError(
                    f"NavigatorParams.{f.name} = {value} must be a finite number > 0"
                )
            object.__setattr__(self, f.name, value)
        if self.cruise_speed_m_s > self.max_speed_xy_m_s:
            raise InvalidInputError(
                f"NavigatorParams.cruise_speed_m_s = {self.cruise_speed_m_s} exceeds "
                f"max_speed_xy_m_s = {self.max_speed_xy_m_s}; lower it or raise the cap"
            )
        if self.land_alt1_m < self.land_alt2_m:
            raise InvalidInputError(
                f"NavigatorParams.land_alt1_m = {self.land_alt1_m} is below land_alt2_m = "
                f"{self.land_alt2_m}; the slow-down starts at alt1 and ends at alt2"
            )


def _finite_vector3(value) -> bool:
    """A float64 array of shape (3,) with finite entries (False: let finite_array decide)."""
    return (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.shape == (3,)
        and math.isfinite(sum(value.tolist()))  # a sum that overflows only takes the slow way
    )


@dataclass(frozen=True)
class VehicleStateNed:
    """What the navigator reads of the vehicle each step.

    position_ned: (3,) m, local NED with its origin at home. velocity_ned: (3,) m/s.
    yaw_rad: heading, 0 = north, positive clockwise.
    landed: ground contact from the vehicle or simulator, or None if not known (the navigator
        then detects landing itself). armed: the vehicle's arm state, or None if not known
        (taken as armed when the navigator asks for it).
    """

    position_ned: np.ndarray
    velocity_ned: np.ndarray
    yaw_rad: float
    landed: bool | None = None
    armed: bool | None = None

    def __post_init__(self) -> None:
        # Built every control period: finite float64 (3,) arrays and a finite float are kept
        # as they are (what finite_array would return), without its numpy calls.
        if not _finite_vector3(self.position_ned):
            object.__setattr__(
                self, "position_ned", finite_array(self.position_ned, "position_ned", (3,))
            )
        if not _finite_vector3(self.velocity_ned):
            object.__setattr__(
                self, "velocity_ned", finite_array(self.velocity_ned, "velocity_ned", (3,))
            )
        if not (type(self.yaw_rad) is float and math.isfinite(self.yaw_rad)):
            object.__setattr__(self, "yaw_rad", float(finite_array(self.yaw_rad, "yaw_rad", ())))
        for name in ("landed", "armed"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, bool | np.bool_):
                raise InvalidInputError(f"{name} = {value!r} must be True, False or None")
            if value is not None:
                object.__setattr__(self, name, bool(value))


class NavPhase(Enum):
    """What the navigator is doing this step."""

    WAIT_ARM = "wait_arm"  # on the ground, asking to be armed
    TAKEOFF = "takeoff"  # climbing in a NAV_TAKEOFF item
    CRUISE = "cruise"  # moving along a leg
    HOLD = "hold"  # holding a position (hold time, loiter, hold mode, CONDITION_YAW)
    LAND = "land"  # descending to land
    LANDED = "landed"  # landed; disarm requested


class NavMode(Enum):
    """What the navigator was told to do (maps to the PX4 AUTO sub-modes on the link)."""

    MISSION = "mission"
    HOLD = "hold"
    RTL = "rtl"
    LAND = "land"


@dataclass(frozen=True)
class NavigatorOutput:
    """One step's result.

    setpoint: where the vehicle should be now, with feed-forward velocity and acceleration
        (zeros when holding) and yaw.
    phase, mode: see NavPhase and NavMode.
    item_index: index into mission.items of the current item; len(items) once all items are
        done (final landing). current_seq: that item's seq (the last item's after the end).
    events: what happened this step, in order.
    arm_request: the navigator wants the motors armed (from start until landed).
    disarm_request: the navigator has landed and wants the motors disarmed.
    speed_limited: the carrot moved at its speed limit this step (the leg's cruise, climb or
        descent speed, or the curve's speed cap): the reference's velocity limit bound.
    """

    setpoint: PositionSetpointNed
    phase: NavPhase
    mode: NavMode
    item_index: int
    current_seq: int
    events: tuple[NavEvent, ...]
    arm_request: bool
    disarm_request: bool
    speed_limited: bool = False


def _cmd_text(command: int) -> str:
    return command_name(command)


def check_mission(mission: LocalMission) -> None:
    """Raise MissionError if the navigator cannot fly this mission at all."""
    if not isinstance(mission, LocalMission):
        raise InvalidInputError(
            f"the navigator needs a LocalMission (uautopilot.mission.model.to_local(mission)), got "
            f"{type(mission).__name__}"
        )
    if not mission.items:
        raise MissionError(
            "the mission has no items; give at least a MAV_CMD_NAV_TAKEOFF and a waypoint",
            result=MavMissionResult.INVALID,
        )
    for index, li in enumerate(mission.items):
        if li.command in (MavCmd.NAV_LAND, MavCmd.NAV_RETURN_TO_LAUNCH) and index + 1 < len(
            mission.items
        ):
            after = mission.items[index + 1]
            raise MissionError(
                f"{_cmd_text(after.command)} follows {_cmd_text(li.command)} (item {li.seq}): "
                "a landing ends the mission, so it would never run; remove it or move the "
                "landing to the end",
                seq=after.seq,
                field="command",
                result=MavMissionResult.INVALID,
            )


def on_ground(state: VehicleStateNed, params: NavigatorParams) -> bool:
    """The vehicle's landed flag if it has one, else: near home altitude and still."""
    if state.landed is not None:
        return state.landed
    height = -float(state.position_ned[2])
    return height <= params.land_detect_height_m and _still(state, params)


def _still(state: VehicleStateNed, params: NavigatorParams) -> bool:
    v = state.velocity_ned
    limit = params.land_detect_speed_m_s
    return abs(float(v[2])) <= limit and math.hypot(float(v[0]), float(v[1])) <= limit


def check_start(
    mission: LocalMission, state: VehicleStateNed, params: NavigatorParams | None = None
) -> None:
    """Raise MissionError if the mission cannot start from this state.

    On the ground the first navigation item must be a NAV_TAKEOFF, or an item with a position
    or an altitude, which the vehicle climbs to vertically first (PX4's rule; ArduCopter
    refuses it): a LAND or an RTL cannot start a mission on the ground.
    """
    params = NavigatorParams() if params is None else params
    check_mission(mission)
    if not on_ground(state, params):
        return
    first = next((li for li in mission.items if li.command in NAV_COMMANDS), None)
    if first is None:
        raise MissionError(
            "the vehicle is on the ground and the mission has no navigation item; add a "
            "MAV_CMD_NAV_TAKEOFF (22)",
            result=MavMissionResult.DENIED,
        )
    if first.command != MavCmd.NAV_TAKEOFF and first.command not in _LIFT_INTO:
        raise MissionError(
            f"the vehicle is on the ground and the first navigation item is "
            f"{_cmd_text(first.command)}, not a takeoff; put a MAV_CMD_NAV_TAKEOFF (22) "
            "before it",
            seq=first.seq,
            field="command",
            result=MavMissionResult.DENIED,
        )


# ---------------------------------------------------------------------------------------------
# Internal machinery: a program (the current item, RTL, land, hold) is a queue of stages.


class _Kind(Enum):
    LEG = "leg"  # carrot along a straight line to a target, then acceptance
    HOLD = "hold"  # carrot still for hold_s (inf: until told otherwise)
    YAW = "yaw"  # carrot still, yaw setpoint turns by a given angle (CONDITION_YAW)
    DESCEND = "descend"  # carrot down at the landing speed until landed


#: First navigation items a mission may start with on the ground: the vehicle climbs vertically
#: where it is to the item's altitude (at least takeoff_alt_m) first, as PX4 does.
_LIFT_INTO = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_SPLINE_WAYPOINT,
    }
)


class _Program(Enum):
    LIFT = "lift"  # the vertical takeoff before a mission that starts without one
    ITEM = "item"
    HOLD = "hold"
    RTL = "rtl"
    LAND = "land"
    FINAL_LAND = "final_land"


@dataclass(frozen=True)
class _Stage:
    kind: _Kind
    phase: NavPhase
    north: float | None = None  # LEG target; None = the carrot's coordinate at stage start
    east: float | None = None
    down: float | None = None
    rtl_climb: bool = False  # LEG: climb to rtl_alt where the carrot is (unless over home)
    yaw_rad: float | None = None  # heading to turn to; None: along track (if along) or keep
    along_track: bool = False
    acceptance_m: float | None = None  # None: the default acceptance radius
    check_vehicle: bool = True  # LEG: wait for the vehicle (False when braking)
    hold_s: float = 0.0
    yaw_angle_rad: float = 0.0  # YAW
    yaw_rate_rad_s: float | None = None
    yaw_direction: int = 0
    yaw_relative: bool = False
    orbit: tuple | None = None  # LEG along a circle: (centre n, e, radius m, angle rad, cw)
    to_edge: tuple | None = None  # LEG to the circle's nearest point: (centre n, e, radius m)
    spline: tuple | None = None  # LEG along a spline: (point before, point after) or None
    face: tuple | None = None  # yaw towards this (n, e) while the stage runs


class _Line:
    """1-D motion along a segment: s in [0, length], speed v >= 0 (length may be inf)."""

    speed_cap = math.inf  # a straight line has no curvature to slow for

    def __init__(self, start: np.ndarray, end: np.ndarray | None, direction: np.ndarray):
        self.start = start.copy()
        if end is None:
            self.u = direction / np.linalg.norm(direction)
            self.length = math.inf
            self.end = None
        else:
            delta = end - start
            length = float(np.linalg.norm(delta))
            self.u = delta / length if length > 0 else np.array([0.0, 0.0, 1.0])
            self.length = length
            self.end = end.copy()
        self.s = 0.0
        self.v = 0.0
        self.a = 0.0  # along the line (smoothing.advance)
        self.braking = False

    @property
    def arrived(self) -> bool:
        return self.s >= self.length

    def point(self) -> np.ndarray:
        if self.end is not None and self.s >= self.length:
            return self.end.copy()
        return self.start + self.u * self.s

    def truncate(self, length: float) -> None:
        if length < self.length:
            self.length = length
            self.end = self.start + self.u * length


class _Curve:
    """1-D motion along a curve sampled as a polyline (a spline, a circle): _Line's interface.

    u is the direction of travel where the carrot is; speed_cap keeps the lateral acceleration
    v^2 kappa within accel at the sharpest point (v <= sqrt(accel / kappa_max)).
    """

    def __init__(self, points: np.ndarray, accel: float):
        seg = np.diff(points, axis=0)
        lens = np.linalg.norm(seg, axis=1)
        keep = lens > 1e-9
        pts = np.vstack([points[:1], points[1:][keep]])
        seg, lens = seg[keep], lens[keep]
        self._pts = pts
        self._dirs = seg / lens[:, None]
        self._cum = np.concatenate([[0.0], np.cumsum(lens)])
        self.start = pts[0].copy()
        self.end = pts[-1].copy()
        self.length = float(self._cum[-1])
        self.s = 0.0
        self.v = 0.0
        self.a = 0.0  # along the line (smoothing.advance)
        self.braking = False
        turn = [
            math.acos(max(-1.0, min(1.0, float(a @ b))))
            for a, b in zip(self._dirs[:-1], self._dirs[1:], strict=True)
        ]
        kappa = max(
            (2.0 * t / (la + lb) for t, la, lb in zip(turn, lens[:-1], lens[1:], strict=True)),
            default=0.0,
        )
        self.speed_cap = math.sqrt(accel / kappa) if kappa > 1e-12 else math.inf

    def _k(self, s: float) -> int:
        k = int(np.searchsorted(self._cum, s, side="right")) - 1
        return min(max(k, 0), len(self._dirs) - 1)

    @property
    def u(self) -> np.ndarray:
        if not len(self._dirs):
            return np.array([0.0, 0.0, 1.0])
        return self._dirs[self._k(self.s)]

    @property
    def arrived(self) -> bool:
        return self.s >= self.length

    def _at(self, s: float) -> np.ndarray:
        if not len(self._dirs):
            return self.start.copy()
        k = self._k(s)
        return self._pts[k] + self._dirs[k] * (s - self._cum[k])

    def point(self) -> np.ndarray:
        if self.s >= self.length:
            return self.end.copy()
        return self._at(self.s)

    def truncate(self, length: float) -> None:
        if length < self.length:
            self.length = length
            self.end = self._at(length)


def _hermite(p1, p2, m1, m2, n: int = 200) -> np.ndarray:
    """Cubic Hermite curve from p1 to p2 with end tangents m1, m2 (n + 1 points)."""
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    t2, t3 = t * t, t * t * t
    return (
        (2 * t3 - 3 * t2 + 1) * p1
        + (t3 - 2 * t2 + t) * m1
        + (-2 * t3 + 3 * t2) * p2
        + (t3 - t2) * m2
    )


@dataclass(frozen=True)
class NavigatorRecord:
    """What a mission did besides flying: photos (PhotoRecord), camera / gimbal / ROI / home
    actions (PayloadAction), jumps taken ({DO_JUMP seq: times}), and ``endless``: the item
    that keeps the mission from ending (a DO_JUMP repeated for ever that was taken, a
    NAV_LOITER_UNLIM being flown), as "MAV_CMD_... (n) item k", or None."""

    photos: tuple[PhotoRecord, ...]
    actions: tuple[PayloadAction, ...]
    jumps: dict
    endless: str | None


class _Active:
    def __init__(self, stage: _Stage):
        self.stage = stage
        self.line: _Line | None = None
        self.timer = 0.0
        self.yaw_goal: float | None = None
        self.yaw_remaining = 0.0


class Navigator:
    """Flies a LocalMission. See the module docstring for the behaviour.

    ``Navigator(to_local(mission), params)``; then ``step(state, dt)`` every control period.
    The mission starts on the first step (``check_start`` runs then and raises MissionError
    if the mission cannot start). ``set_params`` takes effect on the next step.
    """

    def __init__(self, mission: LocalMission, params: NavigatorParams | None = None):
        check_mission(mission)
        self._mission = mission
        self._params = NavigatorParams() if params is None else params
        if not isinstance(self._params, NavigatorParams):
            raise InvalidInputError(
                f"params must be NavigatorParams, got {type(self._params).__name__}"
            )
        self._started = False
        self._phase = NavPhase.WAIT_ARM
        self._mode = NavMode.MISSION
        self._program = _Program.ITEM
        self._index = 0
        self._reported_index: int | None = None
        self._active: _Active | None = None
        self._queue: deque[_Stage] = deque()
        self._carrot = np.zeros(3)
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        self._jerk = np.zeros(3)
        self._speed_limited = False  # the carrot at its speed limit this step
        self._yaw_sp = 0.0
        self._speed_xy: float | None = None  # DO_CHANGE_SPEED overrides
        self._speed_up: float | None = None
        self._speed_down: float | None = None
        self._arm_request = False
        self._disarm_request = False
        self._events: list[NavEvent] = []
        self._state: VehicleStateNed | None = None
        self._time = 0.0  # mission time: the sum of the dt flown
        self._camera = Camera()
        self._jumps: dict[int, int] = {}  # item seq -> times the jump was taken
        self._endless: str | None = None
        self._roi: tuple | None = None  # ("at", n, e) / ("next",) / ("seq", seq), None: none
        self._home_ne = (0.0, 0.0)  # where RTL returns (DO_SET_HOME moves it)
        self._rally: tuple[tuple[float, float, float], ...] = ()  # local NED rally points
        self._rtl_ne = (0.0, 0.0)  # where the RTL being flown lands
        self._condition: tuple | None = None  # pending CONDITION_*: (kind, value, t0)
        self._deferred: list[LocalItem] = []  # DO items the condition holds back
        self._leg_starts: list[np.ndarray] = []  # where position legs began (spline tangents)
        self._orbit_centre = (0.0, 0.0)  # the circle of the LOITER_TURNS being flown
        self._face: tuple[float, float] | None = None

    # -- parameters and commands --------------------------------------------------------------

    @property
    def params(self) -> NavigatorParams:
        return self._params

    @property
    def record(self) -> NavigatorRecord:
        """Photos, camera / gimbal actions and jumps so far (see NavigatorRecord)."""
        return NavigatorRecord(
            photos=tuple(self._camera.photos),
            actions=tuple(self._camera.actions),
            jumps=dict(self._jumps),
            endless=self._endless,
        )

    def set_params(self, params: NavigatorParams) -> None:
        """Use new parameters from the next step on (speeds, limits: in flight)."""
        if not isinstance(params, NavigatorParams):
            raise InvalidInputError(f"params must be NavigatorParams, got {type(params).__name__}")
        self._params = params

    def set_rally_points(self, points_ned) -> None:
        """Rally points, local NED (m): RTL lands at the nearest if it is nearer than home
        (PX4's RTL_TYPE 0); from the next RTL on."""
        self._rally = tuple((float(n), float(e), float(d)) for n, e, d in points_ned)

    @property
    def flying(self) -> bool:
        return self._started and self._phase not in (NavPhase.WAIT_ARM, NavPhase.LANDED)

    def command_hold(self) -> bool:
        """Brake to a stop on the current leg and hold there. False if not flying."""
        if not self.flying:
            return False
        self._mode = NavMode.HOLD
        self._interrupt(_Program.HOLD, [_Stage(_Kind.HOLD, NavPhase.HOLD, hold_s=math.inf)])
        return True

    def command_resume(self) -> bool:
        """Go on with the mission from its current item (after hold, RTL or land); after the
        last item that is the final landing. False if not flying."""
        if not self.flying:
            return False
        if self._mode == NavMode.MISSION:
            return True
        self._mode = NavMode.MISSION
        if self._index >= len(self._mission.items):
            self._interrupt(_Program.FINAL_LAND, [self._descend_stage(None)])
        else:
            self._interrupt(_Program.ITEM, self._item_stages(self._mission.items[self._index]))
        return True

    def command_rtl(self) -> bool:
        """Return to launch now: brake, climb to rtl_alt, fly home, land. False if not flying."""
        if not self.flying:
            return False
        self._mode = NavMode.RTL
        self._interrupt(_Program.RTL, self._rtl_stages())
        return True

    def command_land(self) -> bool:
        """Brake and land where the vehicle is. False if not flying."""
        if not self.flying:
            return False
        self._mode = NavMode.LAND
        self._interrupt(_Program.LAND, [self._descend_stage(None)])
        return True

    # -- the step -----------------------------------------------------------------------------

    def step(self, state: VehicleStateNed, dt: float) -> NavigatorOutput:
        """Advance by dt seconds given the vehicle state; return the setpoint and events."""
        if not isinstance(state, VehicleStateNed):
            raise InvalidInputError(f"state must be a VehicleStateNed, got {type(state).__name__}")
        if not (type(dt) is float and math.isfinite(dt)):
            dt = float(finite_array(dt, "dt", ()))
        if dt <= 0:
            raise InvalidInputError(f"dt = {dt} s must be > 0")
        self._events = []
        self._state = state
        self._speed_limited = False
        if self._started:
            self._time += dt
        if not self._started:
            check_start(self._mission, state, self._params)
            self._started = True
            self._carrot = state.position_ned.copy()
            self._yaw_sp = state.yaw_rad
            self._arm_request = True
            self._phase = NavPhase.WAIT_ARM if on_ground(state, self._params) else NavPhase.CRUISE
            if self._phase == NavPhase.CRUISE:
                self._begin_item(0)
        if self._phase == NavPhase.WAIT_ARM:
            if state.armed is not False:
                first = next((li for li in self._mission.items if li.command in NAV_COMMANDS), None)
                if first is not None and first.command in _LIFT_INTO:
                    height = self._params.takeoff_alt_m
                    if first.down_m is not None:
                        height = max(height, -first.down_m)
                    lift = _Stage(_Kind.LEG, NavPhase.TAKEOFF, down=-height)
                    self._start_program(_Program.LIFT, [lift])
                else:
                    self._begin_item(0)
        elif self._phase != NavPhase.LANDED:
            self._run(state, dt)
        return self._output()

    def _output(self) -> NavigatorOutput:
        items = self._mission.items
        still = self._phase in (NavPhase.WAIT_ARM, NavPhase.LANDED)
        velocity = np.zeros(3) if still else self._vel
        acceleration = np.zeros(3) if still else self._acc
        return NavigatorOutput(
            setpoint=PositionSetpointNed(
                position_ned=self._carrot.copy(),
                velocity_ned=velocity.copy(),
                acceleration_ned=acceleration.copy(),
                yaw_rad=wrap_angle(self._yaw_sp),
                jerk_ned=(np.zeros(3) if still else self._jerk).copy(),
            ),
            phase=self._phase,
            mode=self._mode,
            item_index=self._index,
            current_seq=items[min(self._index, len(items) - 1)].seq,
            events=tuple(self._events),
            arm_request=self._arm_request,
            disarm_request=self._disarm_request,
            speed_limited=self._speed_limited,
        )

    # -- items --------------------------------------------------------------------------------

    def _begin_item(self, index: int) -> None:
        items = self._mission.items
        self._program = _Program.ITEM
        if self._condition is not None:  # the nav item it waited on is done: drop what is held
            self._condition, self._deferred = None, []
        while index < len(items):
            li = items[index]
            self._index = index
            if self._reported_index != index:
                self._reported_index = index
                self._events.append(CurrentItemChanged(li.seq))
            cmd = li.command
            if cmd in NAV_COMMANDS or cmd == MavCmd.CONDITION_YAW:
                self._start_program(_Program.ITEM, self._item_stages(li))
                return
            self._events.append(ItemReached(li.seq))
            if cmd in (MavCmd.DO_JUMP, MavCmd.DO_JUMP_TAG):
                index = self._jump(index)
                continue
            if cmd in CONDITION_COMMANDS:
                self._condition = (cmd, li.item.param1, self._time)
                self._deferred = []
            elif self._condition is not None and cmd != MavCmd.JUMP_TAG:
                self._events.pop()  # reached when the condition lets it run
                self._deferred.append(li)
            else:
                self._do(li)
            index += 1
        self._index = len(items)
        self._start_program(_Program.FINAL_LAND, [self._descend_stage(None)])

    def _jump(self, index: int) -> int:
        """The index a DO_JUMP / DO_JUMP_TAG at ``index`` leads to (PX4's and ArduPilot's
        rule: taken param2 times in all, for ever if -1; its count is never reset, so an inner
        loop inside an outer one runs its repeats once in the whole mission)."""
        items = self._mission.items
        it = items[index].item
        repeat = int(it.param2)
        taken = self._jumps.get(it.seq, 0)
        if repeat != -1 and taken >= repeat:
            return index + 1
        if it.command == MavCmd.DO_JUMP:
            target = next((k for k, li in enumerate(items) if li.seq == int(it.param1)), None)
        else:
            tag = int(it.param1)
            target = next(
                (
                    k
                    for k, li in enumerate(items)
                    if li.command == MavCmd.JUMP_TAG and int(li.item.param1) == tag
                ),
                None,
            )
        if target is None:  # the target is before where this flight started
            return index + 1
        self._jumps[it.seq] = taken + 1
        if repeat == -1:
            self._endless = f"{command_name(it.command)} item {it.seq} repeats for ever"
        return target

    def _do(self, li: LocalItem) -> None:
        """Act on a DO item (it takes no time)."""
        it = li.item
        cmd = it.command
        pos = self._state.position_ned if self._state is not None else self._carrot
        if cmd == MavCmd.DO_CHANGE_SPEED:
            self._apply_speed(li)
        elif cmd in CAMERA_COMMANDS:
            before = len(self._camera.photos)
            self._camera.command(it, self._time, pos)
            self._report_photos(before)
        elif cmd in (MavCmd.DO_SET_ROI_LOCATION, MavCmd.DO_SET_ROI, MavCmd.DO_SET_ROI_NONE):
            self._set_roi(li)
        elif cmd == MavCmd.DO_SET_HOME:
            if li.north_m is None or it.param1 == 1:
                self._home_ne = (float(pos[0]), float(pos[1]))
            else:
                self._home_ne = (li.north_m, li.east_m)
            self._note(it, f"RTL returns to {self._home_ne[0]:.1f} m N, {self._home_ne[1]:.1f} m E")
        elif cmd == MavCmd.DO_LAND_START:
            self._note(it, "landing sequence marker (passed)")

    def _note(self, it, text: str) -> None:
        self._camera.actions.append(
            PayloadAction(it.seq, self._time, f"{command_name(it.command)}: {text}")
        )

    def _set_roi(self, li: LocalItem) -> None:
        """DO_SET_ROI_LOCATION, DO_SET_ROI (PX4's MAV_ROI modes; a mode 0 item that gives a
        location is ArduPilot's way to set one, and is taken so), DO_SET_ROI_NONE."""
        it = li.item
        mode = ROI_LOCATION if math.isnan(it.param1) else int(it.param1)
        if it.command == MavCmd.DO_SET_ROI_LOCATION:
            mode = ROI_LOCATION
        elif it.command == MavCmd.DO_SET_ROI_NONE:
            mode = ROI_NONE
        if mode in (ROI_NONE, ROI_LOCATION) and li.north_m is not None:
            self._roi = ("at", li.north_m, li.east_m)
            text = f"look at {li.north_m:.1f} m N, {li.east_m:.1f} m E"
        elif mode == ROI_WPNEXT:
            self._roi, text = ("next",), "look at the next waypoint"
        elif mode == ROI_WPINDEX:
            self._roi, text = ("seq", int(it.param2)), f"look at item {int(it.param2)}"
        else:
            self._roi, text = None, "no region of interest"
        self._note(it, text)

    def _roi_point(self) -> tuple[float, float] | None:
        roi = self._roi
        if roi is None:
            return None
        if roi[0] == "at":
            return roi[1], roi[2]
        items = self._mission.items
        if roi[0] == "seq":
            found = [li for li in items if li.seq == roi[1] and li.north_m is not None]
        else:
            found = [
                li
                for li in items[self._index :]
                if li.command in NAV_COMMANDS and li.north_m is not None
            ][:1]
        return (found[0].north_m, found[0].east_m) if found else None

    def _check_condition(self, state: VehicleStateNed) -> None:
        kind, value, t0 = self._condition
        if kind == MavCmd.CONDITION_DELAY:
            met = self._time - t0 >= value - 1e-9
        else:
            act = self._active
            end = act.line.end if act is not None and act.line is not None else None
            met = end is not None and float(np.linalg.norm(state.position_ned - end)) <= value
        if met:
            deferred, self._condition, self._deferred = self._deferred, None, []
            for li in deferred:
                self._do(li)
                self._events.append(ItemReached(li.seq))

    def _apply_speed(self, li: LocalItem) -> None:
        kind, speed = int(li.item.param1), li.item.param2
        if speed == SPEED_NO_CHANGE:
            return
        value = None if speed == SPEED_DEFAULT else speed
        if kind in (0, 1):
            self._speed_xy = value
        elif kind == 2:
            self._speed_up = value
        else:
            self._speed_down = value

    def _item_stages(self, li: LocalItem) -> list[_Stage]:
        it = li.item
        cmd = it.command
        yaw = None if math.isnan(it.param4) else math.radians(it.param4)
        if cmd == MavCmd.NAV_WAYPOINT:
            radius = it.param2 if it.param2 > 0 else None  # 0 or NaN: the default
            stages = [
                _Stage(
                    _Kind.LEG,
                    NavPhase.CRUISE,
                    north=li.north_m,
                    east=li.east_m,
                    down=li.down_m,
                    yaw_rad=yaw,
                    along_track=yaw is None,
                    acceptance_m=radius,
                )
            ]
            hold = 0.0 if math.isnan(it.param1) else it.param1
            if hold > 0:
                stages.append(_Stage(_Kind.HOLD, NavPhase.HOLD, hold_s=hold, yaw_rad=yaw))
            return stages
        if cmd in (MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LOITER_UNLIM):
            loiter_yaw = yaw if cmd == MavCmd.NAV_LOITER_UNLIM else None
            hold = it.param1 if cmd == MavCmd.NAV_LOITER_TIME else math.inf
            if cmd == MavCmd.NAV_LOITER_UNLIM:
                self._endless = f"{command_name(cmd)} item {it.seq} loiters until told otherwise"
            return [
                _Stage(
                    _Kind.LEG,
                    NavPhase.CRUISE,
                    north=li.north_m,
                    east=li.east_m,
                    down=self._loiter_down(li),
                    yaw_rad=loiter_yaw,
                    along_track=loiter_yaw is None,
                ),
                _Stage(_Kind.HOLD, NavPhase.HOLD, hold_s=hold, yaw_rad=loiter_yaw),
            ]
        if cmd == MavCmd.NAV_TAKEOFF:
            down = li.down_m if li.down_m is not None else -self._params.takeoff_alt_m
            return [_Stage(_Kind.LEG, NavPhase.TAKEOFF, down=down, yaw_rad=yaw)]
        if cmd == MavCmd.NAV_LAND:
            stages = []
            if li.north_m is not None:
                stages.append(
                    _Stage(
                        _Kind.LEG,
                        NavPhase.CRUISE,
                        north=li.north_m,
                        east=li.east_m,
                        along_track=True,
                    )
                )
            stages.append(self._descend_stage(yaw))
            return stages
        if cmd == MavCmd.NAV_RETURN_TO_LAUNCH:
            return self._rtl_stages()
        if cmd == MavCmd.NAV_SPLINE_WAYPOINT:
            stages = [
                _Stage(
                    _Kind.LEG,
                    NavPhase.CRUISE,
                    north=li.north_m,
                    east=li.east_m,
                    down=li.down_m,
                    along_track=True,
                    spline=(self._leg_starts[-1] if self._leg_starts else None, self._next_point()),
                )
            ]
            hold = 0.0 if math.isnan(it.param1) else it.param1
            if hold > 0:
                stages.append(_Stage(_Kind.HOLD, NavPhase.HOLD, hold_s=hold))
            return stages
        if cmd == MavCmd.NAV_DELAY:
            return [_Stage(_Kind.HOLD, NavPhase.HOLD, hold_s=it.param1)]
        if cmd == MavCmd.NAV_LOITER_TO_ALT:
            return [
                _Stage(
                    _Kind.LEG, NavPhase.CRUISE, north=li.north_m, east=li.east_m, along_track=True
                ),
                _Stage(_Kind.LEG, NavPhase.CRUISE, down=li.down_m),
            ]
        if cmd == MavCmd.NAV_LOITER_TURNS:
            down = self._loiter_down(li)
            radius = 0.0 if math.isnan(it.param3) else abs(it.param3)
            cw = not (it.param3 < 0)
            turns = it.param1
            go = _Stage(_Kind.LEG, NavPhase.CRUISE, north=li.north_m, east=li.east_m, down=down)
            if radius < 0.5:  # no circle to fly: turn on the spot, `turns` times
                return [
                    go,
                    _Stage(
                        _Kind.YAW,
                        NavPhase.HOLD,
                        yaw_angle_rad=2.0 * math.pi * turns,
                        yaw_direction=1 if cw else -1,
                        yaw_relative=True,
                    ),
                ]
            return [
                _Stage(
                    _Kind.LEG,
                    NavPhase.CRUISE,
                    down=down,
                    along_track=True,
                    to_edge=(li.north_m, li.east_m, radius),
                ),
                _Stage(
                    _Kind.LEG,
                    NavPhase.CRUISE,
                    orbit=(li.north_m, li.east_m, radius, 2.0 * math.pi * turns, cw),
                ),
            ]
        if cmd == MavCmd.CONDITION_YAW:
            rate = math.radians(it.param2) if it.param2 > 0 else None
            return [
                _Stage(
                    _Kind.YAW,
                    NavPhase.HOLD,
                    yaw_angle_rad=math.radians(it.param1),
                    yaw_rate_rad_s=rate,
                    yaw_direction=int(it.param3),
                    yaw_relative=it.param4 == 1.0,
                )
            ]
        raise MissionError(  # unreachable for a validated item; kept as a guard
            f"command {_cmd_text(cmd)} has no navigator behaviour", seq=it.seq, field="command"
        )

    def _loiter_down(self, li: LocalItem) -> float | None:
        """A loiter "here" (no position) at altitude 0 in a relative frame keeps the altitude
        (ArduPilot's rule: 0 means the current altitude, not the ground)."""
        it = li.item
        if li.north_m is None and it.frame in RELATIVE_FRAMES and it.z == 0.0:
            return None
        return li.down_m

    def _next_point(self) -> np.ndarray | None:
        """Position of the next navigation item after the current one, if it has one."""
        for li in self._mission.items[self._index + 1 :]:
            if li.command in NAV_COMMANDS:
                if li.north_m is None:
                    return None
                down = li.down_m if li.down_m is not None else float(self._carrot[2])
                return np.array([li.north_m, li.east_m, down])
        return None

    def _rtl_stages(self) -> list[_Stage]:
        here = (float(self._carrot[0]), float(self._carrot[1]))
        rally = nearest_return(here, self._home_ne, self._rally)
        self._rtl_ne = rally if rally is not None else self._home_ne
        home_n, home_e = self._rtl_ne
        return [
            _Stage(_Kind.LEG, NavPhase.CRUISE, rtl_climb=True),
            _Stage(_Kind.LEG, NavPhase.CRUISE, north=home_n, east=home_e, along_track=True),
            self._descend_stage(None),
        ]

    @staticmethod
    def _descend_stage(yaw: float | None) -> _Stage:
        return _Stage(_Kind.DESCEND, NavPhase.LAND, yaw_rad=yaw)

    # -- programs and stages ------------------------------------------------------------------

    def _start_program(self, program: _Program, stages: list[_Stage]) -> None:
        self._program = program
        self._queue = deque(stages[1:])
        self._start_stage(stages[0])

    def _interrupt(self, program: _Program, stages: list[_Stage]) -> None:
        """Switch programs; brake to a stop on the current line first if the carrot moves."""
        act = self._active
        if act is not None and act.line is not None and act.line.v > 0 and not act.line.arrived:
            _, accel = self._limits(act)
            line = act.line
            line.truncate(line.s + stop_distance(line.v, line.a, accel, self._params.jerk_m_s3))
            brake = _Stage(_Kind.LEG, NavPhase.CRUISE, check_vehicle=False)
            braking = _Active(brake)
            braking.line = act.line
            braking.yaw_goal = None
            self._active = braking
            self._phase = brake.phase
            self._program = program
            self._queue = deque(stages)
            return
        self._start_program(program, stages)

    def _start_stage(self, stage: _Stage) -> None:
        act = _Active(stage)
        c = self._carrot
        p = self._params
        if stage.kind == _Kind.LEG:
            target = c.copy()
            if stage.rtl_climb:
                if math.hypot(c[0] - self._rtl_ne[0], c[1] - self._rtl_ne[1]) > (
                    p.acceptance_radius_m
                ):
                    target[2] = min(c[2], -p.rtl_alt_m)
            elif stage.to_edge is not None:
                cn, ce, radius = stage.to_edge
                cn = c[0] if cn is None else cn
                ce = c[1] if ce is None else ce
                away = math.hypot(c[0] - cn, c[1] - ce)
                ux, uy = ((c[0] - cn) / away, (c[1] - ce) / away) if away > 1e-6 else (1.0, 0.0)
                target[0], target[1] = cn + radius * ux, ce + radius * uy
                if stage.down is not None:
                    target[2] = stage.down
                self._orbit_centre = (cn, ce)
            else:
                for axis, value in enumerate((stage.north, stage.east, stage.down)):
                    if value is not None:
                        target[axis] = value
            if stage.orbit is not None:
                cn, ce, radius, angle, cw = stage.orbit
                cn, ce = self._orbit_centre if cn is None else (cn, ce)
                a0 = math.atan2(c[1] - ce, c[0] - cn)
                n = max(16, math.ceil(abs(angle) / math.radians(2.0)))
                a = a0 + (1.0 if cw else -1.0) * np.linspace(0.0, angle, n + 1)
                pts = np.column_stack(
                    [cn + radius * np.cos(a), ce + radius * np.sin(a), np.full(n + 1, c[2])]
                )
                pts[0] = c
                act.line = _Curve(pts, p.accel_xy_m_s2)
                target = act.line.end.copy()
                act.stage = stage
                self._face = (cn, ce)
            elif stage.spline is not None and float(np.linalg.norm(target - c)) > 1e-6:
                before, after = stage.spline
                chord = target - c
                m1 = (target - before) / 2.0 if before is not None else chord.copy()
                m2 = (after - c) / 2.0 if after is not None else chord.copy()
                m1[2] = m2[2] = chord[2]  # altitude straight from point to point: no dip

                act.line = _Curve(_hermite(c, target, m1, m2), p.accel_xy_m_s2)
            else:
                act.line = _Line(c, target, np.array([0.0, 0.0, 1.0]))
            if stage.orbit is None and (stage.north is not None or stage.to_edge is not None):
                self._leg_starts = [c.copy()]
            if stage.orbit is not None:
                act.yaw_goal = None
            horizontal = math.hypot(target[0] - c[0], target[1] - c[1])
            if stage.orbit is not None:
                pass  # faces the centre (_turn)
            elif stage.yaw_rad is not None:
                act.yaw_goal = stage.yaw_rad
            elif stage.along_track and horizontal >= _MIN_HEADING_LEG_M:
                act.yaw_goal = math.atan2(target[1] - c[1], target[0] - c[0])
        elif stage.kind == _Kind.DESCEND:
            has_flag = self._state is not None and self._state.landed is not None
            if has_flag:
                act.line = _Line(c, None, np.array([0.0, 0.0, 1.0]))
            else:
                ground = np.array([c[0], c[1], max(c[2], 0.0)])
                act.line = _Line(c, ground, np.array([0.0, 0.0, 1.0]))
            act.yaw_goal = stage.yaw_rad
        elif stage.kind == _Kind.HOLD:
            act.yaw_goal = stage.yaw_rad
        else:  # YAW
            if stage.yaw_relative:
                act.yaw_remaining = stage.yaw_angle_rad * (-1.0 if stage.yaw_direction < 0 else 1.0)
            else:
                diff = wrap_angle(stage.yaw_angle_rad - self._yaw_sp)
                if stage.yaw_direction > 0 and diff < 0:
                    diff += 2.0 * math.pi
                elif stage.yaw_direction < 0 and diff > 0:
                    diff -= 2.0 * math.pi
                act.yaw_remaining = diff
        self._active = act
        self._phase = stage.phase
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        # the jerk is kept: it is the last period's, the one that brought the acceleration to 0

    def _stage_done(self) -> None:
        if self._queue:
            self._start_stage(self._queue.popleft())
            return
        if self._program == _Program.ITEM:
            self._events.append(ItemReached(self._mission.items[self._index].seq))
            self._begin_item(self._index + 1)
        elif self._program == _Program.LIFT:
            self._begin_item(0)
        # HOLD never ends; RTL, LAND and FINAL_LAND end in _landed.

    def _landed(self) -> None:
        if self._program == _Program.ITEM:
            self._events.append(ItemReached(self._mission.items[self._index].seq))
        self._events.append(Landed())
        if self._program in (_Program.ITEM, _Program.FINAL_LAND):
            self._index = len(self._mission.items)
            self._events.append(MissionComplete())
        self._events.append(DisarmRequested())
        self._phase = NavPhase.LANDED
        self._arm_request = False
        self._disarm_request = True
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        self._jerk = np.zeros(3)

    # -- running a stage ----------------------------------------------------------------------

    def _speeds(self) -> tuple[float, float, float]:
        p = self._params
        planned = self._mission.hover_speed_m_s  # a .plan's hoverSpeed: the mission's own
        xy = (planned or p.cruise_speed_m_s) if self._speed_xy is None else self._speed_xy
        up = p.max_climb_speed_m_s if self._speed_up is None else self._speed_up
        down = p.max_descent_speed_m_s if self._speed_down is None else self._speed_down
        return (
            min(xy, p.max_speed_xy_m_s),
            min(up, p.max_climb_speed_m_s),
            min(down, p.max_descent_speed_m_s),
        )

    def _limits(self, act: _Active) -> tuple[float, float]:
        """Speed and acceleration limits along the active line."""
        p = self._params
        speed_xy, speed_up, speed_down = self._speeds()
        u = act.line.u
        if act.stage.kind == _Kind.DESCEND:
            height = -float(self._carrot[2])
            land = min(p.land_speed_m_s, speed_down)
            if height >= p.land_alt1_m:
                speed = speed_down
            elif height <= p.land_alt2_m:
                speed = land
            else:
                frac = (height - p.land_alt2_m) / (p.land_alt1_m - p.land_alt2_m)
                speed = land + (speed_down - land) * frac
            return speed, p.accel_z_m_s2
        h_frac = math.hypot(u[0], u[1])
        v_frac = abs(float(u[2]))
        speed_z = speed_up if u[2] < 0 else speed_down
        speed = min(
            speed_xy / h_frac if h_frac > _EPS else math.inf,
            speed_z / v_frac if v_frac > _EPS else math.inf,
        )
        accel = min(
            p.accel_xy_m_s2 / h_frac if h_frac > _EPS else math.inf,
            p.accel_z_m_s2 / v_frac if v_frac > _EPS else math.inf,
        )
        return min(speed, act.line.speed_cap), accel

    def _stretch(self, state: VehicleStateNed) -> float:
        err = float(np.linalg.norm(state.position_ned - self._carrot))
        return min(1.0, max(0.0, 2.0 * (1.0 - err / self._params.max_tracking_error_m)))

    def _advance(self, act: _Active, state: VehicleStateNed, dt: float) -> None:
        line = act.line
        if line.arrived:
            self._vel = np.zeros(3)
            self._acc = np.zeros(3)
            self._jerk = np.zeros(3)
            return
        stretch = self._stretch(state)
        dt_traj = dt * stretch
        if dt_traj <= 0:
            self._vel = np.zeros(3)
            self._acc = np.zeros(3)
            self._jerk = np.zeros(3)
            return
        speed, accel = self._limits(act)
        a0 = line.a
        line.s, line.v, line.a, line.braking = advance(
            line.s,
            line.v,
            line.a,
            line.length,
            speed,
            accel,
            self._params.jerk_m_s3,
            dt_traj,
            line.braking,
        )
        self._speed_limited = line.v >= speed * (1.0 - 1e-9)
        self._carrot = line.point()
        # in the vehicle's time t = tau / stretch: d/dt = stretch d/dtau
        self._vel = line.u * (line.v * stretch)
        self._acc = line.u * (line.a * stretch * stretch)
        self._jerk = line.u * ((line.a - a0) / dt_traj * stretch**3)

    def _turn(self, act: _Active, dt: float) -> None:
        point = None
        if act.stage.kind != _Kind.YAW:
            point = self._roi_point()
            if point is None and act.stage.orbit is not None:
                point = self._face
        if point is not None:  # the region of interest, or the centre of the circle flown
            dn, de = point[0] - float(self._carrot[0]), point[1] - float(self._carrot[1])
            if math.hypot(dn, de) < _MIN_HEADING_LEG_M:
                return
            err = wrap_angle(math.atan2(de, dn) - self._yaw_sp)
            limit = self._params.yaw_rate_max_rad_s * dt
            self._yaw_sp = wrap_angle(self._yaw_sp + max(-limit, min(limit, err)))
            return
        if act.stage.kind == _Kind.YAW:
            rate = self._params.yaw_rate_max_rad_s
            if act.stage.yaw_rate_rad_s is not None:
                rate = min(rate, act.stage.yaw_rate_rad_s)
            step = max(-rate * dt, min(rate * dt, act.yaw_remaining))
            self._yaw_sp = wrap_angle(self._yaw_sp + step)
            act.yaw_remaining -= step
            if abs(act.yaw_remaining) < _EPS:
                act.yaw_remaining = 0.0
            return
        if act.yaw_goal is None:
            return
        err = wrap_angle(act.yaw_goal - self._yaw_sp)
        limit = self._params.yaw_rate_max_rad_s * dt
        if abs(err) <= limit:
            self._yaw_sp = wrap_angle(act.yaw_goal)
        else:
            self._yaw_sp = wrap_angle(self._yaw_sp + math.copysign(limit, err))

    def _accepts(self, act: _Active, state: VehicleStateNed) -> bool:
        if not act.line.arrived:
            return False
        if act.yaw_goal is not None and act.stage.yaw_rad is not None and self._roi is None:
            if abs(wrap_angle(act.yaw_goal - self._yaw_sp)) > 1e-9:
                return False
        if not act.stage.check_vehicle:
            return True
        p = self._params
        radius = act.stage.acceptance_m or p.acceptance_radius_m
        pos = state.position_ned
        target = act.line.end
        horizontal = math.hypot(pos[0] - target[0], pos[1] - target[1])
        return horizontal <= radius and abs(pos[2] - target[2]) <= p.alt_acceptance_m

    def _touched_down(self, act: _Active, state: VehicleStateNed, dt: float) -> bool:
        if state.landed is not None:
            return state.landed
        p = self._params
        height = -float(state.position_ned[2])
        if height <= p.land_detect_height_m and _still(state, p):
            act.timer += dt
        else:
            act.timer = 0.0
        return act.timer >= p.land_detect_time_s - 1e-9

    def _report_photos(self, before: int) -> None:
        """A PhotoTaken event for each photo the camera took since it had ``before``."""
        photos = self._camera.photos
        for k in range(before, len(photos)):
            self._events.append(PhotoTaken(photos[k], k))

    def _run(self, state: VehicleStateNed, dt: float) -> None:
        before = len(self._camera.photos)
        self._camera.update(self._time, state.position_ned)
        self._report_photos(before)
        if self._condition is not None:
            self._check_condition(state)
        act = self._active
        kind = act.stage.kind
        if kind in (_Kind.LEG, _Kind.DESCEND):
            self._advance(act, state, dt)
        else:
            self._vel = np.zeros(3)
            self._acc = np.zeros(3)
            self._jerk = np.zeros(3)
        self._turn(act, dt)
        if kind == _Kind.LEG:
            done = self._accepts(act, state)
        elif kind == _Kind.DESCEND:
            if self._touched_down(act, state, dt):
                self._landed()
            return
        elif kind == _Kind.HOLD:
            act.timer += dt
            done = act.timer >= act.stage.hold_s - 1e-9
        else:
            done = act.yaw_remaining == 0.0
        if done:
            self._stage_done()
