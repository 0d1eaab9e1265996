"""Fixed-wing mission navigation for the F-16: waypoints, speed changes, orbits, RTL (pure).

``F16Navigator.step(state, dt) -> F16NavOutput`` turns a mission into the autopilot's
:class:`~uautopilot.vehicles.f16.autopilot.F16Setpoint` (airspeed, altitude, course, turn-rate
feed-forward). No clock: time is the sum of the dt given.

How a mission is flown:

- NAV_WAYPOINT: the course is the bearing to the waypoint (pure pursuit; in still air a
  straight line once the turn towards it is done), except while the waypoint is inside the
  circle the aircraft can turn on: then it flies straight on until it can turn onto it (a
  go-around instead of circling it for ever). The waypoint is reached when the aircraft is
  within its acceptance radius horizontally (param2; 0 = ``acceptance_radius_m``). Altitude (z)
  is the setpoint from the start of the leg; the autopilot climbs or descends to it within its
  flight-path limits. param1 (hold time) > 0 orbits the waypoint that long. param3, param4
  (pass radius, yaw) do not apply to this aircraft and are ignored.
- NAV_LOITER_UNLIM: orbit the position (or where the aircraft is, for lat/lon "here") at
  radius |param3| (0 = ``loiter_radius_m``), clockwise for param3 >= 0, counter-clockwise
  below, at altitude z, with the circular vector field of Nelson, Barber, McLain and Beard
  (2007), course = bearing from the centre + lambda (pi / 2 + atan(orbit_gain (d - R) / R)),
  and the turn-rate feed-forward lambda V / R. It is reached when established on the circle
  (within 10 % of R or 150 m, course within 20 deg); it must be the last item (nothing after
  it would run).
- NAV_LOITER_TIME: as LOITER_UNLIM for param1 seconds once established, then the next item.
- NAV_RETURN_TO_LAUNCH: orbit home (``loiter_radius_m``, clockwise) at the RTL altitude (the
  current one, at least ``min_height_m`` above home, or ``rtl_height_m`` if given): far away
  the orbit's vector field points at home, so this is "fly home and orbit" in one; reached
  when established, the last item.
- A .plan's cruiseSpeed is the airspeed flown from ``start`` (and checked at load).
- DO_CHANGE_SPEED: param1 0 (airspeed) or 1 (ground speed: the same in still air); param2 the
  speed in m/s, -1 no change, -2 back to ``cruise_speed_m_s``. Applies at once.
- The mission ends in an orbit, not a landing: after a last waypoint the aircraft flies a
  clockwise circle of ``loiter_radius_m`` through the point where it reached it, tangent to
  its course there (it is on the orbit at once; one centred on the waypoint would have to be
  spiralled out to from its centre); after a loiter or RTL it goes on with that orbit.
  MissionComplete is emitted when the last item is reached (an orbit item without a time:
  when established).
- Before ``start`` the aircraft orbits the same way from where it was first seen;
  ``return_to_launch()`` flies home and orbits it at any time.
- NAV_TAKEOFF: the aircraft is already airborne; the item is passed. NAV_LAND: an approach to
  a low pass over the landing point at ``min_height_m`` (it does not land), then the final
  orbit; must be last. NAV_LOITER_TURNS: an orbit (radius |param3|) of param1 turns once
  established; NAV_LOITER_TO_ALT: an orbit (radius |param2|) until within 30 m of z;
  NAV_DELAY: an orbit of param1 s where it is; NAV_SPLINE_WAYPOINT: a waypoint.
- DO_JUMP / DO_JUMP_TAG: as the quadrotor's (PX4's and ArduPilot's never-reset counts); the
  load-time checks follow finite jumps and an endless one once. Camera, gimbal, ROI, home,
  condition and land-start items are passed: the aircraft carries nothing they act on.
- Rejected at load with the reason: CONDITION_YAW, DO_CHANGE_SPEED of climb or descent speed.

Validation at load (:func:`check_f16_mission`, a ``MissionError`` naming the item, the field and
the reason; the MAVLink MAV_MISSION_RESULT in ``mav_mission_result``): every altitude at least
``min_height_m`` (1,000 ft) above the terrain (the terrain is flat at home altitude, as in
``uautopilot.mission.model``; below it is "below the terrain"); the altitude change of each leg
possible within the climb and descent limits over the leg (leaving half a turn radius); each
leg at least ``min_leg_turn_radii`` turn radii long (the aircraft must line up to pass within
the acceptance radius); every speed flyable at its altitudes (equivalent airspeed at least
``min_eas_m_s``, below which JSBSim's f16 lowers its flaps, and Mach at most ``max_mach``);
orbit radii flyable at ``turn_bank_rad``; and the fuel: the route, a return home from its
end and ``fuel_reserve_s`` of flight at the fuel flow ``fuel_flow_kg_s`` must be within the
fuel on board.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from enum import Enum

import numpy as np

from uautopilot.atmosphere import equivalent_airspeed, isa_density, speed_of_sound
from uautopilot.errors import InvalidInputError
from uautopilot.frames import wrap_angle
from uautopilot.mission.feasibility import check_item_count
from uautopilot.mission.model import (
    CAMERA_COMMANDS,
    CONDITION_COMMANDS,
    SPEED_DEFAULT,
    SPEED_NO_CHANGE,
    MavCmd,
    MavMissionResult,
    Mission,
    MissionError,
    command_name,
    jump_target_index,
    to_local,
)
from uautopilot.vehicles.events import CurrentItemChanged, ItemReached, MissionComplete, NavEvent
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.autopilot import F16Setpoint
from uautopilot.vehicles.f16.model import G0

FT = 0.3048

__all__ = [
    "F16MissionPlan",
    "F16NavOutput",
    "F16NavParams",
    "F16NavPhase",
    "F16Navigator",
    "OrbitEstablished",
    "check_f16_mission",
    "equivalent_airspeed",
    "isa_density",
    "speed_of_sound",
]


# --- atmosphere -------------------------------------------------------------------------------
# uautopilot.atmosphere's ISA (isa_density, speed_of_sound and equivalent_airspeed for the speed
# checks), exported here too.


# --- parameters -------------------------------------------------------------------------------


@dataclass(frozen=True)
class F16NavParams:
    """Navigation parameters (SI; the sources of the defaults in the comments).

    acceptance_radius_m: default waypoint acceptance radius (WAYPOINT param2 = 0).
    cruise_speed_m_s: default true airspeed (350 kt TAS; 301 kt EAS at 10,000 ft).
    loiter_radius_m: default orbit radius (39 deg of bank at 180 m/s, 46 at 200).
    min_height_m: lowest altitude above the terrain a waypoint may have (1,000 ft).
    rtl_height_m: RTL altitude above home, or None for the altitude RTL began at (at least
        min_height_m).
    min_eas_m_s: slowest equivalent airspeed (262 kt; f16.xml lowers the trailing-edge flaps
        below 250 kt calibrated). max_mach: fastest Mach number (0.85, below the transonic
        flap schedule at 0.9). max_speed_m_s: fastest true airspeed accepted.
    turn_bank_rad: the bank of the turn radius in the checks (shortest leg, tightest orbit)
        and in the waypoint guidance's go-around (50 deg: the autopilot banks up to 60, the
        rest is margin). climb_max_rad, descent_max_rad: the autopilot's flight-path limits.
    min_leg_turn_radii: shortest leg, in turn radii at the leg's speed.
    fuel_flow_kg_s: planning fuel flow (1.0 lb/s, the highest measured in level flight at
        500-700 ft/s, 2,000-20,000 ft, JSBSim f16), fuel_reserve_s: flight time kept in hand.
    orbit_gain: the orbit's vector field (see the docstring).
    """

    acceptance_radius_m: float = 300.0
    cruise_speed_m_s: float = 180.0
    loiter_radius_m: float = 4000.0
    min_height_m: float = 1000.0 * FT
    rtl_height_m: float | None = None
    min_eas_m_s: float = 135.0
    max_mach: float = 0.85
    max_speed_m_s: float = 280.0
    climb_max_rad: float = math.radians(10.0)
    descent_max_rad: float = math.radians(5.0)
    min_leg_turn_radii: float = 1.5
    fuel_flow_kg_s: float = 1.0 * 0.45359237
    fuel_reserve_s: float = 600.0
    turn_bank_rad: float = math.radians(50.0)
    orbit_gain: float = 3.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.name == "rtl_height_m":
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InvalidInputError(f"F16NavParams.{f.name} = {value!r}: give a number")
            if not math.isfinite(value) or value <= 0.0:
                raise InvalidInputError(f"F16NavParams.{f.name} = {value!r}: must be > 0")
            object.__setattr__(self, f.name, float(value))
        if self.turn_bank_rad >= math.radians(60.0):
            raise InvalidInputError(
                "F16NavParams.turn_bank_rad: must be < 60 deg, the autopilot's bank limit"
            )

    def turn_radius_m(self, speed_m_s: float) -> float:
        """Turn radius at the planning bank, m."""
        return speed_m_s**2 / (G0 * math.tan(self.turn_bank_rad))


# --- the mission as flown ------------------------------------------------------------------------


class _Kind(Enum):
    WAYPOINT = "waypoint"
    ORBIT = "orbit"  # LOITER_UNLIM / TIME / TURNS / TO_ALT, NAV_DELAY, WAYPOINT with hold
    RTL = "rtl"
    SPEED = "speed"
    JUMP = "jump"  # DO_JUMP / DO_JUMP_TAG: target_seq, repeat
    PASS = "pass"  # reached at once: a takeoff (already airborne), DO items for a payload


@dataclass(frozen=True)
class _Item:
    """One mission item as the navigator flies it (local NED, SI)."""

    seq: int
    kind: _Kind
    north_m: float | None = None  # None: where the aircraft is when the item starts
    east_m: float | None = None
    down_m: float | None = None  # None: keep the altitude
    radius_m: float = 0.0  # acceptance radius (waypoint) or orbit radius
    clockwise: bool = True
    hold_s: float = math.inf  # orbit time once established (inf: for ever)
    speed_m_s: float | None = None  # SPEED: the new speed
    cmd: int = 0  # the MAV_CMD it came from
    turns: float | None = None  # ORBIT: reached after this many turns once established
    to_alt: bool = False  # ORBIT: reached once established at its altitude
    target_seq: int = 0  # JUMP
    repeat: int = 0  # JUMP: times taken in all, -1 for ever


@dataclass(frozen=True)
class F16MissionPlan:
    """What the validation worked out: the route and the fuel it needs (SI)."""

    route_length_m: float
    return_length_m: float
    flight_time_s: float
    fuel_needed_kg: float
    fuel_available_kg: float


def _cmd(command: int) -> str:
    return command_name(command)


#: Items the F-16 takes and passes at once: it carries no camera, gimbal or payload to act
#: on (the items are accepted, as a mission for another aircraft may carry them), a landing
#: sequence marker and jump tags are markers, a new home and a region of interest do not
#: change where it flies, and conditions gate DO items it does not act on.
_PASSED = (
    CAMERA_COMMANDS
    | CONDITION_COMMANDS
    | {
        MavCmd.DO_LAND_START,
        MavCmd.JUMP_TAG,
        MavCmd.DO_SET_HOME,
        MavCmd.DO_SET_ROI,
        MavCmd.DO_SET_ROI_LOCATION,
        MavCmd.DO_SET_ROI_NONE,
    }
)


def _items(mission: Mission, params: F16NavParams) -> list[_Item]:
    out: list[_Item] = []
    local = to_local(mission)
    n = len(local.items)
    for index, li in enumerate(local.items):
        item, seq = li.item, li.seq
        cmd = item.command
        last = index == n - 1
        if cmd == MavCmd.NAV_TAKEOFF or cmd in _PASSED:  # a takeoff: already airborne
            out.append(_Item(seq=seq, kind=_Kind.PASS, cmd=cmd))
            continue
        if cmd in (MavCmd.DO_JUMP, MavCmd.DO_JUMP_TAG):
            target = local.items[jump_target_index(mission.items, index)].seq
            repeat = int(item.param2)
            out.append(_Item(seq=seq, kind=_Kind.JUMP, cmd=cmd, target_seq=target, repeat=repeat))
            continue
        if cmd == MavCmd.NAV_LAND:  # an approach to a low pass over the landing point
            if not last:
                raise _after_final(local.items[index + 1].seq, cmd, seq)
            if li.north_m is None:  # land "here": the final orbit is flown where it is
                out.append(_Item(seq=seq, kind=_Kind.PASS, cmd=cmd))
                continue
            out.append(
                _Item(
                    seq=seq,
                    kind=_Kind.WAYPOINT,
                    north_m=li.north_m,
                    east_m=li.east_m,
                    down_m=-params.min_height_m,
                    radius_m=params.acceptance_radius_m,
                    cmd=cmd,
                )
            )
            continue
        if cmd == MavCmd.NAV_DELAY:
            out.append(
                _Item(
                    seq=seq,
                    kind=_Kind.ORBIT,
                    radius_m=params.loiter_radius_m,
                    hold_s=item.param1,
                    cmd=cmd,
                )
            )
            continue
        if cmd in (MavCmd.NAV_LOITER_TURNS, MavCmd.NAV_LOITER_TO_ALT):
            raw = item.param3 if cmd == MavCmd.NAV_LOITER_TURNS else item.param2
            raw = 0.0 if math.isnan(raw) else raw
            turns = item.param1 if cmd == MavCmd.NAV_LOITER_TURNS else None
            out.append(
                _Item(
                    seq=seq,
                    kind=_Kind.ORBIT,
                    north_m=li.north_m,
                    east_m=li.east_m,
                    down_m=li.down_m,
                    radius_m=abs(raw) if raw != 0.0 else params.loiter_radius_m,
                    clockwise=raw >= 0.0,
                    hold_s=0.0 if cmd == MavCmd.NAV_LOITER_TO_ALT else math.inf,
                    cmd=cmd,
                    turns=turns,
                    to_alt=cmd == MavCmd.NAV_LOITER_TO_ALT,
                )
            )
            continue
        if cmd == MavCmd.CONDITION_YAW:
            raise MissionError(
                f"{_cmd(cmd)} does not apply to a fixed-wing aircraft (it cannot yaw in place); "
                "remove the item",
                seq=seq,
                field="command",
                result=MavMissionResult.UNSUPPORTED,
            )
        if cmd == MavCmd.DO_CHANGE_SPEED:
            if item.param1 not in (0.0, 1.0):
                raise MissionError(
                    f"speed type param1 = {item.param1:g}: the F-16 takes an airspeed (0) or "
                    "ground speed (1, the same in still air); climb and descent speeds "
                    "(2, 3) come from its flight-path limits",
                    seq=seq,
                    field="param1",
                )
            speed = item.param2
            if speed == SPEED_NO_CHANGE:
                continue
            value = params.cruise_speed_m_s if speed == SPEED_DEFAULT else speed
            out.append(_Item(seq=seq, kind=_Kind.SPEED, speed_m_s=value))
            continue
        if cmd == MavCmd.NAV_RETURN_TO_LAUNCH:
            if not last:
                raise _after_final(local.items[index + 1].seq, cmd, seq)
            out.append(_Item(seq=seq, kind=_Kind.RTL, radius_m=params.loiter_radius_m))
            continue
        if cmd in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_SPLINE_WAYPOINT):  # a spline: a waypoint
            hold = 0.0 if math.isnan(item.param1) else item.param1
            radius = item.param2 if item.param2 > 0.0 else params.acceptance_radius_m
            if hold > 0.0:
                out.append(
                    _Item(
                        seq=seq,
                        kind=_Kind.ORBIT,
                        north_m=li.north_m,
                        east_m=li.east_m,
                        down_m=li.down_m,
                        radius_m=params.loiter_radius_m,
                        hold_s=hold,
                    )
                )
            else:
                if li.north_m is None:
                    raise MissionError(
                        f"{_cmd(cmd)}: a waypoint needs a position (latitude and longitude); "
                        "'here' is only meaningful for a loiter",
                        seq=seq,
                        field="x",
                    )
                out.append(
                    _Item(
                        seq=seq,
                        kind=_Kind.WAYPOINT,
                        north_m=li.north_m,
                        east_m=li.east_m,
                        down_m=li.down_m,
                        radius_m=radius,
                    )
                )
            continue
        if cmd in (MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TIME):
            unlimited = cmd == MavCmd.NAV_LOITER_UNLIM
            if unlimited and not last:
                raise _after_final(local.items[index + 1].seq, cmd, seq)
            radius_param = 0.0 if math.isnan(item.param3) else item.param3
            radius = abs(radius_param) if radius_param != 0.0 else params.loiter_radius_m
            out.append(
                _Item(
                    seq=seq,
                    kind=_Kind.ORBIT,
                    north_m=li.north_m,
                    east_m=li.east_m,
                    down_m=li.down_m,
                    radius_m=radius,
                    clockwise=radius_param >= 0.0,
                    hold_s=math.inf if unlimited else item.param1,
                )
            )
            continue
        raise MissionError(
            f"{_cmd(cmd)} is not supported by the F-16 navigator",
            seq=seq,
            field="command",
            result=MavMissionResult.UNSUPPORTED,
        )
    out = [replace(i, cmd=i.cmd or local.items[_index_of(local, i.seq)].command) for i in out]
    if not any(i.kind in (_Kind.WAYPOINT, _Kind.ORBIT, _Kind.RTL) for i in out):
        raise MissionError(
            "the mission has no navigation item; give at least one waypoint",
            result=MavMissionResult.INVALID,
        )
    return out


def _index_of(local, seq: int) -> int:
    return next(k for k, li in enumerate(local.items) if li.seq == seq)


def _flown_order(items: list[_Item]) -> list[_Item]:
    """The items in the order they are flown: finite jumps taken their times (counts never
    reset, as PX4 and ArduPilot count), an endless one once (fuel and time end it)."""
    order, taken, index, steps = [], {}, 0, 0
    while index < len(items) and steps < 100_000:
        steps += 1
        it = items[index]
        if it.kind == _Kind.JUMP:
            count = taken.get(it.seq, 0)
            if (it.repeat == -1 and count < 1) or count < it.repeat:
                taken[it.seq] = count + 1
                index = next(k for k, x in enumerate(items) if x.seq >= it.target_seq)
                continue
        order.append(it)
        index += 1
    return order


def _after_final(seq_after: int, cmd: int, seq: int) -> MissionError:
    return MissionError(
        f"an item follows {_cmd(cmd)} (item {seq}), which flies for ever; it would never run: "
        "remove it or move the orbit / RTL to the end",
        seq=seq_after,
        field="command",
        result=MavMissionResult.INVALID,
    )


def check_f16_mission(
    mission: Mission,
    params: F16NavParams,
    *,
    start_ned: tuple[float, float, float],
    fuel_kg: float,
    speed_m_s: float | None = None,
    terrain_amsl_m: float | None = None,
) -> F16MissionPlan:
    """Validate ``mission`` for an F-16 at ``start_ned`` with ``fuel_kg`` on board.

    Raises MissionError (item, field, reason and the MAV_MISSION_RESULT) for what cannot be
    flown (see the module docstring); returns the plan otherwise. terrain_amsl_m: altitude of
    the flat terrain (None: home's).
    """
    if not isinstance(mission, Mission):
        raise InvalidInputError(f"mission: {type(mission).__name__} given, a Mission expected")
    if not isinstance(params, F16NavParams):
        raise InvalidInputError("params: an F16NavParams expected")
    check_item_count(mission)  # the one limit of fly and the upload
    start = np.asarray(start_ned, dtype=float)
    if start.shape != (3,) or not np.isfinite(start).all():
        raise InvalidInputError(f"start_ned: {start_ned!r}: give a finite (north, east, down)")
    fuel = float(fuel_kg)
    if not math.isfinite(fuel) or fuel < 0.0:
        raise InvalidInputError(f"fuel_kg = {fuel_kg!r}: give the fuel on board, kg >= 0")
    items = _items(mission, params)
    home_alt = mission.home.alt_amsl_m
    terrain = home_alt if terrain_amsl_m is None else float(terrain_amsl_m)
    speed = params.cruise_speed_m_s if speed_m_s is None else float(speed_m_s)
    pos = start.copy()
    route = 0.0
    time_s = 0.0
    speeds_pending: list[_Item] = []

    def check_speed(value: float, alt_amsl: float, seq: int) -> None:
        eas = equivalent_airspeed(value, alt_amsl)
        mach = value / speed_of_sound(alt_amsl)
        if value > params.max_speed_m_s or mach > params.max_mach:
            raise MissionError(
                f"speed {value:.1f} m/s is Mach {mach:.2f} at {alt_amsl:.0f} m AMSL; the "
                f"F-16 autopilot flies at most Mach {params.max_mach:g} and "
                f"{params.max_speed_m_s:g} m/s",
                seq=seq,
                field="param2",
            )
        if eas < params.min_eas_m_s:
            raise MissionError(
                f"speed {value:.1f} m/s true is {eas:.1f} m/s equivalent airspeed at "
                f"{alt_amsl:.0f} m AMSL, below the {params.min_eas_m_s:g} m/s at which the "
                "F-16's flaps stay up; fly faster or lower",
                seq=seq,
                field="param2",
            )

    names = {it.seq: _cmd(it.cmd) for it in items}
    for it in _flown_order(items):
        if it.kind in (_Kind.PASS, _Kind.JUMP):
            continue
        if it.kind == _Kind.SPEED:
            speed = it.speed_m_s
            speeds_pending.append(it)
            continue
        try:
            if it.kind == _Kind.RTL:
                down = pos[2] if params.rtl_height_m is None else -params.rtl_height_m
                down = min(down, -(terrain - home_alt) - params.min_height_m)
                target = np.array([0.0, 0.0, down])
            else:
                north = pos[0] if it.north_m is None else it.north_m
                east = pos[1] if it.east_m is None else it.east_m
                down = pos[2] if it.down_m is None else it.down_m
                target = np.array([north, east, down])
                alt_amsl = home_alt - down
                height = alt_amsl - terrain
                if it.down_m is not None and height < params.min_height_m - 1e-6:
                    where = "below the terrain" if height < 0.0 else "too low"
                    raise MissionError(
                        f"altitude {alt_amsl:.1f} m AMSL is {where}: {height:.1f} m above the "
                        f"terrain ({terrain:.1f} m AMSL); the F-16 flies at least "
                        f"{params.min_height_m:.1f} m ({params.min_height_m / FT:.0f} ft) above it",
                        seq=it.seq,
                        field="z",
                    )
            alt_amsl = home_alt - target[2]
            for sp in speeds_pending:
                check_speed(sp.speed_m_s, alt_amsl, sp.seq)
            speeds_pending.clear()
            check_speed(speed, alt_amsl, it.seq)
            horizontal = float(np.hypot(*(target[:2] - pos[:2])))
            radius = params.turn_radius_m(speed)
            climb = -(target[2] - pos[2])
            if it.kind == _Kind.WAYPOINT:
                if horizontal < params.min_leg_turn_radii * radius:
                    raise MissionError(
                        f"the waypoint is {horizontal:.0f} m from the previous one; the F-16 "
                        f"at {speed:.0f} m/s needs at least "
                        f"{params.min_leg_turn_radii * radius:.0f} m "
                        f"({params.min_leg_turn_radii:g} turn radii of {radius:.0f} m at "
                        f"{math.degrees(params.turn_bank_rad):.0f} deg bank) to line up on it",
                        seq=it.seq,
                        field="x",
                    )
                limit = params.climb_max_rad if climb > 0 else params.descent_max_rad
                room = max(horizontal - 0.5 * radius, 0.0)
                if abs(climb) > room * math.tan(limit):
                    verb = "climb" if climb > 0 else "descent"
                    raise MissionError(
                        f"the {verb} of {abs(climb):.0f} m over a {horizontal:.0f} m leg "
                        f"needs {math.degrees(math.atan2(abs(climb), max(room, 1e-9))):.1f} deg "
                        "of flight path; the F-16 autopilot flies at most "
                        f"{math.degrees(limit):.0f} deg: "
                        "move the waypoint further or change the altitude less",
                        seq=it.seq,
                        field="z",
                    )
            else:  # an orbit: its radius must be flyable
                if it.radius_m < radius:
                    raise MissionError(
                        f"orbit radius {it.radius_m:.0f} m is tighter than the F-16's "
                        f"{radius:.0f} m turn radius at {speed:.0f} m/s and "
                        f"{math.degrees(params.turn_bank_rad):.0f} deg bank; give a larger "
                        "radius (param3) or fly slower",
                        seq=it.seq,
                        field="param3",
                    )
            leg = math.hypot(horizontal, climb)
            route += leg
            time_s += leg / speed
            if it.kind in (_Kind.ORBIT, _Kind.RTL) and math.isfinite(it.hold_s):
                time_s += it.hold_s
                route += it.hold_s * speed
            pos = target
        except MissionError as exc:
            if exc.seq not in names:
                raise
            raise MissionError(
                f"{names[exc.seq]}: {exc.detail}",
                seq=exc.seq,
                field=exc.field,
                result=exc.mav_mission_result,
            ) from None
    back = float(np.hypot(pos[0], pos[1]))
    time_s += back / speed
    needed = (time_s + params.fuel_reserve_s) * params.fuel_flow_kg_s
    if needed > fuel:
        far = max(
            (i for i in items if i.north_m is not None),
            key=lambda i: math.hypot(i.north_m, i.east_m),
            default=None,
        )
        seq = far.seq if far is not None else None
        raise MissionError(
            f"the mission needs about {needed:.0f} kg of fuel (route {route / 1000:.0f} km, "
            f"return home {back / 1000:.0f} km, {params.fuel_reserve_s / 60:.0f} min reserve, at "
            f"{params.fuel_flow_kg_s:.2f} kg/s) but {fuel:.0f} kg is on board: a waypoint is "
            "beyond the fuel; shorten the mission",
            seq=seq,
            field="x" if seq is not None else None,
            result=MavMissionResult.DENIED,
        )
    return F16MissionPlan(
        route_length_m=route,
        return_length_m=back,
        flight_time_s=time_s,
        fuel_needed_kg=needed,
        fuel_available_kg=fuel,
    )


# --- the navigator ---------------------------------------------------------------------------


class F16NavPhase(Enum):
    """What the navigator is doing this step."""

    IDLE = "idle"  # no mission started: orbit where the aircraft is
    LEG = "leg"  # flying a straight leg to a waypoint (or home, RTL)
    ORBIT = "orbit"  # orbiting (loiter, hold, the final orbit)


@dataclass(frozen=True)
class OrbitEstablished(NavEvent):
    """The aircraft is established on the orbit of item ``seq`` (0: the final orbit)."""

    seq: int


@dataclass(frozen=True)
class F16NavOutput:
    """One step's result.

    setpoint: for the autopilot. phase: see F16NavPhase. item_index: index into the flown
    items (len = done). current_seq: the mission seq being flown (0 before the start).
    target_ned: (3,) the point flown to or orbited. distance_m: horizontal distance to it.
    events: what happened this step. complete: the mission has been flown to its end.
    """

    setpoint: F16Setpoint
    phase: F16NavPhase
    current_seq: int
    target_ned: tuple[float, float, float]
    distance_m: float
    events: tuple[NavEvent, ...]
    complete: bool


class F16Navigator:
    """Flies a validated mission (see the module docstring).

    ``load(mission, state)`` validates and keeps it, ``start()`` flies it from its first item,
    ``return_to_launch()`` flies home and orbits; before ``start`` the aircraft orbits where
    it was first seen.
    """

    def __init__(self, params: F16NavParams | None = None) -> None:
        self.params = params if params is not None else F16NavParams()
        self.mission: Mission | None = None
        self.plan: F16MissionPlan | None = None
        self._items: list[_Item] = []
        self._speed = self.params.cruise_speed_m_s
        self._planned_speed: float | None = None
        self._orbit: tuple[float, float, float, float, bool] | None = None  # n, e, d, R, cw
        self._reset_progress()

    def _reset_progress(self) -> None:
        self.jumps: dict[int, int] = {}  # DO_JUMP seq -> times taken (never reset in flight)
        self._index = 0
        self._started = False
        self._complete = False
        self._item_started = False
        self._target = (0.0, 0.0, 0.0)
        self._orbit_seq = 0
        self._established = False
        self._orbit_time = 0.0

    # --- commands ---------------------------------------------------------------------------

    def load(self, mission: Mission, state, *, terrain_amsl_m: float | None = None) -> None:
        """Validate ``mission`` for the aircraft in ``state`` and make it the mission to fly.

        Raises MissionError with the reason if it cannot be flown (the previous mission, if
        any, stays).
        """
        x = S.check_state(state)
        planned = mission.cruise_speed_m_s if isinstance(mission, Mission) else None
        plan = check_f16_mission(
            mission,
            self.params,
            start_ned=(float(x[S.N]), float(x[S.E]), float(x[S.D])),
            fuel_kg=float(x[S.FUEL]),
            speed_m_s=self._speed if planned is None else planned,
            terrain_amsl_m=terrain_amsl_m,
        )
        self._planned_speed = planned  # a .plan's cruiseSpeed: flown from start()
        self.mission = mission
        self.plan = plan
        self._items = _items(mission, self.params)
        self._reset_progress()

    def start(self) -> None:
        """Fly the loaded mission from its first item."""
        if self.mission is None:
            raise InvalidInputError("no mission loaded; call load(mission, state) first")
        self._reset_progress()
        if self._planned_speed is not None:
            self._speed = self._planned_speed
        self._started = True

    def return_to_launch(self) -> None:
        """Fly home now and orbit it (as a NAV_RETURN_TO_LAUNCH item)."""
        self._items = [_Item(seq=0, kind=_Kind.RTL, radius_m=self.params.loiter_radius_m)]
        self._reset_progress()
        self._started = True

    @property
    def complete(self) -> bool:
        """The mission has been flown to its end (the aircraft orbits)."""
        return self._complete

    @property
    def speed_m_s(self) -> float:
        """The airspeed flown (cruise, or the last DO_CHANGE_SPEED)."""
        return self._speed

    # --- step -------------------------------------------------------------------------------

    def step(self, state, dt: float) -> F16NavOutput:
        """The setpoint for this control period and what happened."""
        x = S.check_state(state)
        n, e, d = float(x[S.N]), float(x[S.E]), float(x[S.D])
        V = float(x[S.AIRSPEED])
        course = math.atan2(float(x[S.VE]), float(x[S.VN]))
        events: list[NavEvent] = []
        if not self._started:
            if self._orbit is None:
                self._tangent_orbit(n, e, d, course)
            return self._orbit_output(n, e, course, V, dt, events, F16NavPhase.IDLE, 0)
        # An item reached this step hands over to the next one in the same step.
        for _ in range(4 * len(self._items) + 2):
            self._advance(n, e, d, events)
            if self._index >= len(self._items):  # the final orbit
                if self._orbit is None:  # after a waypoint: a circle through where it is
                    self._tangent_orbit(n, e, self._target[2], course)
                return self._orbit_output(n, e, course, V, dt, events, F16NavPhase.ORBIT, 0)
            it = self._items[self._index]
            if it.kind == _Kind.WAYPOINT:
                out = self._leg_output(it, n, e, course, V, events)
                if out is not None:
                    return out
                self._reach(it, events)
                continue
            out = self._orbit_output(n, e, course, V, dt, events, F16NavPhase.ORBIT, it.seq)
            if self._established and self._orbit_done(it, d):
                self._reach(it, events)
                continue
            return out
        raise AssertionError("unreachable: every pass reaches an item or returns")

    # --- items ------------------------------------------------------------------------------

    def _advance(self, n: float, e: float, d: float, events: list[NavEvent]) -> None:
        """Apply DO items and begin the next navigation item; note the mission's end."""
        while self._index < len(self._items) and not self._item_started:
            it = self._items[self._index]
            events.append(CurrentItemChanged(it.seq))
            if it.kind in (_Kind.SPEED, _Kind.PASS):
                if it.kind == _Kind.SPEED:
                    self._speed = it.speed_m_s
                events.append(ItemReached(it.seq))
                self._index += 1
                continue
            if it.kind == _Kind.JUMP:
                events.append(ItemReached(it.seq))
                count = self.jumps.get(it.seq, 0)
                if it.repeat == -1 or count < it.repeat:
                    self.jumps[it.seq] = count + 1
                    self._index = next(
                        k for k, x in enumerate(self._items) if x.seq >= it.target_seq
                    )
                else:
                    self._index += 1
                continue
            self._begin(it, n, e, d)
            self._item_started = True
        if self._index >= len(self._items) and not self._complete:
            self._complete = True
            events.append(MissionComplete())

    def _orbit_done(self, it: _Item, d: float) -> bool:
        """An established orbit item is done: LOITER_TO_ALT at its altitude (within 30 m),
        LOITER_TURNS after its turns, a timed orbit after its time, an endless one at once
        (the mission ends in it)."""
        if it.to_alt:
            return abs(d - self._target[2]) <= 30.0
        if it.turns is not None:
            return self._orbit_time >= it.turns * 2.0 * math.pi * it.radius_m / self._speed
        return math.isinf(it.hold_s) or self._orbit_time >= it.hold_s

    def _reach(self, it: _Item, events: list[NavEvent]) -> None:
        events.append(ItemReached(it.seq))
        self._index += 1
        self._item_started = False
        if it.kind == _Kind.WAYPOINT:
            self._orbit = None  # the final orbit, if this was the last item, is around it

    def _begin(self, it: _Item, n: float, e: float, d: float) -> None:
        if it.kind == _Kind.WAYPOINT:
            self._orbit = None
            self._target = (it.north_m, it.east_m, d if it.down_m is None else it.down_m)
        elif it.kind == _Kind.RTL:  # the orbit of home: its field leads home from afar
            p = self.params
            down = d if p.rtl_height_m is None else -p.rtl_height_m
            self._set_orbit(0.0, 0.0, min(down, -p.min_height_m), it.radius_m, True, it.seq)
        else:
            north = n if it.north_m is None else it.north_m
            east = e if it.east_m is None else it.east_m
            down = d if it.down_m is None else it.down_m
            self._set_orbit(north, east, down, it.radius_m, it.clockwise, it.seq)

    def _tangent_orbit(self, n: float, e: float, d: float, course: float) -> None:
        """The final (or idle) orbit: clockwise, through (n, e), tangent to the course there,
        so the aircraft is on it at once (an orbit centred on it must be spiralled out to)."""
        radius = self.params.loiter_radius_m
        self._set_orbit(
            n - radius * math.sin(course), e + radius * math.cos(course), d, radius, True, 0
        )

    def _set_orbit(self, n, e, d, radius, clockwise, seq) -> None:
        self._orbit = (n, e, d, radius, clockwise)
        self._orbit_seq = seq
        self._established = False
        self._orbit_time = 0.0
        self._target = (n, e, d)

    def _leg_output(self, it: _Item, n, e, course, V, events) -> F16NavOutput | None:
        """Course to the target; None when within the acceptance radius.

        Pure pursuit (the course is the bearing to the target), except while the target is
        inside the circle the aircraft can turn on (closer than 2 R sin|eta|, eta the bearing
        off the course, R the turn radius at ``turn_bank_rad``): then it flies straight on
        until it can turn onto the target, instead of circling it for ever.
        """
        tn, te, td = self._target
        dist = math.hypot(tn - n, te - e)
        radius = it.radius_m if it.kind == _Kind.WAYPOINT else self.params.acceptance_radius_m
        if dist <= radius:
            return None
        bearing = math.atan2(te - e, tn - n)
        eta = wrap_angle(bearing - course)
        turn = V * V / (G0 * math.tan(self.params.turn_bank_rad))
        chi = course if dist < 2.0 * turn * abs(math.sin(eta)) else bearing
        return F16NavOutput(
            setpoint=F16Setpoint(self._speed, td, chi),
            phase=F16NavPhase.LEG,
            current_seq=it.seq,
            target_ned=(tn, te, td),
            distance_m=dist,
            events=tuple(events),
            complete=self._complete,
        )

    def _orbit_output(self, n, e, course, V, dt, events, phase, seq) -> F16NavOutput:
        """Circular vector field around the orbit centre, with the V / R feed-forward."""
        cn, ce, cd, radius, clockwise = self._orbit
        p = self.params
        lam = 1.0 if clockwise else -1.0
        dist = math.hypot(n - cn, e - ce)
        bearing = math.atan2(e - ce, n - cn)  # from the centre to the aircraft
        chi = bearing + lam * (math.pi / 2 + math.atan(p.orbit_gain * (dist - radius) / radius))
        rate = lam * (V / radius) * max(0.0, 1.0 - abs(dist - radius) / radius)
        if not self._established:
            on_circle = abs(dist - radius) <= max(0.1 * radius, 150.0)
            if on_circle and abs(wrap_angle(chi - course)) <= math.radians(20.0):
                self._established = True
                events.append(OrbitEstablished(self._orbit_seq))
        else:
            self._orbit_time += dt
        return F16NavOutput(
            setpoint=F16Setpoint(self._speed, cd, wrap_angle(chi), rate),
            phase=phase,
            current_seq=seq,
            target_ned=(cn, ce, cd),
            distance_m=dist,
            events=tuple(events),
            complete=self._complete,
        )
