"""10,000+ random and mutated frames at the ground-station endpoint of a running autopilot.

The simulator runs as a process (paced at real time), ``AutopilotRuntime.run`` in a thread of
this process, its ground-station link streaming to our receiver; a mission is uploaded first
and a GCS heartbeat is sent every 0.5 s throughout (as a connected ground station does). The
fuzzer then sends, from a plain UDP socket, in batches that the runtime has read completely
before the next one (its link's byte counter says so):

- random bytes (a third starting with the MAVLink 2 magic, a third with MAVLink 1's);
- frames of the messages that would change the vehicle (arm, set mode, mission count /
  clear, parameter set, takeoff, mission start, setpoints, GCS heartbeat) with 1-4 bits
  flipped, or cut short; any mutation that pymavlink's own parser still decodes to a known
  message is excluded (counted: a CRC-16 collision or a flipped length that lands on
  another frame), so every one sent must be dropped;
- valid frames of every message type the endpoint does not handle, random field values
  (heartbeats not from a GCS);
- valid frames of the handled types with random values addressed to another system or
  component;
- well-formed frames with invalid content: unknown commands, commands with NaN / Inf /
  out-of-range parameters or refused in this state (takeoff, land, RTL while disarmed),
  PARAM_SET of unknown names, wrong types, NaN / Inf / out-of-range values, setpoints with
  NaN / Inf in a used field or an unsupported frame / type_mask, mission requests of
  items that do not exist, partial lists, fence / rally types, and mission uploads whose
  item is invalid (unsupported frame or command, bad parameters).

Every reply the vehicle sends of the answering kinds (COMMAND_ACK, MISSION_ACK, PARAM_VALUE,
MISSION_REQUEST_INT, MISSION_ITEM_INT, MISSION_COUNT) is compared, batch by batch, with the
multiset the fuzz frames call for: COMMAND_ACK UNSUPPORTED for unknown commands, DENIED for
NaN / out-of-range parameters, TEMPORARILY_REJECTED for OFFBOARD without a stream,
PARAM_VALUE with the unchanged value for a refused set, MISSION_ACK with the specific
MAV_MISSION_RESULT for each invalid item, nothing for a frame not addressed to us or
dropped. At the end the runtime thread still runs, heartbeats kept coming, and nothing
changed: not armed, no failsafe, mode HOLD, same mission (version, items, current item),
same parameters (version and values), no setpoint accepted.
"""

from __future__ import annotations

import math
import random
import socket
import struct
import time
from collections import Counter

import pytest

from mavlink_bridge.framing import FrameParser, mavlink
from mavlink_bridge.gcs.authority import AuthorityConfig
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.parameters import ParamType, encode_param_value
from mavlink_bridge.gcs_client import GroundStation, _item_int
from tests.support.sitl_processes import REPO, InProcessAutopilot, free_udp_port
from uautopilot.cli.mission_files import load_mission

SEED = 20240611
MISSION = load_mission(REPO / "missions" / "survey_multi_alt.waypoints")  # 11 items
CHECKED = frozenset(
    {
        "COMMAND_ACK",
        "MISSION_ACK",
        "PARAM_VALUE",
        "MISSION_REQUEST_INT",
        "MISSION_ITEM_INT",
        "MISSION_COUNT",
    }
)
#: Commands the commander knows (everything else is UNSUPPORTED).
KNOWN_COMMANDS = frozenset({20, 21, 22, 176, 178, 224, 300, 400, 511, 512, 520})
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3  # MAV_RESULT
NAN, INF = math.nan, math.inf


def _fuzzer_ids(rng: random.Random) -> tuple[int, int]:
    """A sender that is neither the vehicle (1) nor the ground station of the upload."""
    return rng.randint(2, 250), rng.randint(0, 250)


