"""The U-model as a polynomial in the current input, and the root solver that inverts it.

A plant written as a U-model (thesis eq. 2.2) gives its next output as a polynomial in the
current input with state-dependent coefficients,

    y(t+1) = sum_j lambda_j(t) u(t)^j,          j = 0 .. M,

and a linear design (pole placement, ch. 2-3) says what that output should be, the target U.
The control is then a real root of ``sum_j lambda_j u^j - U = 0`` (eq. 2.7). This module finds
that root for many plants at once (numpy arrays, no Python loop per plant), or for one plant
given as plain numbers on Python floats: the solver is one kernel run on rows or on floats
(see "kernel operations" below), and both give the same answer bit for bit.

Root choice: the real root nearest the previous input ``u_prev`` that lies in
``[u_min, u_max]``. On the Hammerstein plant of ch. 3 this is also what Newton-Raphson started
at the previous input (eq. 2.8) converges to (docs/thesis.md §2.1).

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
import functools
import math
import operator
from collections.abc import Callable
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
_NUMBER = (float, int)
_INTEGER = (int, np.integer)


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


# --------------------------------------------------------------------------- kernel operations
#
# The solver (Horner, Newton, the closed forms, the root choice) is written once, as plain
# arithmetic on polynomial coefficients given as a list of components c_0 .. c_d plus the
# operations of an ``_Ops`` namespace, in the style of ``quadrotor.kernel_ops``. With
# ``_FLOAT_OPS`` every component is a Python float: one plant, no numpy call on 1-element
# arrays (a single solve used to cost ~600 of them). With ``_ARRAY_OPS`` every component is an
# (n,) row of n plants of the same degree, so a batch is a few passes over rows. Comparisons,
# ``&``, ``|``, ``abs`` and the arithmetic are IEEE in both; the float cbrt, arccos, cos and
# cube call the numpy ufunc (on this kind of CPU numpy's SIMD versions differ from libm in the
# last bit), so a float run gives bit for bit what the row run gives for that plant.


@dataclass(frozen=True, slots=True)
class _Ops:
    """isfinite, any (any element true), not_ (logical), where(cond, a, b) (both evaluated),
    maximum and clip (NaN passes through, as in numpy), sqrt, cbrt, arccos, cos, cube (x**3),
    div (IEEE division: +/-inf or NaN for a zero divisor, never an exception) and companion
    (real parts of the roots of c_0 + .. + c_d u^d, c_d != 0, by companion-matrix
    eigenvalues; NaN where a monic coefficient overflows)."""

    isfinite: Callable
    any: Callable
    not_: Callable
    where: Callable
    maximum: Callable
    clip: Callable
    sqrt: Callable
    cbrt: Callable
    arccos: Callable
    cos: Callable
    cube: Callable
    div: Callable
    companion: Callable


def _where(cond, a, b):
    return a if cond else b


def _maximum(a: float, b: float) -> float:
    return a if (a > b or a != a) else b  # as numpy's: NaN wins, b of equals (0.0 of -0.0, 0.0)


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)  # as numpy's: NaN passes, x of equals


def _div(a: float, b: float) -> float:
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _cube(x: float) -> float:
    if -1e100 < x < 1e100:
        return float(np.power(x, 3.0))
    with np.errstate(over="ignore", invalid="ignore"):  # overflows to +/-inf as the rows do
        return float(np.power(x, 3.0))


def _cube_rows(x: np.ndarray) -> np.ndarray:
    return x**3


@functools.cache
def _companion_ones(d: int) -> np.ndarray:
    """The d x d companion matrix with its last column zero: ones on the subdiagonal."""
    ones = np.eye(d, k=-1)
    ones.setflags(write=False)
    return ones


def _companion(c: list[float]) -> list[float]:
    d = len(c) - 1
    lead = c[d]
    monic = [x / lead for x in c[:d]]
    if not all(map(math.isfinite, monic)):
        return [math.nan] * d
    comp = _companion_ones(d).copy()
    comp[:, -1] = [-x for x in monic]
    return np.linalg.eigvals(comp).real.tolist()


def _companion_rows(c: list[np.ndarray]) -> list[np.ndarray]:
    d = len(c) - 1
    monic = np.stack([x / c[d] for x in c[:d]], axis=1)
    good = np.all(np.isfinite(monic), axis=1)
    out = np.full((d, monic.shape[0]), np.nan)
    if good.any():
        comp = np.broadcast_to(_companion_ones(d), (int(np.count_nonzero(good)), d, d)).copy()
        comp[:, :, -1] = -monic[good]
        # Real parts of complex pairs too: a double root often comes out as a pair with a tiny
        # imaginary part. Candidates are accepted later on their residual only.
        out[:, good] = np.linalg.eigvals(comp).real.T
    return list(out)


_FLOAT_OPS = _Ops(
    isfinite=math.isfinite,
    any=bool,
    not_=operator.not_,
    where=_where,
    maximum=_maximum,
    clip=_clip,
    sqrt=math.sqrt,  # correctly rounded, as np.sqrt
    cbrt=lambda x: float(np.cbrt(x)),
    arccos=lambda x: float(np.arccos(x)),
    cos=lambda x: float(np.cos(x)),
    cube=_cube,
    div=_div,
    companion=_companion,
)


def _any_rows(x) -> bool:
    return bool(np.asarray(x).any())  # np.any costs a few us of Python per call


_ARRAY_OPS = _Ops(
    isfinite=np.isfinite,
    any=_any_rows,
    not_=np.logical_not,
    where=np.where,
    maximum=np.maximum,
    clip=np.clip,
    sqrt=np.sqrt,
    cbrt=np.cbrt,
    arccos=np.arccos,
    cos=np.cos,
    cube=_cube_rows,
    div=np.divide,
    companion=_companion_rows,
)


# --------------------------------------------------------------------------- evaluation


def _coeff_array(coeffs, name: str = "coeffs") -> np.ndarray:
    c = finite_array(coeffs, name)
    if c.ndim < 1 or c.shape[-1] < 2:
        raise InvalidInputError(
            f"{name}: shape {c.shape} given; the last axis must hold lambda_0..lambda_M with "
            "M >= 1 (at least 2 entries)"
        )
    return c


def _columns(c: np.ndarray) -> list[np.ndarray]:
    """The coefficients c[..., j] as a list of components (views)."""
    return [c[..., j] for j in range(c.shape[-1])]


def _horner(c, u):
    """sum_j c[j] u^j for components c[j] (floats, or arrays broadcast against u)."""
    f = c[-1]
    for j in range(len(c) - 2, -1, -1):
        f = f * u + c[j]
    return f


def _poly(c) -> tuple:
    """c_0 .. c_d as (c_d, |c_d|, ((c_{d-1}, |c_{d-1}|), ..., (c_0, |c_0|))) for the Horner
    passes below (built once per polynomial, not once per evaluation)."""
    return c[-1], abs(c[-1]), [(x, abs(x)) for x in c[-2::-1]]


def _horner_abs(poly, u, au):
    """p(u) and sum_j |c_j| |u|^j (au = |u|), in one Horner pass."""
    f, s, rest = poly
    for cj, acj in rest:
        f = f * u + cj
        s = s * au + acj
    return f, s


def _horner_all(poly, u, au):
    """p(u), p'(u), sum_j |c_j||u|^j and sum_j j |c_j| |u|^(j-1), in one Horner pass."""
    f, s, rest = poly
    fp = ds = 0.0
    for cj, acj in rest:
        fp = fp * u + f
        ds = ds * au + s
        f = f * u + cj
        s = s * au + acj
    return f, fp, s, ds


