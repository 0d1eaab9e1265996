"""The geofence's geometry against hand-computable cases (uautopilot.mission.geofence): squares
and circles around homes in Zurich, in the southern hemisphere and across the antimeridian;
PX4's inclusion / exclusion rule, the distance limits, breach once per violation, prediction."""

from __future__ import annotations

import math

import pytest

from uautopilot.geodesy import geodetic_to_ned, local_to_geodetic
from uautopilot.mission.geofence import (
    FenceCmd,
    FenceItem,
    GeofenceMonitor,
    LocalFence,
    check_polygon,
    fence_from_items,
    fence_to_items,
    inside_polygon,
)
from uautopilot.mission.model import FenceCircle, FencePolygon, GeoFence, HomePosition, MissionError

ZURICH = HomePosition(47.397742, 8.545594, 488.0)
CANBERRA = HomePosition(-35.2809, 149.13, 580.0)
TAVEUNI = HomePosition(-16.8, 179.999, 10.0)  # the antimeridian 106 m to the east

HOMES = [ZURICH, CANBERRA, TAVEUNI]


def square(home, half_m, inclusion=True):
    """A square of side 2 * half_m centred on home, its corners placed in home's local frame."""
    corners = [(-half_m, -half_m), (half_m, -half_m), (half_m, half_m), (-half_m, half_m)]
    verts = []
    for n, e in corners:
        lat, lon, _ = local_to_geodetic(n, e, 0.0, home)
        verts.append((lat, lon))
    return FencePolygon(tuple(verts), inclusion)


def test_the_even_odd_rule_on_a_unit_square_and_a_concave_l():
    unit = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    assert inside_polygon(0.5, 0.5, unit)
    assert not inside_polygon(1.5, 0.5, unit) and not inside_polygon(0.5, -0.1, unit)
    ell = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)]
    assert inside_polygon(0.5, 1.5, ell) and inside_polygon(1.5, 0.5, ell)
    assert not inside_polygon(1.5, 1.5, ell)  # the notch


@pytest.mark.parametrize("home", HOMES, ids=["zurich", "canberra", "antimeridian"])
def test_a_200_m_square_holds_what_is_within_100_m_of_home(home):
    fence = LocalFence(GeoFence(polygons=(square(home, 100.0),)), home)
    assert fence.contains((0.0, 0.0, -10.0))
    assert fence.contains((99.0, 99.0, 0.0)) and fence.contains((-99.0, 99.0, 0.0))
    assert not fence.contains((101.0, 0.0, 0.0)) and not fence.contains((0.0, -101.0, 0.0))
    assert fence.violation(0.0, 150.0, 0.0) == "outside inclusion polygon 1"


def test_across_the_antimeridian_the_square_spans_both_sides():
    poly = square(TAVEUNI, 300.0)
    lons = [lon for _, lon in poly.vertices]
    assert min(lons) < -179.99 and max(lons) > 179.99  # the vertices straddle +-180
    fence = LocalFence(GeoFence(polygons=(poly,)), TAVEUNI)
    east_of_line = geodetic_to_ned(-16.8, -179.999, 10.0, TAVEUNI)  # 213 m east
    assert 200 < east_of_line[1] < 220 and fence.contains(east_of_line)


@pytest.mark.parametrize("home", HOMES, ids=["zurich", "canberra", "antimeridian"])
def test_a_circle_is_its_radius_and_an_exclusion_inside_an_inclusion_makes_a_ring(home):
    lat, lon = home.lat_deg, home.lon_deg
    ring = GeoFence(circles=(FenceCircle(lat, lon, 100.0), FenceCircle(lat, lon, 20.0, False)))
    fence = LocalFence(ring, home)
    assert fence.contains((0.0, 50.0, 0.0)) and fence.contains((-70.0, 70.0, 0.0))  # 99 m
    assert not fence.contains((-71.0, 71.0, 0.0))  # 100.4 m
    assert fence.violation(10.0, 10.0, 0.0) == "inside exclusion circle 2 (20 m)"


def test_inclusions_are_a_union_and_exclusions_win():
    home = ZURICH
    north, _, _ = local_to_geodetic(300.0, 0.0, 0.0, home)
    two = GeoFence(
        circles=(
            FenceCircle(home.lat_deg, home.lon_deg, 100.0),
            FenceCircle(north, home.lon_deg, 100.0),
        ),
        polygons=(square(home, 30.0, inclusion=False),),
    )
    fence = LocalFence(two, home)
    assert fence.contains((300.0, 0.0, 0.0)) and fence.contains((50.0, 0.0, 0.0))
    assert not fence.contains((150.0, 0.0, 0.0))  # between the two circles
    assert fence.violation(0.0, 0.0, 0.0) == "inside exclusion polygon 1"


