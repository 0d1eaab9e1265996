"""Motor allocation with torque-priority saturation into the [u_min, u_max] V^2 box.

The exact allocation solves the 4x4 lambda1 system [T, tau_x, tau_y, tau_z] = M u
(``dynamics.allocation_matrix``; THESIS_NOTES ch. 5: the listing's mixer is not its inverse).
A naive per-motor clamp of that u loses the torque differentials when the collective is near a
limit, and diverges from the thesis's 45-degree start (THESIS_NOTES ch. 5, 5.4.3). Here, in
order of priority (as PX4's mixer desaturation does):

1. roll/pitch torques are kept; if their differential alone does not fit in the box, it is
   scaled down (direction kept);
2. yaw torque is kept as far as it fits beside roll/pitch (its share scaled in [0, 1]);
3. the collective is moved (shifted) into the range that fits the differential part.

A feasible request (every motor already in the box) is returned exactly. Vectorised over N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.quadrotor.dynamics import allocation_inverse
from uautopilot.quadrotor.params import QuadrotorParams
from uautopilot.validate import finite_array


@dataclass(frozen=True)
class Allocation:
    """Result of one allocation, arrays of shape (N, ...) (or unbatched for one vehicle).

    u_request: the exact solve M^-1 wrench before saturation (V^2).
    u: the motor command, every entry in [u_min, u_max] (V^2).
    saturated: the command differs from the request.
    rp_scale, yaw_scale: share of the roll/pitch and yaw differential kept (1 = all).
    thrust_shifted: the collective was moved to make room for the torques.
    """

    u_request: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    rp_scale: np.ndarray
    yaw_scale: np.ndarray
    thrust_shifted: np.ndarray


def _span(v: np.ndarray) -> np.ndarray:
    return v.max(axis=-1) - v.min(axis=-1)


def _largest_share(base: np.ndarray, extra: np.ndarray, width: float) -> np.ndarray:
    """Largest s in [0, 1] with span(base + s extra) <= width, given span(base) <= width.

    span is the max over motor pairs (i, j) of (base_i - base_j) + s (extra_i - extra_j), so
    each pair with extra_i > extra_j bounds s linearly: exact, no iteration.
    """
    db = base[..., :, None] - base[..., None, :]
    de = extra[..., :, None] - extra[..., None, :]
    slack = width * (1.0 + 1e-12)  # round-off in db must not cut a request that fits exactly
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bound = np.where(de > 0.0, (slack - db) / de, np.inf)
    return np.clip(bound.min(axis=(-2, -1)), 0.0, 1.0)


class TorquePriorityAllocator:
    """Wrench [T (N), tau_x, tau_y, tau_z (N m)] -> four squared voltages in the box."""

    def __init__(self, params: QuadrotorParams):
        self.params = params
        self.u_min = params.u_min_v2
        self.u_max = params.u_max_v2
        minv = allocation_inverse(params)
        self._c_thrust = minv[:, 0].copy()  # u per newton of collective (all > 0)
        self._m_rp = minv[:, 1:3].T.copy()  # (2, 4)
        self._m_yaw = minv[:, 3].copy()
        if np.any(self._c_thrust <= 0.0):
            raise InvalidInputError("allocation: a motor has no share of the collective thrust")

    def allocate(self, wrench) -> Allocation:
        w = finite_array(wrench, "wrench")
        single = w.ndim == 1
        w2 = np.atleast_2d(w)
        if w2.ndim != 2 or w2.shape[1] != 4:
            raise InvalidInputError(f"wrench: shape {w.shape} given, (4,) or (N, 4) expected")
        width = self.u_max - self.u_min
        thrust = w2[:, 0]
        u_rp = w2[:, 1:3] @ self._m_rp
        u_yaw = w2[:, 3:4] * self._m_yaw
        u_request = thrust[:, None] * self._c_thrust + u_rp + u_yaw

        span_rp = _span(u_rp)
        rp_scale = np.where(span_rp > width, width / np.maximum(span_rp, 1e-300), 1.0)
        u_rp = u_rp * rp_scale[:, None]
        yaw_scale = _largest_share(u_rp, u_yaw, width)
        u_diff = u_rp + yaw_scale[:, None] * u_yaw
        # collective range that keeps every motor in the box
        lo = ((self.u_min - u_diff) / self._c_thrust).max(axis=-1)
        hi = ((self.u_max - u_diff) / self._c_thrust).min(axis=-1)
        hi = np.maximum(hi, lo)  # equal when the differential spans the whole box
        t = np.clip(thrust, lo, hi)
        u = np.clip(u_diff + t[:, None] * self._c_thrust, self.u_min, self.u_max)
        saturated = np.any(np.abs(u - u_request) > 1e-9 * (1.0 + np.abs(u_request)), axis=-1)
        result = Allocation(
            u_request=u_request,
            u=u,
            saturated=saturated,
            rp_scale=rp_scale,
            yaw_scale=yaw_scale,
            thrust_shifted=t != thrust,
        )
        if single:
            return Allocation(*(getattr(result, f)[0] for f in result.__dataclass_fields__))
        return result
