"""Acceptance with a real client: MAVSDK-Python 4 (its native C++ core) flies our vehicle.

The simulator (``sim.server``) and the autopilot (``mavlink_bridge.runtime``) run as two
processes on free ports of 127.0.0.1, paced at ``SPEED`` times real time so that MAVSDK's
wall-clock machinery (its 0.5 s command retries, 2.5 s mission-protocol timeouts, 20 Hz offboard
stream, 3 s link timeout) meets a vehicle that answers on its own wall clock. The autopilot
streams to the UDP port MAVSDK listens on (``udpin://127.0.0.1:P``) and answers it there, as PX4
SITL does on 14540 (the set-up and the helpers: ``tests.support.mavsdk_sitl``). Every assertion
is on what the vehicle did (positions, velocities, modes, the landed state in telemetry) before
a wall-clock deadline, not on a call having returned.

Differences from a PX4 vehicle the tests work with (see the navigator and guidance docstrings):
a mission flown from the ground must start with a takeoff item (MAVSDK: ``vehicle_action =
TAKEOFF`` on the first item; PX4 would insert a takeoff itself), and a mission ends with a
landing, so MAVSDK reports it finished once the vehicle has landed; the return home is the
mission's own RTL item (``set_return_to_launch_after_mission``) here, and ``action.return_to_
launch`` is flown from a hover in the offboard test.
"""

from __future__ import annotations

import asyncio
import math
import subprocess
import sys
import time
from collections.abc import Awaitable, Callable

import pytest
from mavsdk.asyncio.plugins.mission import MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import PositionNedYaw, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState

from tests.support.common import HOME, MISSIONS
from tests.support.mavsdk_sitl import Sitl, connected, is_, sim_time, sitl_processes
from uautopilot.cli.mission_files import load_mission
from uautopilot.mission.model import geodetic_to_ned, ned_to_geodetic

SPEED = 4.0  # simulated seconds per wall second
TEST_S = 150.0  # wall: the bound on one whole test (each step has its own, shorter one)
_NAN = math.nan


@pytest.fixture
def sitl(tmp_path):
    with sitl_processes(tmp_path, HOME, SPEED) as sitl:
        yield sitl
    # the simulator's closing line: simulated time, wall time, real-time factor (pytest -s)
    lines = sitl.log_path.read_text().splitlines()
    print(*(line for line in lines if line.startswith("simulated")))


def run(body: Callable[[Sitl], Awaitable[None]], sitl: Sitl) -> None:
    asyncio.run(asyncio.wait_for(body(sitl), TEST_S))


def _dist(a, b) -> float:
    return math.dist(a, b)


# --- discovery and telemetry -------------------------------------------------------------------


@pytest.mark.slow
def test_discovery_and_telemetry_on_the_ground(sitl):
    async def body(sitl):
        async with connected(sitl) as v:
            assert await v.system.get_system_id() == 1
            assert await v.system.has_autopilot()
            health = await v.telemetry.health()
            assert health.is_global_position_ok and health.is_home_position_ok
            assert health.is_local_position_ok and health.is_armable
            assert await v.telemetry.health_all_ok()

            pos = await v.telemetry.position()
            n, e, d = geodetic_to_ned(
                pos.latitude_deg, pos.longitude_deg, pos.absolute_altitude_m, HOME
            )
            assert math.hypot(n, e) < 0.05 and abs(d) < 0.05  # on the ground at home
            assert abs(pos.relative_altitude_m) < 0.05
            home = await v.telemetry.home()
            assert home.latitude_deg == pytest.approx(HOME.lat_deg, abs=1e-7)
            assert home.longitude_deg == pytest.approx(HOME.lon_deg, abs=1e-7)
            assert home.absolute_altitude_m == pytest.approx(HOME.alt_amsl_m, abs=1e-3)

            assert not await v.telemetry.armed()
            assert not await v.telemetry.in_air()
            assert await v.telemetry.landed_state() == LandedState.ON_GROUND
            assert await v.telemetry.flight_mode() == FlightMode.HOLD  # PX4's ground idle mode
            battery = await v.telemetry.battery()
            assert 0.0 < battery.remaining_percent <= 100.0
            gps = await v.telemetry.gps_info()
            assert gps.num_satellites >= 6

    run(body, sitl)


