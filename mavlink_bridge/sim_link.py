"""The autopilot's side of the simulator link: receive each step's state, send the motors.

``SimulatorLink`` connects over TCP to the simulator (``sim.server``, or any simulator speaking
the PX4 simulator API on 4560), and in lockstep:

    step = link.receive_state()          # blocks until the next step's state arrives
    u = ...controller...
    link.send_actuators(u, step.time_usec, armed)

State source: ODOMETRY (``source="odometry"``, the default: float32 pose and velocity, the
precise source, ``hil.messages.measure`` reproduces it in process), or HIL_STATE_QUATERNION
(``source="hil_state"`` with a ``home``: for simulators that send no ODOMETRY; position
quantised to ~1 cm). A step is complete when its state message arrives (our server sends it
last in the step); the HIL_SENSOR / HIL_GPS / HIL_STATE_QUATERNION with the same time_usec that
came before it are handed over with it, as CRC-checked frames decoded only when read (the
stamps come from the frames' first payload bytes: only the state message of each step is
decoded, ~10 us a step saved). State messages that do not advance time_usec (duplicates,
stale repeats) are ignored.

A simulator that sends no new state for ``timeout_s`` (wall time), or closes the connection,
raises ``SimulatorLinkError`` naming it. The link uses system id 1 / component id 1
(MAV_COMP_ID_AUTOPILOT1): it is the autopilot of the simulated vehicle.
"""

from __future__ import annotations

import functools
import math
import struct
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.hil.f16 import named_value
from mavlink_bridge.hil.messages import (
    decode_state,
    decode_state_from_hil_state,
    decode_state_payload,
)
from mavlink_bridge.hil.quadrotor import encode_actuators
from mavlink_bridge.link import Link, LinkClosed, LinkError
from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import HomePosition

DEFAULT_URL = "tcp:127.0.0.1:4560"
AUTOPILOT_SYSTEM_ID = 1
AUTOPILOT_COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1  # 1
_CONNECT_RETRY_S = 0.1
#: the messages of a step: message id -> name. Each starts with time_usec (uint64, first on the
#: wire), so a frame's stamp is read from its payload before (or without) decoding it.
_STEP_IDS = {
    mavlink.MAVLINK_MSG_ID_ODOMETRY: "ODOMETRY",
    mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: "HIL_STATE_QUATERNION",
    mavlink.MAVLINK_MSG_ID_HIL_SENSOR: "HIL_SENSOR",
    mavlink.MAVLINK_MSG_ID_HIL_GPS: "HIL_GPS",
}
_U64 = struct.Struct("<Q")
_MAX_NAMED = 32  # NAMED_VALUE_FLOAT frames kept between two states (the newest)


_ODOMETRY_SIZE = mavlink.MAVLink_odometry_message.unpacker.size


def _payload(raw: bytes, size: int) -> bytes:
    """The payload of a checked frame at its full size (MAVLink 2 strips trailing zeros)."""
    start = 10 if raw[0] == 0xFD else 6
    payload = raw[start : start + raw[1]]
    return payload if len(payload) >= size else payload.ljust(size, b"\x00")


def _peek(raw: bytes) -> tuple[int, int]:
    """(message id, time_usec) of a checked frame of one of the step messages."""
    if raw[0] == 0xFD:  # MAVLink 2: 10-byte header, trailing zeros of the payload stripped
        msgid = raw[7] | (raw[8] << 8) | (raw[9] << 16)
        head = raw[10 : 10 + min(raw[1], 8)]
    else:  # MAVLink 1: 6-byte header, one-byte id
        msgid = raw[5]
        head = raw[6 : 6 + min(raw[1], 8)]
    if msgid not in _STEP_IDS:
        return msgid, -1
    return msgid, _U64.unpack(head.ljust(8, b"\x00"))[0]


