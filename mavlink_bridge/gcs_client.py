"""A minimal ground station over our Link: what ``uautopilot sitl MISSION`` flies a mission with.

It uses the real protocols against the vehicle, as any ground station would: heartbeats as a
GCS, the mission upload (MISSION_COUNT, answering MISSION_REQUEST_INT with MISSION_ITEM_INT,
the final MISSION_ACK), COMMAND_LONG with retries until COMMAND_ACK (arm, DO_SET_MODE
AUTO/MISSION) and progress from MISSION_CURRENT / MISSION_ITEM_REACHED / HEARTBEAT. Missions go
out in PX4 numbering (the first real item is wire seq 0). Everything waits in wall time with a
bound, and a vehicle that stops answering is named in the error.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.mission_protocol import WireItem, fence_wire, rally_wire
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.link import Link, LossModel
from mavlink_bridge.signing import Signing
from mavlink_bridge.tlog import TlogWriter
from uautopilot.mission.model import MavCmd, Mission

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
_STATUSTEXT_LEN = 50  # characters in one STATUSTEXT; a longer text comes in chunks


class VehicleError(RuntimeError):
    """The vehicle refused something or stopped answering; the message says which."""


@dataclass
class Progress:
    """What the ground station has seen of the flight."""

    reached: list[int] = field(default_factory=list)  # wire seqs, in order
    current: int = -1
    armed: bool = False
    was_armed: bool = False
    custom_mode: int = 0
    landed_state: int = 0
    statustext: list[str] = field(default_factory=list)
    last_heartbeat_wall: float = math.nan
    time_boot_ms: int = 0  # the vehicle's clock in its latest stamped message (sim time)


class GroundStation:
    """One vehicle (system ``vehicle_id``, component 1) seen through ``url`` (default: PX4
    SITL's 14550)."""

    def __init__(
        self,
        url: str = "udpin:127.0.0.1:14550",
        *,
        timeout_s: float = 5.0,
        vehicle_name: str = "autopilot",
        loss: LossModel | None = None,
        signing: Signing | None = None,
        tlog: TlogWriter | None = None,
        vehicle_id: int = 1,
    ):
        """``loss``: drop frames both ways on this side (tests of a lossy link).
        ``signing``: sign what we send and check what arrives (the vehicle's key).
        ``tlog``: every frame sent and received (the caller closes it)."""
        self.link = Link.open(
            url,
            system_id=GCS_SYSTEM_ID,
            component_id=GCS_COMPONENT_ID,
            name=vehicle_name,
            loss=loss,
            signing=signing,
            tlog=tlog,
        )
        self.timeout_s = timeout_s
        self.vehicle_id = int(vehicle_id)
        self.vehicle_name = vehicle_name
        self.progress = Progress()
        self._last_hb_sent = -math.inf

    def close(self) -> None:
        self.link.close()

    # --- receiving ---------------------------------------------------------------------------

    def _pump(self, wait_s: float) -> list:
        now = time.monotonic()
        if now - self._last_hb_sent >= 1.0:
            self.link.send(
                mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
                )
            )
            self._last_hb_sent = now
        out = []
        for rx in self.link.recv(wait_s):
            msg = rx.msg
            if msg.get_srcSystem() != self.vehicle_id or msg.get_srcComponent() != 1:
                continue
            kind = msg.get_type()
            p = self.progress
            stamp = getattr(msg, "time_boot_ms", None)
            if stamp is not None:
                p.time_boot_ms = max(p.time_boot_ms, stamp)
            if kind == "HEARTBEAT":
                p.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                p.was_armed |= p.armed
                p.custom_mode = msg.custom_mode
                p.last_heartbeat_wall = time.monotonic()
            elif kind == "MISSION_ITEM_REACHED":
                if msg.seq not in p.reached:
                    p.reached.append(msg.seq)
            elif kind == "MISSION_CURRENT":
                p.current = msg.seq
            elif kind == "EXTENDED_SYS_STATE":
                p.landed_state = msg.landed_state
            elif kind == "STATUSTEXT":
                p.statustext.append(msg.text)
            out.append(msg)
        return out

    def _wait_for(self, what: str, match, timeout_s: float | None = None):
        deadline = time.monotonic() + (timeout_s if timeout_s is not None else self.timeout_s)
        while time.monotonic() < deadline:
            for msg in self._pump(0.05):
                if match(msg):
                    return msg
        raise VehicleError(
            f"{self.vehicle_name} sent no {what} within "
            f"{timeout_s if timeout_s is not None else self.timeout_s:.1f} s"
        )

    def wait_heartbeat(self, timeout_s: float = 10.0) -> None:
        self._wait_for("HEARTBEAT", lambda m: m.get_type() == "HEARTBEAT", timeout_s)

    # --- mission upload ------------------------------------------------------------------------

    def upload(self, mission: Mission, *, resend_s: float = 0.5) -> None:
        """Upload with the mission protocol; raises VehicleError with the vehicle's result.
        A mission with a geofence or rally points (a .plan's) uploads them first (mission
        types 1 and 2), so the vehicle checks the mission against its fence.

        On a lossy link the vehicle re-requests a lost item itself; what only the ground
        station can repeat is its own last message: the MISSION_COUNT when no request comes,
        the last item when the final MISSION_ACK does not come (the vehicle acknowledges a
        repeated last item again). Either is resent after ``resend_s`` without a request.
        """
        if mission.fence.shapes:
            self.upload_list(fence_wire(mission.fence), mavlink.MAV_MISSION_TYPE_FENCE, resend_s)
        if mission.rally_points:
            self.upload_list(
                rally_wire(mission.rally_points), mavlink.MAV_MISSION_TYPE_RALLY, resend_s
            )
        wire = [
            WireItem.from_message(_item_int(item, seq)) for seq, item in enumerate(mission.items)
        ]
        self.upload_list(wire, mavlink.MAV_MISSION_TYPE_MISSION, resend_s)

    def upload_list(self, wire: list[WireItem], mission_type: int, resend_s: float = 0.5) -> None:
        """Upload ``wire`` items as ``mission_type`` (0 mission, 1 fence, 2 rally)."""
        what = {0: "mission", 1: "geofence", 2: "rally points"}[mission_type]
        texts_before = len(self.progress.statustext)
        last_sent = mavlink.MAVLink_mission_count_message(
            self.vehicle_id, 1, len(wire), mission_type
        )
        self.link.send(last_sent)
        sent_last_item = not wire
        now = time.monotonic()
        deadline, resend_at = now + self.timeout_s, now + resend_s
        while (now := time.monotonic()) < deadline:
            if now >= resend_at:
                self.link.send(last_sent)
                resend_at = now + resend_s
            for msg in self._pump(0.05):
                kind = msg.get_type()
                if (
                    kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST")
                    and msg.seq < len(wire)
                    and msg.mission_type == mission_type
                ):
                    last_sent = wire[msg.seq].to_message(
                        msg.seq, (self.vehicle_id, 1), mission_type
                    )
                    self.link.send(last_sent)
                    sent_last_item |= msg.seq == len(wire) - 1
                    now = time.monotonic()
                    deadline, resend_at = now + self.timeout_s, now + resend_s
                elif kind == "MISSION_ACK" and msg.mission_type == mission_type:
                    if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                        if sent_last_item:
                            return
                        continue  # a late repeat of an earlier transfer's ACK
                    name = mavlink.enums["MAV_MISSION_RESULT"][msg.type].name
                    raise VehicleError(
                        f"{self.vehicle_name} refused the {what}: {name}; "
                        f"{self._reason_since(texts_before)}"
                    )
        raise VehicleError(f"{self.vehicle_name} stopped answering during the {what} upload")

    def _reason_since(self, first: int, settle_s: float = 0.3, limit_s: float = 2.0) -> str:
        """The STATUSTEXT the vehicle sent from ``progress.statustext[first]`` on, waiting
        until none has come for ``settle_s`` (at most ``limit_s``): the reason may come after
        the refusal itself (the vehicle rate-limits its STATUSTEXT) and in 50-character
        chunks, which are joined back into one text."""
        texts = self.progress.statustext
        n, quiet_until = len(texts), time.monotonic() + settle_s
        deadline = time.monotonic() + limit_s
        while (now := time.monotonic()) < quiet_until and now < deadline:
            self._pump(0.05)
            if len(texts) > n:
                n, quiet_until = len(texts), time.monotonic() + settle_s
        out, full = "", True  # full: the piece before was a whole chunk (more follows)
        for piece in texts[first:]:
            out += piece if full else " " + piece
            full = len(piece) == _STATUSTEXT_LEN
        return out.strip()

    # --- commands --------------------------------------------------------------------------------

    def command(self, command: int, *params: float, retries: int = 4) -> int:
        """COMMAND_LONG, resent every 0.5 s until its COMMAND_ACK; returns the MAV_RESULT."""
        p = [*params, *([0.0] * (7 - len(params)))]
        for attempt in range(retries):
            self.link.send(
                mavlink.MAVLink_command_long_message(self.vehicle_id, 1, command, attempt, *p)
            )
            deadline = time.monotonic() + 0.5
            while time.monotonic() < deadline:
                for msg in self._pump(0.05):
                    if msg.get_type() == "COMMAND_ACK" and msg.command == command:
                        return msg.result
        raise VehicleError(f"{self.vehicle_name} did not acknowledge command {command}")

    def require(self, command: int, *params: float, what: str) -> None:
        result = self.command(command, *params)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            name = mavlink.enums["MAV_RESULT"][result].name
            texts = "; ".join(self.progress.statustext[-2:])
            raise VehicleError(f"{self.vehicle_name} refused to {what}: {name} ({texts})")

    def arm(self) -> None:
        self.require(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, what="arm")

    def change_speed(self, speed_m_s: float) -> None:
        """MAV_CMD_DO_CHANGE_SPEED: ground speed (type 1) ``speed_m_s``, throttle unchanged."""
        self.require(
            mavlink.MAV_CMD_DO_CHANGE_SPEED,
            1.0,
            float(speed_m_s),
            -1.0,
            what=f"change the speed to {speed_m_s:g} m/s",
        )

    def start_mission(self) -> None:
        mode = FlightMode.MISSION
        self.require(
            mavlink.MAV_CMD_DO_SET_MODE,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            mode.main,
            mode.sub,
            what="start the mission (AUTO/MISSION)",
        )

    def watch_mission(self, n_items: int, timeout_s: float) -> bool:
        """Until the last item is reached and the vehicle has disarmed (landed), or timeout.

        A vehicle whose heartbeats stop for ``self.timeout_s`` is reported as stopped.
        """
        deadline = time.monotonic() + timeout_s
        p = self.progress
        while time.monotonic() < deadline:
            self._pump(0.05)
            if time.monotonic() - p.last_heartbeat_wall > self.timeout_s:
                raise VehicleError(f"{self.vehicle_name} stopped sending heartbeats")
            if (n_items - 1) in p.reached and p.was_armed and not p.armed:
                return True
        return False


def _item_int(item, seq: int):
    """A MissionItem as MISSION_ITEM_INT at wire ``seq`` (PX4 numbering)."""
    scale = 1e7
    global_frames = (0, 3, 5, 6)
    x = item.x if not math.isnan(item.x) else math.nan
    y = item.y if not math.isnan(item.y) else math.nan
    if item.frame in global_frames:
        xi = 0x7FFFFFFF if math.isnan(x) else round(x * scale)
        yi = 0x7FFFFFFF if math.isnan(y) else round(y * scale)
    else:
        xi, yi = round(x), round(y)
    frame = {0: 5, 3: 6}.get(item.frame, item.frame)  # the _INT frames on the wire
    param1 = item.param1
    if item.command == MavCmd.DO_JUMP:  # its target is a wire seq: item number - 1 here
        param1 -= 1
    return mavlink.MAVLink_mission_item_int_message(
        1,
        1,
        seq,
        frame,
        item.command,
        1 if seq == 0 else 0,
        int(item.autocontinue),
        param1,
        item.param2,
        item.param3,
        item.param4,
        xi,
        yi,
        item.z,
        0,
    )
