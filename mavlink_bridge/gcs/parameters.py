"""The vehicle's parameter table and the MAVLink parameter protocol, sans-IO.

Parameters are data: a tuple of frozen ``ParamSpec`` (name of at most 16 characters, MAVLink
type, default, range, unit, description). ``default_specs(navigator, gains)`` builds the
table from the ``NavigatorParams`` and ``CascadeGains`` the runtime flies with, so the defaults
live once, in those dataclasses; ``to_navigator_params`` / ``to_cascade_gains``
(``uautopilot.vehicles.quadrotor.stack``, the stack's tunables by name) map the table's
values back onto them. The runtime rebuilds the navigator parameters and the controller when
``ParameterTable.version`` changes (``take_changes`` says which names), so a change takes
effect in flight.

Names follow PX4 where PX4 has the parameter (MIS_TAKEOFF_ALT, NAV_ACC_RAD, MPC_XY_CRUISE,
MPC_TILTMAX_AIR, RTL_RETURN_ALT, COM_OF_LOSS_T, COM_DL_LOSS_T, NAV_DLL_ACT, ...), in PX4's
units (degrees, deg/s, m, m/s, s); the controller's LQR weights, which PX4 does not have, are
UAP_*. Types: REAL32, and INT32 for the integer ones, as PX4 has them.

Protocol (MAVLink parameter protocol, PX4 flavour):
- PARAM_REQUEST_LIST: every parameter as PARAM_VALUE with param_count and its param_index,
  streamed by ``tick`` at most ``values_per_tick`` a call (the runtime sets the pace).
  A second request during a stream re-queues the whole list.
- PARAM_REQUEST_READ: by name (param_index -1) or by index; an unknown one gets no reply
  (MAVLink's rule; PX4 does the same).
- PARAM_SET: the type must be the parameter's (MAV_PARAM_TYPE_REAL32 or _INT32); INT32 values
  travel "bytewise", the int32 bits in the float's four bytes, as PX4 sends them and MAVSDK and
  MAVProxy read them from a MAV_AUTOPILOT_PX4 vehicle (AUTOPILOT_VERSION should announce
  MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE). A REAL32 value must be finite and in range,
  an INT32 value in range, and the table must stay consistent (e.g. MPC_XY_CRUISE <=
  MPC_XY_VEL_MAX, and LQR weights the controller can be designed with: ``consistent``). On
  success the reply is the PARAM_VALUE with the new value; on failure the PARAM_VALUE with the
  unchanged value (MAVLink's negative answer) and a STATUSTEXT saying why. An unknown name gets
  the STATUSTEXT only. PARAM_ERROR (MAVLink's work-in-progress message 345) is sent as well
  only if ``send_param_error`` is True: the dialect marks it "not for production".
PARAM_VALUE has no target fields: it goes to every ground station, as PX4 does.
"""

from __future__ import annotations

import functools
import math
import re
import struct
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.authority import AuthorityConfig
from mavlink_bridge.gcs.mission_protocol import addressed_to, sender_of, statustext
from mavlink_bridge.gcs.routing import Directed
from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.mission.geofence import GeofenceAction
from uautopilot.vehicles.quadrotor.battery import (
    THESIS_BATTERY,
    BatteryLevels,
    LowBatteryAction,
)
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.vehicles.quadrotor.navigator import NavigatorParams
from uautopilot.vehicles.quadrotor.stack import to_cascade_gains, to_navigator_params

PARAM_ID_LEN = 16
#: the smallest normal float32; non-zero values below it in magnitude are refused
FLOAT32_TINY = 1.1754943508222875e-38
_NAME_RE = re.compile(r"[A-Z][A-Z0-9_]{0,15}")


class ParamType(IntEnum):
    """MAV_PARAM_TYPE numbers of the types this table uses."""

    INT32 = 6
    REAL32 = 9