class SimulatorLinkError(ConnectionError):
    """The simulator cannot be reached, stopped sending, or closed the link.

    ``reason``: "connect", "timeout", "closed", "bad_state".
    """

    def __init__(self, message: str, reason: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class SimulatorStep:
    """One step's state from the simulator.

    time_usec: simulation time of the state (the stamp to answer with); state: (12,) NED / FRD
    (``hil.messages`` layout); hil_state, sensor, gps: that step's HIL_STATE_QUATERNION,
    HIL_SENSOR and HIL_GPS messages (None if not sent this step; HIL_GPS comes at 10 Hz),
    decoded when first read (the autopilot flies on the state alone).
    frames: the frames of that step's other messages by message id (CRC-checked).
    named: the NAMED_VALUE_FLOAT frames that came since the previous state (the simulator's
    values of this step that no HIL message carries, e.g. the F-16's fuel; ``hil.f16``).
    """

    time_usec: int
    state: np.ndarray
    frames: dict[int, bytes] = field(default_factory=dict, repr=False)
    named: tuple[bytes, ...] = field(default=(), repr=False)

    @property
    def time_s(self) -> float:
        return self.time_usec * 1e-6

    def _message(self, msgid: int):
        raw = self.frames.get(msgid)
        return decode_frame(raw) if raw is not None else None

    @functools.cached_property
    def hil_state(self):
        return self._message(mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION)

    @functools.cached_property
    def named_values(self) -> dict[str, float]:
        """name -> value of this step's NAMED_VALUE_FLOAT messages (the last of a name wins)."""
        return dict(named_value(decode_frame(raw)) for raw in self.named)

    @functools.cached_property
    def sensor(self):
        return self._message(mavlink.MAVLINK_MSG_ID_HIL_SENSOR)

    @functools.cached_property
    def gps(self):
        return self._message(mavlink.MAVLINK_MSG_ID_HIL_GPS)


class SimulatorLink:
    """The autopilot's lockstep link to the simulator (see the module docstring).

    url: "tcp:HOST:PORT" of the simulator; timeout_s: wall time to wait for a step's state;
    connect_timeout_s: how long ``connect`` keeps retrying a refused connection;
    source: "odometry" or "hil_state" (needs ``home``); tlog: a TlogWriter for both directions.
    """

    def __init__(
        self,
        url: str = DEFAULT_URL,
        timeout_s: float = 2.0,
        *,
        connect_timeout_s: float = 10.0,
        source: str = "odometry",
        home: HomePosition | None = None,
        tlog=None,
    ) -> None:
        if not isinstance(url, str) or not url.startswith("tcp:"):
            raise InvalidInputError(
                f"simulator url {url!r}: give tcp:HOST:PORT (the simulator listens, e.g. "
                f"{DEFAULT_URL})"
            )
        for value, name in ((timeout_s, "timeout_s"), (connect_timeout_s, "connect_timeout_s")):
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not (math.isfinite(value) and value > 0)
            ):
                raise InvalidInputError(f"{name} = {value!r}: give a finite number of s > 0")
        if source not in ("odometry", "hil_state"):
            raise InvalidInputError(f"source = {source!r}: 'odometry' or 'hil_state'")
        if source == "hil_state" and not isinstance(home, HomePosition):
            raise InvalidInputError(
                "source = 'hil_state' needs home=HomePosition(...): HIL_STATE_QUATERNION is "
                "geodetic and the state is NED from home"
            )
        self.url = url
        self.timeout_s = float(timeout_s)
        self.connect_timeout_s = float(connect_timeout_s)
        self.source = source
        self.home = home
        self._tlog = tlog
        self._state_type = "ODOMETRY" if source == "odometry" else "HIL_STATE_QUATERNION"
        self._state_id = (
            mavlink.MAVLINK_MSG_ID_ODOMETRY
            if source == "odometry"
            else mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
        )
        self._link: Link | None = None
        self._pending: deque = deque()
        self._last_time: int | None = None
        self._step_frames: dict[int, tuple[int, bytes]] = {}  # id -> (time_usec, frame)
        self._named: list[bytes] = []  # NAMED_VALUE_FLOAT frames since the last state
        self.ignored_duplicates = 0
        hostport = url.removeprefix("tcp:").removeprefix("//")
        self.name = f"simulator at {hostport}"

    # --- connection -----------------------------------------------------------------------

    def connect(self) -> None:
        """Connect, retrying a refused connection for ``connect_timeout_s``."""
        if self._link is not None:
            return
        deadline = time.monotonic() + self.connect_timeout_s
        while True:
            try:
                self._link = Link.open(
                    self.url,
                    system_id=AUTOPILOT_SYSTEM_ID,
                    component_id=AUTOPILOT_COMPONENT_ID,
                    tlog=self._tlog,
                    name="simulator",
                    connect_timeout_s=max(0.1, min(2.0, self.connect_timeout_s)),
                    send_timeout_s=self.timeout_s,
                )
                return
            except LinkError as exc:
                if time.monotonic() + _CONNECT_RETRY_S >= deadline:
                    raise SimulatorLinkError(
                        f"no {self.name} after {self.connect_timeout_s} s of retries ({exc}); "
                        "start `uautopilot sim` first",
                        "connect",
                    ) from exc
                time.sleep(_CONNECT_RETRY_S)

    def close(self) -> None:
        if self._link is not None:
            self._link.close()
            self._link = None

    def __enter__(self) -> SimulatorLink:
        self.connect()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    @property
    def link(self) -> Link:
        """The underlying Link (stats, local address)."""
        if self._link is None:
            raise SimulatorLinkError(f"not connected to the {self.name}; call connect()", "connect")
        return self._link

    # --- lockstep -------------------------------------------------------------------------

    def receive_state(self, wait_s: float | None = None) -> SimulatorStep | None:
        """Block until the next step's state arrives: SimulatorLinkError after timeout_s, or,
        with ``wait_s``, None once ``wait_s`` has passed without one (the caller keeps other
        work going while the simulator is stalled and decides when to give up)."""
        link = self.link
        deadline = time.monotonic() + (self.timeout_s if wait_s is None else wait_s)
        pending = self._pending
        while True:
            while pending:
                step = self._take(pending.popleft())
                if step is not None:
                    return step
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                if wait_s is not None:
                    return None
                raise SimulatorLinkError(
                    f"{self.name} sent no state ({self._state_type}) for {self.timeout_s} s"
                    f"{self._since()}; is `uautopilot sim` running?",
                    "timeout",
                )
            try:
                pending.extend(link.recv_frames(remaining))
            except LinkClosed as exc:
                raise SimulatorLinkError(
                    f"{self.name} closed the connection{self._since()}", "closed"
                ) from exc

    def silence_error(self, silent_s: float) -> SimulatorLinkError:
        """The error of a simulator that has sent no state for ``silent_s``."""
        return SimulatorLinkError(
            f"{self.name} sent no state ({self._state_type}) for {silent_s:.1f} s"
            f"{self._since()}; is `uautopilot sim` running?",
            "timeout",
        )

    def _since(self) -> str:
        if self._last_time is None:
            return " (no state received yet)"
        return f" (last state at sim time {self._last_time * 1e-6:.3f} s)"

    def _take(self, raw: bytes) -> SimulatorStep | None:
        msgid, t = _peek(raw)
        if t < 0:
            if msgid == mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT:  # values of the coming step
                named = self._named
                named.append(raw)
                if len(named) > _MAX_NAMED:
                    del named[0]
            return None  # not a step message
        last = self._last_time
        if last is not None and t <= last:
            self.ignored_duplicates += 1
            return None
        if msgid != self._state_id:
            self._step_frames[msgid] = (t, raw)  # decoded only if the step's reader asks
            return None
        try:
            state = None
            if msgid == mavlink.MAVLINK_MSG_ID_ODOMETRY:  # the common case: from the bytes
                state = decode_state_payload(_payload(raw, _ODOMETRY_SIZE))
            if state is None:
                msg = decode_frame(raw)
                if msgid == mavlink.MAVLINK_MSG_ID_ODOMETRY:
                    state = decode_state(msg)  # raises, naming the field
                else:
                    state = decode_state_from_hil_state(msg, self.home)
        except InvalidInputError as exc:
            raise SimulatorLinkError(
                f"{self.name} sent an unusable state at time_usec {t}: {exc}", "bad_state"
            ) from exc
        frames = {k: r for k, (tk, r) in self._step_frames.items() if tk == t}
        if msgid == mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
            frames[msgid] = raw
        self._step_frames = {}
        self._last_time = t
        named, self._named = tuple(self._named), []
        return SimulatorStep(time_usec=t, state=state, frames=frames, named=named)

    def send_actuators(self, u_v2, time_usec: int, armed: bool) -> None:
        """Send the quadrotor's HIL_ACTUATOR_CONTROLS (lockstep) answering the state stamped
        ``time_usec`` (``send`` of ``hil.quadrotor.encode_actuators``)."""
        self.send(encode_actuators(u_v2, time_usec, armed))

    def send(self, msg) -> None:
        """Send one message to the simulator (a vehicle codec's actuator message)."""
        try:
            self.link.send(msg)
        except LinkClosed as exc:
            raise SimulatorLinkError(
                f"{self.name} closed the connection{self._since()}", "closed"
            ) from exc
        except LinkError as exc:
            raise SimulatorLinkError(
                f"{self.name} stopped reading for {self.timeout_s} s{self._since()}; is it "
                "stalled?",
                "timeout",
            ) from exc
