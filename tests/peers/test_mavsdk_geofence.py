"""MAVSDK's Geofence plugin against our vehicle (SITL, as tests/peers/test_mavsdk.py): the
fence goes up as mission type 1, a mission with a waypoint outside it is then DENIED, an
offboard position target outside it is ignored (the vehicle stays where it was), and flying
at it with a velocity ends in the predicted breach and GF_ACTION's default, HOLD, inside."""

from __future__ import annotations

import asyncio
import math

import pytest
from mavsdk.asyncio.plugins.geofence import (
    Circle,
    FenceType,
    GeofenceAsync,
    GeofenceData,
    Point,
    Polygon,
)
from mavsdk.asyncio.plugins.mission import MissionError, MissionPlan, MissionResult
from mavsdk.asyncio.plugins.offboard import PositionNedYaw, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode

from tests.peers.test_mavsdk import SPEED, TEST_S, _waypoint
from tests.support.common import HOME
from tests.support.mavsdk_sitl import connected, is_, sitl_processes
from uautopilot.mission.model import ned_to_geodetic

HALF_M = 30.0  # the inclusion square: 60 m a side around home


def _point(north_m: float, east_m: float) -> Point:
    lat, lon, _ = ned_to_geodetic(north_m, east_m, 0.0, HOME)
    return Point(lat, lon)


@pytest.mark.slow
def test_mavsdk_uploads_a_fence_and_the_vehicle_keeps_to_it(tmp_path):
    async def body(sitl):
        async with connected(sitl) as v:
            tel, off = v.telemetry, v.offboard
            fence = GeofenceAsync(v.system)
            square = Polygon(
                [_point(n * HALF_M, e * HALF_M) for n, e in ((-1, -1), (1, -1), (1, 1), (-1, 1))],
                FenceType.INCLUSION,
            )
            hole = Circle(_point(0.0, -20.0), 5.0, FenceType.EXCLUSION)
            await fence.upload_geofence(GeofenceData([square], [hole]))
            await v.wait_for("the fence accepted", _said(v, "Fence accepted: 2 shapes"), 5.0)

            far = [_waypoint(0, 0, 5.0), _waypoint(50.0, 0.0, 5.0)]
            with pytest.raises(MissionError) as err:
                await v.mission.upload_mission(MissionPlan(far))
            assert err.value.result == MissionResult.DENIED
            await v.wait_for("the reason", _said(v, "is outside the geofence"), 5.0)

            await v.param.set_param_float("MIS_TAKEOFF_ALT", 5.0)
            await v.action.arm()
            await v.wait_for("armed", tel.armed, 5.0)
            await v.action.takeoff()

            async def up() -> bool:
                return abs((await v.ned())[0][2] + 5.0) < 0.3

            await v.wait_for("5 m above home", up, 30.0)
            await off.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))
            await off.start()
            await v.wait_for("OFFBOARD", lambda: is_(tel.flight_mode(), FlightMode.OFFBOARD), 5.0)
            await off.set_position_ned(PositionNedYaw(60.0, 0.0, -5.0, 0.0))  # outside
            await v.wait_for("the refusal", _said(v, "outside the geofence"), 5.0)
            await v.sim_sleep(3.0)
            (n, e, _), _ = await v.ned()
            assert math.hypot(n, e) < 0.5, (n, e)  # the target was ignored
            await off.stop()
            await v.wait_for("HOLD", lambda: is_(tel.flight_mode(), FlightMode.HOLD), 5.0)

            await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
            await off.start()
            await off.set_velocity_ned(VelocityNedYaw(4.0, 0.0, 0.0, 0.0))  # at the fence
            await v.wait_for("the breach", _said(v, "geofence breach predicted"), 30.0)
            await v.wait_for("HOLD", lambda: is_(tel.flight_mode(), FlightMode.HOLD), 5.0)
            await v.sim_sleep(3.0)
            (n, e, _), vel = await v.ned()
            assert n < HALF_M + 0.5 and n > HALF_M - 8.0, n  # stopped at the line
            assert math.hypot(*vel) < 0.2
            assert any("geofence: HOLD" in t for t in v.texts), v.texts

    with sitl_processes(tmp_path, HOME, SPEED) as sitl:
        asyncio.run(asyncio.wait_for(body(sitl), TEST_S))


def _said(v, words: str):
    async def check() -> bool:
        return any(words in t for t in v.texts)

    return check