# --- mission: upload, download, fly, progress, return ------------------------------------------


def _waypoint(
    north_m: float,
    east_m: float,
    alt_m: float,
    speed_m_s: float = _NAN,
    action: MissionItem.VehicleAction = MissionItem.VehicleAction.NONE,
) -> MissionItem:
    """A Mission-plugin item at (north, east) of home, alt_m above it; every field given."""
    lat, lon, _ = ned_to_geodetic(north_m, east_m, -alt_m, HOME)
    return MissionItem(
        latitude_deg=lat,
        longitude_deg=lon,
        relative_altitude_m=alt_m,
        speed_m_s=speed_m_s,
        is_fly_through=False,  # hold 0.5 s (MAVSDK's choice for a stop-at waypoint)
        gimbal_pitch_deg=_NAN,
        gimbal_yaw_deg=_NAN,
        camera_action=MissionItem.CameraAction.NONE,
        loiter_time_s=_NAN,
        camera_photo_interval_s=1.0,
        acceptance_radius_m=1.0,
        yaw_deg=_NAN,
        camera_photo_distance_m=_NAN,
        vehicle_action=action,
    )


SQUARE_NED = ((0.0, 0.0), (20.0, 0.0), (20.0, 20.0), (0.0, 20.0))
SQUARE_ALT_M = 10.0


def _square() -> list[MissionItem]:
    first = _waypoint(0.0, 0.0, SQUARE_ALT_M, action=MissionItem.VehicleAction.TAKEOFF)
    (n1, e1), *corners = SQUARE_NED[1:]
    second = _waypoint(n1, e1, SQUARE_ALT_M, speed_m_s=5.0)  # + a DO_CHANGE_SPEED 5 m/s item
    return [first, second, *(_waypoint(n, e, SQUARE_ALT_M) for n, e in corners)]


def _same_item(a: MissionItem, b: MissionItem) -> list[str]:
    """The fields that differ (NaN equals NaN; lat/lon to the 1e-7 deg of MISSION_ITEM_INT)."""
    differ = []
    for name, want in vars(a).items():
        got = getattr(b, name)
        if name in ("latitude_deg", "longitude_deg"):
            same = abs(got - want) <= 0.6e-7
        elif isinstance(want, float):
            same = (math.isnan(want) and math.isnan(got)) or got == pytest.approx(want, rel=1e-6)
        else:
            same = got == want
        if not same:
            differ.append(f"{name}: sent {want!r}, got {got!r}")
    return differ


