"""One control law, two paths: the cascade and allocation kernels on floats (one vehicle) and on
rows (N vehicles) must give the same numbers, in calm and in saturating states."""

import math

import numpy as np
import pytest

from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade
from uautopilot.vehicles.quadrotor.kernel_ops import ARRAY_OPS, FLOAT_OPS
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

DT = 0.004


def _random_flight_states(rng: np.random.Generator, n: int, spread: float) -> np.ndarray:
    x = np.zeros((n, 12))
    x[:, :3] = rng.normal(0.0, spread, (n, 3))
    x[:, 3:6] = rng.normal(0.0, spread, (n, 3))
    x[:, 6:8] = rng.uniform(-min(0.4 * spread, 1.3), min(0.4 * spread, 1.3), (n, 2))
    x[:, 8] = rng.uniform(-math.pi, math.pi, n)
    x[:, 9:] = rng.normal(0.0, spread, (n, 3))
    return x


def _assert_steps_equal(single, batch, i: int) -> None:
    """Every field of the single controller's last step equals vehicle i of the batch's."""
    for name in ("v_desired", "thrust_accel", "attitude_desired", "rate_desired"):
        np.testing.assert_allclose(
            getattr(single, name)[0], getattr(batch, name)[i], rtol=1e-12, atol=1e-12
        )
    for name in ("lambda0_rate", "lambda1_rate", "wrench"):
        np.testing.assert_allclose(
            getattr(single, name)[0], getattr(batch, name)[i], rtol=1e-12, atol=1e-12
        )
    a, b = single.allocation, batch.allocation
    for name in ("u_request", "u", "rp_scale", "yaw_scale"):
        np.testing.assert_allclose(getattr(a, name)[0], getattr(b, name)[i], rtol=1e-12, atol=1e-12)
    assert a.saturated[0] == b.saturated[i]
    assert a.thrust_shifted[0] == b.thrust_shifted[i]
    assert single.tilt_limited[0] == batch.tilt_limited[i]


