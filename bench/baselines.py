"""Two baseline flight controllers the U-state-space cascade is compared against (benchmarks).

Both have the project's controller signature, ``step(state, setpoint, dt) -> u`` (4 squared
motor voltages, V^2) and ``reset()``, take the 12-state [x y z vx vy vz phi theta psi p q r]
(NED / FRD, ZYX Euler angles) and a
:class:`~uautopilot.vehicles.quadrotor.setpoints.PositionSetpointNed`, and
are built from the parameters the controller *believes* (the plant may differ). They are
benchmarks, not product: they live in ``bench/`` and nothing in ``uautopilot/`` uses them.

1. :class:`LinearLqrBaseline` — the textbook linear design: one discrete LQR gain on the full
   12-state hover linearisation, ``u = u_ref - K (x - x_ref)``, and a naive per-motor clamp.
2. :class:`Px4StylePid` — a cascaded PID in the style of PX4's multicopter stack
   (mc_pos_control PositionControl, mc_att_control AttitudeControl, mc_rate_control
   RateControl, control_allocator), with PX4's default gains converted to this vehicle.

Both are meant to be fair baselines: each is tuned to fly the box mission well on the thesis
vehicle (the weights and gains, and why, are in :class:`LqrWeights` and :class:`Px4Gains`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.frames import euler_to_quaternion, wrap_angle
from uautopilot.methods.design import LinearDesign, lqr
from uautopilot.methods.discretise import euler, zoh
from uautopilot.validate import finite_array
from uautopilot.vehicles.quadrotor.dynamics import (
    ATT,
    PHI,
    POS,
    PSI,
    RATE,
    THETA,
    VEL,
    X,
    Y,
    allocation_inverse,
    allocation_matrix,
    hover_input,
    hover_linearisation,
)
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

__all__ = ["LinearLqrBaseline", "LqrWeights", "Px4Gains", "Px4StylePid"]


def _check_inputs(state, setpoint, dt: float, design_dt: float, who: str) -> np.ndarray:
    if not isinstance(setpoint, PositionSetpointNed):
        raise InvalidInputError(
            f"setpoint: {type(setpoint).__name__} given, a PositionSetpointNed expected"
        )
    step = float(finite_array(dt, "dt", ()))
    if abs(step - design_dt) > 1e-9 * design_dt:
        raise InvalidInputError(
            f"dt = {step} s but the {who} was designed for {design_dt} s; run it at its "
            "design period or build its gains with dt=..."
        )
    return finite_array(state, "state", (12,))


def _check_positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
            raise InvalidInputError(f"{owner}.{name} = {value!r}: give a finite number > 0")


# =============================================================================================
# 1. Linear LQR on the hover linearisation
# =============================================================================================


@dataclass(frozen=True)
class LqrWeights:
    """Bryson's-rule weights of the linear LQR: Q_ii = 1 / x_max_i^2, R_jj = 1 / u_max_j^2.

    Each field is the largest deviation from the reference one is willing to see (state) or
    spend (input), in SI units. The defaults were chosen on the thesis vehicle for the box
    mission (20 m legs behind the navigator's carrot) and a 5 m step, measured with
    ``sim.quadrotor`` at 250 Hz:

    - ``position_xy_m`` 1.0 m, ``position_z_m`` 0.25 m: horizontal position is the softest
      state; altitude is held tighter (the collective has plenty of authority, and nothing
      else moves it).
    - ``velocity_xy_m_s`` 1.0 m/s, ``velocity_z_m_s`` 0.5 m/s.
    - ``tilt_rad`` 0.35 rad (20 deg): around where the small-angle linearisation stops being
      accurate.
    - ``yaw_rad`` 0.2 rad; ``rate_xy_rad_s`` 3 rad/s, ``rate_z_rad_s`` 1.5 rad/s.
    - ``input_v2`` 25 V^2 per motor: most of the room between hover (40.9 V^2) and the clamp
      at 0.

    Why not tighter: the LQR is linear, so its tilt request grows with the step. With
    ``position_xy_m`` 0.5 m the box mission is tracked better (cross-track RMS 0.036 m against
    0.059 m) but a 5 m step asks for more than 90 deg of pitch in the linear loop and the
    nonlinear flight diverges; with 1.0 m the 5 m step peaks at ~52 deg of tilt, clamps a motor
    in 0.3 % of the steps and settles to 0.1 m in 4.2 s. With 0.75 m: 66 deg of tilt.

    ``dt``: the control period the gain is designed for (s); ``discretisation``: "zoh"
    (exact, default) or "euler" (the thesis's rule).
    """

    dt: float = 0.004
    discretisation: str = "zoh"
    position_xy_m: float = 1.0
    position_z_m: float = 0.25
    velocity_xy_m_s: float = 1.0
    velocity_z_m_s: float = 0.5
    tilt_rad: float = 0.35
    yaw_rad: float = 0.2
    rate_xy_rad_s: float = 3.0
    rate_z_rad_s: float = 1.5
    input_v2: float = 25.0

    def __post_init__(self) -> None:
        if self.discretisation not in ("zoh", "euler"):
            raise InvalidInputError(
                f"LqrWeights.discretisation = {self.discretisation!r}: use 'zoh' or 'euler'"
            )
        _check_positive(
            "LqrWeights",
            dt=self.dt,
            position_xy_m=self.position_xy_m,
            position_z_m=self.position_z_m,
            velocity_xy_m_s=self.velocity_xy_m_s,
            velocity_z_m_s=self.velocity_z_m_s,
            tilt_rad=self.tilt_rad,
            yaw_rad=self.yaw_rad,
            rate_xy_rad_s=self.rate_xy_rad_s,
            rate_z_rad_s=self.rate_z_rad_s,
            input_v2=self.input_v2,
        )

    def q_diagonal(self) -> np.ndarray:
        """Diagonal of Q over the 12 states [x y z vx vy vz phi theta psi p q r]."""
        x_max = np.array(
            [
                self.position_xy_m,
                self.position_xy_m,
                self.position_z_m,
                self.velocity_xy_m_s,
                self.velocity_xy_m_s,
                self.velocity_z_m_s,
                self.tilt_rad,
                self.tilt_rad,
                self.yaw_rad,
                self.rate_xy_rad_s,
                self.rate_xy_rad_s,
                self.rate_z_rad_s,
            ]
        )
        return 1.0 / x_max**2

    def r_diagonal(self) -> np.ndarray:
        return np.full(4, 1.0 / self.input_v2**2)


def _heading_rotation(yaw: float) -> np.ndarray:
    """(2, 2) rotation of horizontal NED vectors into the heading frame (forward, right)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s], [-s, c]])


