"""What a message changed: the records the state hands to the sink, and the ``Journal`` that
collects them in order at the vehicle's time (no rerun here).

Every record carries the vehicle time it is at (``t_us``, microseconds since the vehicle's
boot) except ``Body``, which is static. Event levels are rerun's TextLogLevel names as plain
strings. ``Lack`` names something the stream did not carry and the message that would give it;
the sink knows which entity paths stay empty for each (``sink.LACKING``).
"""

from __future__ import annotations

from typing import NamedTuple

Vec3 = tuple[float, float, float]

CRITICAL, ERROR, WARN, INFO, DEBUG = "CRITICAL", "ERROR", "WARN", "INFO", "DEBUG"

_UNIX_TIME_US = 10**15  # a time_usec above this is a UNIX time (> 31 years), not a boot time
_U32 = 1 << 32


class Event(NamedTuple):
    """A line of the event log; ``level`` a TextLogLevel name."""

    t_us: int
    text: str
    level: str


class Body(NamedTuple):
    """The vehicle's type became known or changed: a fixed wing's outline, a multirotor's
    ``arms`` arms, or no model (not fixed wing, 0 arms: its axes only)."""

    fixed_wing: bool
    arms: int


class Pose(NamedTuple):
    """Where the vehicle is and how it is turned (NED position, body -> NED quaternion)."""

    t_us: int
    position: Vec3
    xyzw: tuple[float, float, float, float]


class Position(NamedTuple):
    """A position sample, NED m, with the one before it (None for the first)."""

    t_us: int
    ned: Vec3
    previous: Vec3 | None


class Attitude(NamedTuple):
    """ZYX Euler angles (roll, pitch, yaw) rad and body rates (p, q, r) rad/s."""

    t_us: int
    angles: Vec3
    rates: Vec3


class AttitudeTarget(NamedTuple):
    """ATTITUDE_TARGET: desired angles rad (None: not given), desired rates rad/s (each None
    when not given)."""

    t_us: int
    angles: Vec3 | None
    rates: tuple[float | None, float | None, float | None]


class Setpoint(NamedTuple):
    """POSITION_TARGET_LOCAL_NED's position, NED m."""

    t_us: int
    ned: Vec3


class Motors(NamedTuple):
    """Motor commands 1..4, V^2; ``saturated``: armed with a motor at a limit."""

    t_us: int
    values: list[float]
    saturated: bool


class Hud(NamedTuple):
    """VFR_HUD: m/s, m/s, m AMSL, m/s, percent."""

    t_us: int
    airspeed: float
    groundspeed: float
    altitude_amsl: float
    climb: float
    throttle_pct: float


class NamedValue(NamedTuple):
    """A NAMED_VALUE_FLOAT; ``alpha``: it is the angle of attack (degrees)."""

    t_us: int
    name: str
    value: float
    alpha: bool


class Home(NamedTuple):
    """Home in the local NED frame."""

    t_us: int
    local: Vec3


class MissionDrawing(NamedTuple):
    """The mission in local NED: waypoints with their labels ("seq COMMAND"), and the legs."""

    t_us: int
    points: list[Vec3]
    labels: list[str]
    legs: list[Vec3]


class FenceDrawing(NamedTuple):
    """The geofence in local NED: closed polylines of its inclusion and exclusion shapes
    (circles as polygons), and the rally points."""

    t_us: int
    inclusion: list[list[Vec3]]
    exclusion: list[list[Vec3]]
    rally: list[Vec3]


class CurrentItem(NamedTuple):
    """Where MISSION_CURRENT's item is, local NED."""

    t_us: int
    point: Vec3


class Photos(NamedTuple):
    """Every photo so far, local NED, with its label ("photo k"): CAMERA_IMAGE_CAPTURED's
    geotag, or CAMERA_TRIGGER's at the vehicle's position then."""

    t_us: int
    points: list[Vec3]
    labels: list[str]


Change = (
    Event
    | Body
    | Pose
    | Position
    | Attitude
    | AttitudeTarget
    | Setpoint
    | Motors
    | Hud
    | NamedValue
    | Home
    | MissionDrawing
    | FenceDrawing
    | CurrentItem
    | Photos
)


