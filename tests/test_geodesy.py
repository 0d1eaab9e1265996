"""uautopilot.geodesy: NED <-> geodetic around homes in every hemisphere, near the antimeridian
and near the poles; the home-altitude-surface convention; the float path against pymap3d."""

import numpy as np
import pymap3d
import pytest

from uautopilot.geodesy import geodetic_to_ned, local_to_geodetic, ned_to_geodetic, north_east
from uautopilot.mission.model import HomePosition

HOMES = {
    "zurich": HomePosition(47.397742, 8.545594, 488.0),
    "sydney": HomePosition(-33.86, 151.21, 58.0),
    "buenos_aires": HomePosition(-34.60, -58.38, 25.0),
    "anchorage": HomePosition(61.22, -149.90, 30.0),
    "fiji_antimeridian": HomePosition(-16.5, 179.9995, 5.0),
    "chukotka_antimeridian": HomePosition(65.0, -179.9999, 10.0),
    "equator_prime_meridian": HomePosition(0.0001, -0.0001, 0.0),
    "north_pole_150m": HomePosition(89.99865, 45.0, 0.0),
    "south_pole_station": HomePosition(-89.99, 139.27, 2835.0),
    "south_pole": HomePosition(-90.0, 0.0, 2835.0),
}


def _points(n, radius_m, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-radius_m, radius_m, (n, 3)) * (1.0, 1.0, 0.1)


@pytest.mark.parametrize("name", sorted(HOMES))
@pytest.mark.parametrize("radius_m", [2000.0, 40000.0])
def test_round_trips_below_a_millimetre(name, radius_m):
    home = HOMES[name]
    for ned in _points(60, radius_m, seed=len(name)):
        for inverse in (local_to_geodetic, ned_to_geodetic):
            lat, lon, alt = inverse(*ned, home)
            assert -90.0 <= lat <= 90.0 and -180.0 < lon <= 180.0
            back = geodetic_to_ned(lat, lon, alt, home)
            np.testing.assert_allclose(back, ned, rtol=0, atol=1e-3)
            assert alt == home.alt_amsl_m - ned[2]


@pytest.mark.parametrize("name", sorted(HOMES))
def test_the_two_inverses_give_the_same_point(name):
    home = HOMES[name]
    for ned in _points(40, 5000.0, seed=3):
        lat, lon, _ = local_to_geodetic(*ned, home)
        lat_m, lon_m, _ = ned_to_geodetic(*ned, home)
        assert abs(lat - lat_m) < 2e-9  # 0.1 mm: local_to_geodetic's tolerance
        assert abs((lon - lon_m + 180.0) % 360.0 - 180.0) < 2e-9 / max(
            np.cos(np.radians(lat)), 1e-3
        )


def test_across_the_antimeridian_the_longitude_wraps():
    home = HOMES["fiji_antimeridian"]  # 53 m west of 180 deg
    lat, lon, _ = local_to_geodetic(0.0, 500.0, 0.0, home)
    assert -180.0 < lon < -179.99
    assert (lat, lon) == pytest.approx(ned_to_geodetic(0.0, 500.0, 0.0, home)[:2], abs=1e-9)
    lat, lon, _ = local_to_geodetic(0.0, -500.0, 0.0, HOMES["chukotka_antimeridian"])
    assert 179.98 < lon <= 180.0


def test_north_and_east_lie_on_the_home_altitude_surface():
    """The point's altitude does not move it sideways, and down is the altitude difference
    (not the tangent-plane drop of pymap3d's own down)."""
    for home in HOMES.values():
        lat, lon, _ = ned_to_geodetic(3000.0, -2000.0, 0.0, home)
        low = geodetic_to_ned(lat, lon, home.alt_amsl_m, home)
        high = geodetic_to_ned(lat, lon, home.alt_amsl_m + 5000.0, home)
        assert low[:2] == high[:2]
        assert low[2] == 0.0 and high[2] == -5000.0
        n, e, d = pymap3d.geodetic2ned(
            lat, lon, home.alt_amsl_m, home.lat_deg, home.lon_deg, home.alt_amsl_m
        )
        assert (n, e) == pytest.approx(low[:2], abs=1e-9)
        assert d > 0.5  # the surface drops ~0.7 m below the tangent plane at 3.6 km


@pytest.mark.parametrize("name", ["zurich", "sydney", "anchorage", "fiji_antimeridian"])
def test_float_north_east_equals_pymap3d_within_a_nanometre(name):
    home = HOMES[name]
    rng = np.random.default_rng(7)
    for dlat, dlon in rng.uniform(-0.45, 0.45, (300, 2)):
        lat, lon = home.lat_deg + dlat, home.lon_deg + dlon
        n, e, _ = geodetic_to_ned(lat, lon, home.alt_amsl_m, home)
        n_f, e_f = north_east(lat, lon, home)
        assert abs(n_f - n) < 1e-9 and abs(e_f - e) < 1e-9
    assert north_east(home.lat_deg, home.lon_deg, home) == (0.0, 0.0)


def test_far_from_home_and_at_a_pole_the_fast_inverse_still_converts():
    """Where its Newton steps do not converge it is ned_to_geodetic (at a pole: always)."""
    for home, ned in [
        (HOMES["zurich"], (900e3, -700e3, 0.0)),
        (HOMES["zurich"], (-2000e3, 0.0, -100.0)),
        (HOMES["north_pole_150m"], (-3000.0, 4000.0, 0.0)),
        (HOMES["south_pole"], (1500.0, -800.0, 10.0)),
    ]:
        got = local_to_geodetic(*ned, home)
        np.testing.assert_allclose(geodetic_to_ned(*got, home), ned, rtol=0, atol=1e-3)
    assert local_to_geodetic(10.0, 20.0, 0.0, HOMES["south_pole"]) == ned_to_geodetic(
        10.0, 20.0, 0.0, HOMES["south_pole"]
    )


def test_home_is_the_origin():
    for home in HOMES.values():
        assert geodetic_to_ned(home.lat_deg, home.lon_deg, home.alt_amsl_m, home) == (0, 0, 0)
        lat, lon, alt = local_to_geodetic(0.0, 0.0, 0.0, home)
        assert abs(lat - home.lat_deg) < 1e-9 and alt == home.alt_amsl_m
        if abs(home.lat_deg) < 90.0:  # at a pole every longitude is home
            assert abs(lon - home.lon_deg) < 1e-9
