"""The flight metrics on synthetic trajectories with known answers."""

import numpy as np
import pytest

from uautopilot.mission.metrics import (
    cross_track_errors,
    limit_shares,
    max_jerk,
    settle_times,
    straight_legs,
    tilt_deg,
    tracking_errors,
)


def test_an_l_shaped_run_towards_one_item_is_two_legs():
    # climb 0 -> -10 m then fly north 20 m, all while cruising to item 3 (an RTL-like item)
    climb = np.column_stack([np.zeros(11), np.zeros(11), -np.arange(11.0)])
    north = np.column_stack([np.arange(1.0, 21.0), np.zeros(20), -10 * np.ones(20)])
    sp = np.vstack([climb, north])
    legs = straight_legs(np.ones(len(sp), bool), np.full(len(sp), 3), sp)
    assert legs == [(0, 10), (10, 30)]


def test_cross_track_is_the_distance_from_the_leg_line():
    sp = np.column_stack([np.linspace(0, 10, 11), np.zeros(11), np.zeros(11)])
    pos = sp + np.array([0.0, 0.3, -0.4])  # 0.5 m off the line everywhere
    err = cross_track_errors(pos, sp, [(0, 10)])
    np.testing.assert_allclose(err, 0.5, atol=1e-12)
    # samples beyond the leg's ends do not count
    pos[0, 0] = -1.0
    assert cross_track_errors(pos, sp, [(0, 10)]).size == 10


def test_tilt_of_level_and_tilted_attitudes():
    att = np.array([[0.0, 0.0, 1.0], [np.radians(30), 0.0, 0.0], [0.0, np.radians(-20), 2.0]])
    np.testing.assert_allclose(tilt_deg(att), [0.0, 30.0, 20.0], atol=1e-9)


# --- tracking error, lag, settle times, limit shares, jerk: hand-made trajectories ---------

DT = 0.01


def _northward(n: int, speed: float = 1.0) -> np.ndarray:
    """Setpoints moving north at ``speed`` m/s, one row per step."""
    return np.column_stack([speed * DT * np.arange(n), np.zeros(n), np.zeros(n)])


def _states_reading(positions: np.ndarray) -> np.ndarray:
    """States whose row k - 1 is the position step k read (the record's convention)."""
    states = np.zeros((len(positions), 12))
    states[:-1, 0:3] = positions[1:]
    states[-1, 0:3] = positions[-1]
    return states


def test_tracking_error_and_lag_of_a_vehicle_behind_and_beside_the_reference():
    sp = _northward(50)
    # 0.2 m behind (south) and 0.1 m east of the setpoint each step was given
    states = _states_reading(sp + np.array([-0.2, 0.1, 0.0]))
    err, lag = tracking_errors(states, sp, np.ones(50, bool), DT)
    np.testing.assert_allclose(err, np.hypot(0.2, 0.1), atol=1e-12)
    np.testing.assert_allclose(lag, 0.2, atol=1e-9)  # positive: behind
    # ahead is negative lag; the cross-track part is not lag
    states = _states_reading(sp + np.array([0.3, 0.0, -0.4]))
    err, lag = tracking_errors(states, sp, np.ones(50, bool), DT)
    np.testing.assert_allclose(err, 0.5, atol=1e-12)
    np.testing.assert_allclose(lag, -0.3, atol=1e-9)


def test_lag_is_measured_only_where_the_reference_moves_and_the_vehicle_flies():
    sp = np.vstack([_northward(20), np.tile(_northward(20)[-1], (20, 1))])  # then it stops
    states = _states_reading(sp - np.array([0.5, 0.0, 0.0]))
    flying = np.ones(40, bool)
    flying[:5] = False
    err, lag = tracking_errors(states, sp, flying, DT)
    assert err.size == 35  # rows 1..39 that fly
    # moving rows: the central difference is >= 0.1 m/s up to the stop (rows 5..19 fly)
    assert lag.size == 15
    np.testing.assert_allclose(lag, 0.5, atol=1e-9)


def test_settle_time_from_the_reference_arrival_until_the_vehicle_stays_within_tolerance():
    # a 1.0 m leg (rows 0..10), then the reference holds at its end for 40 steps
    leg = _northward(11, speed=10.0)
    sp = np.vstack([leg, np.tile(leg[-1], (40, 1))])
    end = leg[-1]
    # the vehicle is 0.3 m behind on arrival and closes 0.01 m per step
    read = sp.copy()
    for k in range(10, 51):
        read[k, 0] = end[0] - max(0.3 - 0.01 * (k - 10), 0.0)
    read[:10, 0] = sp[:10, 0] - 0.3
    states = _states_reading(read)
    (settle,) = settle_times(states, sp, [(0, 10)], DT, tol_m=0.1)
    assert settle == pytest.approx(20 * DT)  # 0.3 -> 0.1 m at 0.01 m per step
    # the reference leaves after 10 steps: the vehicle, still 0.2 m off, did not settle
    moving_on = sp.copy()
    moving_on[21:, 1] = 0.5 * DT * np.arange(1, 31)  # moves east from step 21
    assert settle_times(states, moving_on, [(0, 10)], DT, tol_m=0.1) == (None,)
    # legs shorter than min_length_m are no arrivals
    assert settle_times(states, sp, [(0, 10)], DT, min_length_m=2.0) == ()


def test_limit_shares_over_flying_steps_and_nan_for_what_is_not_reported():
    limits = np.array([[1.0, 0.0, np.nan], [0.0, 0.0, np.nan], [1.0, 1.0, np.nan], [1, 1, 1]])
    flying = np.array([True, True, True, False])
    tilt, accel, velocity = limit_shares(limits, flying)
    assert tilt == pytest.approx(2 / 3) and accel == pytest.approx(1 / 3)
    assert np.isnan(velocity)
    assert all(np.isnan(limit_shares(None, flying)))


def test_jerk_of_a_cubic_path_is_its_constant_third_derivative():
    t = DT * np.arange(60)
    jerk = 12.0  # m/s^3
    sp = np.column_stack([jerk * t**3 / 6.0, np.zeros(60), -1.0 - 0.0 * t])
    states = np.zeros((60, 12))
    states[:, 0:3] = sp
    states[:, 3] = jerk * t**2 / 2.0
    vehicle, reference = max_jerk(states, sp, np.ones(60, bool), DT)
    assert vehicle == pytest.approx(jerk, rel=1e-9)
    assert reference == pytest.approx(jerk, rel=1e-6)
    # on the ground (within AIRBORNE_M of home) the vehicle's jerk is not measured
    states[:, 2] = 0.0
    assert np.isnan(max_jerk(states, sp, np.ones(60, bool), DT)[0])
