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


@dataclass(frozen=True)
class FlightSummary:
    """The summary ``uautopilot fly`` and ``uautopilot sitl`` print (keys in the README)."""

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
) -> FlightSummary:
    """The summary of a flight from its per-step record (row k: the state after step k, the
    command and setpoint of step k), the same for in-process and SITL flights."""
    n = len(states)
    pos = states[:, 0:3]
    legs = straight_legs(cruising, item_index, setpoints)
    xt = cross_track_errors(pos, setpoints, legs)
    flying = commands.any(axis=1)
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
    )
