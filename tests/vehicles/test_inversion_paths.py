"""One inversion: the vehicles' fast per-step paths give what the generic U-state-space solve
``uautopilot.methods.ustatespace.invert`` (thesis eqs. (4.20), (4.21)) gives, on random states.

- the quadrotor cascade's rate rows (inlined in ``cascade_kernel`` on floats);
- the F-16 autopilot's ``RowInversion.solve_rows`` (a 2 x 2 solve on floats, precomputed
  inverse of lambda1) against ``RowInversion.solve`` and against ``invert`` directly.
"""

from __future__ import annotations

import numpy as np
import pytest

from uautopilot.methods.design import lqr
from uautopilot.methods.ustatespace import invert
from uautopilot.vehicles.f16.autopilot import RowInversion
from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed


def test_the_cascade_rate_rows_equal_the_generic_inversion_on_random_states():
    rng = np.random.default_rng(5)
    ctrl = QuadrotorCascade()
    checked = 0
    for _ in range(300):
        x = np.zeros(12)
        x[0:3] = rng.normal(scale=0.05, size=3)
        x[3:6] = rng.normal(scale=0.1, size=3)
        x[6:9] = rng.normal(scale=[0.05, 0.05, 1.0])
        x[9:12] = rng.normal(scale=0.1, size=3)
        sp = PositionSetpointNed(
            x[0:3] + rng.normal(scale=0.05, size=3), yaw_rad=float(x[8] + rng.normal(scale=0.02))
        )
        ctrl.reset()
        ctrl.step(x, sp, ctrl.gains.dt)
        last = ctrl.last
        if np.any(last.allocation.saturated):
            continue  # the allocation changed the torques: not a plain inversion any more
        generic = invert(last.rate_desired[0], last.lambda0_rate[0], np.diag(last.lambda1_rate[0]))
        assert generic.method == "solve"
        np.testing.assert_allclose(last.wrench[0, 1:], generic.u, rtol=1e-12, atol=1e-12)
        checked += 1
    assert checked > 150, f"only {checked} unsaturated states were compared"


def _loop(rng) -> RowInversion:
    """A random stabilisable 4-state, 2-input model with an LQR design, rows 1 and 3."""
    while True:
        g = np.eye(4) + 0.05 * rng.normal(size=(4, 4))
        h = 0.1 * rng.normal(size=(4, 2))
        h[1, 0] += 0.5
        h[3, 1] += 0.5
        try:
            design = lqr(g, h, np.eye(4), np.eye(2), dt=0.01)
        except Exception:  # an unstabilisable draw: take another
            continue
        return RowInversion(g, h, design, (1, 3), x0=rng.normal(size=4), u0=rng.normal(size=2))


@pytest.mark.parametrize("seed", range(5))
def test_row_inversion_fast_path_equals_invert_on_random_states(seed):
    rng = np.random.default_rng(seed)
    loop = _loop(rng)
    wide = np.array([-1e9, -1e9]), np.array([1e9, 1e9])
    for _ in range(200):
        x = rng.normal(size=4)
        x_d = rng.normal(size=4)
        rows = x_d[list(loop.rows)]
        fast, sat = loop.solve_rows(rows, x, None, *wide, keep=0)
        assert not sat.any()
        generic = invert(rows, loop.lambda0(x), loop.lambda1)
        np.testing.assert_allclose(fast, generic.u, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(fast, loop.solve(x, x_d).u, rtol=1e-9, atol=1e-12)


def test_row_inversion_saturated_fast_path_meets_the_priority_row():
    """With one input clipped the fast path keeps the priority row exact: what ``invert``
    gives for that row alone with the clipped input held."""
    rng = np.random.default_rng(9)
    loop = _loop(rng)
    met = 0
    for _ in range(3000):
        x, x_d = rng.normal(size=4), 3.0 * rng.normal(size=4)
        rows = x_d[list(loop.rows)]
        lo, hi = np.array([-0.5, -0.5]), np.array([0.5, 0.5])
        u, sat = loop.solve_rows(rows, x, None, lo, hi, keep=0)
        assert np.all(u >= lo) and np.all(u <= hi)
        if sat[1] and not sat[0]:  # input 1 pinned, input 0 free: row 0 met exactly
            l0 = loop.lambda0(x)
            l1 = loop.lambda1
            alone = invert(
                np.array([rows[0] - l1[0, 1] * u[1]]), np.array([l0[0]]), np.array([[l1[0, 0]]])
            )
            np.testing.assert_allclose(u[0], alone.u[0], rtol=1e-9, atol=1e-12)
            met += 1
    assert met > 10
