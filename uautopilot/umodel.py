"""The U-model as a polynomial in the current input, and the root solver that inverts it.

A plant written as a U-model (thesis eq. 2.2) gives its next output as a polynomial in the
current input with state-dependent coefficients,

    y(t+1) = sum_j lambda_j(t) u(t)^j,          j = 0 .. M,

and a linear design (pole placement, ch. 2-3) says what that output should be, the target U.
The control is then a real root of ``sum_j lambda_j u^j - U = 0`` (eq. 2.7). This module finds
that root for many plants at once (numpy arrays, no Python loop per plant).

Root choice: the real root nearest the previous input ``u_prev`` that lies in
``[u_min, u_max]``. On the Hammerstein plant of ch. 3 this is also what Newton-Raphson started
at the previous input (eq. 2.8) converges to (THESIS_NOTES, ch. 2-3).

Cases (``RootCase``), for each plant:

- CLOSED_FORM: degree <= 3 solved by formula (eq. 2.9 for degree 1, the stable quadratic
  formula, the trigonometric / Cardano cubic), every root polished by Newton steps.
- NEWTON: degree > 3 (or ``method="newton"``): Newton-Raphson (eq. 2.8) from ``u_prev``, with
  the derivative-zero case guarded (thesis p. 2.3: the "critical point" problem), checked
  against and backed up by the companion-matrix roots (so a Newton run that cycles, diverges or
  lands on a farther root does not decide the answer).
- OUT_OF_BOUNDS: real roots exist, none in bounds. NO_REAL_ROOT: no real root (thesis p. 2.3:
  "the algorithm will break down"). In both, the u in bounds of least |residual| is returned:
  the least of |p| over the finite bounds and the real critical points of p inside them.
- DEGENERATE: the output does not depend on u (lambda_1..lambda_M all zero, e.g. lambda1 = 0 of
  an affine plant): ``u_prev`` clipped to the bounds is returned.

A point counts as a root when ``|p(u)| <= tol * sum_j |c_j| |u|^j`` (c = the coefficients with
the target moved into c_0), the natural scale of the rounding error of p(u). Roots are then
polished to machine precision where Newton can still improve them.

Limits: the degree of each plant is its highest exactly-nonzero coefficient; coefficient ratios
that overflow float64 (|lambda_M| below ~1e-300 of the others) are not supported.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from uautopilot.errors import InvalidInputError, InversionError
from uautopilot.validate import finite_array

METHODS = ("auto", "closed_form", "newton")

_EPS = float(np.finfo(float).eps)
# |p'(u)| below this times sum_j j |c_j| |u|^(j-1) counts as a zero derivative (a critical
# point): the Newton step would be pure rounding noise, or a division by zero.
_FLAT = 1e-14
# Closed forms only where every |c_j / c_d| < this (the cubic formula cubes these ratios).
_FORMULA_LIMIT = 1e90
# Newton iterations that polish a root given by a formula or an eigenvalue.
_POLISH_ITER = 12


class RootCase(enum.IntEnum):
    """How the input of one plant was found (see the module docstring)."""

    CLOSED_FORM = 0
    NEWTON = 1
    OUT_OF_BOUNDS = 2
    NO_REAL_ROOT = 3
    DEGENERATE = 4


_REASON = {
    RootCase.OUT_OF_BOUNDS: "out_of_bounds",
    RootCase.NO_REAL_ROOT: "no_real_root",
    RootCase.DEGENERATE: "lambda1_zero",
}
_ADVICE = {
    RootCase.OUT_OF_BOUNDS: (
        "every real root lies outside [u_min, u_max]; the bounded input of least residual was "
        "returned. Widen the input bounds or ask for a smaller change of output"
    ),
    RootCase.NO_REAL_ROOT: (
        "no real input reaches the target at this state; the input of least residual was "
        "returned. Ask for a reachable output"
    ),
    RootCase.DEGENERATE: (
        "the output does not depend on the input here (lambda_1..lambda_M are all zero, e.g. "
        "lambda1 = 0), so the U-model cannot be inverted; the previous input was held"
    ),
}


@dataclass(frozen=True, eq=False)
class RootSolution:
    """The chosen input of each plant, the residual it leaves and how it was found.

    ``u``, ``residual`` and ``case`` have the broadcast shape of the plants (0-d for one
    plant, so ``float(sol.u)`` works). ``residual = sum_j lambda_j u^j - target``.
    """

    u: np.ndarray
    residual: np.ndarray
    case: np.ndarray

    def __post_init__(self) -> None:
        for name, dtype in (("u", float), ("residual", float), ("case", np.int8)):
            arr = np.array(getattr(self, name), dtype=dtype)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def exact(self) -> np.ndarray:
        """True where an exact real root in bounds was found (CLOSED_FORM or NEWTON)."""
        return (self.case == RootCase.CLOSED_FORM) | (self.case == RootCase.NEWTON)

    def require_exact(self) -> RootSolution:
        """Return self, or raise InversionError naming the first plant that is not exact."""
        bad = ~self.exact
        if not np.any(bad):
            return self
        if self.case.ndim == 0:
            index: tuple[int, ...] = ()
            where = ""
        else:
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            count = int(np.count_nonzero(bad))
            where = f" at index {index} ({count} of {bad.size} plants not exact)"
        case = RootCase(int(self.case[index]))
        raise InversionError(
            f"U-model inversion{where}: {case.name}, residual {float(self.residual[index]):.3g}"
            f", u = {float(self.u[index]):.6g}: {_ADVICE[case]}",
            reason=_REASON[case],
        )


@runtime_checkable
class UModel(Protocol):
    """A plant's U-model: the coefficients of its next output as a polynomial in u (eq. 2.2).

    ``coefficients(y_past, u_past)`` returns lambda_0 .. lambda_M (ascending) of
    y(t+1) = sum_j lambda_j u(t)^j, given ``y_past = [y(t), y(t-1), ...]`` (``n_y`` values)
    and ``u_past = [u(t-1), u(t-2), ...]`` (``n_u`` values), most recent first.
    """

    @property
    def n_y(self) -> int: ...

    @property
    def n_u(self) -> int: ...

    def coefficients(self, y_past: np.ndarray, u_past: np.ndarray) -> np.ndarray: ...


# --------------------------------------------------------------------------- evaluation


def _coeff_array(coeffs, name: str = "coeffs") -> np.ndarray:
    c = finite_array(coeffs, name)
    if c.ndim < 1 or c.shape[-1] < 2:
        raise InvalidInputError(
            f"{name}: shape {c.shape} given; the last axis must hold lambda_0..lambda_M with "
            "M >= 1 (at least 2 entries)"
        )
    return c


def _horner(c: np.ndarray, u: np.ndarray) -> np.ndarray:
    """sum_j c[..., j] u^j with broadcasting of c[..., j] against u."""
    f = c[..., -1] * np.ones_like(u)
    for j in range(c.shape[-1] - 2, -1, -1):
        f = f * u + c[..., j]
    return f


def _horner_all(c: np.ndarray, u: np.ndarray):
    """p(u), p'(u), sum_j |c_j||u|^j and sum_j j |c_j| |u|^(j-1), in one Horner pass."""
    au = np.abs(u)
    ac = np.abs(c)
    f = c[..., -1] * np.ones_like(u)
    s = ac[..., -1] * np.ones_like(u)
    fp = np.zeros_like(f)
    ds = np.zeros_like(f)
    for j in range(c.shape[-1] - 2, -1, -1):
        fp = fp * u + f
        ds = ds * au + s
        f = f * u + c[..., j]
        s = s * au + ac[..., j]
    return f, fp, s, ds


