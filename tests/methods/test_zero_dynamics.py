"""Zero dynamics (thesis eq. 4.29 and its discrete form) against closed forms and zeros
computed independently (python-control's transmission zeros, scipy's ss2zpk)."""

import warnings

import control
import numpy as np
import pytest
import scipy.signal

from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.methods.design import lqr
from uautopilot.methods.zero_dynamics import (
    classify,
    closed_loop_matrix,
    selector,
    worst,
    zero_dynamics,
)


def _canonical(num, den):
    """Controllable canonical (A, B, C) of num(s) / den(s), den monic of degree n."""
    n = len(den) - 1
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1] = -np.array(den[1:][::-1], dtype=float)
    b = np.zeros((n, 1))
    b[-1, 0] = 1.0
    c = np.zeros((1, n))
    coeffs = np.array(num, dtype=float)[::-1]
    c[0, : coeffs.size] = coeffs
    return a, b, c


def _sorted(values):
    """Eigenvalues in a stable order: by real part rounded to 1e-8, then imaginary part."""
    v = np.asarray(values, dtype=complex)
    return v[np.lexsort((v.imag, np.round(v.real, 8)))]


def _zpk(*args):
    with warnings.catch_warnings():  # ss2zpk warns about leading zeros of its numerator
        warnings.simplefilter("ignore")
        return scipy.signal.ss2zpk(*args)


def test_relative_degree_one_siso_zero_dynamics_are_the_transfer_function_zeros():
    # G(s) = (s + 1)(s + 2) / ((s + 3)(s + 4)(s + 5)): relative degree one, zeros -1, -2
    num = np.poly([-1.0, -2.0])
    den = np.poly([-3.0, -4.0, -5.0])
    A, B, C = _canonical(num, den)
    assert float((C @ B)[0, 0]) != 0.0
    zd = zero_dynamics(A, B, C, time="continuous")
    z, _, _ = _zpk(A, B, C, np.zeros((1, 1)))
    assert np.allclose(_sorted(zd.eigenvalues), _sorted(z), atol=1e-10)
    assert np.allclose(_sorted(zd.eigenvalues), [-2.0, -1.0], atol=1e-10)
    # A_z itself: the zeros and one 0 from the constraint C x = 0 (C A_z = 0)
    assert np.allclose(C @ zd.A_z, 0.0, atol=1e-12)
    assert np.allclose(_sorted(np.linalg.eigvals(zd.A_z)), [-2.0, -1.0, 0.0], atol=1e-10)
    assert zd.n_constraint == 1 and zd.stability == "stable" and zd.offending == ()


def test_non_minimum_phase_zero_is_named_unstable():
    A, B, C = _canonical(np.poly([1.5, -2.0]), np.poly([-1.0, -3.0, -4.0]))
    zd = zero_dynamics(A, B, C, time="continuous")
    assert zd.stability == "unstable"
    (bad,) = [m for m in zd.offending if m.stability == "unstable"]
    assert bad.eigenvalue == pytest.approx(1.5, abs=1e-10)
    assert "unstable" in zd.describe() and "1.5" in zd.describe()


def test_square_mimo_zero_dynamics_are_the_invariant_zeros():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(6, 6))
    B = rng.normal(size=(6, 2))
    C = rng.normal(size=(2, 6))
    zd = zero_dynamics(A, B, C, time="continuous")
    zeros = control.ss(A, B, C, np.zeros((2, 2))).zeros()
    assert len(zeros) == 4 == len(zd.modes)
    assert np.allclose(_sorted(zd.eigenvalues), _sorted(zeros), atol=1e-8)
    assert np.allclose(C @ zd.A_z, 0.0, atol=1e-10)
    eig_az = _sorted(np.linalg.eigvals(zd.A_z))
    assert np.sum(np.abs(eig_az) < 1e-8) == 2  # one zero eigenvalue per output row