class Fuzzer:
    """Builds the frames and what each should get back (a Counter of reply signatures)."""

    def __init__(self, rng: random.Random, params, mission_wire_count: int):
        self.rng = rng
        self.params = params  # ParameterTable of the runtime (specs and current values)
        self.wire_count = mission_wire_count
        self.excluded = 0  # mutations pymavlink still decodes: not sent

    # --- packing ---------------------------------------------------------------------------

    def pack(self, msg, ids: tuple[int, int] | None = None) -> bytes:
        sysid, compid = ids if ids is not None else _fuzzer_ids(self.rng)
        return msg.pack(mavlink.MAVLink(None, sysid, compid))

    def decodes(self, data: bytes) -> bool:
        """pymavlink's own parser (a fresh one) finds a known, CRC-checked message in it."""
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        try:
            msgs = parser.parse_buffer(data) or []
        except (mavlink.MAVError, struct.error, IndexError, ValueError):
            return False  # pymavlink raises on some garbage: then it decoded nothing
        return any(
            m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN") for m in msgs
        )

    # --- random values -----------------------------------------------------------------------

    def any_float(self) -> float:
        r = self.rng
        return r.choice(
            (NAN, INF, -INF, 0.0, -1.0, 1e38, -1e38, r.uniform(-1e6, 1e6), r.uniform(-10, 10))
        )

    def _value(self, typ: str):
        r = self.rng
        if typ in ("float", "double"):
            return self.any_float()
        bits = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64}
        ubits = {"uint8_t": 8, "uint16_t": 16, "uint32_t": 32, "uint64_t": 64}
        ubits["uint8_t_mavlink_version"] = 8
        if typ in bits:
            n = bits[typ]
            return r.randint(-(2 ** (n - 1)), 2 ** (n - 1) - 1)
        return r.randint(0, 2 ** ubits[typ] - 1)

    def random_message(self, cls, **fixed):
        """An instance of ``cls`` with random field values (``fixed`` ones as given)."""
        args = []
        for name, typ in zip(cls.fieldnames, cls.fieldtypes, strict=True):
            if name in fixed:
                args.append(fixed[name])
                continue
            n = cls.array_lengths[cls.ordered_fieldnames.index(name)]
            if typ == "char":
                size = self.rng.randint(0, max(n, 1))
                args.append(bytes(self.rng.randint(1, 255) for _ in range(size)))
            elif n:
                args.append([self._value(typ) for _ in range(n)])
            else:
                args.append(self._value(typ))
        return cls(*args)

    # --- the categories ------------------------------------------------------------------------

    def random_bytes(self) -> bytes:
        r = self.rng
        while True:
            data = bytes(r.getrandbits(8) for _ in range(r.randint(1, 300)))
            start = r.random()
            if start < 1 / 3:
                data = b"\xfd" + data
            elif start < 2 / 3:
                data = b"\xfe" + data
            if not self.decodes(data):
                return data
            self.excluded += 1

    def meaningful(self):
        """A valid message that would change the vehicle if it arrived intact."""
        r = self.rng
        cmd_long = mavlink.MAVLink_command_long_message
        choices = (
            cmd_long(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0),  # force arm
            cmd_long(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),  # arm
            cmd_long(1, 1, 176, 0, 1, 4, 4, 0, 0, 0, 0),  # AUTO/MISSION
            cmd_long(1, 1, 300, 0, NAN, NAN, 0, 0, 0, 0, 0),  # mission start
            cmd_long(1, 1, 224, 0, 3, 0, 0, 0, 0, 0, 0),  # set mission current
            cmd_long(1, 1, 178, 0, 1, 7.5, -1, 0, 0, 0, 0),  # change speed
            cmd_long(1, 1, 511, 0, 33, 1e5, 0, 0, 0, 0, 0),  # message interval
            mavlink.MAVLink_command_int_message(1, 1, 6, 22, 0, 0, 0, 0, 0, 0, 0, 0, 5.0),
            mavlink.MAVLink_set_mode_message(1, 1, 4 << 16 | 4 << 24),
            mavlink.MAVLink_mission_count_message(1, 1, r.randint(1, 20), 0),
            mavlink.MAVLink_mission_clear_all_message(1, 1, 0),
            mavlink.MAVLink_mission_set_current_message(1, 1, 2),
            mavlink.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 7.0, 9),
            mavlink.MAVLink_param_set_message(1, 1, b"MPC_XY_CRUISE", 3.0, 9),
            mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, 1, 2552, 1.0, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0.5, 0
            ),
            mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3),  # a GCS
            mavlink.MAVLink_mission_item_int_message(
                1, 1, 0, 6, 16, 0, 1, 0, 0, 0, NAN, 473977420, 85455940, 10.0, 0
            ),
        )
        return r.choice(choices)

    def bit_flipped(self) -> bytes:
        r = self.rng
        while True:
            frame = bytearray(self.pack(self.meaningful()))
            for bit in r.sample(range(len(frame) * 8), r.randint(1, 4)):  # distinct bits
                frame[bit // 8] ^= 1 << (bit % 8)
            data = bytes(frame)
            if not self.decodes(data):
                return data
            self.excluded += 1

    def truncated(self) -> bytes:
        frame = self.pack(self.meaningful())
        return frame[: self.rng.randint(1, len(frame) - 1)]

    def unhandled_type(self, classes):
        """A random message of a type the endpoint does not handle."""
        cls = self.rng.choice(classes)
        fixed = {}
        if cls is mavlink.MAVLink_heartbeat_message:
            fixed["type"] = self.rng.choice([t for t in range(0, 40) if t != 6])
        return self.random_message(cls, **fixed)

    def wrong_target(self, classes):
        """A random message of a handled type, addressed to another system or component."""
        cls = self.rng.choice(classes)
        if self.rng.random() < 0.5:
            target = (self.rng.randint(2, 255), self.rng.choice((0, 1, self.rng.randint(2, 255))))
        else:
            target = (self.rng.choice((0, 1)), self.rng.randint(2, 255))
        return self.random_message(cls, target_system=target[0], target_component=target[1])

    def invalid_command(self, ids):
        """(message, expected COMMAND_ACK result) for a command that must be refused."""
        r = self.rng
        to = r.choice(((1, 1), (1, 0), (0, 0), (0, 1)))
        p = [self.any_float() for _ in range(7)]
        kind = r.randrange(14)
        if kind == 0 or kind == 1:  # unknown command, random params
            c = r.randint(0, 65535)
            while c in KNOWN_COMMANDS:
                c = r.randint(0, 65535)
            result = UNSUPPORTED
        elif kind == 2:  # arm/disarm with a NaN / Inf / non-0/1 param1
            c, p[0] = 400, r.choice((NAN, INF, -INF, 0.5, 2.0, -1.0, 1e9))
            result = DENIED
        elif kind == 3:  # set mode with a non-number where a number is needed
            c = 176
            which = r.randrange(3)
            p[0], p[1], p[2] = 1.0, 4.0, 3.0
            p[which] = r.choice((NAN, INF, -INF, 1.5))
            result = DENIED
        elif kind == 4:  # modes we do not fly: MANUAL, ALTCTL, POSCTL, STABILIZED, READY, ...
            c = 176
            main, sub = r.choice(((1, 0), (2, 0), (3, 0), (5, 0), (7, 0), (4, 1), (4, 7), (9, 0)))
            p[0], p[1], p[2] = 1.0, float(main), float(sub)
            result = DENIED
        elif kind == 5:  # set mode without the custom-mode flag
            c, p[0], p[1], p[2] = 176, r.choice((0.0, 128.0, 64.0)), 4.0, 4.0
            result = DENIED
        elif kind == 6:  # OFFBOARD: no valid setpoint ever streams here
            c, p[0], p[1], p[2] = 176, 1.0, 6.0, 0.0
            result = TEMP_REJECTED
        elif kind == 7:  # takeoff while disarmed (or with an infinite altitude): refused;
            # land / RTL disarmed on the ground: nothing to do, accepted as PX4 does
            c = r.choice((22, 21, 20))
            result = DENIED if c == 22 else ACCEPTED
        elif kind == 8:  # change speed: NaN, a climb/descent type, a non-positive speed
            c = 178
            p[0], p[1] = r.choice(((NAN, 5.0), (1.0, NAN), (2.0, 5.0), (1.0, 0.0), (1.0, -7.0)))
            result = DENIED
        elif kind == 9:  # mission start from an item that is not an integer
            c, p[0] = 300, r.choice((INF, -INF, 1.5, -3.0))
            result = DENIED
        elif kind == 10:  # set mission current: NaN, a fraction, out of range
            c, p[0] = 224, r.choice((NAN, INF, 0.5, -2.0, 70000.0))
            result = DENIED
        elif kind == 11:  # message interval / request message with a NaN message id
            c, p[0] = r.choice((511, 512)), r.choice((NAN, INF, -5.0, 2.5))
            result = DENIED
        elif kind == 12:  # mission start / set current of an item the mission does not have
            c, p[0] = r.choice((300, 224)), float(r.randint(self.wire_count, 65534))
            result = DENIED
        else:  # set message interval with a NaN interval
            c, p[0], p[1] = 511, 33.0, NAN
            result = DENIED
        if r.random() < 0.5:
            msg = mavlink.MAVLink_command_long_message(to[0], to[1], c, r.randint(0, 255), *p)
        else:
            frame = r.choice((0, 3, 5, 6))
            x, y = r.randint(-(2**31), 2**31 - 1), r.randint(-(2**31), 2**31 - 1)
            msg = mavlink.MAVLink_command_int_message(
                to[0], to[1], frame, c, 0, 0, p[0], p[1], p[2], p[3], x, y, p[6]
            )
        return msg, ("COMMAND_ACK", c, result, ids[0], ids[1])

    def invalid_param_set(self):
        """(PARAM_SET, expected reply) for a set that must be refused."""
        r = self.rng
        specs = self.params.specs
        to = r.choice(((1, 1), (1, 0), (0, 0)))
        if r.random() < 0.2:  # no such parameter (a plausible name, or any bytes)
            if r.random() < 0.5:
                name = "".join(r.choice("ABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789") for _ in range(12))
                raw = name.encode()
            else:
                raw = bytes(r.randint(1, 255) for _ in range(r.randint(1, 16)))
            if raw.decode("ascii", "replace") in self.params.values.names:
                raw += b"\x7f"
            msg = mavlink.MAVLink_param_set_message(to[0], to[1], raw, r.uniform(-9, 9), 9)
            return msg, None
        spec = r.choice(specs)
        if r.random() < 0.25:  # the wrong type
            ptype = r.choice([t for t in range(1, 11) if t != int(spec.type)])
            value = r.uniform(-100, 100)
        elif spec.type == ParamType.REAL32:
            ptype = 9
            span = max(abs(spec.max), abs(spec.min), 1.0)
            value = r.choice(
                (
                    NAN,
                    INF,
                    -INF,
                    spec.max + span * r.uniform(0.01, 10),
                    spec.min - span * r.uniform(0.01, 10),
                )
            )
        else:
            ptype = 6
            bad = r.choice((spec.max + r.randint(1, 1000), spec.min - r.randint(1, 1000)))
            value = encode_param_value(int(bad), ParamType.INT32)
        msg = mavlink.MAVLink_param_set_message(to[0], to[1], spec.name.encode(), value, ptype)
        current = encode_param_value(self.params.values[spec.name], spec.type)
        return msg, ("PARAM_VALUE", spec.name, struct.pack("<f", current))

    def invalid_setpoint(self):
        """A setpoint the receiver must refuse: NaN / Inf in a used field, a bad frame or
        type_mask, or an unsupported frame."""
        r = self.rng
        to = r.choice(((1, 1), (1, 0), (0, 0)))
        bad = r.choice((NAN, INF, -INF))
        if r.random() < 0.5:
            mask = r.choice((2552, 2503))
            f = [r.uniform(-20, 20) for _ in range(9)] + [r.uniform(-3, 3), 0.0]
            used = [0, 1, 2, 9] if mask == 2552 else [3, 4, 5, 9]
            kind = r.randrange(3)
            frame = 1
            if kind == 0:
                f[r.choice(used)] = bad
            elif kind == 1:
                frame = r.choice((0, 2, 3, 4, 5, 6, 10, 11, 12, 20))
            else:
                mask = r.choice((0x1000 | 2552, 0x8000 | 2503, 0xFFFF, 4095))
                f[r.choice(used)] = bad if r.random() < 0.5 else f[0]
            return mavlink.MAVLink_set_position_target_local_ned_message(
                r.randint(0, 2**32 - 1), to[0], to[1], frame, mask, *f
            )
        mask = r.choice((2552, 2503))
        lat, lon = 473977420 + r.randint(-1000, 1000), 85455940 + r.randint(-1000, 1000)
        f = [r.uniform(-5, 5) for _ in range(7)] + [r.uniform(-3, 3), 0.0]
        frame = 6
        if r.random() < 0.5:
            if mask == 2552:
                f[r.choice((0, 7))] = bad  # alt or yaw
            else:
                f[r.choice((1, 2, 3, 7))] = bad
        else:
            frame = r.choice((1, 2, 4, 7, 8, 9, 10, 11, 12, 20))
        return mavlink.MAVLink_set_position_target_global_int_message(
            r.randint(0, 2**32 - 1), to[0], to[1], frame, mask, lat, lon, *f
        )

    def invalid_mission_request(self, ids):
        """(message, expected reply) for mission requests that must be refused."""
        r = self.rng
        to = r.choice(((1, 1), (1, 0), (0, 0)))
        kind = r.randrange(5)
        if kind == 0:  # an item the mission does not have
            seq = r.randint(self.wire_count, 65535)
            cls = r.choice(
                (
                    mavlink.MAVLink_mission_request_int_message,
                    mavlink.MAVLink_mission_request_message,
                )
            )
            return cls(to[0], to[1], seq, 0), ("MISSION_ACK", 13, 0, *ids)
        if kind == 1:  # partial lists are not supported
            cls = r.choice(
                (
                    mavlink.MAVLink_mission_write_partial_list_message,
                    mavlink.MAVLink_mission_request_partial_list_message,
                )
            )
            msg = cls(to[0], to[1], r.randint(-10, 100), r.randint(-10, 100), 0)
            return msg, ("MISSION_ACK", 3, 0, *ids)
        if kind == 2:  # a fence or rally item that does not exist
            mtype = r.choice((1, 2))
            msg = mavlink.MAVLink_mission_request_int_message(
                to[0], to[1], r.randint(0, 65535), mtype
            )
            return msg, ("MISSION_ACK", 13, mtype, *ids)
        if kind == 3:  # a mission type that does not exist
            mtype = r.randint(3, 254)
            msg = r.choice(
                (
                    mavlink.MAVLink_mission_request_list_message(to[0], to[1], mtype),
                    mavlink.MAVLink_mission_clear_all_message(to[0], to[1], mtype),
                )
            )
            return msg, ("MISSION_ACK", 3, mtype, *ids)
        # an item when no upload is in progress, an ACK when nothing is pending: ignored
        if r.random() < 0.5:
            msg = self.random_message(
                mavlink.MAVLink_mission_item_int_message,
                target_system=to[0],
                target_component=to[1],
                mission_type=0,
            )
        else:
            msg = mavlink.MAVLink_mission_ack_message(to[0], to[1], r.randint(0, 255), 0)
        return msg, None

    def invalid_item(self, seq: int):
        """(MISSION_ITEM_INT at wire ``seq``, the MAV_MISSION_RESULT it must get)."""
        r = self.rng
        lat, lon = 473977420, 85455940

        def item(frame, command, p1=0.0, p2=0.0, p3=0.0, p4=NAN, x=lat, y=lon, z=10.0, **kw):
            return mavlink.MAVLink_mission_item_int_message(
                1, 1, seq, frame, command, kw.get("current", 0), kw.get("auto", 1),
                p1, p2, p3, p4, x, y, z, 0,
            )  # fmt: skip

        kind = r.randrange(12)
        if kind == 0:
            c = r.randint(1, 65535)
            while c in (16, 17, 19, 20, 21, 22, 115, 178):
                c = r.randint(1, 65535)
            return item(r.choice((2, 3, 6)), c), 3  # UNSUPPORTED
        if kind == 1:
            return item(r.choice((1, 4, 7, 8, 9, 10, 11, 12, 21)), 16), 2  # UNSUPPORTED_FRAME
        if kind == 2:
            return item(6, 16, p1=-r.uniform(0.1, 100)), 6  # negative hold time
        if kind == 3:
            return item(6, 16, p2=-r.uniform(0.1, 100)), 7  # negative acceptance radius
        if kind == 4:
            return item(6, 16, z=NAN), 12  # waypoint without altitude
        if kind == 5:
            return item(6, 16, x=r.choice((950000000, -950000000, 2147483646))), 10
        if kind == 6:
            return item(6, 16, y=r.choice((1900000000, -1900000000))), 11
        if kind == 7:
            which = r.randrange(4)
            params = [0.0, 0.0, 0.0, 0.0]
            params[which] = r.choice((INF, -INF))
            return item(6, 16, *params), 6 + which  # INVALID_PARAMn
        if kind == 8:
            return item(2, 178, p1=r.choice((4.0, 7.0, -1.0, NAN)), p2=5.0), 6
        if kind == 9:
            return item(2, 178, p1=1.0, p2=r.choice((0.0, -5.0, NAN))), 7
        if kind == 10:
            return item(6, 22, z=r.choice((0.0, -3.0))), 12  # takeoff not above home
        return item(6, 16, current=r.randint(2, 255)), 5  # INVALID


def _decoded_signature(msg) -> tuple | None:
    kind = msg.get_type()
    if kind not in CHECKED:
        return None
    if kind == "COMMAND_ACK":
        return (kind, msg.command, msg.result, msg.target_system, msg.target_component)
    if kind == "MISSION_ACK":
        return (kind, msg.type, msg.mission_type, msg.target_system, msg.target_component)
    if kind == "PARAM_VALUE":
        return (kind, msg.param_id, struct.pack("<f", msg.param_value))
    return (kind, msg.seq)


class Session:
    """The fuzzer's sockets and the bookkeeping of one run."""

    def __init__(self, ap: InProcessAutopilot, gs: GroundStation):
        self.ap = ap
        self.gs = gs
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.vehicle = ap.gcs_link.local_address
        self.sent_bytes = 0
        self.sent_frames = 0
        self.heartbeats: list[float] = []
        self.heartbeats_sent = 0
        self.unexpected: list = []
        self._base_bytes = ap.gcs_link.stats.bytes_in
        self._last_hb = -math.inf
        self._gcs_mav = mavlink.MAVLink(None, 255, 190)
        self._parser = FrameParser()

    def close(self) -> None:
        self.sock.close()

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.vehicle)
        self.sent_bytes += len(data)
        self.sent_frames += 1

    def gcs_heartbeat(self) -> None:
        if time.monotonic() - self._last_hb >= 0.5:
            hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(self._gcs_mav)
            self.sock.sendto(hb, self.vehicle)
            self.sent_bytes += len(hb)
            self.heartbeats_sent += 1
            self._last_hb = time.monotonic()

    def settle(self) -> None:
        """Until the runtime has read every byte sent, then until it has run 3 more control
        steps (bounded): the answers of the poll that read the last bytes are out (a poll
        sends them at once, what its pieces' ticks owe goes out in the next steps). Counted
        in the runtime's steps, not wall time: on a loaded machine 12 ms were not 3 steps."""
        deadline = time.monotonic() + 5.0
        link, rt = self.ap.gcs_link, self.ap.runtime
        while link.stats.bytes_in - self._base_bytes < self.sent_bytes:
            assert self.ap.thread.is_alive(), f"the runtime died: {self.ap.error!r}"
            assert time.monotonic() < deadline, "the runtime stopped reading its link"
            time.sleep(0.001)
        steps = rt.steps
        while rt.steps < steps + 3:
            assert self.ap.thread.is_alive(), f"the runtime died: {self.ap.error!r}"
            assert time.monotonic() < deadline, "the runtime stopped stepping"
            time.sleep(0.001)

    def replies(self, wait_s: float = 0.0) -> list:
        """The vehicle's messages to the fuzzer (answers go to whoever asked; what is
        broadcast reaches it too, as a peer of the open link), waiting up to ``wait_s`` at the
        ground station, which counts the vehicle's heartbeats."""
        for rx in self.gs.link.recv(wait_s):
            msg = rx.msg
            if msg.get_type() == "HEARTBEAT" and (msg.get_srcSystem(), msg.get_srcComponent()) == (
                1,
                1,
            ):
                self.heartbeats.append(time.monotonic())
        out = []
        self.sock.setblocking(False)
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                break
            for msg, _ in self._parser.parse_datagram(data):
                if (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1):
                    out.append(msg)
        return out

    def drain(self) -> Counter:
        got: Counter = Counter()
        while True:
            msgs = self.replies(0.0)
            if not msgs:
                return got
            for msg in msgs:
                sig = _decoded_signature(msg)
                if sig is not None:
                    got[sig] += 1

    def batch(self, frames: list[bytes], expected: Counter) -> None:
        for data in frames:
            self.send(data)
        self.gcs_heartbeat()
        self.settle()
        got = self.drain()
        if got != expected:
            self.unexpected.append((got - expected, expected - got))

    def wait_for(self, kind: str, limit_s: float = 2.0):
        deadline = time.monotonic() + limit_s
        while time.monotonic() < deadline:
            for msg in self.replies(0.01):
                if msg.get_type() == kind:
                    return msg
        return None