class Lack(NamedTuple):
    """Something the dashboard shows but the stream did not carry, and what would give it."""

    what: str
    needs: str


NO_HEARTBEAT = Lack("vehicle type, mode and arming", "HEARTBEAT")
NO_POSITION = Lack("vehicle position", "LOCAL_POSITION_NED or GLOBAL_POSITION_INT")
NO_ATTITUDE = Lack("attitude and body rates", "ATTITUDE or ATTITUDE_QUATERNION")
NO_HOME = Lack("home", "HOME_POSITION")
NO_MISSION = Lack("mission", "MISSION_ITEM_INT (an upload or download seen)")
NO_PROGRESS = Lack("mission progress", "MISSION_CURRENT")
NO_SETPOINT = Lack("setpoint", "POSITION_TARGET_LOCAL_NED")
NO_TARGET = Lack("desired attitude and rates", "ATTITUDE_TARGET")
NO_MOTORS = Lack("motor commands", "ACTUATOR_OUTPUT_STATUS or SERVO_OUTPUT_RAW")
NO_HUD = Lack("airspeed, altitude, throttle", "VFR_HUD")
NO_ALPHA = Lack("angle of attack", 'NAMED_VALUE_FLOAT "alpha" (degrees)')


class Journal:
    """The changes made since the last ``take()``, in order, at the vehicle's clock (the latest
    message time, ``now()``: 0 before the first); the events and warnings so far.

    A message's time: ``at_ms(time_boot_ms)``, ``at_usec(time_usec)`` (0 or a UNIX time is no
    boot time: "no time field"), ``at_usec32`` (a 32-bit time_usec, unwrapped near the latest
    time), ``at(None)`` for a message without a time field. A time more than 1 s before the
    latest is an event (the vehicle rebooted?).
    """

    __slots__ = ("events", "first_us", "max_us", "out", "t_us", "warned", "warnings")

    def __init__(self):
        self.out: list[Change] = []
        self.t_us: int | None = None
        self.first_us: int | None = None
        self.max_us: int | None = None
        self.events = 0
        self.warnings: list[str] = []
        self.warned: set[str] = set()

    def take(self) -> list[Change]:
        out, self.out = self.out, []
        return out

    def now(self) -> int:
        return self.t_us if self.t_us is not None else 0

    def at(self, t_us: int | None) -> int:
        """Set the vehicle time from a message's time (None: no time field) and return it."""
        if t_us is not None:
            if self.t_us is not None and t_us < self.t_us - 1_000_000:
                self.event(
                    f"vehicle time went back from {self.t_us / 1e6:.3f} s to {t_us / 1e6:.3f} s "
                    "(vehicle rebooted?)",
                    WARN,
                )
            self.t_us = t_us
            if self.first_us is None:
                self.first_us = t_us
            if self.max_us is None or t_us > self.max_us:
                self.max_us = t_us
        return self.t_us if self.t_us is not None else 0

    def at_ms(self, time_boot_ms: int) -> int:
        return self.at(int(time_boot_ms) * 1000)

    def at_usec(self, time_usec: int) -> int:
        t = int(time_usec)
        return self.at(t if 0 < t < _UNIX_TIME_US else None)

    def at_usec32(self, time_usec: int) -> int:
        """A uint32 time_usec (SERVO_OUTPUT_RAW): unwrapped near the latest vehicle time."""
        t = int(time_usec)
        if t == 0:
            return self.at(None)
        ref = self.now()
        t += ((ref - t + _U32 // 2) // _U32) * _U32
        return self.at(t)

    def event(self, text: str, level: str = INFO) -> None:
        self.out.append(Event(self.now(), text, level))
        self.events += 1

    def warn(self, text: str, level: str = WARN, once_key: str | None = None) -> None:
        """An event of the dashboard's own, also listed in ``warnings`` (once per key)."""
        if once_key is not None:
            if once_key in self.warned:
                return
            self.warned.add(once_key)
        self.warnings.append(text)
        self.event(text, level)
