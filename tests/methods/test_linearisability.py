"""Relative degree and Theorem 4.1 (with its involutivity condition) against hand-derived
Lie brackets, and the discrete counterparts against the controllability matrix."""

import numpy as np
import pytest

from uautopilot.methods.jacobian import discrete_jacobians, jacobian
from uautopilot.methods.linearisability import (
    ad_fields,
    discrete_relative_degree,
    input_state_linearisability,
    lie_bracket,
    reachability_rank,
    relative_degree,
)

A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-2.0, -3.0, -4.0]])
B = np.array([0.0, 0.5, 1.0])
POINTS = [[0.0, 0.0, 0.0], [0.3, -0.2, 0.5], [-1.0, 0.7, 2.0]]


def test_jacobians_of_a_known_map():
    def step(x, u):
        return np.array([x[0] * x[1] + u[0], np.sin(x[1]) * u[0]])

    G, H = discrete_jacobians(step, [0.4, 0.3], [2.0])
    assert np.allclose(G, [[0.3, 0.4], [0.0, np.cos(0.3) * 2.0]], atol=1e-9)
    assert np.allclose(H, [[1.0], [np.sin(0.3)]], atol=1e-9)
    assert jacobian(lambda x: x[0] ** 3, [2.0])[0, 0] == pytest.approx(12.0, abs=1e-8)


def test_linear_brackets_are_powers_of_minus_a_times_b():
    fields = ad_fields(lambda x: A @ x, lambda x: B, 2)
    for x in POINTS:
        for k, field in enumerate(fields):
            expected = np.linalg.matrix_power(-A, k) @ B
            assert np.allclose(field(np.array(x)), expected, atol=1e-6)
    report = input_state_linearisability(lambda x: A @ x, lambda x: B, POINTS)
    assert report.linearisable and report.independent and report.involutive
    ctrb = np.column_stack([np.linalg.matrix_power(A, k) @ B for k in range(3)])
    assert np.linalg.matrix_rank(ctrb) == 3 and np.all(report.rank == 3)


def test_uncontrollable_linear_plant_fails_condition_one():
    a = np.diag([-1.0, -2.0, -3.0])
    b = np.array([1.0, 1.0, 0.0])  # the third mode is not reached
    report = input_state_linearisability(lambda x: a @ x, lambda x: b, POINTS)
    assert not report.independent and np.all(report.rank == 2)


def _f_strict(x):  # x1' = x2 + x1^2, x2' = x3, x3' = u: strict feedback form
    return np.array([x[1] + x[0] ** 2, x[2], 0.0])


def _f_twisted(x):  # x1' = x2 + x3^2, x2' = x3, x3' = u
    return np.array([x[1] + x[2] ** 2, x[2], 0.0])


def _g(x):
    return np.array([0.0, 0.0, 1.0])


def test_strict_feedback_form_is_linearisable_and_x1_has_relative_degree_n():
    report = input_state_linearisability(_f_strict, _g, POINTS)
    assert report.linearisable
    assert relative_degree(_f_strict, _g, lambda x: x[0], [0.3, -0.2, 0.5]) == 3  # the lemma
    assert relative_degree(_f_strict, _g, lambda x: x[1], [0.3, -0.2, 0.5]) == 2
    assert relative_degree(_f_strict, _g, lambda x: x[2], [0.3, -0.2, 0.5]) == 1


def test_independent_but_not_involutive_the_condition_the_thesis_omits():
    # by hand: ad_f g = -(2 x3, 1, 0), ad_f^2 g = (1, 0, 0): independent everywhere;
    # [g, ad_f g] = -(2, 0, 0), whose part outside span{g, ad_f g} is 1 / sqrt(1 + 4 x3^2)
    for x in POINTS:
        x = np.array(x)
        assert np.allclose(lie_bracket(_f_twisted, _g)(x), [-2 * x[2], -1.0, 0.0], atol=1e-6)
        assert np.allclose(ad_fields(_f_twisted, _g, 2)[2](x), [1.0, 0.0, 0.0], atol=1e-6)
    report = input_state_linearisability(_f_twisted, _g, POINTS)
    assert report.independent and not report.involutive and not report.linearisable
    expected = [1.0 / np.sqrt(1.0 + 4.0 * p[2] ** 2) for p in POINTS]
    assert np.allclose(report.involutivity_residual, expected, atol=1e-5)
    assert "not input-state linearisable" in report.describe()


def test_discrete_relative_degree_and_reachability_of_a_linear_plant():
    G = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]])
    H = np.array([0.0, 0.0, 0.1])

    def step(x, u):
        return G @ x + H * u[0]

    for row, r in ((0, 3), (1, 2), (2, 1)):  # the first k with C G^(k-1) H != 0
        assert discrete_relative_degree(step, lambda x, row=row: x[row], np.zeros(3), [0.0]) == r
    rank, _ = reachability_rank(step, np.zeros(3), [0.0])
    ctrb = np.column_stack([np.linalg.matrix_power(G, k) @ H for k in range(3)])
    assert rank == np.linalg.matrix_rank(ctrb) == 3
    # the input reaches x2 only and nothing couples back to x3: rank 2
    h_mid = np.array([0.0, 0.1, 0.0])
    rank2, _ = reachability_rank(lambda x, u: G @ x + h_mid * u[0], np.zeros(3), [0.0])
    assert rank2 == 2
    assert discrete_relative_degree(lambda x, u: G @ x, lambda x: x[0], np.zeros(3), [0.0]) is None