def evaluate(coeffs, u) -> np.ndarray:
    """sum_j lambda_j u^j for coefficients (..., M+1) ascending, broadcast against u."""
    c = _coeff_array(coeffs)
    uu = finite_array(u, "u")
    with np.errstate(over="ignore", invalid="ignore"):
        return _horner(_columns(c), uu)


def derivative(coeffs, u) -> np.ndarray:
    """d/du sum_j lambda_j u^j, broadcast like :func:`evaluate`."""
    c = _coeff_array(coeffs)
    uu = finite_array(u, "u")
    dc = c[..., 1:] * np.arange(1, c.shape[-1])
    with np.errstate(over="ignore", invalid="ignore"):
        return _horner(_columns(dc), uu)


# --------------------------------------------------------------------------- Newton (eq. 2.8)


def _degree(c: np.ndarray) -> np.ndarray:
    """Highest j >= 1 with c[:, j] != 0, or 0 where the polynomial is constant. c: (N, M+1)."""
    nonzero = c[:, 1:] != 0
    last = nonzero.shape[1] - np.argmax(nonzero[:, ::-1], axis=1)
    return np.where(nonzero.any(axis=1), last, 0)


def _root_bound(c, ops: _Ops):
    """Cauchy bound 1 + max_{j<d} |c_j / c_d| of c_0 .. c_d (c_d != 0): every root has |u|
    below it; inf where it overflows."""
    low = abs(c[0])
    for j in range(1, len(c) - 1):
        low = ops.maximum(low, abs(c[j]))
    bound = 1.0 + low / abs(c[-1])
    return ops.where(ops.isfinite(bound), bound, math.inf)


