#!/usr/bin/env python3
"""Fly a mission with plain pymavlink against the uautopilot vehicle over MAVLink.

This is a user's example script, outside the uautopilot library: it talks to the vehicle the
way pymavlink users do, through ``mavutil.mavlink_connection`` (the library itself never
touches ``mavutil``; it has its own link wrapper). It reads a mission file, uploads it with the
mission protocol, arms, switches to AUTO/MISSION (the PX4 custom mode), prints every
MISSION_ITEM_REACHED, MISSION_CURRENT change and STATUSTEXT, and waits until the vehicle has
landed and disarmed. Exit status 0 on success, 1 if the vehicle refused something or a
deadline passed, 2 for a bad mission file or option.

Run it against the SITL (simulator + autopilot as two processes):

    # terminal 1: without a mission, `uautopilot sitl` waits for an external ground station.
    # The autopilot streams MAVLink to 127.0.0.1:14550 (ground stations) and 127.0.0.1:14540
    # (offboard APIs), as PX4 SITL does, and answers whoever writes back.
    .venv/bin/python -m uautopilot sitl

    # terminal 2: listen on UDP 14550, where the vehicle sends.
    .venv/bin/python missions/sitl_pymavlink.py missions/takeoff_hover_land.waypoints
    .venv/bin/python missions/sitl_pymavlink.py missions/box_20m.plan --timeout 300

pymavlink specifics, as a user meets them:

- MAVLink 2. mavutil picks the protocol version from the ``MAVLINK20`` environment variable
  when it is imported; the vehicle speaks MAVLink 2 only (MISSION_ITEM_INT with a
  mission_type, STATUSTEXT ids), so this script sets ``MAVLINK20=1`` before importing it.
- ``--url`` is a mavutil connection string: ``udpin:0.0.0.0:14550`` listens (the default),
  ``udpout:HOST:PORT`` sends first, ``tcp:HOST:PORT`` connects. mavutil answers the address
  it last heard from.
- mavutil parses UDP as one byte stream: a damaged datagram can swallow the next ones. On
  127.0.0.1 nothing is damaged; over a real radio, prefer a ground station that parses each
  datagram on its own.

The mission (QGroundControl .plan or QGC WPL 110 .waypoints / .txt) is read and checked by
uautopilot's reader (``uautopilot.cli.mission_files.load_mission``) and uploaded in PX4
numbering: wire seq 0 is the first item, the home line of a .waypoints file is not sent (the
vehicle's home is its own), and the global frames go out as their _INT forms. A mission flown
from the ground must start with NAV_TAKEOFF; the vehicle lands after the last item (unless a
LAND or RTL item ends it) and disarms on the ground, which is what the script waits for.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")  # before mavutil is imported: MAVLink 2

from pymavlink import mavutil

from uautopilot.cli.mission_files import SUPPORTED, load_mission
from uautopilot.mission.model import GLOBAL_FRAMES, MavFrame, Mission, MissionError

mavlink = mavutil.mavlink
DEFAULT_URL = "udpin:0.0.0.0:14550"
VEHICLE = (1, 1)  # system 1, MAV_COMP_ID_AUTOPILOT1
INT32_MAX = 2**31 - 1  # MISSION_ITEM_INT x / y "not given"
_INT_FRAMES = {
    MavFrame.GLOBAL: MavFrame.GLOBAL_INT,
    MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT_INT,
}
PX4_AUTO, PX4_AUTO_MISSION = 4, 4  # custom_mode = (main << 16) | (sub << 24)
RESEND_S = 0.5


class Refused(Exception):
    """The vehicle refused a step, or a deadline passed: the message says which."""


class Vehicle:
    """The connection, a 1 Hz GCS heartbeat, and what the vehicle has said so far."""

    def __init__(self, url: str):
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.armed = False
        self.was_armed = False
        self.reached: list[int] = []
        self.current = -1
        self._last_heartbeat = -math.inf

    def close(self) -> None:
        self.conn.close()

    def _heartbeat(self) -> None:
        now = time.monotonic()
        if now - self._last_heartbeat >= 1.0:
            self.conn.mav.heartbeat_send(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
            )
            self._last_heartbeat = now

    def receive(self, wait_s: float):
        """The next message from the vehicle (None after ``wait_s``), keeping track of the
        flight and printing what a user wants to see."""
        self._heartbeat()
        msg = self.conn.recv_match(blocking=True, timeout=wait_s)
        if msg is None or (msg.get_srcSystem(), msg.get_srcComponent()) != VEHICLE:
            return None
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self.was_armed |= self.armed
        elif kind == "MISSION_ITEM_REACHED" and msg.seq not in self.reached:
            self.reached.append(msg.seq)
            print(f"MISSION_ITEM_REACHED {msg.seq}", flush=True)
        elif kind == "MISSION_CURRENT" and msg.seq != self.current:
            self.current = msg.seq
            print(f"MISSION_CURRENT {msg.seq}", flush=True)
        elif kind == "STATUSTEXT":
            print(f"vehicle: {msg.text}", flush=True)
        return msg

    def wait_heartbeat(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.receive(0.2)
            if msg is not None and msg.get_type() == "HEARTBEAT":
                self.conn.target_system, self.conn.target_component = VEHICLE
                return
        raise Refused(f"no HEARTBEAT from system 1, component 1 within {timeout_s} s")


def to_items(mission: Mission) -> list:
    """Our items (seq 1..N) as MISSION_ITEM_INT at wire seq 0..N-1 (PX4 numbering)."""
    out = []
    for wire_seq, it in enumerate(mission.items):
        if it.frame in GLOBAL_FRAMES:
            x = INT32_MAX if math.isnan(it.x) else round(it.x * 1e7)
            y = INT32_MAX if math.isnan(it.y) else round(it.y * 1e7)
        else:
            x, y = round(it.x), round(it.y)
        out.append(
            mavlink.MAVLink_mission_item_int_message(
                *VEHICLE,
                wire_seq,
                _INT_FRAMES.get(it.frame, it.frame),
                it.command,
                1 if wire_seq == 0 else 0,
                int(it.autocontinue),
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                x,
                y,
                it.z,
                mavlink.MAV_MISSION_TYPE_MISSION,
            )
        )
    return out


def upload(v: Vehicle, items: list, timeout_s: float = 10.0) -> None:
    """MISSION_COUNT, one MISSION_ITEM_INT per MISSION_REQUEST_INT, until MISSION_ACK.

    The vehicle repeats a request that got no item; this side repeats its own last message
    (the count, or the last item when the final ACK does not come) after 0.5 s of silence.
    """
    last = mavlink.MAVLink_mission_count_message(
        *VEHICLE, len(items), mavlink.MAV_MISSION_TYPE_MISSION
    )
    v.conn.mav.send(last)
    sent_last_item = False
    deadline, resend_at = time.monotonic() + timeout_s, time.monotonic() + RESEND_S
    while time.monotonic() < deadline:
        if time.monotonic() >= resend_at:
            v.conn.mav.send(last)
            resend_at = time.monotonic() + RESEND_S
        msg = v.receive(0.05)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.seq < len(items):
            last = items[msg.seq]
            v.conn.mav.send(last)
            sent_last_item |= msg.seq == len(items) - 1
            deadline, resend_at = time.monotonic() + timeout_s, time.monotonic() + RESEND_S
        elif kind == "MISSION_ACK" and msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            if msg.type == mavlink.MAV_MISSION_ACCEPTED and sent_last_item:
                print(f"mission uploaded: {len(items)} items", flush=True)
                return
            if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                name = mavlink.enums["MAV_MISSION_RESULT"][msg.type].name
                raise Refused(f"the vehicle refused the mission: {name}")
    raise Refused("the vehicle stopped answering during the mission upload")


def command(v: Vehicle, cmd: int, *params: float, what: str) -> None:
    """COMMAND_LONG, repeated every 0.5 s (as the same command: confirmation counts up)
    until its COMMAND_ACK; anything but ACCEPTED is refused."""
    p = [*params, *([0.0] * (7 - len(params)))]
    for confirmation in range(4):
        v.conn.mav.command_long_send(*VEHICLE, cmd, confirmation, *p)
        deadline = time.monotonic() + RESEND_S
        while time.monotonic() < deadline:
            msg = v.receive(0.05)
            if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
                if msg.result != mavlink.MAV_RESULT_ACCEPTED:
                    name = mavlink.enums["MAV_RESULT"][msg.result].name
                    raise Refused(f"the vehicle refused to {what}: {name}")
                print(f"{what}: accepted", flush=True)
                return
    raise Refused(f"no COMMAND_ACK for {what} after 4 tries")


def fly(url: str, mission: Mission, timeout_s: float) -> None:
    v = Vehicle(url)
    try:
        v.wait_heartbeat(30.0)
        print(f"vehicle found on {url}", flush=True)
        upload(v, to_items(mission))
        command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arm")
        command(
            v,
            mavlink.MAV_CMD_DO_SET_MODE,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            PX4_AUTO,
            PX4_AUTO_MISSION,
            what="start the mission (AUTO/MISSION)",
        )
        last = len(mission.items) - 1  # wire seq of the last item
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            v.receive(0.1)
            if last in v.reached and v.was_armed and not v.armed:
                print(f"landed and disarmed: reached {v.reached}", flush=True)
                return
        raise Refused(
            f"the mission did not end within {timeout_s} s (reached {v.reached}, armed {v.armed})"
        )
    finally:
        v.close()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Fly a mission file with pymavlink against the uautopilot vehicle."
    )
    p.add_argument("mission", type=Path, help=f"mission file: {SUPPORTED}")
    p.add_argument("--url", default=DEFAULT_URL, help=f"mavutil connection ({DEFAULT_URL})")
    p.add_argument(
        "--timeout", type=float, default=600.0, help="wall-clock seconds for the flight (600)"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        print(f"sitl_pymavlink: {exc}", file=sys.stderr)
        return 2
    try:
        fly(args.url, mission, args.timeout)
    except Refused as exc:
        print(f"sitl_pymavlink: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
