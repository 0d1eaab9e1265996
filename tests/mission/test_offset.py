"""One mission for several vehicles: moved with each vehicle's home, the same local path."""

import math

import pytest

from uautopilot.errors import InvalidInputError
from uautopilot.geodesy import geodetic_to_ned
from uautopilot.mission.model import (
    FenceCircle,
    FencePolygon,
    GeoFence,
    HomePosition,
    Mission,
    MissionItem,
    RallyPoint,
    to_local,
)
from uautopilot.mission.offset import VEHICLE_SPACING_M, fleet_missions, offset_mission

#: homes in every hemisphere, beside the antimeridian and far south
HOMES = [
    (47.397742, 8.545594, 488.0),
    (-33.8688, 151.2093, 20.0),
    (64.1466, -21.9426, 30.0),
    (-54.8019, -68.3030, 10.0),
    (0.00001, 179.99999, 5.0),
]


def _lon(lon: float) -> float:
    return (lon + 180.0) % 360.0 - 180.0  # across the antimeridian


def _mission(lat0, lon0, alt0) -> Mission:
    home = HomePosition(lat0, lon0, alt0)
    d = 1e-4  # ~11 m
    items = (
        MissionItem(seq=1, frame=3, command=22, z=5.0, x=lat0, y=lon0, param4=math.nan),
        MissionItem(seq=2, frame=3, command=16, z=8.0, x=lat0 + d, y=lon0),
        MissionItem(seq=3, frame=0, command=16, z=alt0 + 6.0, x=lat0 + d, y=_lon(lon0 - d)),
        MissionItem(seq=4, frame=3, command=20),
    )
    fence = GeoFence(
        polygons=(
            FencePolygon(
                (
                    (lat0 - d, _lon(lon0 - 2 * d)),
                    (lat0 + 2 * d, _lon(lon0 - 2 * d)),
                    (lat0, _lon(lon0 + d)),
                )
            ),
        ),
        circles=(FenceCircle(lat0, lon0, 60.0),),
    )
    rally = (RallyPoint(lat0 - d, _lon(lon0 + d), 10.0),)
    return Mission(home=home, items=items, fence=fence, rally_points=rally)


@pytest.mark.parametrize(("lat0", "lon0", "alt0"), HOMES)
def test_the_moved_mission_is_the_same_path_from_the_moved_home(lat0, lon0, alt0):
    m = _mission(lat0, lon0, alt0)
    moved = offset_mission(m, 6.0, 4.0)  # east: across the antimeridian from 179.99999
    n, e, d = geodetic_to_ned(moved.home.lat_deg, moved.home.lon_deg, moved.home.alt_amsl_m, m.home)
    assert (n, e, d) == pytest.approx((6.0, 4.0, 0.0), abs=1e-6)
    before, after = to_local(m).items, to_local(moved).items
    for a, b in zip(before, after, strict=True):
        assert (a.command, a.item.frame, a.down_m) == (b.command, b.item.frame, b.down_m)
        if a.north_m is None:
            assert b.north_m is None
        else:
            assert (b.north_m, b.east_m) == pytest.approx((a.north_m, a.east_m), abs=1e-6)

    def local(lat, lon, home):
        return geodetic_to_ned(lat, lon, home.alt_amsl_m, home)[:2]

    for p, q in zip(m.fence.polygons[0].vertices, moved.fence.polygons[0].vertices, strict=True):
        assert local(*q, moved.home) == pytest.approx(local(*p, m.home), abs=1e-6)
    c, c2 = m.fence.circles[0], moved.fence.circles[0]
    assert local(c2.lat_deg, c2.lon_deg, moved.home) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert c2.radius_m == c.radius_m
    r, r2 = m.rally_points[0], moved.rally_points[0]
    assert local(r2.lat_deg, r2.lon_deg, moved.home) == pytest.approx(
        local(r.lat_deg, r.lon_deg, m.home), abs=1e-6
    )
    assert r2.alt_m == r.alt_m


def test_one_mission_for_n_vehicles_is_spaced_as_px4_spawns_them():
    m = _mission(*HOMES[0])
    fleet = fleet_missions([m], 3)
    assert fleet[0] is m
    for i, f in enumerate(fleet):
        n, e, _ = geodetic_to_ned(f.home.lat_deg, f.home.lon_deg, f.home.alt_amsl_m, m.home)
        assert (n, e) == pytest.approx((i * VEHICLE_SPACING_M, 0.0), abs=1e-6)
    assert fleet_missions([m, m], 2) == [m, m]


def test_bad_offsets_and_counts_are_named():
    m = _mission(*HOMES[0])
    with pytest.raises(InvalidInputError, match="north_m"):
        offset_mission(m, math.nan, 0.0)
    with pytest.raises(InvalidInputError, match="2 missions for 3 vehicles"):
        fleet_missions([m, m], 3)
    with pytest.raises(InvalidInputError, match="vehicles"):
        fleet_missions([m], 0)