class DataLinkLossAction(IntEnum):
    """NAV_DLL_ACT: what to do when the ground-station link is lost (PX4's numbering)."""

    DISABLED = 0
    HOLD = 1
    RETURN = 2
    LAND = 3


def float32(value: float) -> float:
    """``value`` rounded to the nearest float32 (what a PARAM_VALUE carries)."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def encode_param_value(value: float | int, param_type: int) -> float:
    """The float to put in PARAM_VALUE / PARAM_SET.param_value (INT32: bytewise)."""
    if param_type == ParamType.INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    if param_type == ParamType.REAL32:
        return float(value)
    raise InvalidInputError(f"param_type {param_type}: only INT32 (6) and REAL32 (9) are used")


def decode_param_value(raw: float, param_type: int) -> float | int:
    """Inverse of ``encode_param_value``: the value a param_value field carries."""
    if param_type == ParamType.INT32:
        return struct.unpack("<i", struct.pack("<f", raw))[0]
    if param_type == ParamType.REAL32:
        return float(raw)
    raise InvalidInputError(f"param_type {param_type}: only INT32 (6) and REAL32 (9) are used")


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidInputError(f"{what} = {value!r} is not a number")
    if not math.isfinite(value):
        raise InvalidInputError(f"{what} = {value} must be finite")
    return value


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name (<= 16 characters, A-Z 0-9 _), type, default, [min, max], unit."""

    name: str
    type: ParamType
    default: float | int
    min: float | int
    max: float | int
    unit: str
    description: str

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.fullmatch(self.name):
            raise InvalidInputError(
                f"parameter name {self.name!r}: use 1-{PARAM_ID_LEN} characters A-Z, 0-9, _"
                " starting with a letter"
            )
        object.__setattr__(self, "type", ParamType(self.type))
        for field in ("default", "min", "max"):
            value = _number(getattr(self, field), f"{self.name}.{field}")
            if self.type == ParamType.INT32:
                if value != int(value):
                    raise InvalidInputError(f"{self.name}.{field} = {value} is not an integer")
                value = int(value)
            else:
                value = float(value)
            object.__setattr__(self, field, value)
        if not self.min <= self.default <= self.max:
            raise InvalidInputError(
                f"{self.name}: default {self.default} is outside [{self.min}, {self.max}]"
            )

    def check(self, value: float | int) -> str | None:
        """None if ``value`` is allowed, else why not (for the STATUSTEXT)."""
        if self.type == ParamType.REAL32:
            if not math.isfinite(value):
                return f"{self.name}: {value} is not a finite number"
            if value != 0.0 and abs(value) < FLOAT32_TINY:
                return (
                    f"{self.name}: {value:g} is a denormal float32 (below {FLOAT32_TINY:.4g} "
                    "in magnitude: a time or gain that small is a mistake); give 0 or a normal "
                    "number"
                )
            # compare as float32: a client that sends float32(max) is at the maximum
            low, high = float32(self.min), float32(self.max)
        else:
            low, high = self.min, self.max
        if not low <= value <= high:
            unit = f" {self.unit}" if self.unit else ""
            return f"{self.name}: {value:g} out of range [{self.min:g}, {self.max:g}]{unit}"
        return None


@dataclass(frozen=True)
class ParamValues:
    """A snapshot of the table's values: ``values["NAV_ACC_RAD"]``."""

    names: tuple[str, ...]
    values: tuple[float | int, ...]

    def __getitem__(self, name: str) -> float | int:
        try:
            return self.values[self.names.index(name)]
        except ValueError:
            raise KeyError(f"no parameter {name!r}") from None

    def replaced(self, name: str, value: float | int) -> ParamValues:
        index = self.names.index(name)
        return ParamValues(self.names, (*self.values[:index], value, *self.values[index + 1 :]))


def _spec(name, kind, default, low, high, unit, text) -> ParamSpec:
    return ParamSpec(name, kind, default, low, high, unit, text)


