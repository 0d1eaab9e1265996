"""Two strong baselines for the U-state-space cascade: geometric SE(3) and INDI (benchmarks).

Both have the project's controller signature, ``step(state, setpoint, dt) -> u`` (4 squared
motor voltages, V^2) and ``reset()``, take the 12-state [x y z vx vy vz phi theta psi p q r]
(NED / FRD, ZYX Euler angles) and a ``PositionSetpointNed``, are built from the parameters
the controller *believes*, and command the motors through the cascade's own torque-priority
allocation (``TorquePriorityAllocator``), so only the control law differs. They live in
``bench/``; nothing in ``uautopilot/`` uses them.

1. :class:`Se3Controller`: Lee, Leok and McClamroch, "Geometric tracking control of a
   quadrotor UAV on SE(3)" (CDC 2010), eqs. (15)-(16) in NED / FRD (thrust along -b3), with
   an integral of the position error and the linear drag's feed-forward (RotorPy's
   ``SE3Control`` plus those two terms):
   T = m (a_ref - k_p e_p - k_v e_v - k_i int e_p - g e3) + k_d v (the thrust vector, N),
   b3_d = -T / |T|, b1_d from the yaw; f = -T . b3 (the collective on the current axis);
   M = J (-k_R e_R - k_W e_W) + W x J W, e_R = vee(R_d^T R - R^T R_d) / 2, e_W = W (W_d = 0).
2. :class:`IndiController`: incremental nonlinear dynamic inversion, Tal and Karaman,
   "Accurate tracking of aggressive quadrotor trajectories using incremental nonlinear
   dynamic inversion and differential flatness" (IEEE TCST 2021), eqs. (24)-(31): the
   thrust vector and torque are increments on what the vehicle is measured to do, so drag,
   wind and a wrong mass or inertia need no model:
   tau_c = tau_f + (a_des - a_f), a_des = a_ref - k_p e_p - k_v e_v (the specific thrust
   vector); M_c = M_f + J (alpha_des - dW_f), alpha_des = -k_R e_R - k_W e_W.
   a_f is the filtered accelerometer (the simulator's sensor model, ``hil.messages``: the
   specific force of the velocity's finite difference, rotated back to NED with g added),
   dW_f the filtered derivative of the gyro (the body rates), tau_f and M_f the thrust vector
   and torque of the filtered motor commands (the commands this controller gave: the motors
   are not measured; with a motor lag the increment is taken from a command the rotors have
   not reached). All four through the same second-order Butterworth low-pass, so they are
   in step (the paper's point).

Gains (:class:`GeometricGains`): the cascade's bandwidths, exactly. With its inversions the
cascade's per-axis error dynamics are e(k+1) = A_d e(k) (``QuadrotorCascade.design_*``); the
velocity row of A_d over [integral, position, velocity] is [-Ts k_i, -Ts k_p, 1 - Ts k_v]
for the acceleration law a = a_ref - k_p e_p - k_v e_v - k_i int e_p, and the rate row over
[angle, rate] is [-Ts k_R, 1 - Ts k_W] for alpha = -k_R e - k_W e_W, so
``GeometricGains.from_cascade`` reads k_p, k_v, k_i, k_R, k_W off the cascade's designs (at
the defaults: k_p 16.95 1/s^2, k_v 6.77 1/s, k_i 13.95 1/s^3; roll / pitch k_R 190.1 1/s^2,
k_W 25.0 1/s; yaw k_R 29.4, k_W 9.92). SE(3) on the same plant then has the cascade's poles
for small errors; INDI has the same P/D gains and no integral (its incremental form removes
steady disturbances itself: Tal and Karaman fly without one). Neither has a tilt or
acceleration limit (Lee's and Tal's laws have none); the allocation's saturation is their
only limit, reported as the cascade's is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavlink_bridge.hil.messages import specific_force_body
from uautopilot.errors import InvalidInputError
from uautopilot.frames import rotation_body_to_ned
from uautopilot.vehicles.quadrotor.allocation import Allocation, TorquePriorityAllocator
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.vehicles.quadrotor.dynamics import ATT, POS, PSI, RATE, VEL, allocation_matrix
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

__all__ = ["GeometricGains", "IndiController", "Se3Controller"]

_E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class GeometricGains:
    """Gains of the SE(3) and INDI laws (module docstring); ``from_cascade`` gives the defaults.

    k_p (1/s^2), k_v (1/s), k_i (1/s^3): position, velocity, integral, (x/y, z). k_r (1/s^2),
    k_w (1/s): attitude and rate, (roll/pitch, yaw). integral_limit_m_s: per axis clamp of the
    integral of the position error (the cascade's). filter_hz: the INDI low-pass cutoff.
    """

    dt: float = 0.004
    k_p: tuple[float, float] = (16.948, 16.948)
    k_v: tuple[float, float] = (6.772, 6.772)
    k_i: tuple[float, float] = (13.951, 13.951)
    k_r: tuple[float, float] = (190.06, 29.406)
    k_w: tuple[float, float] = (24.998, 9.920)
    integral_limit_m_s: float = 2.0
    filter_hz: float = 30.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise InvalidInputError(f"GeometricGains.dt = {self.dt}: give the period in s")
        if not 0.0 < self.filter_hz < 0.5 / self.dt:
            raise InvalidInputError(
                f"GeometricGains.filter_hz = {self.filter_hz}: give a cutoff between 0 and "
                f"the Nyquist frequency {0.5 / self.dt:g} Hz"
            )

    @classmethod
    def from_cascade(cls, gains: CascadeGains | None = None, **overrides) -> GeometricGains:
        """The gains with the cascade's closed-loop error dynamics (module docstring)."""
        cascade = QuadrotorCascade(THESIS_QUADROTOR, gains)
        k = cascade.constants
        ts = k.ts

        def outer(row):
            return -row[1] / ts, (1.0 - row[2]) / ts, -row[0] / ts

        def inner(row):
            return -row[0] / ts, (1.0 - row[1]) / ts

        (pxy, vxy, ixy), (pz, vz, iz) = outer(k.row_xy), outer(k.row_z)
        (rrp, wrp), (ry, wy) = inner(k.row_att), inner(k.row_yaw)
        values = {
            "dt": ts,
            "k_p": (pxy, pz),
            "k_v": (vxy, vz),
            "k_i": (ixy, iz),
            "k_r": (rrp, ry),
            "k_w": (wrp, wy),
            "integral_limit_m_s": cascade.gains.integral_limit_m_s,
        }
        values.update(overrides)
        return cls(**values)


@dataclass(frozen=True)
class GeometricStep:
    """What the latest step did: the allocation (for the flight record's saturation flag)."""

    allocation: Allocation


def _check(state, setpoint, dt: float, design_dt: float, who: str) -> np.ndarray:
    if not isinstance(setpoint, PositionSetpointNed):
        raise InvalidInputError(
            f"setpoint: {type(setpoint).__name__} given, a PositionSetpointNed expected"
        )
    if abs(float(dt) - design_dt) > 1e-9 * design_dt:
        raise InvalidInputError(
            f"dt = {dt} s but the {who} was designed for {design_dt} s; run it at its design "
            "period or build GeometricGains(dt=...)"
        )
    x = np.asarray(state, dtype=float)
    if x.shape != (12,) or not np.all(np.isfinite(x)):
        raise InvalidInputError(f"state: give a finite (12,) state, got shape {x.shape}")
    return x


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (np.cross costs ~0.45 ms a call here, over half the step's time)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _vee_attitude_error(r: np.ndarray, r_d: np.ndarray) -> np.ndarray:
    """e_R = vee(R_d^T R - R^T R_d) / 2 (Lee et al. eq. 10)."""
    m = r_d.T @ r - r.T @ r_d
    return 0.5 * np.array([m[2, 1], m[0, 2], m[1, 0]])


def _desired_rotation(thrust_ned: np.ndarray, yaw: float) -> np.ndarray:
    """R_d with body z along -thrust and body x in the vertical plane of ``yaw`` (Lee eq. 15;
    the ZYX attitude of that thrust and yaw, as the cascade's)."""
    norm = float(np.linalg.norm(thrust_ned))
    b3 = _E3.copy() if norm < 1e-9 else -thrust_ned / norm
    b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = _cross(b3, b1c)
    n2 = float(np.linalg.norm(b2))
    if n2 < 1e-9:  # thrust horizontal along the heading: keep body y horizontal
        b2 = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    else:
        b2 /= n2
    return np.column_stack([_cross(b2, b3), b2, b3])


class _YawHold:
    def __init__(self) -> None:
        self.value: float | None = None

    def __call__(self, setpoint: PositionSetpointNed, x: np.ndarray) -> float:
        if setpoint.yaw_rad is not None:
            self.value = setpoint.yaw_rad
        elif self.value is None:
            self.value = float(x[PSI])
        return self.value


class _GeometricBase:
    """What both laws share: parameters, gains, the attitude loop, the allocation."""

    who = "geometric controller"

    def __init__(self, params: QuadrotorParams, gains: GeometricGains | None) -> None:
        if not isinstance(params, QuadrotorParams):
            raise InvalidInputError(
                f"params: {type(params).__name__} given, a QuadrotorParams expected"
            )
        self.params = params
        self.gains = gains if gains is not None else GeometricGains.from_cascade()
        g = self.gains
        self.allocator = TorquePriorityAllocator(params)
        self._inertia = np.asarray(params.inertia_kg_m2, dtype=float)
        self._k_p = np.array([g.k_p[0], g.k_p[0], g.k_p[1]])
        self._k_v = np.array([g.k_v[0], g.k_v[0], g.k_v[1]])
        self._k_i = np.array([g.k_i[0], g.k_i[0], g.k_i[1]])
        self._k_r = np.array([g.k_r[0], g.k_r[0], g.k_r[1]])
        self._k_w = np.array([g.k_w[0], g.k_w[0], g.k_w[1]])
        self.last: GeometricStep | None = None
        self._yaw = _YawHold()

    #: (tilt, horizontal acceleration) limit flags: neither law has these limits
    last_limits = (None, None)

    def _references(self, setpoint: PositionSetpointNed):
        v = np.zeros(3) if setpoint.velocity_ned is None else setpoint.velocity_ned
        a = np.zeros(3) if setpoint.acceleration_ned is None else setpoint.acceleration_ned
        return setpoint.position_ned, v, a

    def _alpha(self, r: np.ndarray, r_d: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The desired angular acceleration -k_R e_R - k_W e_W (W_d = 0, as RotorPy)."""
        return -self._k_r * _vee_attitude_error(r, r_d) - self._k_w * w

    def _allocate(self, thrust_n: float, torque: np.ndarray) -> np.ndarray:
        wrench = np.array([max(thrust_n, 0.0), *torque])
        alloc = self.allocator.allocate(wrench)
        self.last = GeometricStep(alloc)
        return np.asarray(alloc.u, dtype=float)


class Se3Controller(_GeometricBase):
    """Lee et al.'s SE(3) law with integral and drag feed-forward (module docstring)."""

    who = "SE(3) controller"

    def __init__(
        self, params: QuadrotorParams = THESIS_QUADROTOR, gains: GeometricGains | None = None
    ) -> None:
        super().__init__(params, gains)
        self._m = params.mass_kg
        self._kd = params.linear_drag_kg_s
        self._g = params.gravity_m_s2
        self.reset()

    def reset(self) -> None:
        self._integral = np.zeros(3)
        self._yaw = _YawHold()

    def step(self, state, setpoint: PositionSetpointNed, dt: float) -> np.ndarray:
        x = _check(state, setpoint, dt, self.gains.dt, self.who)
        p_ref, v_ref, a_ref = self._references(setpoint)
        e_p, e_v = x[POS] - p_ref, x[VEL] - v_ref
        a_des = a_ref - self._k_p * e_p - self._k_v * e_v - self._k_i * self._integral
        thrust = self._m * (a_des - self._g * _E3) + self._kd * x[VEL]  # NED force vector, N
        r = rotation_body_to_ned(x[ATT])
        r_d = _desired_rotation(thrust, self._yaw(setpoint, x))
        collective = -float(thrust @ r[:, 2])
        w = x[RATE]
        torque = self._inertia * self._alpha(r, r_d, w) + _cross(w, self._inertia * w)
        u = self._allocate(collective, torque)
        lim = self.gains.integral_limit_m_s
        if not bool(np.any(self.last.allocation.saturated)):  # anti-windup: freeze
            self._integral = np.clip(self._integral + self.gains.dt * e_p, -lim, lim)
        return u


class _Butterworth2:
    """Second-order Butterworth low-pass (bilinear transform, prewarped), on vectors."""

    def __init__(self, cutoff_hz: float, dt: float, size: int) -> None:
        k = math.tan(math.pi * cutoff_hz * dt)
        q = math.sqrt(2.0)
        norm = 1.0 / (1.0 + q * k + k * k)
        self.b = (k * k * norm, 2.0 * k * k * norm, k * k * norm)
        self.a = (2.0 * (k * k - 1.0) * norm, (1.0 - q * k + k * k) * norm)
        self.size = size
        self.reset(None)

    def reset(self, value: np.ndarray | None) -> None:
        v = np.zeros(self.size) if value is None else np.array(value, dtype=float)
        self._x1, self._x2, self._y1, self._y2 = v.copy(), v.copy(), v.copy(), v.copy()
        self.started = value is not None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self.started:
            self.reset(x)
        b0, b1, b2 = self.b
        a1, a2 = self.a
        y = b0 * x + b1 * self._x1 + b2 * self._x2 - a1 * self._y1 - a2 * self._y2
        self._x2, self._x1 = self._x1, x.copy()
        self._y2, self._y1 = self._y1, y
        return y


class IndiController(_GeometricBase):
    """Tal and Karaman's INDI from the accelerometer and gyro (module docstring)."""

    who = "INDI controller"

    def __init__(
        self, params: QuadrotorParams = THESIS_QUADROTOR, gains: GeometricGains | None = None
    ) -> None:
        super().__init__(params, gains)
        self._m = params.mass_kg
        self._g = params.gravity_m_s2
        self._mix = allocation_matrix(params)  # u -> [T, tau]
        self.reset()

    def reset(self) -> None:
        g = self.gains
        self._yaw = _YawHold()
        self._prev: np.ndarray | None = None  # the previous state (the sensors' differences)
        self._u_prev: np.ndarray | None = None
        # [a (3), dW (3), specific thrust vector (3), torque (3)], filtered together
        self._filter = _Butterworth2(g.filter_hz, g.dt, 12)

    def step(self, state, setpoint: PositionSetpointNed, dt: float) -> np.ndarray:
        x = _check(state, setpoint, dt, self.gains.dt, self.who)
        ts = self.gains.dt
        r = rotation_body_to_ned(x[ATT])
        w = x[RATE]
        p_ref, v_ref, a_ref = self._references(setpoint)
        a_des = a_ref - self._k_p * (x[POS] - p_ref) - self._k_v * (x[VEL] - v_ref)
        if self._prev is None:  # first step: no increment to take; hover-like inversion
            raw = np.concatenate([a_des, np.zeros(3), a_des - self._g * _E3, np.zeros(3)])
        else:
            # the accelerometer as the simulator link models it: the specific force of the
            # velocity's finite difference, in the body frame; back to NED with gravity
            f_body = specific_force_body(x, (x[VEL] - self._prev[VEL]) / ts, self._g)
            accel = r @ np.asarray(f_body) + self._g * _E3
            gyro_dot = (w - self._prev[RATE]) / ts
            wrench = self._mix @ self._u_prev  # what the last command asked of the rotors
            tau = -wrench[0] / self._m * r[:, 2]  # its specific thrust vector, NED
            raw = np.concatenate([accel, gyro_dot, tau, wrench[1:]])
        filt = self._filter(raw)
        a_f, dw_f, tau_f, m_f = filt[0:3], filt[3:6], filt[6:9], filt[9:12]
        tau_c = tau_f + (a_des - a_f)  # Tal & Karaman eq. (27): the specific thrust vector
        r_d = _desired_rotation(tau_c, self._yaw(setpoint, x))
        collective = -self._m * float(tau_c @ r[:, 2])
        alpha = self._alpha(r, r_d, w)
        if self._prev is None:
            torque = self._inertia * alpha + _cross(w, self._inertia * w)
        else:
            torque = m_f + self._inertia * (alpha - dw_f)  # eq. (31)
        u = self._allocate(collective, torque)
        self._prev = x.copy()
        self._u_prev = u.copy()
        return u