def _newton(poly, u0, bound, tol: float, max_iter: int, ops: _Ops):
    """Guarded Newton-Raphson, thesis eq. (2.8), on ``poly`` (see :func:`_poly`) from u0.

    Where p'(u) is numerically zero (the critical point of thesis p. 2.3) the iterate is
    nudged instead of dividing by zero; iterates are clipped to the root bound so a
    near-zero derivative cannot throw them to infinity. Converged iterates are then polished:
    more Newton steps, each kept only while it lowers |p| (a simple root reaches machine
    precision in one or two, a multiple root keeps gaining linearly). A start that is not
    finite gives NaN. Returns (u, converged).
    """
    where, isfinite, any_ = ops.where, ops.isfinite, ops.any
    live = isfinite(u0)
    if not any_(live):
        nan = where(live, u0, math.nan)
        return nan, live, nan, nan
    u = where(live, u0, 0.0)
    maximum, clip, low = ops.maximum, ops.clip, -bound
    for i in range(max_iter + 1):
        au = abs(u)
        f, fp, s, ds = _horner_all(poly, u, au)
        ok = live & isfinite(f)
        af, scale = abs(f), tol * s
        done = ok & (af <= scale)
        if i == max_iter:
            break
        active = ok & (af > scale)  # = ok and not done: s is never NaN here
        if not any_(active):
            break
        # ds >= 0 and never NaN for finite c and u, so fp == 0 is always flat: no division
        # by zero below.
        flat = abs(fp) <= _FLAT * ds
        step = where(flat, -1e-3 * maximum(1.0, au), f / where(flat, 1.0, fp))
        u = where(active, clip(u - step, low, bound), u)
    if any_(done):
        # polish; f, fp, s, ds are those of the current u throughout
        for _ in range(max_iter):
            ok = done & (f != 0) & (abs(fp) > _FLAT * ds)
            if not any_(ok):
                break
            trial = u - f / where(ok, fp, 1.0)
            f_t, fp_t, s_t, ds_t = _horner_all(poly, trial, abs(trial))
            better = ok & (abs(f_t) < abs(f))
            if not any_(better):
                break
            u = where(better, trial, u)
            f = where(better, f_t, f)
            fp = where(better, fp_t, fp)
            s = where(better, s_t, s)
            ds = where(better, ds_t, ds)
    return where(live, u, math.nan), done, f, s


def _distinct(starts: list, ops: _Ops) -> list:
    """The starts less those equal (in every plant) to an earlier one. The companion roots
    of a complex pair share their real part; Newton from an equal start ends at an equal
    candidate, and of equal candidates the first is chosen anyway."""
    if len(starts) < 2:
        return starts
    out: list = []
    for x in starts:
        for y in out:
            if not ops.any(x != y):
                break
        else:
            out.append(x)
    return out


def newton_raphson(coeffs, target, u0, *, tol: float = 1e-12, max_iter: int = 50):
    """Thesis eq. (2.8) alone: Newton-Raphson on sum_j lambda_j u^j = target from ``u0``.

    Guarded against a zero derivative (nudge, never a division by zero) and clipped to the
    Cauchy root bound. Returns ``(u, converged)`` with the broadcast shape of target / u0 /
    coeffs[..., 0]; where not converged, u is the last iterate. Prefer :func:`solve_input`,
    which also chooses among roots and handles bounds and the no-root cases.
    """
    c, u_start, _, _, shape = _prepare(coeffs, target, u0, -np.inf, np.inf)
    _check_tol(tol, max_iter)
    deg = _degree(c)
    bound = np.full(c.shape[0], np.inf)
    with np.errstate(all="ignore"):
        for d in np.unique(deg[deg > 0]).tolist():
            rows = np.flatnonzero(deg == d)
            bound[rows] = _root_bound([c[rows, j] for j in range(d + 1)], _ARRAY_OPS)
        u, conv, _, _ = _newton(_poly(_columns(c)), u_start, bound, tol, max_iter, _ARRAY_OPS)
    return u.reshape(shape), conv.reshape(shape)


