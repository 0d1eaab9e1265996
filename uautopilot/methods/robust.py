"""Robust stability of an affine-in-parameters matrix family: quadratic stability by LMIs.

Thesis section 3.3.2. The uncertain system is (thesis eq. (3.10))

    A(delta) = A0 + delta_1 A_1 + ... + delta_k A_k,

each delta_i ranging over the box [mu_i - theta lam_i, mu_i + theta lam_i] with centre mu_i and
half width lam_i (the text after eq. (3.11); the printed "mu_i = 1/2(delta-, delta+),
lam_i = 1/2(delta-, delta+)" lost its signs: mu_i = (delta- + delta+)/2 is the centre and
lam_i = (delta+ - delta-)/2 the half width). The family is quadratically stable when one P > 0
satisfies the Lyapunov inequality for every member (thesis eq. (3.7)); since the inequality is
affine in A, checking the 2^k box vertices (the vertex set of eq. (3.11)) is enough.
Quadratic stability guarantees stability even when delta(t) varies arbitrarily in time inside
the box; it is therefore never larger than the frozen-parameter ("pointwise") margin.

The margin is the largest theta for which the box is quadratically stable, found by bisection
on theta, as MATLAB's ``quadstab`` (which the thesis used) reports it.

Two time bases: ``"continuous"`` checks A'P + PA < 0 (x' = A x, thesis eq. (3.7));
``"discrete"`` checks A'PA - P < 0 (x+ = A x, the Stein inequality), which is the right test for
a loop written in the forward shift operator q.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import cvxpy as cp
import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.validate import finite_array, square_matrix

TimeBase = Literal["discrete", "continuous"]
_TIME_BASES = ("discrete", "continuous")

#: default strictness of the LMIs: P >= I and (Lyapunov expression) <= -eps I. Feasibility is
#: homogeneous in P, so with P >= I this only rejects boxes within O(eps) of the true margin.
DEFAULT_EPS = 1e-7


@dataclass(frozen=True)
class MarginResult:
    """Quadratic-stability margin of a box family.

    ``theta``: largest certified box scaling (0.0 if even the centre matrix is not stable;
    ``theta_max`` if the cap was reached, then ``reached_cap`` is True).
    ``iterations``: number of LMI problems solved.
    ``certificate``: the Lyapunov matrix P found at ``theta`` (None when theta is 0 because the
    centre itself is unstable). ``vertices``: the box vertices at ``theta``.
    ``residual``: the largest eigenvalue, over the vertices, of A'P + PA (continuous) or
    A'PA - P (discrete) at the certificate, computed by numpy (negative means verified).
    """

    theta: float
    iterations: int
    certificate: np.ndarray | None
    vertices: tuple[np.ndarray, ...]
    time: TimeBase
    reached_cap: bool
    residual: float


def _check_time(time: str) -> None:
    if time not in _TIME_BASES:
        raise InvalidInputError(f"time: {time!r} given; use 'discrete' or 'continuous'")


def _positive(value: float, name: str) -> float:
    v = float(finite_array(value, name, shape=()))
    if v <= 0.0:
        raise InvalidInputError(f"{name}: {v} given; it must be a positive number")
    return v


def companion(coefficients) -> np.ndarray:
    """Companion matrix of the monic polynomial z^n + c1 z^(n-1) + ... + cn.

    ``coefficients`` = [1, c1, ..., cn] in descending powers (numpy.poly order). The matrix has
    -[c1 ... cn] as its first row and ones on the subdiagonal; its characteristic polynomial is
    the given one, and it is affine in the coefficients (so an affine-in-delta polynomial gives
    an affine-in-delta matrix family).

    Not :func:`uautopilot.methods.design.companion`, which builds a desired loop (a LinearDesign
    with
    B_d and dt) in the controllable canonical form of thesis eq. (4.17): last row reversed,
    ones on the superdiagonal, i.e. J C J for this matrix C and the reversal permutation J.
    The two are similar matrices (same characteristic polynomial), kept apart so that
    neither module pulls in the other's heavy dependency (cvxpy here, python-control there).
    """
    c = finite_array(coefficients, "coefficients", shape=(None,))
    if c.size < 2:
        raise InvalidInputError(
            f"coefficients: {c.size} given; a polynomial of degree >= 1 needs at least 2"
        )
    if c[0] != 1.0:
        raise InvalidInputError(
            f"coefficients: leading coefficient {c[0]} given, 1 expected (monic); "
            "divide the polynomial by its leading coefficient"
        )
    n = c.size - 1
    a = np.zeros((n, n))
    a[0, :] = -c[1:]
    a[1:, :-1] = np.eye(n - 1)
    return a


def _family(
    A0, directions, centre, half_width
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    a0 = square_matrix(A0, "A0")
    n = a0.shape[0]
    dirs = finite_array(directions, "directions")
    if dirs.ndim == 2 and dirs.shape == (n, n):
        dirs = dirs[None, :, :]
    if dirs.ndim != 3 or dirs.shape[1:] != (n, n) or dirs.shape[0] == 0:
        raise InvalidInputError(
            f"directions: shape {dirs.shape} given, (k, {n}, {n}) expected "
            "(one matrix A_i per uncertain parameter, each the size of A0)"
        )
    k = dirs.shape[0]
    mu = finite_array(np.atleast_1d(np.asarray(centre, dtype=float)), "centre", shape=(k,))
    lam = finite_array(np.atleast_1d(np.asarray(half_width, dtype=float)), "half_width", shape=(k,))
    if np.any(lam < 0.0):
        i = int(np.argmax(lam < 0.0))
        raise InvalidInputError(
            f"half_width[{i}]: {lam[i]} given; a half width must be >= 0 "
            "(lam = (upper - lower)/2 of the parameter's box)"
        )
    return a0, dirs, mu, lam


def box_vertices(A0, directions, centre, half_width, theta: float) -> tuple[np.ndarray, ...]:
    """The vertex matrices of A0 + sum_i delta_i A_i over delta_i in mu_i +/- theta lam_i.

    Thesis eq. (3.11). Parameters with zero half width stay at their centre, so the family has
    2^m vertices for m parameters that actually vary (1 vertex if none varies).
    """
    a0, dirs, mu, lam = _family(A0, directions, centre, half_width)
    th = float(finite_array(theta, "theta", shape=()))
    if th < 0.0:
        raise InvalidInputError(f"theta: {th} given; the box scaling must be >= 0")
    return _vertices(a0, dirs, mu, lam, th)


def _vertices(a0, dirs, mu, lam, theta) -> tuple[np.ndarray, ...]:
    base = a0 + np.tensordot(mu, dirs, axes=1)
    varying = [i for i in range(lam.size) if lam[i] > 0.0 and theta > 0.0]
    out = []
    for signs in itertools.product((-1.0, 1.0), repeat=len(varying)):
        a = base.copy()
        for s, i in zip(signs, varying, strict=True):
            a = a + s * theta * lam[i] * dirs[i]
        out.append(a)
    return tuple(out)


def _check_vertices(vertices) -> tuple[np.ndarray, ...]:
    if isinstance(vertices, np.ndarray) and vertices.ndim == 2:
        vertices = [vertices]
    verts = tuple(square_matrix(v, f"vertices[{i}]") for i, v in enumerate(vertices))
    if not verts:
        raise InvalidInputError("vertices: empty; give at least one matrix")
    n = verts[0].shape[0]
    for i, v in enumerate(verts):
        if v.shape != (n, n):
            raise InvalidInputError(
                f"vertices[{i}]: shape {v.shape} given, ({n}, {n}) expected "
                "(all vertices must have the size of vertices[0])"
            )
    return verts


def lyapunov_residual(P, vertices, time: TimeBase = "discrete") -> float:
    """Largest eigenvalue over the vertices of A'P + PA (continuous) or A'PA - P (discrete).

    Computed with numpy, independently of any solver: a negative value, together with P > 0,
    verifies a quadratic-stability certificate.
    """
    _check_time(time)
    verts = _check_vertices(vertices)
    p = square_matrix(P, "P", n=verts[0].shape[0])
    p = 0.5 * (p + p.T)
    worst = -np.inf
    for a in verts:
        m = a.T @ p + p @ a if time == "continuous" else a.T @ p @ a - p
        worst = max(worst, float(np.max(np.linalg.eigvalsh(0.5 * (m + m.T)))))
    return worst


def _certificate(verts: tuple[np.ndarray, ...], time: str, eps: float) -> np.ndarray | None:
    """P >= I with (Lyapunov expression) <= -eps I at every vertex, verified by numpy; else None."""
    n = verts[0].shape[0]
    eye = np.eye(n)
    p = cp.Variable((n, n), symmetric=True)
    constraints = [p >> eye]
    for a in verts:
        m = a.T @ p + p @ a if time == "continuous" else a.T @ p @ a - p
        constraints.append(0.5 * (m + m.T) << -eps * eye)
    problem = cp.Problem(cp.Minimize(0), constraints)
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        return None  # the solver failed: nothing is certified
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or p.value is None:
        return None  # infeasible (or unknown): not certified
    cert = 0.5 * (p.value + p.value.T)
    # Do not trust the status alone: check the inequalities with numpy (half the asked margins).
    if not np.all(np.isfinite(cert)) or np.min(np.linalg.eigvalsh(cert)) < 0.5:
        return None
    if lyapunov_residual(cert, verts, time) > -0.5 * eps:
        return None
    return cert


def quadratic_stability_certificate(
    vertices, time: TimeBase = "discrete", eps: float = DEFAULT_EPS
) -> np.ndarray | None:
    """A common Lyapunov matrix P (P >= I) for all vertices, or None if none was certified.

    None means the LMIs were infeasible, the solver failed, or the returned P did not pass the
    numpy check: in every case quadratic stability is not certified.
    """
    _check_time(time)
    return _certificate(_check_vertices(vertices), time, _positive(eps, "eps"))


def is_quadratically_stable(
    vertices, time: TimeBase = "discrete", eps: float = DEFAULT_EPS
) -> bool:
    """True iff a common P > 0 is found (and verified) with, at every vertex A,
    A'P + PA < 0 (continuous, thesis eq. (3.7)) or A'PA - P < 0 (discrete)."""
    return quadratic_stability_certificate(vertices, time, eps) is not None


def quadratic_stability_margin(
    A0,
    directions,
    centre,
    half_width,
    time: TimeBase = "discrete",
    theta_max: float = 10.0,
    tol: float = 1e-5,
    eps: float = DEFAULT_EPS,
) -> MarginResult:
    """Largest theta for which A0 + sum delta_i A_i, delta_i in centre_i +/- theta half_width_i,
    is quadratically stable (thesis section 3.3.2, the quantity MATLAB's quadstab returns).

    ``directions``: array (k, n, n) of the A_i (a single (n, n) matrix means k = 1).
    Bisection on [0, theta_max] to ``tol`` (the boxes are nested, so feasibility is monotone
    in theta). The returned theta is certified (its certificate passes the numpy check); the
    true margin lies in [theta, theta + tol].
    """
    _check_time(time)
    a0, dirs, mu, lam = _family(A0, directions, centre, half_width)
    cap = _positive(theta_max, "theta_max")
    step = _positive(tol, "tol")
    strict = _positive(eps, "eps")

    solves = 0

    def attempt(theta: float) -> tuple[np.ndarray | None, tuple[np.ndarray, ...]]:
        nonlocal solves
        solves += 1
        verts = _vertices(a0, dirs, mu, lam, theta)
        return _certificate(verts, time, strict), verts

    def result(theta, cert, verts, reached_cap) -> MarginResult:
        res = np.nan if cert is None else lyapunov_residual(cert, verts, time)
        return MarginResult(theta, solves, cert, verts, time, reached_cap, res)

    cert, verts = attempt(cap)
    if cert is not None:
        return result(cap, cert, verts, True)
    cert, verts = attempt(0.0)
    if cert is None:
        # The centre matrix alone is not stable: no box around it is.
        return result(0.0, None, verts, False)
    lo, hi = 0.0, cap
    while hi - lo > step:
        mid = 0.5 * (lo + hi)
        c_mid, v_mid = attempt(mid)
        if c_mid is not None:
            lo, cert, verts = mid, c_mid, v_mid
        else:
            hi = mid
    return result(lo, cert, verts, False)


def stability_measure(A, time: TimeBase = "discrete") -> float:
    """Spectral radius minus 1 (discrete) or spectral abscissa (continuous): < 0 iff stable."""
    _check_time(time)
    eig = np.linalg.eigvals(square_matrix(A, "A"))
    if time == "discrete":
        return float(np.max(np.abs(eig)) - 1.0)
    return float(np.max(eig.real))


def pointwise_stability_interval(
    matrix_fn: Callable[[float], np.ndarray],
    nominal: float,
    lower: float,
    upper: float,
    time: TimeBase = "discrete",
    tol: float = 1e-10,
    grid: int = 2001,
) -> tuple[float, float]:
    """The interval (lo, hi) around ``nominal`` on which the frozen matrix is stable.

    ``matrix_fn(p)`` returns the closed-loop matrix at the scalar parameter p (for a
    characteristic polynomial use ``lambda p: companion(poly(p))``). The connected stable set
    containing ``nominal`` is bracketed on a grid of ``grid`` points over [lower, upper] and each
    end is refined by bisection to ``tol``. An end equal to ``lower`` or ``upper`` means "stable
    up to the search bound". An unstable sliver narrower than the grid step can be missed.
    """
    _check_time(time)
    nom = float(finite_array(nominal, "nominal", shape=()))
    lo_b = float(finite_array(lower, "lower", shape=()))
    hi_b = float(finite_array(upper, "upper", shape=()))
    if not lo_b <= nom <= hi_b or lo_b == hi_b:
        raise InvalidInputError(
            f"search range: lower={lo_b}, nominal={nom}, upper={hi_b} given; "
            "need lower <= nominal <= upper and lower < upper"
        )
    step_tol = _positive(tol, "tol")
    if int(grid) < 3:
        raise InvalidInputError(f"grid: {grid} given; use at least 3 points")

    def measure(p: float) -> float:
        return stability_measure(square_matrix(matrix_fn(p), f"matrix_fn({p})"), time)

    if not measure(nom) < 0.0:
        raise InvalidInputError(
            f"nominal: the matrix at {nom} is not stable (measure {measure(nom):.3g}); "
            "there is no stability interval around it; pick a stable nominal value"
        )
    spacing = (hi_b - lo_b) / (int(grid) - 1)

    def edge(bound: float) -> float:
        n_steps = max(1, int(np.ceil(abs(bound - nom) / spacing)))
        inside = nom
        for p in np.linspace(nom, bound, n_steps + 1)[1:]:
            if measure(float(p)) < 0.0:
                inside = float(p)
                continue
            outside = float(p)
            while abs(outside - inside) > step_tol:
                mid = 0.5 * (inside + outside)
                if measure(mid) < 0.0:
                    inside = mid
                else:
                    outside = mid
            return inside
        return bound

    return edge(lo_b), edge(hi_b)


def pointwise_margin(
    matrix_fn: Callable[[float], np.ndarray],
    centre: float,
    half_width: float,
    lower: float,
    upper: float,
    time: TimeBase = "discrete",
) -> float:
    """Frozen-parameter margin of a one-parameter box: the largest theta such that every p in
    centre +/- theta half_width gives a stable matrix (an upper bound of the quadratic margin).
    """
    lam = _positive(half_width, "half_width")
    lo, hi = pointwise_stability_interval(matrix_fn, centre, lower, upper, time)
    return min(hi - centre, centre - lo) / lam


__all__ = [
    "DEFAULT_EPS",
    "MarginResult",
    "TimeBase",
    "box_vertices",
    "companion",
    "is_quadratically_stable",
    "lyapunov_residual",
    "pointwise_margin",
    "pointwise_stability_interval",
    "quadratic_stability_certificate",
    "quadratic_stability_margin",
    "stability_measure",
]
