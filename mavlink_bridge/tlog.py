"""MAVLink telemetry logs (.tlog): the format MAVProxy writes and pymavlink's mavlogdump reads.

A .tlog is a plain sequence of records, each an 8-byte big-endian unsigned timestamp in unix
microseconds followed by one raw MAVLink frame (no file header, no index). A Link given a
TlogWriter writes every frame it sends and receives.

TlogReader reads one back and tolerates damage (a file cut short when the process was killed,
flipped bytes, inserted garbage): it yields every good record up to the damage, records where
the damage starts in ``damage`` (byte offset of the first bad record, so a replay can stop
there and say so), then resynchronises on the next record whose frame has a valid CRC and a
plausible timestamp, and carries on.
"""

from __future__ import annotations

import re
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mavlink_bridge.framing import BAD_CRC, GOOD, NEED_MORE, UNKNOWN_ID, FrameParser, mavlink
from uautopilot.errors import InvalidInputError

__all__ = ["TlogDamage", "TlogReader", "TlogRecord", "TlogWriter"]

_STAMP = struct.Struct(">Q")
_STAMP_LEN = _STAMP.size
#: a resynchronised record's timestamp must lie within this much of the last good one.
MAX_RESYNC_JUMP_US = 24 * 3600 * 1_000_000
_START = re.compile(b"[\xfd\xfe]")


class TlogWriter:
    """Write a .tlog at ``path`` (created or truncated). Close it (or use ``with``)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self._file = open(self.path, "wb")  # closed in close()
        except OSError as exc:
            raise InvalidInputError(
                f"cannot create the telemetry log {str(self.path)!r}: {exc.strerror or exc}; "
                "check that the directory exists and is writable"
            ) from exc
        self.records = 0

    def write(self, raw: bytes, time_usec: int | None = None) -> None:
        """Append one frame with its timestamp (unix microseconds; now if None)."""
        if self._file.closed:
            raise InvalidInputError(f"telemetry log {str(self.path)!r} is closed")
        if time_usec is None:
            time_usec = time.time_ns() // 1000
        elif (
            isinstance(time_usec, bool)
            or not isinstance(time_usec, int)
            or not 0 <= time_usec < 1 << 64
        ):
            raise InvalidInputError(
                f"tlog time_usec {time_usec!r}: must be an integer number of microseconds "
                "in [0, 2**64)"
            )
        if not isinstance(raw, bytes | bytearray | memoryview) or len(raw) == 0:
            raise InvalidInputError("tlog frame: must be the non-empty bytes of a MAVLink frame")
        self._file.write(_STAMP.pack(time_usec) + bytes(raw))
        self.records += 1

    def flush(self) -> None:
        """Push buffered records to the file (a killed process then loses nothing before)."""
        self._file.flush()

    def close(self) -> None:
        """Flush and close (idempotent)."""
        self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()


@dataclass(frozen=True)
class TlogRecord:
    time_usec: int
    msg: mavlink.MAVLink_message
    raw: bytes  # the frame bytes
    offset: int  # byte offset of the record (its timestamp) in the file


@dataclass(frozen=True)
class TlogDamage:
    offset: int  # byte offset where the damage starts (a record's timestamp)
    length: int  # bytes skipped until the next good record (or the end of the file)
    reason: str


class TlogReader:
    """Read a .tlog: iterate ``(time_usec, msg)`` pairs, or ``records()`` for TlogRecord.

    Only good frames of the common dialect are yielded. Frames with a message id the dialect
    does not know (another dialect's messages) are skipped and counted in ``unknown``. Damaged
    regions are skipped and listed in ``damage`` (filled while iterating; complete once the
    iteration ends). Iterating again starts over.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self._data = self.path.read_bytes()
        except OSError as exc:
            raise InvalidInputError(
                f"cannot read the telemetry log {str(self.path)!r}: {exc.strerror or exc}"
            ) from exc
        self.damage: list[TlogDamage] = []
        self.unknown = 0
        self._parser = FrameParser()

    def __iter__(self) -> Iterator[tuple[int, mavlink.MAVLink_message]]:
        for record in self.records():
            yield record.time_usec, record.msg

    def records(self) -> Iterator[TlogRecord]:
        data = self._data
        n = len(data)
        self.damage = []
        self.unknown = 0
        last_time: int | None = None
        pos = 0
        while pos < n:
            record, length, reason = self._record_at(pos, last_time)
            if record is not None:
                yield record
                last_time = record.time_usec
                pos += length
                continue
            if reason is None:  # a complete frame of another dialect: not damage
                self.unknown += 1
                pos += length
                continue
            nxt = self._resync(pos + 1, last_time)
            if nxt is None:
                self.damage.append(TlogDamage(pos, n - pos, reason))
                return
            self.damage.append(TlogDamage(pos, nxt - pos, reason))
            pos = nxt

    def _record_at(
        self, pos: int, last_time: int | None
    ) -> tuple[TlogRecord | None, int, str | None]:
        """(record, length, None) for a good record; (None, length, None) for a whole frame of
        an unknown message id; (None, 0, reason) for damage."""
        data = self._data
        n = len(data)
        start = pos + _STAMP_LEN
        if start >= n:
            return None, 0, f"file ends {n - pos} byte(s) into a record (truncated)"
        if data[start] not in (0xFD, 0xFE):
            return None, 0, "not a MAVLink frame"
        result, total = self._parser.check(data, start, n)
        if result == NEED_MORE:
            return None, 0, "frame runs past the end of the file (truncated, or a bad length)"
        if result == UNKNOWN_ID:
            nxt = start + total
            if nxt == n or (nxt + _STAMP_LEN < n and data[nxt + _STAMP_LEN] in (0xFD, 0xFE)):
                return None, _STAMP_LEN + total, None
            return None, 0, "unknown message id and no record after it"
        if result == BAD_CRC:
            return None, 0, "bad CRC"
        if result != GOOD:
            return None, 0, "bad frame header"
        time_usec = _STAMP.unpack_from(data, pos)[0]
        if last_time is not None and abs(time_usec - last_time) > MAX_RESYNC_JUMP_US:
            days = abs(time_usec - last_time) / 86_400e6
            return None, 0, f"timestamp jumps by {days:.3g} days"
        raw = data[start : start + total]
        frames = self._parser.parse_datagram(raw)
        if len(frames) != 1:
            return None, 0, "frame does not decode"
        return TlogRecord(time_usec, frames[0][0], raw, pos), _STAMP_LEN + total, None

    def _resync(self, pos: int, last_time: int | None) -> int | None:
        """Offset of the next good record at or after ``pos`` (None if there is none)."""
        data = self._data
        n = len(data)
        search_from = pos + _STAMP_LEN
        while True:
            found = _START.search(data, search_from)
            if found is None:
                return None
            candidate = found.start() - _STAMP_LEN
            record, _, _ = self._record_at(candidate, last_time)
            if record is not None:
                return candidate
            search_from = found.start() + 1
            if search_from >= n:
                return None
