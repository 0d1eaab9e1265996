"""The summary's tracking, lag, limit and settle fields on real flights: a controller that
cannot follow its reference (a 10 deg tilt limit on an 8 m/s leg) shows it in every field that
should, while the cross-track error, blind to lag, hardly moves."""

import math

import pytest

from sim.flight import FlightConfig, fly_mission
from tests.support.common import HOME
from uautopilot.geodesy import ned_to_geodetic
from uautopilot.mission.model import MavCmd, MavFrame, Mission, MissionItem
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

NAN = math.nan
REL = MavFrame.GLOBAL_RELATIVE_ALT


def _fast_leg() -> Mission:
    """Take off to 5 m, 40 m north at 8 m/s, land there."""
    lat, lon, _ = ned_to_geodetic(40.0, 0.0, 0.0, HOME)
    return Mission(
        HOME,
        (
            MissionItem(1, REL, MavCmd.NAV_TAKEOFF, param4=NAN, x=NAN, y=NAN, z=5.0),
            MissionItem(2, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1, param2=8.0),
            MissionItem(3, REL, MavCmd.NAV_WAYPOINT, param4=NAN, x=lat, y=lon, z=5.0),
            MissionItem(4, REL, MavCmd.NAV_LAND, param4=NAN, x=NAN, y=NAN, z=0.0),
        ),
    )


def _fly(tilt_deg: float):
    gains = CascadeGains(tilt_max_rad=math.radians(tilt_deg))
    controller = QuadrotorCascade(THESIS_QUADROTOR, gains)
    return fly_mission(_fast_leg(), FlightConfig(), controller=controller).summary


@pytest.fixture(scope="module")
def nominal():
    return _fly(40.0)


@pytest.fixture(scope="module")
def tilt_limited():
    return _fly(10.0)


def test_a_tilt_limited_flight_shows_the_tilt_share_and_the_lag(nominal, tilt_limited):
    assert nominal.completed and tilt_limited.completed
    # 8 m/s reached at 3 m/s^2 needs ~17 deg of tilt: a 10 deg limit binds, 40 deg does not
    assert nominal.tilt_limit_share == 0.0
    assert tilt_limited.tilt_limit_share > 0.3
    # the limit bounds the thrust demand's tilt; the attitude follows it within ~1 deg
    assert tilt_limited.max_tilt_deg < 11.0 < nominal.max_tilt_deg
    # it falls behind its reference: the lag says so, and the settle time at the waypoint
    assert abs(nominal.along_track_lag_mean_m) < 0.01 and nominal.along_track_lag_max_m < 0.1
    assert tilt_limited.along_track_lag_mean_m > 0.3
    assert tilt_limited.along_track_lag_max_m > 1.0
    assert nominal.settle_times_s == (0.0,)
    assert tilt_limited.settle_times_s == (None,) and tilt_limited.arrivals_unsettled == 1


def test_the_3d_error_is_at_least_the_cross_track_error_which_misses_the_lag(
    nominal, tilt_limited, box_20m_flight
):
    for s in (nominal, tilt_limited, box_20m_flight.summary):
        # step by step on a leg the 3-D error is at least the distance to the leg's line (the
        # setpoint is on it); the RMS are not comparable: cross-track counts cruising steps only
        assert s.tracking_max_m >= s.cross_track_max_m
        assert s.tracking_rms_m <= s.tracking_p95_m * 2 and s.tracking_p95_m <= s.tracking_max_m
    # on the line, but more than a metre behind: cross-track calls it the better flight
    assert tilt_limited.cross_track_rms_m < nominal.cross_track_rms_m
    assert tilt_limited.tracking_rms_m > 10 * nominal.tracking_rms_m


def test_the_box_reports_its_limits_and_arrivals(box_20m_flight):
    s = box_20m_flight.summary
    assert s.saturation_share == 0.0 and s.tilt_limit_share == 0.0
    assert s.accel_limit_share == 0.0
    # the carrot cruises at 2 m/s (and climbs at its limit) most of the flight
    assert 0.5 < s.velocity_limit_share < 1.0
    assert len(s.settle_times_s) == 4 and s.settle_tolerance_m == 0.1  # four 20 m legs
    assert s.tracking_max_m < 0.2
    assert s.max_jerk_m_s3 > 0.0 and s.max_reference_jerk_m_s3 > 0.0