def test_discrete_counterpart_rows_of_a_state_matrix():
    # x1+ = 1.5 x1 + x2, x2+ = 0.2 x1 + 0.5 x2 + u, row 2 held: x1+ = 1.5 x1
    G = np.array([[1.5, 1.0], [0.2, 0.5]])
    H = np.array([[0.0], [1.0]])
    C = selector((1,), 2)
    zd = zero_dynamics(G, H, C, time="discrete", state_names=("x1", "x2"))
    assert zd.restricted.shape == (1, 1) and zd.restricted[0, 0] == pytest.approx(1.5)
    assert zd.modes[0].states == (("x1", 1.0),)
    z, _, _ = _zpk(G, H, C, np.zeros((1, 1)))
    assert np.allclose(_sorted(zd.eigenvalues), _sorted(z[np.abs(z) > 1e-12]))
    assert zd.stability == "unstable"  # |1.5| > 1 in discrete time
    assert zero_dynamics(G, H, C, time="continuous").stability == "unstable"
    calm = zero_dynamics(0.5 * G, H, C, time="discrete")  # x1+ = 0.75 x1
    assert calm.stability == "stable"


def test_selector_rows_keep_the_states_own_coordinates():
    rng = np.random.default_rng(3)
    G = rng.normal(size=(4, 4))
    H = rng.normal(size=(4, 2))
    rows = (0, 2)
    zd = zero_dynamics(G, H, selector(rows, 4))
    others = [1, 3]
    cb = H[list(rows)]
    expected = G[np.ix_(others, others)] - H[others] @ np.linalg.solve(cb, G[np.ix_(rows, others)])
    assert np.allclose(zd.restricted, expected, atol=1e-12)


def test_all_rows_inverted_leaves_no_zero_dynamics():
    G = np.array([[0.9, 0.1], [0.0, 0.8]])
    zd = zero_dynamics(G, np.eye(2), np.eye(2))
    assert zd.modes == () and zd.stability == "stable" and "no internal dynamics" in zd.describe()


def test_rows_the_input_does_not_reach_are_refused():
    G = np.array([[1.0, 0.1], [0.0, 1.0]])
    H = np.array([[0.0], [0.1]])
    with pytest.raises(DesignError, match="relative degree > 1") as info:
        zero_dynamics(G, H, selector((0,), 2), state_names=("position", "velocity"))
    assert info.value.reason == "relative_degree" and "position" in str(info.value)
    with pytest.raises(InvalidInputError):
        selector((2,), 2)


def test_classify_boundaries():
    assert classify(0.999, "discrete") == "stable"
    assert classify(1.0, "discrete") == "marginal"
    assert classify(-1.0 + 1e-9, "discrete") == "marginal"
    assert classify(0.6 + 0.8j, "discrete") == "marginal"
    assert classify(1.001, "discrete") == "unstable"
    assert classify(-0.1 + 5j, "continuous") == "stable"
    assert classify(0.0, "continuous") == "marginal"
    assert classify(0.01, "continuous") == "unstable"
    assert worst(["stable", "unstable", "marginal"]) == "unstable"
    assert worst([]) == "stable"


def test_closed_loop_is_a_d_when_the_design_is_on_the_model():
    G = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.3, 0.0, 0.9]])
    H = np.array([[0.0], [0.0], [0.1]])
    d = lqr(G, H, np.eye(3), np.array([[1.0]]), dt=0.1)
    assert np.allclose(closed_loop_matrix(G, H, selector((2,), 3), d.A_d), d.A_d, atol=1e-14)


def test_output_only_desired_rows_make_the_zero_dynamics_a_block_of_the_loop():
    # the thesis's claim holds when x_d of the rows depends on the rows only: then C x = 0 is
    # invariant and eig(loop) = eig(desired rows) + eig(zero dynamics)
    G = np.array([[1.2, 0.3, 0.5], [0.1, 0.7, 0.2], [0.4, -0.2, 0.6]])
    H = np.array([[0.0], [0.0], [1.0]])
    A_d = np.zeros((3, 3))
    A_d[2, 2] = 0.4  # x3+ = 0.4 x3 asked, nothing said about x1, x2
    C = selector((2,), 3)
    loop = closed_loop_matrix(G, H, C, A_d)
    zd = zero_dynamics(G, H, C)
    assert np.allclose(
        _sorted(np.linalg.eigvals(loop)), _sorted([0.4, *zd.eigenvalues]), atol=1e-12
    )
