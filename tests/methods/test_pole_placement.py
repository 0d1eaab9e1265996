"""U-model pole placement design (thesis eqs. 2.5, 2.6, 3.24-3.28) and its controller."""

import numpy as np
import pytest
from scipy.signal import lfilter

from uautopilot.errors import DesignError, InvalidInputError, InversionError
from uautopilot.methods.controller import Controller
from uautopilot.methods.pole_placement import (
    PolePlacementDesign,
    UModelPolePlacement,
    a_c_from_poles,
    diophantine,
    second_order_poles,
)
from uautopilot.methods.umodel import RootCase

A_C = [1.0, -1.3205, 0.4966]  # thesis (3.24), sign-corrected poles +0.66025 +/- 0.24631j
R = [1.0, -0.9, 0.009]  # thesis r1, r2 (text after 3.27)


def test_thesis_design_numbers():
    d = diophantine(A_C, r=R)
    # exact values implied by the printed A_c and R: s0 = a1 - r1, s1 = a2 - r2, T = A_c(1)
    assert d.S[0] == pytest.approx(-1.3205 - (-0.9), abs=1e-12)
    assert d.S[1] == pytest.approx(0.4966 - 0.009, abs=1e-12)
    assert d.T[0] == pytest.approx(1.0 - 1.3205 + 0.4966, abs=1e-12)
    # and the printed (3.25), (3.27)
    assert d.S[0] == pytest.approx(-0.4205, abs=1e-4)
    assert d.S[1] == pytest.approx(0.4876, abs=1e-4)
    assert d.T[0] == pytest.approx(0.1761, abs=1e-4)
    np.testing.assert_allclose(np.sort(d.r_roots.real), [0.0101, 0.8899], atol=1e-4)
    up = d.a_c_roots[np.argmax(d.a_c_roots.imag)]
    assert up.real == pytest.approx(0.66025, abs=1e-5)
    assert up.imag == pytest.approx(0.24631, abs=1e-5)


def test_thesis_design_from_r_roots_equals_from_coefficients():
    roots = np.roots(R)
    a = diophantine(A_C, r=R)
    b = diophantine(A_C, r_roots=roots)
    np.testing.assert_allclose(b.R, a.R, atol=1e-15)
    np.testing.assert_allclose(b.S, a.S, atol=1e-15)


def test_next_output_is_eq_3_28():
    d = diophantine(A_C, r=R)
    U_t, U_t1, y_t, y_t1, w_t1 = 0.3, -0.2, 0.7, 1.1, 0.9
    got = d.next_output([U_t, U_t1], [y_t, y_t1], w_t1)
    printed = 0.9 * U_t - 0.009 * U_t1 + 0.1761 * w_t1 + 0.4205 * y_t - 0.4876 * y_t1
    assert float(got) == pytest.approx(printed, abs=1e-15)
    batch = d.next_output(np.ones((5, 2)), np.zeros((5, 2)), np.ones(5))
    assert batch.shape == (5,)


def _random_stable_poles(rng, n):
    poles = []
    while len(poles) < n:
        if n - len(poles) >= 2 and rng.random() < 0.5:
            z = rng.uniform(0.0, 0.95) * np.exp(1j * rng.uniform(0.05, np.pi - 0.05))
            poles += [z, np.conj(z)]
        else:
            poles.append(rng.uniform(-0.95, 0.95))
    return np.array(poles)


def test_identity_a_c_equals_r_plus_s_random_designs():
    rng = np.random.default_rng(11)
    for _ in range(200):
        n = int(rng.integers(1, 6))
        a_c = a_c_from_poles(_random_stable_poles(rng, n))
        d = diophantine(a_c, r_roots=_random_stable_poles(rng, n))
        np.testing.assert_allclose(np.polyadd(d.R, d.S), a_c, atol=1e-13)
        assert d.T[0] == pytest.approx(np.polyval(a_c, 1.0), abs=1e-14)
        assert d.order == n and d.S.shape == (n,)


def test_second_order_spec_gives_thesis_a_c():
    # "natural frequency 1 rad/s, damping 0.7" (text after 3.24); Ts = 0.5 s is inferred
    a_c = a_c_from_poles(second_order_poles(1.0, 0.7, 0.5))
    np.testing.assert_allclose(a_c, A_C, atol=1e-4)
    assert abs(a_c[1] - A_C[1]) > 1e-6  # the printed numbers are rounded, not exact


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"a_c": [2.0, -1.3205, 0.4966], "r": R}, "not_monic"),
        ({"a_c": [1.0, -2.5, 1.5], "r": R}, "unstable_a_c"),
        ({"a_c": A_C, "r": [1.0, -2.0, 0.9]}, "unstable_r"),
        ({"a_c": A_C, "r": [1.0, -0.5]}, "degree"),
        ({"a_c": A_C, "r_roots": [0.5]}, "degree"),
        ({"a_c": [1.0], "r": [1.0]}, "degree"),
        ({"a_c": A_C, "r_roots": [0.5 + 0.1j, 0.2]}, "poles_not_conjugate"),
        ({"a_c": A_C}, "r_missing"),
        ({"a_c": A_C, "r": R, "r_roots": [0.1, 0.2]}, "r_missing"),
        ({"a_c": A_C, "r": [0.5, -0.9, 0.009]}, "not_monic"),
    ],
)
def test_design_errors_have_reasons(kwargs, reason):
    a_c = kwargs.pop("a_c")
    with pytest.raises(DesignError) as err:
        diophantine(a_c, **kwargs)
    assert err.value.reason == reason


