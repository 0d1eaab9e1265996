"""A dashboard recording: made (``new_recording``) and read back (``read_recording``, with
rerun's own reader ``rerun.chunk.RrdReader``; rerun 0.41 has no ``rerun.dataframe``: each
entity's rows on ``vehicle_time``)."""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from mavlink_bridge.dashboard.paths import TIMELINE


def new_recording(
    application_id: str = "uautopilot_dashboard", recording_id: str | None = None
) -> rr.RecordingStream:
    """A RecordingStream for the dashboard: its own (not rerun's global one), no wall-clock
    ``log_time`` timeline, no automatic properties (``replay_tlog`` / ``run_live`` set the
    start time and name). Attach a sink (``save``, ``connect_grpc``, ``serve_grpc``)."""
    rec = rr.RecordingStream(
        application_id,
        recording_id=recording_id if recording_id is not None else uuid.uuid4().hex,
        send_properties=False,
    )
    rec.set_log_time_enabled(False)
    return rec


@dataclass(frozen=True)
class EntityData:
    """One entity's data read back from an .rrd: per component, the rows (time_ns, value)
    sorted by time on ``TIMELINE`` (time None for static rows)."""

    path: str
    components: tuple[tuple[str, tuple], ...]

    def rows(self, component: str) -> list:
        return list(dict(self.components).get(component, ()))

    def times_s(self, component: str) -> np.ndarray:
        return np.array([t for t, _ in self.rows(component) if t is not None], dtype=float) / 1e9

    def values(self, component: str) -> list:
        return [v for _, v in self.rows(component)]


def read_recording(path: str | Path, timeline: str = TIMELINE) -> dict[str, EntityData]:
    """Read an .rrd with rerun's own reader (``rerun.chunk.RrdReader``): entity path ->
    EntityData of the first recording store (the blueprint is a store of its own). Rows are
    in time order, rows at the same time in logging order (their RowId); static rows first."""
    reader = rr.chunk.RrdReader(str(path))
    found: dict[str, dict[str, list]] = {}
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        row_ids = batch.column("rerun.controls.RowId").to_pylist()
        times = batch.column(timeline).cast("int64").to_pylist() if timeline in names else None
        comps = found.setdefault(chunk.entity_path.lstrip("/"), {})
        for name in names:
            meta = batch.schema.field(name).metadata or {}
            if meta.get(b"rerun:kind") != b"data":
                continue
            rows = comps.setdefault(name, [])
            for k, value in enumerate(batch.column(name).to_pylist()):
                if value is not None:
                    rows.append((None if times is None else times[k], row_ids[k], value))
    out = {}
    for entity, comps in found.items():
        ordered = []
        for name, rows in sorted(comps.items()):
            rows.sort(key=lambda r: (-1 if r[0] is None else r[0], r[1]))
            ordered.append((name, tuple((t, v) for t, _, v in rows)))
        out[entity] = EntityData(entity, tuple(ordered))
    return out
