"""Three vehicles in one SITL, as PX4's multi-vehicle SITL: ``uautopilot sitl --vehicles 3``
(system ids 1..3, simulators on 4560..4562, vehicle i streaming to 14540 + i and all to
14550), and MAVSDK-Python 4 with one connection per vehicle (udpin 14540 + i), each uploading
its own mission and flying it to its end, all at once."""

from __future__ import annotations

import asyncio
import math
import sys
import time

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.telemetry import LandedState, TelemetryAsync

from tests.peers.test_mavsdk import _waypoint
from tests.support.sitl_processes import Processes

pytestmark = pytest.mark.slow
N = 3
ALT_M = 5.0


def _item(north_m: float, action=MissionItem.VehicleAction.NONE) -> MissionItem:
    return _waypoint(north_m, 0.0, ALT_M, action=action)


async def _fly(i: int, procs: Processes) -> tuple[float, float]:
    """Vehicle i: to 6 (i + 1) m north of home and back; (farthest north reached, final
    distance from home)."""
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{14540 + i}")
        system = await mavsdk.first_autopilot(timeout_s=30.0)
        assert system is not None, f"vehicle {i}: no autopilot\n{procs.output('sitl')[-2000:]}"
        tel, action, mission = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)
        deadline = time.monotonic() + 30.0
        while not (await tel.health()).is_armable:
            assert time.monotonic() < deadline, f"vehicle {i} never armable"
            await asyncio.sleep(0.1)
        north = 6.0 * (i + 1)
        await mission.set_return_to_launch_after_mission(True)
        await mission.upload_mission(
            MissionPlan([_item(0.0, MissionItem.VehicleAction.TAKEOFF), _item(north)])
        )
        farthest = -math.inf

        async def track():
            nonlocal farthest
            async for pv in tel.subscribe_position_velocity_ned():
                farthest = max(farthest, pv.position.north_m)

        tracker = asyncio.ensure_future(track())
        try:
            await action.arm()
            await mission.start_mission()
            deadline = time.monotonic() + 90.0
            while not (
                await mission.is_mission_finished()
                and not await tel.armed()
                and await tel.landed_state() == LandedState.ON_GROUND
            ):
                procs.check_running()
                assert time.monotonic() < deadline, f"vehicle {i} did not finish its mission"
                await asyncio.sleep(0.2)
        finally:
            tracker.cancel()
        pv = await tel.position_velocity_ned()
        return farthest, math.hypot(pv.position.north_m, pv.position.east_m)


def test_three_vehicles_fly_their_own_missions_at_once(tmp_path):
    with Processes(tmp_path) as procs:
        procs.start(
            "sitl",
            [sys.executable, "-m", "uautopilot", "sitl", "--vehicles=3", "--speed-factor=3"],
        )

        async def all_three():
            return await asyncio.wait_for(
                asyncio.gather(*(_fly(i, procs) for i in range(N))), 180.0
            )

        results = asyncio.run(all_three())
        procs.check_running()
    for i, (farthest, home_distance) in enumerate(results):
        assert farthest == pytest.approx(6.0 * (i + 1), abs=0.7), (i, farthest)
        assert home_distance < 1.0, (i, home_distance)