def test_the_distance_limits_are_part_of_the_fence_and_zero_is_off():
    fence = LocalFence(GeoFence(), ZURICH, max_hor_dist_m=100.0, max_ver_dist_m=50.0)
    assert fence.contains((60.0, 79.0, -49.0))  # 98.8 m away, 49 m up
    assert "over GF_MAX_HOR_DIST 100 m" in fence.violation(60.0, 81.0, 0.0)
    assert "over GF_MAX_VER_DIST 50 m" in fence.violation(0.0, 0.0, -51.0)
    assert not LocalFence(GeoFence(), ZURICH).active


def test_bad_polygons_are_refused_with_what_to_do():
    home = ZURICH
    good = square(home, 50.0)
    a, b, c, d = good.vertices
    with pytest.raises(MissionError, match="edges 1-2 and 3-4 cross"):
        check_polygon(FencePolygon((a, c, b, d)))
    with pytest.raises(MissionError, match="are the same point"):
        check_polygon(FencePolygon((a, a, b, c)))
    with pytest.raises(MissionError, match="no area"):
        mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
        check_polygon(FencePolygon((a, mid, b)))
    with pytest.raises(MissionError, match="3 or more vertices"):
        FencePolygon((a, b))
    check_polygon(good)  # a square is fine


def test_fence_items_round_trip_and_vertex_counts_are_checked():
    fence = GeoFence(
        polygons=(square(ZURICH, 100.0), square(ZURICH, 20.0, inclusion=False)),
        circles=(FenceCircle(ZURICH.lat_deg, ZURICH.lon_deg, 300.0),),
    )
    items = fence_to_items(fence)
    assert [it.command for it in items] == [5001] * 4 + [5002] * 4 + [5003]
    assert [it.param1 for it in items[:8]] == [4.0] * 8 and items[8].param1 == 300.0
    assert fence_from_items(items) == fence
    v = items[0]
    short = [FenceItem(k, v.command, 5.0, v.lat_deg, v.lon_deg + k * 1e-3) for k in range(4)]
    with pytest.raises(MissionError, match=r"has 5 vertices .* the fence ends after 4") as err:
        fence_from_items(short)
    assert err.value.seq == 0
    mixed = [*items[:3], FenceItem(3, FenceCmd.POLYGON_VERTEX_EXCLUSION, 4.0, 47.4, 8.55)]
    with pytest.raises(MissionError, match="repeats its kind and count") as err:
        fence_from_items(mixed)
    assert err.value.seq == 3


def test_a_breach_is_reported_once_per_violation_and_only_in_the_air():
    fence = LocalFence(GeoFence(polygons=(square(ZURICH, 100.0),)), ZURICH)
    monitor = GeofenceMonitor(fence)
    still = (0.0, 0.0, 0.0)
    assert monitor.step((150.0, 0.0, -5.0), still, airborne=False) is None  # on the ground
    assert monitor.step((50.0, 0.0, -5.0), still, airborne=True) is None
    breach = monitor.step((101.0, 0.0, -5.0), still, airborne=True)
    assert breach is not None and breach.reason == "outside inclusion polygon 1"
    assert not breach.predicted and monitor.breached
    assert monitor.step((120.0, 0.0, -5.0), still, airborne=True) is None  # still out: once
    assert monitor.step((90.0, 0.0, -5.0), still, airborne=True) is None and not monitor.breached
    assert monitor.step((101.0, 0.0, -5.0), still, airborne=True) is not None  # again


def test_prediction_acts_at_the_braking_distance_before_the_line():
    fence = LocalFence(GeoFence(polygons=(square(ZURICH, 100.0),)), ZURICH)
    # 10 m/s north braking at 2.5 m/s^2 stops 20 m on: from 81 m, the point checked is 101 m
    monitor = GeofenceMonitor(fence, predict=True, brake_accel_m_s2=2.5)
    assert monitor.step((79.0, 0.0, -5.0), (10.0, 0.0, 0.0), True) is None
    breach = monitor.step((81.0, 0.0, -5.0), (10.0, 0.0, 0.0), True)
    assert breach is not None and breach.predicted
    plain = GeofenceMonitor(fence)
    assert plain.step((81.0, 0.0, -5.0), (10.0, 0.0, 0.0), True) is None
    assert math.isclose(10.0**2 / (2 * 2.5), 20.0)
