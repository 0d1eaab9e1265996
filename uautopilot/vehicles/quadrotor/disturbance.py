"""The cascade's disturbance estimate: the measured minus the modelled acceleration, filtered.

The cascade (:mod:`uautopilot.vehicles.quadrotor.cascade`) inverts the translational rows of
the U-state-space model (thesis eq. 4.20 on the Euler-discretised (5.17)),
v(k+1) = lambda0 + lambda1 f/m, lambda0 = v + Ts (g e3 - (kd/m) v), lambda1 = Ts: whatever
the model leaves out (wind's force, a wrong mass or motor constant, a thrust offset) is a
term d of lambda0 the inversion does not cancel, v(k+1) = lambda0 + Ts d + lambda1 f/m, and
only the integrator of the position error would remove it, slowly. Every control step this
stage measures d (docs/thesis.md §5.6, "the disturbance estimate"):

    d_raw(k) = (v(k) - v(k-1)) / Ts - a_model(k-1..k),
    a_model = g e3 - (kd/m) v - (k_T sum u(k-1) / m) b3,

the acceleration measured over the last period (the velocity's difference: what the
simulator's accelerometer reports, ``sim.server``, and what the flight stack receives
identically in ``uautopilot fly`` and over the SITL link) minus what the model says the
command u(k-1) applied over it did (v and the thrust axis b3 averaged over the period's two
ends: the trapezoid), then low-pass filters it, first order, cutoff ``cutoff_hz``:

    d(k) = d(k-1) + alpha (d_raw(k) - d(k-1)),  alpha = 1 - exp(-2 pi f_c Ts),

and clips each component to +/- ``limit_m_s2`` (a bound on what the estimate may cancel: on
the ground the contact force reads as a disturbance). The filter acts on the difference, so
measured and modelled accelerations pass the same filter (INDI's consistency, Tal and
Karaman 2021, there with one filter on both sides). The estimate enters the inversion as
lambda0 + Ts d through the reference's feed-forward slots (``feed_forward``): the
acceleration a_ref - d (the inverted rows then ask f/m - d), and the jerk j_ref + (kd/m) d
(the jerk feed-forward adds (kd/m) a_ref, which must not see the estimate).

Why it does not fight the integrator: d_raw subtracts the modelled effect of the command, so
for an additive disturbance the estimate does not depend on what the controller does (it is
a measurement, not a loop); the closed loop keeps the linear design's poles, the filter's
pole acts on d alone, and the integrator sees only the residual d - d_hat, which decays at
the filter's rate. A thrust-effectiveness error (mass, motor constant) makes it a loop of
gain |1 - m_model / m_true| (0.23 for +30 % mass), stable below 1.

Written once, as plain arithmetic on components and a ``KernelOps`` (floats for one vehicle,
rows for N), like ``cascade_kernel``: ``disturbance_kernel``. ``AccelDisturbanceEstimator``
holds the previous state, command and estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.dynamics import N_STATE, thrust_axis
from uautopilot.vehicles.quadrotor.kernel_ops import ARRAY_OPS, FLOAT_OPS, KernelOps
from uautopilot.vehicles.quadrotor.params import QuadrotorParams

__all__ = [
    "AccelDisturbanceEstimator",
    "DisturbanceConstants",
    "disturbance_kernel",
    "feed_forward",
]


@dataclass(frozen=True, slots=True)
class DisturbanceConstants:
    """What ``disturbance_kernel`` reads: the period (s), gravity (m/s^2), kd/m (1/s), the
    thrust per V^2 over the mass (m/s^2 per V^2), the filter coefficient alpha and the
    per-component bound on the estimate (m/s^2)."""

    ts: float
    gravity: float
    kd_over_m: float
    thrust_gain: float
    alpha: float
    limit: float

    @classmethod
    def build(
        cls, params: QuadrotorParams, dt: float, cutoff_hz: float, limit_m_s2: float
    ) -> DisturbanceConstants:
        if not (math.isfinite(dt) and dt > 0.0):
            raise InvalidInputError(f"disturbance estimate: dt = {dt}: give the period in s")
        if not (math.isfinite(cutoff_hz) and 0.0 < cutoff_hz < 0.5 / dt):
            raise InvalidInputError(
                f"disturbance estimate: cutoff {cutoff_hz} Hz: give a cutoff between 0 and "
                f"the Nyquist frequency {0.5 / dt:g} Hz (or None: no estimate)"
            )
        if not (math.isfinite(limit_m_s2) and limit_m_s2 >= 0.0):
            raise InvalidInputError(
                f"disturbance estimate: limit {limit_m_s2} m/s^2: must be finite and >= 0"
            )
        return cls(
            ts=float(dt),
            gravity=float(params.gravity_m_s2),
            kd_over_m=params.linear_drag_kg_s / params.mass_kg,
            thrust_gain=params.thrust_per_u / params.mass_kg,
            alpha=1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt),
            limit=float(limit_m_s2),
        )


def _axis(s, ops: KernelOps):
    phi, theta, psi = s[6], s[7], s[8]
    return thrust_axis(
        ops.sin(phi), ops.cos(phi), ops.sin(theta), ops.cos(theta), ops.sin(psi), ops.cos(psi)
    )


def disturbance_kernel(s, v_prev, b3_prev, u_prev, d_prev, k: DisturbanceConstants, ops):
    """One step of the estimate (module docstring) for one vehicle (floats) or N (rows).

    s: the 12 state components now; v_prev, b3_prev: the velocity and the body z axis (NED,
    3 components each) one period ago (the ``b3`` this kernel returned then); u_prev: the 4
    motor commands (V^2) applied in between; d_prev: the 3 components of the previous
    estimate (NED, m/s^2). Returns (d, b3): the new estimate and this step's body z axis."""
    ts, kdm, lim, alpha = k.ts, k.kd_over_m, k.limit, k.alpha
    b3 = _axis(s, ops)
    u1, u2, u3, u4 = u_prev
    half_thrust = 0.5 * k.thrust_gain * (u1 + u2 + u3 + u4)  # T/m over 2: the trapezoid
    out = []
    for i, grav in ((0, 0.0), (1, 0.0), (2, k.gravity)):
        v, vp = s[3 + i], v_prev[i]
        modelled = grav - kdm * 0.5 * (v + vp) - half_thrust * (b3[i] + b3_prev[i])
        raw = (v - vp) / ts - modelled
        d = d_prev[i]
        out.append(ops.clip(d + alpha * (raw - d), -lim, lim))
    return (out[0], out[1], out[2]), b3


