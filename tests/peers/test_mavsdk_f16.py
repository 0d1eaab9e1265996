"""MAVSDK-Python 4 (its native C++ core) flies the F-16: upload, arm (= engage the autopilot),
start, and follow the mission to its end, as with a PX4 fixed-wing vehicle.

The simulator serves JSBSim's F-16 trimmed at 10,000 ft over Edwards (``uautopilot sim
--vehicle f16``), the autopilot runs the F-16 stack (``uautopilot run --vehicle f16``), both
paced at ``SPEED`` x real time for MAVSDK's wall-clock timeouts (``test_mavsdk`` explains the
set-up; both use ``tests.support.mavsdk_sitl``). Every check is on what the vehicle did: its
heartbeat type, the waypoints passed within their acceptance radius at their altitude in
telemetry (the closest approach to the sampled track, a polyline), the mission reported
finished, still flying (orbiting) afterwards.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from mavsdk.asyncio.plugins.mission import MissionItem, MissionPlan
from mavsdk.asyncio.plugins.telemetry import FlightMode

from mavlink_bridge.framing import mavlink
from mavlink_bridge.link import Link
from tests.support.common import EDWARDS
from tests.support.mavsdk_sitl import (
    Sitl,
    closest_approach,
    connected,
    is_,
    sim_time,
    sitl_processes,
)
from uautopilot.mission.model import geodetic_to_ned, ned_to_geodetic

SPEED = 6.0  # simulated seconds per wall second
ALT_M = 3048.0  # above home: the start height
LEGS_NED = ((7000.0, 0.0, ALT_M + 150.0), (7000.0, 7000.0, ALT_M))
RADIUS_M = 300.0
GPS_HZ = 5.0  # GPS_RAW_INT's rate (sim time): samples ~40 m apart at 200 m/s
MAX_SAMPLE_GAP_M = 100.0  # between two consecutive samples
_NAN = math.nan


@pytest.fixture
def f16_sitl(tmp_path):
    with sitl_processes(tmp_path, EDWARDS, SPEED, vehicle="f16") as sitl:
        yield sitl


def _item(north_m: float, east_m: float, alt_m: float) -> MissionItem:
    lat, lon, _ = ned_to_geodetic(north_m, east_m, -alt_m, EDWARDS)
    return MissionItem(
        latitude_deg=lat,
        longitude_deg=lon,
        relative_altitude_m=alt_m,
        speed_m_s=_NAN,
        is_fly_through=True,  # no hold (param1 0): a fighter flies through
        gimbal_pitch_deg=_NAN,
        gimbal_yaw_deg=_NAN,
        camera_action=MissionItem.CameraAction.NONE,
        loiter_time_s=_NAN,
        camera_photo_interval_s=1.0,
        acceptance_radius_m=RADIUS_M,
        yaw_deg=_NAN,
        camera_photo_distance_m=_NAN,
        vehicle_action=MissionItem.VehicleAction.NONE,
    )


def _heartbeat_type(sitl: Sitl) -> int:
    """MAV_TYPE of the autopilot's HEARTBEAT, read on the ground-station port before MAVSDK."""
    with Link.open(f"udpin:127.0.0.1:{sitl.gcs_port}", system_id=255, component_id=190) as link:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            sitl.procs.check()
            for r in link.recv(0.5):
                if r.msg.get_type() == "HEARTBEAT":
                    return r.msg.type
    raise AssertionError("no HEARTBEAT from the autopilot in 30 s")


@pytest.mark.slow
def test_mavsdk_uploads_starts_and_follows_an_f16_mission_to_its_end(f16_sitl):
    assert _heartbeat_type(f16_sitl) == mavlink.MAV_TYPE_FIXED_WING

    async def body(sitl):
        async with connected(sitl) as v:
            items = [_item(*p) for p in LEGS_NED]
            await v.mission.set_return_to_launch_after_mission(False)
            await v.mission.upload_mission(MissionPlan(items))
            # the track from GPS_RAW_INT (5 Hz of sim time, the true position): each sample
            # has the vehicle's clock, so the track can be cut where the mission finished
            gps: list[tuple[float, float, float, float]] = []  # (sim time s, north, east, down)
            progress: list[tuple[int, int]] = []
            finished_s: list[float] = []  # the vehicle's clock when MAVSDK said it finished

            async def record():
                async for g in v.telemetry.subscribe_raw_gps():
                    ned = geodetic_to_ned(
                        g.latitude_deg, g.longitude_deg, g.absolute_altitude_m, EDWARDS
                    )
                    gps.append((g.timestamp_us * 1e-6, *ned))

            async def follow():
                async for p in v.mission.subscribe_mission_progress():
                    progress.append((p.current, p.total))
                    if p.current == p.total and not finished_s:
                        finished_s.append(await sim_time(v.telemetry))

            tasks = [asyncio.ensure_future(record()), asyncio.ensure_future(follow())]
            try:
                await v.action.arm()
                await v.wait_for("armed (autopilot engaged)", v.telemetry.armed, 5.0)
                await v.mission.start_mission()
                await v.wait_for(
                    "MISSION mode", lambda: is_(v.telemetry.flight_mode(), FlightMode.MISSION), 5.0
                )
                flight_s = await v.wait_for(
                    "the mission to finish", v.mission.is_mission_finished, 60.0
                )

                # the last item is reached as the aircraft enters its acceptance radius, and
                # the mission finishes then: the track must run to (just past) that moment,
                # however far the telemetry stream lags behind the progress report. The latest
                # ATTITUDE (20 Hz) is at most 0.05 s older than the finish; one GPS period on
                # from it there is a sample after the last item was reached.
                async def finish_seen() -> bool:
                    return bool(finished_s)

                await v.wait_for("the finished progress report", finish_seen, 10.0)
                cut_s = finished_s[0] + 0.05 + 1.0 / GPS_HZ

                async def track_reaches_the_cut() -> bool:
                    return bool(gps) and gps[-1][0] >= cut_s

                await v.wait_for("the GPS track up to the finish", track_reaches_the_cut, 20.0)
            finally:
                for task in tasks:
                    task.cancel()
            assert "Mission accepted: 2 items" in v.texts
            currents = [c for c, _ in progress]
            assert currents == sorted(currents) and progress[-1][1] == len(items)
            # each waypoint passed within its acceptance radius, at its altitude (+/- 50 ft),
            # by the end of the mission: the closest approach to the track as a polyline
            # through its samples (at ~200 m/s the nearest sample can lie 20 m farther out
            # than the track), samples close enough together for the straight line between
            # them to stand for the flight (a missed sample would be caught here)
            track = [(n, e, d) for t, n, e, d in gps if t <= cut_s]
            for n, e, alt in LEGS_NED:
                dist, (pn, pe, pd), gap = closest_approach(track, n, e)
                assert gap <= MAX_SAMPLE_GAP_M, (gap, len(track))
                assert dist <= RADIUS_M, (dist, (pn, pe, pd), (n, e))
                assert abs(-pd - alt) <= 50 * 0.3048, ((pn, pe, pd), alt)
            # afterwards: still armed, in the air, in MISSION (the final orbit)
            assert await v.telemetry.armed() and await v.telemetry.in_air()
            assert await v.telemetry.flight_mode() == FlightMode.MISSION
            print(f"F-16 mission flown in {flight_s:.1f} s wall, {len(track)} GPS samples")

    asyncio.run(asyncio.wait_for(body(f16_sitl), 120.0))
