"""The quadrotor cascade on the nonlinear plant: the thesis start, inversion, bad input."""

import math

import numpy as np
import pytest

from sim.quadrotor import QuadrotorSim
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.vehicles.quadrotor.dynamics import thrust_axis
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

DEG45 = math.radians(45.0)
THESIS_START = np.array([0, 0, -1, 0, 0, 0, DEG45, DEG45, DEG45, 0, 0, 0], dtype=float)


def _settle_time(errors: np.ndarray, bound: float, dt: float) -> float:
    """First time after which the error stays within bound (inf if it never does)."""
    outside = np.flatnonzero(errors > bound)
    if outside.size == 0:
        return 0.0
    if outside[-1] == errors.size - 1:
        return math.inf
    return (outside[-1] + 1) * dt


def test_thesis_start_with_clamp_converges():
    """Issue acceptance: from [0 0 -1 0 0 0 45 45 45 deg 0 0 0] with the 0-100 V^2 clamp."""
    ctrl = QuadrotorCascade()
    plant = QuadrotorSim(substeps=4)
    dt = ctrl.gains.dt
    setpoint = PositionSetpointNed([0.0, 0.0, 0.0], yaw_rad=0.0)
    x = THESIS_START.copy()
    pos_err, att_err, commands = [], [], []
    for _ in range(int(8.0 / dt)):
        u = ctrl.step(x, setpoint, dt)
        commands.append(u)
        x = plant.step(x, u, dt)
        assert np.all(np.isfinite(x))
        pos_err.append(np.linalg.norm(x[:3]))
        att_err.append(np.degrees(np.abs(x[6:9])).max())
    commands = np.array(commands)
    assert commands.min() >= 0.0 and commands.max() <= 100.0
    assert _settle_time(np.array(pos_err), 0.02, dt) <= 5.0
    assert _settle_time(np.array(att_err), 1.0, dt) <= 6.0
    # the start really saturates the motors: the torque-priority path was exercised
    assert commands.max() == 100.0 or commands.min() == 0.0


def test_rate_rows_are_inverted_exactly_when_unsaturated():
    """lambda0 + lambda1 tau = w_d: the rate rows of the Euler-discretised (5.17)."""
    ctrl = QuadrotorCascade()
    x = np.zeros(12)
    x[6:9] = [0.05, -0.03, 0.2]
    x[9:12] = [0.1, -0.2, 0.05]
    ctrl.step(x, PositionSetpointNed([0.1, -0.1, 0.0], yaw_rad=0.0), ctrl.gains.dt)
    last = ctrl.last
    assert not last.allocation.saturated
    tau = last.wrench[0, 1:]
    np.testing.assert_allclose(
        last.lambda0_rate[0] + last.lambda1_rate[0] * tau, last.rate_desired[0], atol=1e-12
    )


def test_hover_command_at_rest_on_setpoint():
    ctrl = QuadrotorCascade()
    u = ctrl.step(np.zeros(12), PositionSetpointNed([0, 0, 0], yaw_rad=0.0), ctrl.gains.dt)
    np.testing.assert_allclose(u, THESIS_QUADROTOR.hover_u_per_motor_v2, atol=1e-9)


def test_tilt_limit_holds_for_a_far_setpoint():
    gains = CascadeGains(tilt_max_rad=math.radians(25.0))
    ctrl = QuadrotorCascade(gains=gains)
    plant = QuadrotorSim(substeps=4)
    x = np.zeros(12)
    x[2] = -10.0
    tilts = []
    for _ in range(int(4.0 / gains.dt)):
        u = ctrl.step(x, PositionSetpointNed([100.0, 50.0, -10.0], yaw_rad=0.0), gains.dt)
        x = plant.step(x, u, gains.dt)
        att_d = ctrl.last.attitude_desired[0]
        tilts.append(math.acos(math.cos(att_d[0]) * math.cos(att_d[1])))
    assert max(tilts) <= math.radians(25.0) + 1e-9
    assert x[0] > 1.0 and x[1] > 0.5  # it did fly towards the setpoint


def test_a_yaw_error_does_not_turn_the_thrust_direction():
    """Roll and pitch are asked at the current yaw: the body z axis they give with it is
    along the thrust the inverted rows ask for, whatever the yaw error (at the desired yaw it
    would point 60 deg off in the horizontal)."""
    ctrl = QuadrotorCascade()
    x = np.zeros(12)
    x[2], x[8] = -10.0, math.radians(60.0)
    ctrl.step(x, PositionSetpointNed([1.0, 0.5, -10.0], yaw_rad=0.0), ctrl.gains.dt)
    phi_d, theta_d, yaw_d = ctrl.last.attitude_desired[0]
    assert yaw_d == 0.0
    b3 = thrust_axis(
        math.sin(phi_d),
        math.cos(phi_d),
        math.sin(theta_d),
        math.cos(theta_d),
        math.sin(x[8]),
        math.cos(x[8]),
    )
    a = ctrl.last.thrust_accel[0]
    np.testing.assert_allclose(b3, -a / np.linalg.norm(a), atol=1e-12)
    assert np.hypot(a[0], a[1]) > 1.0  # a real horizontal demand, not a hover


def test_yaw_none_holds_the_current_heading():
    ctrl = QuadrotorCascade()
    plant = QuadrotorSim(substeps=4)
    x = np.zeros(12)
    x[8] = 0.7
    for _ in range(500):
        u = ctrl.step(x, PositionSetpointNed([1.0, 0.0, 0.0]), ctrl.gains.dt)
        x = plant.step(x, u, ctrl.gains.dt)
    assert abs(x[8] - 0.7) < math.radians(1.0)


def test_bad_input_is_refused_with_a_clear_error():
    ctrl = QuadrotorCascade()
    sp = PositionSetpointNed([0, 0, 0])
    bad = np.zeros(12)
    bad[4] = np.nan
    with pytest.raises(InvalidInputError, match="state"):
        ctrl.step(bad, sp, ctrl.gains.dt)
    with pytest.raises(InvalidInputError, match="designed for"):
        ctrl.step(np.zeros(12), sp, 0.01)
    with pytest.raises(InvalidInputError, match="shape"):
        ctrl.step(np.zeros(11), sp, ctrl.gains.dt)
    with pytest.raises(InvalidInputError, match="PositionSetpointNed"):
        ctrl.step(np.zeros(12), [0, 0, 0], ctrl.gains.dt)


def test_batch_equals_single():
    rng = np.random.default_rng(3)
    n = 5
    states = np.zeros((n, 12))
    states[:, :3] = rng.normal(0, 1, (n, 3))
    states[:, 6:9] = rng.normal(0, 0.3, (n, 3))
    refs = rng.normal(0, 2, (n, 3))
    batch = QuadrotorCascade(n_vehicles=n)
    ub = batch.step_batch(states, refs, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), 0.004)
    for i in range(n):
        single = QuadrotorCascade()
        ui = single.step(states[i], PositionSetpointNed(refs[i], yaw_rad=0.0), 0.004)
        np.testing.assert_allclose(ub[i], ui, atol=1e-12)
