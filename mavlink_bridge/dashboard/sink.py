"""The dashboard's rerun logging: what each state change (``changes.Change``) puts where.

``DashboardSink(rec, options).log(changes)`` logs the changes ``state.DashboardState``
returned, in order, to the ``rerun.RecordingStream`` it is given (no global recording); series
are buffered per entity and sent as columns (``Columns``) at ``flush_rows`` rows or on
``flush()``.

Timeline. Everything is logged on one timeline, ``vehicle_time`` (a duration), the vehicle's
own clock (the change's ``t_us``). The wall clock is never logged (rerun's automatic
``log_time`` timeline is switched off by ``new_recording``).

Frames. ``world`` carries ``rr.ViewCoordinates.FRD`` (x forward = north, y right = east,
z down), logged once as static: a right-handed frame whose up is -z, so the 3D view shows
altitude up. (rerun's ``RIGHT_HAND_Z_DOWN`` is RBD, x right / y back: the same up axis but a
viewer eye that takes east for "back"; FRD names NED as it is.) The body is FRD too, so the
vehicle's transform is the body -> NED rotation and its NED position.

Entity paths (``vehicle_time`` timeline unless static; the names are in ``paths``):

=================================  ==========================================================
``world``                          ViewCoordinates FRD (static)
``world/vehicle``                  Transform3D: NED position + body->NED quaternion; axes
``world/vehicle/body``             LineStrips3D body model (static): a plus quadrotor's arms
                                   (motor 1 left, 2 front, 3 right, 4 back, as the allocation
                                   matrix of thesis eqs. 5.14-5.15 implies; front arm red) or
                                   an aircraft outline (F-16 size) for a fixed wing / VTOL,
                                   chosen by HEARTBEAT.type; a hexa/octo has 6/8 arms
``world/vehicle/rotors``           LineStrips3D rotor discs (static, multirotors)
``world/trajectory``               LineStrips3D, one segment per position sample (the view
                                   shows all segments up to the time cursor)
``world/home``                     Points3D: HOME_POSITION's local x, y, z
``world/setpoint``                 Points3D: POSITION_TARGET_LOCAL_NED (when sent)
``world/mission/waypoints``        Points3D labelled "seq COMMAND" (wire numbering)
``world/mission/legs``             LineStrips3D home -> items in order (RTL -> home)
``world/mission/current``          Points3D: the MISSION_CURRENT item
``world/mission/photos``           Points3D labelled "photo k": where each photo was taken
                                   (CAMERA_IMAGE_CAPTURED's position, or a CAMERA_TRIGGER's
                                   at the vehicle's position then), all so far
``world/fence/inclusion``          LineStrips3D: the geofence's inclusion shapes at home's
                                   altitude (green), ``world/fence/exclusion`` its exclusion
                                   shapes (red), ``world/fence/rally`` Points3D rally points
``plots/position/{north,east,down}/actual``     LOCAL_POSITION_NED, m
``plots/position/{north,east,down}/setpoint``   POSITION_TARGET_LOCAL_NED, m
``plots/attitude/{roll,pitch,yaw}_deg/actual``  ATTITUDE, degrees (yaw wrapped to +-180)
``plots/attitude/{roll,pitch,yaw}_deg/desired`` ATTITUDE_TARGET quaternion, degrees
``plots/rates/{p,q,r}_deg_s/actual``            ATTITUDE body rates, deg/s
``plots/rates/{p,q,r}_deg_s/desired``           ATTITUDE_TARGET body rates, deg/s
``plots/motors/m1`` .. ``m4``      motor commands, V^2: ACTUATOR_OUTPUT_STATUS.actuator[0..3]
                                   (uautopilot sends the raw squared voltages there); without
                                   it, SERVO_OUTPUT_RAW mapped (pwm - 1000) / 1000 * u_max
                                   (uautopilot's 1000 + 10 u us; for another vehicle this is
                                   a percentage of the PWM range, and a warning says so)
``plots/motors/limit_min``, ``limit_max``  the motor limits, V^2 (``DashboardOptions``: the
                                   thesis vehicle's u_min_v2 = 0 and u_max_v2 = 100)
``plots/motors/saturated``         1 while flying with a motor at a limit, else 0
``plots/flight/airspeed``, ``groundspeed`` (m/s), ``altitude_amsl`` (m), ``climb`` (m/s),
``throttle_pct``                   VFR_HUD
``plots/flight/alpha_deg``         angle of attack: NAMED_VALUE_FLOAT "alpha" or "AOA", in
                                   degrees (the common dialect has no AoA message)
``plots/named/<name>``             every NAMED_VALUE_FLOAT
``events``                         TextLog: the state's events (``state`` lists them)
=================================  ==========================================================
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

import mavlink_bridge.dashboard.changes as ch
from mavlink_bridge.dashboard.blueprint import blueprint
from mavlink_bridge.dashboard.options import DashboardOptions
from mavlink_bridge.dashboard.paths import (
    ALPHA,
    ANGLES,
    AXES,
    BODY,
    CURRENT_ITEM,
    EVENTS,
    FENCE_EXCLUSION,
    FENCE_INCLUSION,
    FLIGHT,
    HOME,
    LEGS,
    LIMIT_MAX,
    LIMIT_MIN,
    MOTORS,
    NAMED,
    PHOTOS,
    RALLY,
    RATES,
    ROTORS,
    SATURATED,
    SETPOINT,
    TIMELINE,
    TRAJECTORY,
    VEHICLE,
    WAYPOINTS,
    WORLD,
    attitude_path,
    position_path,
    rate_path,
)
from uautopilot.errors import InvalidInputError
from uautopilot.frames import wrap_angle
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

_KINDS = ("actual", "desired", "setpoint")
_KIND_COLORS = {"actual": [70, 140, 255], "desired": [255, 150, 40], "setpoint": [255, 150, 40]}
HUD = ("airspeed", "groundspeed", "altitude_amsl", "climb", "throttle_pct")  # Hud's fields

# The entities that stay empty when the stream lacks something (``DashboardState.missing``).
LACKING: dict[ch.Lack, tuple[str, ...]] = {
    ch.NO_HEARTBEAT: (BODY, EVENTS),
    ch.NO_POSITION: (VEHICLE, TRAJECTORY, *(position_path(a) for a in AXES)),
    ch.NO_ATTITUDE: (*(attitude_path(a) for a in ANGLES), *(rate_path(r) for r in RATES)),
    ch.NO_HOME: (HOME,),
    ch.NO_MISSION: (WAYPOINTS, LEGS),
    ch.NO_PROGRESS: (CURRENT_ITEM,),
    ch.NO_SETPOINT: (SETPOINT, *(position_path(a, "setpoint") for a in AXES)),
    ch.NO_TARGET: (
        *(attitude_path(a, "desired") for a in ANGLES),
        *(rate_path(r, "desired") for r in RATES),
    ),
    ch.NO_MOTORS: (*MOTORS, SATURATED),
    ch.NO_HUD: tuple(f"{FLIGHT}/{n}" for n in HUD),
    ch.NO_ALPHA: (ALPHA,),
}


def _duration(t_us: int) -> np.timedelta64:
    return np.timedelta64(t_us * 1000, "ns")


# --- body models ------------------------------------------------------------------------------


def _circle(center: np.ndarray, radius: float, n: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    return np.column_stack(
        [center[0] + radius * np.cos(a), center[1] + radius * np.sin(a), np.full(n + 1, center[2])]
    )


def multirotor_model(arms: int, arm_length_m: float) -> tuple[list, list, list]:
    """(arm strips, arm colours, rotor discs) in FRD. A quadrotor is our plus frame: motor 1 at
    -y (left), 2 at +x (front), 3 at +y (right), 4 at -x (back): thesis eqs. (5.14)-(5.15)
    tau_x = L k cm (u1 - u3), tau_y = L k cm (u2 - u4) with thrust along -z."""
    if arms == 4:
        angles = [-math.pi / 2, 0.0, math.pi / 2, math.pi]
    else:
        angles = [2.0 * math.pi * k / arms for k in range(arms)]
    strips, colors, rotors = [], [], []
    for angle in angles:
        tip = np.array([arm_length_m * math.cos(angle), arm_length_m * math.sin(angle), 0.0])
        strips.append(np.array([[0.0, 0.0, 0.0], tip]))
        front = abs(angle) < 1e-9
        colors.append([230, 60, 50] if front else [200, 200, 200])
        rotors.append(_circle(tip, 0.4 * arm_length_m))
    return strips, colors, rotors


def aircraft_model(scale: float = 1.0) -> list[np.ndarray]:
    """An aircraft outline in FRD at F-16 size (15.0 m long, 9.96 m span; x forward, y right,
    z down): the planform in the x-y plane (nose, wing, horizontal tail) and the fin above the
    tail (-z). ``scale`` multiplies every length."""
    right = [
        (7.5, 0.0),
        (2.0, 0.55),
        (0.5, 0.9),
        (-3.0, 4.98),  # wing tip (half span 4.98 m)
        (-4.0, 4.98),
        (-3.8, 0.9),
        (-5.2, 0.9),
        (-7.0, 2.75),  # horizontal tail tip
        (-7.5, 2.75),
        (-7.4, 0.6),
        (-7.5, 0.0),
    ]
    planform = right + [(x, -y) for x, y in reversed(right[:-1])]
    outline = np.array([[x, y, 0.0] for x, y in planform]) * scale
    fin = np.array([[-3.8, 0.0, 0.0], [-6.9, 0.0, -3.1], [-7.5, 0.0, -3.1], [-7.4, 0.0, 0.0]])
    return [outline, fin * scale]


# --- column buffers ---------------------------------------------------------------------------


class _Buffer:
    __slots__ = ("kind", "times", "values")

    def __init__(self, kind: str):
        self.kind = kind
        self.times: list[int] = []
        self.values: list = []


class Columns:
    """Per-entity column buffers on ``TIMELINE``, sent with ``send_columns`` when an entity has
    ``flush_rows`` rows or on ``flush`` (one call per entity and batch: rerun's per-call cost
    is ~200 us, a row in a column ~0.1 us). ``styled``: entities whose static style (series
    name, colour) is logged; ``logged``: entities that got data."""

    def __init__(self, rec: rr.RecordingStream, flush_rows: int):
        self.rec = rec
        self.flush_rows = flush_rows
        self.buffers: dict[str, _Buffer] = {}
        self.styled: set[str] = set()
        self.logged: set[str] = set()

    def append(self, path: str, kind: str, t_us: int, value) -> None:
        buf = self.buffers.get(path)
        if buf is None:
            buf = self.buffers[path] = _Buffer(kind)
        buf.times.append(t_us)
        buf.values.append(value)
        if len(buf.times) >= self.flush_rows:
            self.flush_path(path)

    def style(self, path: str, style) -> None:
        self.styled.add(path)
        self.rec.log(path, style, static=True)

    def scalar(self, path: str, t_us: int, value: float) -> None:
        buf = self.buffers.get(path)
        if buf is None:  # first sample: the series' name and colour, then its buffer
            if path not in self.styled:
                parts = path.split("/")
                leaf = parts[-1] if parts[-1] not in _KINDS else f"{parts[-2]} {parts[-1]}"
                self.style(path, rr.SeriesLines(names=leaf, colors=_KIND_COLORS.get(parts[-1])))
            buf = self.buffers[path] = _Buffer("scalar")
        buf.times.append(t_us)
        buf.values.append(float(value))
        if len(buf.times) >= self.flush_rows:
            self.flush_path(path)

    def flush_path(self, path: str) -> None:
        buf = self.buffers.get(path)
        if buf is None or not buf.times:
            return
        times = np.asarray(buf.times, dtype=np.int64) * 1000
        index = [rr.TimeColumn(TIMELINE, duration=times.astype("timedelta64[ns]"))]
        if buf.kind == "scalar":
            columns = rr.Scalars.columns(scalars=np.asarray(buf.values, dtype=np.float64))
        elif buf.kind == "pose":
            arr = np.asarray(buf.values, dtype=np.float64)
            columns = rr.Transform3D.columns(translation=arr[:, 0:3], quaternion=arr[:, 3:7])
        elif buf.kind == "segment":
            columns = rr.LineStrips3D.columns(strips=list(np.asarray(buf.values)))
        else:  # "point"
            columns = rr.Points3D.columns(positions=np.asarray(buf.values, dtype=np.float64))
        self.rec.send_columns(path, indexes=index, columns=columns)
        self.logged.add(path)
        buf.times = []
        buf.values = []

    def flush(self) -> None:
        for path in list(self.buffers):
            self.flush_path(path)


# --- what is logged once ----------------------------------------------------------------------


def _log_world(rec: rr.RecordingStream, options: DashboardOptions) -> None:
    """The static part: the world's view coordinates, the trajectory's and setpoint's styles,
    and the layout (a multirotor's until the HEARTBEAT says otherwise)."""
    rec.log(WORLD, rr.ViewCoordinates.FRD, static=True)
    rec.log(
        TRAJECTORY,
        rr.LineStrips3D.from_fields(colors=[[70, 140, 255]], radii=[0.03]),
        static=True,
    )
    rec.log(SETPOINT, rr.Points3D.from_fields(colors=[[255, 150, 40]], radii=[0.12]), static=True)
    rec.send_blueprint(
        blueprint(False, options.controller_tab), make_active=True, make_default=True
    )


def _log_body(rec: rr.RecordingStream, body: ch.Body, options: DashboardOptions) -> tuple:
    """The vehicle's axes and body model (static); returns the entity paths that got data."""
    scale = options.model_scale
    rec.log(VEHICLE, rr.TransformAxes3D(0.3 * scale), static=True)
    if body.fixed_wing:
        rec.log(
            BODY,
            rr.LineStrips3D(aircraft_model(scale), colors=[[80, 170, 255]], radii=0.04 * scale),
            static=True,
        )
        rec.log(ROTORS, rr.Clear(recursive=False), static=True)
        rec.send_blueprint(
            blueprint(True, options.controller_tab), make_active=True, make_default=True
        )
        return (BODY,)
    if not body.arms:
        return ()  # axes only
    arm = THESIS_QUADROTOR.arm_length_m * scale
    strips, colors, rotors = multirotor_model(body.arms, arm)
    rec.log(BODY, rr.LineStrips3D(strips, colors=colors, radii=0.015 * scale), static=True)
    rec.log(
        ROTORS, rr.LineStrips3D(rotors, colors=[[255, 200, 60]], radii=0.006 * scale), static=True
    )
    return (ROTORS, BODY)


def _style_motors(cols: Columns, u_min: float, u_max: float) -> None:
    """The limit and saturation series' names and colours."""
    grey = [150, 150, 150]
    cols.style(LIMIT_MIN, rr.SeriesLines(names=f"{u_min:g} V^2", colors=grey))
    cols.style(LIMIT_MAX, rr.SeriesLines(names=f"{u_max:g} V^2", colors=grey))
    cols.style(
        SATURATED,
        rr.SeriesLines(names="saturated", colors=[230, 60, 50], interpolation_mode="StepAfter"),
    )


def _degrees(angles) -> tuple[float, float, float]:
    """Roll, pitch, yaw rad -> degrees, yaw wrapped to (-180, 180]."""
    roll, pitch, yaw = (math.degrees(a) for a in angles)
    return roll, pitch, wrap_angle(yaw, 360.0)


# --- the sink ---------------------------------------------------------------------------------


class DashboardSink:
    """State changes in, rerun entities out (see the module docstring for the paths).

    ``log(changes)`` for what ``DashboardState`` returned, ``flush()`` sends buffered columns;
    ``logged``: the entity paths that got data.
    """

    def __init__(self, rec: rr.RecordingStream, options: DashboardOptions):
        if not isinstance(rec, rr.RecordingStream):
            raise InvalidInputError("Dashboard: give a rerun.RecordingStream (new_recording())")
        self.rec = rec
        self.options = options
        self._cols = Columns(rec, options.flush_rows)
        self.logged = self._cols.logged
        self._scalar = self._cols.scalar
        self._append = self._cols.append
        self._log = {
            ch.Event: self._event,
            ch.Body: self._body,
            ch.Pose: self._pose,
            ch.Position: self._position,
            ch.Attitude: self._attitude,
            ch.AttitudeTarget: self._attitude_target,
            ch.Setpoint: self._setpoint,
            ch.Motors: self._motors,
            ch.Hud: self._hud,
            ch.NamedValue: self._named_value,
            ch.Home: self._home,
            ch.MissionDrawing: self._mission,
            ch.FenceDrawing: self._fence,
            ch.CurrentItem: self._current_item,
            ch.Photos: self._photos,
        }
        _log_world(rec, options)

    def log(self, changes: list[ch.Change]) -> None:
        log = self._log
        for change in changes:
            log[type(change)](change)

    def flush(self) -> None:
        """Send every buffered column to the recording."""
        self._cols.flush()

    def _log_now(self, t_us: int, path: str, archetype) -> None:
        self.rec.set_time(TIMELINE, duration=_duration(t_us))
        self.rec.log(path, archetype)
        self.logged.add(path)

    def _event(self, c: ch.Event) -> None:
        self.rec.set_time(TIMELINE, duration=_duration(c.t_us))
        self.rec.log(EVENTS, rr.TextLog(c.text, level=c.level))

    def _body(self, c: ch.Body) -> None:
        self.logged.update(_log_body(self.rec, c, self.options))

    def _pose(self, c: ch.Pose) -> None:
        self._append(VEHICLE, "pose", c.t_us, (*c.position, *c.xyzw))

    def _position(self, c: ch.Position) -> None:
        t = c.t_us
        if c.previous is not None:
            self._append(TRAJECTORY, "segment", t, (c.previous, c.ned))
        for axis, value in zip(AXES, c.ned, strict=True):
            self._scalar(position_path(axis), t, value)

    def _attitude(self, c: ch.Attitude) -> None:
        t = c.t_us
        for name, value in zip(ANGLES, _degrees(c.angles), strict=True):
            self._scalar(attitude_path(name), t, value)
        for name, rate in zip(RATES, c.rates, strict=True):
            self._scalar(rate_path(name), t, math.degrees(rate))

    def _attitude_target(self, c: ch.AttitudeTarget) -> None:
        t = c.t_us
        if c.angles is not None:
            for name, value in zip(ANGLES, _degrees(c.angles), strict=True):
                self._scalar(attitude_path(name, "desired"), t, value)
        for name, rate in zip(RATES, c.rates, strict=True):
            if rate is not None:
                self._scalar(rate_path(name, "desired"), t, math.degrees(rate))

    def _setpoint(self, c: ch.Setpoint) -> None:
        for axis, value in zip(AXES, c.ned, strict=True):
            self._scalar(position_path(axis, "setpoint"), c.t_us, value)
        self._append(SETPOINT, "point", c.t_us, c.ned)

    def _motors(self, c: ch.Motors) -> None:
        u_min, u_max = self.options.u_min_v2, self.options.u_max_v2
        if LIMIT_MIN not in self._cols.styled:
            _style_motors(self._cols, u_min, u_max)
        t = c.t_us
        for path, value in zip(MOTORS, c.values, strict=True):
            self._scalar(path, t, value)
        self._scalar(LIMIT_MIN, t, u_min)
        self._scalar(LIMIT_MAX, t, u_max)
        self._scalar(SATURATED, t, 1.0 if c.saturated else 0.0)

    def _hud(self, c: ch.Hud) -> None:
        for name, value in zip(HUD, c[1:], strict=True):
            self._scalar(f"{FLIGHT}/{name}", c.t_us, value)

    def _named_value(self, c: ch.NamedValue) -> None:
        if c.alpha:
            self._scalar(ALPHA, c.t_us, c.value)
        safe = "".join(k if k.isalnum() or k in "_-." else "_" for k in c.name)
        self._scalar(f"{NAMED}/{safe}", c.t_us, c.value)

    def _home(self, c: ch.Home) -> None:
        home = rr.Points3D([c.local], labels=["home"], colors=[[60, 220, 90]], radii=0.15)
        self._log_now(c.t_us, HOME, home)

    def _mission(self, c: ch.MissionDrawing) -> None:
        orange = [[255, 160, 40]]
        if c.points:
            points = rr.Points3D(c.points, labels=c.labels, colors=orange, radii=0.2)
            self._log_now(c.t_us, WAYPOINTS, points)
        self._log_now(c.t_us, LEGS, rr.LineStrips3D([c.legs], colors=orange, radii=0.03))

    def _fence(self, c: ch.FenceDrawing) -> None:
        for path, lines, color in (
            (FENCE_INCLUSION, c.inclusion, [[60, 200, 90]]),
            (FENCE_EXCLUSION, c.exclusion, [[230, 60, 60]]),
        ):
            self._log_now(c.t_us, path, rr.LineStrips3D(lines, colors=color, radii=0.08))
        if c.rally:
            labels = [f"rally {k}" for k in range(len(c.rally))]
            rally = rr.Points3D(c.rally, labels=labels, colors=[[80, 160, 255]], radii=0.3)
            self._log_now(c.t_us, RALLY, rally)

    def _current_item(self, c: ch.CurrentItem) -> None:
        point = rr.Points3D([c.point], colors=[[255, 60, 200]], radii=0.35)
        self._log_now(c.t_us, CURRENT_ITEM, point)

    def _photos(self, c: ch.Photos) -> None:
        points = rr.Points3D(c.points, labels=c.labels, colors=[[40, 200, 230]], radii=0.25)
        self._log_now(c.t_us, PHOTOS, points)
