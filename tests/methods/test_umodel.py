"""Root solver of the U-model (thesis eqs. 2.7-2.9) against polynomials with known roots."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uautopilot.errors import InvalidInputError, InversionError
from uautopilot.methods.umodel import (
    RootCase,
    RootSolution,
    derivative,
    evaluate,
    newton_raphson,
    solve_input,
)

# (u - 1)(u - 2)(u + 3) = u^3 - 7u + 6, ascending
CUBIC_123 = np.array([6.0, -7.0, 0.0, 1.0])


def ascending(roots, lead=1.0):
    return lead * np.poly(roots)[::-1]


def scale(coeffs, target, u):
    c = np.array(coeffs, dtype=float)
    c[0] -= target
    return float(np.sum(np.abs(c) * np.abs(u) ** np.arange(c.size)))


@pytest.mark.parametrize("method", ["auto", "closed_form", "newton"])
@pytest.mark.parametrize(
    ("u_prev", "root"), [(0.0, 1.0), (1.4, 1.0), (1.6, 2.0), (9.0, 2.0), (-0.9, 1.0), (-1.1, -3.0)]
)
def test_cubic_picks_root_nearest_previous_input(method, u_prev, root):
    sol = solve_input(CUBIC_123, 0.0, u_prev, method=method)
    assert float(sol.u) == pytest.approx(root, abs=1e-14)
    assert abs(float(sol.residual)) <= 1e-14
    want = RootCase.NEWTON if method == "newton" else RootCase.CLOSED_FORM
    assert int(sol.case) == want
    assert bool(sol.exact)
    assert sol.require_exact() is sol


def test_scalar_solution_is_zero_dimensional():
    sol = solve_input(CUBIC_123, 0.0, 0.0)
    assert sol.u.shape == sol.residual.shape == sol.case.shape == ()
    assert isinstance(float(sol.u), float)


def test_target_moves_the_roots():
    # u^3 - 7u + 6 = 6  <=>  u (u^2 - 7) = 0: roots 0, +/- sqrt(7)
    sol = solve_input(CUBIC_123, 6.0, 2.0)
    assert float(sol.u) == pytest.approx(np.sqrt(7.0), rel=1e-15)


def test_bounds_exclude_roots_give_least_residual_in_bounds():
    # roots -3, 1, 2 all outside [2.5, 4]: p = u^3 - 7u + 6 grows there, least |p| at 2.5.
    sol = solve_input(CUBIC_123, 0.0, 0.0, u_min=2.5, u_max=4.0)
    assert int(sol.case) == RootCase.OUT_OF_BOUNDS
    assert float(sol.u) == 2.5
    grid = np.linspace(2.5, 4.0, 10001)
    assert abs(float(sol.residual)) <= np.min(np.abs(np.polyval(CUBIC_123[::-1], grid)))
    with pytest.raises(InversionError) as err:
        sol.require_exact()
    assert err.value.reason == "out_of_bounds"
    assert "OUT_OF_BOUNDS" in str(err.value)


def test_out_of_bounds_least_residual_at_interior_critical_point():
    # p = u^3 - 7u + 6 on [1.2, 1.8]: no root inside (roots 1 and 2); p < 0 there with its
    # minimum at the critical point sqrt(7/3) = 1.5275, so |p| is largest there and least at
    # an end. On [-2, 0.9] the local maximum of p at -sqrt(7/3) is the farthest from zero;
    # check against a dense grid either way.
    for lo, hi in [(1.2, 1.8), (-2.0, 0.9), (1.05, 1.95)]:
        sol = solve_input(CUBIC_123, 0.0, 0.0, u_min=lo, u_max=hi)
        grid = np.linspace(lo, hi, 20001)
        best = np.min(np.abs(np.polyval(CUBIC_123[::-1], grid)))
        assert int(sol.case) == RootCase.OUT_OF_BOUNDS
        assert lo <= float(sol.u) <= hi
        assert abs(float(sol.residual)) <= best + 1e-12


def test_no_real_root_returns_least_residual_critical_point():
    sol = solve_input([1.0, 0.0, 1.0], 0.0, 0.7)  # u^2 + 1 = 0
    assert int(sol.case) == RootCase.NO_REAL_ROOT
    assert float(sol.u) == 0.0
    assert float(sol.residual) == 1.0
    with pytest.raises(InversionError) as err:
        sol.require_exact()
    assert err.value.reason == "no_real_root"


def test_no_real_root_quartic_by_newton_path():
    # (u^2 + 1)((u - 2)^2 + 0.5): no real root; least |p| by a dense grid.
    c = np.polymul([1, 0, 1], [1, -4, 4.5])[::-1]
    sol = solve_input(c, 0.0, 5.0)
    grid = np.linspace(-3, 5, 80001)
    assert int(sol.case) == RootCase.NO_REAL_ROOT
    assert abs(float(sol.residual)) <= np.min(np.abs(np.polyval(c[::-1], grid))) + 1e-12


def test_no_real_root_with_bounds_uses_bound():
    sol = solve_input([1.0, 0.0, 1.0], 0.0, 0.0, u_min=1.0, u_max=2.0)
    assert int(sol.case) == RootCase.NO_REAL_ROOT
    assert float(sol.u) == 1.0
    assert float(sol.residual) == 2.0


def test_root_on_the_bound_counts_as_in_bounds():
    sol = solve_input(CUBIC_123, 0.0, 5.0, u_min=-3.0, u_max=1.0)
    assert float(sol.u) == 1.0
    assert int(sol.case) == RootCase.CLOSED_FORM


@pytest.mark.parametrize("method", ["auto", "newton"])
def test_cubic_with_double_root(method):
    c = ascending([1.0, 1.0, 2.0])  # (u - 1)^2 (u - 2)
    sol = solve_input(c, 0.0, 0.8, method=method)
    assert bool(sol.exact)
    # a double root is only determined to ~sqrt(eps) in u; the residual is at rounding level
    assert float(sol.u) == pytest.approx(1.0, abs=1e-6)
    assert abs(float(sol.residual)) <= 1e-14
    far = solve_input(c, 0.0, 2.4, method=method)
    assert float(far.u) == pytest.approx(2.0, abs=1e-14)


def test_cubic_with_triple_root():
    sol = solve_input(ascending([0.5, 0.5, 0.5]), 0.0, -4.0)
    assert bool(sol.exact)
    assert float(sol.u) == pytest.approx(0.5, abs=1e-4)
    assert abs(float(sol.residual)) <= 1e-14


def test_derivative_zero_at_start_still_converges():
    # u^3 - 1 = 0 from u_prev = 0, where p'(0) = 0: Newton must not divide by zero
    u, converged = newton_raphson([-1.0, 0.0, 0.0, 1.0], 0.0, 0.0)
    assert bool(converged)
    assert float(u) == pytest.approx(1.0, abs=1e-15)
    u, converged = newton_raphson([1.0, 0.0, 0.0, 1.0], 0.0, 0.0)  # u^3 + 1
    assert bool(converged) and float(u) == pytest.approx(-1.0, abs=1e-15)
    sol = solve_input([-1.0, 0.0, 0.0, 1.0], 0.0, 0.0, method="newton")
    assert int(sol.case) == RootCase.NEWTON
    assert float(sol.u) == pytest.approx(1.0, abs=1e-15)


def test_newton_raphson_reports_non_convergence():
    # u^2 + 1: Newton cannot converge to a real root
    _, converged = newton_raphson([1.0, 0.0, 1.0], 0.0, 0.3, max_iter=30)
    assert not bool(converged)


def test_newton_cycle_is_rescued_by_companion_roots():
    # u^3 - 2u + 2: Newton from 0 cycles 0 -> 1 -> 0; the real root is about -1.7693
    _, converged = newton_raphson([2.0, -2.0, 0.0, 1.0], 0.0, 0.0)
    assert not bool(converged)
    sol = solve_input([2.0, -2.0, 0.0, 1.0], 0.0, 0.0, method="newton")
    real = np.roots([1.0, 0.0, -2.0, 2.0])
    real = real[np.abs(real.imag) < 1e-9].real
    assert int(sol.case) == RootCase.NEWTON
    assert float(sol.u) == pytest.approx(float(real[0]), abs=1e-13)


def test_degree_five_newton_matches_numpy_roots():
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(200):
        c = rng.normal(size=6)
        u_prev = rng.uniform(-2, 2)
        roots = np.roots(c[::-1])
        real = roots[np.abs(roots.imag) < 1e-7].real
        sol = solve_input(c, 0.0, u_prev)
        assert int(sol.case) == RootCase.NEWTON  # odd degree: a real root always exists
        nearest = real[np.argmin(np.abs(real - u_prev))]
        assert float(sol.u) == pytest.approx(nearest, abs=1e-7 * max(1.0, abs(nearest)))
        assert abs(float(sol.residual)) <= 1e-12 * scale(c, 0.0, nearest)
        checked += 1
    assert checked == 200


def test_linear_is_eq_2_9():
    sol = solve_input([0.3, 2.0], 1.5, 0.0)  # u = (1.5 - 0.3) / 2
    assert float(sol.u) == pytest.approx(0.6, abs=1e-16)
    assert int(sol.case) == RootCase.CLOSED_FORM


def test_lambda1_zero_is_degenerate():
    sol = solve_input([0.3, 0.0], 1.5, 0.25)
    assert int(sol.case) == RootCase.DEGENERATE
    assert float(sol.u) == 0.25  # previous input held
    assert float(sol.residual) == pytest.approx(-1.2)
    with pytest.raises(InversionError) as err:
        sol.require_exact()
    assert err.value.reason == "lambda1_zero"
    clipped = solve_input([0.3, 0.0, 0.0], 1.5, 3.0, u_min=-1.0, u_max=1.0)
    assert int(clipped.case) == RootCase.DEGENERATE and float(clipped.u) == 1.0


def test_require_exact_names_the_index():
    sol = solve_input([[0.0, 1.0], [0.3, 0.0], [1.0, 1.0]], 0.0, 0.0)
    assert list(sol.case) == [RootCase.CLOSED_FORM, RootCase.DEGENERATE, RootCase.CLOSED_FORM]
    with pytest.raises(InversionError, match=r"index \(1,\)"):
        sol.require_exact()


def test_mixed_degrees_in_one_call():
    c = np.array([[6.0, -7.0, 0.0, 1.0], [-2.0, 1.0, 0.0, 0.0], [-4.0, 0.0, 1.0, 0.0]])
    for method in ("auto", "newton"):
        sol = solve_input(c, 0.0, [0.0, 0.0, -1.0], method=method)
        np.testing.assert_allclose(sol.u, [1.0, 2.0, -2.0], atol=1e-14)


def _random_cubic_plants(rng, n):
    coeffs = rng.normal(size=(n, 4))
    coeffs[:, 0] *= 3.0
    target = rng.normal(size=n)
    u_prev = rng.uniform(-3, 3, size=n)
    u_min = np.where(rng.random(n) < 0.3, -1.0, -np.inf)
    u_max = np.where(rng.random(n) < 0.3, 1.0, np.inf)
    return coeffs, target, u_prev, u_min, u_max


@pytest.mark.parametrize("width", [4, 6])
def test_vectorised_call_equals_per_plant_calls(width):
    rng = np.random.default_rng(width)
    n = 10_000
    coeffs, target, u_prev, u_min, u_max = _random_cubic_plants(rng, n)
    if width == 6:
        coeffs = np.concatenate([coeffs, rng.normal(size=(n, 2))], axis=1)
    batch = solve_input(coeffs, target, u_prev, u_min, u_max)
    assert batch.u.shape == (n,)
    cases = np.bincount(batch.case, minlength=5)
    assert cases[RootCase.OUT_OF_BOUNDS] > 0  # the draw exercises the bounds
    if width == 4:
        assert cases[RootCase.CLOSED_FORM] > 0
    else:
        assert cases[RootCase.NEWTON] > 0
    shifted = coeffs.copy()
    shifted[:, 0] -= target
    size = np.sum(np.abs(shifted) * np.abs(batch.u[:, None]) ** np.arange(width), axis=1)
    assert np.all(np.abs(batch.residual[batch.exact]) <= 1e-12 * size[batch.exact])
    for k in rng.choice(n, size=150, replace=False):
        one = solve_input(coeffs[k], target[k], u_prev[k], u_min[k], u_max[k])
        assert int(one.case) == int(batch.case[k])
        assert float(one.u) == pytest.approx(batch.u[k], abs=1e-12 * max(1.0, abs(one.u)))


def test_broadcasting_of_target_and_coefficients():
    target = np.array([[0.0], [6.0]])  # (2, 1) against u_prev (3,)
    sol = solve_input(CUBIC_123, target, np.array([0.0, 1.6, -5.0]))
    assert sol.u.shape == (2, 3)
    np.testing.assert_allclose(sol.u[0], [1.0, 2.0, -3.0], atol=1e-14)
    np.testing.assert_allclose(sol.u[1], [0.0, np.sqrt(7), -np.sqrt(7)], atol=1e-14)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    roots=st.lists(st.integers(-100, 100), min_size=1, max_size=5, unique=True),
    lead=st.floats(0.1, 10.0) | st.floats(-10.0, -0.1),
    u_prev=st.floats(-6.0, 6.0),
    method=st.sampled_from(["auto", "newton"]),
)
def test_property_nearest_real_root(roots, lead, u_prev, method):
    r = np.array(roots, dtype=float) / 20.0  # distinct roots in [-5, 5], at least 0.05 apart
    c = ascending(r, lead)
    sol = solve_input(c, 0.0, u_prev, method=method)
    u = float(sol.u)
    assert bool(sol.exact)
    assert abs(float(sol.residual)) <= 1e-9 * scale(c, 0.0, u)
    dist = np.abs(r - u_prev)
    acceptable = r[dist <= dist.min() + 2e-3]  # a near-tie may go either way
    assert np.min(np.abs(acceptable - u)) <= 1e-3


@pytest.mark.parametrize("name", ["coeffs", "target", "u_prev"])
def test_nan_inputs_raise_naming_the_argument(name):
    args = {"coeffs": CUBIC_123.copy(), "target": 0.0, "u_prev": 0.0}
    args[name] = np.nan if name != "coeffs" else np.array([6.0, np.nan, 0.0, 1.0])
    with pytest.raises(InvalidInputError, match=name):
        solve_input(args["coeffs"], args["target"], args["u_prev"])
    args[name] = np.inf if name != "coeffs" else np.array([6.0, np.inf, 0.0, 1.0])
    with pytest.raises(InvalidInputError, match=name):
        solve_input(args["coeffs"], args["target"], args["u_prev"])


def test_bad_bounds_and_shapes_raise():
    with pytest.raises(InvalidInputError, match="u_min > u_max"):
        solve_input(CUBIC_123, 0.0, 0.0, u_min=1.0, u_max=0.0)
    with pytest.raises(InvalidInputError, match="u_min"):
        solve_input(CUBIC_123, 0.0, 0.0, u_min=np.nan)
    with pytest.raises(InvalidInputError, match="at least 2"):
        solve_input([1.0], 0.0, 0.0)
    with pytest.raises(InvalidInputError, match="broadcast"):
        solve_input(np.ones((3, 4)), np.zeros(2), 0.0)
    with pytest.raises(InvalidInputError, match="degree <= 3"):
        solve_input(np.ones(5), 0.0, 0.0, method="closed_form")
    with pytest.raises(InvalidInputError, match="method"):
        solve_input(CUBIC_123, 0.0, 0.0, method="bisect")


def test_evaluate_and_derivative():
    u = np.array([-1.0, 0.5, 3.0])
    np.testing.assert_allclose(evaluate(CUBIC_123, u), u**3 - 7 * u + 6, rtol=1e-15)
    np.testing.assert_allclose(derivative(CUBIC_123, u), 3 * u**2 - 7, rtol=1e-15)
    two = np.stack([CUBIC_123, 2 * CUBIC_123])
    np.testing.assert_allclose(evaluate(two, 2.5), [2.5**3 - 17.5 + 6, 2 * (2.5**3 - 17.5 + 6)])


def test_solution_is_immutable():
    sol = solve_input(CUBIC_123, 0.0, np.zeros(3))
    assert isinstance(sol, RootSolution)
    with pytest.raises(ValueError):
        sol.u[0] = 5.0


def test_vanishing_leading_coefficient_falls_back_to_newton():
    # 1 + u - u^2 + 1e-200 u^3: the cubic formula would overflow; the roots near 0 are those
    # of the quadratic, (1 -/+ sqrt(5)) / 2, the third is near 1e200
    sol = solve_input([1.0, 1.0, -1.0, 1e-200], 0.0, 0.0)
    assert int(sol.case) == RootCase.NEWTON
    assert float(sol.u) == pytest.approx((1 - np.sqrt(5)) / 2, abs=1e-15)