#: the fuzzer is let in (an open udpin, every system id it uses obeyed) so that what is tested
#: here is what the pieces do with what they get; tests/peers/test_hostile_peers.py keeps the
#: same frames out with the default authority
OPEN = AuthorityConfig(gcs_sysids=(2, 255))


@pytest.fixture
def fuzz_target(tmp_path):
    with InProcessAutopilot(
        tmp_path, 0, gcs_url="udpin:127.0.0.1:0?peer=any", authority=OPEN
    ) as ap:
        ap.wait_steps(10)
        gs = GroundStation(f"udpout:127.0.0.1:{ap.gcs_link.local_address[1]}", timeout_s=5.0)
        try:
            gs.wait_heartbeat(10.0)
            gs.upload(MISSION)
            # the upload's last frames (a resent item, say) are read before the fuzzer counts
            deadline = time.monotonic() + 5.0
            while ap.gcs_link.stats.bytes_in < gs.link.stats.bytes_out:
                assert time.monotonic() < deadline, "the runtime stopped reading its link"
                time.sleep(0.001)
            session = Session(ap, gs)
            try:
                yield session
            finally:
                session.close()
        finally:
            gs.close()


@pytest.mark.slow
def test_10000_random_and_mutated_frames_change_nothing_and_get_the_proper_answers(
    fuzz_target,
):
    s = fuzz_target
    rt = s.ap.runtime
    rng = random.Random(SEED)
    before = {
        "mission_version": rt.missions.mission_version,
        "items": rt.missions.active_mission.items,
        "current": rt.missions.current_seq,
        "params_version": rt.params.version,
        "params": rt.params.values,
        "steps": rt.steps,
    }
    assert not rt.commander.armed and rt.commander.mode is FlightMode.HOLD
    fuzz = Fuzzer(rng, rt.params, rt.missions.wire_count)
    handled = frozenset().union(*(piece.HANDLES for piece in rt.endpoint.pieces))
    assert {"COMMAND_LONG", "MISSION_COUNT", "PARAM_SET", "HEARTBEAT"} <= handled
    classes = list(mavlink.mavlink_map.values())
    # heartbeats are handled (the failsafe watches GCS ones): sent as "unhandled", not a GCS
    unhandled = [c for c in classes if c.msgname not in handled]
    unhandled.append(mavlink.MAVLink_heartbeat_message)
    handled_targeted = [
        c for c in classes if c.msgname in handled and "target_system" in c.fieldnames
    ]
    counts: Counter = Counter()
    t0 = time.monotonic()
    offboard_rejected0 = rt.offboard.rejected

    # 1. garbage and damaged frames: all dropped by the link, nothing may come back
    frames_in0, heartbeats0 = s.ap.gcs_link.stats.frames_in, s.heartbeats_sent
    for _ in range(45):
        frames = []
        for _ in range(100):
            k = rng.random()
            if k < 0.45:
                frames.append(fuzz.random_bytes())
                counts["random bytes"] += 1
            elif k < 0.9:
                frames.append(fuzz.bit_flipped())
                counts["bit-flipped"] += 1
            else:
                frames.append(fuzz.truncated())
                counts["truncated"] += 1
        s.batch(frames, Counter())
    decoded = s.ap.gcs_link.stats.frames_in - frames_in0
    assert decoded == s.heartbeats_sent - heartbeats0  # only our GCS heartbeats got through

    # 2. valid frames the endpoint must ignore: types it does not handle, others' targets
    for _ in range(25):
        frames = []
        for _ in range(100):
            if rng.random() < 0.6:
                frames.append(fuzz.pack(fuzz.unhandled_type(unhandled)))
                counts["unhandled type"] += 1
            else:
                frames.append(fuzz.pack(fuzz.wrong_target(handled_targeted)))
                counts["wrong target"] += 1
        s.batch(frames, Counter())

    # 3. well-formed frames with invalid content: each refused with its answer
    setpoints = 0
    for _ in range(30):
        frames, expected = [], Counter()
        for _ in range(100):
            k = rng.random()
            ids = _fuzzer_ids(rng)
            if k < 0.45:
                msg, sig = fuzz.invalid_command(ids)
                counts["invalid command"] += 1
            elif k < 0.65:
                msg, sig = fuzz.invalid_param_set()
                counts["invalid PARAM_SET"] += 1
            elif k < 0.85:
                msg, sig = fuzz.invalid_setpoint(), None
                setpoints += 1
                counts["invalid setpoint"] += 1
            else:
                msg, sig = fuzz.invalid_mission_request(ids)
                counts["invalid mission request"] += 1
            frames.append(fuzz.pack(msg, ids))
            if sig is not None:
                expected[sig] += 1
        s.batch(frames, expected)

    # 4. mission uploads with an invalid item: the specific MISSION_ACK, old mission kept
    upload_results: Counter = Counter()
    for _ in range(60):
        ids = _fuzzer_ids(rng)
        n = rng.randint(2, 15)
        s.send(fuzz.pack(mavlink.MAVLink_mission_count_message(1, 1, n, 0), ids))
        req = s.wait_for("MISSION_REQUEST_INT")
        assert req is not None and req.seq == 0 and req.target_system == ids[0]
        seq = 0
        if rng.random() < 0.4:  # a valid first item, the bad one second
            good = mavlink.MAVLink_mission_item_int_message(
                1, 1, 0, 6, 16, 0, 1, 0, 0, 0, NAN, 473977420, 85455940, 10.0, 0
            )
            s.send(fuzz.pack(good, ids))
            req = s.wait_for("MISSION_REQUEST_INT")
            assert req is not None and req.seq == 1
            seq = 1
        bad, result = fuzz.invalid_item(seq)
        s.send(fuzz.pack(bad, ids))
        ack = s.wait_for("MISSION_ACK")
        assert ack is not None, "no MISSION_ACK for an invalid item"
        assert (ack.type, ack.target_system, ack.target_component) == (result, *ids), (
            f"item {bad} got {ack.type}, expected {result}"
        )
        upload_results[result] += 1
        counts["bad mission upload"] += 1
        s.gcs_heartbeat()
    # a cancelled upload: count, one item, then the uploader's own error ACK
    ids = _fuzzer_ids(rng)
    s.send(fuzz.pack(mavlink.MAVLink_mission_count_message(1, 1, 5, 0), ids))
    assert s.wait_for("MISSION_REQUEST_INT") is not None
    s.send(fuzz.pack(mavlink.MAVLink_mission_ack_message(1, 1, 15, 0), ids))
    s.settle()
    assert not rt.missions.upload_in_progress

    # the vehicle ran on: heartbeats through all of it and after
    t_end = time.monotonic()
    while time.monotonic() - t_end < 1.2:
        s.replies(0.1)
    assert s.ap.thread.is_alive(), f"the runtime died: {s.ap.error!r}"
    assert s.ap.error is None
    s.ap.procs.check_running()
    gaps = [b - a for a, b in zip(s.heartbeats, s.heartbeats[1:], strict=False)]
    total = sum(counts.values())
    stats = s.ap.gcs_link.stats
    print(
        f"\n{total} fuzz frames in {t_end - t0:.1f} s: {dict(counts)}; "
        f"{fuzz.excluded} mutations excluded (pymavlink decodes them); vehicle link: "
        f"bad_crc {stats.bad_crc}, unknown_id {stats.unknown_id}, malformed {stats.malformed}, "
        f"frames_in {stats.frames_in}; {len(s.heartbeats)} heartbeats, longest gap "
        f"{max(gaps):.2f} s; mission ACKs {dict(upload_results)}"
    )
    assert total >= 10_000
    assert not s.unexpected, f"{len(s.unexpected)} batches got other answers: {s.unexpected[:3]}"
    assert max(gaps) < 1.5 and s.heartbeats[-1] > t_end
    assert rt.steps > before["steps"]
    # nothing changed
    assert not rt.commander.armed
    assert not rt.commander.failsafe
    assert rt.commander.mode is FlightMode.HOLD
    assert rt.missions.mission_version == before["mission_version"]
    assert rt.missions.active_mission.items == before["items"]
    assert rt.guidance.mission.items == before["items"]
    assert rt.missions.current_seq == before["current"]
    assert rt.params.version == before["params_version"]
    assert rt.params.values == before["params"]
    assert rt.offboard.accepted == 0
    assert rt.authority.not_for_us >= counts["wrong target"]  # the endpoint drops them
    assert rt.offboard.rejected - offboard_rejected0 == setpoints
    assert len(upload_results) >= 8  # most MAV_MISSION_RESULTs were exercised


