"""A .tlog replayed into the dashboard (``replay_tlog``), with a warning at each damaged
region of the file."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from mavlink_bridge.dashboard.options import DashboardOptions
from mavlink_bridge.dashboard.pipeline import Dashboard, DashboardReport
from mavlink_bridge.tlog import TlogDamage, TlogReader

if TYPE_CHECKING:  # rerun itself is the sink's
    import rerun as rr


def damage_warning(damage: TlogDamage) -> str:
    """The event and report warning for a damaged .tlog region."""
    return (
        f".tlog damaged at byte offset {damage.offset} ({damage.length} bytes skipped): "
        f"{damage.reason}"
    )


def replay_tlog(
    path: str | Path,
    rec: rr.RecordingStream,
    options: DashboardOptions | None = None,
    *,
    stop_at_damage: bool = False,
    progress=None,
) -> DashboardReport:
    """Log a .tlog to ``rec``. Damage (TlogReader.damage) is reported in ``events`` at the
    vehicle time where it was met, with its byte offset, and in the report's ``damage``; the
    replay carries on after it (TlogReader resynchronises) unless ``stop_at_damage``.
    ``progress(seconds)``, if given, is called with the log time replayed so far (from its
    first record) after each record."""
    reader = TlogReader(path)
    dash = Dashboard(rec, options)
    rec.send_recording_name(Path(path).name)
    noted: list[TlogDamage] = []

    def note_damage() -> None:
        for damage in reader.damage[len(noted) :]:
            noted.append(damage)
            dash.warn(damage_warning(damage))

    started = False
    for record in reader.records():
        if len(reader.damage) > len(noted):
            note_damage()
            if stop_at_damage:
                break
        if not started:
            rec.send_recording_start_time_nanos(record.time_usec * 1000)
            started = True
            first_usec = record.time_usec
        now = record.time_usec / 1e6
        dash.check_link(now)
        dash.handle(record.msg, now)
        if progress is not None:
            progress((record.time_usec - first_usec) / 1e6)
    else:
        note_damage()
    return dataclasses.replace(dash.finish(), damage=tuple(noted))
