"""Offboard setpoints from a ground station: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT.

Sans-IO. ``OffboardReceiver.handle`` parses and validates each setpoint message (wall time
``now_wall`` stamps it); ``streaming(now_wall)`` says whether setpoints are arriving (the last
accepted one is at most ``loss_timeout_s`` old: PX4's COM_OF_LOSS_T, default 1 s), which is what
the commander needs to accept OFFBOARD and to leave it (HOLD) when they stop. While the vehicle
flies OFFBOARD the runtime calls ``setpoint(position_ned, yaw_rad, dt)`` once per control step
(simulation dt) and gives the result to the controller.

type_mask (POSITION_TARGET_TYPEMASK; a set bit means "ignore this field"):
    bit 0..2 x y z, 3..5 vx vy vz, 6..8 afx afy afz, 9 FORCE_SET, 10 yaw, 11 yaw_rate.
    2552 = position + yaw, 2503 = velocity + yaw (MAVSDK), 2496 position + velocity + yaw,
    1479 = velocity + yaw rate (MAVSDK's set_velocity_body, frame BODY_NED).
Each axis is independent. Refused (STATUSTEXT, not applied, does not count as streaming):
acceleration-only setpoints, force setpoints (FORCE_SET with acceleration), nothing to fly,
the PX4-specific bits 12..15 (takeoff/land/loiter/idle setpoint types), NaN or Inf in a used
field, unsupported frames, latitude/longitude out of range, positions further than
``MAX_DISTANCE_M`` from home, and a target outside the geofence (``fence``, the runtime's
``LocalFence``: a target with north and east outside its shapes or GF_MAX_HOR_DIST, or with a
down above GF_MAX_VER_DIST; the vehicle keeps flying the last accepted target, and holds when
none comes for COM_OF_LOSS_T). Each refusal's STATUSTEXT is sent at most every 2 s.

Frames:
    SET_POSITION_TARGET_LOCAL_NED: MAV_FRAME_LOCAL_NED (1), the NED frame with its origin at
    home; MAV_FRAME_BODY_NED (8) for velocity / acceleration only, forward-right-down rotated
    by the vehicle's current yaw (as PX4). Offset frames (7, 9) and others are refused.
    SET_POSITION_TARGET_GLOBAL_INT: MAV_FRAME_GLOBAL_INT (5, alt AMSL) and
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6, alt above home), and their non-INT twins 0 and 3
    (the position is an integer in this message anyway); converted to NED with the home
    position through pymap3d (``uautopilot.geodesy.geodetic_to_ned``); velocities are NED.
    Latitude and longitude are used or ignored together.

How a setpoint becomes a ``PositionSetpointNed`` each step (the controller tracks a position
with velocity and acceleration feed-forward):
    - an axis with a position: that position; its velocity (if given) is feed-forward.
    - an axis with a velocity only: the position reference is integrated, p_ref += v dt, from
      the vehicle's position at the moment the axis switched to velocity control, and kept
      within ``leash_m`` of the vehicle's position (so a vehicle that lags, or is blocked by the
      ground, does not wind up a far-away reference); v is feed-forward. The outer loop then
      tracks the velocity.
    - an axis with neither: hold the position the vehicle had when the axis lost its command.
    - yaw: the yaw if given (yaw_rate is then ignored); else a yaw rate integrates the yaw
      reference from the current yaw (kept within ``yaw_leash_rad``); else None (hold).
    - acceleration (with a position or velocity): feed-forward.

Limits (``limits``, the runtime's MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP / _DN and MPC_ACC_HOR; None:
none, the references as above): a position target is not handed to the controller as a step
(a target 2 km away was flown at 16 m/s with MPC_XY_VEL_MAX 12) but approached by a reference
that moves towards it at most at the speed limits (horizontal: the norm; vertical: up or down)
and changes its velocity at most at MPC_ACC_HOR, braking to stop on the target (speed
<= sqrt(2 a d) at distance d); its velocity is the feed-forward. Commanded velocities are
clipped to the same speed limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.telemetry import statustext
from uautopilot.errors import InvalidInputError
from uautopilot.frames import wrap_angle
from uautopilot.geodesy import geodetic_to_ned
from uautopilot.mission.geofence import LocalFence
from uautopilot.mission.model import HomePosition
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

COM_OF_LOSS_T_S = 1.0  # PX4's default offboard loss timeout


@dataclass(frozen=True)
class OffboardLimits:
    """Speed and acceleration limits of the offboard reference (m/s, m/s^2)."""

    xy_speed_m_s: float
    up_speed_m_s: float
    down_speed_m_s: float
    accel_m_s2: float


MAX_DISTANCE_M = 50_000.0  # horizontal distance of a target from home
MAX_HEIGHT_M = 10_000.0  # |down| of a target

_X, _Y, _Z, _VX, _VY, _VZ, _AX, _AY, _AZ = (1 << i for i in range(9))
_FORCE = mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET  # 512
_YAW = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE  # 1024
_YAW_RATE = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE  # 2048
_KNOWN_BITS = 0x0FFF

LOCAL_FRAMES = frozenset({mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED})
GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    }
)
_RELATIVE_ALT_FRAMES = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)

Axes = tuple[float | None, float | None, float | None]


@dataclass(frozen=True)
class OffboardTarget:
    """One accepted setpoint, per axis; None = not commanded.

    position_ned: m, NED with its origin at home (global setpoints are converted).
    velocity, acceleration: m/s, m/s^2, in the NED frame, or in the vehicle's heading frame
    (forward, right, down) when ``body`` is true (BODY_NED: rotated by the current yaw).
    yaw_rad, yaw_rate_rad_s: heading (0 north, clockwise positive) and its rate.
    received_wall: wall time it arrived, s.
    """

    position_ned: Axes
    velocity: Axes
    acceleration: Axes
    yaw_rad: float | None
    yaw_rate_rad_s: float | None
    body: bool
    received_wall: float


class SetpointRejected(InvalidInputError):
    """A setpoint message that is not applied (the message says why)."""


def _axes(values, mask: int, bits: tuple[int, int, int]) -> Axes:
    return tuple(None if mask & bit else float(v) for v, bit in zip(values, bits, strict=True))


def _check_finite(name_values) -> None:
    for name, value in name_values:
        if value is not None and not math.isfinite(value):
            raise SetpointRejected(f"offboard setpoint: {name} is {value}; give a finite number")


class OffboardReceiver:
    """Offboard setpoint parsing, the stream watchdog and the per-step reference.

    system_id, component_id: ours (setpoints addressed elsewhere are ignored; 0 = broadcast).
    loss_timeout_s: COM_OF_LOSS_T (wall time). home: needed for global setpoints
    (``set_home``). leash_m, yaw_leash_rad: see the module docstring.
    """

    HANDLES = frozenset({"SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"})
    _TEXT_REPEAT_S = 2.0  # the same refusal text at most once per this wall time

    def __init__(
        self,
        *,
        system_id: int = 1,
        component_id: int = 1,
        loss_timeout_s: float = COM_OF_LOSS_T_S,
        home: HomePosition | None = None,
        leash_m: float = 2.0,
        yaw_leash_rad: float = 0.5,
    ):
        self.system_id = int(system_id)
        self.component_id = int(component_id)
        self.loss_timeout_s = loss_timeout_s
        self.home = home
        for name, value in (("leash_m", leash_m), ("yaw_leash_rad", yaw_leash_rad)):
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(f"OffboardReceiver {name} = {value}; give a value > 0")
        self.leash_m = float(leash_m)
        self.yaw_leash_rad = float(yaw_leash_rad)
        self._target: OffboardTarget | None = None
        #: OffboardLimits (None: targets handed to the controller as they come)
        self.limits: OffboardLimits | None = None
        #: the geofence targets must lie in (None: none)
        self.fence: LocalFence | None = None
        self.accepted = 0
        self.rejected = 0
        self._last_text: dict[str, float] = {}
        self.begin()

    # --- configuration -------------------------------------------------------------------------

    @property
    def loss_timeout_s(self) -> float:
        return self._loss_timeout_s

    @loss_timeout_s.setter
    def loss_timeout_s(self, value: float) -> None:
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise InvalidInputError(
                f"offboard loss timeout (COM_OF_LOSS_T) = {value!r}; give seconds > 0"
            )
        self._loss_timeout_s = float(value)

    def set_home(self, home: HomePosition | None) -> None:
        self.home = home

    # --- the stream ------------------------------------------------------------------------------

    @property
    def target(self) -> OffboardTarget | None:
        """The last accepted setpoint (whatever its age)."""
        return self._target

    def streaming(self, now_wall: float) -> bool:
        """A setpoint was accepted within the last ``loss_timeout_s`` seconds (wall)."""
        t = self._target
        return t is not None and 0.0 <= now_wall - t.received_wall <= self._loss_timeout_s

    def handle(self, msg, peer, now_wall: float) -> list:
        """Parse one setpoint message: [] if applied (or not addressed to us), else STATUSTEXT."""
        if msg.target_system not in (0, self.system_id) or msg.target_component not in (
            0,
            self.component_id,
        ):
            return []
        try:
            if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                target = self._parse_local(msg, now_wall)
            elif msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
                target = self._parse_global(msg, now_wall)
            else:
                return []
        except SetpointRejected as exc:
            self.rejected += 1
            return self._text(str(exc), now_wall)
        self._target = target
        self.accepted += 1
        return []

    def tick(self, now_sim: float | None, now_wall: float) -> list:
        """Nothing periodic: the commander polls ``streaming`` to leave OFFBOARD."""
        return []

    def _text(self, text: str, now_wall: float) -> list:
        last = self._last_text.get(text)
        if last is not None and 0.0 <= now_wall - last < self._TEXT_REPEAT_S:
            return []
        if len(self._last_text) > 32:
            self._last_text.clear()
        self._last_text[text] = now_wall
        return statustext(mavlink.MAV_SEVERITY_WARNING, text)

    # --- parsing ------------------------------------------------------------------------------

    @staticmethod
    def _check_mask(mask: int) -> None:
        if mask & ~_KNOWN_BITS:
            raise SetpointRejected(
                f"offboard setpoint: type_mask {mask} uses bits 12..15 (PX4 takeoff/land/"
                "loiter/idle setpoints), not supported; send a position or velocity"
            )
        pos_used = (mask & (_X | _Y | _Z)) != (_X | _Y | _Z)
        vel_used = (mask & (_VX | _VY | _VZ)) != (_VX | _VY | _VZ)
        acc_used = (mask & (_AX | _AY | _AZ)) != (_AX | _AY | _AZ)
        yaw_used = not (mask & _YAW) or not (mask & _YAW_RATE)
        if acc_used and mask & _FORCE:
            raise SetpointRejected(
                f"offboard setpoint: type_mask {mask} asks for force setpoints (bit 9), "
                "not supported"
            )
        if not (pos_used or vel_used):
            what = "acceleration-only" if acc_used else ("yaw-only" if yaw_used else "empty")
            raise SetpointRejected(
                f"offboard setpoint: type_mask {mask} is {what}; give a position or a velocity "
                "(e.g. 2552 position + yaw, 2503 velocity + yaw)"
            )

    def _common(self, msg, mask: int, body: bool, position: Axes, now_wall: float):
        velocity = _axes((msg.vx, msg.vy, msg.vz), mask, (_VX, _VY, _VZ))
        acceleration = _axes((msg.afx, msg.afy, msg.afz), mask, (_AX, _AY, _AZ))
        yaw = None if mask & _YAW else float(msg.yaw)
        yaw_rate = None if mask & _YAW_RATE else float(msg.yaw_rate)
        _check_finite(
            list(zip(("vx", "vy", "vz"), velocity, strict=True))
            + list(zip(("afx", "afy", "afz"), acceleration, strict=True))
            + [("yaw", yaw), ("yaw_rate", yaw_rate)]
        )
        if position[0] is not None and position[1] is not None:
            if math.hypot(position[0], position[1]) > MAX_DISTANCE_M:
                raise SetpointRejected(
                    f"offboard setpoint: position {math.hypot(position[0], position[1]):.0f} m "
                    f"from home; targets must be within {MAX_DISTANCE_M:.0f} m"
                )
        for value in position:
            if value is not None and abs(value) > MAX_DISTANCE_M:
                raise SetpointRejected(
                    f"offboard setpoint: position coordinate {value:.0f} m; targets must be "
                    f"within {MAX_DISTANCE_M:.0f} m of home"
                )
        if position[2] is not None and abs(position[2]) > MAX_HEIGHT_M:
            raise SetpointRejected(
                f"offboard setpoint: down = {position[2]:.0f} m; "
                f"give |down| <= {MAX_HEIGHT_M:.0f} m"
            )
        fence = self.fence
        if fence is not None and fence.active:
            n, e, d = position
            if n is not None and e is not None:
                reason = fence.violation(n, e, 0.0 if d is None else d)
            else:
                reason = None if d is None else fence.height_violation(d)
            if reason is not None:
                raise SetpointRejected(
                    f"offboard setpoint outside the geofence ({reason}): ignored"
                )
        return OffboardTarget(
            position_ned=position,
            velocity=velocity,
            acceleration=acceleration,
            yaw_rad=yaw,
            yaw_rate_rad_s=yaw_rate,
            body=body,
            received_wall=float(now_wall),
        )

    def _parse_local(self, msg, now_wall: float) -> OffboardTarget:
        mask = int(msg.type_mask)
        frame = int(msg.coordinate_frame)
        if frame not in LOCAL_FRAMES:
            raise SetpointRejected(
                f"offboard setpoint: frame {frame} is not supported; use MAV_FRAME_LOCAL_NED (1) "
                "or MAV_FRAME_BODY_NED (8, velocity only)"
            )
        self._check_mask(mask)
        position = _axes((msg.x, msg.y, msg.z), mask, (_X, _Y, _Z))
        body = frame == mavlink.MAV_FRAME_BODY_NED
        if body and any(p is not None for p in position):
            raise SetpointRejected(
                "offboard setpoint: MAV_FRAME_BODY_NED (8) takes velocities only; send positions "
                "in MAV_FRAME_LOCAL_NED (1)"
            )
        _check_finite(zip(("x", "y", "z"), position, strict=True))
        return self._common(msg, mask, body, position, now_wall)

    def _parse_global(self, msg, now_wall: float) -> OffboardTarget:
        mask = int(msg.type_mask)
        frame = int(msg.coordinate_frame)
        if frame not in GLOBAL_FRAMES:
            raise SetpointRejected(
                f"offboard setpoint: frame {frame} is not supported; use "
                "MAV_FRAME_GLOBAL_INT (5) or MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6)"
            )
        self._check_mask(mask)
        if bool(mask & _X) != bool(mask & _Y):
            raise SetpointRejected(
                f"offboard setpoint: type_mask {mask} uses only one of latitude / longitude; "
                "give both or neither"
            )
        uses_position = (mask & (_X | _Y | _Z)) != (_X | _Y | _Z)
        home = self.home
        if uses_position and home is None:
            raise SetpointRejected(
                "offboard setpoint: no home position yet, a global setpoint cannot be placed"
            )
        north = east = down = None
        if not mask & _X:
            lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise SetpointRejected(
                    f"offboard setpoint: lat {lat}, lon {lon} out of range (1e7 degrees)"
                )
            north, east, _ = geodetic_to_ned(lat, lon, home.alt_amsl_m, home)
        if not mask & _Z:
            alt = float(msg.alt)
            _check_finite([("alt", alt)])
            down = -alt if frame in _RELATIVE_ALT_FRAMES else -(alt - home.alt_amsl_m)
        return self._common(msg, mask, False, (north, east, down), now_wall)

    # --- the reference the controller tracks ------------------------------------------------------

    def begin(self) -> None:
        """Start a new offboard session (OFFBOARD entered): the next ``setpoint`` call
        initialises the integrated references from the vehicle's position and yaw."""
        self._ref = np.zeros(3)
        self._ref_vel = np.zeros(3)  # the limited reference's velocity (with ``limits``)
        self._axis_kind: list[str | None] = [None, None, None]
        self._yaw_ref: float | None = None
        self._yaw_kind: str | None = None

    def setpoint(self, position_ned, yaw_rad: float, dt: float) -> PositionSetpointNed | None:
        """The controller's setpoint for this step, from the last accepted target and the
        vehicle's position (3,) and yaw; dt = the control period (simulation time), s.
        None if no setpoint was ever accepted."""
        t = self._target
        if t is None:
            return None
        pos = np.asarray(position_ned, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise InvalidInputError("offboard setpoint: vehicle position must be a finite (3,)")
        if not (math.isfinite(yaw_rad) and math.isfinite(dt) and dt > 0):
            raise InvalidInputError("offboard setpoint: give a finite yaw and a dt > 0")
        velocity = self._rotate(t.velocity, yaw_rad, t.body)
        acceleration = self._rotate(t.acceleration, yaw_rad, t.body)
        lim = self.limits
        if lim is not None:
            velocity = self._clip_velocity(velocity, lim)
        for i in range(3):
            if t.position_ned[i] is not None:
                kind = "position"
                if lim is None:
                    self._ref[i] = t.position_ned[i]
                elif self._axis_kind[i] != kind:  # the limited reference starts here
                    self._ref[i] = pos[i] if self._axis_kind[i] is None else self._ref[i]
                    self._ref_vel[i] = 0.0
            elif velocity[i] is not None:
                kind = "velocity"
                if self._axis_kind[i] != kind:
                    self._ref[i] = pos[i]
                self._ref[i] += velocity[i] * dt
                self._ref[i] = min(pos[i] + self.leash_m, max(pos[i] - self.leash_m, self._ref[i]))
            else:
                kind = "hold"
                if self._axis_kind[i] != kind:
                    self._ref[i] = pos[i]
            self._axis_kind[i] = kind
        if lim is not None and any(k is not None for k in t.position_ned):
            before = self._ref_vel.copy()
            velocity = self._approach(t.position_ned, velocity, lim, dt)
            # the reference's own acceleration, fed forward (without it the cascade lagged and
            # overshot the limit by 1.4 m/s at the end of the acceleration)
            acceleration = tuple(
                a
                if a is not None or t.position_ned[i] is None
                else (self._ref_vel[i] - before[i]) / dt
                for i, a in enumerate(acceleration)
            )
        yaw_sp = self._yaw(t, float(yaw_rad), dt)
        any_vel = any(v is not None for v in velocity)
        any_acc = any(a is not None for a in acceleration)
        return PositionSetpointNed(
            position_ned=self._ref.copy(),
            velocity_ned=np.array([v or 0.0 for v in velocity]) if any_vel else None,
            acceleration_ned=np.array([a or 0.0 for a in acceleration]) if any_acc else None,
            yaw_rad=yaw_sp,
        )

    def _approach(self, target: Axes, velocity: Axes, lim: OffboardLimits, dt: float) -> Axes:
        """Move the reference of the position axes towards ``target`` within ``lim``; the
        velocities to feed forward (the reference's on those axes)."""
        ref, vel = self._ref, self._ref_vel
        out = list(velocity)
        a = lim.accel_m_s2
        horizontal = [i for i in (0, 1) if target[i] is not None]
        groups = [(horizontal, lim.xy_speed_m_s, lim.xy_speed_m_s)] if horizontal else []
        if target[2] is not None:
            groups.append(([2], lim.down_speed_m_s, lim.up_speed_m_s))
        for axes, v_pos, v_neg in groups:
            d = np.array([target[i] - ref[i] for i in axes])
            v = np.array([vel[i] for i in axes])
            dist = float(np.linalg.norm(d))
            if dist < 1e-9 and float(np.linalg.norm(v)) < a * dt:
                v_new = np.zeros(len(axes))
                for i in axes:
                    ref[i] = target[i]
            else:
                limit = v_pos if len(axes) == 2 or d[0] >= 0 else v_neg
                # the fastest speed that still stops on the target braking at a, in steps of
                # dt: v dt + v^2 / (2 a) = d
                brake = -a * dt + math.sqrt((a * dt) ** 2 + 2.0 * a * dist)
                speed = min(limit, brake)
                v_want = d / dist * speed if dist > 0 else np.zeros(len(axes))
                dv = v_want - v
                n = float(np.linalg.norm(dv))
                if n > a * dt:
                    dv *= a * dt / n
                v_new = v + dv
                step = v_new * dt
                if dist <= float(np.linalg.norm(step)) or (
                    dist < 1e-6 and float(np.linalg.norm(v_new)) <= a * dt
                ):  # arrives this step, slowly enough to stop within the limit
                    v_new = np.zeros(len(axes))
                    step = d
                for k, i in enumerate(axes):
                    ref[i] += step[k]
            for k, i in enumerate(axes):
                vel[i] = float(v_new[k])
                out[i] = vel[i]
        return tuple(out)

    @staticmethod
    def _clip_velocity(velocity: Axes, lim: OffboardLimits) -> Axes:
        vn, ve, vd = velocity
        if vn is not None or ve is not None:
            h = math.hypot(vn or 0.0, ve or 0.0)
            if h > lim.xy_speed_m_s:
                k = lim.xy_speed_m_s / h
                vn = None if vn is None else vn * k
                ve = None if ve is None else ve * k
        if vd is not None:
            vd = min(lim.down_speed_m_s, max(-lim.up_speed_m_s, vd))
        return (vn, ve, vd)

    @staticmethod
    def _rotate(values: Axes, yaw: float, body: bool) -> Axes:
        if not body or all(v is None for v in values):
            return values
        fwd, right = values[0] or 0.0, values[1] or 0.0
        c, s = math.cos(yaw), math.sin(yaw)
        horizontal_given = values[0] is not None or values[1] is not None
        north = c * fwd - s * right if horizontal_given else None
        east = s * fwd + c * right if horizontal_given else None
        return (north, east, values[2])

    def _yaw(self, t: OffboardTarget, yaw: float, dt: float) -> float | None:
        if t.yaw_rad is not None:
            self._yaw_kind = "yaw"
            self._yaw_ref = wrap_angle(t.yaw_rad)
            return self._yaw_ref
        if t.yaw_rate_rad_s is not None:
            if self._yaw_kind != "rate" or self._yaw_ref is None:
                self._yaw_ref = yaw
            self._yaw_kind = "rate"
            ref = self._yaw_ref + t.yaw_rate_rad_s * dt
            lead = wrap_angle(ref - yaw)
            lead = min(self.yaw_leash_rad, max(-self.yaw_leash_rad, lead))
            self._yaw_ref = wrap_angle(yaw + lead)
            return self._yaw_ref
        self._yaw_kind = None
        return None