# --------------------------------------------------------------------------- closed forms


def _quadratic(a, b, c, ops: _Ops) -> list:
    """Real roots of a u^2 + b u + c (a != 0), NaN where there are none.

    The stable form q = -(b + sign(b) sqrt(disc)) / 2, roots q/a and c/q, avoids the
    cancellation of the textbook formula. A double root computed with a slightly negative
    discriminant is caught by the critical-point candidates of the caller.
    """
    where = ops.where
    disc = b * b - 4.0 * a * c
    real = disc >= 0
    sgn = where(b < 0, -1.0, 1.0)
    q = -0.5 * (b + sgn * ops.sqrt(where(real, disc, 0.0)))
    return [
        where(real, q / a, math.nan),
        where(real, where(q != 0, ops.div(c, q), q / a), math.nan),
    ]


def _cubic(a, b, c, d, ops: _Ops) -> list:
    """Real roots of a u^3 + b u^2 + c u + d (a != 0): one, or three (NaN where not real).

    Depressed cubic t^3 + p t + q with u = t - B/3. One real root (disc > 0): Cardano in the
    form A = -sign(q) cbrt(|q|/2 + sqrt(disc)), t = A - p/(3A), which has no cancellation.
    Three real roots (disc <= 0): the trigonometric form. The caller polishes by Newton.
    """
    where, div, sqrt = ops.where, ops.div, ops.sqrt
    B, C, D = b / a, c / a, d / a
    p = C - B * B / 3.0
    q = 2.0 * ops.cube(B) / 27.0 - B * C / 3.0 + D
    half = q / 2.0
    third = p / 3.0
    disc = half * half + ops.cube(third)
    shift = -B / 3.0
    one = disc > 0
    sgn = where(q < 0, -1.0, 1.0)
    A = -sgn * ops.cbrt(abs(q) / 2.0 + sqrt(where(one, disc, 0.0)))
    t_one = A - div(p, 3.0 * A)
    if not ops.any(ops.not_(one)):
        return [t_one + shift]
    m = 2.0 * sqrt(ops.maximum(-third, 0.0))  # -(p / 3) == -p / 3 exactly
    arg = where(p < 0, div(3.0 * q, 2.0 * p) * sqrt(ops.maximum(div(-3.0, p), 0.0)), 0.0)
    theta = ops.arccos(ops.clip(arg, -1.0, 1.0)) / 3.0
    roots = []
    for k in range(3):
        t_three = m * ops.cos(theta - 2.0 * math.pi * k / 3.0)
        roots.append(where(one, t_one if k == 0 else math.nan, t_three) + shift)
    return roots


def _closed_form_roots(c, ops: _Ops) -> list:
    """Real roots of c_0 + .. + c_d u^d, d = 1, 2 or 3 (c_d != 0), NaN where not real."""
    d = len(c) - 1
    if d == 1:
        return [-c[0] / c[1]]  # thesis eq. (2.9)
    if d == 2:
        return _quadratic(c[2], c[1], c[0], ops)
    return _cubic(c[3], c[2], c[1], c[0], ops)


# --------------------------------------------------------------------------- solver kernel


