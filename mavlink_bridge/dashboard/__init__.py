"""MAVLink -> rerun dashboard: a flight seen in a 3D view, plots and an event log.

One role per module, and the data flows one way, message -> state -> sink:
``state`` (what the messages tell of the vehicle, no rerun), ``sink`` (what a state change logs
where: the entity paths), ``pipeline`` (``Dashboard``: the two joined, and its report),
``blueprint`` (the layout), ``replay`` / ``live`` (a .tlog or a link in), ``controller``
(``ControllerLog``: the cascade's internals), ``recording`` (made and read back), ``paths``
(the entity names), ``options``. This face hands on the names the rest of the code imports.
"""

from mavlink_bridge.dashboard.blueprint import blueprint
from mavlink_bridge.dashboard.controller import ControllerLog
from mavlink_bridge.dashboard.live import run_live
from mavlink_bridge.dashboard.options import DashboardOptions
from mavlink_bridge.dashboard.paths import *  # noqa: F403 (TIMELINE and the entity paths)
from mavlink_bridge.dashboard.paths import __all__ as _paths
from mavlink_bridge.dashboard.pipeline import Dashboard, DashboardReport, MissingData
from mavlink_bridge.dashboard.recording import EntityData, new_recording, read_recording
from mavlink_bridge.dashboard.replay import replay_tlog

__all__ = [
    *_paths,
    "ControllerLog",
    "Dashboard",
    "DashboardOptions",
    "DashboardReport",
    "EntityData",
    "MissingData",
    "blueprint",
    "new_recording",
    "read_recording",
    "replay_tlog",
    "run_live",
]
