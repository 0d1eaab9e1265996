"""The navigator's jerk-limited path coordinate against closed-form answers."""

from __future__ import annotations

import math

import pytest

from uautopilot.vehicles.quadrotor.smoothing import advance, stop_distance, velocity_profile

DT = 0.004


def seven_piece_time(distance: float, v_max: float, a_max: float, j_max: float) -> float:
    """Duration of the time-optimal rest-to-rest move with |v|, |a|, |j| limits (closed form).

    Speeding up from rest to v takes T(v) = v / A + A / J (A reached: v >= A^2 / J) or
    2 sqrt(v / J) (a triangle of acceleration), covering v T(v) / 2 by symmetry; braking is
    the mirror image. If 2 v_max T(v_max) / 2 <= d the cruise fills the rest: T = T(v_max) + d
    / v_max. Otherwise the peak speed v solves v T(v) = d.
    """

    def ramp(v: float) -> float:
        return v / a_max + a_max / j_max if v >= a_max**2 / j_max else 2.0 * math.sqrt(v / j_max)

    if v_max * ramp(v_max) <= distance:
        return ramp(v_max) + distance / v_max
    v = a_max / 2.0 * (-a_max / j_max + math.sqrt((a_max / j_max) ** 2 + 4.0 * distance / a_max))
    if v < a_max**2 / j_max:
        v = (distance * math.sqrt(j_max) / 2.0) ** (2.0 / 3.0)
    return 2.0 * ramp(v)


def fly(distance, v_max, a_max, j_max):
    """Rest to rest; returns the time and the largest |v|, |a|, |jerk| seen, the last s."""
    s = v = a = 0.0
    braking = False
    t = v_peak = a_peak = j_peak = 0.0
    while not (braking and s == distance and v == 0.0):
        a0 = a
        s, v, a, braking = advance(s, v, a, distance, v_max, a_max, j_max, DT, braking)
        t += DT
        assert v >= 0.0 and s <= distance
        v_peak, a_peak = max(v_peak, v), max(a_peak, abs(a))
        j_peak = max(j_peak, abs(a - a0) / DT)
        assert t < 1000.0
    return t, v_peak, a_peak, j_peak, s


CASES = [
    (20.0, 2.0, 3.0, 4.0),  # the 2 m/s box leg: v_max < A^2/J, A never reached
    (20.0, 8.0, 3.0, 4.0),  # A reached, v_max not
    (100.0, 12.0, 3.0, 40.0),  # all three limits reached
    (1.0, 8.0, 3.0, 4.0),  # short: a triangle of acceleration
    (0.05, 8.0, 3.0, 4.0),
    (2.5, 3.0, 3.0, 4.0),  # the default takeoff
]


@pytest.mark.parametrize(("d", "v", "a", "j"), CASES)
def test_rest_to_rest_stays_within_its_limits_and_ends_on_the_point(d, v, a, j):
    _, v_peak, a_peak, j_peak, s = fly(d, v, a, j)
    assert s == d
    assert v_peak <= v + 1e-9
    assert a_peak <= a + 1e-9
    assert j_peak <= j * (1.0 + 1e-6)


@pytest.mark.parametrize(("d", "v", "a", "j"), CASES)
def test_rest_to_rest_takes_the_seven_piece_time_to_within_two_periods(d, v, a, j):
    t, *_ = fly(d, v, a, j)
    assert abs(t - seven_piece_time(d, v, a, j)) <= 2 * DT


def test_velocity_profile_reaches_the_target_at_zero_acceleration():
    for v0, a0, vt in [(0.0, 0.0, 5.0), (3.0, 2.0, 0.0), (1.0, -1.0, 4.0), (5.0, 0.0, 5.5)]:
        pieces = velocity_profile(v0, a0, vt, 3.0, 4.0)
        v, a = v0, a0
        for duration, jerk in pieces:
            assert duration >= 0.0 and abs(jerk) <= 4.0
            v += a * duration + 0.5 * jerk * duration**2
            a += jerk * duration
            assert abs(a) <= 3.0 + 1e-12
        assert v == pytest.approx(vt, abs=1e-12) and a == pytest.approx(0.0, abs=1e-12)


def test_stop_distance_is_the_closed_form():
    # from 2 m/s at rest acceleration, J = 4: a triangle (2 < A^2/J), d = v sqrt(v / J)
    assert stop_distance(2.0, 0.0, 3.0, 4.0) == pytest.approx(2.0 * math.sqrt(0.5), rel=1e-12)
    # from 8 m/s: the trapezoid, d = v (v / A + A / J) / 2
    assert stop_distance(8.0, 0.0, 3.0, 4.0) == pytest.approx(8.0 * (8 / 3 + 3 / 4) / 2, rel=1e-12)


def test_an_endless_line_cruises_at_the_speed_limit():
    s = v = a = 0.0
    for _ in range(round(5.0 / DT)):
        s, v, a, braking = advance(s, v, a, math.inf, 2.0, 3.0, 4.0, DT, False)
        assert not braking
    assert v == pytest.approx(2.0, abs=1e-12) and a == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("j_after", [8.0, 2.0])
def test_a_jerk_limit_changed_while_braking_still_ends_on_the_point_without_a_jump(j_after):
    s = v = a = 0.0
    braking = False
    length, j = 20.0, 4.0
    for _ in range(round(60.0 / DT)):
        s0 = s
        if braking and v < 1.0:
            j = j_after  # a faster stop falls short, a slower one passes the end
        s, v, a, braking = advance(s, v, a, length, 2.0, 3.0, j, DT, braking)
        assert 0.0 <= s - s0 <= 2.0 * DT + 1e-12  # no jump: at most the speed limit's step
        if braking and s == length and v == 0.0:
            break
    assert s == length and v == 0.0 and a == 0.0
