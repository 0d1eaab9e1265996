"""MAVLink framing on bytes: find, check and decode frames; pack messages (no sockets).

``mavlink`` is ``pymavlink.dialects.v20.common`` imported directly (MAVLink 2 framing, the
common dialect), so no process-wide environment variable (MAVLINK20, MAVLINK_DIALECT) is read
or set, and ``mavutil`` is never used. This module and ``mavlink_bridge.link`` (the sockets)
are the one pymavlink wrapper: nothing else in the project imports pymavlink.
Framing, decoding and (for the message types whose fields are all numbers: every hot one)
packing are ours, the message classes pymavlink's (:class:`_PackPlan` gives pymavlink's bytes
at about half its cost). pymavlink's stream parser
(``MAVLink.parse_char`` / ``parse_buffer``) has three pitfalls for a vehicle link (see
docs/mavlink.md §11, tests/mavlink_bridge):

1. It keeps one byte buffer for everything it is fed. A UDP datagram ``FD FF ...`` makes it
   wait for 267 bytes, so it swallows the next valid datagrams; with ``robust_parsing`` off,
   garbage makes the buffer grow without bound.
2. When a candidate frame fails (bad CRC, bad length) it skips the whole claimed length
   (up to 279 bytes) instead of looking for the next start byte inside it, so garbage that
   happens to contain 0xFD loses the valid frame that follows it in the same datagram.
3. A frame whose message id the dialect does not know comes back as ``UNKNOWN_<id>`` without
   any CRC check, and ``MAV_IGNORE_CRC`` in the environment switches CRC checks off.

So :class:`FrameParser` finds frames itself: it looks for a start byte (0xFD MAVLink 2, 0xFE
MAVLink 1, which MAVProxy sends until it hears MAVLink 2), checks the header and the CRC with
the message's CRC_EXTRA, and only then decodes the frame into pymavlink's message object
(:func:`decode_frame`: the same object ``MAVLink.decode`` builds, at a third of its cost). A
candidate that fails is resynchronised from the next byte (skipped whole only when a frame
plausibly ends there: the end of the datagram or another start byte), so no valid frame is
lost behind garbage. Each UDP datagram is parsed on its own (no state carried between
datagrams); a TCP stream keeps at most one incomplete frame (< 280 bytes) between reads.
Unknown message ids, bad CRCs and undecodable frames are dropped and counted in
:class:`LinkStats`, never returned.
"""

from __future__ import annotations

import operator
import re
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from uautopilot.errors import InvalidInputError

__all__ = [
    "BAD_CRC",
    "GOOD",
    "NEED_MORE",
    "NOT_FRAME",
    "UNKNOWN_ID",
    "FrameParser",
    "LinkStats",
    "decode_frame",
    "mavlink",
]


# --- framing constants (MAVLink 1 and 2 wire format) -------------------------------------------
STX_V2 = 0xFD
STX_V1 = 0xFE
_HEADER_V2 = 10
_HEADER_V1 = 6
_SIGNATURE_LEN = 13
_IFLAG_SIGNED = 0x01
#: the longest frame: MAVLink 2 header + 255 payload bytes + CRC + signature.
MAX_FRAME_LEN = _HEADER_V2 + 255 + 2 + _SIGNATURE_LEN
_START = re.compile(b"[\xfd\xfe]")

#: message id -> its CRC_EXTRA byte, for every message of the common dialect.
_CRC_EXTRA: dict[int, bytes] = {
    msgid: bytes((cls.crc_extra,)) for msgid, cls in mavlink.mavlink_map.items()
}

if mavlink.mcrf4xx is not None:  # fastcrc, which pymavlink itself uses when it is installed
    _mcrf4xx = mavlink.mcrf4xx
else:  # pragma: no cover - only without fastcrc

    def _mcrf4xx(data, crc):
        acc = mavlink.x25crc()
        acc.crc = crc
        acc.accumulate(bytes(data))
        return acc.crc


