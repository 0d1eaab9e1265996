"""Figures of merit of a flown mission, computed from recorded arrays (pure).

The record's row k holds the state after control step k and the command and setpoint of step
k, so the position step k read (and was asked to be at its setpoint) is row k - 1's state.

- Tracking error (``tracking_errors``): the 3-D distance, at every flying step, from the
  position the step read to the setpoint it was given: the error against the timed
  reference (the navigator's carrot, which runs on a clock and waits only past
  ``max_tracking_error_m``). Its component along the reference's direction of motion (where
  the reference moves at >= ``MOVING_M_S``), sign flipped, is the along-track lag: positive
  when the vehicle is behind the reference.
- Cross-track error is measured on the straight legs: a leg is a run of control steps in which
  the navigator is cruising towards the same item. The navigator's setpoint moves along the
  straight line from the leg's start to its end (``uautopilot.vehicles.quadrotor.navigator``),
  so the first and last setpoints of the run define the line; the error is the vehicle's 3-D
  distance from that line, for the samples whose projection falls inside the leg. It ignores
  the lag: a vehicle exactly on the line but 1 m behind the reference scores 0.
- Limit shares: the share of flying steps in which each limit bound (``limit_shares``).
- Settle time per waypoint arrival (``settle_times``), with ``SETTLE_TOL_M``.
- Jerk: third differences of the position (vehicle: second differences of its velocity).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from uautopilot.geodesy import ned_to_geodetic
from uautopilot.mission.model import MavCmd, to_local

#: the tolerance of the settle times (m): the vehicle within it of the waypoint
SETTLE_TOL_M = 0.1
#: the reference's speed (m/s) from which it has a direction of motion (the lag is measured)
MOVING_M_S = 0.1
#: the reference has left a waypoint when it is this far from it (m)
LEFT_M = 1e-3
#: the vehicle is airborne (its jerk is measured) this far above home (m): the simulated
#: ground is at home's altitude, and a touchdown zeroes the velocity in one physics step
AIRBORNE_M = 0.05
#: the limits whose shares the summary reports besides the allocation's (record columns)
LIMIT_NAMES = ("tilt", "accel", "velocity")


@dataclass(frozen=True)
class FlightSummary:
    """The summary ``uautopilot fly`` and ``uautopilot sitl`` print (keys in the README).

    photos: where each photo would have been taken, one dict per photo (seq, t_s, lat_deg,
        lon_deg, alt_amsl_m, north_m, east_m, down_m, trigger, gimbal_pitch_deg,
        gimbal_yaw_deg). payload_actions: "item k at t s: MAV_CMD_... (n): what it did" for
        each camera, gimbal, ROI, home and land-start item. jumps: (seq, times taken) of each
        DO_JUMP / DO_JUMP_TAG taken. fence_shapes, rally_points: what the mission file's
        geoFence and rallyPoints held (loaded, reported, not enforced).
    The tracking, lag, limit, settle and jerk fields are defined in the module docstring and
    the README's table; NaN (null in JSON) where a flight has nothing to measure (no flying
    step, a controller that does not report a limit), None in ``settle_times_s`` for an
    arrival the vehicle did not settle at.
    """

    completed: bool
    reason: str
    items_reached: int
    items_total: int
    flight_time_s: float
    sim_time_s: float
    cross_track_rms_m: float
    cross_track_max_m: float
    max_tilt_deg: float
    saturation_share: float
    u_min_v2: float
    u_max_v2: float
    settle_time_s: float
    tracking_rms_m: float = math.nan
    tracking_max_m: float = math.nan
    tracking_p95_m: float = math.nan
    along_track_lag_mean_m: float = math.nan
    along_track_lag_max_m: float = math.nan
    tilt_limit_share: float = math.nan
    accel_limit_share: float = math.nan
    velocity_limit_share: float = math.nan
    settle_tolerance_m: float = SETTLE_TOL_M
    settle_times_s: tuple = ()
    arrivals_unsettled: int = 0
    max_jerk_m_s3: float = math.nan
    max_reference_jerk_m_s3: float = math.nan
    photos: tuple = ()
    payload_actions: tuple = ()
    jumps: tuple = ()
    fence_shapes: int = 0
    rally_points: int = 0

    def as_dict(self) -> dict:
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None  # JSON has no NaN
        return out


def tracking_errors(
    states: np.ndarray, setpoints: np.ndarray, flying: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """(3-D tracking error (m) at each flying step, along-track lag (m) at each flying step
    whose reference moves at >= MOVING_M_S): rows 1..K-1, the position row k - 1 against the
    setpoint of row k. The lag is -(p - p_ref) . v_ref / |v_ref| (positive: behind), v_ref the
    setpoints' central difference."""
    if len(states) < 2:
        return np.zeros(0), np.zeros(0)
    err = states[:-1, 0:3] - setpoints[1:]
    mask = flying[1:]
    v_ref = np.gradient(setpoints, dt, axis=0)[1:]
    speed = np.linalg.norm(v_ref, axis=1)
    moving = mask & (speed >= MOVING_M_S)
    lag = -np.einsum("ij,ij->i", err[moving], v_ref[moving]) / speed[moving]
    return np.linalg.norm(err[mask], axis=1), lag