def _solve_kernel(c, up, lo, hi, bound, formula: bool, tol: float, max_iter: int, ops: _Ops):
    """The input of one plant (floats) or of rows of plants of one degree (thesis eq. 2.7).

    c: c_0 .. c_d with the target moved into c_0 and c_d != 0 (d >= 1); up, lo, hi: previous
    input and bounds; bound: the root bound of c. formula: closed forms (d <= 3), else the
    companion-matrix roots and Newton from ``up`` (eq. 2.8). Returns (u, case).
    """
    where, isfinite, maximum = ops.where, ops.isfinite, ops.maximum
    d = len(c) - 1
    poly = _poly(c)

    def roots_of(q):
        return _distinct(_closed_form_roots(q, ops) if formula else ops.companion(q), ops)

    polish = min(max_iter, _POLISH_ITER)
    # Formula and eigenvalue roots are already close: a few Newton steps polish a real one, and
    # one that does not settle quickly is the real part of a complex pair. Each run gives the
    # candidate with p and sum_j |c_j| |u|^j there.
    roots = [_newton(poly, x, bound, tol, polish, ops) for x in roots_of(c)]
    if not formula:
        # thesis eq. (2.8): Newton from the previous input, the full max_iter, first in line
        roots.insert(0, _newton(poly, up, bound, tol, max_iter, ops))
    crit = []
    if d > 1:
        dc = [c[j + 1] * (j + 1) for j in range(d)]  # p'(u), for the critical points
        dpoly, dbound = _poly(dc), _root_bound(dc, ops)
        for x in roots_of(dc):
            crit.append(_newton(dpoly, x, dbound, tol, polish, ops)[0])
    for x in crit:
        if ops.any(isfinite(x)):
            ax = abs(x)
            roots.append((x, None, *_horner_abs(poly, x, ax)))

    # Roots: polished candidates, and critical points where p vanishes (double roots); the
    # one in bounds nearest the previous input (the first of equals).
    slack_rel = 4.0 * _EPS
    found = any_root = False
    best, pick = math.inf, math.nan
    for x, _, f, s in roots:
        finite = isfinite(x)
        if not ops.any(finite):
            continue
        is_root = finite & isfinite(f) & (abs(f) <= tol * s)
        slack = slack_rel * maximum(1.0, abs(x))
        inside = is_root & (x >= lo - slack) & (x <= hi + slack)
        dist = abs(x - up)
        closer = inside & (dist < best)
        best, pick = where(closer, dist, best), where(closer, x, pick)
        found, any_root = found | inside, any_root | is_root
    u = ops.clip(pick, lo, hi)

    if not ops.any(ops.not_(found)):
        exact = RootCase.CLOSED_FORM if formula else RootCase.NEWTON
        return u, where(found, exact, RootCase.NO_REAL_ROOT)
    # No root in bounds: least |p| over the finite bounds, the critical points in bounds and
    # the clipped previous input (this last keeps the set non-empty); of (near) equals, the
    # one nearest the previous input.
    fall = [*crit, lo, hi, ops.clip(up, lo, hi)]
    valid, resid = [], []
    least = math.inf
    for x in fall:
        ok = isfinite(x) & (x >= lo) & (x <= hi)
        g = abs(_horner(c, where(ok, x, 0.0)))
        g = where(ok & isfinite(g), g, math.inf)
        least = where(g < least, g, least)
        valid.append(ok)
        resid.append(g)
    near = least * (1.0 + 1e-12)
    best, u_fall = math.inf, math.nan
    for x, ok, g in zip(fall, valid, resid, strict=True):
        dist = where(ok & (g <= near), abs(x - up), math.inf)
        closer = dist < best
        best, u_fall = where(closer, dist, best), where(closer, x, u_fall)

    case = where(
        found,
        RootCase.CLOSED_FORM if formula else RootCase.NEWTON,
        where(any_root, RootCase.OUT_OF_BOUNDS, RootCase.NO_REAL_ROOT),
    )
    return where(found, u, u_fall), case


def _solve_rows(c, deg, up, lo, hi, closed: bool, tol: float, max_iter: int):
    """The kernel on rows: plants grouped by degree (and by formula or companion roots)."""
    u = np.clip(up, lo, hi)  # DEGENERATE (deg 0): the previous input clipped to the bounds
    case = np.full(u.shape, RootCase.DEGENERATE, dtype=np.int8)
    with np.errstate(all="ignore"):
        for d in np.unique(deg[deg > 0]).tolist():
            rows = np.flatnonzero(deg == d)
            cols = [c[rows, j] for j in range(d + 1)]
            bound = _root_bound(cols, _ARRAY_OPS)
            # The cubic formula cubes c_j / c_d: where that could overflow (a nearly vanishing
            # leading coefficient) the plant goes the Newton way instead, whatever the method.
            by_formula = bound < _FORMULA_LIMIT if closed else np.zeros(rows.size, dtype=bool)
            for formula in (True, False):
                sel = np.flatnonzero(by_formula == formula)
                if sel.size == 0:
                    continue
                part = rows[sel]
                u[part], case[part] = _solve_kernel(
                    [x[sel] for x in cols],
                    up[part],
                    lo[part],
                    hi[part],
                    bound[sel],
                    formula,
                    tol,
                    max_iter,
                    _ARRAY_OPS,
                )
    return u, case


