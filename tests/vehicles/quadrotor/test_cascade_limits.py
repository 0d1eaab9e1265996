"""Outcome tests of the cascade's limit handling (in-process flights, the bench's scenarios).

bench/bench_cascade_limits.py flies them and prints the figures; these assert the outcomes:
tracking a 5 m/s circle (r = 5 m) in 5 m/s wind with gusts, where the tilt limit binds at
times, and recovering from 45 deg roll 1 m off a hold point without the integrator winding up.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from bench.bench_cascade_limits import (
    DT,
    SUBSTEPS,
    circle_reference,
    fly_box,
    fly_circle,
    fly_recovery,
)
from sim.quadrotor import QuadrotorSim
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade


def test_windy_fast_circle_is_tracked_within_6_5_cm_rms():
    # before: 0.73 m RMS, 2.1 m max, an 8 m/s^2 acceleration limit bound in 56 % of the steps;
    # now 0.044 m RMS, 0.091 m max
    result = fly_circle()
    assert result["rms"] < 0.065
    assert result["max"] < 0.15
    assert 0.0 < result["tilt"] < 0.15  # the 45 deg tilt limit does bind, and tracking holds


@pytest.mark.parametrize("offset_down_m", [-1.0, 1.0])
def test_45_deg_recovery_settles_within_2_cm_in_under_1_7_s(offset_down_m):
    # before: 2.96 s (above) and 3.10 s (below), the integral wound up on the 1 m error
    result = fly_recovery(offset_down_m)
    assert result["time"] < 1.7


@pytest.mark.parametrize(
    "name", ["integral_limit_m_s", "integral_error_band_m", "integral_velocity_band_m_s"]
)
def test_negative_anti_windup_band_is_refused_by_name(name):
    with pytest.raises(InvalidInputError, match=name):
        CascadeGains(**{name: -0.1})


def test_default_tilt_limit_is_px4s():
    assert CascadeGains().tilt_max_rad == pytest.approx(math.radians(45.0))  # MPC_TILTMAX_AIR


def _still_air_circle_rms(with_jerk: bool) -> float:
    plant = QuadrotorSim(substeps=SUBSTEPS)
    ctl = QuadrotorCascade()
    x = np.zeros(12)
    start = circle_reference(0.0, 5.0, 5.0, 10.0)
    x[0:3], x[3:6] = start.position_ned, start.velocity_ned
    errors = []
    for k in range(round(6.0 / DT)):
        sp = circle_reference(k * DT, 5.0, 5.0, 10.0)
        x = plant.step(x, ctl.step(x, sp if with_jerk else replace(sp, jerk_ned=None), DT), DT)
        if k * DT >= 2.0:
            ref = circle_reference((k + 1) * DT, 5.0, 5.0, 10.0).position_ned
            errors.append(float(np.linalg.norm(x[0:3] - ref)))
    return float(np.sqrt(np.mean(np.square(errors))))


def test_jerk_feed_forward_turns_the_attitude_with_the_reference():
    # the attitude-rate feed-forward from the jerk (differential flatness): without it the
    # attitude lags the turning thrust direction (0.036 m RMS at 5 m/s on r = 5 m, 0.0028 m
    # with it, measured)
    with_jerk, without = _still_air_circle_rms(True), _still_air_circle_rms(False)
    assert with_jerk < 0.005 and without > 5.0 * with_jerk


def test_box_at_2_m_s_flies_with_far_less_tilt_than_the_unsmoothed_reference():
    # before the jerk-limited reference: 31.8 deg (3 m/s^2 acceleration steps); now 19.2 deg
    result = fly_box()
    assert result["done"] == "8/8"
    assert result["tilt"] < 22.0
