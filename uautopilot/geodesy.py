"""Geodetic (WGS-84 latitude, longitude, altitude AMSL) <-> local NED around a home position.

The convention (the missions', the simulators' and the ground-station messages' alike):

- North and east are pymap3d's ``geodetic2ned`` of the point taken ON THE HOME-ALTITUDE
  SURFACE: the point's latitude and longitude at home's altitude, its WGS-84 ECEF offset from
  home rotated into home's tangent plane (ENU, swapped to NED). Heights do not move a point
  sideways.
- Down is the altitude difference, down = -(alt - home alt), not the tangent-plane drop: an
  altitude is what the vehicle holds, and the drop of the Earth's surface below the tangent
  plane (8 cm at 1 km, 7.8 m at 10 km) is not a height change it should follow. The ground is
  flat at home's altitude (no terrain model).
- Altitudes are AMSL and used as heights above the ellipsoid (no geoid model): only their
  differences to home enter, and those are the same either way.

``home`` is any object with ``lat_deg``, ``lon_deg`` and ``alt_amsl_m`` (a
``uautopilot.mission.model.HomePosition``, which checks the ranges); it must be hashable
(home's ECEF position and frame are cached per home).

Functions:

- ``geodetic_to_ned``: pymap3d (numpy inside), exact to its rounding.
- ``ned_to_geodetic``: its inverse with pymap3d's ``ned2geodetic`` (three rounds for the
  tangent-plane drop; the round trip is exact to ~1e-8 m), any distance.
- ``local_to_geodetic``: the same inverse for every simulator step and telemetry message, by
  Newton steps (to 0.1 mm; one or two evaluations within tens of km) on pymap3d's own
  formulas evaluated with ``math`` on floats (``north_east``), which agree with pymap3d's numpy
  evaluation to 1e-9 m (bit for bit in ~99 % of points) at a tenth of its cost: ~100x cheaper
  a call than ``ned_to_geodetic``, which it falls back to where its steps do not converge (far
  from home: hundreds of km at mid latitudes, a few km near a pole).

Longitudes come back in (-180, 180] (``uautopilot.frames.wrap_angle`` in degrees), also when
the point is across the antimeridian from home.
"""

from __future__ import annotations

import functools
import math

import pymap3d

from uautopilot.frames import wrap_angle

__all__ = [
    "WGS84_A_M",
    "WGS84_B_M",
    "geodetic_to_ned",
    "local_to_geodetic",
    "ned_to_geodetic",
    "north_east",
]

#: WGS-84 semi-major and semi-minor axes, m, as pymap3d's Ellipsoid.from_name("wgs84")
WGS84_A_M = 6378137.0
WGS84_B_M = 6356752.31424518
_WGS84 = pymap3d.Ellipsoid.from_name("wgs84")  # pymap3d's default, built once (~3 us a call)


# --- pymap3d (numpy) -------------------------------------------------------------------------


@functools.lru_cache(maxsize=16)
def _home_ecef(home) -> tuple[float, float, float]:
    return pymap3d.geodetic2ecef(home.lat_deg, home.lon_deg, home.alt_amsl_m, _WGS84)


def _enu_on_home_surface(lat_deg: float, lon_deg: float, home):
    """pymap3d.geodetic2enu of (lat, lon, home alt) from home: the same calls, with home's
    ECEF position computed once."""
    x, y, z = pymap3d.geodetic2ecef(lat_deg, lon_deg, home.alt_amsl_m, _WGS84)
    x0, y0, z0 = _home_ecef(home)
    return pymap3d.uvw2enu(x - x0, y - y0, z - z0, home.lat_deg, home.lon_deg)


def geodetic_to_ned(
    lat_deg: float, lon_deg: float, alt_amsl_m: float, home
) -> tuple[float, float, float]:
    """(north, east, down) in metres of a WGS-84 point relative to home (module docstring:
    north and east on the home-altitude surface, down = -(alt - home alt))."""
    e, n, _ = _enu_on_home_surface(lat_deg, lon_deg, home)
    return float(n), float(e), -(alt_amsl_m - home.alt_amsl_m)


def ned_to_geodetic(
    north_m: float, east_m: float, down_m: float, home
) -> tuple[float, float, float]:
    """Inverse of ``geodetic_to_ned``: (lat_deg, lon_deg, alt_amsl_m)."""
    # Find the point on the home-altitude surface whose tangent-plane north/east are given:
    # ned2geodetic needs the tangent-plane drop at that point, which depends (weakly) on the
    # point itself, so iterate: three rounds reach 1e-12 m within tens of km; farther out it
    # goes on until the drop settles to 1 um
    drop = 0.0
    lat = lon = 0.0
    for rounds in range(1, 21):
        lat, lon, _h = pymap3d.ned2geodetic(
            north_m, east_m, drop, home.lat_deg, home.lon_deg, home.alt_amsl_m, _WGS84
        )
        _, _, up = _enu_on_home_surface(float(lat), float(lon), home)
        settled = abs(-up - drop) < 1e-6
        drop = float(-up)
        if rounds >= 3 and settled:
            break
    return float(lat), float(lon), home.alt_amsl_m - down_m