def evaluate(coeffs, u) -> np.ndarray:
    """sum_j lambda_j u^j for coefficients (..., M+1) ascending, broadcast against u."""
    c = _coeff_array(coeffs)
    uu = finite_array(u, "u")
    with np.errstate(over="ignore", invalid="ignore"):
        return _horner(c, uu)


def derivative(coeffs, u) -> np.ndarray:
    """d/du sum_j lambda_j u^j, broadcast like :func:`evaluate`."""
    c = _coeff_array(coeffs)
    uu = finite_array(u, "u")
    dc = c[..., 1:] * np.arange(1, c.shape[-1])
    with np.errstate(over="ignore", invalid="ignore"):
        return _horner(dc, uu)


# --------------------------------------------------------------------------- Newton (eq. 2.8)


def _degree(c: np.ndarray) -> np.ndarray:
    """Highest j >= 1 with c[:, j] != 0, or 0 where the polynomial is constant. c: (N, M+1)."""
    nonzero = c[:, 1:] != 0
    last = nonzero.shape[1] - np.argmax(nonzero[:, ::-1], axis=1)
    return np.where(nonzero.any(axis=1), last, 0)


def _root_bound(c: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Cauchy bound 1 + max_{j<d} |c_j / c_d|: every root has |u| below it. Shape (N,)."""
    n = np.arange(c.shape[0])
    lead = np.abs(c[n, deg])
    lower = np.where(np.arange(c.shape[1]) < deg[:, None], np.abs(c), 0.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bound = 1.0 + lower.max(axis=1) / lead
    return np.where((deg > 0) & np.isfinite(bound), bound, np.inf)


def _newton(c: np.ndarray, u0: np.ndarray, bound: np.ndarray, tol: float, max_iter: int):
    """Guarded Newton-Raphson, thesis eq. (2.8), on c (N, M+1) from starts u0 (N, K).

    Where p'(u) is numerically zero (the critical point of thesis p. 2.3) the iterate is
    nudged instead of dividing by zero; iterates are clipped to the Cauchy root bound so a
    near-zero derivative cannot throw them to infinity. Converged iterates are then polished:
    more Newton steps, each kept only while it lowers |p| (a simple root reaches machine
    precision in one or two, a multiple root keeps gaining linearly). NaN starts stay NaN.
    Returns (u, converged), both (N, K).
    """
    cc = c[:, None, :]
    hi = bound[:, None]
    u = np.array(u0, dtype=float)
    live = np.isfinite(u)
    u = np.where(live, u, 0.0)
    done = np.zeros(u.shape, dtype=bool)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for i in range(max_iter + 1):
            f, fp, s, ds = _horner_all(cc, u)
            done = live & np.isfinite(f) & (np.abs(f) <= tol * s)
            active = live & ~done & np.isfinite(f)
            if i == max_iter or not active.any():
                break
            flat = np.abs(fp) <= _FLAT * ds
            step = np.where(flat, -1e-3 * np.maximum(1.0, np.abs(u)), f / np.where(flat, 1, fp))
            u = np.where(active, np.clip(u - step, -hi, hi), u)
        for _ in range(max_iter):
            f, fp, s, ds = _horner_all(cc, u)
            ok = done & (f != 0) & (np.abs(fp) > _FLAT * ds)
            trial = u - f / np.where(ok, fp, 1.0)
            better = ok & (np.abs(_horner(cc, trial)) < np.abs(f))
            if not better.any():
                break
            u = np.where(better, trial, u)
    return np.where(live, u, np.nan), done


def newton_raphson(coeffs, target, u0, *, tol: float = 1e-12, max_iter: int = 50):
    """Thesis eq. (2.8) alone: Newton-Raphson on sum_j lambda_j u^j = target from ``u0``.

    Guarded against a zero derivative (nudge, never a division by zero) and clipped to the
    Cauchy root bound. Returns ``(u, converged)`` with the broadcast shape of target / u0 /
    coeffs[..., 0]; where not converged, u is the last iterate. Prefer :func:`solve_input`,
    which also chooses among roots and handles bounds and the no-root cases.
    """
    c, u_start, _, _, shape = _prepare(coeffs, target, u0, -np.inf, np.inf)
    _check_tol(tol, max_iter)
    u, conv = _newton(c, u_start[:, None], _root_bound(c, _degree(c)), tol, max_iter)
    return u[:, 0].reshape(shape), conv[:, 0].reshape(shape)


# --------------------------------------------------------------------------- closed forms


def _quadratic(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Real roots of a u^2 + b u + c (a != 0) as (n, 2), NaN where there are none.

    The stable form q = -(b + sign(b) sqrt(disc)) / 2, roots q/a and c/q, avoids the
    cancellation of the textbook formula. A double root computed with a slightly negative
    discriminant is caught by the critical-point candidates of the caller.
    """
    out = np.full((a.shape[0], 2), np.nan)
    disc = b * b - 4.0 * a * c
    real = disc >= 0
    sgn = np.where(b < 0, -1.0, 1.0)
    q = -0.5 * (b + sgn * np.sqrt(np.where(real, disc, 0.0)))
    out[:, 0] = np.where(real, q / a, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        out[:, 1] = np.where(real, np.where(q != 0, c / q, q / a), np.nan)
    return out


def _cubic(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Real roots of a u^3 + b u^2 + c u + d (a != 0) as (n, 3), NaN-padded.

    Depressed cubic t^3 + p t + q with u = t - B/3. One real root (disc > 0): Cardano in the
    form A = -sign(q) cbrt(|q|/2 + sqrt(disc)), t = A - p/(3A), which has no cancellation.
    Three real roots (disc <= 0): the trigonometric form. The caller polishes by Newton.
    """
    B, C, D = b / a, c / a, d / a
    p = C - B * B / 3.0
    q = 2.0 * B**3 / 27.0 - B * C / 3.0 + D
    disc = (q / 2.0) ** 2 + (p / 3.0) ** 3
    shift = -B / 3.0
    out = np.full((a.shape[0], 3), np.nan)
    one = disc > 0
    sgn = np.where(q < 0, -1.0, 1.0)
    A = -sgn * np.cbrt(np.abs(q) / 2.0 + np.sqrt(np.where(one, disc, 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        t_one = A - p / (3.0 * A)
        m = 2.0 * np.sqrt(np.maximum(-p / 3.0, 0.0))
        arg = np.where(p < 0, (3.0 * q / (2.0 * p)) * np.sqrt(np.maximum(-3.0 / p, 0.0)), 0.0)
    theta = np.arccos(np.clip(arg, -1.0, 1.0)) / 3.0
    for k in range(3):
        t_three = m * np.cos(theta - 2.0 * np.pi * k / 3.0)
        out[:, k] = np.where(one, t_one if k == 0 else np.nan, t_three) + shift
    return out


def _closed_form_roots(c: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Real roots of polynomials of degree <= 3 (per row), (N, 3) NaN-padded."""
    out = np.full((c.shape[0], 3), np.nan)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if c.shape[1] > 1:
            m = deg == 1
            out[m, 0] = -c[m, 0] / c[m, 1]  # thesis eq. (2.9)
        if c.shape[1] > 2:
            m = deg == 2
            out[m, :2] = _quadratic(c[m, 2], c[m, 1], c[m, 0])
        if c.shape[1] > 3:
            m = deg == 3
            out[m, :3] = _cubic(c[m, 3], c[m, 2], c[m, 1], c[m, 0])
    return out


def _companion_roots(c: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Real parts of all roots by companion-matrix eigenvalues, grouped by degree. (N, M)."""
    out = np.full((c.shape[0], max(c.shape[1] - 1, 1)), np.nan)
    for d in np.unique(deg[deg > 0]):
        rows = np.flatnonzero(deg == d)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            monic = c[rows, :d] / c[rows, d : d + 1]
        good = np.all(np.isfinite(monic), axis=1)
        rows, monic = rows[good], monic[good]
        if rows.size == 0:
            continue
        comp = np.zeros((rows.size, d, d))
        comp[:, np.arange(1, d), np.arange(d - 1)] = 1.0
        comp[:, :, -1] = -monic
        # Real parts of complex pairs too: a double root often comes out as a pair with a tiny
        # imaginary part. Candidates are accepted later on their residual only.
        out[rows, :d] = np.linalg.eigvals(comp).real
    return out


# --------------------------------------------------------------------------- solver


def _check_tol(tol: float, max_iter: int) -> None:
    if not (isinstance(tol, int | float) and np.isfinite(tol) and 0.0 < tol < 1.0):
        raise InvalidInputError(f"tol: {tol!r} given; a relative tolerance in (0, 1) expected")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 1:
        raise InvalidInputError(f"max_iter: {max_iter!r} given; a positive integer expected")


def _bound_array(value, name: str, forbidden: float) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: cannot be read as numbers ({exc})") from exc
    if np.any(np.isnan(arr)):
        raise InvalidInputError(f"{name}: holds NaN; give a number, or +/-inf for no bound")
    if np.any(arr == forbidden):
        raise InvalidInputError(f"{name}: {forbidden} leaves no admissible input")
    return arr


def _prepare(coeffs, target, u_prev, u_min, u_max):
    """Validate and broadcast; returns c (N, M+1) with the target moved into c_0, u_prev,
    lo, hi (N,) and the broadcast shape."""
    c = _coeff_array(coeffs)
    tgt = finite_array(target, "target")
    up = finite_array(u_prev, "u_prev")
    lo = _bound_array(u_min, "u_min", np.inf)
    hi = _bound_array(u_max, "u_max", -np.inf)
    try:
        shape = np.broadcast_shapes(c.shape[:-1], tgt.shape, up.shape, lo.shape, hi.shape)
    except ValueError as exc:
        raise InvalidInputError(
            f"coeffs {c.shape} (plants x {c.shape[-1]} coefficients), target {tgt.shape}, "
            f"u_prev {up.shape}, u_min {lo.shape}, u_max {hi.shape} do not broadcast to one "
            "shape of plants"
        ) from exc
    lo, hi = np.broadcast_to(lo, shape).ravel(), np.broadcast_to(hi, shape).ravel()
    if np.any(lo > hi):
        i = int(np.argmax(lo > hi))
        raise InvalidInputError(
            f"u_min > u_max (first at flat index {i}: {lo[i]} > {hi[i]}); swap or fix the bounds"
        )
    n_coef = c.shape[-1]
    cc = np.broadcast_to(c, (*shape, n_coef)).reshape(-1, n_coef).copy()
    cc[:, 0] -= np.broadcast_to(tgt, shape).ravel()
    return cc, np.broadcast_to(up, shape).ravel().copy(), lo, hi, shape


def solve_input(
    coeffs,
    target,
    u_prev,
    u_min=-np.inf,
    u_max=np.inf,
    *,
    method: str = "auto",
    tol: float = 1e-12,
    max_iter: int = 50,
) -> RootSolution:
    """Solve sum_j coeffs[..., j] * u**j = target for u (thesis eq. 2.7), for many plants.

    coeffs: (..., M+1) ascending (lambda_0 .. lambda_M), M >= 1. target, u_prev, u_min,
    u_max broadcast against coeffs[..., 0]; the bounds may be +/-inf. method: "auto" (closed
    form where every plant has degree <= 3, Newton otherwise), "closed_form" (degree <= 3
    only), "newton" (eq. 2.8 from u_prev, checked against companion-matrix roots). tol: the
    relative residual accepted as a root (see the module docstring). max_iter: Newton
    iterations per start. Returns a RootSolution; see RootCase for the cases.
    """
    if method not in METHODS:
        raise InvalidInputError(f"method: {method!r} given; one of {METHODS} expected")
    _check_tol(tol, max_iter)
    c, up, lo, hi, shape = _prepare(coeffs, target, u_prev, u_min, u_max)
    deg = _degree(c)
    m_eff = max(int(deg.max(initial=0)), 1)
    c = c[:, : m_eff + 1]
    if method == "closed_form" and m_eff > 3:
        raise InvalidInputError(
            f"method='closed_form': degree {m_eff} given; closed forms exist here for degree "
            "<= 3 only, use method='auto' or 'newton'"
        )
    closed = method == "closed_form" or (method == "auto" and m_eff <= 3)

    dc = c[:, 1:] * np.arange(1, m_eff + 1)  # p'(u), for the critical points
    ddeg = np.maximum(deg - 1, 0)
    bound = _root_bound(c, deg)
    # The cubic formula cubes c_j / c_d: where that could overflow (a nearly vanishing leading
    # coefficient) the plant goes the Newton way instead, whatever the method.
    by_formula = closed & (bound < _FORMULA_LIMIT)
    starts = np.full((c.shape[0], max(3, m_eff)), np.nan)
    crit = np.full((c.shape[0], max(3, m_eff)), np.nan)
    if by_formula.any():
        rows = by_formula
        starts[rows, :3] = _closed_form_roots(c[rows], deg[rows])
        crit[rows, :3] = _closed_form_roots(dc[rows], ddeg[rows])
    if not by_formula.all():
        rows = ~by_formula
        starts[rows, :m_eff] = _companion_roots(c[rows], deg[rows])
        crit[rows, : max(m_eff - 1, 1)] = _companion_roots(dc[rows], ddeg[rows])
    # Formula and eigenvalue roots are already close: a few Newton steps polish a real one, and
    # one that does not settle quickly is the real part of a complex pair.
    polish = min(max_iter, _POLISH_ITER)
    roots, _ = _newton(c, starts, bound, tol, polish)
    crit, _ = _newton(dc, crit, _root_bound(dc, ddeg), tol, polish)
    if not by_formula.all():
        # thesis eq. (2.8): Newton from the previous input, the full max_iter
        from_prev, _ = _newton(c, np.where(by_formula, np.nan, up)[:, None], bound, tol, max_iter)
        roots = np.concatenate([from_prev, roots], axis=1)

    # Roots: polished candidates, and critical points where p vanishes (double roots).
    cand = np.concatenate([roots, crit], axis=1)
    with np.errstate(over="ignore", invalid="ignore"):
        f, _, s, _ = _horner_all(c[:, None, :], cand)
        is_root = np.isfinite(cand) & np.isfinite(f) & (np.abs(f) <= tol * s)
        slack = 4.0 * _EPS * np.maximum(1.0, np.abs(cand))
        inside = is_root & (cand >= lo[:, None] - slack) & (cand <= hi[:, None] + slack)
    dist = np.where(inside, np.abs(cand - up[:, None]), np.inf)
    pick = np.argmin(dist, axis=1)
    rows = np.arange(c.shape[0])
    u = np.clip(cand[rows, pick], lo, hi)
    found = inside.any(axis=1)

    # No root in bounds: least |p| over finite bounds, critical points in bounds and the
    # clipped previous input (this last keeps the set non-empty whatever happened above).
    fall = np.concatenate([crit, lo[:, None], hi[:, None], np.clip(up, lo, hi)[:, None]], axis=1)
    fall = np.where(np.isfinite(fall) & (fall >= lo[:, None]) & (fall <= hi[:, None]), fall, np.nan)
    with np.errstate(over="ignore", invalid="ignore"):
        g = np.abs(_horner(c[:, None, :], np.where(np.isnan(fall), 0.0, fall)))
    g = np.where(np.isnan(fall) | ~np.isfinite(g), np.inf, g)
    best = g.min(axis=1, keepdims=True)
    near_best = g <= best * (1.0 + 1e-12)
    fdist = np.where(near_best, np.abs(fall - up[:, None]), np.inf)
    u_fall = fall[rows, np.argmin(fdist, axis=1)]

    case = np.where(
        found,
        np.where(by_formula, RootCase.CLOSED_FORM, RootCase.NEWTON),
        np.where(is_root.any(axis=1), RootCase.OUT_OF_BOUNDS, RootCase.NO_REAL_ROOT),
    )
    u = np.where(found, u, u_fall)
    degenerate = deg == 0
    u = np.where(degenerate, np.clip(up, lo, hi), u)
    case = np.where(degenerate, RootCase.DEGENERATE, case)

    u = u.reshape(shape) + 0.0  # + 0.0 turns a -0.0 into 0.0
    residual = evaluate(np.asarray(coeffs, dtype=float), u) - np.asarray(target, dtype=float)
    return RootSolution(u=u, residual=np.broadcast_to(residual, shape), case=case.reshape(shape))
