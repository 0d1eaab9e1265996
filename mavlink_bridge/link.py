"""MAVLink 2 links over UDP and TCP on plain sockets, with the framing of
``mavlink_bridge.framing`` (together, the one pymavlink wrapper).

Nothing else in the project imports pymavlink: build messages as
``mavlink.MAVLink_heartbeat_message(...)`` objects and let a :class:`Link` pack and send them.
Each UDP datagram is parsed on its own (no state carried between datagrams); a TCP stream
keeps at most one incomplete frame (< 280 bytes) between reads.

The link answers nothing (no heartbeats, no acks) and reads no clock except for the .tlog
wall-clock timestamps and the signing timestamps. It does keep strangers out (docs/mavlink.md
§13-§14): every socket binds an explicit address, 127.0.0.1 unless the URL names another; a
``udpout`` link takes frames only from the address it sends to, a ``udpin`` link only from its
first peer (``?peer=first``, the default), one given address (``?peer=HOST:PORT``) or anyone
(``?peer=any``, the 16 most recently heard); with a :class:`~mavlink_bridge.signing.Signing`
it checks every frame's signature and signs what it sends. What it refuses is counted in
``LinkStats`` (``foreign``, ``unsigned``, ``bad_signature``, ``replayed``), never returned.
"""

from __future__ import annotations

import errno
import math
import random
import select
import socket
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mavlink_bridge.framing import PACK_ERRORS, FrameParser, LinkStats, mavlink, pack_plan
from mavlink_bridge.signing import Signing, SigningVerdict
from uautopilot.errors import InvalidInputError

if TYPE_CHECKING:
    from mavlink_bridge.tlog import TlogWriter

__all__ = ["Link", "LinkClosed", "LinkError", "LossModel", "Received"]

#: bytes read from a stream socket per recv() call.
_STREAM_CHUNK = 65536
#: a recv() call reads at most this much from a TCP socket (so one call cannot starve the loop).
_STREAM_BYTES_PER_RECV = 4 * _STREAM_CHUNK
#: a recv() call reads at most this many UDP datagrams by default (``datagrams_per_recv``; the
#: vehicle's ground-station links take 32, see GroundStationEndpoint)
_DATAGRAMS_PER_RECV = 256
#: udpin remembers this many peers (the most recently heard ones).
MAX_UDP_PEERS = 16
_SOCKET_BUFFER = 1 << 20
#: frames sent together share UDP datagrams up to this size (below any path MTU)
UDP_DATAGRAM_BYTES = 1400


def _datagram_batches(frames: list[bytes], indices: list[int]) -> list[list[int]]:
    """``indices`` of ``frames`` cut into runs whose frames fit one datagram together."""
    batches: list[list[int]] = []
    size = 0
    for k in indices:
        n = len(frames[k])
        if batches and size + n <= UDP_DATAGRAM_BYTES:
            batches[-1].append(k)
            size += n
        else:
            batches.append([k])
            size = n
    return batches


class LinkError(ConnectionError):
    """A link cannot be opened or used: the message names the address and what to do."""


class LinkClosed(LinkError):
    """The TCP peer closed the connection (or reset it); the message names the peer."""


@dataclass(frozen=True, slots=True)
class Received:
    """One decoded, CRC-checked message of the common dialect."""

    msg: mavlink.MAVLink_message
    peer: tuple[str, int]  # (host, port) it came from
    raw: bytes  # the frame bytes (for the tlog)


class LossModel:
    """Drops whole frames with probability ``drop_probability``, reproducibly from ``seed``.

    A Link given one asks it once per frame sent (per destination) and once per frame received;
    dropped frames are counted in ``LinkStats.dropped_by_loss`` and not written to the tlog
    (the tlog records what crossed this process's socket).
    """

    def __init__(self, drop_probability: float, seed: int):
        if (
            isinstance(drop_probability, bool)
            or not isinstance(drop_probability, int | float)
            or not 0.0 <= drop_probability <= 1.0
        ):
            raise InvalidInputError(
                f"LossModel drop_probability {drop_probability!r}: must be a number in [0, 1] "
                "(0.05 drops 5 % of the frames)"
            )
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise InvalidInputError(f"LossModel seed {seed!r}: must be an integer")
        self.drop_probability = float(drop_probability)
        self.seed = seed
        self._rng = random.Random(seed)

    def drop(self) -> bool:
        """Decide the fate of one frame: True means drop it."""
        return self._rng.random() < self.drop_probability