def default_specs(
    navigator: NavigatorParams | None = None,
    gains: CascadeGains | None = None,
    authority: AuthorityConfig | None = None,
) -> tuple[ParamSpec, ...]:
    """The table, with defaults taken from ``navigator``, ``gains`` and ``authority`` (their
    defaults if None).

    The order is the param_index order.
    """
    n = NavigatorParams() if navigator is None else navigator
    g = CascadeGains() if gains is None else gains
    a = AuthorityConfig() if authority is None else authority
    b, lv = THESIS_BATTERY, BatteryLevels()
    r, f = ParamType.REAL32, ParamType.INT32
    deg = math.degrees
    return (
        # mission and navigator (NavigatorParams)
        _spec("MIS_TAKEOFF_ALT", r, n.takeoff_alt_m, 0.5, 100.0, "m",
              "Takeoff altitude above home (NAV_TAKEOFF without one, PX4 takeoff)"),
        _spec("NAV_ACC_RAD", r, n.acceptance_radius_m, 0.05, 200.0, "m",
              "Horizontal acceptance radius of an item that gives none"),
        _spec("NAV_MC_ALT_RAD", r, n.alt_acceptance_m, 0.05, 10.0, "m", "Vertical acceptance"),
        _spec("MPC_XY_CRUISE", r, n.cruise_speed_m_s, 0.1, 20.0, "m/s", "Cruise speed on legs"),
        _spec("MPC_XY_VEL_MAX", r, n.max_speed_xy_m_s, 0.1, 20.0, "m/s",
              "Horizontal speed limit (DO_CHANGE_SPEED included)"),
        _spec("MPC_Z_VEL_MAX_UP", r, n.max_climb_speed_m_s, 0.1, 8.0, "m/s", "Climb speed limit"),
        _spec("MPC_Z_VEL_MAX_DN", r, n.max_descent_speed_m_s, 0.1, 4.0, "m/s",
              "Descent speed limit"),
        _spec("MPC_ACC_HOR", r, n.accel_xy_m_s2, 0.5, 15.0, "m/s^2",
              "Horizontal acceleration of the mission setpoint"),
        _spec("MPC_JERK_AUTO", r, n.jerk_m_s3, 1.0, 80.0, "m/s^3",
              "Jerk limit of the mission setpoint"),
        _spec("MPC_LAND_SPEED", r, n.land_speed_m_s, 0.1, 3.0, "m/s", "Final descent speed"),
        _spec("MPC_LAND_ALT1", r, n.land_alt1_m, 0.1, 122.0, "m",
              "Height above home where the landing slow-down starts"),
        _spec("MPC_LAND_ALT2", r, n.land_alt2_m, 0.1, 122.0, "m",
              "Height above home below which the landing speed is MPC_LAND_SPEED"),
        _spec("MPC_YAWRAUTO_MAX", r, deg(n.yaw_rate_max_rad_s), 1.0, 360.0, "deg/s",
              "Yaw rate limit of the setpoint"),
        _spec("RTL_RETURN_ALT", r, n.rtl_alt_m, 0.5, 150.0, "m", "Return altitude above home"),
        # controller (CascadeGains): LQR weights of the U-state-space cascade and its limits
        _spec("MPC_TILTMAX_AIR", r, deg(g.tilt_max_rad), 1.0, 85.0, "deg", "Tilt limit"),
        _spec("UAP_Q_XY_INT", r, g.q_xy[0], 1e-3, 1e8, "", "xy LQR weight: position integral"),
        _spec("UAP_Q_XY_POS", r, g.q_xy[1], 1e-3, 1e8, "", "xy LQR weight: position"),
        _spec("UAP_Q_XY_VEL", r, g.q_xy[2], 0.0, 1e8, "", "xy LQR weight: velocity"),
        _spec("UAP_R_XY", r, g.r_xy, 1e-4, 1e4, "", "xy LQR weight: acceleration"),
        _spec("UAP_Q_Z_INT", r, g.q_z[0], 1e-3, 1e8, "", "z LQR weight: position integral"),
        _spec("UAP_Q_Z_POS", r, g.q_z[1], 1e-3, 1e8, "", "z LQR weight: position"),
        _spec("UAP_Q_Z_VEL", r, g.q_z[2], 0.0, 1e8, "", "z LQR weight: velocity"),
        _spec("UAP_R_Z", r, g.r_z, 1e-4, 1e4, "", "z LQR weight: acceleration"),
        _spec("UAP_Q_ATT", r, g.q_att[0], 1e-3, 1e8, "", "Roll/pitch LQR weight: angle"),
        _spec("UAP_Q_ATT_RATE", r, g.q_att[1], 0.0, 1e8, "", "Roll/pitch LQR weight: rate"),
        _spec("UAP_R_ATT", r, g.r_att, 1e-4, 1e4, "", "Roll/pitch LQR weight: ang. accel."),
        _spec("UAP_Q_YAW", r, g.q_yaw[0], 1e-3, 1e8, "", "Yaw LQR weight: angle"),
        _spec("UAP_Q_YAW_RATE", r, g.q_yaw[1], 0.0, 1e8, "", "Yaw LQR weight: rate"),
        _spec("UAP_R_YAW", r, g.r_yaw, 1e-4, 1e4, "", "Yaw LQR weight: angular acceleration"),
        _spec("UAP_MIN_UP_ACC", r, g.min_up_accel_m_s2, 0.1, 9.0, "m/s^2",
              "Upward thrust acceleration kept while tilting"),
        _spec("UAP_INT_LIM", r, g.integral_limit_m_s, 0.0, 20.0, "m s",
              "Limit of each position-error integral"),
        _spec("UAP_INT_BAND", r, g.integral_error_band_m, 0.0, 10.0, "m",
              "Position error integrated at most (anti-windup)"),
        _spec("UAP_INT_VBAND", r, g.integral_velocity_band_m_s, 0.0, 20.0, "m/s",
              "No integration while the velocity error exceeds this (anti-windup)"),
        _spec("UAP_DIST_FC", r, g.disturbance_cutoff_hz or 0.0, 0.0, 50.0, "Hz",
              "Disturbance estimate (measured - modelled accel.) low-pass; 0: off"),
        _spec("UAP_DIST_LIM", r, g.disturbance_limit_m_s2, 0.0, 30.0, "m/s^2",
              "Limit of each axis of the disturbance estimate"),
        # link-loss failsafes (read by the runtime: offboard.py / failsafe.py)
        _spec("COM_OF_LOSS_T", r, 1.0, 0.0, 60.0, "s",
              "Offboard setpoint loss timeout: no setpoint for this long leaves OFFBOARD"),
        _spec("COM_DL_LOSS_T", f, 10, 1, 300, "s",
              "Ground-station link loss timeout (after heartbeats were seen)"),
        _spec("NAV_DLL_ACT", f, DataLinkLossAction.RETURN, 0, 3, "",
              "Link-loss action: 0 disabled, 1 hold, 2 return, 3 land (PX4 numbering)"),
        # battery (read by the runtime: uautopilot.vehicles.quadrotor.battery; PX4's names)
        _spec("BAT1_CAPACITY", r, 1000.0 * b.capacity_ah, 100.0, 100000.0, "mAh",
              "Battery capacity"),
        _spec("BAT_LOW_THR", r, lv.low, 0.12, 0.5, "", "Low battery: warning (fraction left)"),
        _spec("BAT_CRIT_THR", r, lv.critical, 0.05, 0.25, "", "Critical battery: action"),
        _spec("BAT_EMERGEN_THR", r, lv.emergency, 0.03, 0.2, "", "Emergency battery: land"),
        _spec("COM_LOW_BAT_ACT", f, int(lv.action), 0, 3, "",
              "Low-battery action: 0 warn, 2 land at critical, 3 return at critical and land "
              "at emergency (PX4 numbering; PX4's default is 0)"),
        # envelope (read by the commander)
        _spec("GF_MAX_VER_DIST", r, 120.0, 0.0, 10000.0, "m",
              "Highest takeoff and mission altitude above home; 0: no limit (PX4's default)"),
        _spec("GF_MAX_HOR_DIST", r, 0.0, 0.0, 100000.0, "m",
              "Farthest mission item from home; 0: no limit (PX4's default)"),
        _spec("MIS_DIST_1WP", r, 900.0, 0.0, 100000.0, "m",
              "Farthest first waypoint from home (PX4's 900 m); 0: no limit"),
        # geofence (read by the runtime: uautopilot.mission.geofence; PX4's names and defaults)
        _spec("GF_ACTION", f, int(GeofenceAction.HOLD), 0, 5, "",
              "Geofence breach action: 0 none, 1 warn, 2 hold, 3 return, 5 land (4, "
              "terminate, refused)"),
        _spec("GF_PREDICT", f, 1, 0, 1, "",
              "Act on the predicted breach: where the vehicle would stop braking"),
        # who may command (read by the endpoint: authority.py, signing.py)
        _spec("MAV_GCS_SYSID", f, a.gcs_sysids[0], 1, 255, "",
              "Lowest ground-station system id obeyed (MAVSDK 245)"),
        _spec("MAV_GCS_SYSID_HI", f, a.gcs_sysids[1], 1, 255, "",
              "Highest ground-station system id obeyed (QGC, MAVProxy 255)"),
        _spec("MAV_SIGN_MODE", f, int(a.sign_mode), 0, 2, "",
              "MAVLink 2 signing with a key: 0 off, 1 sign + accept unsigned, 2 require"),
    )  # fmt: skip