def test_float_path_equals_row_path_over_calm_and_saturating_states():
    rng = np.random.default_rng(11)
    n = 60
    # a third near hover, a third manoeuvring, a third far off (tilt limit, motor box)
    x = np.vstack([_random_flight_states(rng, n // 3, s) for s in (0.05, 0.5, 3.0)])
    spread = np.repeat([0.01, 0.3, 2.0], n // 3)[:, None]  # of the setpoint about the state
    p_ref = x[:, :3] + rng.normal(0.0, 1.0, (n, 3)) * spread
    v_ref = rng.normal(0.0, 0.5, (n, 3)) * spread
    a_ref = rng.normal(0.0, 0.5, (n, 3)) * spread
    yaw = x[:, 8] + rng.normal(0.0, 1.0, n) * spread[:, 0]
    batch = QuadrotorCascade(n_vehicles=n)
    singles = [QuadrotorCascade() for _ in range(n)]
    seen_saturated, seen_tilt = set(), set()
    # three periods: the integral is carried, and the middle one holds the heading
    for k in range(3):
        yaw_k = None if k == 1 else yaw
        ub = batch.step_batch(x, p_ref, v_ref, a_ref, yaw_k, DT)
        for i, ctrl in enumerate(singles):
            sp = PositionSetpointNed(p_ref[i], v_ref[i], a_ref[i], None if k == 1 else yaw[i])
            ui = ctrl.step(x[i], sp, DT)
            np.testing.assert_allclose(ui, ub[i], rtol=1e-12, atol=1e-12)
            _assert_steps_equal(ctrl.last, batch.last, i)
        seen_saturated |= set(batch.last.allocation.saturated.tolist())
        seen_tilt |= set(batch.last.tilt_limited.tolist())
    # both branches of the motor box and of the tilt limit were compared
    assert seen_saturated == {False, True} and seen_tilt == {False, True}


def test_step_and_step_batch_share_the_memory_of_one_vehicle():
    """Integral and held heading carry over when one vehicle's controller switches paths."""
    x = np.zeros(12)
    x[:3] = [0.4, -0.3, 0.2]
    x[8] = 0.5
    ref = np.array([[0.0, 0.0, -0.5]])
    sp = PositionSetpointNed(ref[0])  # yaw None: hold the heading of the first step
    only_step = QuadrotorCascade()
    mixed = QuadrotorCascade()
    for k in range(4):
        u_a = only_step.step(x, sp, DT)
        if k % 2:
            u_b = mixed.step_batch(x[None], ref, np.zeros((1, 3)), np.zeros((1, 3)), None, DT)[0]
        else:
            u_b = mixed.step(x, sp, DT)
        np.testing.assert_allclose(u_b, u_a, rtol=1e-12, atol=1e-12)
        x = x + 0.01  # a different state each period
    np.testing.assert_allclose(mixed.last.wrench, only_step.last.wrench, rtol=1e-12, atol=1e-12)


def test_last_step_shapes_are_batched_for_one_vehicle():
    ctrl = QuadrotorCascade()
    assert ctrl.last is None
    u = ctrl.step(np.zeros(12), PositionSetpointNed([0.0, 0.0, -1.0], yaw_rad=0.0), DT)
    last = ctrl.last
    assert u.shape == (4,) and last.wrench.shape == (1, 4) and last.v_desired.shape == (1, 3)
    assert last.allocation.u.shape == (1, 4) and last.allocation.saturated.shape == (1,)
    assert last.tilt_limited.dtype == bool
    np.testing.assert_array_equal(last.allocation.u[0], u)
    # ascending 1 m from rest: the desired next velocity points up (NED -z)
    assert last.v_desired[0, 2] < 0.0


@pytest.mark.parametrize("path", ["step", "step_batch"])
def test_an_overflowing_state_is_refused_not_turned_into_nan(path):
    ctrl = QuadrotorCascade()
    x = np.zeros(12)
    x[3] = 1e308  # finite, but the inversion overflows
    with pytest.raises(InvalidInputError, match="wrench"):
        if path == "step":
            ctrl.step(x, PositionSetpointNed([0.0, 0.0, 0.0]), DT)
        else:
            z = np.zeros((1, 3))
            ctrl.step_batch(x[None], z, z, z, None, DT)


def test_setpoint_written_to_nan_after_construction_is_refused():
    ctrl = QuadrotorCascade()
    sp = PositionSetpointNed([0.0, 0.0, 0.0], velocity_ned=[0.0, 0.0, 0.0])
    sp.velocity_ned[1] = math.nan
    with pytest.raises(InvalidInputError, match="velocity_ned"):
        ctrl.step(np.zeros(12), sp, DT)


def test_float_and_array_ops_agree():
    """minimum, maximum, clip, where and divide_positive exactly; the functions to an ulp."""
    rng = np.random.default_rng(5)
    a = rng.normal(0.0, 2.0, 200)
    b = rng.normal(0.0, 2.0, 200)
    b[::7] = 0.0
    b[::11] = a[::11]
    pairs = list(zip(a.tolist(), b.tolist(), strict=True))
    f, r = FLOAT_OPS, ARRAY_OPS
    np.testing.assert_array_equal(r.minimum(a, b), [f.minimum(x, y) for x, y in pairs])
    np.testing.assert_array_equal(r.maximum(a, b), [f.maximum(x, y) for x, y in pairs])
    np.testing.assert_array_equal(r.clip(a, -1.0, 1.5), [f.clip(x, -1.0, 1.5) for x, _ in pairs])
    np.testing.assert_array_equal(r.where(a > b, a, -b), [f.where(x > y, x, -y) for x, y in pairs])
    rows = r.divide_positive(a, b, math.inf)
    np.testing.assert_array_equal(rows, [f.divide_positive(x, y, math.inf) for x, y in pairs])
    assert np.isinf(rows[b <= 0.0]).all() and np.isfinite(rows[b > 0.0]).all()
    ulp = {"rtol": 4e-16, "atol": 1e-300}
    np.testing.assert_allclose(r.sin(a), [f.sin(x) for x, _ in pairs], **ulp)
    np.testing.assert_allclose(r.cos(a), [f.cos(x) for x, _ in pairs], **ulp)
    np.testing.assert_allclose(r.sqrt(abs(a)), [f.sqrt(abs(x)) for x, _ in pairs], **ulp)
    np.testing.assert_allclose(r.atan2(a, b), [f.atan2(x, y) for x, y in pairs], **ulp)
    np.testing.assert_allclose(r.hypot(a, b), [f.hypot(x, y) for x, y in pairs], **ulp)
    c = np.clip(a, -1.0, 1.0)
    np.testing.assert_allclose(r.asin(c), [f.asin(x) for x in c.tolist()], **ulp)


def test_last_saturated_is_the_record_s_flag():
    single = QuadrotorCascade()
    assert single.last_saturated is None
    calm = PositionSetpointNed([0.0, 0.0, 0.0], yaw_rad=0.0)
    far = PositionSetpointNed([50.0, 0.0, 0.0], yaw_rad=3.0)  # a half turn: yaw saturates
    for sp, want in ((calm, False), (far, True)):
        single.step(np.zeros(12), sp, DT)
        assert single.last_saturated is want
        assert single.last_saturated == bool(np.any(single.last.allocation.saturated))
    batch = QuadrotorCascade(n_vehicles=2)
    z = np.zeros((2, 3))
    batch.step_batch(np.zeros((2, 12)), np.array([[0.0, 0, 0], [50, 0, 0]]), z, z, [0, 3], DT)
    np.testing.assert_array_equal(batch.last.allocation.saturated, [False, True])
    assert batch.last_saturated is True
