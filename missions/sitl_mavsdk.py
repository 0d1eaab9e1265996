#!/usr/bin/env python3
"""Fly a mission with MAVSDK-Python against the uautopilot vehicle over MAVLink.

This is a plain MAVSDK ground-station script (MAVSDK-Python 4, the native binding: ``pip
install "mavsdk>=4.1"``; it is in the project's ``test`` extra). It uploads a mission with the
mission protocol, arms, starts the mission, prints the progress and what the vehicle says,
waits until the mission is finished, returns to launch if the vehicle is still in the air, and
waits until it has landed and disarmed. Exit status 0 on success, 1 if the vehicle refused
something or a deadline passed, 2 for a bad mission file or option.

Run it against the SITL (simulator + autopilot as two processes):

    # terminal 1: without a mission, `uautopilot sitl` waits for an external ground station.
    # The autopilot streams MAVLink to 127.0.0.1:14550 (QGroundControl, MAVProxy) and
    # 127.0.0.1:14540 (offboard APIs such as MAVSDK), as PX4 SITL does, and answers whoever
    # writes back; the simulation runs at real time (--speed-factor 1).
    .venv/bin/python -m uautopilot sitl

    # terminal 2: MAVSDK listens on UDP 14540 and discovers the vehicle (system 1).
    .venv/bin/python missions/sitl_mavsdk.py missions/box_20m.plan
    .venv/bin/python missions/sitl_mavsdk.py                 # a built-in 20 m square at 10 m
    .venv/bin/python missions/sitl_mavsdk.py missions/survey_multi_alt.waypoints

Connection URLs are MAVSDK 4's: ``udpin://HOST:PORT`` listens (``udpin://0.0.0.0:14540``, the
default, is where PX4 SITL and ``uautopilot sitl`` send), ``udpout://HOST:PORT`` sends first,
``tcpout://HOST:PORT`` connects, ``serial:///dev/ttyUSB0:57600``. (The old ``udp://:14540``
form still works but is deprecated.) Against a faster simulation, e.g. ``uautopilot sitl
--speed-factor 4``, everything the script waits for comes sooner; its deadlines are on the
wall clock.

The mission file (QGroundControl .plan or QGC WPL 110 .waypoints / .txt) is read and checked
by uautopilot's own reader, and its items are uploaded as they are with MAVSDK's MissionRaw
plugin (MISSION_ITEM_INT: the Mission plugin cannot express every item, e.g. CONDITION_YAW or
a LOITER_TIME), in PX4 numbering: the first item is wire seq 0, the home line of a .waypoints
file is not sent (the vehicle's home is its own). The global frames go out as their _INT
forms (GLOBAL -> GLOBAL_INT, GLOBAL_RELATIVE_ALT -> GLOBAL_RELATIVE_ALT_INT), so a first item
in the plain GLOBAL frame can never be mistaken for a WPL home line by the vehicle.

On the uautopilot vehicle (as on PX4 with MIS_TAKEOFF_REQ): a mission flown from the ground
must begin with a NAV_TAKEOFF, and a mission ends with a landing (after its last item the
vehicle lands where it is, unless an RTL or LAND item ended it), so by the time MAVSDK reports
the mission finished the vehicle is on the ground and no RTL is needed. A PX4 vehicle hovers at
the last waypoint instead; this script then commands return to launch.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
import time

from mavsdk import LogLevel, MavsdkError, log_subscribe
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
from mavsdk.asyncio.plugins.telemetry import LandedState, TelemetryAsync

from uautopilot.cli.mission_files import SUPPORTED, load_mission
from uautopilot.mission.model import (
    GLOBAL_FRAMES,
    HomePosition,
    MavCmd,
    MavFrame,
    Mission,
    MissionError,
    geodetic_to_ned,
    ned_to_geodetic,
)
from uautopilot.mission.model import MissionItem as OurItem

DEFAULT_URL = "udpin://0.0.0.0:14540"
INT32_MAX = 2**31 - 1  # MISSION_ITEM_INT x / y: "no position" (a NaN latitude / longitude)
_INT_FRAMES = {
    MavFrame.GLOBAL: MavFrame.GLOBAL_INT,
    MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT_INT,
}


class Refused(Exception):
    """The vehicle refused a step, or a deadline passed: the message says which."""


# --- the mission ------------------------------------------------------------------------------


def square_mission(home: HomePosition, size_m: float, alt_m: float) -> Mission:
    """Take off at home to ``alt_m``, fly a ``size_m`` square (north, east, south), return."""
    rel = MavFrame.GLOBAL_RELATIVE_ALT
    nan = math.nan
    corners = ((size_m, 0.0), (size_m, size_m), (0.0, size_m))
    items = [
        OurItem(1, rel, MavCmd.NAV_TAKEOFF, param4=nan, x=home.lat_deg, y=home.lon_deg, z=alt_m)
    ]
    for north, east in corners:
        lat, lon, _ = ned_to_geodetic(north, east, -alt_m, home)
        # param1 hold 0 s, param2 acceptance radius 1 m, param4 yaw NaN (face along the leg)
        items.append(
            OurItem(
                len(items) + 1,
                rel,
                MavCmd.NAV_WAYPOINT,
                param2=1.0,
                param4=nan,
                x=lat,
                y=lon,
                z=alt_m,
            )
        )
    items.append(OurItem(len(items) + 1, MavFrame.MISSION, MavCmd.NAV_RETURN_TO_LAUNCH))
    return Mission(home, tuple(items))


def to_mission_raw(mission: Mission) -> list[MissionItem]:
    """Our items (seq 1..N) as MAVSDK MissionRaw items (MISSION_ITEM_INT, wire seq 0..N-1)."""
    raw = []
    for wire_seq, it in enumerate(mission.items):
        if it.frame in GLOBAL_FRAMES:
            x = INT32_MAX if math.isnan(it.x) else round(it.x * 1e7)
            y = INT32_MAX if math.isnan(it.y) else round(it.y * 1e7)
        else:
            x, y = round(it.x), round(it.y)
        raw.append(
            MissionItem(
                seq=wire_seq,
                frame=int(_INT_FRAMES.get(it.frame, it.frame)),
                command=it.command,
                current=1 if wire_seq == 0 else 0,
                autocontinue=int(it.autocontinue),
                param1=it.param1,
                param2=it.param2,
                param3=it.param3,
                param4=it.param4,
                x=x,
                y=y,
                z=it.z,
                mission_type=0,  # MAV_MISSION_TYPE_MISSION
            )
        )
    return raw


# --- flying it ---------------------------------------------------------------------------------


async def wait_until(what: str, check, timeout_s: float, poll_s: float = 0.1) -> None:
    deadline = time.monotonic() + timeout_s
    while not await check():
        if time.monotonic() > deadline:
            raise Refused(f"timed out after {timeout_s:g} s waiting for {what}")
        await asyncio.sleep(poll_s)


async def fly(args: argparse.Namespace, mission: Mission | None) -> None:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(args.url)
        print(f"waiting for a vehicle on {args.url} ...", flush=True)
        system = await mavsdk.first_autopilot(timeout_s=args.connect_timeout)
        if system is None:
            raise Refused(f"no autopilot heard on {args.url} within {args.connect_timeout:g} s")
        print(f"connected to system {await system.get_system_id()}", flush=True)
        telemetry, action = TelemetryAsync(system), ActionAsync(system)
        mission_raw = MissionRawAsync(system)

        async def print_texts():
            async for text in telemetry.subscribe_status_text():
                print(f"vehicle: {text.text}", flush=True)

        async def print_progress():
            async for p in mission_raw.subscribe_mission_progress():
                print(f"progress {p.current}/{p.total}", flush=True)

        tasks = [asyncio.ensure_future(print_texts())]
        try:

            async def armable() -> bool:
                return (await telemetry.health()).is_armable

            await wait_until(
                "the vehicle's health checks (GPS, home, sensors)", armable, args.connect_timeout
            )
            vehicle_home = await telemetry.home()
            home = HomePosition(
                vehicle_home.latitude_deg,
                vehicle_home.longitude_deg,
                vehicle_home.absolute_altitude_m,
            )
            if mission is None:
                mission = square_mission(home, args.size, args.alt)
            items = to_mission_raw(mission)
            await mission_raw.upload_mission(items)
            print(f"mission uploaded: {len(items)} items", flush=True)

            tasks.append(asyncio.ensure_future(print_progress()))
            await action.arm()
            await wait_until("armed", telemetry.armed, 5.0)
            print("armed", flush=True)
            await mission_raw.start_mission()
            print("mission started", flush=True)
            await wait_until(
                "the mission to finish", mission_raw.is_mission_finished, args.timeout, poll_s=0.2
            )
            print("mission finished", flush=True)

            if await telemetry.in_air():
                print("returning to launch", flush=True)
                await action.return_to_launch()

            async def landed_and_disarmed() -> bool:
                return (
                    not await telemetry.armed()
                    and not await telemetry.in_air()
                    and await telemetry.landed_state() == LandedState.ON_GROUND
                )

            await wait_until("landed and disarmed", landed_and_disarmed, args.timeout)
            pos = await telemetry.position()
            north, east, _ = geodetic_to_ned(
                pos.latitude_deg, pos.longitude_deg, pos.absolute_altitude_m, home
            )
            print(f"landed and disarmed {math.hypot(north, east):.2f} m from home", flush=True)
        finally:
            for task in tasks:
                task.cancel()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Upload a mission with MAVSDK, arm, fly it, watch the progress, land.",
        epilog="Start the vehicle first: `.venv/bin/python -m uautopilot sitl` (no mission).",
    )
    p.add_argument(
        "mission",
        nargs="?",
        default=None,
        help=f"mission file, {SUPPORTED}; default: a built-in square",
    )
    p.add_argument(
        "--url", default=DEFAULT_URL, help=f"MAVSDK connection URL (default {DEFAULT_URL})"
    )
    p.add_argument("--size", type=float, default=20.0, help="built-in square: side, m (20)")
    p.add_argument(
        "--alt", type=float, default=10.0, help="built-in square: altitude above home, m (10)"
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=30.0,
        help="wall seconds to find the vehicle and see it healthy (30)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=600.0,
        help="wall seconds for the flight, and again for the landing (600)",
    )
    p.add_argument("--mavsdk-log", action="store_true", help="show MAVSDK's info messages")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ("size", "alt", "connect_timeout", "timeout"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            parser.error(f"--{name.replace('_', '-')} {value}: give a number > 0")
    mission = None
    if args.mission is not None:
        try:
            mission = load_mission(args.mission)
        except MissionError as exc:
            print(f"sitl_mavsdk: {exc}", file=sys.stderr)
            return 2
        if not mission.items:
            print(f"sitl_mavsdk: {args.mission}: the mission has no items", file=sys.stderr)
            return 2
    quiet = LogLevel.INFO if args.mavsdk_log else LogLevel.WARN

    def mavsdk_log(level: LogLevel, message: str, file: str | None, line: int) -> bool:
        if level >= quiet:
            print(f"mavsdk {level.name.lower()}: {message}", file=sys.stderr, flush=True)
        return True

    log_subscribe(mavsdk_log)
    try:
        asyncio.run(fly(args, mission))
    except Refused as exc:
        print(f"sitl_mavsdk: {exc}", file=sys.stderr)
        return 1
    except MavsdkError as exc:  # MissionRawError, ActionError, ...: the result and the call
        print(f"sitl_mavsdk: the vehicle refused: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