class _DecodePlan:
    """How to turn one message type's payload into its constructor arguments (built once).

    It reproduces pymavlink's ``MAVLink.decode`` for that type (zero-padding of truncated
    MAVLink 2 payloads, wire order to field order, arrays as lists, strings stripped of their
    trailing NULs) without recomputing the field layout on every frame, which is most of
    decode's cost; tests/mavlink_bridge/test_link.py checks the result against decode() for every
    message of the dialect.
    """

    __slots__ = ("byte_fields", "cls", "size", "take", "unpack")

    def __init__(self, cls: type[mavlink.MAVLink_message]):
        self.cls = cls
        self.unpack = cls.unpacker.unpack
        self.size = cls.unpacker.size
        orders = list(cls.orders)
        lengths = list(cls.lengths)
        if sum(lengths) == len(lengths):  # no numeric arrays: a permutation of the tuple
            if len(orders) == 1:
                only = orders[0]
                self.take = lambda t: (t[only],)
            else:
                self.take = operator.itemgetter(*orders)
        else:
            spans = [(sum(lengths[:order]), lengths[order]) for order in orders]

            def take(t, spans=spans):
                return [t[tip] if n == 1 else list(t[tip : tip + n]) for tip, n in spans]

            self.take = take
        probe = self.take(self.unpack(bytes(self.size)))
        self.byte_fields = tuple(i for i, v in enumerate(probe) if isinstance(v, bytes))


_PLANS: dict[int, _DecodePlan] = {}
_ZEROS = bytes(256)


def _plan(msgid: int) -> _DecodePlan:
    plan = _PLANS.get(msgid)
    if plan is None:
        plan = _PLANS[msgid] = _DecodePlan(mavlink.mavlink_map[msgid])
    return plan


_HEADER_V2_PACK = struct.Struct("<BBBBBBHB").pack  # the MAVLink 2 header after its start byte
_STX_V2_BYTE = bytes((STX_V2,))


class _PackPlan:
    """How to pack one message type as pymavlink's ``msg.pack(mav)`` does, faster (built once).

    pymavlink's pack hands the message's fields, in wire order with the arrays spread out, to
    the class's ``struct.Struct`` and frames the payload (MAVLink 2 trailing-zero truncation,
    header, CRC with CRC_EXTRA) in about 3-5 us, most of it the framing's objects. This gives
    the same Struct the same values in the same order and frames them with one header pack and
    fastcrc: the same bytes (tests/mavlink_bridge/test_link.py packs every message of the
    dialect both ways). Only for types whose fields are all numbers: pymavlink packs the char
    fields from private ``_<name>_raw`` attributes, so those keep its own pack.
    """

    __slots__ = ("crc_extra", "msgid", "payload")

    def __init__(self, cls: type[mavlink.MAVLink_message]):
        self.msgid = cls.id
        self.crc_extra = bytes((cls.crc_extra,))
        names = list(cls.ordered_fieldnames)  # wire order
        counts = list(cls.array_lengths)  # wire order too: 0 for a scalar
        pack = cls.unpacker.pack
        get = operator.attrgetter(*names)
        if len(names) == 1:
            only = names[0]
            get = lambda msg: (getattr(msg, only),)  # noqa: E731 - attrgetter of one name
        if not any(counts):
            self.payload = lambda msg: pack(*get(msg))
        else:
            pairs = tuple(enumerate(counts))

            def payload(msg):
                values = get(msg)
                args = []
                for i, n in pairs:
                    if n:
                        args.extend(values[i][:n])  # pymavlink packs v[0] .. v[n - 1]
                    else:
                        args.append(values[i])
                return pack(*args)

            self.payload = payload

    @staticmethod
    def supports(cls: type[mavlink.MAVLink_message]) -> bool:
        return "char" not in cls.fieldtypes and "s" not in cls.unpacker.format

    def frame(self, msg, seq: int, system_id: int, component_id: int) -> bytes:
        """The MAVLink 2 frame of ``msg`` (unsigned); raises what struct raises for bad fields."""
        payload = self.payload(msg)
        payload = payload.rstrip(b"\x00") or payload[:1]  # MAVLink 2: at least one byte
        msgid = self.msgid
        body = (
            _HEADER_V2_PACK(
                len(payload), 0, 0, seq, system_id, component_id, msgid & 0xFFFF, msgid >> 16
            )
            + payload
        )
        crc = _mcrf4xx(self.crc_extra, _mcrf4xx(body, 0xFFFF))
        return _STX_V2_BYTE + body + crc.to_bytes(2, "little")


