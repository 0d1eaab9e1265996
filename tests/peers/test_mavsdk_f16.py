"""MAVSDK-Python 4 (its native C++ core) flies the F-16: upload, arm (= engage the autopilot),
start, and follow the mission to its end, as with a PX4 fixed-wing vehicle.

The simulator serves JSBSim's F-16 trimmed at 10,000 ft over Edwards (``uautopilot sim
--vehicle f16``), the autopilot runs the F-16 stack (``uautopilot run --vehicle f16``), both
paced at ``SPEED`` x real time for MAVSDK's wall-clock timeouts (``test_mavsdk`` explains the
set-up; its ``connected`` helper is reused). Every check is on what the vehicle did: its
heartbeat type, the waypoints passed within their acceptance radius at their altitude in
telemetry, the mission reported finished, still flying (orbiting) afterwards.
"""

from __future__ import annotations

import asyncio
import math
import socket
import time

import pytest
from mavsdk.asyncio.plugins.mission import MissionItem, MissionPlan
from mavsdk.asyncio.plugins.telemetry import FlightMode

from mavlink_bridge.link import Link, mavlink
from tests.peers.test_mavsdk import Sitl, _is, connected
from uautopilot.cli.sitl import _Processes, free_port
from uautopilot.mission.model import HomePosition, ned_to_geodetic

EDWARDS = HomePosition(34.9054, -117.8839, 702.0)
SPEED = 6.0  # simulated seconds per wall second
ALT_M = 3048.0  # above home: the start height
LEGS_NED = ((7000.0, 0.0, ALT_M + 150.0), (7000.0, 7000.0, ALT_M))
RADIUS_M = 300.0
_NAN = math.nan


@pytest.fixture
def f16_sitl(tmp_path):
    home = f"{EDWARDS.lat_deg!r},{EDWARDS.lon_deg!r},{EDWARDS.alt_amsl_m!r}"
    sim_port, gcs_port = free_port(), free_port(socket.SOCK_DGRAM)
    sim_args = ["--port", str(sim_port), "--home", home, "--speed-factor", str(SPEED)]
    sim_args += ["--vehicle", "f16", "--accept-timeout", "30"]
    ap_args = ["--sim", f"tcp:127.0.0.1:{sim_port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}"]
    ap_args += ["--home", home, "--vehicle", "f16"]
    log_path = tmp_path / "processes.log"
    with open(log_path, "w") as log:
        procs = _Processes(sim_args, ap_args, log)
        try:
            yield Sitl(procs, gcs_port, log_path)
        finally:
            procs.stop()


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
            track: list[tuple[float, float, float]] = []
            progress: list[tuple[int, int]] = []

            async def record():
                async for pv in v.telemetry.subscribe_position_velocity_ned():
                    p = pv.position
                    track.append((p.north_m, p.east_m, p.down_m))

            async def follow():
                async for p in v.mission.subscribe_mission_progress():
                    progress.append((p.current, p.total))

            tasks = [asyncio.ensure_future(record()), asyncio.ensure_future(follow())]
            try:
                await v.action.arm()
                await v.wait_for("armed (autopilot engaged)", v.telemetry.armed, 5.0)
                await v.mission.start_mission()
                await v.wait_for(
                    "MISSION mode", lambda: _is(v.telemetry.flight_mode(), FlightMode.MISSION), 5.0
                )
                flight_s = await v.wait_for(
                    "the mission to finish", v.mission.is_mission_finished, 60.0
                )
            finally:
                for task in tasks:
                    task.cancel()
            assert "Mission accepted: 2 items" in v.texts
            currents = [c for c, _ in progress]
            assert currents == sorted(currents) and progress[-1][1] == len(items)
            # each waypoint passed within its acceptance radius, at its altitude (+/- 50 ft)
            for n, e, alt in LEGS_NED:
                k = min(
                    range(len(track)), key=lambda i: math.hypot(track[i][0] - n, track[i][1] - e)
                )
                assert math.hypot(track[k][0] - n, track[k][1] - e) <= RADIUS_M
                assert abs(-track[k][2] - alt) <= 50 * 0.3048, (track[k], alt)
            # afterwards: still armed, in the air, in MISSION (the final orbit)
            assert await v.telemetry.armed() and await v.telemetry.in_air()
            assert await v.telemetry.flight_mode() == FlightMode.MISSION
            print(f"F-16 mission flown in {flight_s:.1f} s wall, {len(track)} track samples")

    asyncio.run(asyncio.wait_for(body(f16_sitl), 120.0))
