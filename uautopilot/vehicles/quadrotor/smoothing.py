"""Jerk-limited motion along a path: the navigator's reference (PX4's auto trajectories).

PX4 smooths its auto-mode setpoints (``VelocitySmoothing``, used by ``PositionSmoothing``) with
a jerk limit (MPC_JERK_AUTO, 4 m/s^3 by default) and an acceleration limit (MPC_ACC_HOR, 3
m/s^2): every velocity change is a time-optimal profile of at most three pieces of constant
jerk (jerk +J until the acceleration peaks, constant acceleration, jerk -J back to zero), and the
vehicle starts braking for a waypoint when the jerk-limited stop from its current velocity and
acceleration would just end on the point. This module does the same for one coordinate, the
arc length s along the navigator's line, in its own words:

- ``velocity_profile``: the time-optimal three-piece profile from (v0, a0) to a velocity vt
  with |a| <= A and |j| <= J, ending at zero acceleration.
- ``advance``: one period of the path coordinate: follow the profile towards the speed limit;
  if, after the period, the jerk-limited stop would pass the end of the line, find (by
  bisection) the moment within the period from which that stop ends exactly on it, and brake
  from there; from then on the coordinate follows the stop (the ``braking`` flag), which ends
  at the line's end with zero velocity and acceleration. If the limits change while braking so
  that the stop would end short of the end, the coordinate moves on to it again; if it would
  pass it, the coordinate stops on the end (its velocity drops to zero there), and if lower
  limits leave no stop without reversing, it stops where its velocity reaches zero (its
  acceleration drops to zero there) and moves on to the end. Only such changes break the
  limits, for one period. A rest-to-rest move so built is the
  seven-piece profile of the closed form to within a period (tests/vehicles/quadrotor/
  test_smoothing.py).

Pure arithmetic on floats; units are those of s (m), its derivatives and dt (s).
"""

from __future__ import annotations

import math

_TINY = 1e-12
_BISECTIONS = 40  # the switch moment to 2^-40 of a period
_SHORT = 1e-9  # m: a stop ending this much short of the end is taken as ending on it


def velocity_profile(
    v0: float, a0: float, vt: float, a_max: float, j_max: float
) -> tuple[tuple[float, float], ...]:
    """The time-optimal pieces (duration s, jerk) from velocity v0 and acceleration a0 to the
    velocity vt at zero acceleration, with |a| <= a_max and |jerk| <= j_max (|a0| <= a_max)."""
    v_zero = v0 + a0 * abs(a0) / (2.0 * j_max)  # the velocity if a is ramped to 0 at once
    dv = vt - v_zero
    if abs(dv) < _TINY:
        return ((abs(a0) / j_max, -math.copysign(j_max, a0)),) if a0 != 0.0 else ()
    d = 1.0 if dv > 0.0 else -1.0
    # without a constant-acceleration piece the peak a_p satisfies
    # vt - v0 = (2 a_p^2 - a0^2) / (2 d J)  (the velocity gained ramping a0 -> a_p -> 0)
    peak = d * math.sqrt(d * j_max * (vt - v0) + 0.5 * a0 * a0)
    if abs(peak) <= a_max:
        return ((abs(peak - a0) / j_max, d * j_max), (abs(peak) / j_max, -d * j_max))
    peak = d * a_max
    t1 = abs(peak - a0) / j_max
    j1 = math.copysign(j_max, peak - a0)
    t3 = a_max / j_max
    dv1 = a0 * t1 + 0.5 * j1 * t1 * t1
    dv3 = peak * t3 - 0.5 * d * j_max * t3 * t3
    t2 = max((vt - v0 - dv1 - dv3) / peak, 0.0)
    return ((t1, j1), (t2, 0.0), (t3, -d * j_max))


def integrate(s: float, v: float, a: float, pieces, t: float) -> tuple[float, float, float]:
    """(s, v, a) after time t along ``pieces`` (duration, jerk); constant velocity after them."""
    for duration, jerk in pieces:
        if t <= 0.0:
            break
        h = min(duration, t)
        s += v * h + 0.5 * a * h * h + jerk * h * h * h / 6.0
        v += a * h + 0.5 * jerk * h * h
        a += jerk * h
        t -= h
    if t > 0.0:
        s += v * t
    return s, v, a


def stop_distance(v: float, a: float, a_max: float, j_max: float) -> float:
    """Distance covered by the time-optimal jerk-limited stop from (v, a) to rest."""
    pieces = velocity_profile(v, a, 0.0, a_max, j_max)
    return integrate(0.0, v, a, pieces, sum(p[0] for p in pieces))[0]


def advance(
    s: float,
    v: float,
    a: float,
    length: float,
    v_max: float,
    a_max: float,
    j_max: float,
    dt: float,
    braking: bool,
) -> tuple[float, float, float, bool]:
    """One period dt of the path coordinate (see the module docstring).

    s, v, a: position along the line, speed, acceleration; length: the line's length (inf:
    no end); v_max, a_max, j_max: the limits along the line; braking: the coordinate already
    follows its stop on the end. Returns the new (s, v, a, braking); at the end s = length and
    v = a = 0.
    """
    s1, v1, a1, braking = _advance(s, v, a, length, v_max, a_max, j_max, dt, braking)
    if v1 < 0.0:  # lower limits leave no stop without reversing: it ends here, moves on next
        return min(max(s1, s), length), 0.0, 0.0, False
    return s1, v1, a1, braking


def _advance(s, v, a, length, v_max, a_max, j_max, dt, braking):
    """``advance`` before its velocity is kept from reversing."""
    if braking and s + stop_distance(v, a, a_max, j_max) < length - _SHORT:
        braking = False  # the limits changed (set_params, a curve's slope): the stop falls short
    if not braking:
        pieces = velocity_profile(v, a, v_max, a_max, j_max)
        s1, v1, a1 = integrate(s, v, a, pieces, dt)
        if math.isinf(length) or s1 + stop_distance(v1, a1, a_max, j_max) < length:
            return s1, v1, a1, False
        # the stop must start within this period: bisect for the moment it ends on the end
        lo, hi = 0.0, dt
        if s + stop_distance(v, a, a_max, j_max) < length:
            for _ in range(_BISECTIONS):
                mid = 0.5 * (lo + hi)
                sm, vm, am = integrate(s, v, a, pieces, mid)
                if sm + stop_distance(vm, am, a_max, j_max) < length:
                    lo = mid
                else:
                    hi = mid
        s, v, a = integrate(s, v, a, pieces, lo)
        dt -= lo
    stop = velocity_profile(v, a, 0.0, a_max, j_max)
    if sum(p[0] for p in stop) <= dt or length - s < _TINY:
        return length, 0.0, 0.0, True
    s1, v1, a1 = integrate(s, v, a, stop, dt)
    return min(s1, length), v1, a1, True