@pytest.mark.slow
def test_mission_upload_download_fly_and_return(sitl):
    async def body(sitl):
        async with connected(sitl) as v:
            await v.action.set_return_to_launch_altitude(SQUARE_ALT_M)  # RTL_RETURN_ALT
            assert await v.param.get_param_float("RTL_RETURN_ALT") == SQUARE_ALT_M
            items = _square()
            await v.mission.set_return_to_launch_after_mission(True)
            await v.mission.upload_mission(MissionPlan(items))

            await v.mission.set_return_to_launch_after_mission(False)
            back = await v.mission.download_mission()
            assert len(back.mission_items) == len(items)
            for i, (sent, got) in enumerate(zip(items, back.mission_items, strict=True)):
                assert not _same_item(sent, got), f"item {i}: {_same_item(sent, got)}"
            assert await v.mission.get_return_to_launch_after_mission()  # the RTL item came back

            # choose the current item (MISSION_SET_CURRENT): the vehicle's own MISSION_CURRENT
            # stream (1 Hz of sim time) must keep saying it, then back to the first item
            for current in (2, 0):
                await v.mission.set_current_mission_item(current)
                await v.sim_sleep(2.0)
                for _ in range(4):
                    await v.sim_sleep(0.5)
                    p = await v.mission.mission_progress()
                    assert (p.current, p.total) == (current, len(items)), (p.current, current)

            # record the whole flight from telemetry (LOCAL_POSITION_NED at 10 Hz sim time)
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
                await v.wait_for("armed", v.telemetry.armed, 5.0)
                await v.mission.start_mission()
                await v.wait_for(
                    "MISSION mode",
                    lambda: is_(v.telemetry.flight_mode(), FlightMode.MISSION),
                    5.0,
                )
                await v.wait_for("in the air", v.telemetry.in_air, 20.0)
                flight_s = await v.wait_for(
                    "the mission to finish", v.mission.is_mission_finished, 120.0
                )
                await v.wait_for("landed and disarmed", v.landed_and_disarmed, 30.0)
            finally:
                for task in tasks:
                    task.cancel()
            p = await v.mission.mission_progress()
            assert (p.current, p.total) == (len(items), len(items))
            assert progress[-1] == (len(items), len(items))
            currents = [c for c, _ in progress]
            assert currents == sorted(currents) and set(range(1, len(items) + 1)) <= set(currents)

            # every corner was flown through within its 1 m acceptance radius, at 10 m
            for n, e in SQUARE_NED[1:]:
                closest = min(_dist(q, (n, e, -SQUARE_ALT_M)) for q in track)
                assert closest < 1.0, f"closest approach to ({n}, {e}) was {closest:.2f} m"
            top = -min(q[2] for q in track)
            assert top == pytest.approx(SQUARE_ALT_M, abs=0.8)
            # ... and it came home (the RTL item) and landed there
            (n, e, d), vel = await v.ned()
            assert math.hypot(n, e) < 1.0 and abs(d) < 0.3, (n, e, d)
            assert math.hypot(*vel) < 0.3
            assert await v.telemetry.flight_mode() == FlightMode.HOLD
            print(f"mission: flown in {flight_s:.1f} s wall, {len(track)} track samples")

    run(body, sitl)


# --- takeoff, offboard position and velocity, hold, land, return -------------------------------


