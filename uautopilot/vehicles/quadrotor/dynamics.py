"""Nonlinear quadrotor equations of motion: thesis eq. (5.17), corrected, in affine form.

One implementation of the equations serves the simulator (``sim.quadrotor``, the plant) and the
U-state-space controller (its lambda0 / lambda1 rows, thesis eq. 4.8): the model is affine in
the input u,

    x_dot = drift(x) + input_matrix(x) @ u,

and ``state_rates`` is the single kernel that evaluates it. The kernel is written with plain
arithmetic and ``trig.sin`` / ``trig.cos`` only, so it runs unchanged on Python floats
(``trig=math``, the fast single-vehicle path of the simulator) and on rows of N vehicles
(``trig=numpy``, the vectorised path). Nothing here loops over vehicles.

Frames and state (NED world, FRD body; SI units, radians):

    x = [x y z | vx vy vz | phi theta psi | p q r]   (indices below: POS, VEL, ATT, RATE)

position and velocity in the NED world frame, ZYX Euler angles (roll phi, pitch theta, yaw psi)
of the body relative to NED, body angular rates (p, q, r) about the FRD axes. Input
u = [u1 u2 u3 u4] = squared motor voltages v_i^2 (V^2); a rotor's thrust is k cm u_i along
-z_body (up when level).

Motor geometry (plus configuration; fixed by the torque rows (5.14)-(5.15)). A thrust
f_i (0, 0, -1) at r_i = (x_i, y_i, 0) in FRD gives the torque r_i x F_i = (-y_i f_i, x_i f_i, 0):

    motor 1: left  (y = -L)  tau_x = L (f1 - f3)  (more thrust on the left rolls right: +phi)
    motor 2: front (x = +L)  tau_y = L (f2 - f4)  (more thrust at the front pitches up: +theta)
    motor 3: right (y = +L)
    motor 4: rear  (x = -L)
    tau_z = b cm (u1 - u2 + u3 - u4)

A rotor's drag torque on the body is opposite to its spin, so for motors 1 and 3 to push the
body in +z_body (yaw right, clockwise seen from above) they spin counter-clockwise seen from
above; motors 2 and 4 spin clockwise. Rotor gyroscopic and inflow effects are not modelled
(nor in the thesis).

Corrections to the printed (5.17), as listed in docs/thesis.md §5.2:

- Rotation: the standard ZYX matrix body -> NED, R = Rz(psi) Ry(theta) Rx(phi). The printed
  v_y row has cos(phi) sin(psi) sin(theta) + cos(psi) sin(phi); it must read
  sin(psi) sin(theta) cos(phi) - cos(psi) sin(phi) (with the printed sign the horizontal thrust
  map is singular at psi = 45 deg, the thesis's own initial yaw).
- Euler kinematics as in (5.16): theta_dot = q cos(phi) - r sin(phi) (the (5.17) row prints
  cos(theta), sin(theta)).
- Gyroscopic terms with the sign of Euler's equation (5.10), I w_dot = tau - w x (I w); the
  printed (5.13) / (5.17) rows have the opposite sign.
- NED instead of the thesis's z-up: gravity is +g e3 and the thrust -T z_body.
- Air friction against the air-relative velocity, F_D = -kd (v - wind) (eq. 5.5 with wind).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.validate import finite_array
from uautopilot.vehicles.quadrotor.params import QuadrotorParams

# --- state layout --------------------------------------------------------------------------

N_STATE = 12
N_INPUT = 4
X, Y, Z, VX, VY, VZ, PHI, THETA, PSI, P, Q, R = range(N_STATE)
POS = slice(0, 3)  # position, NED, m
VEL = slice(3, 6)  # velocity, NED, m/s
ATT = slice(6, 9)  # roll, pitch, yaw (ZYX Euler), rad
RATE = slice(9, 12)  # body rates p, q, r (FRD), rad/s
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")

# Wrench layout of allocation_matrix: [total thrust (N), tau_x, tau_y, tau_z (N m)].
THRUST, TAU_X, TAU_Y, TAU_Z = range(4)


# --- constants derived once per parameter set ------------------------------------------------


@dataclass(frozen=True, slots=True)
class ModelConstants:
    """Coefficients of (5.17) for one parameter set, as used by ``state_rates``.

    ``input_accel`` (4, 4) maps u to the input accelerations
    a = [T/m (m/s^2), tau_x/Ixx, tau_y/Iyy, tau_z/Izz (rad/s^2)] (``input_accels`` evaluates
    the same map from the four gains, on floats or rows).
    """

    kd_over_m: float  # 1/s
    gravity: float  # m/s^2
    gyro_x: float  # (Iyy - Izz) / Ixx
    gyro_y: float  # (Izz - Ixx) / Iyy
    gyro_z: float  # (Ixx - Iyy) / Izz
    thrust_gain: float  # k cm / m, m/s^2 per V^2
    roll_gain: float  # L k cm / Ixx, rad/s^2 per V^2
    pitch_gain: float  # L k cm / Iyy
    yaw_gain: float  # b cm / Izz
    input_accel: np.ndarray


@functools.lru_cache(maxsize=64)
def model_constants(params: QuadrotorParams) -> ModelConstants:
    """The coefficients of the equations for ``params`` (cached: params are frozen)."""
    ixx, iyy, izz = params.inertia_kg_m2
    scale = np.array([1.0 / params.mass_kg, 1.0 / ixx, 1.0 / iyy, 1.0 / izz])
    accel = scale[:, None] * allocation_matrix(params)
    accel.setflags(write=False)
    return ModelConstants(
        kd_over_m=params.linear_drag_kg_s / params.mass_kg,
        gravity=params.gravity_m_s2,
        # thesis eq. (5.10): I w_dot = tau - w x (I w). Component x of w x (I w) is
        # (Izz - Iyy) q r, so p_dot = tau_x/Ixx + (Iyy - Izz)/Ixx q r; the printed (5.13)
        # has the opposite sign.
        gyro_x=(iyy - izz) / ixx,
        gyro_y=(izz - ixx) / iyy,
        gyro_z=(ixx - iyy) / izz,
        thrust_gain=params.thrust_per_u / params.mass_kg,
        roll_gain=params.arm_length_m * params.thrust_per_u / ixx,
        pitch_gain=params.arm_length_m * params.thrust_per_u / iyy,
        yaw_gain=params.yaw_torque_per_u / izz,
        input_accel=accel,
    )


def input_accels(u, c: ModelConstants):
    """[T/m, tau_x/Ixx, tau_y/Iyy, tau_z/Izz] for the 4 inputs u (floats or rows).

    The rows of ``allocation_matrix`` divided by mass and inertias (thesis eqs. 5.8, 5.14, 5.15).
    """
    u1, u2, u3, u4 = u
    return (
        c.thrust_gain * (u1 + u2 + u3 + u4),
        c.roll_gain * (u1 - u3),
        c.pitch_gain * (u2 - u4),
        c.yaw_gain * (u1 - u2 + u3 - u4),
    )


# --- the kernel ----------------------------------------------------------------------------


def thrust_axis(sphi, cphi, sth, cth, spsi, cpsi):
    """Third column of R = Rz(psi) Ry(theta) Rx(phi): the body z axis in NED.

    Thrust acts along minus this axis. Works on floats or arrays (corrected (5.4)/(5.17):
    the y component is sin(psi) sin(theta) cos(phi) - cos(psi) sin(phi)).
    """
    cphi_sth = cphi * sth
    return (cpsi * cphi_sth + spsi * sphi, spsi * cphi_sth - cpsi * sphi, cth * cphi)


def state_rates(s, a, bias, c: ModelConstants, trig):
    """Time derivative of the 12 state components, thesis eq. (5.17) corrected.

    s: the 12 state components (floats, or equal-length 1-D arrays: one entry per vehicle).
    a: the 4 input accelerations [T/m, tau_x/Ixx, tau_y/Iyy, tau_z/Izz] = input_accel @ u.
    bias: the 3 velocity-independent accelerations g e3 + (kd/m) wind_ned (m/s^2).
    trig: a namespace with ``sin`` and ``cos`` (``math`` for floats, ``numpy`` for arrays).

    Returns a tuple of 12 derivatives in the state order. No validation: callers check.
    """
    _, _, _, vx, vy, vz, phi, theta, psi, p, q, r = s
    a_t, al_x, al_y, al_z = a
    sphi = trig.sin(phi)
    cphi = trig.cos(phi)
    sth = trig.sin(theta)
    cth = trig.cos(theta)
    spsi = trig.sin(psi)
    cpsi = trig.cos(psi)
    zx, zy, zz = thrust_axis(sphi, cphi, sth, cth, spsi, cpsi)
    kdm = c.kd_over_m
    # translational rows: m v_dot = m g e3 + R (0, 0, -T) - kd (v - wind)   [(5.3), (5.17)]
    dvx = bias[0] - kdm * vx - a_t * zx
    dvy = bias[1] - kdm * vy - a_t * zy
    dvz = bias[2] - kdm * vz - a_t * zz
    # Euler kinematics, thesis eq. (5.16) (not the cos(theta) typo of the (5.17) row)
    sec = 1.0 / cth
    qs_rc = q * sphi + r * cphi
    dphi = p + qs_rc * sth * sec
    dtheta = q * cphi - r * sphi
    dpsi = qs_rc * sec
    # rotational rows: Euler's equation (5.10) with the diagonal inertia (5.11)
    dp = al_x + c.gyro_x * q * r
    dq = al_y + c.gyro_y * p * r
    dr = al_z + c.gyro_z * p * q
    return (vx, vy, vz, dvx, dvy, dvz, dphi, dtheta, dpsi, dp, dq, dr)


# --- public vectorised API -----------------------------------------------------------------


def _as_states(x) -> tuple[np.ndarray, bool]:
    arr = finite_array(x, "x")
    if arr.ndim == 1 and arr.shape[0] == N_STATE:
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == N_STATE:
        return arr, False
    raise InvalidInputError(
        f"x: shape {arr.shape} given, (12,) or (N, 12) expected "
        "(state [x y z vx vy vz phi theta psi p q r])"
    )


def _as_inputs(u, n: int, single: bool) -> np.ndarray:
    arr = finite_array(u, "u")
    if arr.shape == (N_INPUT,):
        return np.broadcast_to(arr, (n, N_INPUT))
    if not single and arr.shape == (n, N_INPUT):
        return arr
    want = "(4,)" if single else f"(4,) or ({n}, 4)"
    raise InvalidInputError(f"u: shape {arr.shape} given, {want} expected (squared voltages)")


def _bias_rows(c: ModelConstants, wind_ned, n: int, single: bool):
    """g e3 + (kd/m) wind, as 3 floats or 3 rows of length n."""
    if wind_ned is None:
        return (0.0, 0.0, c.gravity)
    wind = finite_array(wind_ned, "wind_ned")
    if wind.shape == (3,):
        wx, wy, wz = wind.tolist()
        return (c.kd_over_m * wx, c.kd_over_m * wy, c.gravity + c.kd_over_m * wz)
    if not single and wind.shape == (n, 3):
        rows = c.kd_over_m * wind.T
        return (rows[0], rows[1], c.gravity + rows[2])
    want = "(3,)" if single else f"(3,) or ({n}, 3)"
    raise InvalidInputError(f"wind_ned: shape {wind.shape} given, {want} expected (m/s, NED)")


def _stack(rows, n: int) -> np.ndarray:
    out = np.empty((n, N_STATE))
    for i, row in enumerate(rows):  # 12 columns, not a loop over vehicles
        out[:, i] = row
    return out


def _check_pitch(x: np.ndarray) -> None:
    """Refuse states at the Euler-angle singularity |theta| = 90 deg of (5.16)."""
    cth = np.abs(np.cos(x[:, THETA]))
    if cth.size and cth.min() < 1e-9:
        i = int(np.argmin(cth))
        raise InvalidInputError(
            f"x: pitch theta = {x[i, THETA]:.6g} rad (vehicle {i}) is at +/- 90 deg, where the "
            "Euler-angle rates of (5.16) are undefined; keep |theta| below 90 deg"
        )


def drift(x, params: QuadrotorParams, wind_ned=None) -> np.ndarray:
    """lambda0 part of the model: x_dot at u = 0 (gravity, drag, kinematics, gyroscopic terms).

    x: (12,) or (N, 12). wind_ned: None (still air), (3,) or (N, 3) m/s.
    Returns the same leading shape as x: (12,) or (N, 12).
    """
    x2, single = _as_states(x)
    _check_pitch(x2)
    c = model_constants(params)
    bias = _bias_rows(c, wind_ned, x2.shape[0], single)
    rows = state_rates(x2.T, (0.0, 0.0, 0.0, 0.0), bias, c, np)
    out = _stack(rows, x2.shape[0])
    return out[0] if single else out


def input_matrix(x, params: QuadrotorParams) -> np.ndarray:
    """lambda1 part of the model: d x_dot / d u, so that x_dot = drift + input_matrix @ u.

    x: (12,) or (N, 12). Returns (12, 4) or (N, 12, 4). Only the velocity rows (through the
    thrust axis R e3) and the rate rows (constant) are non-zero.
    """
    x2, single = _as_states(x)
    c = model_constants(params)
    att = x2[:, ATT].T
    s = np.sin(att)
    co = np.cos(att)
    z_axis = np.stack(thrust_axis(s[0], co[0], s[1], co[1], s[2], co[2]), axis=-1)  # (N, 3)
    g = np.zeros((x2.shape[0], N_STATE, N_INPUT))
    g[:, VEL, :] = -z_axis[:, :, None] * c.input_accel[0][None, None, :]
    g[:, RATE, :] = c.input_accel[1:]
    return g[0] if single else g


def derivative(x, u, params: QuadrotorParams, wind_ned=None) -> np.ndarray:
    """Full right-hand side x_dot = f(x, u) of the corrected (5.17).

    x: (12,) or (N, 12); u: (4,) or (N, 4) squared voltages (not clamped here: the plant
    clamps); wind_ned: None, (3,) or (N, 3). Returns the shape of x.
    """
    x2, single = _as_states(x)
    _check_pitch(x2)
    n = x2.shape[0]
    u2 = _as_inputs(u, n, single)
    c = model_constants(params)
    bias = _bias_rows(c, wind_ned, n, single)
    rows = state_rates(x2.T, input_accels(u2.T, c), bias, c, np)
    out = _stack(rows, n)
    return out[0] if single else out


def euler_rate_matrix(attitude) -> np.ndarray:
    """W(phi, theta) of thesis eq. (5.16): [phi_dot, theta_dot, psi_dot] = W @ [p, q, r].

    attitude (3,) or (N, 3); returns (3, 3) or (N, 3, 3). Singular at theta = +/- 90 deg.
    """
    att = finite_array(attitude, "attitude")
    if att.shape[-1:] != (3,) or att.ndim > 2:
        raise InvalidInputError(f"attitude: shape {att.shape} given, (3,) or (N, 3) expected")
    sphi, cphi = np.sin(att[..., 0]), np.cos(att[..., 0])
    cth = np.cos(att[..., 1])
    if np.any(np.abs(cth) < 1e-9):
        raise InvalidInputError(
            "attitude: pitch is at +/- 90 deg, where the Euler rates (5.16) are undefined"
        )
    tth = np.tan(att[..., 1])
    w = np.zeros((*att.shape[:-1], 3, 3))
    w[..., 0, 0] = 1.0
    w[..., 0, 1] = sphi * tth
    w[..., 0, 2] = cphi * tth
    w[..., 1, 1] = cphi
    w[..., 1, 2] = -sphi
    w[..., 2, 1] = sphi / cth
    w[..., 2, 2] = cphi / cth
    return w


# --- motor allocation ----------------------------------------------------------------------


def allocation_matrix(params: QuadrotorParams) -> np.ndarray:
    """M (4, 4) with [T, tau_x, tau_y, tau_z] = M @ u (thesis eqs. 5.8, 5.14, 5.15).

    T = k cm sum u (N), tau_x = L k cm (u1 - u3), tau_y = L k cm (u2 - u4),
    tau_z = b cm (u1 - u2 + u3 - u4) (N m).
    """
    kc = params.thrust_per_u
    lkc = params.arm_length_m * kc
    bc = params.yaw_torque_per_u
    return np.array(
        [
            [kc, kc, kc, kc],
            [lkc, 0.0, -lkc, 0.0],
            [0.0, lkc, 0.0, -lkc],
            [bc, -bc, bc, -bc],
        ]
    )


def allocation_inverse(params: QuadrotorParams) -> np.ndarray:
    """The exact inverse of ``allocation_matrix``: u = M^-1 @ [T, tau_x, tau_y, tau_z].

    Computed as the solve of the 4x4 system (the thesis listing's mixer is not this inverse:
    it doubles collective and yaw and halves roll and pitch, docs/thesis.md §5.3).
    """
    return np.linalg.solve(allocation_matrix(params), np.eye(N_INPUT))


def wrench_from_inputs(u, params: QuadrotorParams) -> np.ndarray:
    """[T, tau_x, tau_y, tau_z] for u (4,) or (N, 4) squared voltages."""
    arr = finite_array(u, "u")
    if arr.shape[-1:] != (N_INPUT,) or arr.ndim > 2:
        raise InvalidInputError(f"u: shape {arr.shape} given, (4,) or (N, 4) expected")
    return arr @ allocation_matrix(params).T


def inputs_from_wrench(wrench, params: QuadrotorParams) -> np.ndarray:
    """Unclamped squared voltages u for a wrench (4,) or (N, 4) [T (N), tau_x, tau_y, tau_z]."""
    arr = finite_array(wrench, "wrench")
    if arr.shape[-1:] != (N_INPUT,) or arr.ndim > 2:
        raise InvalidInputError(f"wrench: shape {arr.shape} given, (4,) or (N, 4) expected")
    return arr @ allocation_inverse(params).T


def hover_input(params: QuadrotorParams) -> np.ndarray:
    """(4,) squared voltages that hold a level vehicle still: m g / (4 k cm) each."""
    return np.full(N_INPUT, params.hover_u_per_motor_v2)


def hover_linearisation(
    params: QuadrotorParams, yaw_rad: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of the corrected (5.17) about hover at heading ``yaw_rad``.

    Hover: level (phi = theta = 0), at rest, still air, u = hover_input. State and input are
    deviations from that point. With T/m = g at hover, the tilt columns are
    d v_dot / d phi = g (-sin psi, cos psi, 0) and d v_dot / d theta = -g (cos psi, sin psi, 0)
    (at psi = 0: +g phi -> +vy, -g theta -> -vx in NED: the "+/- g" of docs/thesis.md §5.4);
    A[ATT, RATE] = I (5.16 at level); the gyroscopic terms are bilinear and vanish.
    B: -k cm / m = -0.06 m/s^2 per V^2 in the vz row (thrust is up, -z), the torque rows
    divided by the inertias in the rate rows.
    """
    yaw = float(finite_array(yaw_rad, "yaw_rad", ()))
    c = model_constants(params)
    g = c.gravity
    sy, cy = math.sin(yaw), math.cos(yaw)
    a = np.zeros((N_STATE, N_STATE))
    a[POS, VEL] = np.eye(3)
    a[VEL, VEL] = -c.kd_over_m * np.eye(3)
    a[VX, PHI], a[VY, PHI] = -g * sy, g * cy
    a[VX, THETA], a[VY, THETA] = -g * cy, -g * sy
    a[ATT, RATE] = np.eye(3)
    b = np.zeros((N_STATE, N_INPUT))
    b[VZ, :] = -c.input_accel[0]
    b[RATE, :] = c.input_accel[1:]
    return a, b