# --- the same formulas on floats -------------------------------------------------------------


def _ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """pymap3d.geodetic2ecef (WGS-84), the same formula evaluated with math."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    cos_lat, sin_lat = math.cos(lat), math.sin(lat)
    n = WGS84_A_M**2 / math.hypot(WGS84_A_M * cos_lat, WGS84_B_M * sin_lat)
    return (
        (n + alt_m) * cos_lat * math.cos(lon),
        (n + alt_m) * cos_lat * math.sin(lon),
        (n * (WGS84_B_M / WGS84_A_M) ** 2 + alt_m) * sin_lat,
    )


@functools.lru_cache(maxsize=16)
def _home_frame(home) -> tuple[float, ...]:
    """Home's ECEF position and the sines and cosines of its latitude and longitude."""
    lat0, lon0 = math.radians(home.lat_deg), math.radians(home.lon_deg)
    x0, y0, z0 = _ecef(home.lat_deg, home.lon_deg, home.alt_amsl_m)
    return x0, y0, z0, math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)


def north_east(lat_deg: float, lon_deg: float, home) -> tuple[float, float]:
    """North and east of ``geodetic_to_ned`` by pymap3d's formulas on floats (within 1e-9 m
    of it): the fast scalar path."""
    x0, y0, z0, sin_lat0, cos_lat0, sin_lon0, cos_lon0 = _home_frame(home)
    x, y, z = _ecef(lat_deg, lon_deg, home.alt_amsl_m)
    u, v, w = x - x0, y - y0, z - z0
    t = cos_lon0 * u + sin_lon0 * v  # pymap3d.uvw2enu
    return -sin_lat0 * t + cos_lat0 * w, -sin_lon0 * u + cos_lon0 * v


_JACOBIAN_STEP_DEG = 1e-4  # ~10 m


@functools.lru_cache(maxsize=16)
def _inverse_jacobian(home) -> tuple[float, float, float, float]:
    """d(lat, lon)/d(north, east) at home (deg/m), by central differences of geodetic_to_ned
    (one-sided in latitude within 1e-4 deg of a pole)."""
    h = _JACOBIAN_STEP_DEG
    lat0, lon0, alt0 = home.lat_deg, home.lon_deg, home.alt_amsl_m
    lat_hi, lat_lo, span = lat0 + h, lat0 - h, 2 * h
    if lat_hi > 90.0 or lat_lo < -90.0:
        lat_hi, lat_lo = min(lat_hi, 90.0), max(lat_lo, -90.0)
        span = lat_hi - lat_lo
    n1, e1, _ = geodetic_to_ned(lat_hi, lon0, alt0, home)
    n0, e0, _ = geodetic_to_ned(lat_lo, lon0, alt0, home)
    n3, e3, _ = geodetic_to_ned(lat0, lon0 + h, alt0, home)
    n2, e2, _ = geodetic_to_ned(lat0, lon0 - h, alt0, home)
    a, b = (n1 - n0) / span, (n3 - n2) / (2 * h)  # dn/dlat, dn/dlon
    c, d = (e1 - e0) / span, (e3 - e2) / (2 * h)  # de/dlat, de/dlon
    det = a * d - b * c
    if not abs(det) > 0.0:
        return None  # home at a pole: no steps from there (local_to_geodetic)
    return d / det, -b / det, -c / det, a / det


def local_to_geodetic(
    north_m: float, east_m: float, down_m: float, home
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_amsl_m) of a local NED point: the inverse of
    ``geodetic_to_ned`` (the same point as ``ned_to_geodetic``), solved by Newton steps on
    ``north_east`` to 0.1 mm (one or two evaluations within tens of km). Where the steps do not
    converge (far from home; within a few km of a pole) it is ``ned_to_geodetic``."""
    jacobian = _inverse_jacobian(home)
    if jacobian is None:
        return ned_to_geodetic(north_m, east_m, down_m, home)
    j00, j01, j10, j11 = jacobian
    lat, lon = home.lat_deg, home.lon_deg
    rn, re = north_m, east_m
    for _ in range(8):
        lat += j00 * rn + j01 * re
        lon += j10 * rn + j11 * re
        n, e = north_east(lat, lon, home)
        rn, re = north_m - n, east_m - e
        if abs(rn) < 1e-4 and abs(re) < 1e-4:
            break
    else:
        return ned_to_geodetic(north_m, east_m, down_m, home)
    if not -180.0 < lon <= 180.0:
        lon = wrap_angle(lon, 360.0)
    return lat, lon, home.alt_amsl_m - down_m