@pytest.mark.parametrize("command", [300, 224])
@pytest.mark.parametrize("mission", [None, MISSION])
def test_mission_start_or_set_current_of_a_missing_item_is_denied_not_a_crash(command, mission):
    """Found by the fuzzer: MISSION_START / DO_SET_MISSION_CURRENT with a wire seq the mission
    does not have raised InvalidInputError out of endpoint.poll and ended the autopilot."""
    from mavlink_bridge.runtime import AutopilotRuntime, RuntimeConfig

    rt = AutopilotRuntime(RuntimeConfig(gcs_urls=(f"udpout:127.0.0.1:{free_udp_port()}",)))
    try:
        if mission is not None:  # uploaded through the mission protocol
            for msg in [mavlink.MAVLink_mission_count_message(1, 1, len(mission.items), 0)] + [
                _item_int(item, seq) for seq, item in enumerate(mission.items)
            ]:
                msg.pack(mavlink.MAVLink(None, 255, 190))
                rt.missions.handle(msg, None, 0.0)
            assert rt.missions.wire_count == len(mission.items)
            rt.guidance.set_mission(rt.missions.active_mission)
        msg = mavlink.MAVLink_command_long_message(1, 1, command, 0, 5000, 0, 0, 0, 0, 0, 0)
        msg.pack(mavlink.MAVLink(None, 255, 190))  # sets the sender ids the ACK targets
        out = rt.commander.handle(msg, ("127.0.0.1", 14550), 1.0)
        acks = [m for m in out if m.get_type() == "COMMAND_ACK"]
        texts = " ".join(m.text for m in out if m.get_type() == "STATUSTEXT")
        assert [(a.command, a.result, a.target_system) for a in acks] == [(command, DENIED, 255)]
        assert "wire seq 5000 does not exist" in texts
        assert rt.commander.mode is FlightMode.HOLD
    finally:
        rt.close()
