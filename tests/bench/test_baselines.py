"""The baseline controllers (bench.baselines, bench.strong_baselines) on the nonlinear plant,
and their pieces.

Flight bounds are measured values with a margin (see each test); the closed-form checks use
the hover linearisation and the allocation matrix.
"""

import math

import numpy as np
import pytest

from bench.baselines import LinearLqrBaseline, LqrWeights, Px4StylePid
from bench.strong_baselines import GeometricGains, IndiController, Se3Controller
from sim.quadrotor import QuadrotorSim, WindModel
from uautopilot.errors import InvalidInputError
from uautopilot.frames import rotation_body_to_ned
from uautopilot.methods.design import lqr
from uautopilot.methods.discretise import zoh
from uautopilot.vehicles.quadrotor.dynamics import (
    VEL,
    allocation_matrix,
    hover_linearisation,
)
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

DT = 0.004
HOVER_U = THESIS_QUADROTOR.hover_u_per_motor_v2
CONTROLLERS = {
    "lqr": LinearLqrBaseline,
    "px4": Px4StylePid,
    "se3": Se3Controller,
    "indi": IndiController,
}


def _fly(ctrl, x0, setpoint, seconds, wind=None):
    plant = QuadrotorSim(substeps=4, wind=wind)
    x = np.array(x0, dtype=float)
    states, commands = [], []
    for _ in range(round(seconds / DT)):
        u = ctrl.step(x, setpoint, DT)
        commands.append(u)
        x = plant.step(x, u, DT)
        states.append(x)
    return np.array(states), np.array(commands)


def _settle_time(errors: np.ndarray, bound: float) -> float:
    """First time after which the error stays within bound (inf if it never does)."""
    outside = np.flatnonzero(errors > bound)
    if outside.size == 0:
        return 0.0
    if outside[-1] == errors.size - 1:
        return math.inf
    return (outside[-1] + 1) * DT


@pytest.mark.parametrize("name", CONTROLLERS)
def test_hovers_within_5_cm_in_gusts(name):
    """5 s at a hover setpoint, from a 2/-2/5 deg attitude offset, in 0.1 m/s gusts.

    Measured maximum distance from the setpoint: 2.6 cm (LQR), 3.7 cm (PX4-style); with the
    gusts at 0.2 m/s both exceed 5 cm at some point (the vehicle's drag kd/m = 0.5 1/s turns
    wind into force), so the test would catch a controller that holds position worse.
    """
    ctrl = CONTROLLERS[name]()
    x0 = np.zeros(12)
    x0[2] = -10.0
    x0[6:9] = np.radians([2.0, -2.0, 5.0])
    gusts = WindModel(gust_std_ned_mps=(0.1, 0.1, 0.1), gust_time_constant_s=1.0, seed=1)
    target = np.array([0.0, 0.0, -10.0])
    states, commands = _fly(ctrl, x0, PositionSetpointNed(target, yaw_rad=0.0), 5.0, gusts)
    assert np.linalg.norm(states[:, :3] - target, axis=1).max() < 0.05
    assert abs(states[-1, 8]) < math.radians(1.0)  # the yaw offset was removed
    assert commands.min() >= 0.0 and commands.max() <= 100.0


@pytest.mark.parametrize(
    ("name", "settle_max_s", "overshoot_max_m", "altitude_max_m"),
    [
        # measured 4.22 s and no overshoot (the LQR is well damped with these weights)
        ("lqr", 5.0, 0.05, 0.2),
        # measured 5.53 s and 0.34 m: PX4's default position / velocity gains are soft
        ("px4", 6.5, 0.5, 0.2),
        # measured 2.88 s, 1.15 m, 0.56 m: the cascade's gains with its integral (the cascade
        # itself overshoots 0.86 m) and no tilt limit: the 85 m/s^2 asked at first tilts it
        # far and the collective on the tilted axis cannot hold the altitude
        ("se3", 3.5, 1.4, 0.7),
        # measured 1.99 s, 0.43 m, 0.56 m: the same P/D gains, no integral
        ("indi", 2.5, 0.6, 0.7),
    ],
)
def test_reaches_a_5_m_step(name, settle_max_s, overshoot_max_m, altitude_max_m):
    ctrl = CONTROLLERS[name]()
    x0 = np.zeros(12)
    x0[2] = -10.0
    target = np.array([5.0, 0.0, -10.0])
    states, commands = _fly(ctrl, x0, PositionSetpointNed(target, yaw_rad=0.0), 8.0)
    errors = np.linalg.norm(states[:, :3] - target, axis=1)
    assert _settle_time(errors, 0.1) <= settle_max_s
    assert states[:, 0].max() - 5.0 < overshoot_max_m
    assert np.abs(states[:, 2] + 10.0).max() < altitude_max_m  # (LQR, PX4: 0.12, 0.07 m)
    assert commands.min() >= 0.0 and commands.max() <= 100.0


