"""U-state-space inversion and controller: exact inversion, refusals, validation."""

from __future__ import annotations

import numpy as np
import pytest

from uautopilot.errors import InvalidInputError, InversionError
from uautopilot.methods.controller import Controller
from uautopilot.methods.design import companion, lqr
from uautopilot.methods.discretise import zoh
from uautopilot.methods.ustatespace import (
    COND_MAX,
    UStateSpaceController,
    UStateSpaceModel,
    desired_next_state,
    invert,
)

# ----------------------------------------------------------------------------- invert


def test_scalar_inversion_is_eq_4_21():
    inv = invert([0.3], [0.1], [[-0.5]])
    assert inv.method == "scalar"
    assert inv.u[0] == pytest.approx((0.3 - 0.1) / -0.5, rel=1e-15)
    assert inv.residual_norm == 0.0
    assert not inv.any_saturated and inv.condition == 1.0


def test_scalar_arguments_accepted_for_siso():
    inv = invert(1.0, 0.5, 2.0)
    assert inv.u.shape == (1,) and inv.u[0] == 0.25


@pytest.mark.parametrize("gain", [0.0, np.cos(np.pi / 2.0), -1e-13])
def test_scalar_lambda1_zero_raises_naming_the_state(gain):
    with pytest.raises(InversionError, match="x2") as err:
        invert([0.1], [0.0], [[gain]], labels=("x2",))
    assert err.value.reason == "lambda1_zero"


def test_mimo_square_inversion_reproduces_x_d_exactly():
    rng = np.random.default_rng(3)
    l1 = rng.normal(size=(3, 3))
    l0 = rng.normal(size=3)
    x_d = rng.normal(size=3)
    inv = invert(x_d, l0, l1)
    assert inv.method == "solve"
    np.testing.assert_allclose(l0 + l1 @ inv.u, x_d, atol=1e-12)
    assert inv.residual_norm < 1e-12
    assert inv.condition == pytest.approx(np.linalg.cond(l1), rel=1e-10)


def test_non_square_inconsistent_block_reports_least_squares_residual():
    l1 = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    x_d = np.array([1.0, 1.0, 0.0])  # rows 1 and 2 ask for u = (1, 1), row 3 for u1 + u2 = 0
    inv = invert(x_d, np.zeros(3), l1)
    assert inv.method == "lstsq"
    np.testing.assert_allclose(inv.u, [1.0 / 3.0, 1.0 / 3.0], atol=1e-14)
    np.testing.assert_allclose(inv.residual, [2 / 3, 2 / 3, -2 / 3], atol=1e-14)
    assert inv.residual_norm == pytest.approx(2.0 / np.sqrt(3.0), rel=1e-12)
    np.testing.assert_allclose(l1.T @ inv.residual, 0.0, atol=1e-14)  # normal equations


def test_non_square_consistent_and_underdetermined_blocks_are_exact():
    l1 = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    inv = invert([1.0, 2.0, 3.0], np.zeros(3), l1)
    assert inv.residual_norm < 1e-14
    wide = np.array([[3.0, 4.0]])  # one row, two inputs: minimum-norm solution
    inv = invert([5.0], [0.0], wide)
    np.testing.assert_allclose(inv.u, [0.6, 0.8], atol=1e-15)
    assert inv.method == "lstsq" and inv.residual_norm < 1e-15


def test_singular_matrix_raises_and_names_rows():
    with pytest.raises(InversionError, match=r"singular.*x4.*x5") as err:
        invert([1.0, 1.0], [0.0, 0.0], [[1.0, 2.0], [2.0, 4.0]], labels=("x4", "x5"))
    assert err.value.reason == "lambda1_singular"
    with pytest.raises(InversionError) as err:
        invert([1.0, 1.0], [0.0, 0.0], np.zeros((2, 2)))
    assert err.value.reason == "lambda1_zero"


def test_ill_conditioned_threshold_is_cond_max():
    l1 = np.diag([1.0, 1e-13])  # cond 1e13 > COND_MAX = 1e12
    assert COND_MAX == 1e12
    with pytest.raises(InversionError) as err:
        invert([1.0, 1.0], [0.0, 0.0], l1)
    assert err.value.reason == "lambda1_singular"
    inv = invert([1.0, 1e-13], [0.0, 0.0], l1, cond_max=1e14)
    np.testing.assert_allclose(inv.u, [1.0, 1.0], rtol=1e-12)


