"""Who may command the vehicle: ground-station system ids, addressing, the refusal report.

Sans-IO policy of the ground-station endpoint (docs/mavlink.md §13). The link already keeps out
datagrams from addresses that are not its peer and frames whose signature is wrong
(``mavlink_bridge.link``, ``mavlink_bridge.signing``); what reaches :meth:`Authority.admit`
came from a known peer. It must then be addressed to us (``target_system`` /
``target_component`` 0 or ours: MAVLink's broadcast rule; anything else is another system's
traffic, dropped and counted, not reported) and come from a ground-station system id in
[MAV_GCS_SYSID, MAV_GCS_SYSID_HI] (named after ArduPilot's pair; default 245..255: MAVSDK's
245, QGroundControl's and MAVProxy's 255). Only then does a protocol piece see it, so a
refused frame cannot arm, change a mode, a mission or a parameter, or feed the link-loss
failsafe with its heartbeat.

Everything refused is counted by reason (``refused``) and reported at most once a second in
one summary STATUSTEXT ("refused 3000 frames: 2000 stranger address, 1000 sysid 66").
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.telemetry import statustext
from mavlink_bridge.signing import DEFAULT_ALLOW_UNSIGNED, SignMode
from uautopilot.errors import InvalidInputError

#: MAVSDK's ground-station system id (245) through QGroundControl's and MAVProxy's (255)
DEFAULT_GCS_SYSIDS = (245, 255)
REPORT_INTERVAL_S = 1.0
#: link counters (LinkStats fields) reported as refusals, and their names in the report
LINK_REFUSALS = {
    "foreign_datagrams": "stranger address",
    "unsigned": "unsigned",
    "bad_signature": "bad signature",
    "replayed": "replayed",
}


def parse_sysid_range(text: str) -> tuple[int, int]:
    """``"245-255"`` or ``"255"`` -> (245, 255) / (255, 255)."""
    lo_text, sep, hi_text = str(text).partition("-")
    try:
        lo = int(lo_text)
        hi = int(hi_text) if sep else lo
    except ValueError:
        raise InvalidInputError(
            f"ground-station system ids {text!r}: give ID or LOW-HIGH, e.g. 245-255"
        ) from None
    if not (1 <= lo <= hi <= 255):
        raise InvalidInputError(f"ground-station system ids {text!r}: need 1 <= LOW <= HIGH <= 255")
    return lo, hi


@dataclass(frozen=True)
class AuthorityConfig:
    """The start-up values of the authority parameters and the signing set-up."""

    gcs_sysids: tuple[int, int] = DEFAULT_GCS_SYSIDS
    #: MAV_SIGN_MODE once a key is there (no key: nothing is signed or checked)
    sign_mode: SignMode = SignMode.REQUIRE
    #: key file (32-byte key [+ 8-byte timestamp], mode 0600): loaded at start if it exists,
    #: a SETUP_SIGNING key and the timestamp saved to it. None: a SETUP_SIGNING key (on a
    #: trusted link) is kept in memory only.
    signing_key_path: str | None = None
    allow_unsigned: tuple[str, ...] = tuple(sorted(DEFAULT_ALLOW_UNSIGNED))

    def __post_init__(self) -> None:
        lo, hi = self.gcs_sysids
        if not (1 <= lo <= hi <= 255):
            raise InvalidInputError(
                f"AuthorityConfig.gcs_sysids {self.gcs_sysids}: need 1 <= low <= high <= 255"
            )
        object.__setattr__(self, "sign_mode", SignMode.parse(self.sign_mode))


class Authority:
    """Admission of decoded frames from known peers, and the refusal report."""

    def __init__(
        self,
        config: AuthorityConfig | None = None,
        *,
        system_id: int = 1,
        component_id: int = 1,
    ):
        cfg = AuthorityConfig() if config is None else config
        self.system_id = system_id
        self.component_id = component_id
        self.gcs_sysids = cfg.gcs_sysids
        self.refused: Counter[str] = Counter()  # totals by reason
        self.not_for_us = 0
        self._pending: Counter[str] = Counter()
        self._link_seen: dict[str, int] = {}
        self._last_report_wall = -math.inf

    def admit(self, msg) -> bool:
        """True if ``msg`` may reach the protocol pieces (see the module docstring)."""
        target_system = getattr(msg, "target_system", 0)
        target_component = getattr(msg, "target_component", 0)
        if target_system not in (0, self.system_id) or target_component not in (
            0,
            self.component_id,
        ):
            self.not_for_us += 1
            return False
        sender = msg.get_srcSystem()
        lo, hi = self.gcs_sysids
        if not lo <= sender <= hi:
            self.refuse(f"sysid {sender}")
            return False
        return True

    def refuse(self, reason: str, n: int = 1) -> None:
        self.refused[reason] += n
        self._pending[reason] += n

    def note_link_counts(self, totals: dict[str, int]) -> None:
        """The links' cumulative refusal counters (LINK_REFUSALS fields): new ones are
        counted as refusals."""
        for field, name in LINK_REFUSALS.items():
            total = totals.get(field, 0)
            new = total - self._link_seen.get(field, 0)
            if new > 0:
                self.refuse(name, new)
            self._link_seen[field] = total

    def report(self, now_wall: float) -> list:
        """The summary STATUSTEXT of what was refused since the last one, at most once per
        REPORT_INTERVAL_S of wall time."""
        if not self._pending or now_wall - self._last_report_wall < REPORT_INTERVAL_S:
            return []
        total = sum(self._pending.values())
        parts = ", ".join(f"{n} {reason}" for reason, n in self._pending.most_common(3))
        if len(self._pending) > 3:
            parts += ", ..."
        self._pending.clear()
        self._last_report_wall = now_wall
        return statustext(mavlink.MAV_SEVERITY_WARNING, f"refused {total} frames: {parts}")
