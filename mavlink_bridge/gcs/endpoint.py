"""The vehicle's MAVLink face to ground stations: its links and the sans-IO protocol pieces.

Each piece (commander, telemetry, mission protocol, parameters, offboard receiver, GCS-link
failsafe) says which message types it handles (``HANDLES``), answers them with ``handle`` and
produces timed messages with ``tick``; none of them touches a socket or a clock. This class
owns the links (by default as PX4 SITL: UDP to 127.0.0.1:14550 for ground stations and
127.0.0.1:14540 for offboard APIs such as MAVSDK, answering whoever writes back), routes what
arrives to the pieces and sends what they return to every ground station.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

from mavlink_bridge.link import Link, LinkError

#: PX4 SITL's outputs: ground station (QGroundControl, MAVProxy) and offboard API (MAVSDK).
DEFAULT_GCS_URLS = ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540")
#: wall time between two looks at the ground-station sockets (lockstep runs ~20 steps a ms)
RECEIVE_INTERVAL_S = 0.001


class GroundStationEndpoint:
    """Links to ground stations plus the protocol pieces that answer them.

    pieces: objects with ``HANDLES``, ``handle(msg, peer, now_wall) -> list`` and
    ``tick(now_sim, now_wall) -> list``. A message type handled by several pieces (HEARTBEAT:
    the failsafe watches it) goes to each of them.
    receive_interval_s: ``poll`` reads the sockets at most this often in wall time (and again
    at once while messages keep coming); the pieces tick at every poll.
    """

    def __init__(
        self,
        links: Sequence[Link],
        pieces: Sequence[object],
        receive_interval_s: float = RECEIVE_INTERVAL_S,
    ):
        self.links = list(links)
        self.pieces = list(pieces)
        self.receive_interval_s = float(receive_interval_s)
        self._last_receive_wall = -math.inf
        self._receiving = False  # the last look found messages: look again at the next poll
        self._routes: dict[str, list] = defaultdict(list)
        for piece in self.pieces:
            for name in piece.HANDLES:
                self._routes[name].append(piece)
        self.received = 0
        self.unrouted = 0

    @classmethod
    def open(cls, urls: Sequence[str], pieces: Sequence[object], *, tlog=None, loss=None):
        links = []
        try:
            for url in urls:
                links.append(
                    Link.open(
                        url,
                        system_id=1,
                        component_id=1,
                        tlog=tlog,
                        loss=loss,
                        name=f"ground-station link {url}",
                    )
                )
        except LinkError:
            for link in links:
                link.close()
            raise
        return cls(links, pieces)

    def poll(self, now_sim: float | None, now_wall: float) -> None:
        """Receive what has arrived (without waiting; at most every ``receive_interval_s`` of
        wall time: lockstep polls every step, thousands of times a second, while ground
        stations resend after ~0.5 s), answer it, send what is due."""
        out: list = []
        if self._receiving or now_wall - self._last_receive_wall >= self.receive_interval_s:
            self._last_receive_wall = now_wall
            got = 0
            for link in self.links:
                for rx in link.recv(0.0):
                    got += 1
                    targets = self._routes.get(rx.msg.get_type())
                    if not targets:
                        self.unrouted += 1
                        continue
                    for piece in targets:
                        out.extend(piece.handle(rx.msg, rx.peer, now_wall))
            self.received += got
            self._receiving = got > 0
        for piece in self.pieces:
            out.extend(piece.tick(now_sim, now_wall))
        self.send(out)

    def send(self, msgs: Sequence[object]) -> None:
        """Send messages to every ground station on every link."""
        if not msgs:
            return
        for link in self.links:
            link.send_many(msgs)

    def close(self) -> None:
        for link in self.links:
            link.close()