def test_bounds_clip_and_report_saturation():
    inv = invert([2.0, -3.0], [0.0, 0.0], np.eye(2), u_min=-1.0, u_max=[1.0, 5.0])
    np.testing.assert_array_equal(inv.u, [1.0, -1.0])
    np.testing.assert_array_equal(inv.u_unbounded, [2.0, -3.0])
    np.testing.assert_array_equal(inv.saturated, [True, True])
    np.testing.assert_allclose(inv.residual, [1.0, -2.0])
    inv = invert([0.5], [0.0], [[1.0]], u_min=-1.0, u_max=1.0)
    assert not inv.any_saturated
    with pytest.raises(InvalidInputError, match="u_min"):
        invert([0.5], [0.0], [[1.0]], u_min=2.0, u_max=1.0)
    with pytest.raises(InvalidInputError, match=r"u_max: shape \(3,\)"):
        invert([0.5], [0.0], [[1.0]], u_max=[1.0, 2.0, 3.0])


def test_invert_validates_shapes_and_values():
    with pytest.raises(InvalidInputError, match="lambda0"):
        invert([1.0, 2.0], [0.0], np.eye(2))
    with pytest.raises(InvalidInputError, match="lambda1"):
        invert([1.0, 2.0], [0.0, 0.0], np.eye(3))
    with pytest.raises(InvalidInputError, match=r"lambda1.*NaN"):
        invert([1.0], [0.0], [[np.nan]])
    with pytest.raises(InvalidInputError, match=r"x_d_rows.*NaN"):
        invert([np.inf], [0.0], [[1.0]])


# ----------------------------------------------------------------------------- model


def test_model_validation():
    one = lambda x: np.zeros(1)  # noqa: E731
    with pytest.raises(InvalidInputError, match="rows"):
        UStateSpaceModel(2, 1, (2,), one, one)
    with pytest.raises(InvalidInputError, match="rows"):
        UStateSpaceModel(2, 1, (1, 1), one, one)
    with pytest.raises(InvalidInputError, match="not both"):
        UStateSpaceModel(2, 1, (1,), one, one, coeffs=one)
    with pytest.raises(InvalidInputError, match="one row with one input"):
        UStateSpaceModel(2, 1, (0, 1), coeffs=one)
    with pytest.raises(InvalidInputError, match="both lambda0 and lambda1"):
        UStateSpaceModel(2, 1, (1,), lambda0=one)
    m = UStateSpaceModel(3, 1, (2,), one, one)
    assert m.row_labels == ("x3",)


# ----------------------------------------------------------------------------- controller


def _linear_setup():
    rng = np.random.default_rng(5)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    G, H = zoh(A, B, 0.05)
    design = lqr(G, H, np.eye(4), np.eye(2), dt=0.05)
    rows = (1, 3)
    model = UStateSpaceModel(
        n_states=4,
        n_inputs=2,
        rows=rows,
        lambda0=lambda x: G[list(rows)] @ x,
        lambda1=lambda x: H[list(rows)],
    )
    return G, H, design, model


def test_inverting_rows_of_a_linear_plant_equals_state_feedback():
    G, H, design, model = _linear_setup()
    ctrl = UStateSpaceController(model, design, form="thesis")
    assert isinstance(ctrl, Controller)
    x = np.array([0.3, -0.2, 0.5, 0.1])
    for _ in range(50):
        u = ctrl.step(x, np.zeros(2), 0.05)
        np.testing.assert_allclose(u, -design.K @ x, atol=1e-11)
        x_next = G @ x + H @ u
        np.testing.assert_allclose(x_next, design.A_d @ x, atol=1e-11)
        x = x_next
    info = ctrl.last
    assert info is not None and info.method == "solve" and info.rows == (1, 3)
    assert info.lambda1.shape == (2, 2)
    np.testing.assert_allclose(info.residual, 0.0, atol=1e-12)


def test_tracking_form_regulates_to_reference_state():
    G, H, design, model = _linear_setup()
    # a reference the plant can rest at: x_ref with G x_ref + H u_ref = x_ref for some u_ref
    u_ref = np.array([0.4, -0.1])
    x_ref = np.linalg.solve(np.eye(4) - G, H @ u_ref)
    ctrl = UStateSpaceController(model, design)  # tracking is the default
    x = np.zeros(4)
    error = x - x_ref
    for _ in range(60):
        u = ctrl.step(x, x_ref, 0.05)
        x = G @ x + H @ u
        error = design.A_d @ error  # the error follows the designed loop exactly
        np.testing.assert_allclose(x - x_ref, error, atol=1e-11)
    # the command is state feedback about the rest point: u = u_ref - K (x - x_ref)
    x_eq = x_ref + 1e-3 * np.ones(4)
    np.testing.assert_allclose(
        ctrl.step(x_eq, x_ref, 0.05), u_ref - design.K @ (x_eq - x_ref), atol=1e-11
    )
    x0 = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(
        desired_next_state(design, x0, x_ref, "tracking"), x_ref + design.A_d @ (x0 - x_ref)
    )


