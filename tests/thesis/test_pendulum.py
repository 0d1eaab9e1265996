"""Thesis ch. 6: inverted pendulum, linear design (6.21)-(6.23) and the one-force nonlinear loop."""

from __future__ import annotations

import numpy as np
import pytest

from uautopilot.errors import InversionError
from uautopilot.methods.ustatespace import UStateSpaceController
from uautopilot.thesis.cases import pendulum


def test_corrected_linear_model_and_discrete_b():
    A, B = pendulum.linear_model()
    assert A[3, 1] == pytest.approx(-0.4545, abs=1e-4)  # printed -0.9091 is a typo
    np.testing.assert_allclose(A[1, 1:3], [-0.1818, 2.6755], atol=1e-4)
    assert A[3, 2] == pytest.approx(31.2136, abs=1e-4)
    np.testing.assert_allclose(B[:, 0], [0.0, 1.8182, 0.0, 4.5455], atol=1e-4)
    H = pendulum.lqr_design("corrected").H
    np.testing.assert_allclose(H[:, 0], [0.0, 0.0182, 0.0, 0.0455], atol=5e-5)


def test_linearisation_of_the_nonlinear_model_is_6_11():
    A, B = pendulum.linear_model()
    eps = 1e-6
    jac = np.zeros((4, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = eps
        jac[:, i] = (
            pendulum.nonlinear_derivative(e, 0.0) - pendulum.nonlinear_derivative(-e, 0.0)
        ) / (2 * eps)
    np.testing.assert_allclose(jac, A, atol=1e-8)
    du = (
        pendulum.nonlinear_derivative(np.zeros(4), eps)
        - pendulum.nonlinear_derivative(np.zeros(4), -eps)
    ) / (2 * eps)
    np.testing.assert_allclose(du, B[:, 0], atol=1e-8)


def test_printed_design_reproduces_6_23():
    d = pendulum.lqr_design("printed")
    np.testing.assert_allclose(d.K[0], [-0.9398, -1.9014, 18.8303, 3.4940], atol=1e-4)
    assert np.max(np.abs(d.A_d - pendulum.A_D_PRINTED)) < 5e-5
    np.testing.assert_allclose(
        np.sort(np.abs(np.linalg.eigvals(d.G))), [0.9437, 0.9990, 1.0000, 1.0555], atol=1e-4
    )


def test_corrected_design_gain():
    d = pendulum.lqr_design("corrected")
    np.testing.assert_allclose(d.K[0], [-0.9398, -1.5812, 18.1993, 3.3660], atol=1e-4)
    assert d.spectral_radius < 1.0


@pytest.mark.parametrize("row", [1, 3])
def test_linear_u_state_space_is_state_feedback(row):
    run = pendulum.simulate_linear("tracking", row=row, n_steps=1500)
    np.testing.assert_allclose(run.u, run.u_state_feedback, atol=1e-12)
    assert run.x[-1, 0] == pytest.approx(0.2, abs=1e-4)


def test_nonlinear_tracking_form_ends_at_the_reference():
    run = pendulum.simulate_nonlinear("tracking")
    assert run.x[-1, 0] == pytest.approx(0.2, abs=1e-6)
    np.testing.assert_allclose(run.x[-1, 1:], 0.0, atol=1e-6)
    # the inverted row (v) follows its desired value exactly on the Euler plant it inverts
    np.testing.assert_allclose(run.x[1:, 1], run.x_d[:, 1], atol=1e-13)


def test_nonlinear_thesis_form_keeps_the_b_d_r_offset():
    run = pendulum.simulate_nonlinear("thesis", variant="printed")
    K = pendulum.lqr_design("printed").K
    # docs/thesis.md §6.3: the cart ends near -0.2137 instead of 0.2; exactly at r / K[0]
    assert run.x[-1, 0] == pytest.approx(-0.2137, abs=1e-3)
    assert run.x[-1, 0] == pytest.approx(pendulum.CART_REFERENCE_M / K[0, 0], abs=1e-6)


@pytest.mark.parametrize("row", [1, 3])
def test_either_row_stabilises_from_a_tilted_start_on_the_continuous_plant(row):
    run = pendulum.simulate_nonlinear(
        "tracking", row=row, x0=(0.0, 0.0, 0.3, 0.0), n_steps=2500, integrator="rk4"
    )
    assert run.x[-1, 0] == pytest.approx(0.2, abs=1e-4)
    assert abs(run.x[-1, 2]) < 1e-4


def test_row_choice_lambda1_never_zero_for_velocity_row():
    v_row = pendulum.nonlinear_model(1)
    w_row = pendulum.nonlinear_model(3)
    for phi in np.linspace(-np.pi, np.pi, 73):
        x = np.array([0.0, 0.0, phi, 0.0])
        assert v_row.affine(x)[1][0, 0] > 1e-3
    ctrl = UStateSpaceController(w_row, pendulum.lqr_design())
    with pytest.raises(InversionError, match="omega") as err:
        ctrl.step(np.array([0.0, 0.0, np.pi / 2.0, 0.0]), np.zeros(4), pendulum.TS)
    assert err.value.reason == "lambda1_zero"


def test_pendulum_report_rows_are_all_reproduced():
    rows = pendulum.report_rows()
    assert {r.section for r in rows} == {"ch6 pendulum"}
    assert all(r.ok for r in rows), [r for r in rows if not r.ok]