@functools.lru_cache(maxsize=16)
def _design_failure(gains: CascadeGains) -> str | None:
    try:
        QuadrotorCascade(gains=gains)
    except DesignError as exc:
        return f"the controller cannot be designed with these weights ({exc})"
    return None


def consistent(values: ParamValues) -> None:
    """The default table check: the values build NavigatorParams and CascadeGains (their
    cross-parameter rules, e.g. cruise <= max speed) and the cascade's LQR designs exist
    (built with THESIS_QUADROTOR and the default dt; about 20 ms, cached)."""
    to_navigator_params(values, NavigatorParams())
    why = _design_failure(to_cascade_gains(values, CascadeGains()))
    if why is not None:
        raise InvalidInputError(why)
    names = values.names
    if "BAT_LOW_THR" in names:
        battery_levels(values)  # the thresholds in order
    if "GF_ACTION" in names:
        geofence_action(values)
    if "MAV_GCS_SYSID" in names and "MAV_GCS_SYSID_HI" in names:
        lo, hi = values["MAV_GCS_SYSID"], values["MAV_GCS_SYSID_HI"]
        if lo > hi:
            raise InvalidInputError(
                f"MAV_GCS_SYSID {lo} > MAV_GCS_SYSID_HI {hi}: the obeyed ground-station ids "
                "are the range [MAV_GCS_SYSID, MAV_GCS_SYSID_HI]"
            )


