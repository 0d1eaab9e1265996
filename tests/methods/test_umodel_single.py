"""One plant of plain numbers runs the root solver's kernel on floats: same answers as a batch.

``solve_input`` on one plant (1-D coefficients, scalar target / previous input / bounds) runs
the kernel on Python floats, a batch runs it on rows. Both must give the same u, residual and
case in every RootCase, bit for bit (the float kernel calls the same numpy ufuncs for the
transcendental functions, and the arithmetic is IEEE in both).
"""

import math

import numpy as np
import pytest

from uautopilot.errors import InvalidInputError
from uautopilot.methods.umodel import _ARRAY_OPS, _FLOAT_OPS, RootCase, solve_input

N = 60  # plants per family


def _from_roots(roots: np.ndarray, lead: np.ndarray) -> np.ndarray:
    """Ascending coefficients of lead * prod (u - r), one row per plant."""
    return np.array([k * np.poly(r)[::-1] for r, k in zip(roots, lead, strict=True)])


def _family(kind: str, degree: int, rng: np.random.Generator) -> np.ndarray:
    """(N, degree + 1) coefficients of one kind of plant, all of the given degree."""
    if kind == "random":  # exact roots, out of bounds, no real root (even degree)
        c = rng.normal(size=(N, degree + 1))
        c[:, 0] *= 3.0
        return c
    lead = rng.choice([-2.0, 0.5, 1.0, 3.0], size=N)
    if kind == "double":  # a double root (integer-ish, exactly representable)
        r = rng.integers(-4, 5, size=(N, degree)) / 2.0
        r[:, 1] = r[:, 0]
        return _from_roots(r, lead)
    if kind == "triple":
        r = rng.integers(-4, 5, size=(N, degree)) / 2.0
        r[:, 1] = r[:, 2] = r[:, 0]
        return _from_roots(r, lead)
    if kind == "no_real":  # products of quadratics with no real root (even degree)
        c = np.ones((N, 1))
        for _ in range(degree // 2):
            quad = np.stack(
                [0.2 + np.abs(rng.normal(size=N)) + 1.0, rng.normal(size=N), np.ones(N)], axis=1
            )
            c = np.array([np.polymul(a[::-1], b[::-1])[::-1] for a, b in zip(c, quad, strict=True)])
        return c * lead[:, None]
    if kind == "degenerate":  # lambda_1 .. lambda_M all zero
        c = np.zeros((N, degree + 1))
        c[:, 0] = rng.normal(size=N)
        return c
    if kind == "tiny_lead":  # the cubic formula would overflow: companion roots + Newton
        c = rng.normal(size=(N, degree + 1))
        c[:, -1] = 10.0 ** rng.uniform(-300, -95, size=N) * rng.choice([-1.0, 1.0], size=N)
        return c
    raise AssertionError(kind)


def _plants(kind: str, degree: int, seed: int):
    rng = np.random.default_rng(seed)
    coeffs = _family(kind, degree, rng)
    target = rng.normal(size=N) * rng.choice([0.0, 1.0], size=N)
    u_prev = rng.uniform(-3.0, 3.0, size=N)
    u_min = np.where(rng.random(N) < 0.4, rng.uniform(-2.0, 0.5, size=N), -np.inf)
    u_max = np.where(rng.random(N) < 0.4, np.maximum(u_min, rng.uniform(-0.5, 2.0, N)), np.inf)
    return coeffs, target, u_prev, u_min, u_max


FAMILIES = [
    *[("random", d) for d in range(1, 7)],
    *[("double", d) for d in (2, 3, 4, 5)],
    *[("triple", d) for d in (3, 5)],
    *[("no_real", d) for d in (2, 4, 6)],
    ("degenerate", 3),
    ("tiny_lead", 3),
]


def _check_single_equals_batch(kind: str, degree: int, method: str, seed: int) -> np.ndarray:
    coeffs, target, u_prev, u_min, u_max = _plants(kind, degree, seed)
    batch = solve_input(coeffs, target, u_prev, u_min, u_max, method=method)
    for k in range(N):
        one = solve_input(
            coeffs[k],
            float(target[k]),
            float(u_prev[k]),
            float(u_min[k]),
            float(u_max[k]),
            method=method,
        )
        assert one.u.shape == one.residual.shape == one.case.shape == ()
        where = f"{kind} degree {degree} {method} plant {k}"
        assert int(one.case) == int(batch.case[k]), where
        assert float(one.u) == float(batch.u[k]), where  # bit for bit
        assert float(one.residual) == float(batch.residual[k]), where
    return np.bincount(batch.case, minlength=len(RootCase))


@pytest.mark.parametrize("method", ["auto", "newton", "closed_form"])
def test_single_plant_equals_batch_in_every_case(method):
    seen = np.zeros(len(RootCase), dtype=int)
    for i, (kind, degree) in enumerate(FAMILIES):
        if method == "closed_form" and degree > 3:
            continue
        seen += _check_single_equals_batch(kind, degree, method, seed=100 + i)
    exact = RootCase.NEWTON if method == "newton" else RootCase.CLOSED_FORM
    # the draw exercises every case (NEWTON under closed_form: the tiny leading coefficients)
    wanted = [exact, RootCase.OUT_OF_BOUNDS, RootCase.NO_REAL_ROOT, RootCase.DEGENERATE]
    if method != "newton":
        wanted.append(RootCase.NEWTON)
    for case in wanted:
        assert seen[case] > 0, case.name


def test_double_and_triple_roots_are_found_by_both_paths():
    # the double/triple families really hold exact multiple roots the solver reports exact
    for kind, degree in (("double", 3), ("triple", 3), ("double", 5)):
        coeffs, _, u_prev, _, _ = _plants(kind, degree, seed=7)
        batch = solve_input(coeffs, 0.0, u_prev)
        assert np.all(batch.exact), kind
        for k in range(10):
            one = solve_input(coeffs[k], 0.0, float(u_prev[k]))
            assert float(one.u) == float(batch.u[k])
            assert abs(float(one.residual)) <= 1e-12 * np.sum(np.abs(coeffs[k]))


def test_batch_of_one_equals_single_call_for_lists_tuples_and_numpy_scalars():
    c = [6.0, -7.0, 0.0, 1.0]  # (u - 1)(u - 2)(u + 3)
    batch = solve_input(np.array([c]), np.array([0.5]), np.array([1.4]), -1.0, 1.8)
    for coeffs in (c, tuple(c), np.array(c)):
        one = solve_input(coeffs, np.float64(0.5), 1.4, -1, 1.8)
        assert float(one.u) == float(batch.u[0])
        assert int(one.case) == int(batch.case[0]) == RootCase.CLOSED_FORM
        assert float(one.residual) == float(batch.residual[0])
    # integer coefficients take the general path and give the same answer
    ints = solve_input(np.array([6, -7, 0, 1]), 0.5, 1.4, -1.0, 1.8)
    assert float(ints.u) == float(batch.u[0])


def test_bad_single_plants_raise_as_before():
    with pytest.raises(InvalidInputError, match="coeffs"):
        solve_input([6.0, math.nan, 0.0, 1.0], 0.0, 0.0)
    with pytest.raises(InvalidInputError, match="target"):
        solve_input([6.0, -7.0, 0.0, 1.0], math.inf, 0.0)
    with pytest.raises(InvalidInputError, match="u_prev"):
        solve_input([6.0, -7.0, 0.0, 1.0], 0.0, math.nan)
    with pytest.raises(InvalidInputError, match="u_min > u_max"):
        solve_input([6.0, -7.0, 0.0, 1.0], 0.0, 0.0, 1.0, 0.0)
    with pytest.raises(InvalidInputError, match="u_min"):
        solve_input([6.0, -7.0, 0.0, 1.0], 0.0, 0.0, math.inf)
    with pytest.raises(InvalidInputError, match="u_max"):
        solve_input([6.0, -7.0, 0.0, 1.0], 0.0, 0.0, 0.0, math.nan)
    with pytest.raises(InvalidInputError, match="at least 2"):
        solve_input([1.0], 0.0, 0.0)
    with pytest.raises(InvalidInputError, match="degree <= 3"):
        solve_input([1.0, 1.0, 0.0, 0.0, 2.0], 0.0, 0.0, method="closed_form")
    with pytest.raises(InvalidInputError, match="tol"):
        solve_input([1.0, 1.0], 0.0, 0.0, tol=math.nan)


SPECIAL = [-math.inf, -2.5, -1.0, -0.0, 0.0, 1e-300, 1.0, 3.0, 1e200, math.inf, math.nan]


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (
        a == b and math.copysign(1, a) == math.copysign(1, b)
    )


def test_float_operations_return_what_numpy_returns():
    f, a = _FLOAT_OPS, _ARRAY_OPS
    with np.errstate(all="ignore"):
        for x in SPECIAL:
            for y in SPECIAL:
                assert _same(f.div(x, y), float(a.div(np.float64(x), y))), (x, y)
                assert _same(f.maximum(x, y), float(a.maximum(x, y))), (x, y)
                if not math.isnan(y) and y <= 3.0:  # clip needs lo <= hi
                    assert _same(f.clip(x, y, 3.0), float(a.clip(x, y, 3.0))), (x, y)
                if not math.isnan(y) and y >= -3.0:
                    assert _same(f.clip(x, -3.0, y), float(a.clip(x, -3.0, y))), (x, y)
            assert _same(f.cube(x), float(a.cube(np.array([x]))[0])), x
            assert _same(f.cbrt(x), float(a.cbrt(np.array([x]))[0])), x
        xs = np.random.default_rng(3).uniform(-1.0, 1.0, 2000)
        for op in ("cbrt", "arccos", "cos", "sqrt"):
            arg = np.abs(xs) if op == "sqrt" else xs
            rows = getattr(a, op)(arg)
            assert all(
                getattr(f, op)(v) == r for v, r in zip(arg.tolist(), rows.tolist(), strict=True)
            ), op
        big = xs * 1e3
        assert all(f.cube(v) == r for v, r in zip(big.tolist(), a.cube(big).tolist(), strict=True))
