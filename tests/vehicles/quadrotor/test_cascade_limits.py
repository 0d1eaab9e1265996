"""Outcome tests of the cascade's limit handling (in-process flights, the bench's scenarios).

bench/bench_cascade_limits.py flies them and prints the figures; these assert the outcomes:
tracking a 5 m/s circle (r = 5 m) in 5 m/s wind with gusts, where the tilt limit binds at
times, and recovering from 45 deg roll 1 m off a hold point without the integrator winding up.
"""

from __future__ import annotations

import math

import pytest

from bench.bench_cascade_limits import fly_circle, fly_recovery
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.cascade import CascadeGains


def test_windy_fast_circle_is_tracked_within_7_cm_rms():
    # before: 0.73 m RMS, 2.1 m max, an 8 m/s^2 acceleration limit bound in 56 % of the steps
    result = fly_circle()
    assert result["rms"] < 0.07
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