@dataclass(frozen=True)
class _Url:
    kind: str  # "udpin", "udpout", "tcpin", "tcp"
    host: str  # resolved IPv4 address (listen address for udpin/tcpin, destination otherwise)
    port: int
    bind_host: str | None  # udpout ?bind=[HOST:]PORT: the local address (None: chosen)
    bind_port: int | None  # udpout ?bind=[HOST:]PORT
    peer: str  # udpin: "first", "any" or "fixed" (then peer_address)
    peer_address: tuple[str, int] | None
    trusted: bool  # ?trusted: the user vouches for this link (SETUP_SIGNING is taken on it)


_KINDS = ("udpin", "udpout", "tcpin", "tcp")
#: the address a listening link binds when its URL gives no host (loopback: this machine only)
DEFAULT_LISTEN_HOST = "127.0.0.1"
_EXAMPLES = (
    "e.g. 'udpin:127.0.0.1:14540', 'udpin:0.0.0.0:14550?peer=first', "
    "'udpout:127.0.0.1:14550?bind=14580', 'tcp:127.0.0.1:4560'"
)


def _parse_url(url: str) -> _Url:
    if not isinstance(url, str):
        raise InvalidInputError(f"link url {url!r}: must be a string like 'udpin:127.0.0.1:14540'")
    usage = (
        f"link url {url!r}: expected KIND:HOST:PORT[?OPTION&...] with KIND udpin, udpout, "
        f"tcpin or tcp, {_EXAMPLES}"
    )
    kind, sep, rest = url.partition(":")
    if not sep or kind not in _KINDS:
        raise InvalidInputError(usage)
    rest = rest.removeprefix("//")
    rest, _, query = rest.partition("?")
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise InvalidInputError(usage)
    port = _port(port_text, url, "port")
    bind_host = bind_port = peer_address = None
    peer = "first"
    trusted = False
    for option in filter(None, query.split("&")):
        key, has_value, value = option.partition("=")
        if key == "bind" and kind == "udpout" and has_value:
            b_host, b_sep, b_port = value.rpartition(":")
            bind_port = _port(b_port, url, "bind port")
            bind_host = _resolve(b_host, url) if b_sep else None
        elif key == "peer" and kind == "udpin" and has_value:
            if value in ("first", "any"):
                peer = value
            else:
                p_host, p_sep, p_port = value.rpartition(":")
                if not p_sep or not p_host:
                    raise InvalidInputError(
                        f"link url {url!r}: peer={value!r}: use first, any or HOST:PORT"
                    )
                peer = "fixed"
                peer_address = (_resolve(p_host, url), _port(p_port, url, "peer port"))
        elif key == "trusted" and value in ("", "1", "true", "yes"):
            trusted = True
        else:
            raise InvalidInputError(
                f"link url {url!r}: unknown option {option!r}; the options are "
                "bind=[HOST:]PORT (udpout), peer=first|any|HOST:PORT (udpin) and trusted"
            )
    listening = kind in ("udpin", "tcpin")
    if not host:
        if not listening:
            raise InvalidInputError(f"link url {url!r}: {kind} needs a host to send to")
        host = DEFAULT_LISTEN_HOST
    if port == 0 and not listening:
        raise InvalidInputError(f"link url {url!r}: {kind} needs a port in 1..65535")
    return _Url(kind, _resolve(host, url), port, bind_host, bind_port, peer, peer_address, trusted)