def test_nan_design_input_is_invalid():
    with pytest.raises(InvalidInputError, match="a_c"):
        diophantine([1.0, np.nan, 0.4966], r=R)


class UnitUModel:
    """y(t+1) = u(t): the linear plant the design assumes (lambda = [0, 1])."""

    n_y = 0
    n_u = 0

    def coefficients(self, y_past, u_past):
        return np.array([0.0, 1.0])


class LinearPlantUModel:
    """y(t+1) = 0.8 y(t) + 0.3 u(t-1) + 2 u(t): an affine U-model with past inputs."""

    n_y = 1
    n_u = 1

    def coefficients(self, y_past, u_past):
        return np.array([0.8 * y_past[0] + 0.3 * u_past[0], 2.0])


def test_controller_on_unit_plant_gives_t_over_a_c_third_order():
    rng = np.random.default_rng(3)
    a_c = a_c_from_poles([0.5, 0.3 + 0.4j, 0.3 - 0.4j])
    d = diophantine(a_c, r_roots=[0.2, -0.1, 0.6])
    ctrl = UModelPolePlacement(d, UnitUModel())
    assert isinstance(ctrl, Controller)
    w = rng.normal(size=40)
    y = np.zeros(41)
    for t in range(40):
        y[t + 1] = ctrl.step(y[t : t + 1], w[t], 0.1)[0]  # the plant is y(t+1) = u(t)
    want = lfilter([0, 0, 0, d.T[0]], a_c, np.concatenate([w, [0.0]]))
    np.testing.assert_allclose(y, want, atol=1e-12)


def test_controller_inverts_affine_plant_with_memory():
    d = diophantine(A_C, r=R)
    ctrl = UModelPolePlacement(d, LinearPlantUModel())
    w = np.ones(30)
    y, u_prev = np.zeros(31), 0.0
    for t in range(30):
        u = ctrl.step(np.array([y[t]]), np.array([w[t]]), 1.0)[0]
        y[t + 1] = 0.8 * y[t] + 0.3 * u_prev + 2.0 * u
        u_prev = u
        assert ctrl.last.solution.case == RootCase.CLOSED_FORM
        assert y[t + 1] == pytest.approx(ctrl.last.U_desired, abs=1e-14)
    want = lfilter([0, 0, 0.1761], A_C, np.concatenate([w, [0.0]]))
    np.testing.assert_allclose(y, want, atol=1e-12)


def test_reset_restores_initial_memory():
    ctrl = UModelPolePlacement(diophantine(A_C, r=R), UnitUModel())
    first = [ctrl.step([0.0], [1.0], 1.0)[0] for _ in range(5)]
    ctrl.reset()
    assert ctrl.last is None
    again = [ctrl.step([0.0], [1.0], 1.0)[0] for _ in range(5)]
    assert first == again


def test_saturation_is_reported_and_require_exact_refuses():
    d = diophantine(A_C, r=R)
    ctrl = UModelPolePlacement(d, UnitUModel(), u_min=-0.05, u_max=0.05)
    ctrl.step([0.0], [1.0], 1.0)
    u = ctrl.step([0.0], [1.0], 1.0)  # U(2) = 0.1761 > u_max
    assert u[0] == 0.05
    assert ctrl.last.solution.case == RootCase.OUT_OF_BOUNDS
    assert ctrl.last.U_desired == pytest.approx(0.1761, abs=1e-12)
    assert ctrl.last.U_achieved == pytest.approx(0.05, abs=1e-15)

    strict = UModelPolePlacement(d, UnitUModel(), u_max=0.05, require_exact=True)
    strict.step([0.0], [1.0], 1.0)
    with pytest.raises(InversionError) as err:
        strict.step([0.0], [1.0], 1.0)
    assert err.value.reason == "out_of_bounds"


def test_controller_input_validation():
    d = diophantine(A_C, r=R)
    ctrl = UModelPolePlacement(d, UnitUModel(), sample_time=0.5)
    with pytest.raises(InvalidInputError, match="state"):
        ctrl.step([np.nan], [1.0], 0.5)
    with pytest.raises(InvalidInputError, match="setpoint"):
        ctrl.step([0.0], [np.inf], 0.5)
    with pytest.raises(InvalidInputError, match="one measured output"):
        ctrl.step([0.0, 1.0], [1.0], 0.5)
    with pytest.raises(InvalidInputError, match="sample time"):
        ctrl.step([0.0], [1.0], 0.1)
    with pytest.raises(InvalidInputError, match="dt"):
        ctrl.step([0.0], [1.0], -0.5)
    with pytest.raises(InvalidInputError, match="u_min"):
        UModelPolePlacement(d, UnitUModel(), u_min=1.0, u_max=0.0)
    with pytest.raises(InvalidInputError, match="design"):
        UModelPolePlacement("not a design", UnitUModel())


def test_design_is_immutable_and_checked():
    d = diophantine(A_C, r=R)
    with pytest.raises(ValueError):
        d.S[0] = 1.0
    with pytest.raises(DesignError) as err:
        PolePlacementDesign(R=[1.0, 0.1], S=[0.1, 0.2], T=[1.0], A_c=A_C)
    assert err.value.reason == "degree"