def feed_forward(acceleration, jerk, d, kd_over_m: float):
    """The reference's acceleration and jerk feed-forward with the estimate ``d`` folded in,
    (a_ref - d, j_ref + (kd/m) d): in ``cascade_kernel`` these make lambda0 + Ts d of the
    inverted rows and keep its jerk feed-forward's (kd/m) a_ref term free of d. Components
    (floats, or rows); returns two tuples of 3."""
    return (
        tuple(a - e for a, e in zip(acceleration, d, strict=True)),
        tuple(j + kd_over_m * e for j, e in zip(jerk, d, strict=True)),
    )


class AccelDisturbanceEstimator:
    """The estimate's state and step: ``update(state, u_prev)`` -> d (NED, m/s^2).

    ``state``: (12,) for one vehicle or (N, 12); ``u_prev``: the command (4,) or (N, 4)
    applied since the previous ``update`` (V^2). The first update after ``reset`` has no
    previous state: it returns zeros. Inputs are trusted (the cascade checks them).
    """

    def __init__(self, constants: DisturbanceConstants) -> None:
        self.constants = constants
        self.reset()

    def reset(self) -> None:
        self._prev = None  # (velocity, body z axis) of the previous update
        self._d = (0.0, 0.0, 0.0)

    @property
    def estimate(self):
        """The latest estimate: 3 components (floats, or rows of N)."""
        return self._d

    def update_components(self, s, u_prev, ops: KernelOps):
        """``update`` on components: s 12 (floats or rows), u_prev 4; the cascade's path."""
        prev = self._prev
        if ops is FLOAT_OPS and prev is not None and type(self._d[0]) is not float:
            # rows of one vehicle (from a batch step) continued on floats
            prev = tuple(tuple(float(np.ravel(c)[0]) for c in part) for part in prev)
            self._d = tuple(float(np.ravel(c)[0]) for c in self._d)
        if prev is None or u_prev is None:  # nothing to difference yet
            zero = 0.0 if ops is FLOAT_OPS else np.zeros_like(s[0])
            self._d = (zero, zero, zero)
            b3 = _axis(s, ops)
        else:
            self._d, b3 = disturbance_kernel(
                s, prev[0], prev[1], u_prev, self._d, self.constants, ops
            )
        self._prev = ((s[3], s[4], s[5]), b3)
        return self._d

    def update(self, state, u_prev) -> np.ndarray:
        """d (3,) for a (12,) state, (N, 3) for (N, 12)."""
        x = np.asarray(state, dtype=float)
        u = np.asarray(u_prev, dtype=float)
        if x.shape[-1:] != (N_STATE,) or u.shape[-1:] != (4,) or x.shape[:-1] != u.shape[:-1]:
            raise InvalidInputError(
                f"disturbance estimate: state {x.shape} and command {u.shape}: give (12,) and "
                "(4,), or (N, 12) and (N, 4)"
            )
        if x.ndim == 1:
            d = self.update_components(x.tolist(), u.tolist(), FLOAT_OPS)
            return np.array(d)
        d = self.update_components(tuple(x.T.copy()), tuple(u.T), ARRAY_OPS)
        return np.stack(d, axis=-1)
