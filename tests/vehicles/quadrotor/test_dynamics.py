"""Quadrotor parameters and equations (thesis ch. 5, eq. 5.17 corrected) against closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uautopilot.errors import InvalidInputError
from uautopilot.frames import rotation_body_to_ned
from uautopilot.vehicles.quadrotor import dynamics as dyn
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams

P = THESIS_QUADROTOR
G = 9.81
KC = 3e-6 * 1e4  # k cm, N / V^2
LKC = 0.25 * KC
BC = 1e-7 * 1e4


def random_states(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 12))
    x[:, dyn.ATT] = rng.uniform(-1.2, 1.2, size=(n, 3))
    return x


# --- parameters ---------------------------------------------------------------------------


def test_thesis_parameters_and_derived_values():
    assert P.mass_kg == 0.5 and P.arm_length_m == 0.25
    assert (P.ixx_kg_m2, P.iyy_kg_m2, P.izz_kg_m2) == (5e-3, 5e-3, 1e-2)
    assert P.thrust_per_u == pytest.approx(0.03, rel=1e-12)
    assert P.thrust_per_u / P.mass_kg == pytest.approx(0.06, rel=1e-12)  # docs/thesis.md §5.1
    assert P.hover_u_per_motor_v2 == pytest.approx(40.875, rel=1e-12)
    assert 4 * P.hover_u_per_motor_v2 == pytest.approx(163.5, rel=1e-12)
    assert P.max_thrust_to_weight == pytest.approx(12.0 / 4.905, rel=1e-12)
    assert round(P.max_thrust_to_weight, 2) == 2.45
    assert (P.u_min_v2, P.u_max_v2, P.motor_time_constant_s) == (0.0, 100.0, None)


@pytest.mark.parametrize(
    "field, value",
    [
        ("mass_kg", -0.5),
        ("mass_kg", 0.0),
        ("ixx_kg_m2", float("nan")),
        ("izz_kg_m2", -1.0),  # what the listing's "Izz = 1-2" evaluates to
        ("linear_drag_kg_s", -0.1),
        ("u_max_v2", -1.0),
        ("motor_time_constant_s", 0.0),
        ("thrust_coeff", "3e-6"),
    ],
)
def test_invalid_parameters_are_refused(field, value):
    with pytest.raises(InvalidInputError, match=field):
        dataclasses.replace(P, **{field: value})


def test_parameters_that_cannot_hover_are_refused():
    with pytest.raises(InvalidInputError, match="cannot hover"):
        dataclasses.replace(P, u_max_v2=40.0)  # 4 * 0.03 * 40 = 4.8 N < 4.905 N


def test_with_mismatch_scales_and_validates():
    q = P.with_mismatch(mass_scale=1.3, inertia_scale=(1.3, 0.7, 1.0), linear_drag_scale=2.0)
    assert q.mass_kg == pytest.approx(0.65)
    assert q.inertia_kg_m2 == pytest.approx((6.5e-3, 3.5e-3, 1e-2))
    assert q.linear_drag_kg_s == pytest.approx(0.5)
    assert q.thrust_coeff == P.thrust_coeff and P.mass_kg == 0.5  # the original is unchanged
    with pytest.raises(InvalidInputError, match="mass_scale"):
        P.with_mismatch(mass_scale=0.0)
    with pytest.raises(InvalidInputError, match="inertia_scale"):
        P.with_mismatch(inertia_scale=(1.0, 2.0))
    with pytest.raises(InvalidInputError, match="inertia_scale_y"):
        P.with_mismatch(inertia_scale=(1.0, float("inf"), 1.0))


# --- allocation ---------------------------------------------------------------------------


def test_allocation_rows_match_thesis_torques():
    u = np.array([10.0, 20.0, 35.0, 70.0])
    t, tx, ty, tz = dyn.wrench_from_inputs(u, P)
    assert t == pytest.approx(KC * 135.0, rel=1e-12)  # (5.8)
    assert tx == pytest.approx(LKC * (10.0 - 35.0), rel=1e-12)  # (5.14)
    assert ty == pytest.approx(LKC * (20.0 - 70.0), rel=1e-12)
    assert tz == pytest.approx(BC * (10.0 - 20.0 + 35.0 - 70.0), rel=1e-12)  # (5.15)


def test_allocation_inverse_equals_the_documented_closed_form():
    # docs/thesis.md §5.3: u1 = S/4 + Rl/2 + D/4, u2 = S/4 + P/2 - D/4, u3 = S/4 - Rl/2 + D/4,
    # u4 = S/4 - P/2 - D/4 with S = T/(k cm), Rl = tau_x/(L k cm), P = tau_y/(L k cm),
    # D = tau_z/(b cm).
    closed = np.array(
        [
            [0.25 / KC, 0.5 / LKC, 0.0, 0.25 / BC],
            [0.25 / KC, 0.0, 0.5 / LKC, -0.25 / BC],
            [0.25 / KC, -0.5 / LKC, 0.0, 0.25 / BC],
            [0.25 / KC, 0.0, -0.5 / LKC, -0.25 / BC],
        ]
    )
    inv = dyn.allocation_inverse(P)
    np.testing.assert_allclose(inv, closed, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(inv @ dyn.allocation_matrix(P), np.eye(4), atol=1e-12)
    rng = np.random.default_rng(3)
    u = rng.uniform(0, 100, size=(7, 4))
    back = dyn.inputs_from_wrench(dyn.wrench_from_inputs(u, P), P)
    np.testing.assert_allclose(back, u, rtol=0, atol=1e-10)


# --- equations ----------------------------------------------------------------------------


def test_hover_is_an_equilibrium_at_any_yaw_and_position():
    x = np.zeros((3, 12))
    x[:, dyn.POS] = [[1.0, -2.0, -10.0], [0.0, 0.0, 0.0], [5.0, 5.0, -1.0]]
    x[:, dyn.PSI] = [0.0, math.pi / 4, -2.5]
    xd = dyn.derivative(x, dyn.hover_input(P), P)
    np.testing.assert_allclose(xd, 0.0, atol=1e-12)


def test_affine_split_reproduces_the_full_derivative():
    x = random_states(50)
    u = np.random.default_rng(2).uniform(0, 100, size=(50, 4))
    wind = np.random.default_rng(4).normal(size=(50, 3))
    full = dyn.derivative(x, u, P, wind_ned=wind)
    split = dyn.drift(x, P, wind_ned=wind) + np.einsum("nij,nj->ni", dyn.input_matrix(x, P), u)
    np.testing.assert_allclose(split, full, rtol=1e-12, atol=1e-12)
    # only velocity and rate rows are actuated
    g = dyn.input_matrix(x, P)
    assert np.all(g[:, dyn.POS] == 0.0) and np.all(g[:, dyn.ATT] == 0.0)


def test_single_state_matches_batch_row():
    x = random_states(4)
    u = np.array([[10, 50, 30, 90], [0, 0, 0, 0], [100, 100, 0, 0], [40, 41, 42, 43.0]])
    batch = dyn.derivative(x, u, P, wind_ned=[1.0, -2.0, 0.5])
    for i in range(4):
        one = dyn.derivative(x[i], u[i], P, wind_ned=[1.0, -2.0, 0.5])
        assert one.shape == (12,)
        np.testing.assert_allclose(one, batch[i], rtol=1e-14, atol=1e-14)
    assert dyn.drift(x[0], P).shape == (12,)
    assert dyn.input_matrix(x[0], P).shape == (12, 4)


def test_free_fall_and_drag_rows_in_ned():
    x = np.zeros(12)
    x[dyn.VEL] = [2.0, -1.0, 3.0]
    xd = dyn.derivative(x, np.zeros(4), P)
    # gravity is +z (down) in NED; drag -kd/m v with kd/m = 0.5 1/s
    np.testing.assert_allclose(xd[dyn.VEL], [-1.0, 0.5, G - 1.5], rtol=1e-14)
    np.testing.assert_allclose(xd[dyn.POS], x[dyn.VEL])
    # drag acts on the air-relative velocity: moving with the wind there is none
    xd = dyn.derivative(x, np.zeros(4), P, wind_ned=x[dyn.VEL])
    np.testing.assert_allclose(xd[dyn.VEL], [0.0, 0.0, G], atol=1e-15)


def test_thrust_tilts_the_right_way():
    u = dyn.hover_input(P)
    x = np.zeros(12)
    x[dyn.THETA] = 0.2  # nose up: thrust tilts back, accelerates towards -x (south)
    assert dyn.derivative(x, u, P)[dyn.VX] == pytest.approx(-G * math.sin(0.2), rel=1e-12)
    x = np.zeros(12)
    x[dyn.PHI] = 0.2  # right wing down: accelerates towards +y (east)
    assert dyn.derivative(x, u, P)[dyn.VY] == pytest.approx(G * math.sin(0.2), rel=1e-12)
    x[dyn.PSI] = math.pi / 2  # same roll, heading east: accelerates towards south (-x)
    xd = dyn.derivative(x, u, P)
    assert xd[dyn.VX] == pytest.approx(-G * math.sin(0.2), rel=1e-12)
    assert xd[dyn.VY] == pytest.approx(0.0, abs=1e-12)


def test_rotation_matrix_is_standard_zyx():
    att = np.random.default_rng(5).uniform(-3, 3, size=(6, 3))
    r = rotation_body_to_ned(att)  # the one rotation (uautopilot.frames)
    for (phi, th, psi), ri in zip(att, r, strict=True):
        rx = np.array(
            [[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]]
        )
        ry = np.array(
            [[math.cos(th), 0, math.sin(th)], [0, 1, 0], [-math.sin(th), 0, math.cos(th)]]
        )
        rz = np.array(
            [[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]]
        )
        np.testing.assert_allclose(ri, rz @ ry @ rx, atol=1e-14)
        np.testing.assert_allclose(ri.T @ ri, np.eye(3), atol=1e-14)
    # the input matrix's velocity columns are -(k cm / m) R e3
    x = np.zeros((6, 12))
    x[:, dyn.ATT] = att
    np.testing.assert_allclose(
        dyn.input_matrix(x, P)[:, dyn.VEL, 0], -0.06 * r[:, :, 2], rtol=1e-12
    )


def test_horizontal_thrust_map_is_regular_at_45_deg_yaw():
    # docs/thesis.md §5.2: with the printed v_y sign the map (phi, theta) -> horizontal thrust is
    # singular at psi = 45 deg. With the standard matrix its Jacobian has determinant 1.
    eps = 1e-6

    def horizontal(phi, theta):
        x = np.zeros(12)
        x[dyn.PHI], x[dyn.THETA], x[dyn.PSI] = phi, theta, math.pi / 4
        return dyn.input_matrix(x, P)[dyn.VX : dyn.VZ, 0] / -0.06

    jac = np.column_stack(
        [
            (horizontal(eps, 0) - horizontal(-eps, 0)) / (2 * eps),
            (horizontal(0, eps) - horizontal(0, -eps)) / (2 * eps),
        ]
    )
    assert abs(np.linalg.det(jac)) == pytest.approx(1.0, rel=1e-8)
    s = math.sqrt(0.5)
    printed = np.array([[s, s], [s, s]])  # d/d(phi, theta) of the printed rows at 0, 0, 45 deg
    assert abs(np.linalg.det(printed)) < 1e-15


def test_euler_kinematics_follow_5_16():
    x = random_states(20)
    xd = dyn.drift(x, P)
    phi, th = x[:, dyn.PHI], x[:, dyn.THETA]
    p, q, r = x[:, dyn.P], x[:, dyn.Q], x[:, dyn.R]
    np.testing.assert_allclose(xd[:, dyn.THETA], q * np.cos(phi) - r * np.sin(phi), rtol=1e-12)
    np.testing.assert_allclose(
        xd[:, dyn.PHI], p + (q * np.sin(phi) + r * np.cos(phi)) * np.tan(th), rtol=1e-12
    )
    w = dyn.euler_rate_matrix(x[:, dyn.ATT])
    np.testing.assert_allclose(
        xd[:, dyn.ATT], np.einsum("nij,nj->ni", w, x[:, dyn.RATE]), rtol=1e-12, atol=1e-14
    )


def test_rate_rows_follow_eulers_equation():
    # I w_dot = tau - w x (I w)  (5.10), with unequal inertias so every gyroscopic term counts
    q_par = P.with_mismatch(inertia_scale=(1.3, 0.7, 1.0))
    inertia = np.array(q_par.inertia_kg_m2)
    x = random_states(30)
    u = np.random.default_rng(6).uniform(0, 100, size=(30, 4))
    tau = dyn.wrench_from_inputs(u, q_par)[:, 1:]
    w = x[:, dyn.RATE]
    expected = (tau - np.cross(w, w * inertia)) / inertia
    np.testing.assert_allclose(dyn.derivative(x, u, q_par)[:, dyn.RATE], expected, rtol=1e-12)
    # the printed (5.13) sign would be the opposite: for p = 0, q = 1, r = 1 and Iyy < Izz,
    # Euler gives p_dot = (Iyy - Izz)/Ixx q r < 0
    x1 = np.zeros(12)
    x1[dyn.Q] = x1[dyn.R] = 1.0
    pd = dyn.drift(x1, q_par)[dyn.P]
    assert pd == pytest.approx((3.5e-3 - 1e-2) / 6.5e-3, rel=1e-12) and pd < 0


def test_torque_signs_and_magnitudes():
    h = P.hover_u_per_motor_v2
    x = np.zeros(12)
    xd = dyn.derivative(x, [h + 5, h, h - 5, h], P)  # more thrust on motor 1 (left)
    assert xd[dyn.P] == pytest.approx(LKC * 10 / 5e-3, rel=1e-12) and xd[dyn.P] > 0  # 1.5 * 10
    xd = dyn.derivative(x, [h, h + 5, h, h - 5], P)  # more thrust at the front
    assert xd[dyn.Q] == pytest.approx(LKC * 10 / 5e-3, rel=1e-12)
    xd = dyn.derivative(x, [h + 5, h - 5, h + 5, h - 5], P)
    assert xd[dyn.R] == pytest.approx(BC * 20 / 1e-2, rel=1e-12) and xd[dyn.R] > 0
    assert xd[dyn.VZ] == pytest.approx(0.0, abs=1e-12)  # the differentials keep the collective


def test_hover_linearisation_matches_finite_differences():
    for yaw in (0.0, 0.7):
        a, b = dyn.hover_linearisation(P, yaw_rad=yaw)
        x0 = np.zeros(12)
        x0[dyn.PSI] = yaw
        u0 = dyn.hover_input(P)
        eps = 1e-6
        a_fd = np.column_stack(
            [
                (dyn.derivative(x0 + eps * e, u0, P) - dyn.derivative(x0 - eps * e, u0, P))
                / (2 * eps)
                for e in np.eye(12)
            ]
        )
        b_fd = np.column_stack(
            [
                (dyn.derivative(x0, u0 + eps * e, P) - dyn.derivative(x0, u0 - eps * e, P))
                / (2 * eps)
                for e in np.eye(4)
            ]
        )
        np.testing.assert_allclose(a, a_fd, atol=1e-7)
        np.testing.assert_allclose(b, b_fd, atol=1e-7)
    a, b = dyn.hover_linearisation(P)
    assert a[dyn.VX, dyn.THETA] == -G and a[dyn.VY, dyn.PHI] == G
    assert a[dyn.VX, dyn.VX] == -0.5
    np.testing.assert_allclose(b[dyn.VZ], [-0.06] * 4, rtol=1e-12)
    np.testing.assert_allclose(b[dyn.P], [1.5, 0, -1.5, 0], rtol=1e-12)
    np.testing.assert_allclose(b[dyn.Q], [0, 1.5, 0, -1.5], rtol=1e-12)
    np.testing.assert_allclose(b[dyn.R], [0.1, -0.1, 0.1, -0.1], rtol=1e-12)


# --- bad input ----------------------------------------------------------------------------


def test_bad_inputs_raise_clear_errors():
    x = np.zeros(12)
    with pytest.raises(InvalidInputError, match="x: shape"):
        dyn.derivative(np.zeros(11), np.zeros(4), P)
    with pytest.raises(InvalidInputError, match="NaN"):
        dyn.derivative(np.full(12, np.nan), np.zeros(4), P)
    with pytest.raises(InvalidInputError, match="u: "):
        dyn.derivative(x, [1.0, np.inf, 0, 0], P)
    with pytest.raises(InvalidInputError, match="u: shape"):
        dyn.derivative(x, np.zeros((2, 4)), P)
    with pytest.raises(InvalidInputError, match="wind_ned"):
        dyn.drift(x, P, wind_ned=[1.0, 2.0])
    x[dyn.THETA] = math.pi / 2
    with pytest.raises(InvalidInputError, match="90 deg"):
        dyn.drift(x, P)


def test_params_are_hashable_for_the_constant_cache():
    q = dataclasses.replace(P, mass_kg=0.6)
    assert dyn.model_constants(q).thrust_gain == pytest.approx(0.03 / 0.6)
    assert dyn.model_constants(P) is dyn.model_constants(QuadrotorParams(**dataclasses.asdict(P)))