@pytest.mark.parametrize("name", CONTROLLERS)
def test_hover_command_at_rest_on_the_setpoint(name):
    ctrl = CONTROLLERS[name]()
    x = np.zeros(12)
    x[2] = -3.0
    u = ctrl.step(x, PositionSetpointNed([0.0, 0.0, -3.0], yaw_rad=0.0), DT)
    np.testing.assert_allclose(u, HOVER_U, atol=1e-9)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_bad_input_is_refused(name):
    ctrl = CONTROLLERS[name]()
    sp = PositionSetpointNed([0.0, 0.0, 0.0])
    bad = np.zeros(12)
    bad[7] = np.nan
    with pytest.raises(InvalidInputError, match="state"):
        ctrl.step(bad, sp, DT)
    with pytest.raises(InvalidInputError, match="shape"):
        ctrl.step(np.zeros(11), sp, DT)
    with pytest.raises(InvalidInputError, match="designed for"):
        ctrl.step(np.zeros(12), sp, 0.01)
    with pytest.raises(InvalidInputError, match="PositionSetpointNed"):
        ctrl.step(np.zeros(12), [0.0, 0.0, 0.0], DT)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_reset_forgets_the_memory(name):
    """After reset the controller answers as a fresh one (integrators, filters, held yaw)."""
    ctrl = CONTROLLERS[name]()
    x = np.zeros(12)
    x[0], x[8], x[4] = 1.0, 0.3, 0.5
    sp = PositionSetpointNed([0.0, 0.0, 0.0])
    first = ctrl.step(x, sp, DT)
    for _ in range(50):
        ctrl.step(x * 1.1, sp, DT)
    ctrl.reset()
    np.testing.assert_allclose(ctrl.step(x, sp, DT), first, atol=1e-12)


def test_lqr_gain_at_a_heading_is_the_lqr_designed_there():
    """K(0) on errors rotated into the heading frame == dlqr on hover_linearisation(psi)."""
    weights = LqrWeights()
    ctrl = LinearLqrBaseline(weights=weights)
    psi = 2.1
    a, b = hover_linearisation(THESIS_QUADROTOR, psi)
    g, h = zoh(a, b, DT)
    k_psi = lqr(g, h, np.diag(weights.q_diagonal()), np.diag(weights.r_diagonal()), dt=DT).K
    rng = np.random.default_rng(7)
    x = rng.normal(0.0, 0.05, 12)
    x[8] = psi + 0.03
    sp = PositionSetpointNed([0.02, -0.01, 0.03], yaw_rad=psi)
    x_ref, u_ref = ctrl.reference(sp, psi)
    want = u_ref - k_psi @ (x - x_ref)
    np.testing.assert_allclose(ctrl.step(x, sp, DT), want, rtol=1e-7, atol=1e-7)


def test_lqr_reference_is_an_equilibrium_of_the_linear_model():
    """At (x_ref, u_ref) the linear model's acceleration is the feed-forward one: the tilt and
    collective of the reference pay for the drag of the feed-forward velocity."""
    ctrl = LinearLqrBaseline()
    psi = 0.8
    a, b = hover_linearisation(THESIS_QUADROTOR, psi)
    v_ff = np.array([2.0, -1.0, 0.5])
    a_ff = np.array([0.3, 0.2, -0.4])
    sp = PositionSetpointNed([1.0, 2.0, -3.0], velocity_ned=v_ff, acceleration_ned=a_ff)
    x_ref, u_ref = ctrl.reference(sp, psi)
    dx = x_ref.copy()
    dx[:3] = 0.0  # position does not enter the dynamics
    dx[8] = 0.0  # the model is linearised at psi: yaw deviation 0
    x_dot = a @ dx + b @ (u_ref - HOVER_U)
    np.testing.assert_allclose(x_dot[VEL], a_ff, atol=1e-12)
    np.testing.assert_allclose(x_dot[:3], v_ff, atol=1e-12)