def _resolve(host: str, url: str) -> str:
    try:
        return socket.gethostbyname(host)
    except OSError as exc:
        raise InvalidInputError(
            f"link url {url!r}: cannot resolve host {host!r} ({exc}); use an IPv4 address"
        ) from exc


def _source_address(target: tuple[str, int]) -> str:
    """The local address this machine sends to ``target`` from: 127.0.0.1 for a loopback
    target, else the address of the interface the route to it leaves by (never 0.0.0.0)."""
    if target[0].startswith("127."):
        return "127.0.0.1"
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(target)  # UDP connect sends nothing: it only picks the route
        return probe.getsockname()[0]
    except OSError as exc:
        raise LinkError(
            f"no route to {target[0]}:{target[1]} ({exc.strerror or exc}); check the address, "
            "or give the local address as ?bind=HOST:PORT"
        ) from exc
    finally:
        probe.close()


def _port(text: str, url: str, what: str) -> int:
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise InvalidInputError(f"link url {url!r}: {what} {text!r} must be a number 0..65535")
    return int(text)


def _poll_ms(timeout_s: float) -> int:
    return 0 if timeout_s <= 0.0 else max(1, math.ceil(timeout_s * 1000.0))


def _check_timeout(timeout_s: float, what: str) -> float:
    if (
        isinstance(timeout_s, bool)
        or not isinstance(timeout_s, int | float)
        or not math.isfinite(timeout_s)
        or timeout_s < 0.0
    ):
        raise InvalidInputError(
            f"{what} timeout_s {timeout_s!r}: must be a finite number of seconds >= 0"
        )
    return float(timeout_s)


def _bind(sock: socket.socket, host: str, port: int, proto: str) -> None:
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            why = "the port is already in use (another program, or another link of ours)"
            todo = "stop the other user or choose another port"
        elif exc.errno == errno.EACCES:
            why = "permission denied"
            todo = "use a port above 1023"
        elif exc.errno == errno.EADDRNOTAVAIL:
            why = "the address is not one of this machine's"
            todo = "use 127.0.0.1 or the address of one of this machine's interfaces"
        else:
            why = exc.strerror or str(exc)
            todo = "check the address and port"
        raise LinkError(f"cannot bind {proto} port {port} on {host}: {why}; {todo}") from exc