_PACK_PLANS: dict[type, _PackPlan | None] = {}
#: what packing a message with a bad field value raises (struct, a missing attribute, ...)
PACK_ERRORS = (struct.error, TypeError, ValueError, AttributeError, OverflowError, IndexError)


def pack_plan(cls: type) -> _PackPlan | None:
    """The pack plan of a message class of the dialect (None: pymavlink's own pack)."""
    try:
        return _PACK_PLANS[cls]
    except KeyError:
        pass
    plan = None
    if mavlink.mavlink_map.get(getattr(cls, "id", None)) is cls and _PackPlan.supports(cls):
        plan = _PackPlan(cls)
    _PACK_PLANS[cls] = plan
    return plan


def decode_frame(raw: bytes) -> mavlink.MAVLink_message:
    """Decode exactly one frame (e.g. ``msg.pack(mav)`` in a test) into the message object
    pymavlink's ``MAVLink.decode`` builds; InvalidInputError unless it is one whole frame of
    the common dialect with a correct CRC."""
    raw = bytes(raw)
    if not raw or raw[0] not in (STX_V2, STX_V1):
        raise InvalidInputError("decode_frame: the bytes do not start with a MAVLink start byte")
    result, total = FrameParser.check(raw, 0, len(raw))
    reasons = {
        NEED_MORE: "the frame is cut short",
        NOT_FRAME: "unknown incompatibility flags",
        BAD_CRC: "bad CRC",
        UNKNOWN_ID: "message id not in the common dialect",
    }
    if result != GOOD or total != len(raw):
        why = reasons.get(result, f"{len(raw) - total} bytes after the frame")
        raise InvalidInputError(f"decode_frame: not one good MAVLink frame ({why})")
    return _decode_checked(raw)


def _decode_checked(raw: bytes) -> mavlink.MAVLink_message:
    """decode_frame for a frame FrameParser.check already found GOOD."""
    if raw[0] == STX_V2:
        mlen = raw[1]
        incompat = raw[2]
        compat = raw[3]
        seq, sysid, compid = raw[4], raw[5], raw[6]
        msgid = raw[7] | (raw[8] << 8) | (raw[9] << 16)
        header_len = _HEADER_V2
        sig_len = _SIGNATURE_LEN if incompat & _IFLAG_SIGNED else 0
    else:
        mlen, seq, sysid, compid, msgid = raw[1], raw[2], raw[3], raw[4], raw[5]
        incompat = compat = 0
        header_len = _HEADER_V1
        sig_len = 0
    plan = _plan(msgid)
    payload = raw[header_len : header_len + mlen]
    if mlen < plan.size:  # MAVLink 2 strips trailing zeros of the payload
        payload += _ZEROS[: plan.size - mlen]
    elif mlen > plan.size:
        payload = payload[: plan.size]
    args = plan.take(plan.unpack(payload))
    if plan.byte_fields:
        args = list(args)
        for i in plan.byte_fields:
            args[i] = args[i].rstrip(b"\x00")
    msg = plan.cls(*args)
    crc_at = len(raw) - 2 - sig_len
    msg._msgbuf = bytearray(raw)
    msg._payload = msg._msgbuf[6:crc_at]  # sic: pymavlink's decode slices from 6 for v1 and v2
    msg._crc = raw[crc_at] | (raw[crc_at + 1] << 8)
    msg._header = mavlink.MAVLink_header(msgid, incompat, compat, mlen, seq, sysid, compid)
    return msg


