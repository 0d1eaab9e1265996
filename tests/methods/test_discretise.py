"""Discretisation against closed-form answers (double integrator, scalar system)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from uautopilot.errors import InvalidInputError
from uautopilot.methods.discretise import euler, zoh


@pytest.mark.parametrize("T", [0.01, 0.1, 0.37])
def test_zoh_double_integrator_closed_form(T):
    G, H = zoh([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], T)
    np.testing.assert_allclose(G, [[1.0, T], [0.0, 1.0]], atol=1e-14)
    np.testing.assert_allclose(H, [[T**2 / 2.0], [T]], atol=1e-14)


@pytest.mark.parametrize("a", [-3.0, -0.2, 0.5])
def test_zoh_scalar_closed_form(a):
    T = 0.25
    G, H = zoh([[a]], [[2.0]], T)
    assert G[0, 0] == pytest.approx(np.exp(a * T), rel=1e-13)
    assert H[0, 0] == pytest.approx(2.0 * (np.exp(a * T) - 1.0) / a, rel=1e-12)


def test_zoh_matches_scipy_cont2discrete_mimo():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    G, H = zoh(A, B, 0.05)
    Gs, Hs, *_ = scipy.signal.cont2discrete((A, B, np.eye(4), np.zeros((4, 2))), 0.05, "zoh")
    np.testing.assert_allclose(G, Gs, atol=1e-12)
    np.testing.assert_allclose(H, Hs, atol=1e-12)


def test_euler_is_first_order_rule():
    A = np.array([[0.0, 1.0], [-2.0, -0.3]])
    B = np.array([[0.0], [1.5]])
    G, H = euler(A, B, 0.01)
    np.testing.assert_array_equal(G, np.eye(2) + 0.01 * A)
    np.testing.assert_array_equal(H, 0.01 * B)


def test_euler_approaches_zoh_to_second_order():
    A = np.array([[0.0, 1.0], [-2.0, -0.3]])
    B = np.array([[0.0], [1.0]])
    dt = 1e-3
    Ge, _ = euler(A, B, dt)
    Gz, _ = zoh(A, B, dt)
    # e^{A dt} - (I + A dt) = A^2 dt^2 / 2 + O(dt^3)
    np.testing.assert_allclose(Gz - Ge, A @ A * dt**2 / 2.0, rtol=0, atol=2e-9)


def test_one_dimensional_b_is_one_input_column():
    _, H = zoh([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], 0.1)
    assert H.shape == (2, 1)
    _, He = euler([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], 0.1)
    assert He.shape == (2, 1)


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), float("inf"), "fast"])
def test_bad_dt_raises(dt):
    with pytest.raises(InvalidInputError, match="dt"):
        zoh([[0.0]], [[1.0]], dt)
    with pytest.raises(InvalidInputError, match="dt"):
        euler([[0.0]], [[1.0]], dt)


def test_bad_shapes_and_nan_raise():
    with pytest.raises(InvalidInputError, match="A"):
        zoh([[0.0, 1.0]], [[1.0]], 0.1)
    with pytest.raises(InvalidInputError, match="B"):
        zoh(np.eye(2), np.ones((3, 1)), 0.1)
    with pytest.raises(InvalidInputError, match="NaN"):
        euler([[np.nan]], [[1.0]], 0.1)