@pytest.mark.slow
def test_takeoff_offboard_hold_return_and_land(sitl):
    async def body(sitl):
        async with connected(sitl) as v:
            tel, off = v.telemetry, v.offboard
            await v.param.set_param_float("MIS_TAKEOFF_ALT", 5.0)
            assert await v.param.get_param_float("MIS_TAKEOFF_ALT") == 5.0
            assert await v.action.get_takeoff_altitude() == 5.0
            await v.action.set_return_to_launch_altitude(6.0)

            await v.action.arm()
            await v.wait_for("armed", tel.armed, 5.0)
            await v.action.takeoff()  # PX4 flavour: NAV_TAKEOFF, all NaN -> MIS_TAKEOFF_ALT

            async def at_takeoff_alt() -> bool:
                (n, e, d), _ = await v.ned()
                return abs(d + 5.0) < 0.2 and math.hypot(n, e) < 0.2

            await v.wait_for("5 m above home", at_takeoff_alt, 20.0)
            await v.wait_for(
                "HOLD after the takeoff", lambda: is_(tel.flight_mode(), FlightMode.HOLD), 10.0
            )
            assert await tel.in_air()

            # offboard position: an initial setpoint where it is, start, then a target
            await off.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))
            await off.start()
            await v.wait_for("OFFBOARD", lambda: is_(tel.flight_mode(), FlightMode.OFFBOARD), 5.0)
            target = (6.0, 4.0, -7.0)
            await off.set_position_ned(PositionNedYaw(*target, 90.0))

            async def near_target() -> bool:
                p, _ = await v.ned()
                return _dist(p, target) < 0.5

            await v.wait_for("the offboard position target within 0.5 m", near_target, 30.0)
            await v.sim_sleep(8.0)  # settle (8 s of sim time)
            p, vel = await v.ned()
            assert _dist(p, target) < 0.15, p
            assert math.hypot(*vel) < 0.1
            yaw = (await tel.attitude_euler()).yaw_deg
            assert abs(yaw - 90.0) < 3.0, yaw

            # offboard velocity: north at 1 m/s
            await off.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, 90.0))
            await v.sim_sleep(4.0)  # accelerate (4 s of sim time)
            p0, _ = await v.ned()
            t0 = await sim_time(tel)
            samples = []
            for _ in range(10):
                await v.sim_sleep(0.5)
                samples.append((await v.ned())[1])
            p1, _ = await v.ned()
            t1 = await sim_time(tel)
            for vn, ve, vd in samples:
                assert vn == pytest.approx(1.0, abs=0.05) and abs(ve) < 0.05 and abs(vd) < 0.05
            assert (p1[0] - p0[0]) / (t1 - t0) == pytest.approx(1.0, abs=0.05)
            assert abs(p1[1] - target[1]) < 0.2 and abs(p1[2] - target[2]) < 0.2

            # stop offboard -> HOLD: it brakes and holds near where the setpoints stopped
            stopped_at, _ = await v.ned()
            await off.stop()
            await v.wait_for(
                "HOLD after offboard", lambda: is_(tel.flight_mode(), FlightMode.HOLD), 5.0
            )
            await v.sim_sleep(3.0)  # the braking overshoot is over in < 1 s sim
            hold, _ = await v.ned()
            for _ in range(8):  # then 4 s of sim time without moving
                await v.sim_sleep(0.5)
                p, vel = await v.ned()
                assert _dist(p, hold) < 0.05 and math.hypot(*vel) < 0.05, (p, vel, hold)
            assert _dist(hold, stopped_at) < 0.5, (hold, stopped_at)
            assert hold[0] > target[0] + 3.0  # it had flown north

            # return to launch: climbs to RTL_RETURN_ALT, flies home, lands, disarms
            await v.action.return_to_launch()
            await v.wait_for(
                "RTL", lambda: is_(tel.flight_mode(), FlightMode.RETURN_TO_LAUNCH), 5.0
            )
            await v.wait_for("landed and disarmed after RTL", v.landed_and_disarmed, 60.0)
            (n, e, d), _ = await v.ned()
            assert math.hypot(n, e) < 0.5 and abs(d) < 0.3, (n, e, d)

            # take off again and land where it hovers (action.land)
            await v.action.arm()
            await v.wait_for("armed", tel.armed, 5.0)
            await v.action.takeoff()
            await v.wait_for("5 m above home", at_takeoff_alt, 20.0)
            await v.action.land()
            await v.wait_for("LAND", lambda: is_(tel.flight_mode(), FlightMode.LAND), 5.0)
            await v.wait_for("landed and disarmed after LAND", v.landed_and_disarmed, 40.0)
            (n, e, d), _ = await v.ned()
            assert math.hypot(n, e) < 0.3 and abs(d) < 0.3, (n, e, d)

    run(body, sitl)


# --- the example script ------------------------------------------------------------------------


SCRIPT = MISSIONS / "sitl_mavsdk.py"


@pytest.mark.slow
def test_example_script_flies_a_mission_file(sitl):
    plan = MISSIONS / "box_20m.plan"
    n = len(load_mission(plan).items)
    t0 = time.monotonic()
    out = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            str(plan),
            "--url",
            sitl.url,
            "--timeout",
            "120",
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    wall = time.monotonic() - t0
    assert out.returncode == 0, f"{out.stdout}\n{out.stderr}\n{sitl.log_tail()}"
    lines = out.stdout.splitlines()
    assert f"mission uploaded: {n} items" in lines, out.stdout
    progress = [line for line in lines if line.startswith("progress ")]
    assert progress[-1] == f"progress {n}/{n}", out.stdout
    assert lines.index("mission finished") > lines.index(progress[-1])
    assert lines[-1].startswith("landed and disarmed"), out.stdout
    assert float(lines[-1].split()[3]) < 1.0, lines[-1]  # box_20m ends with RTL: at home
    print(f"example script: {wall:.1f} s wall")


def test_example_script_refuses_a_bad_mission_file(tmp_path):
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.4\t8.5\t488\t1\n1\t0\t7\t16\n")
    out = subprocess.run(
        [sys.executable, str(SCRIPT), str(bad)], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2 and "bad.waypoints" in out.stderr, out.stderr
