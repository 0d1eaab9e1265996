"""MAVLink 2 message signing (docs/mavlink.md §14): the key, the timestamps, check and sign.

The specification (mavlink.io, "Message signing"): a signed frame carries incompatibility flag
0x01 and 13 more bytes after the CRC: link id (1), timestamp (6, little-endian, units of 10 us
since 2015-01-01 00:00 UTC) and the first 6 bytes of SHA-256(secret key + the frame up to and
including the timestamp). A receiver keeps the last timestamp of every stream (link, system,
component; the link id of the signature is part of the stream): a frame whose timestamp is not
newer is a replay; a stream it has not seen is accepted only if its timestamp is at most one
minute behind the receiver's own timestamp, which is the newest of the clock, what it sent and
what it accepted.

Why not pymavlink's ``MAVLink.check_signature`` (2.4.50 checked): it stores a new stream's
timestamp *before* it compares the signature, so one forged frame with a far-future timestamp
and a wrong signature makes every later genuine frame of that stream "old"; a stranger without
the key silences the ground station. Here the signature is checked first, and nothing (stream
timestamps, our timestamp) moves unless it is right. pymavlink signs our outgoing frames
(``Link`` sets its ``MAVLink.signing``; the timestamp comes from :meth:`Signing.next_timestamp`)
and is the reference peer in the tests.

Modes (``MAV_SIGN_MODE``; PX4's MAV_SIGN_CFG and ArduPilot switch signing on with the key, here
it is explicit): OFF accepts everything and signs nothing (a signed frame cannot be checked
without a key); SIGN signs what we send, accepts unsigned frames and checks signed ones
(a migration mode: a frame that claims a signature must have a right one); REQUIRE signs what
we send and accepts only correctly signed frames, except the message types of
``allow_unsigned`` (RADIO_STATUS by default, as the specification suggests: radios inject it
unsigned). Without a key every mode behaves as OFF.

Key file (``--signing-key FILE``; PX4's mavlink-signing-key.bin layout): 32 bytes of key, then
optionally the 8-byte little-endian timestamp persisted at the last save. The file must be
readable by its owner only (mode 0600): anybody who can read it can fly the vehicle.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import os
import stat
import struct
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from mavlink_bridge.framing import mavlink
from uautopilot.errors import InvalidInputError

__all__ = [
    "KEY_LEN",
    "SignMode",
    "Signing",
    "SigningVerdict",
    "load_key_file",
    "passphrase_key",
    "save_key_file",
    "timestamp_now",
]

KEY_LEN = 32
SIGNATURE_LEN = 13
#: seconds from the Unix epoch to 2015-01-01 00:00 UTC, the signing timestamp's origin
EPOCH_2015_S = 1420070400
#: timestamps count 10 us
TICKS_PER_S = 100_000
#: a new stream may be at most this far behind our timestamp (the specification's one minute)
NEW_STREAM_WINDOW = 60 * TICKS_PER_S
_IFLAG_SIGNED = 0x01
DEFAULT_ALLOW_UNSIGNED = frozenset({"RADIO_STATUS"})


class SignMode(enum.IntEnum):
    """MAV_SIGN_MODE values."""

    OFF = 0
    SIGN = 1  # sign outgoing, accept unsigned, check signed
    REQUIRE = 2  # sign outgoing, accept only signed (and the allow-list)

    @classmethod
    def parse(cls, value: str | int | SignMode) -> SignMode:
        if isinstance(value, str):
            try:
                return cls[value.strip().upper()]
            except KeyError:
                pass
        elif isinstance(value, int) and not isinstance(value, bool):
            try:
                return cls(value)
            except ValueError:
                pass
        names = ", ".join(f"{m.name.lower()} ({m.value})" for m in cls)
        raise InvalidInputError(f"signing mode {value!r}: use one of {names}")


class SigningVerdict(enum.Enum):
    """What :meth:`Signing.check` decided about one frame."""

    ACCEPTED = "accepted"  # signed, right signature, newer timestamp
    ACCEPTED_UNSIGNED = "accepted unsigned"  # no signature needed (mode, allow-list, no key)
    UNSIGNED = "unsigned"  # refused: REQUIRE and not in the allow-list
    BAD_SIGNATURE = "bad signature"  # refused: wrong key or altered frame
    REPLAY = "replayed"  # refused: timestamp not newer than the stream's last
    STALE = "stale"  # refused: new stream more than a minute behind our timestamp

    @property
    def accepted(self) -> bool:
        return self in (SigningVerdict.ACCEPTED, SigningVerdict.ACCEPTED_UNSIGNED)


def timestamp_now(wall_s: float | None = None) -> int:
    """The signing timestamp of Unix time ``wall_s`` (default: now)."""
    wall = time.time() if wall_s is None else wall_s
    return max(0, int((wall - EPOCH_2015_S) * TICKS_PER_S))


def passphrase_key(passphrase: str) -> bytes:
    """The key MAVProxy's ``signing setup PASSPHRASE`` / ``signing key PASSPHRASE`` derives:
    SHA-256 of the passphrase's ASCII bytes."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def _check_key(key: bytes, what: str) -> bytes:
    if not isinstance(key, bytes | bytearray) or len(key) != KEY_LEN:
        raise InvalidInputError(f"{what}: a signing key is exactly {KEY_LEN} bytes")
    return bytes(key)


