"""Figures of merit of a flown mission, computed from recorded arrays (pure).

Cross-track error is measured on the straight legs: a leg is a run of control steps in which
the navigator is cruising towards the same item. The navigator's setpoint moves along the
straight line from the leg's start to its end (``uautopilot.vehicles.quadrotor.navigator``), so the
first and last
setpoints of the run define the line; the error is the vehicle's 3-D distance from that line,
for the samples whose projection falls inside the leg.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from uautopilot.geodesy import ned_to_geodetic
from uautopilot.mission.model import MavCmd, to_local


@dataclass(frozen=True)
class FlightSummary:
    """The summary ``uautopilot fly`` and ``uautopilot sitl`` print (keys in the README).

    photos: where each photo would have been taken, one dict per photo (seq, t_s, lat_deg,
        lon_deg, alt_amsl_m, north_m, east_m, down_m, trigger, gimbal_pitch_deg,
        gimbal_yaw_deg). payload_actions: "item k at t s: MAV_CMD_... (n): what it did" for
        each camera, gimbal, ROI, home and land-start item. jumps: (seq, times taken) of each
        DO_JUMP / DO_JUMP_TAG taken. fence_shapes, rally_points: what the mission file's
        geoFence and rallyPoints held (loaded, reported, not enforced).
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


def settle_time(
    positions: np.ndarray,
    setpoints: np.ndarray,
    legs: list[tuple[int, int]],
    dt: float,
    tol_m: float = 0.1,
) -> float:
    """Longest time, over the legs, from the setpoint's arrival to the vehicle within tol_m."""
    worst = 0.0
    for _, last in legs:
        target = setpoints[last]
        err = np.linalg.norm(positions[last:] - target, axis=1)
        inside = np.flatnonzero(err <= tol_m)
        if inside.size == 0:
            return math.inf
        worst = max(worst, inside[0] * dt)
    return worst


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
    record=None,
    mission=None,
) -> FlightSummary:
    """The summary of a flight from its per-step record (row k: the state after step k, the
    command and setpoint of step k), the same for in-process and SITL flights."""
    n = len(states)
    pos = states[:, 0:3]
    legs = straight_legs(cruising, item_index, setpoints)
    xt = cross_track_errors(pos, setpoints, legs)
    flying = commands.any(axis=1)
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
        settle_time_s=settle_time(pos, setpoints, legs, dt),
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