# results of FrameParser.check
NEED_MORE = 0  # not enough bytes to decide
NOT_FRAME = 1  # the start byte does not begin a frame (bad header)
GOOD = 2  # known message id, CRC correct
BAD_CRC = 3  # known message id, CRC wrong
UNKNOWN_ID = 4  # message id not in the common dialect (CRC cannot be checked)


@dataclass
class LinkStats:
    """Counters of one link (or one FrameParser). All start at 0.

    frames_in / bytes_in: frames returned by recv / bytes read from the socket (all of them).
    frames_out / bytes_out: frames / bytes written to the socket (per destination).
    bad_crc: frames of a known message id whose CRC is wrong.
    unknown_id: frames whose message id the common dialect does not know (never returned).
    malformed: frames with a correct CRC that cannot be decoded, plus runs of bytes that
        are not a frame at all (garbage, a frame cut short by the end of a datagram): one count
        per contiguous run; ``junk_bytes`` counts their bytes.
    dropped_by_loss: frames dropped by the LossModel, sent and received.
    buffer_overflow: times the stream buffer had to discard bytes to stay bounded. It stays 0 by
        construction: the framer never keeps more than one incomplete frame (< 280 bytes);
        ``rx_buffer_peak`` is the most it kept.
    send_errors: frames not sent: no peer yet (udpin, tcpin before accept), a full UDP socket
        buffer, an unreachable UDP destination.
    foreign_datagrams: UDP datagrams from an address that is not the link's peer (dropped
        unread).
    unsigned / bad_signature / replayed: frames refused by signing: unsigned where a signature
        is required, a wrong signature, a timestamp not newer than the stream's (or a new
        stream over a minute behind).
    """

    frames_in: int = 0
    frames_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    bad_crc: int = 0
    unknown_id: int = 0
    malformed: int = 0
    dropped_by_loss: int = 0
    buffer_overflow: int = 0
    junk_bytes: int = 0
    send_errors: int = 0
    rx_buffer_peak: int = 0
    foreign_datagrams: int = 0
    unsigned: int = 0
    bad_signature: int = 0
    replayed: int = 0