def test_lqr_clamps_each_motor():
    ctrl = LinearLqrBaseline()
    u = ctrl.step(np.zeros(12), PositionSetpointNed([0.0, 0.0, 20.0], yaw_rad=0.0), DT)
    np.testing.assert_allclose(u, 0.0)  # 20 m too high: all motors cut, not negative
    u = ctrl.step(np.zeros(12), PositionSetpointNed([0.0, 0.0, -20.0], yaw_rad=0.0), DT)
    np.testing.assert_allclose(u, 100.0)


def _quat_to_dcm(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.mark.parametrize(
    "attitude", [(0.0, 0.0, 0.7), (0.3, -0.2, 1.0), (-0.5, 0.4, -2.5), (0.1, 0.6, 3.0)]
)
def test_px4_thrust_to_attitude_is_the_zyx_attitude_of_that_thrust_and_yaw(attitude):
    """PX4's bodyzToAttitude puts body x in the vertical plane of the yaw, as ZYX Euler angles
    do, so the thrust axis -R e3 of (phi, theta, psi) and psi give back R itself."""
    r = rotation_body_to_ned(attitude)
    thrust = -0.6 * r[:, 2]
    q = Px4StylePid.thrust_to_attitude(thrust, attitude[2])
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-12)
    np.testing.assert_allclose(_quat_to_dcm(q), r, atol=1e-12)


def test_px4_mixer_is_the_allocation_inverse_and_shifts_the_collective():
    ctrl = Px4StylePid()
    torque = np.array([0.1, -0.05, 0.2])
    u = ctrl.mix(0.4, torque)
    wrench = allocation_matrix(THESIS_QUADROTOR) @ u
    np.testing.assert_allclose(wrench[0], 0.4 * ctrl.thrust_max_n, rtol=1e-12)
    np.testing.assert_allclose(wrench[1:], torque * ctrl.torque_max, rtol=1e-12)
    # near full collective a roll request does not fit: the collective moves down and the
    # roll torque is kept, where a plain clamp would have lost half of it
    u = ctrl.mix(0.95, np.array([0.3, 0.0, 0.0]))
    assert u.max() <= 100.0 and u.min() >= 0.0
    tau_x = (allocation_matrix(THESIS_QUADROTOR) @ u)[1]
    np.testing.assert_allclose(tau_x, 0.3 * ctrl.torque_max[0], rtol=1e-9)


def test_se3_collective_is_the_cascade_s_with_the_gains_read_off_it():
    """The gains from ``GeometricGains.from_cascade`` make SE(3) + integral + drag
    feed-forward the cascade's outer loop: the same thrust vector, so the same collective
    on the current thrust axis (below the tilt limit), at any state."""
    from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade

    cascade, se3 = QuadrotorCascade(), Se3Controller(gains=GeometricGains.from_cascade())
    rng = np.random.default_rng(3)
    hover = np.zeros(12)
    hover[2] = -10.0
    for _ in range(20):
        x = hover + rng.normal(0.0, [0.02] * 3 + [0.05] * 3 + [0.05] * 3 + [0.1] * 3)
        sp = PositionSetpointNed(
            [0.1, -0.2, -10.0], velocity_ned=[0.5, 0.2, 0.0], acceleration_ned=[0.3, 0.0, 0.1]
        )
        cascade.reset()  # the integrals freeze on different saturations (the torques differ)
        se3.reset()
        cascade.step(x, sp, DT)
        se3.step(x, sp, DT)
        assert not cascade.last.tilt_limited[0]
        np.testing.assert_allclose(
            se3.last.allocation.u_request.sum(),
            cascade.last.allocation.u_request.sum(),
            rtol=1e-9,
        )


def test_indi_holds_the_altitude_of_a_heavier_vehicle_without_an_integral():
    """30 % more mass than it believes: INDI's thrust increments follow the measured
    acceleration, so the altitude comes back (a P/D law alone would sag by dW / (m k_p))."""
    from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR as P

    heavy = P.with_mismatch(mass_scale=1.3)
    plant = QuadrotorSim(heavy, substeps=4)
    ctrl = IndiController(P)
    x = np.zeros(12)
    x[2] = -10.0
    sp = PositionSetpointNed([0.0, 0.0, -10.0], yaw_rad=0.0)
    for _ in range(round(4.0 / DT)):
        x = plant.step(x, ctrl.step(x, sp, DT), DT)
    sag_pd = 0.3 * 9.81 / ctrl.gains.k_p[1]  # 0.17 m
    assert abs(x[2] + 10.0) < 0.02 < sag_pd