class LinearLqrBaseline:
    """u = u_ref - K (x - x_ref), K the discrete LQR gain at hover, then a per-motor clamp.

    Design: the hover linearisation (A, B) of the corrected (5.17) at heading 0
    (``dynamics.hover_linearisation``), discretised at ``weights.dt`` (ZOH or Euler), and
    ``uautopilot.methods.design.lqr`` with Bryson's weights (:class:`LqrWeights`). The
    linearisation at
    heading psi is the one at heading 0 with the horizontal position and velocity expressed in
    the heading frame (A(psi) = T A(0) T^-1, T a rotation of those four components), so its
    gain is K(psi) = K(0) T^-1: the errors are rotated by -psi_ref before the one gain is
    applied. This is exactly the LQR gain designed at the reference heading (tested).

    Reference (x_ref, u_ref), an equilibrium of the linear model for the setpoint:
    position, feed-forward velocity (0 if None), heading (held at the first step's yaw if
    None), and the roll, pitch and collective that give the feed-forward acceleration plus the
    drag of the feed-forward velocity in the linear model (phi_ref = a_right / g,
    theta_ref = -a_forward / g, sum du = -m a_z / (k cm)), with a = a_ff + (kd/m) v_ref.
    Body-rate references are zero. No integral action (the plain LQR): a mass mismatch leaves
    a steady altitude offset dW / (4 K_z k cm), K_z the per-motor altitude gain (0.25 m for a
    30 % heavier plant with the default weights: 1.47 N / (4 * 49.3 V^2/m * 0.03 N/V^2)).

    The command is clamped to [u_min, u_max] per motor, with no priority between collective
    and torques: the "naive clamp" the torque-priority allocation of the cascade improves on.
    """

    def __init__(
        self, params: QuadrotorParams = THESIS_QUADROTOR, weights: LqrWeights | None = None
    ) -> None:
        if not isinstance(params, QuadrotorParams):
            raise InvalidInputError(
                f"params: {type(params).__name__} given, a QuadrotorParams expected"
            )
        self.params = params
        self.weights = weights if weights is not None else LqrWeights()
        w = self.weights
        a, b = hover_linearisation(params, 0.0)
        g, h = (zoh if w.discretisation == "zoh" else euler)(a, b, w.dt)
        self.design: LinearDesign = lqr(
            g, h, np.diag(w.q_diagonal()), np.diag(w.r_diagonal()), dt=w.dt
        )
        self.K = self.design.K
        self._u_hover = hover_input(params)
        self._gravity = params.gravity_m_s2
        self._kd_m = params.linear_drag_kg_s / params.mass_kg
        self._du_per_accel_z = -params.mass_kg / (4.0 * params.thrust_per_u)  # per motor
        self.reset()

    def reset(self) -> None:
        self._yaw_hold: float | None = None

    def reference(
        self, setpoint: PositionSetpointNed, yaw_ref: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(x_ref (12,), u_ref (4,)) for the setpoint at heading ``yaw_ref`` (see the class)."""
        x_ref = np.zeros(12)
        x_ref[POS] = setpoint.position_ned
        v_ref = np.zeros(3) if setpoint.velocity_ned is None else setpoint.velocity_ned
        a_ff = np.zeros(3) if setpoint.acceleration_ned is None else setpoint.acceleration_ned
        x_ref[VEL] = v_ref
        accel = a_ff + self._kd_m * v_ref  # what the tilt / collective must supply
        fwd, right = _heading_rotation(yaw_ref) @ accel[:2]
        x_ref[PHI] = right / self._gravity
        x_ref[THETA] = -fwd / self._gravity
        x_ref[PSI] = yaw_ref
        u_ref = self._u_hover + self._du_per_accel_z * accel[2]
        return x_ref, u_ref

    def step(self, state, setpoint: PositionSetpointNed, dt: float) -> np.ndarray:
        x = _check_inputs(state, setpoint, dt, self.weights.dt, "LQR baseline")
        if setpoint.yaw_rad is not None:
            yaw_ref = setpoint.yaw_rad
        else:
            if self._yaw_hold is None:
                self._yaw_hold = float(x[PSI])
            yaw_ref = self._yaw_hold
        x_ref, u_ref = self.reference(setpoint, yaw_ref)
        err = x - x_ref
        err[PSI] = wrap_angle(err[PSI])
        rot = _heading_rotation(yaw_ref)
        err[X : Y + 1] = rot @ err[X : Y + 1]
        err[VEL.start : VEL.start + 2] = rot @ err[VEL.start : VEL.start + 2]
        u = u_ref - self.K @ err
        return np.clip(u, self.params.u_min_v2, self.params.u_max_v2)


# =============================================================================================
# 2. PX4-style cascaded PID
# =============================================================================================


@dataclass(frozen=True)
class Px4Gains:
    """PX4 multicopter parameters (names as in PX4, lower case), defaults of PX4 v1.14.

    Position / velocity (mc_pos_control, accelerations in m/s^2 per m/s): ``mpc_xy_p`` 0.95,
    ``mpc_z_p`` 1.0, ``mpc_xy_vel_p_acc`` 1.8, ``mpc_xy_vel_i_acc`` 0.4, ``mpc_xy_vel_d_acc``
    0.2, ``mpc_z_vel_p_acc`` 4.0, ``mpc_z_vel_i_acc`` 2.0, ``mpc_z_vel_d_acc`` 0.0; velocity
    limits 12 m/s horizontal, 3 up, 1.5 down; tilt limit ``mpc_tiltmax_air_deg`` 45; normalised
    thrust limits ``mpc_thr_min`` 0.12, ``mpc_thr_max`` 1.0, ``mpc_thr_xy_marg`` 0.3; the
    velocity derivative for the D term low-passed at ``mpc_veld_lp_hz`` 5 Hz. The hover thrust
    is not a gain: it is the controller's vehicle's m g / (4 k cm u_max) (0.409 for the thesis
    vehicle), as PX4's hover-thrust estimator would converge to; a heavier plant is taken up
    by the vertical velocity integrator.

    Attitude (mc_att_control): ``mc_roll_p`` = ``mc_pitch_p`` 6.5, ``mc_yaw_p`` 2.8,
    ``mc_yaw_weight`` 0.4; rate limits 220, 220, 200 deg/s.

    Rates (mc_rate_control, normalised torque per rad/s): roll and pitch P/I/D 0.15/0.2/0.003,
    yaw 0.2/0.1/0.0, integrator limits 0.3; the angular acceleration for D low-passed at
    ``imu_dgyro_cutoff_hz`` 30 Hz. A normalised torque of 1 is the torque of one motor pair
    at full differential: L k cm (u_max - u_min) = 0.75 N m about roll / pitch and
    b cm 2 (u_max - u_min) = 0.2 N m about yaw for the thesis vehicle (``Px4StylePid.torque_max``).

    Retuning for this vehicle: the conversion by ``torque_max`` is the retune. With it the thesis
    vehicle (0.75 N m / 5e-3 kg m^2 = 150 rad/s^2 of roll authority per unit of normalised
    torque) is in the range of the 450-size quads PX4's defaults were tuned for (roughly 150-200
    rad/s^2 by the same measure), so
    the rate loop's crossover is about 0.15 * 150 = 22 rad/s against the attitude P of 6.5:
    the PX4 ratio, and the defaults fly it unchanged. Measured: a 5 m step settles to 0.1 m
    in 5.5 s with 0.34 m of overshoot (PX4's defaults are soft); a 90 deg yaw step overshoots
    by 11 deg and settles to 2 deg in 2.5 s (yaw authority 20 rad/s^2 per unit, rate loop
    0.2 * 20 = 4 rad/s against the yaw P of 2.8: PX4's yaw is slow by design). Doubling the
    yaw rate P and I removes that overshoot but saturates the motors on the step and changes
    nothing on the box mission, whose yaw setpoint turns at a limited rate, so every gain is
    left at PX4's default. Nothing models the vehicle's linear drag (kd / m = 0.5 1/s): as in
    PX4, the velocity integrator takes it up, slowly (I = 0.4), which is most of this
    baseline's cross-track error after a corner.

    All loops run at the one control period ``dt`` (PX4 runs rates at ~1 kHz, attitude at
    ~250 Hz and position at ~50-100 Hz; 250 Hz for all of them here).
    """

    dt: float = 0.004
    # mc_pos_control
    mpc_xy_p: float = 0.95
    mpc_z_p: float = 1.0
    mpc_xy_vel_p_acc: float = 1.8
    mpc_xy_vel_i_acc: float = 0.4
    mpc_xy_vel_d_acc: float = 0.2
    mpc_z_vel_p_acc: float = 4.0
    mpc_z_vel_i_acc: float = 2.0
    mpc_z_vel_d_acc: float = 0.0
    mpc_xy_vel_max: float = 12.0
    mpc_z_vel_max_up: float = 3.0
    mpc_z_vel_max_dn: float = 1.5
    mpc_tiltmax_air_deg: float = 45.0
    mpc_thr_min: float = 0.12
    mpc_thr_max: float = 1.0
    mpc_thr_xy_marg: float = 0.3
    mpc_veld_lp_hz: float = 5.0
    # mc_att_control
    mc_roll_p: float = 6.5
    mc_pitch_p: float = 6.5
    mc_yaw_p: float = 2.8
    mc_yaw_weight: float = 0.4
    mc_rollrate_max_deg: float = 220.0
    mc_pitchrate_max_deg: float = 220.0
    mc_yawrate_max_deg: float = 200.0
    # mc_rate_control
    mc_rollrate_p: float = 0.15
    mc_rollrate_i: float = 0.2
    mc_rollrate_d: float = 0.003
    mc_pitchrate_p: float = 0.15
    mc_pitchrate_i: float = 0.2
    mc_pitchrate_d: float = 0.003
    mc_yawrate_p: float = 0.2
    mc_yawrate_i: float = 0.1
    mc_yawrate_d: float = 0.0
    mc_rr_int_lim: float = 0.3
    mc_pr_int_lim: float = 0.3
    mc_yr_int_lim: float = 0.3
    imu_dgyro_cutoff_hz: float = 30.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise InvalidInputError(f"Px4Gains.{name} = {value!r}: give a finite number >= 0")
        _check_positive(
            "Px4Gains",
            dt=self.dt,
            mpc_xy_vel_p_acc=self.mpc_xy_vel_p_acc,
            mpc_thr_max=self.mpc_thr_max,
            mc_roll_p=self.mc_roll_p,
            mc_pitch_p=self.mc_pitch_p,
        )
        if not 0.0 < self.mpc_tiltmax_air_deg < 90.0:
            raise InvalidInputError(
                f"Px4Gains.mpc_tiltmax_air_deg = {self.mpc_tiltmax_air_deg}: must be in (0, 90)"
            )
        if not self.mpc_thr_min < self.mpc_thr_max <= 1.0:
            raise InvalidInputError(
                f"Px4Gains: mpc_thr_min = {self.mpc_thr_min} < mpc_thr_max = "
                f"{self.mpc_thr_max} <= 1 required (normalised thrust)"
            )


# --- quaternions [w, x, y, z], Hamilton product, body -> NED ---------------------------------


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _quat_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _quat_from_dcm(r: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation matrix (Shepperd's method: the largest diagonal term)."""
    tr = np.trace(r)
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def _quat_dcm_z(q: np.ndarray) -> np.ndarray:
    """Third column of the rotation matrix of q: the body z axis in NED."""
    w, x, y, z = q
    return np.array([2.0 * (w * y + x * z), 2.0 * (y * z - w * x), w * w - x * x - y * y + z * z])


def _quat_between(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Shortest rotation taking unit vector ``src`` to ``dst`` (the half-way quaternion)."""
    cr = np.cross(src, dst)
    d = float(src @ dst)
    if np.linalg.norm(cr) < 1e-5 and d < 0.0:  # opposite: any axis normal to src
        axis = np.cross(src, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-3:
            axis = np.cross(src, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return np.array([0.0, *axis])
    q = np.array([d + 1.0, *cr])
    return q / np.linalg.norm(q)


def _canonical(q: np.ndarray) -> np.ndarray:
    return -q if q[0] < 0.0 else q


def _constrain_xy(v0: np.ndarray, v1: np.ndarray, v_max: float) -> np.ndarray:
    """PX4 ControlMath::constrainXY: |v0 + s v1| <= v_max, keeping v0 first, s in [0, 1]."""
    total = v0 + v1
    if np.hypot(*total) <= v_max:
        return total
    n0 = np.hypot(*v0)
    if n0 >= v_max:
        return v0 / n0 * v_max
    # largest s with |v0 + s v1| = v_max: a quadratic in s with one root in (0, 1)
    a = float(v1 @ v1)
    b = 2.0 * float(v0 @ v1)
    c = n0 * n0 - v_max * v_max
    s = (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
    return v0 + s * v1


def _lowpass_alpha(cutoff_hz: float, dt: float) -> float:
    """Gain of a first-order low-pass y += alpha (x - y) at sample time dt (1: no filter)."""
    if cutoff_hz <= 0.0:
        return 1.0
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))


class Px4StylePid:
    """PX4-style cascade: position P -> velocity PID -> thrust vector -> attitude P -> rate PID.

    Per step (the PX4 function each part follows is named):

    1. ``PositionControl::_positionControl``: v_sp = P (p_sp - p) + v_ff, the horizontal part
       limited with the position term first (``constrainXY``), the vertical part to the climb /
       descent limits.
    2. ``_velocityControl``: a_sp = a_ff + P e_v + I - D dv/dt (acceleration units).
    3. ``_accelerationControl``: body z from (-a_x, -a_y, g), tilt-limited; collective thrust
       (normalised) a_z Th / g - Th projected on it; then vertical priority with a horizontal
       margin, and the integrators' anti-windup (vertical: stop at the thrust limits;
       horizontal: tracking anti-windup with gain 2 / P).
    4. ``ControlMath::thrustToAttitude``: the desired attitude (body z along -thrust, x axis
       towards the desired yaw), as a quaternion.
    5. ``AttitudeControl::update``: the reduced (roll/pitch) attitude first, yaw mixed in with
       ``mc_yaw_weight``; the error quaternion q^-1 q_d gives the rate setpoint
       2 imag(q_e) * P, limited per axis.
    6. ``RateControl::update``: normalised torque P e_w + I - D dw/dt, the integrator frozen in
       the direction the mixer saturated at the previous step and faded at large rate errors.
    7. Mixer: torques times ``torque_max`` and the collective times the full thrust, through
       the exact inverse of the allocation matrix; desaturation by shifting the collective
       (PX4 ``ControlAllocationSequentialDesaturation``'s gain: two passes, the second at half
       gain to balance over- and under-saturation), then a per-motor clamp.
    """

    def __init__(
        self, params: QuadrotorParams = THESIS_QUADROTOR, gains: Px4Gains | None = None
    ) -> None:
        if not isinstance(params, QuadrotorParams):
            raise InvalidInputError(
                f"params: {type(params).__name__} given, a QuadrotorParams expected"
            )
        self.params = params
        self.gains = gains if gains is not None else Px4Gains()
        g = self.gains
        self._u_min = params.u_min_v2
        self._u_max = params.u_max_v2
        span = params.u_max_v2 - params.u_min_v2
        lkc = params.arm_length_m * params.thrust_per_u
        self.torque_max = np.array([lkc * span, lkc * span, 2.0 * params.yaw_torque_per_u * span])
        self.thrust_max_n = 4.0 * params.thrust_per_u * params.u_max_v2
        self.hover_thrust = params.weight_n / self.thrust_max_n  # normalised, PX4's Th
        self._m = allocation_matrix(params)
        self._m_inv = allocation_inverse(params)
        self._g = 9.80665  # PX4's CONSTANTS_ONE_G
        self._vel_p = np.array([g.mpc_xy_vel_p_acc, g.mpc_xy_vel_p_acc, g.mpc_z_vel_p_acc])
        self._vel_i = np.array([g.mpc_xy_vel_i_acc, g.mpc_xy_vel_i_acc, g.mpc_z_vel_i_acc])
        self._vel_d = np.array([g.mpc_xy_vel_d_acc, g.mpc_xy_vel_d_acc, g.mpc_z_vel_d_acc])
        self._tilt_max = math.radians(g.mpc_tiltmax_air_deg)
        self._yaw_w = min(max(g.mc_yaw_weight, 0.0), 1.0)
        att_p = np.array([g.mc_roll_p, g.mc_pitch_p, g.mc_yaw_p])
        if self._yaw_w > 1e-4:  # AttitudeControl::setProportionalGain
            att_p[2] /= self._yaw_w
        self._att_p = att_p
        self._rate_max = np.radians(
            [g.mc_rollrate_max_deg, g.mc_pitchrate_max_deg, g.mc_yawrate_max_deg]
        )
        self._rate_p = np.array([g.mc_rollrate_p, g.mc_pitchrate_p, g.mc_yawrate_p])
        self._rate_i = np.array([g.mc_rollrate_i, g.mc_pitchrate_i, g.mc_yawrate_i])
        self._rate_d = np.array([g.mc_rollrate_d, g.mc_pitchrate_d, g.mc_yawrate_d])
        self._rate_int_lim = np.array([g.mc_rr_int_lim, g.mc_pr_int_lim, g.mc_yr_int_lim])
        self._alpha_veld = _lowpass_alpha(g.mpc_veld_lp_hz, g.dt)
        self._alpha_dgyro = _lowpass_alpha(g.imu_dgyro_cutoff_hz, g.dt)
        self.reset()

    def reset(self) -> None:
        self._vel_int = np.zeros(3)
        self._rate_int = np.zeros(3)
        self._prev_vel: np.ndarray | None = None
        self._prev_rate: np.ndarray | None = None
        self._vel_dot = np.zeros(3)
        self._ang_accel = np.zeros(3)
        self._sat_pos = np.zeros(3, dtype=bool)
        self._sat_neg = np.zeros(3, dtype=bool)
        self._yaw_hold: float | None = None
        #: (tilt, horizontal acceleration) limit flags of the latest step: did the thrust
        #: direction asked exceed mpc_tiltmax_air (PX4 has no separate acceleration limit)
        self.last_limits: tuple[bool | None, None] = (None, None)

    # --- the loops ---------------------------------------------------------------------------

    def _derivatives(self, vel: np.ndarray, rate: np.ndarray, dt: float) -> None:
        """Low-passed finite differences of velocity and body rates (PX4's D-term inputs)."""
        if self._prev_vel is not None:
            raw = (vel - self._prev_vel) / dt
            self._vel_dot += self._alpha_veld * (raw - self._vel_dot)
            raw_w = (rate - self._prev_rate) / dt
            self._ang_accel += self._alpha_dgyro * (raw_w - self._ang_accel)
        self._prev_vel = vel.copy()
        self._prev_rate = rate.copy()

    def _position_velocity(self, pos, vel, setpoint: PositionSetpointNed, dt: float) -> np.ndarray:
        """Steps 1-3: the normalised thrust vector thr_sp (NED, z < 0 is up)."""
        g = self.gains
        v_ff = np.zeros(3) if setpoint.velocity_ned is None else setpoint.velocity_ned
        a_ff = np.zeros(3) if setpoint.acceleration_ned is None else setpoint.acceleration_ned
        p_gain = np.array([g.mpc_xy_p, g.mpc_xy_p, g.mpc_z_p])
        vel_sp_pos = (setpoint.position_ned - pos) * p_gain
        vel_sp = np.empty(3)
        vel_sp[:2] = _constrain_xy(vel_sp_pos[:2], v_ff[:2], g.mpc_xy_vel_max)
        vel_sp[2] = min(max(vel_sp_pos[2] + v_ff[2], -g.mpc_z_vel_max_up), g.mpc_z_vel_max_dn)

        vel_err = vel_sp - vel
        acc_sp = a_ff + vel_err * self._vel_p + self._vel_int - self._vel_dot * self._vel_d

        # _accelerationControl
        th = self.hover_thrust
        body_z = np.array([-acc_sp[0], -acc_sp[1], self._g])
        body_z /= np.linalg.norm(body_z)
        self.last_limits = (math.acos(min(max(float(body_z[2]), -1.0), 1.0)) > self._tilt_max, None)
        body_z = self._limit_tilt(body_z)
        collective = acc_sp[2] * (th / self._g) - th
        collective /= body_z[2]
        collective = min(collective, -g.mpc_thr_min)
        thr_sp = body_z * collective

        # vertical anti-windup: stop integrating into the thrust limits
        if (thr_sp[2] >= -g.mpc_thr_min and vel_err[2] >= 0.0) or (
            thr_sp[2] <= -g.mpc_thr_max and vel_err[2] <= 0.0
        ):
            vel_err[2] = 0.0
        # vertical priority, keeping a horizontal margin
        xy = thr_sp[:2].copy()
        xy_norm = float(np.hypot(*xy))
        thr_max_sq = g.mpc_thr_max**2
        allocated_xy = min(xy_norm, g.mpc_thr_xy_marg)
        thr_sp[2] = max(thr_sp[2], -math.sqrt(thr_max_sq - allocated_xy**2))
        xy_max_sq = thr_max_sq - thr_sp[2] ** 2
        xy_max = math.sqrt(xy_max_sq) if xy_max_sq > 0.0 else 0.0
        if xy_norm > xy_max:
            thr_sp[:2] = xy / xy_norm * xy_max
        # horizontal tracking anti-windup (Rundqwist 1990), gain 2 / P as PX4
        acc_produced = thr_sp[:2] * (self._g / th)
        acc_xy = acc_sp[:2]
        limited = acc_produced if acc_xy @ acc_xy > acc_produced @ acc_produced else acc_xy
        vel_err[:2] -= (2.0 / self._vel_p[0]) * (acc_xy - limited)
        self._vel_int += vel_err * self._vel_i * dt
        self._vel_int[2] = min(abs(self._vel_int[2]), self._g) * math.copysign(
            1.0, self._vel_int[2]
        )
        return thr_sp

    def _limit_tilt(self, body_z: np.ndarray) -> np.ndarray:
        """ControlMath::limitTilt against the world z axis."""
        dot = min(max(float(body_z[2]), -1.0), 1.0)
        angle = min(math.acos(dot), self._tilt_max)
        rejection = body_z - np.array([0.0, 0.0, dot])
        norm = float(np.linalg.norm(rejection))
        if norm < 1e-7:
            rejection, norm = np.array([1.0, 0.0, 0.0]), 1.0
        return math.cos(angle) * np.array([0.0, 0.0, 1.0]) + math.sin(angle) * rejection / norm

    @staticmethod
    def thrust_to_attitude(thr_sp: np.ndarray, yaw_sp: float) -> np.ndarray:
        """ControlMath::bodyzToAttitude(-thr_sp, yaw): the desired attitude quaternion."""
        body_z = -np.asarray(thr_sp, dtype=float)
        n = float(np.linalg.norm(body_z))
        body_z = np.array([0.0, 0.0, 1.0]) if n < 1e-7 else body_z / n
        y_c = np.array([-math.sin(yaw_sp), math.cos(yaw_sp), 0.0])
        body_x = np.cross(y_c, body_z)
        if body_z[2] < 0.0:  # keep the nose to the front while upside down
            body_x = -body_x
        if abs(body_z[2]) < 1e-6:
            body_x = np.array([0.0, 0.0, 1.0])
        body_x /= np.linalg.norm(body_x)
        body_y = np.cross(body_z, body_x)
        return _quat_from_dcm(np.column_stack([body_x, body_y, body_z]))

    def _attitude(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """AttitudeControl::update: the body-rate setpoint (rad/s)."""
        e_z = _quat_dcm_z(q)
        e_z_d = _quat_dcm_z(qd)
        qd_red = _quat_between(e_z, e_z_d)
        if abs(qd_red[1]) > 1.0 - 1e-5 or abs(qd_red[2]) > 1.0 - 1e-5:
            qd_red = qd  # thrust exactly opposite: full attitude control
        else:
            qd_red = _quat_mul(qd_red, q)
        q_mix = _canonical(_quat_mul(_quat_conj(qd_red), qd))
        w0 = min(max(q_mix[0], -1.0), 1.0)
        w3 = min(max(q_mix[3], -1.0), 1.0)
        yaw_part = np.array(
            [math.cos(self._yaw_w * math.acos(w0)), 0.0, 0.0, math.sin(self._yaw_w * math.asin(w3))]
        )
        qd_mixed = _quat_mul(qd_red, yaw_part)
        qe = _canonical(_quat_mul(_quat_conj(q), qd_mixed))
        rate_sp = 2.0 * qe[1:] * self._att_p
        return np.clip(rate_sp, -self._rate_max, self._rate_max)

    def _rates(self, rate: np.ndarray, rate_sp: np.ndarray, dt: float) -> np.ndarray:
        """RateControl::update: normalised torque, and the integrator update."""
        err = rate_sp - rate
        torque = self._rate_p * err + self._rate_int - self._rate_d * self._ang_accel
        e_i = np.where(self._sat_pos, np.minimum(err, 0.0), err)
        e_i = np.where(self._sat_neg, np.maximum(e_i, 0.0), e_i)
        i_factor = np.maximum(0.0, 1.0 - (e_i / math.radians(400.0)) ** 2)
        new_int = self._rate_int + i_factor * self._rate_i * e_i * dt
        self._rate_int = np.clip(new_int, -self._rate_int_lim, self._rate_int_lim)
        return torque

    def _desaturation_gain(self, u: np.ndarray, direction: np.ndarray) -> float:
        """PX4 computeDesaturationGain: k_min + k_max over the motors out of the box."""
        k_min = 0.0
        k_max = 0.0
        for ui, di in zip(u, direction, strict=True):
            if abs(di) < 0.2:
                continue
            for bound in (self._u_min, self._u_max):
                if (bound == self._u_min and ui < bound) or (bound == self._u_max and ui > bound):
                    k = (bound - ui) / di
                    k_min = min(k_min, k)
                    k_max = max(k_max, k)
        return k_min + k_max

    def mix(self, collective: float, torque_norm: np.ndarray) -> np.ndarray:
        """Normalised collective [0, 1] and torques -> u in the box (steps 7), and the
        saturation flags the rate integrator reads at the next step."""
        wrench = np.concatenate([[collective * self.thrust_max_n], torque_norm * self.torque_max])
        u = self._m_inv @ wrench
        ones = np.ones(4) * (self._u_max - self._u_min)  # the collective direction, normalised
        for factor in (1.0, 0.5):
            u = u + factor * self._desaturation_gain(u, ones) * ones
        u_out = np.clip(u, self._u_min, self._u_max)
        achieved = (self._m @ u_out)[1:]
        requested = wrench[1:]
        tol = 1e-9 * self.torque_max
        self._sat_pos = achieved < requested - tol
        self._sat_neg = achieved > requested + tol
        return u_out

    def step(self, state, setpoint: PositionSetpointNed, dt: float) -> np.ndarray:
        x = _check_inputs(state, setpoint, dt, self.gains.dt, "PX4-style PID")
        dt = self.gains.dt
        pos, vel, att, rate = x[POS], x[VEL], x[ATT], x[RATE]
        self._derivatives(vel, rate, dt)
        if setpoint.yaw_rad is not None:
            yaw_sp = setpoint.yaw_rad
            self._yaw_hold = yaw_sp
        else:
            if self._yaw_hold is None:
                self._yaw_hold = float(att[2])
            yaw_sp = self._yaw_hold
        thr_sp = self._position_velocity(pos, vel, setpoint, dt)
        qd = self.thrust_to_attitude(thr_sp, yaw_sp)
        q = np.array(euler_to_quaternion(*att))  # ZYX, body -> NED (w >= 0: the sign cancels)
        rate_sp = self._attitude(q, qd)
        torque = self._rates(rate, rate_sp, dt)
        return self.mix(float(np.linalg.norm(thr_sp)), torque)
