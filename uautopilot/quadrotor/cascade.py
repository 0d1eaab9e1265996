"""Quadrotor flight controller: a U-state-space cascade designed by LQR at hover.

THESIS_NOTES ch. 5 ("the outer loop"): the thesis leaves the position loop vague; this is the
cascade that keeps to the U-state-space idea (thesis eqs. 4.14, 4.20-4.21) at every level:

1. Outer loop, per axis: a linear design (dlqr on the error state [integral of position error,
   position error, velocity error], a discrete double integrator with integral action) says what
   the velocity should be at the next sample, v_d(k+1) = v_ref(k+1) + [A_d e(k)]_v.
2. Invert the translational rows of the Euler-discretised (5.17) for the thrust vector:
   v(k+1) = lambda0 + lambda1 f with lambda0 = v + Ts (g e3 - (kd/m) v), lambda1 = Ts / m, so
   f/m = (v_d - v)/Ts + (kd/m) v - g e3 (NED, f is the thrust force; eq. 4.21 row by row).
3. Collective from f projected on the current thrust axis; desired roll and pitch from the
   direction of f at the desired yaw (ZYX), with a tilt limit that keeps the vertical part.
4. Inner loop, per axis: dlqr on [Euler angle error, Euler rate] gives the desired Euler rates at
   the next sample; the kinematics (5.16) turn them into desired body rates w_d(k+1).
5. Invert the rate rows of (5.17) (Euler's equation): w(k+1) = w + Ts I^-1 (tau - w x I w), so
   tau = I (w_d - w)/Ts + w x I w.
6. Exact 4x4 allocation and torque-priority saturation into [0, 100] V^2
   (:mod:`uautopilot.quadrotor.allocation`).

Drag, gravity and the gyroscopic terms are cancelled by the inversion, so the linear designs are
on the ideal double integrators (the point of the U-model: linear design, nonlinear inversion).
Vectorised over N vehicles: every array has a leading vehicle axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.design import LinearDesign, lqr
from uautopilot.errors import InvalidInputError
from uautopilot.quadrotor.allocation import Allocation, TorquePriorityAllocator
from uautopilot.quadrotor.dynamics import ATT, POS, RATE, VEL
from uautopilot.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.setpoints import PositionSetpointNed
from uautopilot.validate import finite_array


@dataclass(frozen=True)
class CascadeGains:
    """Design weights and limits of the cascade (defaults fly the thesis vehicle well).

    The LQR weights are for the discrete designs at ``dt``: Q over [integral (m s), position
    (m), velocity (m/s)] with R on acceleration (m/s^2) for the outer loop, Q over [angle
    (rad), Euler rate (rad/s)] with R on angular acceleration for the inner loop.
    """

    dt: float = 0.004
    q_xy: tuple[float, float, float] = (200.0, 100.0, 12.0)
    r_xy: float = 1.0
    q_z: tuple[float, float, float] = (200.0, 100.0, 12.0)
    r_z: float = 1.0
    q_att: tuple[float, float] = (40000.0, 250.0)
    r_att: float = 1.0
    q_yaw: tuple[float, float] = (900.0, 40.0)
    r_yaw: float = 1.0
    tilt_max_rad: float = math.radians(40.0)
    min_up_accel_m_s2: float = 1.0  # keep some upward thrust while tilting
    integral_limit_m_s: float = 2.0  # per axis, |integral of position error|
    max_accel_xy_m_s2: float = 8.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise InvalidInputError(f"CascadeGains.dt = {self.dt}: give the control period in s")
        if not 0.0 < self.tilt_max_rad < math.radians(89.0):
            raise InvalidInputError(
                f"CascadeGains.tilt_max_rad = {self.tilt_max_rad}: must be in (0, 89 deg)"
            )


def _axis_design(q: tuple[float, ...], r: float, dt: float, integral: bool) -> LinearDesign:
    """dlqr on the discrete double integrator [(integral,) position, velocity]."""
    if integral:
        g = np.array([[1.0, dt, 0.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        h = np.array([[0.0], [0.0], [dt]])
    else:
        g = np.array([[1.0, dt], [0.0, 1.0]])
        h = np.array([[0.0], [dt]])
    return lqr(g, h, np.diag(q), np.array([[r]]), dt=dt)


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class CascadeStep:
    """What the controller did this step (the U-state-space internals, for dashboards).

    v_desired: desired next velocity v_d(k+1) (N, 3); thrust_accel: f/m (N, 3) from the
    inverted translational rows; attitude_desired (N, 3); rate_desired w_d(k+1) (N, 3);
    lambda0_rate, lambda1_rate: the rate rows w(k+1) = lambda0 + lambda1 tau (N, 3) each
    (lambda1 diagonal: Ts / I); wrench: [T, tau] requested (N, 4); allocation: before and
    after saturation; tilt_limited: the tilt limit cut the horizontal thrust.
    """

    v_desired: np.ndarray
    thrust_accel: np.ndarray
    attitude_desired: np.ndarray
    rate_desired: np.ndarray
    lambda0_rate: np.ndarray
    lambda1_rate: np.ndarray
    wrench: np.ndarray
    allocation: Allocation
    tilt_limited: np.ndarray


class QuadrotorCascade:
    """The cascade controller: ``step(state, setpoint, dt) -> u`` (4 squared voltages, V^2).

    ``params`` is what the controller believes about the vehicle (the plant may differ).
    ``n_vehicles`` > 1 runs N independent controllers at once through ``step_batch``.
    """

    def __init__(
        self,
        params: QuadrotorParams = THESIS_QUADROTOR,
        gains: CascadeGains | None = None,
        *,
        n_vehicles: int = 1,
    ) -> None:
        self.params = params
        self.gains = gains if gains is not None else CascadeGains()
        self.n_vehicles = int(n_vehicles)
        g = self.gains
        self.design_xy = _axis_design(g.q_xy, g.r_xy, g.dt, integral=True)
        self.design_z = _axis_design(g.q_z, g.r_z, g.dt, integral=True)
        self.design_att = _axis_design(g.q_att, g.r_att, g.dt, integral=False)
        self.design_yaw = _axis_design(g.q_yaw, g.r_yaw, g.dt, integral=False)
        # desired next velocity error row of A_d, per axis: [i, p, v] -> v_err(k+1)
        self._row_v = np.stack(
            [self.design_xy.A_d[2], self.design_xy.A_d[2], self.design_z.A_d[2]]
        )
        self._row_rate = np.stack(
            [self.design_att.A_d[1], self.design_att.A_d[1], self.design_yaw.A_d[1]]
        )
        self._inertia = np.array(params.inertia_kg_m2)
        self._kd_m = params.linear_drag_kg_s / params.mass_kg
        self._gravity = params.gravity_m_s2
        self.allocator = TorquePriorityAllocator(params)
        self.last: CascadeStep | None = None
        self.reset()

    def reset(self) -> None:
        self._integral = np.zeros((self.n_vehicles, 3))
        self._yaw_hold: np.ndarray | None = None

    # --- single vehicle: the project's controller signature -------------------------------

    def step(self, state, setpoint: PositionSetpointNed, dt: float) -> np.ndarray:
        """One control period for one vehicle: state (12,), setpoint, dt = gains.dt."""
        if self.n_vehicles != 1:
            raise InvalidInputError("step: this controller runs N vehicles; call step_batch")
        if not isinstance(setpoint, PositionSetpointNed):
            raise InvalidInputError(
                f"setpoint: {type(setpoint).__name__} given, a PositionSetpointNed expected"
            )
        x = finite_array(state, "state", (12,))
        zero = np.zeros((1, 3))
        vel = zero if setpoint.velocity_ned is None else setpoint.velocity_ned[None]
        acc = zero if setpoint.acceleration_ned is None else setpoint.acceleration_ned[None]
        yaw = None if setpoint.yaw_rad is None else np.array([setpoint.yaw_rad])
        return self.step_batch(x[None], setpoint.position_ned[None], vel, acc, yaw, dt)[0]

    # --- N vehicles -------------------------------------------------------------------------

    def step_batch(self, states, position_ned, velocity_ned, acceleration_ned, yaw_rad, dt):
        """states (N, 12); references (N, 3); yaw_rad (N,) or None (hold); returns u (N, 4)."""
        g = self.gains
        if abs(dt - g.dt) > 1e-9 * g.dt:
            raise InvalidInputError(
                f"dt = {dt} s but the cascade was designed for {g.dt} s; "
                "run it at its design period or build CascadeGains(dt=...)"
            )
        x = finite_array(states, "state", (self.n_vehicles, 12))
        p_ref = finite_array(position_ned, "setpoint position_ned", (self.n_vehicles, 3))
        v_ref = finite_array(velocity_ned, "setpoint velocity_ned", (self.n_vehicles, 3))
        a_ref = finite_array(acceleration_ned, "setpoint acceleration_ned", (self.n_vehicles, 3))
        att = x[:, ATT]
        if yaw_rad is None:
            if self._yaw_hold is None:
                self._yaw_hold = att[:, 2].copy()
            yaw_d = self._yaw_hold
        else:
            yaw_d = finite_array(yaw_rad, "setpoint yaw_rad", (self.n_vehicles,))
            self._yaw_hold = yaw_d.copy()
        ts = g.dt

        # 1. outer loop: desired next velocity from the linear design (eq. 4.14, per axis)
        e_p = x[:, POS] - p_ref
        e_v = x[:, VEL] - v_ref
        e_v_next = (
            self._row_v[:, 0] * self._integral + self._row_v[:, 1] * e_p + self._row_v[:, 2] * e_v
        )
        v_d = v_ref + ts * a_ref + e_v_next
        # 2. invert the translational rows (eq. 4.21): f/m = (v_d - lambda0) / (Ts)
        v = x[:, VEL]
        lambda0_v = v + ts * (-self._kd_m * v)
        lambda0_v[:, 2] += ts * self._gravity
        a_thr = (v_d - lambda0_v) / ts  # thrust acceleration, NED
        # 3. tilt limit (keep the vertical part) and collective
        up = np.maximum(-a_thr[:, 2], g.min_up_accel_m_s2)
        horiz = a_thr[:, :2]
        h_norm = np.hypot(horiz[:, 0], horiz[:, 1])
        h_max = np.minimum(up * math.tan(g.tilt_max_rad), g.max_accel_xy_m_s2)
        tilt_limited = h_norm > h_max
        scale = np.where(tilt_limited, h_max / np.maximum(h_norm, 1e-12), 1.0)
        a_thr = np.column_stack([horiz * scale[:, None], -up])
        sphi, cphi = np.sin(att[:, 0]), np.cos(att[:, 0])
        sth, cth = np.sin(att[:, 1]), np.cos(att[:, 1])
        spsi, cpsi = np.sin(att[:, 2]), np.cos(att[:, 2])
        b3 = np.column_stack(
            [cpsi * sth * cphi + spsi * sphi, spsi * sth * cphi - cpsi * sphi, cth * cphi]
        )
        thrust = self.params.mass_kg * np.maximum(-(a_thr * b3).sum(axis=1), 0.0)
        # desired attitude: body z along -a_thr, at the desired yaw (ZYX)
        z_d = -a_thr / np.linalg.norm(a_thr, axis=1)[:, None]
        cy, sy = np.cos(yaw_d), np.sin(yaw_d)
        zx = cy * z_d[:, 0] + sy * z_d[:, 1]
        zy = -sy * z_d[:, 0] + cy * z_d[:, 1]
        phi_d = np.arcsin(np.clip(-zy, -1.0, 1.0))
        theta_d = np.arctan2(zx, z_d[:, 2])
        att_d = np.column_stack([phi_d, theta_d, yaw_d])

        # 4. inner loop: desired next Euler rates, then body rates through (5.16)
        w = x[:, RATE]
        tth = sth / cth
        euler_rate = np.column_stack(
            [
                w[:, 0] + (w[:, 1] * sphi + w[:, 2] * cphi) * tth,
                w[:, 1] * cphi - w[:, 2] * sphi,
                (w[:, 1] * sphi + w[:, 2] * cphi) / cth,
            ]
        )
        e_att = _wrap(att - att_d)
        eta_rate_d = self._row_rate[:, 0] * e_att + self._row_rate[:, 1] * euler_rate
        # w = W^-1 eta_dot, with W of (5.16): invert its rows explicitly
        p_d = eta_rate_d[:, 0] - sth * eta_rate_d[:, 2]
        q_d = cphi * eta_rate_d[:, 1] + sphi * cth * eta_rate_d[:, 2]
        r_d = -sphi * eta_rate_d[:, 1] + cphi * cth * eta_rate_d[:, 2]
        w_d = np.column_stack([p_d, q_d, r_d])
        # 5. invert the rate rows: w(k+1) = lambda0 + lambda1 tau (Euler's equation, 5.10)
        inertia = self._inertia
        iw = w * inertia
        gyro = np.cross(w, iw)  # w x I w
        lambda0_w = w - ts * gyro / inertia
        lambda1_w = np.broadcast_to(ts / inertia, w.shape)
        tau = (w_d - lambda0_w) / lambda1_w
        # 6. allocation with torque priority
        wrench = np.column_stack([thrust, tau])
        alloc = self.allocator.allocate(wrench)

        # integral of the position error, frozen while the outer loop is saturated
        frozen = (tilt_limited | alloc.saturated)[:, None]
        new_int = np.clip(self._integral + ts * e_p, -g.integral_limit_m_s, g.integral_limit_m_s)
        self._integral = np.where(frozen, self._integral, new_int)
        self.last = CascadeStep(
            v_desired=v_d,
            thrust_accel=a_thr,
            attitude_desired=att_d,
            rate_desired=w_d,
            lambda0_rate=lambda0_w,
            lambda1_rate=np.array(lambda1_w),
            wrench=wrench,
            allocation=alloc,
            tilt_limited=tilt_limited,
        )
        return alloc.u
