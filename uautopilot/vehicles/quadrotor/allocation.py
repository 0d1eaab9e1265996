"""Motor allocation with torque-priority saturation into the [u_min, u_max] V^2 box.

The exact allocation solves the 4x4 lambda1 system [T, tau_x, tau_y, tau_z] = M u
(``dynamics.allocation_matrix``; docs/thesis.md §5.3: the listing's mixer is not its inverse).
A naive per-motor clamp of that u loses the torque differentials when the collective is near a
limit, and diverges from the thesis's 45-degree start (docs/thesis.md §5.3, §5.5). Here, in
order of priority (as PX4's mixer desaturation does):

1. roll/pitch torques are kept; if their differential alone does not fit in the box, it is
   scaled down (direction kept);
2. yaw torque is kept as far as it fits beside roll/pitch (its share scaled in [0, 1]);
3. the collective is moved (shifted) into the range that fits the differential part.

A feasible request (every motor already in the box) is returned exactly. Vectorised over N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.validate import finite_array
from uautopilot.vehicles.quadrotor.dynamics import allocation_inverse
from uautopilot.vehicles.quadrotor.kernel_ops import ARRAY_OPS, FLOAT_OPS, KernelOps
from uautopilot.vehicles.quadrotor.params import QuadrotorParams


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


@dataclass(frozen=True, slots=True)
class AllocationConstants:
    """The columns of M^-1 per motor, as floats, and the box (what ``allocate_kernel`` reads).

    u_i = c_thrust[i] T + c_roll[i] tau_x + c_pitch[i] tau_y + c_yaw[i] tau_z.
    """

    c_thrust: tuple[float, float, float, float]  # V^2 per N of collective (all > 0)
    c_roll: tuple[float, float, float, float]  # V^2 per N m
    c_pitch: tuple[float, float, float, float]
    c_yaw: tuple[float, float, float, float]
    u_min: float
    u_max: float


def allocation_constants(params: QuadrotorParams) -> AllocationConstants:
    minv = allocation_inverse(params)
    if np.any(minv[:, 0] <= 0.0):
        raise InvalidInputError("allocation: a motor has no share of the collective thrust")
    return AllocationConstants(
        c_thrust=tuple(minv[:, 0].tolist()),
        c_roll=tuple(minv[:, 1].tolist()),
        c_pitch=tuple(minv[:, 2].tolist()),
        c_yaw=tuple(minv[:, 3].tolist()),
        u_min=float(params.u_min_v2),
        u_max=float(params.u_max_v2),
    )


def _pair_bound(db, de, slack, ops: KernelOps):
    """The bound one motor pair puts on s in span(base + s extra) <= width (inf if none).

    db = base_i - base_j, de = extra_i - extra_j. The ordered pair whose extra grows (de > 0:
    (i, j), de < 0: (j, i)) needs db_ordered + s |de| <= width, so s <= (slack - db_ordered) /
    |de|; with de = 0 the pair does not depend on s.
    """
    return ops.divide_positive(slack - ops.where(de > 0.0, db, -db), abs(de), math.inf)


def _largest_share(base, extra, width: float, ops: KernelOps):
    """Largest s in [0, 1] with span(base + s extra) <= width, given span(base) <= width.

    base, extra: the 4 motor components. span is the max over motor pairs (i, j) of
    (base_i - base_j) + s (extra_i - extra_j), so each pair bounds s linearly: exact, no
    iteration.
    """
    b0, b1, b2, b3 = base
    e0, e1, e2, e3 = extra
    slack = width * (1.0 + 1e-12)  # round-off in db must not cut a request that fits exactly
    mn = ops.minimum
    bound = mn(
        mn(
            mn(
                _pair_bound(b0 - b1, e0 - e1, slack, ops), _pair_bound(b0 - b2, e0 - e2, slack, ops)
            ),
            mn(
                _pair_bound(b0 - b3, e0 - e3, slack, ops), _pair_bound(b1 - b2, e1 - e2, slack, ops)
            ),
        ),
        mn(_pair_bound(b1 - b3, e1 - e3, slack, ops), _pair_bound(b2 - b3, e2 - e3, slack, ops)),
    )
    return ops.clip(bound, 0.0, 1.0)


def allocate_kernel(thrust, tau_x, tau_y, tau_z, k: AllocationConstants, ops: KernelOps):
    """Torque-priority allocation of one wrench per vehicle (floats or rows, see kernel_ops).

    Returns (u_request (4 components), u (4), saturated, rp_scale, yaw_scale, thrust_shifted).
    No validation: callers check the wrench is finite.
    """
    mn, mx = ops.minimum, ops.maximum
    ct0, ct1, ct2, ct3 = k.c_thrust
    cr0, cr1, cr2, cr3 = k.c_roll
    cp0, cp1, cp2, cp3 = k.c_pitch
    cy0, cy1, cy2, cy3 = k.c_yaw
    u_min, u_max = k.u_min, k.u_max
    width = u_max - u_min
    # exact solve u = M^-1 wrench, split into collective, roll/pitch and yaw parts
    r0 = tau_x * cr0 + tau_y * cp0
    r1 = tau_x * cr1 + tau_y * cp1
    r2 = tau_x * cr2 + tau_y * cp2
    r3 = tau_x * cr3 + tau_y * cp3
    y0, y1, y2, y3 = tau_z * cy0, tau_z * cy1, tau_z * cy2, tau_z * cy3
    req0 = thrust * ct0 + r0 + y0
    req1 = thrust * ct1 + r1 + y1
    req2 = thrust * ct2 + r2 + y2
    req3 = thrust * ct3 + r3 + y3
    # 1. roll/pitch differential: scaled down (direction kept) if it alone exceeds the box
    span_rp = mx(mx(r0, r1), mx(r2, r3)) - mn(mn(r0, r1), mn(r2, r3))
    rp_scale = ops.where(span_rp > width, width / mx(span_rp, 1e-300), 1.0)
    r0, r1, r2, r3 = r0 * rp_scale, r1 * rp_scale, r2 * rp_scale, r3 * rp_scale
    # 2. yaw: the largest share that fits beside roll/pitch
    yaw_scale = _largest_share((r0, r1, r2, r3), (y0, y1, y2, y3), width, ops)
    d0 = r0 + yaw_scale * y0
    d1 = r1 + yaw_scale * y1
    d2 = r2 + yaw_scale * y2
    d3 = r3 + yaw_scale * y3
    # 3. the collective range that keeps every motor in the box
    lo = mx(mx((u_min - d0) / ct0, (u_min - d1) / ct1), mx((u_min - d2) / ct2, (u_min - d3) / ct3))
    hi = mn(mn((u_max - d0) / ct0, (u_max - d1) / ct1), mn((u_max - d2) / ct2, (u_max - d3) / ct3))
    hi = mx(hi, lo)  # equal when the differential spans the whole box
    t = ops.clip(thrust, lo, hi)
    u0 = ops.clip(d0 + t * ct0, u_min, u_max)
    u1 = ops.clip(d1 + t * ct1, u_min, u_max)
    u2 = ops.clip(d2 + t * ct2, u_min, u_max)
    u3 = ops.clip(d3 + t * ct3, u_min, u_max)
    saturated = (
        (abs(u0 - req0) > 1e-9 * (1.0 + abs(req0)))
        | (abs(u1 - req1) > 1e-9 * (1.0 + abs(req1)))
        | (abs(u2 - req2) > 1e-9 * (1.0 + abs(req2)))
        | (abs(u3 - req3) > 1e-9 * (1.0 + abs(req3)))
    )
    return (
        (req0, req1, req2, req3),
        (u0, u1, u2, u3),
        saturated,
        rp_scale,
        yaw_scale,
        t != thrust,
    )


def single_allocation(result) -> Allocation:
    """An ``allocate_kernel`` result on floats as the unbatched ``Allocation`` (numpy types)."""
    u_request, u, saturated, rp_scale, yaw_scale, shifted = result
    return Allocation(
        u_request=np.array(u_request),
        u=np.array(u),
        saturated=np.bool_(saturated),
        rp_scale=np.float64(rp_scale),
        yaw_scale=np.float64(yaw_scale),
        thrust_shifted=np.bool_(shifted),
    )


def batch_allocation(result) -> Allocation:
    """An ``allocate_kernel`` result on rows of N vehicles as the batched ``Allocation``."""
    u_request, u, saturated, rp_scale, yaw_scale, shifted = result
    return Allocation(
        u_request=np.stack(u_request, axis=1),
        u=np.stack(u, axis=1),
        saturated=saturated,
        rp_scale=rp_scale,
        yaw_scale=yaw_scale,
        thrust_shifted=shifted,
    )


class TorquePriorityAllocator:
    """Wrench [T (N), tau_x, tau_y, tau_z (N m)] -> four squared voltages in the box."""

    def __init__(self, params: QuadrotorParams):
        self.params = params
        self.u_min = params.u_min_v2
        self.u_max = params.u_max_v2
        self.constants = allocation_constants(params)

    def allocate(self, wrench) -> Allocation:
        """wrench (4,) -> unbatched Allocation; (N, 4) -> arrays with a leading N axis."""
        if type(wrench) is np.ndarray and wrench.shape == (4,) and wrench.dtype == np.float64:
            # fast path: one vehicle on Python floats, one finiteness check for the four
            thrust, tau_x, tau_y, tau_z = wrench.tolist()
            if math.isfinite(thrust + tau_x + tau_y + tau_z):
                return single_allocation(
                    allocate_kernel(thrust, tau_x, tau_y, tau_z, self.constants, FLOAT_OPS)
                )
        w = finite_array(wrench, "wrench")
        if w.shape == (4,):
            thrust, tau_x, tau_y, tau_z = w.tolist()
            return single_allocation(
                allocate_kernel(thrust, tau_x, tau_y, tau_z, self.constants, FLOAT_OPS)
            )
        if w.ndim != 2 or w.shape[1] != 4:
            raise InvalidInputError(f"wrench: shape {w.shape} given, (4,) or (N, 4) expected")
        cols = np.ascontiguousarray(w.T)
        result = allocate_kernel(cols[0], cols[1], cols[2], cols[3], self.constants, ARRAY_OPS)
        return batch_allocation(result)
