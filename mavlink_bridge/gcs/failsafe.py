"""Ground-station link loss failsafe (PX4's COM_DL_LOSS_T / NAV_DLL_ACT), sans-IO.

Armed only after a ground station has shown itself: a HEARTBEAT with type MAV_TYPE_GCS (any
system, any link; our own system id is not a ground station). When no GCS heartbeat has arrived
for ``timeout_s`` seconds of WALL time (ground stations beat on wall time), the link is lost:
one ``GcsLinkLost`` event (with the configured action) and a STATUSTEXT, once per loss. The
next GCS heartbeat regains the link: one ``GcsLinkRegained`` event and a STATUSTEXT.

The events are taken with ``take_events()``; the endpoint passes them to the commander
(``Commander.apply_failsafe(event.action)`` / ``Commander.clear_failsafe()``), which acts on
the vehicle (only while armed) and reports MAV_STATE_CRITICAL while the failsafe is active.
The offboard setpoint loss is not handled here: the commander leaves OFFBOARD for HOLD when
``OffboardReceiver.streaming`` turns false.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.telemetry import statustext
from uautopilot.errors import InvalidInputError

COM_DL_LOSS_T_S = 10.0  # PX4's default data-link loss timeout


class FailsafeAction(Enum):
    """What the vehicle does when the ground-station link is lost (NAV_DLL_ACT)."""

    NONE = "none"  # report only
    HOLD = "hold"
    LAND = "land"
    RETURN = "return"

    @classmethod
    def parse(cls, value: str | FailsafeAction) -> FailsafeAction:
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).strip().lower())
        except ValueError:
            choices = ", ".join(a.value for a in cls)
            raise InvalidInputError(
                f"failsafe action {value!r} is not known; choose one of {choices}"
            ) from None


@dataclass(frozen=True)
class GcsLinkLost:
    """No GCS heartbeat for ``silent_s`` seconds: do ``action``."""

    action: FailsafeAction
    silent_s: float


@dataclass(frozen=True)
class GcsLinkRegained:
    """A GCS heartbeat arrived again after a loss."""

    silent_s: float


FailsafeEvent = GcsLinkLost | GcsLinkRegained


class GcsFailsafe:
    """The GCS link watchdog.

    timeout_s: silence (wall) after which the link counts as lost; action: what to do then.
    system_id: ours (heartbeats from it are ignored).
    """

    HANDLES = frozenset({"HEARTBEAT"})

    def __init__(
        self,
        *,
        timeout_s: float = COM_DL_LOSS_T_S,
        action: FailsafeAction | str = FailsafeAction.RETURN,
        system_id: int = 1,
    ):
        self.timeout_s = timeout_s
        self.action = action
        self.system_id = int(system_id)
        self._last_gcs_wall: float | None = None
        self._lost = False
        self._events: list[FailsafeEvent] = []

    @property
    def timeout_s(self) -> float:
        return self._timeout_s

    @timeout_s.setter
    def timeout_s(self, value: float) -> None:
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise InvalidInputError(
                f"GCS link loss timeout = {value!r}; give seconds > 0 (COM_DL_LOSS_T)"
            )
        self._timeout_s = float(value)

    @property
    def action(self) -> FailsafeAction:
        return self._action

    @action.setter
    def action(self, value: FailsafeAction | str) -> None:
        self._action = FailsafeAction.parse(value)

    @property
    def gcs_seen(self) -> bool:
        """A ground-station heartbeat has been received at least once."""
        return self._last_gcs_wall is not None

    @property
    def link_lost(self) -> bool:
        return self._lost

    def take_events(self) -> list[FailsafeEvent]:
        """The events since the last call (drained)."""
        events, self._events = self._events, []
        return events

    def handle(self, msg, peer, now_wall: float) -> list:
        if msg.get_type() != "HEARTBEAT" or msg.type != mavlink.MAV_TYPE_GCS:
            return []
        if msg.get_srcSystem() == self.system_id:
            return []
        out = []
        if self._lost:
            silent = now_wall - self._last_gcs_wall
            self._lost = False
            self._events.append(GcsLinkRegained(silent_s=silent))
            out = statustext(mavlink.MAV_SEVERITY_INFO, f"GCS link regained after {silent:.1f} s")
        self._last_gcs_wall = now_wall
        return out

    def tick(self, now_sim: float | None, now_wall: float) -> list:
        if self._lost or self._last_gcs_wall is None:
            return []
        silent = now_wall - self._last_gcs_wall
        if silent < self._timeout_s:
            return []
        self._lost = True
        self._events.append(GcsLinkLost(action=self._action, silent_s=silent))
        return statustext(
            mavlink.MAV_SEVERITY_CRITICAL,
            f"GCS link lost ({silent:.1f} s): failsafe {self._action.value}",  # <= 50 chars
        )
