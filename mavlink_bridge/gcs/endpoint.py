"""The vehicle's MAVLink face to ground stations: its links and the sans-IO protocol pieces.

Each piece (commander, telemetry, mission protocol, parameters, offboard receiver, GCS-link
failsafe) says which message types it handles (``HANDLES``), answers them with ``handle`` and
produces timed messages with ``tick``; none of them touches a socket or a clock. This class
owns the links (by default as PX4 SITL: UDP to 127.0.0.1:14550 for ground stations and
127.0.0.1:14540 for offboard APIs such as MAVSDK, from 127.0.0.1, hearing only those two
addresses), decides who is obeyed (docs/mavlink.md §13):

1. the link drops datagrams from addresses that are not its peer and, with a signing key,
   frames that are not correctly signed (``mavlink_bridge.signing``);
2. ``Authority`` drops what is not addressed to us and refuses senders outside the
   ground-station system ids; refusals are counted and summarised at most once a second;
3. SETUP_SIGNING is taken only on a link whose URL ends in ``?trusted`` (PX4 takes it only
   over USB, for the same reason: a key must not be settable from the air) and only while
   disarmed;

routes what is admitted to the pieces, and sends what they return where it belongs
(``mavlink_bridge.gcs.routing``): answers to the sender's link and address, announcements and
telemetry to every ground station, each link's STATUSTEXT rate-limited.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Sequence

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.authority import Authority
from mavlink_bridge.gcs.routing import (
    ANNOUNCEMENTS,
    Broadcast,
    Directed,
    Routes,
    StatusTextLimiter,
    target_of,
)
from mavlink_bridge.gcs.telemetry import statustext
from mavlink_bridge.link import Link, LinkError
from mavlink_bridge.signing import Signing

#: PX4 SITL's outputs: ground station (QGroundControl, MAVProxy) and offboard API (MAVSDK).
DEFAULT_GCS_URLS = ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540")
#: wall time between two looks at the ground-station sockets (lockstep runs ~20 steps a ms)
RECEIVE_INTERVAL_S = 0.001
#: UDP datagrams a ground-station link reads per poll: a flood of 8-frame datagrams cost the
#: vehicle's loop up to ~0.3 s a step at 256; at 32 the heartbeat gap under the fuzz benchmark
#: stays at ~1.05 s (ground stations send tens a second; the kernel drops a flood's excess)
DATAGRAMS_PER_POLL = 32
#: wall time between two saves of the signing timestamp to the key file
SIGNING_SAVE_INTERVAL_S = 10.0


class GroundStationEndpoint:
    """Links to ground stations plus the protocol pieces that answer them.

    pieces: objects with ``HANDLES``, ``handle(msg, peer, now_wall) -> list`` and
    ``tick(now_sim, now_wall) -> list``. A message type handled by several pieces (HEARTBEAT:
    the failsafe watches it) goes to each of them.
    receive_interval_s: ``poll`` reads the sockets at most this often in wall time (and again
    at once while messages keep coming); the pieces tick at every poll.
    authority: who is obeyed (default: ground-station ids 245..255).
    signing: the links' shared signing state (None: no signing, SETUP_SIGNING refused).
    may_change_key: called before a SETUP_SIGNING is applied (the runtime: not armed).
    """

    def __init__(
        self,
        links: Sequence[Link],
        pieces: Sequence[object],
        receive_interval_s: float = RECEIVE_INTERVAL_S,
        *,
        authority: Authority | None = None,
        signing: Signing | None = None,
        may_change_key: Callable[[], bool] | None = None,
    ):
        self.links = list(links)
        self.pieces = list(pieces)
        self.receive_interval_s = float(receive_interval_s)
        self.authority = authority if authority is not None else Authority()
        self.signing = signing
        self.may_change_key = may_change_key
        self.routes = Routes()
        self.limiters = [StatusTextLimiter() for _ in self.links]
        self._last_receive_wall = -math.inf
        self._receiving = False  # the last look found messages: look again at the next poll
        self._now_wall = 0.0
        self._last_save_wall = -math.inf
        self._routes: dict[str, list] = defaultdict(list)
        for piece in self.pieces:
            for name in piece.HANDLES:
                self._routes[name].append(piece)
        self.received = 0
        self.unrouted = 0

    @classmethod
    def open(
        cls,
        urls: Sequence[str],
        pieces: Sequence[object],
        *,
        tlog=None,
        loss=None,
        authority: Authority | None = None,
        signing: Signing | None = None,
        may_change_key: Callable[[], bool] | None = None,
        system_id: int = 1,
    ):
        links = []
        try:
            for index, url in enumerate(urls):
                links.append(
                    Link.open(
                        url,
                        system_id=system_id,
                        component_id=1,
                        tlog=tlog,
                        loss=loss,
                        name=f"ground-station link {url}",
                        signing=signing,
                        link_id=index,
                        datagrams_per_recv=DATAGRAMS_PER_POLL,
                    )
                )
        except LinkError:
            for link in links:
                link.close()
            raise
        return cls(
            links, pieces, authority=authority, signing=signing, may_change_key=may_change_key
        )

    def poll(self, now_sim: float | None, now_wall: float) -> None:
        """Receive what has arrived (without waiting; at most every ``receive_interval_s`` of
        wall time: lockstep polls every step, thousands of times a second, while ground
        stations resend after ~0.5 s), answer it, send what is due."""
        self._now_wall = now_wall
        everyone: list = []
        direct: dict[tuple[int, tuple[str, int]], list] = {}
        if self._receiving or now_wall - self._last_receive_wall >= self.receive_interval_s:
            self._last_receive_wall = now_wall
            got = 0
            for index, link in enumerate(self.links):
                for rx in link.recv(0.0):
                    got += 1
                    self._receive(index, link, rx, now_wall, everyone, direct)
            self.received += got
            self._receiving = got > 0
            self.authority.note_link_counts(self._link_refusals())
        for piece in self.pieces:
            for item in piece.tick(now_sim, now_wall):
                self._place(item, None, everyone, direct)
        if all(limiter.has_room(now_wall) for limiter in self.limiters):
            # first in line: the refusal summary is the text a flood must not crowd out
            everyone[:0] = self.authority.report(now_wall)
        if self.signing is not None and now_wall - self._last_save_wall >= SIGNING_SAVE_INTERVAL_S:
            self._last_save_wall = now_wall
            self.signing.save()
        for (index, peer), msgs in direct.items():
            self._send_link(index, msgs, peer)
        self.send(everyone)

    def _receive(self, index: int, link: Link, rx, now_wall: float, everyone, direct) -> None:
        msg = rx.msg
        kind = msg.get_type()
        if kind == "SETUP_SIGNING":
            everyone += self._setup_signing(link, msg)
            return
        targets = self._routes.get(kind)
        if not targets:
            self.unrouted += 1
            return
        if not self.authority.admit(msg):
            return
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        self.routes.learn(*sender, index, rx.peer)
        asker = (index, rx.peer)
        announce_value = kind == "PARAM_SET"  # every ground station learns the (new) value
        for piece in targets:
            for item in piece.handle(msg, rx.peer, now_wall):
                if announce_value and not isinstance(item, Directed | Broadcast):
                    if item.get_type() == "PARAM_VALUE":
                        item = Broadcast(item)
                self._place(item, asker, everyone, direct)

    def _place(self, item, asker, everyone: list, direct: dict) -> None:
        """Put one message of a piece where it goes (see mavlink_bridge.gcs.routing)."""
        if isinstance(item, Broadcast):
            everyone.append(item.msg)
            return
        if isinstance(item, Directed):
            where = self.routes.find(*item.to)
            if where is not None:
                direct.setdefault(where, []).append(item.msg)
            return
        msg = item
        if msg.get_type() in ANNOUNCEMENTS:
            everyone.append(msg)
            return
        target = target_of(msg)
        if target is not None:
            where = self.routes.find(*target)
            if where is not None:
                direct.setdefault(where, []).append(msg)
            elif asker is None:
                everyone.append(msg)  # a system we never heard: nowhere better to send it
            else:
                direct.setdefault(asker, []).append(msg)
            return
        if asker is not None:
            direct.setdefault(asker, []).append(msg)
        else:
            everyone.append(msg)

    def _setup_signing(self, link: Link, msg) -> list:
        authority = self.authority
        if not link.trusted:
            authority.refuse("SETUP_SIGNING untrusted link")
            return []
        if not authority.admit(msg):
            return []
        if self.signing is None:
            authority.refuse("SETUP_SIGNING: no signing")
            return []
        if self.may_change_key is not None and not self.may_change_key():
            return statustext(mavlink.MAV_SEVERITY_WARNING, "SETUP_SIGNING refused: armed")
        self.signing.set_key(bytes(msg.secret_key), int(msg.initial_timestamp))
        if self.signing.key is None:
            return statustext(mavlink.MAV_SEVERITY_NOTICE, "signing disabled (zero key)")
        saved = self.signing.save()
        where = f"saved to {self.signing.key_path.name}" if saved else "not saved: no key file"
        return statustext(mavlink.MAV_SEVERITY_NOTICE, f"signing key set ({where})")

    def _link_refusals(self) -> dict[str, int]:
        totals: dict[str, int] = defaultdict(int)
        for link in self.links:
            stats = link.stats
            totals["foreign_datagrams"] += stats.foreign_datagrams
            totals["unsigned"] += stats.unsigned
            totals["bad_signature"] += stats.bad_signature
            totals["replayed"] += stats.replayed
        return totals

    def _send_link(self, index: int, msgs: list, to=None) -> None:
        msgs = self.limiters[index].filter(msgs, self._now_wall)
        if msgs:
            self.links[index].send_many(msgs, to)

    def send(self, msgs: Sequence[object]) -> None:
        """Send messages to every ground station on every link (STATUSTEXT rate-limited per
        link; a ``Directed`` one only where its system was heard)."""
        if not msgs and not any(limiter.suppressed for limiter in self.limiters):
            return  # the common case, every control step
        plain = []
        for item in msgs:
            if isinstance(item, Directed):
                where = self.routes.find(*item.to)
                if where is not None:
                    self._send_link(where[0], [item.msg], where[1])
            else:
                plain.append(item.msg if isinstance(item, Broadcast) else item)
        for index, limiter in enumerate(self.limiters):
            out = limiter.filter(plain, self._now_wall) if plain else []
            out += limiter.flush(self._now_wall)
            if out:
                self.links[index].send_many(out)

    def close(self) -> None:
        if self.signing is not None:
            self.signing.save()
        for link in self.links:
            link.close()