def limit_shares(limits: np.ndarray | None, flying: np.ndarray) -> tuple[float, ...]:
    """The share of flying steps each limit (columns ``LIMIT_NAMES``: 1.0 bound, 0.0 not, NaN
    not reported) bound in; NaN for a limit reported in no flying step."""
    if limits is None or not flying.any():
        return (math.nan,) * len(LIMIT_NAMES)
    rows = np.asarray(limits, dtype=float)[flying]
    out = []
    for column in rows.T:
        known = column[np.isfinite(column)]
        out.append(float(known.mean()) if known.size else math.nan)
    return tuple(out)


def settle_times(
    states: np.ndarray,
    setpoints: np.ndarray,
    legs: list[tuple[int, int]],
    dt: float,
    tol_m: float = SETTLE_TOL_M,
    min_length_m: float = 1.0,
) -> tuple[float | None, ...]:
    """Settle time (s) of each waypoint arrival, in order: the ends of the straight legs of
    at least ``min_length_m``, reached by the reference at the leg's last step a.

    The reference stays at the waypoint from a until it leaves it (is more than ``LEFT_M``
    from it; or the flight ends): the window. The settle time is from a to the first step
    from which the vehicle (the position each step read) stays within ``tol_m`` of the
    waypoint to the end of the window: 0.0 when it was there as the reference arrived and
    stayed; None when it was not within ``tol_m`` as the reference left (it had not settled
    before the navigator moved on: a lag or an overshoot larger than the tolerance). With no
    hold time the navigator moves on as soon as the vehicle is within the acceptance radius,
    so the window is short and a settle time says how close the vehicle was on arrival."""
    out: list[float | None] = []
    n = len(states)
    for first, last in legs:
        point = setpoints[last]
        if float(np.linalg.norm(point - setpoints[first])) < min_length_m or last < 1:
            continue
        away = np.linalg.norm(setpoints[last:] - point, axis=1) > LEFT_M
        end = last + (int(np.argmax(away)) - 1 if away.any() else n - 1 - last)
        # the positions steps last..end read: rows last-1 .. end-1
        inside = np.linalg.norm(states[last - 1 : end, 0:3] - point, axis=1) <= tol_m
        if not inside[-1]:
            out.append(None)
            continue
        outside = np.flatnonzero(~inside)
        out.append(float((outside[-1] + 1) * dt) if outside.size else 0.0)
    return tuple(out)


def max_jerk(states: np.ndarray, setpoints: np.ndarray, flying: np.ndarray, dt: float):
    """(vehicle's, reference's) largest jerk magnitude (m/s^3) over windows of flying steps:
    second differences of the vehicle's velocity (airborne: ``AIRBORNE_M`` above home in
    all three rows), third differences of the setpoints."""
    if len(states) < 4:
        return math.nan, math.nan
    jv = np.diff(states[:, 3:6], n=2, axis=0) / dt**2  # rows k..k+2
    ok_v = flying[:-2] & flying[1:-1] & flying[2:]
    up = states[:, 2] < -AIRBORNE_M
    ok_jv = ok_v & up[:-2] & up[1:-1] & up[2:]
    jr = np.diff(setpoints, n=3, axis=0) / dt**3  # rows k..k+3
    ok_r = ok_v[:-1] & flying[3:]
    vehicle = float(np.linalg.norm(jv[ok_jv], axis=1).max()) if ok_jv.any() else math.nan
    reference = float(np.linalg.norm(jr[ok_r], axis=1).max()) if ok_r.any() else math.nan
    return vehicle, reference


