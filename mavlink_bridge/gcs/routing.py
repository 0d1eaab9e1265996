"""Where the vehicle's messages go, and how many STATUSTEXT a console gets (docs/mavlink.md §13).

Sans-IO pieces of the ground-station endpoint's output path:

- :class:`Directed` / :class:`Broadcast` let a protocol piece say where one of its messages
  goes when the default is wrong (a parameter list streamed by ``tick`` goes to whoever asked;
  an accepted PARAM_SET's PARAM_VALUE goes to every ground station).
- :class:`Routes` remembers on which link and from which address each (system, component)
  was last heard, as MAVLink routing does, so a reply carrying ``target_system`` goes back
  where the request came from, not to every ground station.
- :class:`StatusTextLimiter` keeps one link's console readable: at most 10 texts in any
  second, the same text at most once a second, and a "N messages suppressed" line.

Default destinations (``GroundStationEndpoint``): what a piece returns from ``handle`` answers
the sender, except the state announcements of :data:`ANNOUNCEMENTS` (everyone hears a mode
change or a new mission item); what it returns from ``tick`` goes to everyone unless it carries
a ``target_system`` (a mission-protocol retransmission) or is :class:`Directed`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.telemetry import statustext

#: message types every ground station hears even when one asked for them
ANNOUNCEMENTS = frozenset({"STATUSTEXT", "HEARTBEAT", "MISSION_CURRENT", "MISSION_ITEM_REACHED"})


@dataclass(frozen=True, slots=True)
class Directed:
    """``msg`` for the ground station (system, component) ``to`` only."""

    msg: object
    to: tuple[int, int]


@dataclass(frozen=True, slots=True)
class Broadcast:
    """``msg`` for every ground station, though it answers one."""

    msg: object


class Routes:
    """(system, component) -> (link index, peer address) where it was last heard."""

    def __init__(self) -> None:
        self._by_component: dict[tuple[int, int], tuple[int, tuple[str, int]]] = {}
        self._by_system: dict[int, tuple[int, tuple[str, int]]] = {}

    def learn(self, system: int, component: int, link: int, peer: tuple[str, int]) -> None:
        self._by_component[(system, component)] = (link, peer)
        self._by_system[system] = (link, peer)

    def find(self, system: int, component: int) -> tuple[int, tuple[str, int]] | None:
        """Where (system, component) is, or where its system is (component 0 or unknown)."""
        found = self._by_component.get((system, component))
        return found if found is not None else self._by_system.get(system)

    def __len__(self) -> int:
        return len(self._by_component)


def target_of(msg) -> tuple[int, int] | None:
    """(target_system, target_component) of a message addressed to one system, else None."""
    system = getattr(msg, "target_system", 0)
    if not system:
        return None
    return (system, getattr(msg, "target_component", 0))


class StatusTextLimiter:
    """Rate limit and de-duplication of the STATUSTEXT sent on one link (sans-IO).

    At most ``per_second`` texts in any window of ``window_s`` (the notice included), the same
    (severity, text) at most once per ``repeat_s``. The window is 1.2 s, not 1 s: a console
    that timestamps texts on arrival then still never sees more than ``per_second`` in one
    second while the delivery jitter (a loaded machine, a radio) stays below 0.2 s. A text is
    counted once however many chunks it takes (chunks after the first follow their first
    chunk's fate). ``filter(msgs, now_s)``
    returns what may be sent, in order, with the "N messages suppressed" notice before the
    first text allowed after a suppression; ``flush`` sends that notice once a flood is over.
    """

    def __init__(self, per_second: int = 10, repeat_s: float = 1.0, window_s: float = 1.2):
        self.per_second = int(per_second)
        self.repeat_s = float(repeat_s)
        self.window_s = float(window_s)
        self._times: deque[float] = deque()  # when the texts of the last second were sent
        self._recent: dict[tuple[int, bytes], float] = {}  # (severity, text) -> last sent
        self._passing: dict[int, bool] = {}  # chunk id -> its first chunk was sent
        self.suppressed = 0  # since the last notice
        self.suppressed_total = 0
        self.sent = 0

    def has_room(self, now_s: float) -> bool:
        """A text could be sent now (and the pending notice with it)."""
        return self._room(now_s) >= (2 if self.suppressed else 1)

    def _room(self, now_s: float) -> int:
        times = self._times
        while times and now_s - times[0] >= self.window_s:
            times.popleft()
        return self.per_second - len(times)

    def filter(self, msgs: list, now_s: float) -> list:
        out: list = []
        for msg in msgs:
            if msg.get_type() != "STATUSTEXT":
                out.append(msg)
                continue
            text_id, chunk_seq = int(msg.id), int(msg.chunk_seq)
            if text_id and chunk_seq:  # a later chunk: as its first went
                if self._passing.get(text_id):
                    out.append(msg)
                continue
            admitted = self._admit(msg, now_s)
            out += admitted
            if text_id:
                self._passing[text_id] = bool(admitted)
                if len(self._passing) > 64:
                    self._passing.pop(next(iter(self._passing)))
        return out

    def _admit(self, msg, now_s: float) -> list:
        text = bytes(msg.text) if not isinstance(msg.text, str) else msg.text.encode()
        key = (int(msg.severity), text.rstrip(b"\x00"))
        last = self._recent.get(key)
        if last is not None and now_s - last < self.repeat_s:
            self._suppress()
            return []
        room = self._room(now_s)
        if room < (2 if self.suppressed else 1):  # the notice needs room too
            self._suppress()
            return []
        out = self._notice(now_s) if self.suppressed else []
        self._times.append(now_s)
        self._recent[key] = now_s
        if len(self._recent) > 256:
            cutoff = now_s - self.repeat_s
            self._recent = {k: t for k, t in self._recent.items() if t >= cutoff}
        self.sent += 1
        out.append(msg)
        return out

    def _notice(self, now_s: float) -> list:
        self._times.append(now_s)
        n, self.suppressed = self.suppressed, 0
        return statustext(mavlink.MAV_SEVERITY_NOTICE, f"{n} messages suppressed")

    def _suppress(self) -> None:
        self.suppressed += 1
        self.suppressed_total += 1

    def flush(self, now_s: float) -> list:
        """The "N messages suppressed" notice once the flood has stopped (the endpoint calls
        it at every send, so the count is not held back until the next text)."""
        if not self.suppressed or self._room(now_s) < self.per_second:
            return []  # only after a whole second without texts
        return self._notice(now_s)
