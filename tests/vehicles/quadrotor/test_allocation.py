"""Torque-priority allocation: always inside the box, exact when the request is feasible."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uautopilot.vehicles.quadrotor.allocation import TorquePriorityAllocator
from uautopilot.vehicles.quadrotor.dynamics import inputs_from_wrench, wrench_from_inputs
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

ALLOC = TorquePriorityAllocator(THESIS_QUADROTOR)
finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(thrust=st.floats(-50, 100), tx=finite, ty=finite, tz=finite)
def test_any_request_lands_in_the_box(thrust, tx, ty, tz):
    res = ALLOC.allocate([thrust, tx / 100, ty / 100, tz / 1000])
    assert np.all(res.u >= 0.0) and np.all(res.u <= 100.0)
    assert np.all(np.isfinite(res.u))


@settings(max_examples=300, deadline=None)
@given(u=st.lists(st.floats(0.0, 100.0), min_size=4, max_size=4))
def test_feasible_request_is_reproduced_exactly(u):
    wrench = wrench_from_inputs(np.array(u), THESIS_QUADROTOR)
    res = ALLOC.allocate(wrench)
    np.testing.assert_allclose(res.u, u, atol=1e-9)
    assert not res.saturated


@settings(max_examples=200, deadline=None)
@given(
    u=st.lists(st.floats(0.0, 100.0), min_size=4, max_size=4),
    extra=st.floats(-200.0, 200.0),
)
def test_collective_out_of_range_keeps_the_torques(u, extra):
    """Only the collective is infeasible: the differential torques are kept exactly."""
    wrench = wrench_from_inputs(np.array(u), THESIS_QUADROTOR)
    wrench[0] += extra * THESIS_QUADROTOR.thrust_per_u
    res = ALLOC.allocate(wrench)
    got = wrench_from_inputs(res.u, THESIS_QUADROTOR)
    np.testing.assert_allclose(got[1:], wrench[1:], atol=1e-9)
    assert np.all(res.u >= 0.0) and np.all(res.u <= 100.0)


def test_roll_pitch_kept_before_yaw():
    # roll/pitch that fit, plus a yaw torque that does not: yaw is cut, roll/pitch kept
    u = inputs_from_wrench([4.9, 0.3, 0.2, 0.0], THESIS_QUADROTOR)
    assert np.all((u >= 0) & (u <= 100))
    res = ALLOC.allocate([4.9, 0.3, 0.2, 0.2])
    got = wrench_from_inputs(res.u, THESIS_QUADROTOR)
    np.testing.assert_allclose(got[1:3], [0.3, 0.2], atol=1e-9)
    assert 0.0 <= res.yaw_scale < 1.0 and res.saturated


def test_roll_too_large_is_scaled_in_direction():
    res = ALLOC.allocate([4.9, 3.0, 1.5, 0.0])  # needs a 400 V^2 differential
    got = wrench_from_inputs(res.u, THESIS_QUADROTOR)
    assert abs(got[1] / got[2] - 2.0) < 1e-9
    assert res.rp_scale < 1.0


def test_batch_equals_single():
    rng = np.random.default_rng(1)
    w = np.column_stack(
        [rng.uniform(0, 14, 50), rng.normal(0, 0.5, (50, 2)), rng.normal(0, 0.05, 50)]
    )
    batch = ALLOC.allocate(w).u
    single = np.array([ALLOC.allocate(row).u for row in w])
    np.testing.assert_allclose(batch, single, atol=1e-12)