def straight_legs(
    cruising: np.ndarray, item_index: np.ndarray, setpoints: np.ndarray
) -> list[tuple[int, int]]:
    """(first, last) sample indices of each straight leg.

    A leg is a run of cruising steps towards one item along which the setpoint keeps one
    direction of motion (an RTL item, for instance, climbs and then flies home: two legs).
    """
    legs = []
    start = None
    direction = None
    for k in range(len(cruising)):
        same = start is not None and cruising[k] and item_index[k] == item_index[start]
        if same and k > start:
            step = setpoints[k] - setpoints[k - 1]
            norm = float(np.linalg.norm(step))
            if norm > 1e-9:
                unit = step / norm
                if direction is None:
                    direction = unit
                elif float(unit @ direction) < 1.0 - 1e-6:
                    same = False
        if start is not None and not same:
            legs.append((start, k - 1))
            start = None
        if start is None and cruising[k]:
            start = k if item_index[k] != item_index[max(k - 1, 0)] or k == 0 else k - 1
            direction = None
    if start is not None:
        legs.append((start, len(cruising) - 1))
    return legs


def cross_track_errors(
    positions: np.ndarray, setpoints: np.ndarray, legs: list[tuple[int, int]], min_length_m=1.0
) -> np.ndarray:
    """Distances (m) of the vehicle from each leg's line, inside the leg, all legs together."""
    out = []
    for first, last in legs:
        a, b = setpoints[first], setpoints[last]
        length = float(np.linalg.norm(b - a))
        if length < min_length_m:
            continue
        d = (b - a) / length
        rel = positions[first : last + 1] - a
        along = rel @ d
        inside = (along >= 0.0) & (along <= length)
        perp = rel[inside] - np.outer(along[inside], d)
        out.append(np.linalg.norm(perp, axis=1))
    return np.concatenate(out) if out else np.zeros(0)


def tilt_deg(attitudes: np.ndarray) -> np.ndarray:
    """Angle between the body z axis and the vertical (deg) for ZYX Euler angles (K, 3)."""
    c = np.cos(attitudes[:, 0]) * np.cos(attitudes[:, 1])
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def summarise(
    *,
    states: np.ndarray,
    commands: np.ndarray,
    setpoints: np.ndarray,
    saturated: np.ndarray,
    cruising: np.ndarray,
    item_index: np.ndarray,
    dt: float,
    reached: list[int],
    items_total: int,
    completed: bool,
    reason: str,
    takeoff_time_s: float,
    limits: np.ndarray | None = None,
    record=None,
    mission=None,
) -> FlightSummary:
    """The summary of a flight from its per-step record (row k: the state after step k, the
    command and setpoint of step k; ``limits`` (K, 3): ``LIMIT_NAMES`` flags, None: none
    recorded), the same for in-process and SITL flights."""
    n = len(states)
    pos = states[:, 0:3]
    legs = straight_legs(cruising, item_index, setpoints)
    xt = cross_track_errors(pos, setpoints, legs)
    flying = commands.any(axis=1)
    err3, lag = tracking_errors(states, setpoints, flying, dt)
    tilt_share, accel_share, velocity_share = limit_shares(limits, flying)
    settles = settle_times(states, setpoints, legs, dt)
    settled = [t for t in settles if t is not None]
    jerk, jerk_ref = max_jerk(states, setpoints, flying, dt)
    extra = _mission_extra(record, mission)
    if not completed and reason == "timeout" and record is not None and record.endless:
        reason = f"timeout ({record.endless})"
    return FlightSummary(
        completed=completed,
        reason=reason,
        items_reached=len(set(reached)),
        items_total=items_total,
        flight_time_s=(n * dt - takeoff_time_s) if math.isfinite(takeoff_time_s) else 0.0,
        sim_time_s=n * dt,
        cross_track_rms_m=float(np.sqrt(np.mean(xt**2))) if xt.size else math.nan,
        cross_track_max_m=float(xt.max()) if xt.size else math.nan,
        max_tilt_deg=float(tilt_deg(states[:, 6:9]).max()) if n else 0.0,
        saturation_share=float(saturated[flying].mean()) if flying.any() else 0.0,
        u_min_v2=float(commands[flying].min()) if flying.any() else 0.0,
        u_max_v2=float(commands[flying].max()) if flying.any() else 0.0,
        settle_time_s=max(settled) if settled else math.nan,
        tracking_rms_m=float(np.sqrt(np.mean(err3**2))) if err3.size else math.nan,
        tracking_max_m=float(err3.max()) if err3.size else math.nan,
        tracking_p95_m=float(np.percentile(err3, 95)) if err3.size else math.nan,
        along_track_lag_mean_m=float(lag.mean()) if lag.size else math.nan,
        along_track_lag_max_m=float(lag.max()) if lag.size else math.nan,
        tilt_limit_share=tilt_share,
        accel_limit_share=accel_share,
        velocity_limit_share=velocity_share,
        settle_times_s=settles,
        arrivals_unsettled=sum(t is None for t in settles),
        max_jerk_m_s3=jerk,
        max_reference_jerk_m_s3=jerk_ref,
        **extra,
    )


