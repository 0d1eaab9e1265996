"""Relative degree and input-state linearisability (thesis Theorem 4.1 and the lemma after it).

Continuous time, x' = f(x) + g(x) u, y = h(x) (one input):

- Theorem 4.1 (Slotine and Li 1991, Theorem 6.2): the plant is input-state linearisable on a
  region iff (i) g, ad_f g, ..., ad_f^(n-1) g are linearly independent there, and (ii)
  {g, ad_f g, ..., ad_f^(n-2) g} is involutive there. **The thesis prints (i) only**; without
  (ii) the statement is false (the cart-pendulum of ch. 6 satisfies (i) near upright and fails
  (ii)). Both are checked here (:func:`input_state_linearisability`), with
  ad_f g = [f, g] = (dg/dx) f - (df/dx) g. On a linear plant ad_f^k b = (-A)^k b, so (i) is
  controllability and (ii) holds trivially, as the thesis remarks.
- Relative degree of y (:func:`relative_degree`): the least r with L_g L_f^(r-1) h != 0. The
  lemma: the plant has a U-state-space (controllable canonical) form iff some output z1(x) has
  relative degree n.

Discrete time, x(k+1) = F(x(k), u(k)), y = h(x) (the project's plants):

- :func:`discrete_relative_degree`: the least r such that y(k+r) depends on u(k) (with the
  later inputs held); relative degree one for every inverted row is what eq. (4.21) needs.
- :func:`reachability_rank`: the rank of d x(k+n) / d (u(k), ..., u(k+n-1)), the discrete
  counterpart of condition (i): for x+ = G x + H u it is the rank of [G^(n-1) H, ..., H].

Derivatives are central differences of the user's functions (:mod:`uautopilot.methods.jacobian`),
nested for the Lie derivatives and brackets: depth k costs (2n)^k evaluations and loses
digits, so the continuous checks are for small n (the ch. 6 pendulum: n = 4). The step of
each level is :data:`LIE_STEP` relative; singular values below ``rtol`` of the largest count
as zero.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.methods.jacobian import jacobian
from uautopilot.validate import finite_array

__all__ = [
    "LIE_STEP",
    "LinearisabilityReport",
    "ad_fields",
    "discrete_relative_degree",
    "input_state_linearisability",
    "lie_bracket",
    "reachability_rank",
    "relative_degree",
]

#: Relative step of each level of nested central differences (error ~ eps / h^depth + h^2).
LIE_STEP = 1e-3

VectorField = Callable[[np.ndarray], np.ndarray]


def _vec(fun: VectorField) -> VectorField:
    return lambda x: np.atleast_1d(np.asarray(fun(x), dtype=float))


def lie_bracket(f: VectorField, g: VectorField, *, step: float = LIE_STEP) -> VectorField:
    """[f, g](x) = (dg/dx) f - (df/dx) g, as a function of x (central differences)."""
    f, g = _vec(f), _vec(g)

    def bracket(x: np.ndarray) -> np.ndarray:
        return jacobian(g, x, step=step) @ f(x) - jacobian(f, x, step=step) @ g(x)

    return bracket


def ad_fields(f: VectorField, g: VectorField, k: int, *, step: float = LIE_STEP) -> list:
    """[g, ad_f g, ..., ad_f^k g] as functions of x."""
    fields = [_vec(g)]
    for _ in range(k):
        fields.append(lie_bracket(f, fields[-1], step=step))
    return fields


def _point(x, n: int | None = None) -> np.ndarray:
    arr = np.array(finite_array(x, "x"), dtype=float).reshape(-1)
    if n is not None and arr.size != n:
        raise InvalidInputError(f"x: {arr.size} states given, {n} expected")
    return arr


def _rank(matrix: np.ndarray, rtol: float) -> tuple[int, float]:
    sv = np.linalg.svd(matrix, compute_uv=False)
    if sv.size == 0 or sv[0] == 0.0:
        return 0, 0.0
    return int(np.sum(sv > rtol * sv[0])), float(sv[-1] / sv[0])


@dataclass(frozen=True, eq=False)
class LinearisabilityReport:
    """Theorem 4.1 at each point of a region (continuous time, one input).

    points (N, n). rank (N,): rank of [g, ad_f g, ..., ad_f^(n-1) g]; conditioning (N,): its
    smallest over largest singular value. involutivity_residual (N,): the largest part of a
    bracket [ad_f^i g, ad_f^j g] (i < j <= n - 2) outside span{g, ..., ad_f^(n-2) g},
    relative to the bracket's size, or to 1e-6 of the fields' size if the bracket is smaller
    (0 when n <= 2). rtol: relative singular-value tolerance of the rank; involutive_tol: the
    largest residual counted as involutive (nested differences leave ~1e-6 on exact brackets).
    """

    points: np.ndarray
    rank: np.ndarray
    conditioning: np.ndarray
    involutivity_residual: np.ndarray
    rtol: float
    involutive_tol: float

    @property
    def n(self) -> int:
        return self.points.shape[1]

    @property
    def independent(self) -> bool:
        """Condition (i) (the only one the thesis prints) at every point."""
        return bool(np.all(self.rank == self.n))

    @property
    def involutive(self) -> bool:
        """Condition (ii) at every point."""
        return bool(np.all(self.involutivity_residual <= self.involutive_tol))

    @property
    def linearisable(self) -> bool:
        """Input-state linearisable on the region (i and ii everywhere)."""
        return self.independent and self.involutive

    def describe(self) -> str:
        return (
            f"{len(self.points)} points: rank of {{g, ..., ad_f^{self.n - 1} g}} "
            f"{int(self.rank.min())}..{int(self.rank.max())} of {self.n} (worst conditioning "
            f"{float(self.conditioning.min()):.3g}); involutivity residual up to "
            f"{float(self.involutivity_residual.max()):.3g} (tol {self.involutive_tol:g}): "
            f"{'input-state linearisable' if self.linearisable else 'not input-state linearisable'}"
        )


def input_state_linearisability(
    f: VectorField,
    g: VectorField,
    points: Sequence,
    *,
    rtol: float = 1e-6,
    involutive_tol: float = 1e-4,
    step: float = LIE_STEP,
) -> LinearisabilityReport:
    """Check Theorem 4.1 (both conditions) at every point of ``points`` (N, n)."""
    pts = np.array([_point(p) for p in points])
    if pts.ndim != 2 or pts.shape[0] == 0:
        raise InvalidInputError("points: give at least one state (N, n)")
    n = pts.shape[1]
    if np.atleast_1d(np.asarray(g(pts[0]), dtype=float)).shape != (n,):
        raise InvalidInputError(f"g(x): a vector of {n} expected (one input, Theorem 4.1)")
    fields = ad_fields(f, g, n - 1, step=step)
    ranks, conds, residuals = [], [], []
    for x in pts:
        columns = np.column_stack([field(x) for field in fields])
        rank, cond = _rank(columns, rtol)
        ranks.append(rank)
        conds.append(cond)
        residuals.append(_involutivity(fields[: n - 1], columns[:, : n - 1], x, step))
    return LinearisabilityReport(
        pts, np.array(ranks), np.array(conds), np.array(residuals), rtol, involutive_tol
    )


def _involutivity(fields: list, span: np.ndarray, x: np.ndarray, step: float) -> float:
    """Largest relative part of [d_i, d_j] outside span(d_0..d_{n-2}) at x."""
    if span.shape[1] < 2:
        return 0.0
    q, _ = np.linalg.qr(span)
    # a bracket that is rounding noise (constant fields: a linear plant) is in every span:
    # measure against a floor of 1e-6 of the fields' own size
    floor = 1e-6 * float(np.max(np.linalg.norm(span, axis=0)))
    worst = 0.0
    for i in range(len(fields)):
        for j in range(i + 1, len(fields)):
            b = lie_bracket(fields[i], fields[j], step=step)(x)
            size = max(float(np.linalg.norm(b)), floor, 1e-300)
            worst = max(worst, float(np.linalg.norm(b - q @ (q.T @ b))) / size)
    return worst


def relative_degree(
    f: VectorField,
    g: VectorField,
    h: Callable[[np.ndarray], float],
    x,
    *,
    atol: float = 1e-6,
    step: float = LIE_STEP,
) -> int | None:
    """Relative degree of y = h(x) at x (continuous time): the least r <= n with
    |L_g L_f^(r-1) h(x)| > atol, or None when there is none (the input never reaches y)."""
    x0 = _point(x)
    n = x0.size
    f, g = _vec(f), _vec(g)
    phi: Callable[[np.ndarray], float] = lambda z: float(np.asarray(h(z), dtype=float))  # noqa: E731
    for r in range(1, n + 1):
        grad = jacobian(phi, x0, step=step)[0]
        if abs(float(grad @ g(x0))) > atol:
            return r
        phi = _lie_derivative(phi, f, step)
    return None


def _lie_derivative(phi, f: VectorField, step: float):
    return lambda z: float(jacobian(phi, z, step=step)[0] @ f(z))


def discrete_relative_degree(
    step_fn: Callable[[np.ndarray, np.ndarray], object],
    h: Callable[[np.ndarray], object],
    x,
    u,
    *,
    atol: float = 1e-9,
    fd_step: float = 1e-6,
) -> int | None:
    """Least r <= n such that y(k+r) = h(x(k+r)) depends on u(k), the later inputs held at
    ``u``; None if no output up to y(k+n) does. d y / d u(k) by central differences."""
    x0 = _point(x)
    u0 = np.array(finite_array(u, "u"), dtype=float).reshape(-1)
    n = x0.size

    def output_after(r: int, v: np.ndarray) -> np.ndarray:
        z = np.asarray(step_fn(x0, v), dtype=float)
        for _ in range(r - 1):
            z = np.asarray(step_fn(z, u0), dtype=float)
        return np.atleast_1d(np.asarray(h(z), dtype=float))

    for r in range(1, n + 1):
        sens = jacobian(lambda v, r=r: output_after(r, v), u0, step=fd_step)
        if float(np.max(np.abs(sens))) > atol:
            return r
    return None


def reachability_rank(
    step_fn: Callable[[np.ndarray, np.ndarray], object],
    x,
    u,
    *,
    rtol: float = 1e-8,
    fd_step: float = 1e-6,
) -> tuple[int, float]:
    """(rank, smallest / largest singular value) of d x(k+n) / d (u(k), ..., u(k+n-1)) from x
    with the inputs at ``u``: rank n means every direction of the state can be reached in n
    steps near this point (the discrete counterpart of Theorem 4.1's condition (i))."""
    x0 = _point(x)
    u0 = np.array(finite_array(u, "u"), dtype=float).reshape(-1)
    n, p = x0.size, u0.size

    def final(seq: np.ndarray) -> np.ndarray:
        z = x0
        for k in range(n):
            z = np.asarray(step_fn(z, seq[k * p : (k + 1) * p]), dtype=float)
        return z

    return _rank(jacobian(final, np.tile(u0, n), step=fd_step), rtol)