def battery_levels(values: ParamValues) -> BatteryLevels:
    """The low-battery levels and action of the table (InvalidInputError if out of order)."""
    action = int(values["COM_LOW_BAT_ACT"])
    if action not in {int(a) for a in LowBatteryAction}:
        raise InvalidInputError(
            f"COM_LOW_BAT_ACT {action}: give 0 (warn), 2 (land) or 3 (return, then land)"
        )
    return BatteryLevels(
        low=float(values["BAT_LOW_THR"]),
        critical=float(values["BAT_CRIT_THR"]),
        emergency=float(values["BAT_EMERGEN_THR"]),
        action=LowBatteryAction(int(values["COM_LOW_BAT_ACT"])),
    )


def geofence_action(values: ParamValues) -> GeofenceAction:
    """GF_ACTION of the table (InvalidInputError for 4, flight termination, not offered)."""
    action = int(values["GF_ACTION"])
    if action not in {int(a) for a in GeofenceAction}:
        raise InvalidInputError(
            f"GF_ACTION {action}: give 0 (none), 1 (warn), 2 (hold), 3 (return) or 5 (land); "
            "flight termination (4) is not offered"
        )
    return GeofenceAction(action)


def _param_id(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


class ParameterTable:
    """Typed parameter values and the MAVLink parameter protocol (see the module docstring).

    specs: the table (``default_specs()`` if None); names must be unique.
    check: called with the would-be values before a change is taken; raises InvalidInputError
        to refuse it (default ``consistent``). Give another for a table without those
        parameters.
    values_per_tick: PARAM_VALUEs ``tick`` streams at most per call for a PARAM_REQUEST_LIST.
    """

    HANDLES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})

    def __init__(
        self,
        specs: tuple[ParamSpec, ...] | None = None,
        *,
        system_id: int = 1,
        component_id: int = 1,
        check: Callable[[ParamValues], None] | None = None,
        values_per_tick: int = 10,
        send_param_error: bool = False,
    ):
        specs = default_specs() if specs is None else tuple(specs)
        if not specs or not all(isinstance(s, ParamSpec) for s in specs):
            raise InvalidInputError("specs must be a non-empty sequence of ParamSpec")
        names = tuple(s.name for s in specs)
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise InvalidInputError(f"parameter names must be unique; repeated: {twice}")
        if not (isinstance(values_per_tick, int) and values_per_tick >= 1):
            raise InvalidInputError(f"values_per_tick = {values_per_tick!r}: give an int >= 1")
        self.specs = specs
        self.system_id = system_id
        self.component_id = component_id
        self.values_per_tick = values_per_tick
        self.send_param_error = bool(send_param_error)
        self._check = consistent if check is None else check
        self._values = ParamValues(names, tuple(s.default for s in specs))
        self._check(self._values)
        self._version = 0
        self._changed: set[str] = set()
        # (index, asker) still to send for PARAM_REQUEST_LISTs: each list goes to the
        # ground station that asked for it (PX4 streams it on the asking link only)
        self._stream: list[tuple[int, tuple[int, int]]] = []

    # -- what the runtime reads -----------------------------------------------------------

    @property
    def values(self) -> ParamValues:
        return self._values

    @property
    def version(self) -> int:
        """Increments on every change of a value."""
        return self._version

    def take_changes(self) -> frozenset[str]:
        """Names changed since the last call."""
        changed, self._changed = frozenset(self._changed), set()
        return changed

    def value(self, name: str) -> float | int:
        return self._values[name]

    def index(self, name: str) -> int:
        try:
            return self._values.names.index(name)
        except ValueError:
            raise KeyError(f"no parameter {name!r}") from None

    def set(self, name: str, value: float | int) -> list:
        """Set a value locally (start-up configuration); returns the PARAM_VALUE to announce.

        Raises InvalidInputError (unknown name, wrong type, out of range, inconsistent).
        """
        try:
            spec = self.specs[self.index(name)]
        except KeyError as exc:
            raise InvalidInputError(f"no parameter {name!r}") from exc
        if spec.type == ParamType.INT32:
            if isinstance(value, bool) or not isinstance(value, int):
                raise InvalidInputError(f"{name} is an integer parameter, got {value!r}")
        else:
            value = float(_number(value, name))
        why = self._refusal(spec, value)
        if why is not None:
            raise InvalidInputError(why)
        self._store(name, value)
        return [self.param_value_msg(self.index(name))]

    def param_value_msg(self, index: int):
        """PARAM_VALUE of parameter ``index`` (with param_count and param_index)."""
        spec = self.specs[index]
        return mavlink.MAVLink_param_value_message(
            spec.name.encode("ascii"),
            encode_param_value(self._values.values[index], spec.type),
            int(spec.type),
            len(self.specs),
            index,
        )

    # -- protocol ---------------------------------------------------------------------------

    def handle(self, msg, peer, now_wall: float) -> list:
        """Messages to send in answer to ``msg`` (one of HANDLES); ``peer`` is not used."""
        del peer, now_wall
        kind = msg.get_type()
        if kind not in self.HANDLES or not addressed_to(msg, self.system_id, self.component_id):
            return []
        if kind == "PARAM_REQUEST_LIST":
            asker = (msg.get_srcSystem(), msg.get_srcComponent())
            queued = {i for i, to in self._stream if to == asker}
            self._stream += [(i, asker) for i in range(len(self.specs)) if i not in queued]
            return []
        if kind == "PARAM_REQUEST_READ":
            return self._on_read(msg)
        return self._on_set(msg)

    def tick(self, now_sim: float, now_wall: float, budget: int | None = None) -> list:
        """Stream up to ``budget`` (default values_per_tick) PARAM_VALUEs of list requests,
        each :class:`Directed` to the ground station that asked."""
        del now_sim, now_wall
        if not self._stream:
            return []  # the common case, every control step: nothing being listed
        n = self.values_per_tick if budget is None else max(int(budget), 0)
        batch, self._stream = self._stream[:n], self._stream[n:]
        return [Directed(self.param_value_msg(i), to) for i, to in batch]

    @property
    def streaming(self) -> bool:
        """True while a PARAM_REQUEST_LIST is still being answered."""
        return bool(self._stream)

    # -- handlers -------------------------------------------------------------------------

    def _on_read(self, msg) -> list:
        index = int(msg.param_index)
        if index == -1:
            name = _param_id(msg.param_id)
            if name in self._values.names:
                return [self.param_value_msg(self._values.names.index(name))]
            return self._error(msg, name, -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
        if 0 <= index < len(self.specs):
            return [self.param_value_msg(index)]
        return self._error(msg, "", index, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)

    def _on_set(self, msg) -> list:
        name = _param_id(msg.param_id)
        if name not in self._values.names:
            return [
                *statustext(mavlink.MAV_SEVERITY_WARNING, f"PARAM_SET: no parameter {name!r}"),
                *self._error(msg, name, -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST),
            ]
        index = self._values.names.index(name)
        spec = self.specs[index]
        if msg.param_type != spec.type:
            why = (
                f"{name} is {spec.type.name}, the set was type {msg.param_type}; "
                f"send MAV_PARAM_TYPE_{spec.type.name} ({int(spec.type)})"
            )
        else:
            why = self._refusal(spec, decode_param_value(msg.param_value, spec.type))
        if why is not None:
            return [
                self.param_value_msg(index),
                *statustext(mavlink.MAV_SEVERITY_WARNING, f"{why}; unchanged"),
                *self._error(msg, name, index, mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
            ]
        self._store(name, decode_param_value(msg.param_value, spec.type))
        return [self.param_value_msg(index)]

    def _refusal(self, spec: ParamSpec, value: float | int) -> str | None:
        why = spec.check(value)
        if why is not None:
            return why
        try:
            self._check(self._values.replaced(spec.name, value))
        except InvalidInputError as exc:
            return f"{spec.name} = {value:g} refused: {exc}"
        return None

    def _store(self, name: str, value: float | int) -> None:
        if self._values[name] == value:
            return
        self._values = self._values.replaced(name, value)
        self._version += 1
        self._changed.add(name)

    def _error(self, msg, name: str, index: int, error: int) -> list:
        if not self.send_param_error:
            return []
        sender = sender_of(msg)
        return [
            mavlink.MAVLink_param_error_message(
                sender[0], sender[1], name.encode("ascii", "replace")[:PARAM_ID_LEN], index, error
            )
        ]