class Link:
    """A MAVLink 2 link over UDP or TCP. Open with :meth:`Link.open`; close (or use ``with``).

    URLs: ``udpin:HOST:PORT[?peer=first|any|HOST:PORT]`` binds HOST (127.0.0.1 if empty)
    and listens; it takes frames from its first peer only (default), from one given address,
    or from anyone (``any``: ``send`` goes to the 16 most recently heard);
    ``udpout:HOST:PORT[?bind=[HOST:]PORT]`` sends to HOST:PORT from the local address facing
    it (127.0.0.1 for a loopback target; or the one given) and takes frames only from
    HOST:PORT; ``tcpin:HOST:PORT`` listens (127.0.0.1 if HOST is empty) and accepts one peer
    (in ``accept`` or in ``recv``); ``tcp:HOST:PORT`` connects. PORT 0 for udpin/tcpin picks
    a free port (see ``local_address``). Any URL may end in ``?trusted``: the user vouches for
    the link (``trusted``; the ground-station endpoint accepts SETUP_SIGNING only there).
    """

    def __init__(
        self,
        *,
        url: _Url,
        name: str,
        system_id: int,
        component_id: int,
        tlog: TlogWriter | None,
        loss: LossModel | None,
        send_timeout_s: float,
        signing: Signing | None,
        link_id: int,
        datagrams_per_recv: int = _DATAGRAMS_PER_RECV,
    ):
        """Private: use Link.open."""
        self.url = url
        self.kind = url.kind
        self.name = name
        self.trusted = url.trusted
        self.signing = signing
        self.link_id = link_id
        self._datagrams_per_recv = int(datagrams_per_recv)
        self.stats = LinkStats()
        self._tlog = tlog
        self._loss = loss
        self._send_timeout_s = send_timeout_s
        self._mav = mavlink.MAVLink(None, system_id, component_id)
        self._parser = FrameParser(self.stats)
        self._sock: socket.socket | None = None  # UDP socket or connected TCP socket
        self._listen: socket.socket | None = None  # tcpin listening socket
        self._poll_in = select.poll()
        self._udp_peers: OrderedDict[tuple[str, int], None] = OrderedDict()
        self._target: tuple[str, int] | None = None  # udpout destination
        self._remote: tuple[str, int] | None = None  # TCP peer
        self._peer_closed_message: str | None = None
        self._closed = False

    # --- opening ---------------------------------------------------------------------------
    @classmethod
    def open(
        cls,
        url: str,
        *,
        system_id: int,
        component_id: int,
        tlog: TlogWriter | None = None,
        loss: LossModel | None = None,
        name: str | None = None,
        connect_timeout_s: float = 2.0,
        send_timeout_s: float = 2.0,
        signing: Signing | None = None,
        link_id: int = 0,
        datagrams_per_recv: int = _DATAGRAMS_PER_RECV,
    ) -> Link:
        """Open a link (see the class docstring for the URL forms).

        ``signing`` (shared by the links of one vehicle): check every frame received and sign
        every frame sent while it is active; ``link_id`` (0..255) goes into our signatures.
        ``datagrams_per_recv``: the most UDP datagrams one ``recv`` reads (a bound on the work
        a flood can put into one call; the rest waits in the socket buffer).

        ``system_id``/``component_id`` (0..255) go into every frame sent. ``tlog`` receives every
        frame sent and received (the caller owns and closes it). ``loss`` drops frames both
        ways. ``name`` names the peer in error messages ("simulator" gives "simulator at
        127.0.0.1:4560 closed the connection"). A TCP send that cannot proceed for
        ``send_timeout_s`` (the peer stopped reading) raises LinkError.
        """
        parsed = _parse_url(url)
        for value, what in (
            (system_id, "system_id"),
            (component_id, "component_id"),
            (link_id, "link_id"),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 255:
                raise InvalidInputError(f"{what} {value!r}: must be an integer 0..255")
        if name is not None and (not isinstance(name, str) or not name):
            raise InvalidInputError(f"link name {name!r}: must be a non-empty string")
        connect_timeout_s = _check_timeout(connect_timeout_s, "connect")
        send_timeout_s = _check_timeout(send_timeout_s, "send")
        link = cls(
            url=parsed,
            name=name if name is not None else "MAVLink peer",
            system_id=system_id,
            component_id=component_id,
            tlog=tlog,
            loss=loss,
            send_timeout_s=send_timeout_s,
            signing=signing,
            link_id=link_id,
            datagrams_per_recv=datagrams_per_recv,
        )
        if parsed.kind in ("udpin", "udpout"):
            link._open_udp()
        elif parsed.kind == "tcpin":
            link._open_tcpin()
        else:
            link._open_tcp(connect_timeout_s)
        return link

    def _open_udp(self) -> None:
        url = self.url
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for option in (socket.SO_RCVBUF, socket.SO_SNDBUF):
            try:
                sock.setsockopt(socket.SOL_SOCKET, option, _SOCKET_BUFFER)
            except OSError:  # pragma: no cover - the kernel caps it silently on Linux
                pass
        if url.kind == "udpin":
            _bind(sock, url.host, url.port, "UDP")
        else:
            target = (url.host, url.port)
            try:
                local = url.bind_host or _source_address(target)
            except LinkError:
                sock.close()
                raise
            _bind(sock, local, url.bind_port or 0, "UDP")
            self._target = target
        sock.setblocking(False)
        self._sock = sock
        self._poll_in.register(sock.fileno(), select.POLLIN)

    def _open_tcpin(self) -> None:
        url = self.url
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        # allow a restart while old connections linger in TIME_WAIT; a live listener still
        # makes bind fail with EADDRINUSE
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        _bind(sock, url.host, url.port, "TCP")
        sock.listen(1)
        sock.setblocking(False)
        self._listen = sock
        self._poll_accept = select.poll()
        self._poll_accept.register(sock.fileno(), select.POLLIN)

    def _open_tcp(self, connect_timeout_s: float) -> None:
        url = self.url
        where = f"{self.name} at {url.host}:{url.port}"
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.settimeout(connect_timeout_s if connect_timeout_s > 0 else None)
        try:
            sock.connect((url.host, url.port))
        except ConnectionRefusedError as exc:
            sock.close()
            raise LinkError(
                f"cannot connect to {where}: connection refused (nothing listens on "
                f"{url.host}:{url.port}); start it first, or check the host and port"
            ) from exc
        except TimeoutError as exc:
            sock.close()
            raise LinkError(
                f"cannot connect to {where}: no answer within {connect_timeout_s} s; "
                "check that the host is reachable and the port is right"
            ) from exc
        except OSError as exc:
            sock.close()
            raise LinkError(
                f"cannot connect to {where}: {exc.strerror or exc}; check the host and port"
            ) from exc
        self._attach(sock, (url.host, url.port))

    def _attach(self, sock: socket.socket, remote: tuple[str, int]) -> None:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # small frames, now
        sock.setblocking(False)
        self._sock = sock
        self._remote = (remote[0], remote[1])
        self._peer_closed_message = None
        self._parser.reset()
        self._poll_in = select.poll()
        self._poll_in.register(sock.fileno(), select.POLLIN)

    # --- properties ------------------------------------------------------------------------
    @property
    def peers(self) -> list[tuple[str, int]]:
        """Where ``send`` goes: udpin the peers heard (oldest first, at most 16), udpout its
        target, TCP the connected peer (or nobody)."""
        if self.kind == "udpin":
            if self.url.peer == "fixed":
                return [self.url.peer_address]
            return list(self._udp_peers)
        if self.kind == "udpout":
            return [self._target] if self._target is not None else []
        return [self._remote] if self._sock is not None and self._remote is not None else []

    @property
    def local_address(self) -> tuple[str, int]:
        """Our socket's (host, port): the port a udpout receives replies on, or the port a
        udpin/tcpin opened with port 0 listens on."""
        sock = self._listen if self._listen is not None else self._sock
        if sock is None:
            raise LinkError(f"link to {self.name} is closed")
        host, port = sock.getsockname()[:2]
        return (host, port)

    def fileno(self) -> int:
        """The socket to wait on: the UDP socket, the connected TCP socket, or (tcpin before a
        peer connects) the listening socket. -1 once closed."""
        sock = self._sock if self._sock is not None else self._listen
        return sock.fileno() if sock is not None else -1

    # --- sending ---------------------------------------------------------------------------
    def send(self, msg: mavlink.MAVLink_message) -> None:
        """Pack ``msg`` (MAVLink 2, our ids, the next sequence number) and send it to the peers.

        UDP is fire-and-forget (a frame that cannot be sent is counted in send_errors). TCP:
        LinkClosed if the peer went away, LinkError if it stops reading for send_timeout_s.
        """
        self.send_many((msg,))

    def send_many(
        self, msgs: Sequence[mavlink.MAVLink_message], to: tuple[str, int] | None = None
    ) -> None:
        """Send several messages in order, as ``send`` would one by one, except that on TCP
        they leave in one write (one segment: the peer wakes up once, not once per frame) and
        on UDP in as few datagrams as fit (``UDP_DATAGRAM_BYTES``). All are packed first, so
        a message that cannot be packed sends none of them. ``to``: only to this one of
        ``peers`` (a reply to the peer that asked; nothing if it is not a peer)."""
        if self._closed:
            raise LinkError(f"link to {self.name} is closed; open a new one")
        seq = self._mav.seq
        try:
            frames = [self._pack(msg) for msg in msgs]
        except InvalidInputError:
            self._mav.seq = seq  # nothing sent: no gap in the sequence numbers
            raise
        stats = self.stats
        loss = self._loss
        tlog = self._tlog
        if self.kind == "udpin" or self.kind == "udpout":
            self._send_datagrams(frames, to)
            return
        if to is not None and to != self._remote:
            return
        if self._sock is None:
            if self._peer_closed_message is not None:
                raise LinkClosed(self._peer_closed_message)
            stats.send_errors += len(frames)  # tcpin before any peer connected
            return
        if loss is not None:
            kept = [raw for raw in frames if not loss.drop()]
            stats.dropped_by_loss += len(frames) - len(kept)
            frames = kept
        if not frames:
            return
        self._send_stream(frames[0] if len(frames) == 1 else b"".join(frames))
        stats.frames_out += len(frames)
        for raw in frames:
            stats.bytes_out += len(raw)
            if tlog is not None:
                tlog.write(raw)

    def _send_datagrams(self, frames: list[bytes], to: tuple[str, int] | None = None) -> None:
        """UDP: the frames to every destination, consecutive ones sharing datagrams of up to
        ``UDP_DATAGRAM_BYTES`` (a telemetry burst costs one sendto and one wake-up of the ground
        station, not one per message; every MAVLink parser, ours too, reads all the frames of
        a datagram). The loss model still decides frame by frame, in the same order."""
        stats = self.stats
        loss = self._loss
        destinations = self.peers
        if to is not None:
            destinations = [to] if to in destinations else []
        if not destinations:
            stats.send_errors += len(frames)  # udpin before any peer was heard
            return
        kept: list[list[int]] = [[] for _ in destinations]  # frame indices each one gets
        for k in range(len(frames)):
            for indices in kept:
                if loss is not None and loss.drop():
                    stats.dropped_by_loss += 1
                else:
                    indices.append(k)
        sent = [False] * len(frames)
        sock = self._sock
        for destination, indices in zip(destinations, kept, strict=True):
            for batch in _datagram_batches(frames, indices):
                data = frames[batch[0]] if len(batch) == 1 else b"".join(frames[k] for k in batch)
                try:
                    sock.sendto(data, destination)
                except OSError:  # full buffer, unreachable: UDP loses it like the wire
                    stats.send_errors += len(batch)
                    continue
                stats.frames_out += len(batch)
                stats.bytes_out += len(data)
                for k in batch:
                    sent[k] = True
        if self._tlog is not None:
            for raw, was_sent in zip(frames, sent, strict=True):
                if was_sent:
                    self._tlog.write(raw)

    def _pack(self, msg: mavlink.MAVLink_message) -> bytes:
        """The frame of ``msg`` with our ids and the next sequence number. Unlike
        ``msg.pack(mav)``, the link's packer leaves the message object as it is (its
        ``_header``, ``_msgbuf``, ``_crc`` describe what it was decoded from, if anything)."""
        mav = self._mav
        signing = self.signing
        if signing is not None and signing.active:
            mav.signing.secret_key = signing.key
            mav.signing.link_id = self.link_id
            mav.signing.timestamp = signing.next_timestamp()  # pymavlink signs with it
            mav.signing.sign_outgoing = True
        elif mav.signing.sign_outgoing:
            mav.signing.sign_outgoing = False
        plan = pack_plan(type(msg))
        if plan is not None and not mav.signing.sign_outgoing:
            try:
                raw = plan.frame(msg, mav.seq, mav.srcSystem, mav.srcComponent)
            except PACK_ERRORS:
                pass  # a bad field: pymavlink's pack below raises what it always raised
            else:
                mav.seq = (mav.seq + 1) & 0xFF
                return raw
        try:
            raw = msg.pack(mav)
        except PACK_ERRORS as exc:
            kind = msg.get_type() if hasattr(msg, "get_type") else type(msg).__name__
            raise InvalidInputError(
                f"cannot pack {kind}: {exc}; check the field values against the message "
                "definition (integer fields need integers in range, arrays their full length, "
                "strings are bytes)"
            ) from exc
        mav.seq = (mav.seq + 1) & 0xFF
        return raw

    def _send_stream(self, raw: bytes) -> None:
        sock = self._sock
        view = memoryview(raw)
        deadline = None
        poller = None
        while True:
            try:
                n = sock.send(view)
            except BlockingIOError:
                n = 0
            except (BrokenPipeError, ConnectionResetError) as exc:
                self._peer_gone()
                raise LinkClosed(self._peer_closed_message) from exc
            if n == len(view):
                return
            view = view[n:]
            # the peer is not reading fast enough: wait for room, but not forever
            if deadline is None:
                deadline = time.monotonic() + self._send_timeout_s
                poller = select.poll()
                poller.register(sock.fileno(), select.POLLOUT)
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or not poller.poll(_poll_ms(remaining)):
                host, port = self._remote
                raise LinkError(
                    f"{self.name} at {host}:{port} stopped reading: a send was blocked for "
                    f"{self._send_timeout_s} s; is it stalled?"
                )

    # --- receiving -------------------------------------------------------------------------
    def recv(self, timeout_s: float) -> list[Received]:
        """Wait up to ``timeout_s`` for data and return every message decoded from what arrived
        (possibly [] on a timeout or if only junk came). tcpin accepts a peer first if it has
        none. TCP: LinkClosed once the peer has closed (after its last frames are returned)."""
        timeout_s = _check_timeout(timeout_s, "recv")
        if self._closed:
            raise LinkError(f"link to {self.name} is closed; open a new one")
        if self.kind == "udpin" or self.kind == "udpout":
            return self._recv_udp(timeout_s, True)
        return self._recv_tcp(timeout_s, True)

    def recv_frames(self, timeout_s: float) -> list[bytes]:
        """``recv``, but the frames come back CRC-checked (known message id, right CRC) and
        not decoded: decode the ones needed with ``decode_frame``. For a receiver that uses
        only some of what arrives, such as the simulator link (the state message of each step;
        the sensor messages only on demand). Stats, loss model and tlog as ``recv``."""
        timeout_s = _check_timeout(timeout_s, "recv_frames")
        if self._closed:
            raise LinkError(f"link to {self.name} is closed; open a new one")
        if self.kind == "udpin" or self.kind == "udpout":
            return self._recv_udp(timeout_s, False)
        return self._recv_tcp(timeout_s, False)

    def _recv_udp(self, timeout_s: float, decode: bool) -> list:
        if not self._poll_in.poll(_poll_ms(timeout_s)):
            return []
        out: list[Received] = []
        sock = self._sock
        stats = self.stats
        parse = self._parser.parse_datagram
        loss = self._loss
        tlog = self._tlog
        udpin = self.kind == "udpin"
        signing = self.signing
        for _ in range(self._datagrams_per_recv):
            try:
                data, addr = sock.recvfrom(65535)
            except BlockingIOError:
                break
            except ConnectionRefusedError:  # ICMP for an earlier send: nothing to read
                continue
            stats.bytes_in += len(data)
            peer = (addr[0], addr[1])
            if not self._admits(peer):
                stats.foreign_datagrams += 1
                continue  # a stranger's datagram is not even parsed
            frames = parse(data, decode)
            if not frames:
                continue
            kept = 0
            for msg, raw in frames:
                if loss is not None and loss.drop():
                    stats.dropped_by_loss += 1
                    continue
                if signing is not None and not self._signed_ok(raw):
                    continue
                kept += 1
                stats.frames_in += 1
                if tlog is not None:
                    tlog.write(raw)
                out.append(Received(msg, peer, raw) if decode else raw)
            if udpin and kept:
                self._remember(peer)
        return out

    def _admits(self, peer: tuple[str, int]) -> bool:
        """May a datagram from ``peer`` be read? udpout: only from the target; udpin: the
        fixed peer, the first one heard (before any: everyone), or anyone."""
        if self.kind == "udpout":
            return peer == self._target
        policy = self.url.peer
        if policy == "any":
            return True
        if policy == "fixed":
            return peer == self.url.peer_address
        return not self._udp_peers or peer in self._udp_peers

    def _signed_ok(self, raw: bytes) -> bool:
        verdict = self.signing.check(raw, self)
        if verdict.accepted:
            return True
        stats = self.stats
        if verdict is SigningVerdict.UNSIGNED:
            stats.unsigned += 1
        elif verdict is SigningVerdict.BAD_SIGNATURE:
            stats.bad_signature += 1
        else:
            stats.replayed += 1
        return False

    def _remember(self, peer: tuple[str, int]) -> None:
        peers = self._udp_peers
        if peer in peers:
            peers.move_to_end(peer)
            return
        if self.url.peer != "any" and peers:
            return  # first / fixed: one peer
        peers[peer] = None
        if len(peers) > MAX_UDP_PEERS:
            peers.popitem(last=False)

    def _recv_tcp(self, timeout_s: float, decode: bool) -> list:
        if self._sock is None:
            if self._peer_closed_message is not None:
                raise LinkClosed(self._peer_closed_message)
            start = time.monotonic()
            if not self.accept(timeout_s):
                return []
            timeout_s = max(0.0, timeout_s - (time.monotonic() - start))
        if not self._poll_in.poll(_poll_ms(timeout_s)):
            return []
        out: list[Received] = []
        sock = self._sock
        stats = self.stats
        feed = self._parser.feed
        loss = self._loss
        tlog = self._tlog
        peer = self._remote
        read = 0
        while read < _STREAM_BYTES_PER_RECV:
            try:
                chunk = sock.recv(_STREAM_CHUNK)
            except BlockingIOError:
                break
            except ConnectionResetError:
                chunk = b""
            if not chunk:
                self._peer_gone()
                if out:
                    return out  # LinkClosed on the next call: these frames are not lost
                raise LinkClosed(self._peer_closed_message)
            read += len(chunk)
            stats.bytes_in += len(chunk)
            for msg, raw in feed(chunk, decode):
                if loss is not None and loss.drop():
                    stats.dropped_by_loss += 1
                    continue
                if self.signing is not None and not self._signed_ok(raw):
                    continue
                stats.frames_in += 1
                if tlog is not None:
                    tlog.write(raw)
                out.append(Received(msg, peer, raw) if decode else raw)
            if len(chunk) < _STREAM_CHUNK:
                break  # drained (most likely): spare the recv that would say so
        return out

    def _peer_gone(self) -> None:
        host, port = self._remote
        self._peer_closed_message = f"{self.name} at {host}:{port} closed the connection"
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def accept(self, timeout_s: float) -> bool:
        """tcpin: wait up to ``timeout_s`` for a peer; True once one is connected. After a peer
        closed, calling accept again waits for a new one."""
        timeout_s = _check_timeout(timeout_s, "accept")
        if self.kind != "tcpin":
            raise InvalidInputError(
                f"accept() is for tcpin links; this is a {self.kind} link to {self.name}"
            )
        if self._closed:
            raise LinkError(f"link to {self.name} is closed; open a new one")
        if self._sock is not None:
            return True
        if not self._poll_accept.poll(_poll_ms(timeout_s)):
            return False
        try:
            sock, addr = self._listen.accept()
        except BlockingIOError:  # the connection attempt went away again
            return False
        self._attach(sock, addr)
        return True

    # --- closing ---------------------------------------------------------------------------
    def close(self) -> None:
        """Close the sockets (idempotent). The tlog is the caller's: it is not closed here."""
        self._closed = True
        for sock in (self._sock, self._listen):
            if sock is not None:
                sock.close()
        self._sock = None
        self._listen = None

    def __enter__(self) -> Link:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Link({self.kind}:{self.url.host}:{self.url.port}, name={self.name!r})"
