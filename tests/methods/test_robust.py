"""Quadratic-stability margin (thesis section 3.3.2) and the ch. 3 Hammerstein robust cases.

Certificates are checked with numpy eigenvalues, never with the solver's status; "not
quadratically stable" claims are backed by a dual (Lagrange) witness also checked with numpy.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from uautopilot.errors import InvalidInputError
from uautopilot.methods.robust import (
    box_vertices,
    companion,
    is_quadratically_stable,
    lyapunov_residual,
    pointwise_margin,
    pointwise_stability_interval,
    quadratic_stability_certificate,
    quadratic_stability_margin,
    stability_measure,
)
from uautopilot.thesis.cases import hammerstein_robust as hr
from uautopilot.thesis.cases.hammerstein import THESIS_A_C, thesis_design

TOL = 1e-5  # bisection tolerance used throughout


def spec_cubic(delta: float) -> np.ndarray:
    """docs/thesis.md §3.4: q^3 - (1.3205 + delta) q^2 + (0.4966 + 0.9 delta) q - 0.009 delta."""
    return np.array([1.0, -(1.3205 + delta), 0.4966 + 0.9 * delta, -0.009 * delta])


def alpha_family():
    """Companion of q^2 + a1 q + a2 = A0 + a1 A1 + a2 A2."""
    a0 = np.array([[0.0, 0.0], [1.0, 0.0]])
    a1 = np.array([[-1.0, 0.0], [0.0, 0.0]])
    a2 = np.array([[0.0, -1.0], [0.0, 0.0]])
    return a0, np.stack([a1, a2])


def box(bounds):
    b = np.asarray(bounds, dtype=float)
    return b.mean(axis=1), 0.5 * (b[:, 1] - b[:, 0])


def assert_certificate(result, time):
    """P > 0 and the Lyapunov inequality at every vertex, by numpy eigenvalues."""
    p = result.certificate
    assert p is not None
    assert np.allclose(p, p.T)
    assert np.min(np.linalg.eigvalsh(p)) > 0.0
    for a in result.vertices:
        m = a.T @ p + p @ a if time == "continuous" else a.T @ p @ a - p
        assert np.max(np.linalg.eigvalsh(0.5 * (m + m.T))) < 0.0


def infeasibility_witness(vertices, time) -> float:
    """Min eigenvalue of W = sum_i L_i(Z_i) for PSD Z_i (trace sum 1), L the adjoint Lyapunov
    map (A Z + Z A' or A Z A' - Z). If it is > 0, no P > 0 makes every L_i*(P) < 0, because
    tr(P W) = sum tr(L_i*(P) Z_i) would be both > 0 and < 0. Z_i are projected onto the PSD cone
    and W is recomputed with numpy, so the solver only proposes the witness."""
    n = vertices[0].shape[0]
    zs = [cp.Variable((n, n), symmetric=True) for _ in vertices]
    t = cp.Variable()

    def adjoint(a, z):
        return a @ z + z @ a.T if time == "continuous" else a @ z @ a.T - z

    w = sum(adjoint(a, z) for a, z in zip(vertices, zs, strict=True))
    cons = [z >> 0 for z in zs]
    cons += [sum(cp.trace(z) for z in zs) == 1, 0.5 * (w + w.T) >> t * np.eye(n)]
    cp.Problem(cp.Maximize(t), cons).solve(solver=cp.CLARABEL)
    projected = []
    for z in zs:
        vals, vecs = np.linalg.eigh(0.5 * (z.value + z.value.T))
        projected.append(vecs @ np.diag(np.clip(vals, 0.0, None)) @ vecs.T)
    w_np = sum(adjoint(a, z) for a, z in zip(vertices, projected, strict=True))
    return float(np.min(np.linalg.eigvalsh(0.5 * (w_np + w_np.T))))


@pytest.fixture(scope="module")
def thesis_margins():
    return {
        "I": hr.thesis_alpha_margin(hr.CASE_I_ALPHA[0], hr.CASE_I_ALPHA[1], tol=TOL),
        "II": hr.thesis_alpha_margin(hr.CASE_II_ALPHA[0], hr.CASE_II_ALPHA[1], tol=TOL),
    }


@pytest.fixture(scope="module")
def sound_margins():
    return {
        "I": hr.sound_margin(hr.CASE_I_A, tol=TOL),
        "II": hr.sound_margin(hr.CASE_II_A, tol=TOL),
    }


# --- companion matrices -----------------------------------------------------------------------


def test_companion_has_the_given_characteristic_polynomial():
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5):
        c = np.concatenate([[1.0], rng.normal(size=n)])
        assert np.allclose(np.poly(companion(c)), c, atol=1e-10)


def test_companion_rejects_non_monic_and_nan():
    with pytest.raises(InvalidInputError, match="monic"):
        companion([2.0, 1.0, 0.5])
    with pytest.raises(InvalidInputError, match="NaN"):
        companion([1.0, np.nan])
    with pytest.raises(InvalidInputError):
        companion([1.0])


# --- closed-form scalar families -------------------------------------------------------------


@pytest.mark.parametrize(("a0", "mu", "lam"), [(0.3, 0.0, 0.2), (0.3, 0.1, 0.2), (-0.6, 0.1, 0.25)])
def test_scalar_discrete_margin_is_closed_form(a0, mu, lam):
    # x+ = (a0 + delta) x is quadratically stable iff |a0 + mu +/- theta lam| < 1
    exact = (1.0 - abs(a0 + mu)) / lam
    r = quadratic_stability_margin([[a0]], [[[1.0]]], [mu], [lam], time="discrete", tol=TOL)
    assert exact - 2 * TOL <= r.theta <= exact + 1e-9
    assert not r.reached_cap
    assert_certificate(r, "discrete")
    assert r.iterations >= 2 + int(np.log2(10.0 / TOL))


def test_scalar_continuous_margin_is_closed_form():
    # x' = (a0 + delta) x is quadratically stable iff a0 + mu + theta lam < 0
    a0, mu, lam = -2.0, 0.5, 0.5
    exact = -(a0 + mu) / lam
    r = quadratic_stability_margin([[a0]], [[[1.0]]], [mu], [lam], time="continuous", tol=TOL)
    assert exact - 2 * TOL <= r.theta <= exact + 1e-9
    assert_certificate(r, "continuous")


def test_margin_caps_at_theta_max_and_is_zero_for_an_unstable_centre():
    capped = quadratic_stability_margin([[-1.0]], [[[1.0]]], [0.0], [0.05], time="continuous")
    assert capped.reached_cap and capped.theta == 10.0  # true margin 20
    assert_certificate(capped, "continuous")
    unstable = quadratic_stability_margin([[1.2]], [[[1.0]]], [0.0], [0.1], time="discrete")
    assert unstable.theta == 0.0 and unstable.certificate is None
    assert not unstable.reached_cap


def test_is_quadratically_stable_on_simple_vertices():
    assert is_quadratically_stable([np.diag([0.5, -0.9])], time="discrete")
    assert not is_quadratically_stable([np.diag([0.5, -1.1])], time="discrete")
    assert is_quadratically_stable([np.diag([-0.1, -3.0])], time="continuous")
    assert not is_quadratically_stable([np.diag([0.5, -0.9])], time="continuous")
    p = quadratic_stability_certificate([np.diag([0.5, -0.9])], time="discrete")
    assert p is not None and lyapunov_residual(p, [np.diag([0.5, -0.9])], "discrete") < 0.0


def test_vertex_count_is_two_to_the_number_of_varying_parameters():
    a0, dirs = alpha_family()
    assert len(box_vertices(a0, dirs, [1.0, 1.0], [0.1, 0.2], 1.0)) == 4
    assert len(box_vertices(a0, dirs, [1.0, 1.0], [0.1, 0.0], 1.0)) == 2
    assert len(box_vertices(a0, dirs, [1.0, 1.0], [0.1, 0.2], 0.0)) == 1


# --- the ch. 3 design and its mismatched closed loop --------------------------------------------


def test_design_solves_the_diophantine_equation():
    d = thesis_design()
    assert np.allclose(d.S, [-0.4205, 0.4876], atol=1e-12)  # thesis after eq. (3.27)
    assert d.T[0] == pytest.approx(0.1761, abs=1e-12)  # thesis eq. (3.25)
    r_plus_s = d.R + np.concatenate([[0.0], d.S])
    assert np.allclose(r_plus_s, d.A_c, atol=1e-15)


@pytest.mark.parametrize("delta", [-1.3, -0.4, 0.0, 0.3, 0.8])
def test_mismatch_loop_is_the_spec_cubic(delta):
    d = thesis_design()
    cubic = hr.mismatch_closed_loop(d.R, d.S, delta)
    assert np.allclose(cubic, spec_cubic(delta), rtol=0.0, atol=1e-14)
    a0, a1 = hr.mismatch_family(d.R, d.S)
    assert np.allclose(a0 + delta * a1, companion(spec_cubic(delta)), atol=1e-14)
    # the physical realisation [U(t), U(t-1), y(t-1)] has the same characteristic polynomial
    phys = hr.mismatch_state_space(d.R, d.S, delta)
    assert np.allclose(np.poly(phys), spec_cubic(delta), atol=1e-10)


def test_nominal_loop_is_q_times_a_c():
    d = thesis_design()
    assert np.allclose(hr.mismatch_closed_loop(d.R, d.S, 0.0), [*d.A_c, 0.0], atol=1e-15)
    poles = np.roots(d.A_c)
    assert np.allclose(sorted(poles.imag), [-0.24631, 0.24631], atol=1e-4)
    assert np.allclose(poles.real, 0.66025, atol=1e-4)


# --- thesis-reproduction mode -------------------------------------------------------------------


def test_thesis_case_ii_margin(thesis_margins):
    r = thesis_margins["II"]
    assert r.theta == pytest.approx(0.4139, abs=1e-3)
    assert len(r.vertices) == 4
    assert_certificate(r, "continuous")


def test_thesis_case_i_margin(thesis_margins):
    r = thesis_margins["I"]
    assert r.theta == pytest.approx(1.1164, abs=1e-3)
    assert r.theta == pytest.approx(1.1239, rel=0.01)  # the printed value, within 1 %
    assert_certificate(r, "continuous")


def test_thesis_margins_are_below_the_pointwise_margins(thesis_margins):
    # s^2 + a1 s + a2 is Hurwitz iff a1 > 0 and a2 > 0: pointwise margin min(mu_i / lam_i)
    for case, bounds in (("I", hr.CASE_I_ALPHA), ("II", hr.CASE_II_ALPHA)):
        mu, lam = box(bounds)
        assert thesis_margins[case].theta <= np.min(mu / lam)


def test_stable_box_that_is_not_quadratically_stable():
    # The case II alpha box at theta = 1: every member s^2 + a1 s + a2 has a1, a2 > 0 and is
    # Hurwitz, yet no common quadratic Lyapunov function exists (margin 0.414 < 1).
    a0, dirs = alpha_family()
    mu, lam = box(hr.CASE_II_ALPHA)
    verts = box_vertices(a0, dirs, mu, lam, 1.0)
    for a1 in np.linspace(*hr.CASE_II_ALPHA[0], 7):
        for a2 in np.linspace(*hr.CASE_II_ALPHA[1], 7):
            assert stability_measure(a0 + a1 * dirs[0] + a2 * dirs[1], "continuous") < 0.0
    assert not is_quadratically_stable(verts, time="continuous")
    assert infeasibility_witness(verts, "continuous") > 1e-3


def test_continuous_test_misjudges_the_discrete_loop():
    # why the thesis mode is not a stability test: the design A_c is Schur stable but fails the
    # continuous test, and the case II box (declared stable) holds a Schur-unstable polynomial.
    assert stability_measure(companion(THESIS_A_C), "discrete") < 0.0
    assert not is_quadratically_stable([companion(THESIS_A_C)], time="continuous")
    vertex = companion([1.0, hr.CASE_II_ALPHA[0][0], hr.CASE_II_ALPHA[1][1]])
    assert stability_measure(vertex, "continuous") < 0.0
    assert stability_measure(vertex, "discrete") > 0.0


# --- sound mode --------------------------------------------------------------------------------


def test_sound_margin_case_i(sound_margins):
    r = sound_margins["I"]
    assert r.theta == pytest.approx(1.5777, abs=1e-3)
    assert len(r.vertices) == 2
    assert_certificate(r, "discrete")


def test_sound_margin_case_ii(sound_margins):
    r = sound_margins["II"]
    assert r.theta == pytest.approx(0.3768, abs=1e-3)
    assert_certificate(r, "discrete")


def test_sound_margin_is_realisation_independent(sound_margins):
    # rank-one uncertainty: the loop's own state-space form gives the same quadratic margin
    d = thesis_design()
    p0 = hr.mismatch_state_space(d.R, d.S, 0.0)
    p1 = hr.mismatch_state_space(d.R, d.S, 1.0) - p0
    for case, a_box in (("I", hr.CASE_I_A), ("II", hr.CASE_II_A)):
        centre, half = 0.5 * (a_box[0] + a_box[1]) - 0.5, 0.5 * (a_box[1] - a_box[0])
        r = quadratic_stability_margin(p0, p1, [centre], [half], time="discrete", tol=TOL)
        assert r.theta == pytest.approx(sound_margins[case].theta, abs=2 * TOL)
        assert_certificate(r, "discrete")


def test_pointwise_interval_matches_root_locus_algebra():
    lo, hi = hr.pointwise_interval()
    assert lo == pytest.approx(-0.9756, abs=1e-3)
    assert hi == pytest.approx(1.0700, abs=1e-3)
    # lower end: a real root at z = -1, p(-1) = -2.8171 - 1.909 delta = 0
    assert lo - 0.5 == pytest.approx(-2.8171 / 1.909, abs=1e-6)
    # upper end: a complex pair on |z| = 1, i.e. 1 - c3^2 - c2 + c1 c3 = 0 (Schur-Cohn), c(delta)
    # from the spec cubic: a quadratic in delta
    c0, c1 = spec_cubic(0.0), spec_cubic(1.0) - spec_cubic(0.0)
    quad = np.polysub(
        np.polysub([1.0], np.polymul([c1[3], c0[3]], [c1[3], c0[3]])),
        np.polysub([c1[2], c0[2]], np.polymul([c1[1], c0[1]], [c1[3], c0[3]])),
    )
    roots = np.roots(quad).real
    assert hi - 0.5 == pytest.approx(roots[np.argmin(abs(roots - (hi - 0.5)))], abs=1e-6)
    for a in (lo, hi):
        assert np.max(np.abs(np.roots(spec_cubic(a - 0.5)))) == pytest.approx(1.0, abs=1e-6)


def test_sound_margins_are_below_pointwise_and_the_gap_is_real(sound_margins):
    d = thesis_design()
    a0, a1 = hr.mismatch_family(d.R, d.S)

    def loop(delta):
        return a0 + delta * a1

    for case, a_box in (("I", hr.CASE_I_A), ("II", hr.CASE_II_A)):
        centre, half = 0.5 * (a_box[0] + a_box[1]) - 0.5, 0.5 * (a_box[1] - a_box[0])
        frozen = pointwise_margin(loop, centre, half, -10.0, 10.0, time="discrete")
        assert sound_margins[case].theta <= frozen
    # case II: pointwise margin 0.425 > 0.3768; at theta = 0.40 every frozen loop is stable but
    # the family is not quadratically stable (time-varying a can destabilise it)
    centre, half = 0.4, 0.4
    verts = box_vertices(a0, a1, [centre], [half], 0.40)
    for delta in np.linspace(centre - 0.4 * half, centre + 0.4 * half, 41):
        assert stability_measure(loop(delta), "discrete") < 0.0
    assert not is_quadratically_stable(verts, time="discrete")
    assert infeasibility_witness(verts, "discrete") > 1e-5


def test_pointwise_interval_of_a_scalar_family_is_closed_form():
    lo, hi = pointwise_stability_interval(
        lambda p: np.array([[0.2 + p]]), 0.0, -5.0, 5.0, time="discrete"
    )
    assert lo == pytest.approx(-1.2, abs=1e-8) and hi == pytest.approx(0.8, abs=1e-8)
    lo, hi = pointwise_stability_interval(
        lambda p: np.array([[-1.0 + p]]), 0.0, -3.0, 3.0, time="continuous"
    )
    assert lo == -3.0 and hi == pytest.approx(1.0, abs=1e-8)  # stable down to the search bound


# --- report rows --------------------------------------------------------------------------------


def test_report_rows():
    rows = hr.report_rows()
    assert len(rows) == 6
    assert all(r.section == "ch3 robust margin" for r in rows)
    assert all(r.ok for r in rows), [(r.quantity, r.ours) for r in rows if not r.ok]
    by_thesis = [r.thesis for r in rows]
    assert by_thesis[:2] == ["1.1239", "0.4139"]
    assert all(t == "n/a (sound mode)" for t in by_thesis[2:])
    assert rows[0].expected == 1.1164 and rows[0].tol == pytest.approx(0.011164)


# --- bad input ---------------------------------------------------------------------------------


def test_bad_input_raises_invalid_input_error():
    good_a0, good_dirs = alpha_family()
    with pytest.raises(InvalidInputError, match="NaN"):
        quadratic_stability_margin([[np.nan, 0.0], [0.0, 0.1]], good_dirs, [1, 1], [0.1, 0.1])
    with pytest.raises(InvalidInputError, match="directions"):
        quadratic_stability_margin(good_a0, np.zeros((2, 3, 3)), [1, 1], [0.1, 0.1])
    with pytest.raises(InvalidInputError, match="half_width"):
        quadratic_stability_margin(good_a0, good_dirs, [1, 1], [0.1, -0.1])
    with pytest.raises(InvalidInputError, match="centre"):
        quadratic_stability_margin(good_a0, good_dirs, [1, 1, 1], [0.1, 0.1])
    with pytest.raises(InvalidInputError, match="time"):
        quadratic_stability_margin(good_a0, good_dirs, [1, 1], [0.1, 0.1], time="z-domain")
    with pytest.raises(InvalidInputError, match="theta_max"):
        quadratic_stability_margin(good_a0, good_dirs, [1, 1], [0.1, 0.1], theta_max=0.0)
    with pytest.raises(InvalidInputError, match="tol"):
        quadratic_stability_margin(good_a0, good_dirs, [1, 1], [0.1, 0.1], tol=-1.0)
    with pytest.raises(InvalidInputError, match="vertices"):
        is_quadratically_stable([np.eye(2), np.eye(3)])
    with pytest.raises(InvalidInputError, match="NaN"):
        is_quadratically_stable([np.array([[np.inf]])])
    with pytest.raises(InvalidInputError, match="nominal"):
        pointwise_stability_interval(lambda p: np.array([[1.5 + p]]), 0.0, -1.0, 1.0)
    with pytest.raises(InvalidInputError, match="search range"):
        pointwise_stability_interval(lambda p: np.array([[p]]), 0.0, 1.0, -1.0)
    with pytest.raises(InvalidInputError, match="a_box"):
        hr.sound_margin((0.8, 0.1))
