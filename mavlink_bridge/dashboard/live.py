"""A live MAVLink link into the dashboard (``run_live``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from mavlink_bridge.dashboard.options import DashboardOptions
from mavlink_bridge.dashboard.pipeline import Dashboard, DashboardReport
from mavlink_bridge.framing import mavlink
from mavlink_bridge.link import Link

if TYPE_CHECKING:  # rerun itself is the sink's
    import rerun as rr


def run_live(
    link: Link,
    rec: rr.RecordingStream,
    options: DashboardOptions | None = None,
    *,
    duration_s: float | None = None,
    should_stop: Callable[[], bool] | None = None,
    heartbeat: bool = False,
    flush_interval_s: float = 0.2,
    clock: Callable[[], float] = time.monotonic,
) -> DashboardReport:
    """Log what arrives on ``link`` until ``duration_s`` of wall time, ``should_stop()`` or
    Ctrl-C; flush every ``flush_interval_s``. ``heartbeat``: send a MAV_TYPE_GCS HEARTBEAT
    each second (some vehicles stream only to a peer they have heard; note that a GCS
    heartbeat arms the vehicle's GCS-loss failsafe)."""
    dash = Dashboard(rec, options)
    rec.send_recording_name(link.name)
    rec.send_recording_start_time_nanos(time.time_ns())
    start = clock()
    last_flush = last_hb = start - 10.0
    gcs_heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )
    try:
        while True:
            now = clock()
            if duration_s is not None and now - start >= duration_s:
                break
            if should_stop is not None and should_stop():
                break
            if heartbeat and now - last_hb >= 1.0:
                link.send(gcs_heartbeat)
                last_hb = now
            for received in link.recv(0.05):
                dash.handle(received.msg, clock())
            now = clock()
            dash.check_link(now)
            if now - last_flush >= flush_interval_s:
                dash.flush()
                last_flush = now
    except KeyboardInterrupt:
        pass
    return dash.finish()