class FrameParser:
    """Sans-IO MAVLink 1/2 framer and decoder (the Link's receive path, usable on its own).

    ``parse_datagram(data)`` parses one datagram with no state carried over; ``feed(chunk)``
    parses a byte stream, keeping only an incomplete trailing frame between calls. Both return
    ``[(msg, raw), ...]`` for the good frames, in order, and count the rest in ``stats``.
    """

    def __init__(self, stats: LinkStats | None = None):
        self.stats = stats if stats is not None else LinkStats()
        self._buf = bytearray()
        self._in_junk = False

    @property
    def buffered(self) -> int:
        """Bytes of an incomplete frame kept from the stream (always < MAX_FRAME_LEN)."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget any partial stream data (a new TCP connection)."""
        self._buf = bytearray()
        self._in_junk = False

    def parse_datagram(
        self, data: bytes, decode: bool = True
    ) -> list[tuple[mavlink.MAVLink_message, bytes]]:
        """All good frames of one datagram; a frame cut short at its end counts as malformed.
        ``decode`` False: the frames are CRC-checked but not decoded ((None, raw) pairs)."""
        out: list[tuple[mavlink.MAVLink_message, bytes]] = []
        self._in_junk = False
        self._scan(data, len(data), True, out, decode)
        self._in_junk = False
        return out

    def feed(
        self, chunk: bytes, decode: bool = True
    ) -> list[tuple[mavlink.MAVLink_message, bytes]]:
        """All good frames completed by ``chunk`` of a byte stream (``decode``: as
        ``parse_datagram``)."""
        out: list[tuple[mavlink.MAVLink_message, bytes]] = []
        buf = self._buf
        buf += chunk
        consumed = self._scan(buf, len(buf), False, out, decode)
        del buf[:consumed]
        kept = len(buf)
        if kept > self.stats.rx_buffer_peak:
            self.stats.rx_buffer_peak = kept
        return out

    @staticmethod
    def check(buf, i: int, end: int) -> tuple[int, int]:
        """Classify the candidate frame starting at ``buf[i]`` (a start byte): (result, length).

        ``length`` is the frame's total length when the header could be read, else 0.
        """
        avail = end - i
        if buf[i] == STX_V2:
            if avail < 3:
                return NEED_MORE, 0
            mlen = buf[i + 1]
            flags = buf[i + 2]
            if flags & ~_IFLAG_SIGNED:
                return NOT_FRAME, 0  # an incompatibility flag we do not know: not for us
            total = _HEADER_V2 + mlen + 2 + (_SIGNATURE_LEN if flags & _IFLAG_SIGNED else 0)
            if avail < total:
                return NEED_MORE, total
            msgid = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
            crc_at = i + _HEADER_V2 + mlen
        else:
            if avail < 2:
                return NEED_MORE, 0
            mlen = buf[i + 1]
            total = _HEADER_V1 + mlen + 2
            if avail < total:
                return NEED_MORE, total
            msgid = buf[i + 5]
            crc_at = i + _HEADER_V1 + mlen
        extra = _CRC_EXTRA.get(msgid)
        if extra is None:
            return UNKNOWN_ID, total
        # a slice (< 280 bytes) costs half a memoryview's context (and keeps no export on the
        # stream's bytearray)
        crc = _mcrf4xx(extra, _mcrf4xx(buf[i + 1 : crc_at], 0xFFFF))
        if crc != buf[crc_at] | (buf[crc_at + 1] << 8):
            return BAD_CRC, total
        return GOOD, total

    def _junk(self, n: int) -> None:
        self.stats.junk_bytes += n
        if not self._in_junk:
            self.stats.malformed += 1
            self._in_junk = True

    def _scan(self, buf, end: int, final: bool, out: list, decode: bool = True) -> int:
        """Parse ``buf[:end]``; return how many bytes are consumed (the rest waits for more)."""
        stats = self.stats
        pos = 0
        while pos < end:
            first = buf[pos]
            if first != STX_V2 and first != STX_V1:
                found = _START.search(buf, pos, end)
                nxt = found.start() if found is not None else end
                self._junk(nxt - pos)
                pos = nxt
                continue
            result, total = self.check(buf, pos, end)
            if result == GOOD:
                frame = buf[pos : pos + total]
                raw = frame if type(frame) is bytes else bytes(frame)
                if not decode:
                    out.append((None, raw))
                else:
                    try:
                        msg = _decode_checked(raw)
                    except (struct.error, ValueError, TypeError, IndexError, UnicodeError):
                        # CRC is right, so it is a real frame we cannot decode: drop it whole
                        stats.malformed += 1
                    else:
                        out.append((msg, raw))
                self._in_junk = False
                pos += total
                continue
            if result == NEED_MORE:
                if not final:
                    break  # wait for the rest of the frame
                self._junk(1)  # cut short by the end of the datagram: resync inside it
                pos += 1
                continue
            if result == NOT_FRAME:
                self._junk(1)
                pos += 1
                continue
            # BAD_CRC or UNKNOWN_ID: a real frame only if one plausibly ends there
            nxt = pos + total
            if nxt == end and not final:
                break  # decide when the next byte arrives
            if nxt == end or buf[nxt] == STX_V2 or buf[nxt] == STX_V1:
                if result == BAD_CRC:
                    stats.bad_crc += 1
                else:
                    stats.unknown_id += 1
                self._in_junk = False
                pos = nxt
            else:
                self._junk(1)  # garbage that happens to hold a start byte: resync after it
                pos += 1
        return pos