def load_key_file(path: str | os.PathLike) -> tuple[bytes, int]:
    """(key, persisted timestamp or 0) from a key file; InvalidInputError naming the problem
    (missing, readable by others, wrong size)."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise InvalidInputError(
            f"signing key file {p}: not found; create one with 32 random bytes, e.g. "
            f"python -c \"import os; open('{p}', 'wb').write(os.urandom(32))\" && chmod 600 {p}"
        ) from None
    except OSError as exc:
        raise InvalidInputError(f"signing key file {p}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise InvalidInputError(f"signing key file {p}: not a regular file")
    if st.st_mode & 0o077:
        raise InvalidInputError(
            f"signing key file {p}: mode {stat.S_IMODE(st.st_mode):04o} lets other users read "
            f"the key; run chmod 600 {p}"
        )
    data = p.read_bytes()
    if len(data) not in (KEY_LEN, KEY_LEN + 8):
        raise InvalidInputError(
            f"signing key file {p}: {len(data)} bytes; expected {KEY_LEN} (the key) or "
            f"{KEY_LEN + 8} (key and timestamp, as written by uautopilot and PX4)"
        )
    ts = struct.unpack("<Q", data[KEY_LEN:])[0] if len(data) > KEY_LEN else 0
    return data[:KEY_LEN], ts


def save_key_file(path: str | os.PathLike, key: bytes, timestamp: int) -> None:
    """Write key + timestamp atomically, readable by the owner only."""
    p = Path(path)
    data = _check_key(key, f"signing key file {p}") + struct.pack("<Q", int(timestamp))
    tmp = p.with_name(p.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, p)


def _message_ids(names: Iterable[str]) -> frozenset[int]:
    ids = set()
    for name in names:
        key = str(name).strip().upper()
        msgid = getattr(mavlink, f"MAVLINK_MSG_ID_{key}", None)
        if msgid is None:
            raise InvalidInputError(
                f"unsigned allow-list: {name!r} is not a message of the common dialect "
                "(give names such as RADIO_STATUS)"
            )
        ids.add(int(msgid))
    return frozenset(ids)


class Signing:
    """The signing state one vehicle shares over all its links (sans-IO apart from ``save``).

    key: 32 bytes, or None (no signing possible). timestamp: where our timestamp starts (the
    persisted one); it never goes below ``clock()``'s. key_path: where ``save`` persists the
    key and the timestamp (None: not persisted). clock: Unix seconds (a test passes its own).
    """

    def __init__(
        self,
        key: bytes | None = None,
        mode: SignMode | str | int = SignMode.REQUIRE,
        *,
        timestamp: int = 0,
        allow_unsigned: Iterable[str] = DEFAULT_ALLOW_UNSIGNED,
        key_path: str | os.PathLike | None = None,
        clock: Callable[[], float] = time.time,
    ):
        self.key = None if key is None else _check_key(key, "signing key")
        self.mode = SignMode.parse(mode)
        self.allow_unsigned_names = tuple(sorted(str(n).upper() for n in allow_unsigned))
        self._allow_unsigned = _message_ids(self.allow_unsigned_names)
        self.key_path = None if key_path is None else Path(key_path)
        self._clock = clock
        self.timestamp = max(int(timestamp), timestamp_now(clock()))
        self._streams: dict[tuple, int] = {}
        self._saved_timestamp = None

    @classmethod
    def from_key_file(cls, path: str | os.PathLike, mode=SignMode.REQUIRE, **kwargs) -> Signing:
        key, ts = load_key_file(path)
        return cls(key, mode, timestamp=ts, key_path=path, **kwargs)

    @property
    def active(self) -> bool:
        """Signing is in force: a key and a mode other than OFF."""
        return self.key is not None and self.mode is not SignMode.OFF

    def set_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """A new key (SETUP_SIGNING; None or all zeros: no key). Streams start afresh."""
        if key is not None:
            key = _check_key(key, "SETUP_SIGNING secret_key")
            if not any(key):
                key = None
        self.key = key
        self._streams.clear()
        self.timestamp = max(self.timestamp, int(initial_timestamp), timestamp_now(self._clock()))

    # --- receiving ---------------------------------------------------------------------------

    def check(self, raw: bytes, stream: object = None) -> SigningVerdict:
        """Decide about one CRC-checked frame ``raw``; ``stream`` names the link it came on
        (timestamps are kept per link, system, component and signature link id)."""
        signed = raw[0] == 0xFD and raw[2] & _IFLAG_SIGNED
        if not self.active:
            return SigningVerdict.ACCEPTED_UNSIGNED
        if not signed:
            if self.mode is SignMode.SIGN:
                return SigningVerdict.ACCEPTED_UNSIGNED
            msgid = raw[7] | (raw[8] << 8) | (raw[9] << 16) if raw[0] == 0xFD else raw[5]
            if msgid in self._allow_unsigned:
                return SigningVerdict.ACCEPTED_UNSIGNED
            return SigningVerdict.UNSIGNED
        expected = hashlib.sha256(self.key + raw[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, raw[-6:]):
            return SigningVerdict.BAD_SIGNATURE  # before any timestamp is looked at or moved
        link_id = raw[-13]
        timestamp = int.from_bytes(raw[-12:-6], "little")
        key = (stream, link_id, raw[5], raw[6])
        last = self._streams.get(key)
        if last is not None:
            if timestamp <= last:
                return SigningVerdict.REPLAY
        elif timestamp + NEW_STREAM_WINDOW < self.timestamp:
            return SigningVerdict.STALE
        self._streams[key] = timestamp
        if timestamp > self.timestamp:
            self.timestamp = timestamp
        return SigningVerdict.ACCEPTED

    # --- sending -----------------------------------------------------------------------------

    def next_timestamp(self) -> int:
        """The timestamp of the next frame we sign: newer than every one before it, and
        never behind the clock."""
        self.timestamp = max(self.timestamp + 1, timestamp_now(self._clock()))
        return self.timestamp

    # --- persisting --------------------------------------------------------------------------

    def save(self) -> bool:
        """Persist key and timestamp to ``key_path`` if there is one and something changed;
        True if written."""
        if self.key_path is None or self.key is None:
            return False
        if self._saved_timestamp == self.timestamp:
            return False
        save_key_file(self.key_path, self.key, self.timestamp)
        self._saved_timestamp = self.timestamp
        return True