def _mission_extra(record, mission) -> dict:
    """The summary's photos, actions and jumps from a NavigatorRecord (None: none), and the
    fence and rally counts of the Mission (None: none)."""
    out = {}
    if mission is not None:
        out["fence_shapes"] = mission.fence.shapes
        out["rally_points"] = len(mission.rally_points)
    if record is None:
        return out
    photos = []
    for ph in record.photos:
        lat, lon, alt = (
            ned_to_geodetic(ph.north_m, ph.east_m, ph.down_m, mission.home)
            if mission is not None
            else (math.nan,) * 3
        )
        photos.append(
            {
                "seq": ph.seq,
                "t_s": ph.t_s,
                "lat_deg": float(lat),
                "lon_deg": float(lon),
                "alt_amsl_m": float(alt),
                "north_m": ph.north_m,
                "east_m": ph.east_m,
                "down_m": ph.down_m,
                "trigger": ph.trigger,
                "gimbal_pitch_deg": ph.gimbal_pitch_deg,
                "gimbal_yaw_deg": ph.gimbal_yaw_deg,
            }
        )
    out["photos"] = tuple(photos)
    out["payload_actions"] = tuple(
        f"item {a.seq} at {a.t_s:.1f} s: {a.text}" for a in record.actions
    )
    out["jumps"] = tuple(sorted(record.jumps.items()))
    return out


def nominal_duration_s(mission, cruise_speed_m_s: float) -> float:
    """A rough flight time of ``mission`` (s), to size a time limit: the path between the
    positions it flies (its jumps followed, an endless one once), at the slowest horizontal
    speed it asks for, plus its hold, loiter, delay and orbit times. Not a prediction."""
    local = to_local(mission)
    items = local.items
    speeds = [cruise_speed_m_s]
    if mission.hover_speed_m_s is not None:
        speeds.append(mission.hover_speed_m_s)
    speeds += [
        li.item.param2
        for li in items
        if li.command == MavCmd.DO_CHANGE_SPEED and li.item.param1 in (0, 1) and li.item.param2 > 0
    ]
    speed = min(speeds)
    here = np.zeros(3)
    path = hold = 0.0
    taken: dict[int, int] = {}
    index = visits = 0
    while index < len(items) and visits < 100_000:
        visits += 1
        li = items[index]
        it = li.item
        cmd = li.command
        if cmd == MavCmd.DO_JUMP:
            repeat, count = int(it.param2), taken.get(index, 0)
            if (repeat == -1 and count < 1) or count < repeat:
                taken[index] = count + 1
                index = next((k for k, x in enumerate(items) if x.seq == int(it.param1)), index + 1)
                continue
        if li.north_m is not None:
            there = np.array(
                [li.north_m, li.east_m, li.down_m if li.down_m is not None else here[2]]
            )
            path += float(np.linalg.norm(there - here))
            here = there
        elif li.down_m is not None and cmd != MavCmd.DO_CHANGE_SPEED:
            path += abs(li.down_m - here[2])
            here = np.array([here[0], here[1], li.down_m])
        if cmd in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_TIME, MavCmd.NAV_DELAY):
            hold += max(it.param1, 0.0) if math.isfinite(it.param1) else 0.0
        elif cmd == MavCmd.NAV_LOITER_TURNS:
            radius = abs(it.param3) if math.isfinite(it.param3) else 0.0
            hold += it.param1 * max(2.0 * math.pi * radius / speed, 8.0)
        elif cmd == MavCmd.CONDITION_YAW:
            hold += 8.0
        index += 1
    return path / speed + hold