def test_dt_must_be_the_design_sample_time():
    _, _, design, model = _linear_setup()
    ctrl = UStateSpaceController(model, design)
    with pytest.raises(InvalidInputError, match=r"designed for dt = 0.05 s"):
        ctrl.step(np.zeros(4), np.zeros(4), 0.01)


def test_nan_and_shapes_raise_naming_the_argument():
    _, _, design, model = _linear_setup()
    ctrl = UStateSpaceController(model, design)
    with pytest.raises(InvalidInputError, match=r"state.*NaN"):
        ctrl.step([0.0, np.nan, 0.0, 0.0], np.zeros(4), 0.05)
    with pytest.raises(InvalidInputError, match=r"setpoint.*Inf"):
        ctrl.step(np.zeros(4), [0.0, 0.0, np.inf, 0.0], 0.05)
    with pytest.raises(InvalidInputError, match="state: shape"):
        ctrl.step(np.zeros(3), np.zeros(4), 0.05)
    with pytest.raises(InvalidInputError, match="setpoint"):
        ctrl.step(np.zeros(4), np.zeros(2), 0.05)  # tracking form wants the full x_ref
    thesis = UStateSpaceController(model, design, form="thesis")
    with pytest.raises(InvalidInputError, match="setpoint"):
        thesis.step(np.zeros(4), np.zeros(4), 0.05)  # thesis form wants w (2,)
    with pytest.raises(InvalidInputError, match="form"):
        UStateSpaceController(model, design, form="other")
    with pytest.raises(InvalidInputError, match="3 states"):
        UStateSpaceController(UStateSpaceModel(3, 2, (0,), np.zeros, np.zeros), design)


def test_lambda_callables_are_checked():
    design = companion([1.0, -0.2, 0.3], dt=1.0)
    bad_shape = UStateSpaceModel(2, 1, (1,), lambda x: np.zeros(1), lambda x: np.zeros((2, 2)))
    with pytest.raises(InvalidInputError, match="lambda1"):
        UStateSpaceController(bad_shape, design).step(np.zeros(2), np.zeros(2), 1.0)
    nan = UStateSpaceModel(2, 1, (1,), lambda x: np.array([np.nan]), lambda x: np.ones((1, 1)))
    with pytest.raises(InvalidInputError, match=r"lambda0\(x\) of rows \(x2\).*NaN"):
        UStateSpaceController(nan, design).step(np.zeros(2), np.zeros(2), 1.0)


def test_bounds_last_info_and_reset():
    design = companion([1.0, -0.2, 0.3], dt=1.0)
    model = UStateSpaceModel(2, 1, (1,), lambda x: np.array([0.0]), lambda x: np.array([[1.0]]))
    ctrl = UStateSpaceController(model, design, u_min=-0.1, u_max=0.1)
    u = ctrl.step(np.array([0.0, 0.0]), np.array([0.0, 5.0]), 1.0)
    # x_d = x_ref + A_d (x - x_ref) = [0, 5] + A_d [0, -5] = [-5, 4]: row 2 wants u = 4
    assert u[0] == 0.1
    info = ctrl.last
    assert info is not None
    np.testing.assert_allclose(info.x_d, [-5.0, 4.0])
    assert bool(info.saturated[0]) and info.residual[0] == pytest.approx(3.9)
    ctrl.reset()
    assert ctrl.last is None


def test_polynomial_row_through_the_u_model_root_solver():
    # x2+ = 0.5 x2 + x1 + u - u^2 + 0.2 u^3 (the ch. 3 Hammerstein nonlinearity), row 2 inverted
    design = companion([1.0, -0.2, 0.3], dt=1.0)

    def plant(x, u):
        return np.array([x[1], 0.5 * x[1] + x[0] + u - u**2 + 0.2 * u**3])

    model = UStateSpaceModel(
        2, 1, (1,), coeffs=lambda x: np.array([0.5 * x[1] + x[0], 1.0, -1.0, 0.2])
    )
    ctrl = UStateSpaceController(model, design, form="thesis")
    x = np.array([0.4, -0.3])
    for _ in range(40):
        u = ctrl.step(x, np.zeros(1), 1.0)
        info = ctrl.last
        assert info is not None and info.method == "polynomial"
        x_next = plant(x, float(u[0]))
        assert abs(x_next[1] - info.x_d[1]) < 1e-12
        x = x_next
    np.testing.assert_allclose(x, 0.0, atol=1e-8)

    flat = UStateSpaceModel(2, 1, (1,), coeffs=lambda x: np.array([x[0], 0.0, 0.0]))
    with pytest.raises(InversionError) as err:
        UStateSpaceController(flat, design).step(np.array([1.0, 0.0]), np.zeros(2), 1.0)
    assert err.value.reason == "lambda1_zero"
