"""Angles and attitude: the one angle wrap, ZYX Euler angles <-> quaternion, rotation body -> NED.

Frames: the world frame is NED (north, east, down) with its origin at home; the body frame is
FRD (forward, right, down). The attitude is the ZYX (yaw-pitch-roll, aerospace) Euler angles
(phi, theta, psi) of the body relative to NED: R = Rz(psi) Ry(theta) Rx(phi) takes body
vectors into NED, v_ned = R v_frd. Quaternions are Hamilton, scalar first (w, x, y, z), of the
same rotation body -> NED (MAVLink's ATTITUDE_QUATERNION, HIL_STATE_QUATERNION and ODOMETRY
order), with w >= 0.

The angle wrap (``wrap_angle``) maps onto (-pi, pi]: pi stays pi, -pi becomes pi. Why that
half-open side:

- it is the range of ``math.atan2``, and so of the roll and yaw ``quaternion_to_euler`` gives
  (atan2(+0, -1) = pi): a wrapped angle and an angle read back from a quaternion agree;
- it is ``math.remainder`` (IEEE 754 remainder, exact: no rounding at all), with only -pi
  moved to pi. An angle already in range comes back bit for bit, which the floor-modulo form
  (a + pi) % 2 pi - pi does not do (it rounds a to the ulp of pi, ~4e-16);
- the quadrotor navigator, the F-16 navigation and autopilot and the F-16 simulator already
  used it; the floor-modulo copies (cascade, offboard, the LQR baseline) moved over with no
  change to the box mission (its commands are float32 on the wire: the 4e-16 differences of
  the attitude errors vanish there; the trajectory is bit for bit the same).

Non-finite input: NaN gives NaN, +-Inf gives NaN (an infinite angle has no direction).

Floats take the scalar paths (``math`` on Python floats: numpy on scalars costs ~1 us a call);
``wrap_angle`` and ``rotation_body_to_ned`` also take numpy arrays (rows of vehicles), with the
same results bit for bit (``wrap_angle``) or entry for entry the same expressions
(``rotation_body_to_ned``).
"""

from __future__ import annotations

import math

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.validate import finite_array

__all__ = [
    "TWO_PI",
    "body_to_ned",
    "euler_to_quaternion",
    "ned_to_body",
    "quaternion_to_euler",
    "rotate_to_body",
    "rotate_to_ned",
    "rotation_body_to_ned",
    "rotation_rows",
    "wrap_angle",
]

TWO_PI = 2.0 * math.pi


# --- angle wrap ------------------------------------------------------------------------------


def wrap_angle(angle, period: float = TWO_PI):
    """``angle`` wrapped into (-period/2, period/2]: (-pi, pi] for radians (the default),
    (-180, 180] for ``period=360.0`` (degrees). Exact (no rounding: an angle in range comes
    back unchanged). NaN and +-Inf give NaN. A float or int gives a float; a numpy array an
    array of the same shape (the same values as element by element)."""
    if isinstance(angle, float | int):
        try:
            wrapped = math.remainder(angle, period)
        except ValueError:  # +-Inf
            return math.nan
        half = 0.5 * period
        return half if wrapped == -half else wrapped
    arr = np.asarray(angle, dtype=float)
    half = 0.5 * period
    # fmod is exact; moving its (-period, period) result by one period is exact too (Sterbenz),
    # so this is math.remainder's value with -half moved to half
    r = np.fmod(arr, period)
    r = np.where(r > half, r - period, np.where(r <= -half, r + period, r))
    return float(r) if r.ndim == 0 else r


# --- Euler angles <-> quaternion -------------------------------------------------------------


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the rotation body FRD -> NED for ZYX Euler angles, Hamilton, w >= 0."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    if w < 0.0:
        return -w, -x, -y, -z
    return w, x, y, z


def quaternion_to_euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) of a quaternion body -> NED (normalised first).

    phi, psi in [-pi, pi] (atan2's range: -pi only from a negative zero), theta in
    [-pi/2, pi/2]. InvalidInputError for a zero or non-finite quaternion.
    """
    n2 = w * w + x * x + y * y + z * z
    if not (n2 > 1e-12 and math.isfinite(n2)):
        raise InvalidInputError(
            f"attitude quaternion ({w}, {x}, {y}, {z}) is zero or not finite; "
            "send a unit quaternion (w, x, y, z)"
        )
    inv = 1.0 / math.sqrt(n2)
    w, x, y, z = w * inv, x * inv, y * inv, z * inv
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    theta = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


# --- rotation body -> NED --------------------------------------------------------------------


def _rotation_entries(sf, cf, st, ct, sp, cp):
    """The 9 entries of R = Rz(psi) Ry(theta) Rx(phi), row by row, from the sines and cosines
    of phi (f), theta (t), psi (p): floats or arrays alike."""
    return (
        ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
        ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
        -st, sf * ct, cf * ct,
    )  # fmt: skip


def rotation_rows(phi: float, theta: float, psi: float) -> tuple[float, ...]:
    """R = Rz(psi) Ry(theta) Rx(phi), body -> NED, as 9 floats row by row (the scalar path:
    compute it once, apply it with ``rotate_to_ned`` / ``rotate_to_body``)."""
    return _rotation_entries(
        math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta), math.sin(psi), math.cos(psi)
    )


def rotation_body_to_ned(attitude) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi) for attitude (3,) or (N, 3) [phi, theta, psi] (rad).

    Returns (3, 3) or (N, 3, 3); v_ned = R @ v_frd. InvalidInputError for another shape or
    NaN / Inf.
    """
    att = finite_array(attitude, "attitude")
    if att.shape[-1:] != (3,) or att.ndim > 2:
        raise InvalidInputError(f"attitude: shape {att.shape} given, (3,) or (N, 3) expected")
    s = np.sin(att)
    c = np.cos(att)
    entries = _rotation_entries(s[..., 0], c[..., 0], s[..., 1], c[..., 1], s[..., 2], c[..., 2])
    r = np.empty((*att.shape[:-1], 9))
    for i, entry in enumerate(entries):
        r[..., i] = entry
    return r.reshape((*att.shape[:-1], 3, 3))


def rotate_to_ned(r, vec_body) -> tuple[float, float, float]:
    """R v for R as ``rotation_rows`` gives it: a body FRD vector in NED."""
    a, b, c = vec_body
    return (
        r[0] * a + r[1] * b + r[2] * c,
        r[3] * a + r[4] * b + r[5] * c,
        r[6] * a + r[7] * b + r[8] * c,
    )


def rotate_to_body(r, vec_ned) -> tuple[float, float, float]:
    """R^T v for R as ``rotation_rows`` gives it: a NED vector in the body FRD frame."""
    a, b, c = vec_ned
    return (
        r[0] * a + r[3] * b + r[6] * c,
        r[1] * a + r[4] * b + r[7] * c,
        r[2] * a + r[5] * b + r[8] * c,
    )


def body_to_ned(vec_body, phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """R v: a body FRD vector expressed in NED."""
    return rotate_to_ned(rotation_rows(phi, theta, psi), vec_body)


def ned_to_body(vec_ned, phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """R^T v: a NED vector expressed in the body FRD frame."""
    return rotate_to_body(rotation_rows(phi, theta, psi), vec_ned)