# --------------------------------------------------------------------------- solver


def _check_tol(tol: float, max_iter: int) -> None:
    # a number strictly between 0 and 1 is finite (NaN fails both comparisons)
    if not (isinstance(tol, _NUMBER) and 0.0 < tol < 1.0):
        raise InvalidInputError(f"tol: {tol!r} given; a relative tolerance in (0, 1) expected")
    if isinstance(max_iter, bool) or not isinstance(max_iter, _INTEGER) or max_iter < 1:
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


def _plain_plant(coeffs, target, u_prev, u_min, u_max):
    """One plant given as plain finite numbers: (coefficients as a list, target, u_prev,
    u_min, u_max) as floats; else None, and the general path validates and reports."""
    if type(coeffs) is np.ndarray:
        if coeffs.ndim != 1 or coeffs.dtype != np.float64:
            return None
        cl = coeffs.tolist()
    elif type(coeffs) is list or type(coeffs) is tuple:
        if not all(isinstance(x, _NUMBER) for x in coeffs):
            return None
        try:
            cl = [float(x) for x in coeffs]
        except OverflowError:
            return None
    else:
        return None
    if len(cl) < 2:
        return None
    scalars = (target, u_prev, u_min, u_max)
    if not all(isinstance(x, _NUMBER) for x in scalars):
        return None
    try:
        t, up, lo, hi = (float(x) for x in scalars)
    except OverflowError:
        return None
    # sum() of finite floats is finite unless it overflows (then the general path is taken)
    if not math.isfinite(sum(cl) + t + up) or lo != lo or hi != hi:
        return None
    if lo == math.inf or hi == -math.inf or lo > hi:
        return None
    return cl, t, up, lo, hi


def _closed_form_error(m_eff: int) -> InvalidInputError:
    return InvalidInputError(
        f"method='closed_form': degree {m_eff} given; closed forms exist here for degree "
        "<= 3 only, use method='auto' or 'newton'"
    )


def _solve_plain(cl, target, up, lo, hi, method, tol, max_iter) -> RootSolution:
    """:func:`solve_input` for one plant of plain floats: the kernel on floats."""
    c = cl.copy()
    c[0] = cl[0] - target
    d = len(c) - 1
    while d > 0 and c[d] == 0:
        d -= 1
    if method == "closed_form" and d > 3:
        raise _closed_form_error(d)
    if d == 0:
        u, case = _clip(up, lo, hi), RootCase.DEGENERATE
    else:
        c = c[: d + 1]
        bound = _root_bound(c, _FLOAT_OPS)
        closed = method == "closed_form" or (method == "auto" and d <= 3)
        formula = closed and bound < _FORMULA_LIMIT
        u, case = _solve_kernel(c, up, lo, hi, bound, formula, tol, max_iter, _FLOAT_OPS)
    u = u + 0.0  # + 0.0 turns a -0.0 into 0.0
    return RootSolution(u=u, residual=_horner(cl, u) - target, case=int(case))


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

    One plant given as plain numbers (coeffs a 1-D float array, list or tuple; target,
    u_prev and the bounds Python or numpy floats) runs the same kernel on floats, with the
    same result as in a batch.
    """
    if method not in METHODS:
        raise InvalidInputError(f"method: {method!r} given; one of {METHODS} expected")
    _check_tol(tol, max_iter)
    plain = _plain_plant(coeffs, target, u_prev, u_min, u_max)
    if plain is not None:
        return _solve_plain(*plain, method, tol, max_iter)
    c, up, lo, hi, shape = _prepare(coeffs, target, u_prev, u_min, u_max)
    deg = _degree(c)
    m_eff = max(int(deg.max(initial=0)), 1)
    if method == "closed_form" and m_eff > 3:
        raise _closed_form_error(m_eff)
    closed = method == "closed_form" or (method == "auto" and m_eff <= 3)
    u, case = _solve_rows(c[:, : m_eff + 1], deg, up, lo, hi, closed, tol, max_iter)
    u = u.reshape(shape) + 0.0  # + 0.0 turns a -0.0 into 0.0
    residual = evaluate(np.asarray(coeffs, dtype=float), u) - np.asarray(target, dtype=float)
    return RootSolution(u=u, residual=np.broadcast_to(residual, shape), case=case.reshape(shape))
