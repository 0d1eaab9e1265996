"""``ControllerLog``: the controller internals the MAVLink stream does not carry, logged to rerun
by the runtime (``uautopilot run --rrd``) or an in-process flight (``uautopilot fly --rrd``)
that owns the controller."""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from mavlink_bridge.dashboard.paths import ANGLES, AXES, CONTROLLER, RATES
from mavlink_bridge.dashboard.sink import Columns
from uautopilot.errors import InvalidInputError

_WRENCH = ("thrust_n", "tau_x_nm", "tau_y_nm", "tau_z_nm")
_RATE_AXES = ("p", "q", "r")


class ControllerLog:
    """What the U-state-space cascade did each step (``QuadrotorCascade.last``, a
    ``CascadeStep`` the pure core returns) logged to ``rec`` on ``TIMELINE``, for a runtime
    or an in-process flight that owns the controller (the MAVLink stream does not carry it).

    ``log(time_s, step, state, dt)`` once per control step, ``flush()`` at the end. The desired
    next values are logged at ``time_s + dt``, the sample they are for, and the achieved ones
    from ``state`` at ``time_s``, so the two series meet where the inversion delivered what it
    asked for (the body-rate rows w(k+1) = lambda0 + lambda1 tau are exact on the thesis
    model: the lines coincide). Entity paths (``controller/...``):

    - ``velocity/{north,east,down}/desired_next`` v_d(k+1) and ``/achieved``, m/s;
    - ``rates/{p,q,r}_deg_s/desired_next`` w_d(k+1) and ``/achieved``, deg/s;
    - ``attitude/{roll,pitch,yaw}_deg/desired``, degrees;
    - ``lambda0/{p,q,r}`` (rad/s) and ``lambda1/{p,q,r}`` (rad/s per N m): the inverted rate
      rows (thesis U-model w(k+1) = lambda0 + lambda1 u);
    - ``wrench/{thrust_n,tau_x_nm,tau_y_nm,tau_z_nm}``: what the rows asked for;
    - ``allocation/requested/m1..m4`` (M^-1 wrench) and ``allocation/applied/m1..m4`` (after
      the torque-priority saturation), V^2; ``allocation/saturated`` 0/1;
    - ``tilt_limited`` 0/1.

    Add the layout's tab with ``blueprint(controller=True)`` (or
    ``DashboardOptions(controller_tab=True)`` when a Dashboard shares the recording).
    """

    def __init__(self, rec: rr.RecordingStream, *, vehicle: int = 0, flush_rows: int = 4096):
        if not isinstance(rec, rr.RecordingStream):
            raise InvalidInputError("ControllerLog: give a rerun.RecordingStream")
        if not (isinstance(vehicle, int) and vehicle >= 0):
            raise InvalidInputError(f"ControllerLog: vehicle = {vehicle!r}; give an index >= 0")
        self.vehicle = vehicle
        self._cols = Columns(rec, flush_rows)

    def log(self, time_s: float, step, state, dt: float) -> None:
        """One control step: ``step`` the controller's ``last`` after it computed the command
        for ``state`` ((12,) or (N, 12)) at ``time_s``; ``dt`` the control period, s."""
        if not (math.isfinite(time_s) and time_s >= 0 and math.isfinite(dt) and dt > 0):
            raise InvalidInputError(
                f"ControllerLog.log: time_s = {time_s}, dt = {dt}; give a time >= 0 and dt > 0 s"
            )
        k = self.vehicle
        x = np.atleast_2d(np.asarray(state, dtype=float))[k]
        t = round(time_s * 1e6)
        t_next = round((time_s + dt) * 1e6)
        scalar = self._cols.scalar
        c = CONTROLLER

        def row(value) -> np.ndarray:
            return np.atleast_2d(np.asarray(value, dtype=float))[k]

        for axis, vd, v in zip(AXES, row(step.v_desired), x[3:6], strict=True):
            scalar(f"{c}/velocity/{axis}/desired_next", t_next, vd)
            scalar(f"{c}/velocity/{axis}/achieved", t, v)
        for axis, wd, w in zip(RATES, row(step.rate_desired), x[9:12], strict=True):
            scalar(f"{c}/rates/{axis}/desired_next", t_next, math.degrees(wd))
            scalar(f"{c}/rates/{axis}/achieved", t, math.degrees(w))
        for name, angle in zip(ANGLES, row(step.attitude_desired), strict=True):
            scalar(f"{c}/attitude/{name}/desired", t, math.degrees(angle))
        for axis, l0, l1 in zip(
            _RATE_AXES, row(step.lambda0_rate), row(step.lambda1_rate), strict=True
        ):
            scalar(f"{c}/lambda0/{axis}", t, l0)
            scalar(f"{c}/lambda1/{axis}", t, l1)
        for name, value in zip(_WRENCH, row(step.wrench), strict=True):
            scalar(f"{c}/wrench/{name}", t, value)
        alloc = step.allocation
        for i, (req, u) in enumerate(zip(row(alloc.u_request), row(alloc.u), strict=True), 1):
            scalar(f"{c}/allocation/requested/m{i}", t, req)
            scalar(f"{c}/allocation/applied/m{i}", t, u)
        saturated = np.atleast_1d(alloc.saturated)[k]
        scalar(f"{c}/allocation/saturated", t, 1.0 if saturated else 0.0)
        scalar(f"{c}/tilt_limited", t, 1.0 if np.atleast_1d(step.tilt_limited)[k] else 0.0)

    def flush(self) -> None:
        self._cols.flush()
