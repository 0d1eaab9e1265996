"""Quadrotor flight controller: a U-state-space cascade designed by LQR at hover.

docs/thesis.md §5.6 ("the outer loop"): the thesis leaves the position loop vague; this is the
cascade that keeps to the U-state-space idea (thesis eqs. 4.14, 4.20-4.21) at every level:

1. Outer loop, per axis: a linear design (dlqr on the error state [integral of position error,
   position error, velocity error], a discrete double integrator with integral action) says what
   the velocity should be at the next sample, v_d(k+1) = v_ref(k+1) + [A_d e(k)]_v.
2. Invert the translational rows of the Euler-discretised (5.17) for the thrust vector:
   v(k+1) = lambda0 + lambda1 f with lambda0 = v + Ts (g e3 - (kd/m) v), lambda1 = Ts / m, so
   f/m = (v_d - v)/Ts + (kd/m) v - g e3 (NED, f is the thrust force; eq. 4.21 row by row),
   with lambda0 corrected by the disturbance estimate d, the measured minus the modelled
   acceleration, low-pass filtered (:mod:`uautopilot.vehicles.quadrotor.disturbance`; it
   enters ``cascade_kernel`` through the reference's acceleration and jerk slots).
3. Collective from f projected on the current thrust axis; desired roll and pitch from the
   direction of f at the current yaw (ZYX; the yaw loop turns to the desired yaw apart, so a
   yaw error does not turn the thrust), and their feed-forward rates from the reference's
   jerk (differential flatness) and the yaw frame's turn. Where f is out of bounds (tilt beyond
   MPC_TILTMAX_AIR, or more thrust than the rotors give) the vertical row keeps its value and
   the horizontal rows get the admissible value nearest theirs, in their direction (PX4's
   vertical-priority thrust limiting; see ``cascade_kernel``).
4. Inner loop, per axis: dlqr on [Euler angle error, Euler rate] gives the desired Euler rates at
   the next sample; the kinematics (5.16) turn them into desired body rates w_d(k+1).
5. Invert the rate rows of (5.17) (Euler's equation): w(k+1) = w + Ts I^-1 (tau - w x I w), so
   tau = I (w_d - w)/Ts + w x I w.
6. Exact 4x4 allocation and torque-priority saturation into [0, 100] V^2
   (:mod:`uautopilot.vehicles.quadrotor.allocation`).

Drag, gravity and the gyroscopic terms are cancelled by the inversion, so the linear designs are
on the ideal double integrators (the point of the U-model: linear design, nonlinear inversion).
The control law is written once, ``cascade_kernel``: plain arithmetic on per-axis components
and the operations of a :class:`~uautopilot.vehicles.quadrotor.kernel_ops.KernelOps` namespace (in
the
style of ``dynamics.state_rates``). ``step`` runs it on Python floats for one vehicle (numpy
calls on 3-element arrays cost far more than the arithmetic); ``step_batch`` runs it on rows of
N vehicles (every array of the public API has a leading vehicle axis). Nothing loops over
vehicles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.frames import wrap_angle
from uautopilot.methods.design import LinearDesign, lqr
from uautopilot.methods.internal_dynamics import (
    DesignCheck,
    OperatingPoint,
    check_design,
    require_stable,
)
from uautopilot.validate import finite_array
from uautopilot.vehicles.quadrotor.allocation import (
    Allocation,
    AllocationConstants,
    TorquePriorityAllocator,
    allocate_kernel,
)
from uautopilot.vehicles.quadrotor.disturbance import (
    AccelDisturbanceEstimator,
    DisturbanceConstants,
    feed_forward,
)
from uautopilot.vehicles.quadrotor.dynamics import N_STATE, PSI, thrust_axis
from uautopilot.vehicles.quadrotor.kernel_ops import ARRAY_OPS, FLOAT_OPS, KernelOps
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

_ZERO3 = [0.0, 0.0, 0.0]


@dataclass(frozen=True)
class CascadeGains:
    """Design weights and limits of the cascade (defaults fly the thesis vehicle well).

    The LQR weights are for the discrete designs at ``dt``: Q over [integral (m s), position
    (m), velocity (m/s)] with R on acceleration (m/s^2) for the outer loop, Q over [angle
    (rad), Euler rate (rad/s)] with R on angular acceleration for the inner loop.

    Limits: the only limits on the thrust vector are the tilt (``tilt_max_rad``, PX4's
    MPC_TILTMAX_AIR, 45 deg) and the rotors' total thrust (from the vehicle's parameters). The
    acceleration limits are the reference's (the navigator's MPC_ACC_HOR, MPC_JERK_AUTO), as in
    PX4: a limit on the controller's acceleration would also cut what it needs to cancel drag
    and wind (the 8 m/s^2 limit this controller had bound in 56 % of the steps of a 5 m/s
    circle in 5 m/s wind, RMS error 0.73 m against 0.066 m without it, 0.044 m with the jerk
    feed-forward too; ``bench/bench_cascade_limits.py``).

    Anti-windup of the position-error integral (it is there for steady offsets: wind, mass,
    thrust mismatch): frozen while the thrust vector or the allocation is limited; the error
    it integrates is clipped to ``integral_error_band_m``; and it does not integrate while an
    axis's velocity error exceeds ``integral_velocity_band_m_s`` (a transient, not an offset).
    45 deg recovery 1 m above / below a hold point to |error| < 2 cm: 2.97 / 3.38 s without
    the two bands, 1.48 / 1.28 s with them (same limits).

    Disturbance estimate (:mod:`uautopilot.vehicles.quadrotor.disturbance`): the measured
    minus the modelled acceleration, first-order low-pass at ``disturbance_cutoff_hz`` (None:
    no estimate, the integrator alone), each component within +/- ``disturbance_limit_m_s2``,
    added to the inverted rows' lambda0.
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
    tilt_max_rad: float = math.radians(45.0)  # PX4 MPC_TILTMAX_AIR default
    min_up_accel_m_s2: float = 1.0  # keep some upward thrust while tilting
    integral_limit_m_s: float = 2.0  # per axis, |integral of position error|
    integral_error_band_m: float = 0.2  # per axis, the error integrated is clipped to this
    integral_velocity_band_m_s: float = 0.3  # no integration while |velocity error| exceeds it
    disturbance_cutoff_hz: float | None = 8.0  # the disturbance estimate's low-pass; None: off
    disturbance_limit_m_s2: float = 10.0  # per axis, |disturbance estimate|

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise InvalidInputError(f"CascadeGains.dt = {self.dt}: give the control period in s")
        if not 0.0 < self.tilt_max_rad < math.radians(89.0):
            raise InvalidInputError(
                f"CascadeGains.tilt_max_rad = {self.tilt_max_rad}: must be in (0, 89 deg)"
            )
        if not (math.isfinite(self.min_up_accel_m_s2) and self.min_up_accel_m_s2 > 0.0):
            raise InvalidInputError(
                f"CascadeGains.min_up_accel_m_s2 = {self.min_up_accel_m_s2}: must be > 0 "
                "(the thrust direction, hence the desired attitude, is undefined at zero thrust)"
            )
        for name in (
            "integral_limit_m_s",
            "integral_error_band_m",
            "integral_velocity_band_m_s",
            "disturbance_limit_m_s2",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InvalidInputError(f"CascadeGains.{name} = {value}: must be finite and >= 0")


def _axis_design(q: tuple[float, ...], r: float, dt: float, integral: bool) -> LinearDesign:
    """dlqr on the discrete double integrator [(integral,) position, velocity]."""
    if integral:
        g = np.array([[1.0, dt, 0.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        h = np.array([[0.0], [0.0], [dt]])
    else:
        g = np.array([[1.0, dt], [0.0, 1.0]])
        h = np.array([[0.0], [dt]])
    return lqr(g, h, np.diag(q), np.array([[r]]), dt=dt)


#: The axis designs' states and the row each inverts (docs/thesis.md §4.4).
_OUTER_STATES = ("integral", "position", "velocity")
_INNER_STATES = ("angle", "rate")


def _check_axes(cascade: QuadrotorCascade) -> DesignCheck:
    """Zero dynamics and loop of each axis design on its own model (the inversions cancel
    drag, gravity, the thrust direction and the gyroscopic terms exactly, so these linear
    axis models hold at every attitude the cascade flies). Changes nothing in the loop."""
    reports = []
    for label, design, names, row in (
        ("x/y velocity", cascade.design_xy, _OUTER_STATES, 2),
        ("z velocity", cascade.design_z, _OUTER_STATES, 2),
        ("roll/pitch rate", cascade.design_att, _INNER_STATES, 1),
        ("yaw rate", cascade.design_yaw, _INNER_STATES, 1),
    ):
        assert design.G is not None and design.H is not None
        point = OperatingPoint(label, design.G, design.H)
        reports.append(check_design(point, (row,), design.A_d, state_names=names))
    return DesignCheck(tuple(reports))


@dataclass(frozen=True)
class CascadeStep:
    """What the controller did this step (the U-state-space internals, for dashboards).

    v_desired: desired next velocity v_d(k+1) (N, 3); thrust_accel: f/m (N, 3) from the
    inverted translational rows; attitude_desired (N, 3): the desired roll and pitch (at the
    current yaw) and the desired yaw; rate_desired w_d(k+1) (N, 3);
    lambda0_rate, lambda1_rate: the rate rows w(k+1) = lambda0 + lambda1 tau (N, 3) each
    (lambda1 diagonal: Ts / I); wrench: [T, tau] requested (N, 4); allocation: before and
    after saturation; tilt_limited: the tilt or thrust limit cut the horizontal thrust.
    tilt_bound, accel_bound: which limit the horizontal thrust demand exceeded, the tilt (the
    demand's direction beyond tilt_max_rad) or the horizontal acceleration the rotors' total
    thrust leaves beside the vertical row (either or both when tilt_limited).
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
    tilt_bound: np.ndarray
    accel_bound: np.ndarray


@dataclass(frozen=True, slots=True)
class CascadeConstants:
    """Everything ``cascade_kernel`` reads, as floats (built once per controller).

    row_xy, row_z: the velocity row of the outer-loop A_d, [integral, position, velocity] ->
    velocity error at the next sample (x and y share row_xy). row_att, row_yaw: the Euler-rate
    row of the inner-loop A_d, [angle, Euler rate] -> Euler rate at the next sample (roll and
    pitch share row_att). lambda1_rate: Ts / I per body axis. max_thrust_accel: the rotors'
    total thrust at u_max over the mass (m/s^2).
    """

    ts: float
    mass: float
    kd_over_m: float
    gravity: float
    row_xy: tuple[float, float, float]
    row_z: tuple[float, float, float]
    row_att: tuple[float, float]
    row_yaw: tuple[float, float]
    inertia: tuple[float, float, float]
    lambda1_rate: tuple[float, float, float]
    tan_tilt_max: float
    min_up_accel: float
    max_thrust_accel: float
    integral_limit: float
    integral_band: float
    integral_velocity_band: float
    allocation: AllocationConstants


def cascade_kernel(s, ref, integral, yaw_d, k: CascadeConstants, ops: KernelOps):
    """One control period of the cascade for one vehicle (floats) or N (rows), steps 1-6.

    s: the 12 state components; ref: 12 components [position (3), feed-forward velocity (3),
    feed-forward acceleration (3), feed-forward jerk (3)] of the setpoint; integral: the 3
    components of the integral of the position error; yaw_d: the desired yaw. With
    ``FLOAT_OPS`` every component is a float, with ``ARRAY_OPS`` a row of N vehicles.

    Returns (v_d, a_thr, att_d, w_d, lambda0_w, wrench, allocation, tilt_limited,
    new_integral, (tilt_bound, accel_bound)), each a tuple of components (3, or 4 for the
    wrench) except ``allocation``, the ``allocate_kernel`` result, and the flags (which limit
    the horizontal demand exceeded: the tilt, the horizontal acceleration; the metrics' limit
    shares). No validation: callers check
    the inputs are finite and the wrench too (``allocate_kernel`` expects a finite one).
    """
    x, y, z, vx, vy, vz, phi, theta, psi, p, q, r = s
    (
        px_ref,
        py_ref,
        pz_ref,
        vx_ref,
        vy_ref,
        vz_ref,
        ax_ref,
        ay_ref,
        az_ref,
        jx_ref,
        jy_ref,
        jz_ref,
    ) = ref
    ix, iy, iz = integral
    ts = k.ts
    mn, mx = ops.minimum, ops.maximum

    # 1. outer loop: desired next velocity from the linear design (eq. 4.14, per axis)
    ex, ey, ez = x - px_ref, y - py_ref, z - pz_ref
    ci, cp, cv = k.row_xy
    zi, zp, zv = k.row_z
    vdx = vx_ref + ts * ax_ref + (ci * ix + cp * ex + cv * (vx - vx_ref))
    vdy = vy_ref + ts * ay_ref + (ci * iy + cp * ey + cv * (vy - vy_ref))
    vdz = vz_ref + ts * az_ref + (zi * iz + zp * ez + zv * (vz - vz_ref))
    # 2. invert the translational rows (eq. 4.21): v(k+1) = lambda0 + (Ts) f/m, with
    #    lambda0 = v + Ts (g e3 - (kd/m) v), so f/m = (v_d - lambda0) / Ts
    kdm = k.kd_over_m
    atx = (vdx - (vx + ts * (-kdm * vx))) / ts
    aty = (vdy - (vy + ts * (-kdm * vy))) / ts
    atz = (vdz - (vz + ts * (-kdm * vz) + ts * k.gravity)) / ts
    # 3. the thrust vector within its bounds, then the collective. The thesis's root choice
    #    within bounds (docs/thesis.md §2.1, eqs. 2.7-2.9: with no solution in bounds, the input
    #    in bounds with the least |p(u)|, i.e. nearest the desired next state), taken row block
    #    by row block in priority order (PX4's vertical-priority thrust limiting): the vertical
    #    row first (kept, within [min_up_accel, max_thrust_accel]), then the horizontal rows
    #    within the disk the tilt limit and the remaining thrust leave, where the point nearest
    #    the demand is the demand scaled down in its own direction.
    amax = k.max_thrust_accel
    up = mn(mx(-atz, k.min_up_accel), amax)
    h_norm = ops.hypot(atx, aty)
    h_tilt = up * k.tan_tilt_max
    h_thrust = ops.sqrt(mx(amax * amax - up * up, 0.0))
    h_max = mn(h_tilt, h_thrust)
    tilt_limited = h_norm > h_max
    scale = ops.where(tilt_limited, h_max / mx(h_norm, 1e-12), 1.0)
    atx, aty, atz = atx * scale, aty * scale, -up
    sphi, cphi = ops.sin(phi), ops.cos(phi)
    sth, cth = ops.sin(theta), ops.cos(theta)
    spsi, cpsi = ops.sin(psi), ops.cos(psi)
    b3x, b3y, b3z = thrust_axis(sphi, cphi, sth, cth, spsi, cpsi)
    thrust = k.mass * mx(-(atx * b3x + aty * b3y + atz * b3z), 0.0)
    # desired roll and pitch: body z along -a_thr at the current yaw (ZYX), so the thrust
    # points where the rows ask while the yaw is still turning to yaw_d (at the desired yaw,
    # a yaw error e tilts the thrust e away from its direction: min-snap path with 135 deg
    # yaw turns, 3-D RMS 0.020 m at yaw_d, 0.015 m at the current yaw, 0.013 m with the yaw
    # frame's turn in the rate feed-forward below; PX4's attitude control puts the tilt
    # first in the same way, its reduced attitude)
    norm = ops.sqrt(atx * atx + aty * aty + atz * atz)  # >= min_up_accel > 0
    zdx, zdy, zdz = -atx / norm, -aty / norm, -atz / norm
    cy, sy = cpsi, spsi
    m1, m2 = -sy * zdx + cy * zdy, cy * zdx + sy * zdy
    phi_d = ops.asin(ops.clip(-m1, -1.0, 1.0))
    theta_d = ops.atan2(m2, zdz)
    # feed-forward Euler rates of the desired attitude from the reference's jerk (differential
    # flatness, Mellinger and Kumar, ICRA 2011, section III, their h_omega: the thrust axis
    # turns at dz/dt = -(da - (n . da) n) / |a|, n = a / |a|, with da/dt the rate of the thrust
    # acceleration, here j_ref + (kd/m) a_ref from the inverted rows; the desired yaw rate's
    # share is left out). Zero while the thrust vector is limited (its direction is the
    # limit's).
    dax, day, daz = jx_ref + kdm * ax_ref, jy_ref + kdm * ay_ref, jz_ref + kdm * az_ref
    along = -(zdx * dax + zdy * day + zdz * daz)  # n . da, n = -z_d
    inv = ops.where(tilt_limited, 0.0, 1.0 / norm)
    dzx, dzy, dzz = (
        -(dax + along * zdx) * inv,
        -(day + along * zdy) * inv,
        -(daz + along * zdz) * inv,
    )
    # and the turn of the yaw frame itself at the current Euler yaw rate
    tth = sth / cth
    qs_rc = q * sphi + r * cphi
    psi_rate = qs_rc / cth
    dm1 = -sy * dzx + cy * dzy - psi_rate * m2
    dm2 = cy * dzx + sy * dzy + psi_rate * m1
    phi_d_rate = -dm1 / ops.sqrt(mx(1.0 - m1 * m1, 1e-9))
    theta_d_rate = (zdz * dm2 - m2 * dzz) / mx(m2 * m2 + zdz * zdz, 1e-9)

    # 4. inner loop: desired next Euler rates (the feed-forward rate plus the design's row on
    #    [angle error, Euler rate error]), then body rates through (5.16)
    ra, rr = k.row_att
    ya, yr = k.row_yaw
    eta_x = phi_d_rate + ra * wrap_angle(phi - phi_d) + rr * (p + qs_rc * tth - phi_d_rate)
    eta_y = (
        theta_d_rate + ra * wrap_angle(theta - theta_d) + rr * (q * cphi - r * sphi - theta_d_rate)
    )
    eta_z = ya * wrap_angle(psi - yaw_d) + yr * psi_rate
    # w = W^-1 eta_dot, with W of (5.16): its rows inverted explicitly
    p_d = eta_x - sth * eta_z
    q_d = cphi * eta_y + sphi * cth * eta_z
    r_d = -sphi * eta_y + cphi * cth * eta_z
    # 5. invert the rate rows: w(k+1) = lambda0 + lambda1 tau (Euler's equation, 5.10),
    #    lambda0 = w - Ts I^-1 (w x I w), lambda1 = Ts I^-1
    jx, jy, jz = k.inertia
    hx, hy, hz = p * jx, q * jy, r * jz  # I w
    l0p = p - ts * (q * hz - r * hy) / jx
    l0q = q - ts * (r * hx - p * hz) / jy
    l0r = r - ts * (p * hy - q * hx) / jz
    l1p, l1q, l1r = k.lambda1_rate
    tau_x = (p_d - l0p) / l1p
    tau_y = (q_d - l0q) / l1q
    tau_z = (r_d - l0r) / l1r
    # 6. allocation with torque priority
    alloc = allocate_kernel(thrust, tau_x, tau_y, tau_z, k.allocation, ops)

    # integral of the position error with anti-windup (CascadeGains): frozen while the thrust
    # vector or the allocation is limited, and on an axis in a transient; the error clipped
    frozen = tilt_limited | alloc[2]
    lim, band, vband = k.integral_limit, k.integral_band, k.integral_velocity_band
    clip = ops.clip
    new_integral = (
        ops.where(
            frozen | (abs(vx - vx_ref) > vband),
            ix,
            clip(ix + ts * clip(ex, -band, band), -lim, lim),
        ),
        ops.where(
            frozen | (abs(vy - vy_ref) > vband),
            iy,
            clip(iy + ts * clip(ey, -band, band), -lim, lim),
        ),
        ops.where(
            frozen | (abs(vz - vz_ref) > vband),
            iz,
            clip(iz + ts * clip(ez, -band, band), -lim, lim),
        ),
    )
    return (
        (vdx, vdy, vdz),
        (atx, aty, atz),
        (phi_d, theta_d, yaw_d),
        (p_d, q_d, r_d),
        (l0p, l0q, l0r),
        (thrust, tau_x, tau_y, tau_z),
        alloc,
        tilt_limited,
        new_integral,
        (h_norm > h_tilt, h_norm > h_thrust),
    )


def _non_finite_wrench(vehicle: int) -> InvalidInputError:
    return InvalidInputError(
        f"cascade: the wrench requested for vehicle {vehicle} is NaN or Inf; the state or "
        "setpoint is out of range (pitch at +/- 90 deg, or huge values): check the estimator "
        "or the navigator feeding the controller"
    )


class QuadrotorCascade:
    """The cascade controller: ``step(state, setpoint, dt) -> u`` (4 squared voltages, V^2).

    ``params`` is what the controller believes about the vehicle (the plant may differ).
    ``n_vehicles`` > 1 runs N independent controllers at once through ``step_batch``.
    ``last`` (a :class:`CascadeStep`, arrays with a leading vehicle axis, also for ``step``)
    describes the latest step; it is built when first read.
    """

    def __init__(
        self,
        params: QuadrotorParams = THESIS_QUADROTOR,
        gains: CascadeGains | None = None,
        *,
        n_vehicles: int = 1,
        allow_unstable_internal_dynamics: bool = False,
    ) -> None:
        self.params = params
        self.gains = gains if gains is not None else CascadeGains()
        self.n_vehicles = int(n_vehicles)
        g = self.gains
        self.design_xy = _axis_design(g.q_xy, g.r_xy, g.dt, integral=True)
        self.design_z = _axis_design(g.q_z, g.r_z, g.dt, integral=True)
        self.design_att = _axis_design(g.q_att, g.r_att, g.dt, integral=False)
        self.design_yaw = _axis_design(g.q_yaw, g.r_yaw, g.dt, integral=False)
        #: thesis 4.4 for the four axis loops (the velocity rows and the rate rows inverted)
        self.internal_dynamics: DesignCheck = require_stable(
            _check_axes(self),
            what="QuadrotorCascade",
            allow_unstable=bool(allow_unstable_internal_dynamics),
        )
        self.allocator = TorquePriorityAllocator(params)
        inertia = tuple(float(i) for i in params.inertia_kg_m2)
        self.constants = CascadeConstants(
            ts=float(g.dt),
            mass=float(params.mass_kg),
            kd_over_m=params.linear_drag_kg_s / params.mass_kg,
            gravity=float(params.gravity_m_s2),
            # desired next velocity error: row 2 of A_d over [i, p, v]; Euler rate: row 1
            row_xy=tuple(self.design_xy.A_d[2].tolist()),
            row_z=tuple(self.design_z.A_d[2].tolist()),
            row_att=tuple(self.design_att.A_d[1].tolist()),
            row_yaw=tuple(self.design_yaw.A_d[1].tolist()),
            inertia=inertia,
            lambda1_rate=tuple(g.dt / i for i in inertia),
            tan_tilt_max=math.tan(g.tilt_max_rad),
            min_up_accel=float(g.min_up_accel_m_s2),
            max_thrust_accel=4.0 * params.thrust_per_u * params.u_max_v2 / params.mass_kg,
            integral_limit=float(g.integral_limit_m_s),
            integral_band=float(g.integral_error_band_m),
            integral_velocity_band=float(g.integral_velocity_band_m_s),
            allocation=self.allocator.constants,
        )
        self._lambda1_rows = np.tile(self.constants.lambda1_rate, (self.n_vehicles, 1))
        #: the disturbance estimate (measured minus modelled acceleration), or None: off
        self.disturbance: AccelDisturbanceEstimator | None = (
            None
            if g.disturbance_cutoff_hz is None
            else AccelDisturbanceEstimator(
                DisturbanceConstants.build(
                    params, g.dt, g.disturbance_cutoff_hz, g.disturbance_limit_m_s2
                )
            )
        )
        self._result = None  # the latest cascade_kernel result, floats or rows
        self._result_on_rows = False
        self._last: CascadeStep | None = None  # built from it when ``last`` is read
        self.reset()

    def reset(self) -> None:
        """Forget the integral, the held heading and the disturbance estimate (``last``
        stays)."""
        self._integral = (0.0, 0.0, 0.0)  # floats after step, rows after step_batch
        self._yaw_hold = None  # float after step, (N,) after step_batch, None: not held yet
        self._u_prev = None  # the latest command (the disturbance estimate's input)
        if self.disturbance is not None:
            self.disturbance.reset()

    @property
    def last(self) -> CascadeStep | None:
        """What the latest step did (None before the first)."""
        if self._last is None and self._result is not None:
            self._last = self._build_last()
        return self._last

    @property
    def last_saturated(self) -> bool | None:
        """``bool(np.any(last.allocation.saturated))`` without building ``last`` (None before
        the first step): for loops that record it every period."""
        if self._result is None:
            return None
        saturated = self._result[6][2]
        return bool(saturated.any()) if self._result_on_rows else saturated

    @property
    def last_limits(self) -> tuple[bool, bool] | None:
        """(tilt, horizontal acceleration): did the latest step's horizontal thrust demand
        exceed the tilt limit, the horizontal acceleration the rotors' total thrust leaves
        (any vehicle of a batch)? None before the first
        step. Read each period by the flight record (``QuadrotorStack.limit_flags``)."""
        if self._result is None:
            return None
        tilt, accel = self._result[9]
        if self._result_on_rows:
            return bool(tilt.any()), bool(accel.any())
        return tilt, accel

    def _check_dt(self, dt) -> None:
        g = self.gains
        if abs(dt - g.dt) > 1e-9 * g.dt:
            raise InvalidInputError(
                f"dt = {dt} s but the cascade was designed for {g.dt} s; "
                "run it at its design period or build CascadeGains(dt=...)"
            )

    # --- single vehicle: the project's controller signature -------------------------------

    def step(self, state, setpoint: PositionSetpointNed, dt: float) -> np.ndarray:
        """One control period for one vehicle: state (12,), setpoint, dt = gains.dt."""
        if self.n_vehicles != 1:
            raise InvalidInputError("step: this controller runs N vehicles; call step_batch")
        if not isinstance(setpoint, PositionSetpointNed):
            raise InvalidInputError(
                f"setpoint: {type(setpoint).__name__} given, a PositionSetpointNed expected"
            )
        if type(state) is np.ndarray and state.dtype == np.float64 and state.shape == (N_STATE,):
            s = state.tolist()
        else:
            s = finite_array(state, "state", (N_STATE,)).tolist()
        self._check_dt(dt)
        vel, acc, jerk = setpoint.velocity_ned, setpoint.acceleration_ned, setpoint.jerk_ned
        ref = (
            setpoint.position_ned.tolist()
            + (_ZERO3 if vel is None else vel.tolist())
            + (_ZERO3 if acc is None else acc.tolist())
            + (_ZERO3 if jerk is None else jerk.tolist())
        )
        # one finiteness sweep over every float (the setpoint checked itself when built, but
        # its arrays can be written to since)
        if not math.isfinite(sum(s) + sum(ref)):
            self._refuse_non_finite(state, setpoint)
        if setpoint.yaw_rad is None:
            if self._yaw_hold is None:
                self._yaw_hold = s[PSI]
            yaw_d = self._yaw_hold
            if type(yaw_d) is not float:  # held by step_batch on this one vehicle
                yaw_d = self._yaw_hold = float(np.ravel(yaw_d)[0])
        else:
            yaw_d = self._yaw_hold = setpoint.yaw_rad
        integral = self._integral
        if type(integral[0]) is not float:  # rows of one vehicle, from step_batch
            integral = tuple(float(np.ravel(c)[0]) for c in integral)
        if self.disturbance is not None:
            u_prev = self._u_prev
            if u_prev is not None and type(u_prev[0]) is not float:  # rows, from step_batch
                u_prev = tuple(float(np.ravel(c)[0]) for c in u_prev)
            d = self.disturbance.update_components(s, u_prev, FLOAT_OPS)
            acc, jerk = feed_forward(ref[6:9], ref[9:12], d, self.constants.kd_over_m)
            ref[6:12] = acc + jerk
        result = cascade_kernel(s, ref, integral, yaw_d, self.constants, FLOAT_OPS)
        thrust, tau_x, tau_y, tau_z = result[5]
        if not math.isfinite(thrust + tau_x + tau_y + tau_z):
            raise _non_finite_wrench(0)
        self._integral = result[8]
        self._u_prev = result[6][1]
        self._result, self._result_on_rows, self._last = result, False, None
        return np.array(result[6][1])

    @staticmethod
    def _refuse_non_finite(state, setpoint: PositionSetpointNed) -> None:
        """Raise the error that names the non-finite input (the sum may also just overflow)."""
        finite_array(state, "state", (N_STATE,))
        for name in ("position_ned", "velocity_ned", "acceleration_ned", "jerk_ned"):
            value = getattr(setpoint, name)
            if value is not None:
                finite_array(value, f"setpoint {name}", (3,))

    # --- N vehicles -------------------------------------------------------------------------

    def step_batch(
        self, states, position_ned, velocity_ned, acceleration_ned, yaw_rad, dt, jerk_ned=None
    ):
        """states (N, 12); references (N, 3) (jerk_ned None: zero); yaw_rad (N,) or None
        (hold); returns u (N, 4)."""
        self._check_dt(dt)
        n = self.n_vehicles
        x = finite_array(states, "state", (n, N_STATE))
        p_ref = finite_array(position_ned, "setpoint position_ned", (n, 3))
        v_ref = finite_array(velocity_ned, "setpoint velocity_ned", (n, 3))
        a_ref = finite_array(acceleration_ned, "setpoint acceleration_ned", (n, 3))
        if jerk_ned is None:
            j_ref = np.zeros((n, 3))
        else:
            j_ref = finite_array(jerk_ned, "setpoint jerk_ned", (n, 3))
        s = np.ascontiguousarray(x.T)  # (12, N): one contiguous row per component
        ref = np.concatenate([p_ref.T, v_ref.T, a_ref.T, j_ref.T])  # (12, N)
        if yaw_rad is None:
            if self._yaw_hold is None:
                self._yaw_hold = s[PSI].copy()
            yaw_d = np.broadcast_to(self._yaw_hold, (n,))  # a float if held by step
        else:
            # a copy: the step record refers to it, and the caller may reuse its array
            yaw_d = self._yaw_hold = finite_array(yaw_rad, "setpoint yaw_rad", (n,)).copy()
        if self.disturbance is not None:
            d = self.disturbance.update_components(tuple(s), self._u_prev, ARRAY_OPS)
            acc, jerk = feed_forward(ref[6:9], ref[9:12], d, self.constants.kd_over_m)
            ref[6:9], ref[9:12] = acc, jerk
        with np.errstate(over="ignore", invalid="ignore"):  # a non-finite wrench is refused
            result = cascade_kernel(s, ref, self._integral, yaw_d, self.constants, ARRAY_OPS)
        thrust, tau_x, tau_y, tau_z = result[5]
        bad = ~np.isfinite(thrust + tau_x + tau_y + tau_z)
        if bad.any():
            raise _non_finite_wrench(int(np.argmax(bad)))
        self._integral = result[8]
        self._u_prev = result[6][1]
        self._result, self._result_on_rows, self._last = result, True, None
        return np.stack(result[6][1], axis=1)

    # --- the step record --------------------------------------------------------------------

    def _build_last(self) -> CascadeStep:
        v_d, a_thr, att_d, w_d, l0_w, wrench, alloc, tilt, _, (tilt_bound, accel_bound) = (
            self._result
        )
        u_request, u, saturated, rp_scale, yaw_scale, shifted = alloc
        if self._result_on_rows:
            rows, flags = _stack_rows, np.array
        else:  # one vehicle: the same (1, k) and (1,) shapes as a batch of one
            rows, flags = _one_row, _one_flag
        return CascadeStep(
            v_desired=rows(v_d),
            thrust_accel=rows(a_thr),
            attitude_desired=rows(att_d),
            rate_desired=rows(w_d),
            lambda0_rate=rows(l0_w),
            lambda1_rate=self._lambda1_rows.copy(),
            wrench=rows(wrench),
            allocation=Allocation(
                u_request=rows(u_request),
                u=rows(u),
                saturated=flags(saturated, bool),
                rp_scale=flags(rp_scale, float),
                yaw_scale=flags(yaw_scale, float),
                thrust_shifted=flags(shifted, bool),
            ),
            tilt_limited=flags(tilt, bool),
            tilt_bound=flags(tilt_bound, bool),
            accel_bound=flags(accel_bound, bool),
        )


def _stack_rows(components) -> np.ndarray:
    """(N, k) from k rows of N."""
    return np.stack(components, axis=1)


def _one_row(components) -> np.ndarray:
    """(1, k) from k floats."""
    out = np.empty((1, len(components)))
    out[0] = components
    return out


def _one_flag(value, dtype) -> np.ndarray:
    """(1,) from one float or bool."""
    out = np.empty(1, dtype=dtype)
    out[0] = value
    return out
