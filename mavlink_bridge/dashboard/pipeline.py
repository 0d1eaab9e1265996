"""``Dashboard``: MAVLink messages in, rerun entities out, one way: a message updates the state
(``state.DashboardState``), and the sink (``sink.DashboardSink``) logs what it changed.
``finish()`` returns the ``DashboardReport``: which messages came, which entity paths got data,
what is missing and which message would give it (also logged to ``events``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from mavlink_bridge.dashboard.changes import WARN
from mavlink_bridge.dashboard.options import DashboardOptions
from mavlink_bridge.dashboard.sink import LACKING, DashboardSink
from mavlink_bridge.dashboard.state import DashboardState
from mavlink_bridge.tlog import TlogDamage

if TYPE_CHECKING:  # rerun itself is the sink's
    import rerun as rr


@dataclass(frozen=True)
class MissingData:
    """Something the dashboard shows but this stream did not carry."""

    what: str  # "setpoint"
    entities: tuple[str, ...]  # the entity paths that stay empty
    needs: str  # the message(s) that would give it


@dataclass(frozen=True)
class DashboardReport:
    """What a dashboard run saw and logged.

    messages: (message type, count) of the vehicle's messages, sorted by type.
    entities: entity paths that got data (besides ``events``), sorted.
    damage: the .tlog's damaged regions (``replay_tlog``; none for a live link).
    other_systems: system ids seen besides the vehicle (ground stations included).
    first_time_s / last_time_s: the vehicle time span, s (None without any time field).
    """

    vehicle_system_id: int | None
    vehicle_type: str | None
    autopilot: str | None
    messages: tuple[tuple[str, int], ...]
    entities: tuple[str, ...]
    missing: tuple[MissingData, ...]
    warnings: tuple[str, ...]
    damage: tuple[TlogDamage, ...]
    other_systems: tuple[int, ...]
    first_time_s: float | None
    last_time_s: float | None
    events: int

    def count(self, message_type: str) -> int:
        return dict(self.messages).get(message_type, 0)

    def lacks(self, what: str) -> bool:
        return any(m.what == what for m in self.missing)


class Dashboard:
    """``handle(msg, now_wall)`` for every decoded message (any system: the state picks the
    vehicle); ``check_link(now_wall)`` between messages on a live link; ``warn(text)`` for a
    notice of the caller's (``replay_tlog``: .tlog damage); ``flush()`` sends buffered columns
    (``run_live`` calls it a few times per second); ``finish()`` flushes and returns the
    report. ``now_wall`` (s, any origin) is only used for link loss.
    """

    def __init__(self, rec: rr.RecordingStream, options: DashboardOptions | None = None):
        self.options = options if options is not None else DashboardOptions()
        self.sink = DashboardSink(rec, self.options)
        self.state = DashboardState(self.options)
        self.rec = rec
        self._update = self.state.handle
        self._log = self.sink.log

    @property
    def vehicle_id(self) -> int | None:
        return self.state.vehicle_id

    def handle(self, msg, now_wall: float) -> None:
        """One decoded MAVLink message; ``now_wall``: wall time (live) or the .tlog stamp, s."""
        changes = self._update(msg, now_wall)
        if changes:
            self._log(changes)

    def check_link(self, now_wall: float) -> None:
        """Link loss on wall time: no vehicle HEARTBEAT for ``link_timeout_s``."""
        changes = self.state.check_link(now_wall)
        if changes:
            self.sink.log(changes)

    def warn(self, text: str, level: str = WARN) -> None:
        """A notice in ``events`` at the current vehicle time, listed in the report's warnings."""
        self.sink.log(self.state.warn(text, level))

    def flush(self) -> None:
        """Send every buffered column to the recording."""
        self.sink.flush()

    def finish(self) -> DashboardReport:
        """Log what the state held back and what the stream lacks, flush, return the report."""
        state = self.state
        self.sink.log(state.finish())
        self.flush()
        j = state.journal
        return DashboardReport(
            vehicle_system_id=state.vehicle_id,
            vehicle_type=state.vehicle_type_name(),
            autopilot=state.autopilot_name(),
            messages=tuple(sorted(state.counts.items())),
            entities=tuple(sorted(self.sink.logged)),
            missing=tuple(MissingData(m.what, LACKING[m], m.needs) for m in state.missing()),
            warnings=tuple(j.warnings),
            damage=(),
            other_systems=tuple(sorted(state.others - {state.vehicle_id})),
            first_time_s=None if j.first_us is None else j.first_us / 1e6,
            last_time_s=None if j.max_us is None else j.max_us / 1e6,
            events=j.events,
        )
