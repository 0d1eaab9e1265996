"""U-state-space control: make chosen state rows follow a desired closed loop by inversion.

The method of thesis ch. 4, in three steps per sample k:

1. The plant's state equation is written, row by row, as a polynomial in the current input
   (the U-state-space model, thesis eqs. (4.8), (4.15))::

       x_i(k+1) = sum_j lambda_ij(x(k)) u(k)^j,

   with coefficients that depend on the measured state. Most vehicle models are affine in u,
   and for a chosen set of rows (MIMO, m rows, p inputs)::

       x(k+1)[rows] = lambda0(x) + lambda1(x) u,      lambda0: (m,), lambda1: (m, p).

2. A linear design (:mod:`uautopilot.methods.design`) says what the state should be next: the
   desired next state x_d(k+1) = A_d x(k) + B_d w(k) (thesis eq. (4.14)).

3. The input is the root of the row equations that makes the plant do exactly that
   (thesis eq. (4.20)): u = (x_d - lambda0) / lambda1 for one affine row (eq. (4.21)), a
   linear solve of the lambda1 matrix for a square MIMO block, least squares when the block is
   not square, and the root solver of :mod:`uautopilot.methods.umodel` for a polynomial SISO row.

If lambda1 vanishes (thesis ch. 4 case II at x1 = +/- pi/4) or is singular the input has no
effect on the chosen rows and :class:`~uautopilot.errors.InversionError` is raised with a
reason ("lambda1_zero" / "lambda1_singular") and the state named: never a division by zero.

On a linear plant x(k+1) = G x + H u with A_d = G - H K, inverting any rows whose H block has
full column rank gives exactly u = -K x: the method reduces to state feedback there.

The desired-state forms
-----------------------
``form="thesis"``: x_d = A_d x + B_d w, with the setpoint being w (thesis eq. (4.14)). With
state-feedback designs B_d = H, so this is u = -K x + w; w is not a reference pre-gain, and a
set point fed as w = r leaves an offset (docs/thesis.md §6.3: the pendulum cart ends at -0.213
instead of 0.2). Use :func:`uautopilot.methods.design.reference_gain` if you want this form with a
set
point.

``form="tracking"`` (the default, sound for set-point regulation): x_d = x_ref + A_d (x - x_ref),
with the setpoint being the full reference state x_ref. The error x - x_ref then decays with
the designed dynamics A_d. x_ref must be a state the plant can rest at (an equilibrium for some
input); the inversion finds the holding input by itself.

Internal dynamics
-----------------
The rows that are not inverted follow the plant. :class:`UStateSpaceController` checks them
when it is built (thesis section 4.4, :mod:`uautopilot.methods.internal_dynamics`): the zero
dynamics of the inverted rows and the loop the inversion makes on a linear model of the whole
state (the design's own G, H by default, or ``operating_points``); an unstable loop raises
DesignError unless ``allow_unstable_internal_dynamics=True`` (docs/thesis.md §4.4).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from uautopilot.errors import DesignError, InvalidInputError, InversionError
from uautopilot.methods.design import LinearDesign
from uautopilot.methods.internal_dynamics import (
    DesignCheck,
    OperatingPoint,
    check_operating_points,
    require_stable,
    unchecked,
)
from uautopilot.validate import finite_array

__all__ = [
    "COND_MAX",
    "LAMBDA1_TOL",
    "DesiredForm",
    "Inversion",
    "StepInfo",
    "UStateSpaceController",
    "UStateSpaceModel",
    "desired_next_state",
    "invert",
]

#: Largest 2-norm condition number of lambda1 accepted by :func:`invert`. Above it the
#: inputs cannot move some combination of the chosen rows independently ("lambda1_singular").
COND_MAX = 1e12

#: |lambda1| (scalar) or ||lambda1||_2 (matrix) at or below this is treated as zero
#: ("lambda1_zero"). Absolute: choose your state and input units so that lambda1 is O(1e-6)
#: or larger where the plant is controllable, or pass ``lambda1_tol``.
LAMBDA1_TOL = 1e-12

DesiredForm = Literal["tracking", "thesis"]

_SETPOINT_NAMES = {
    "tracking": "setpoint (reference state x_ref, form='tracking')",
    "thesis": "setpoint (reference input w, form='thesis')",
}


def _frozen(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Inversion:
    """The result of solving the U-state-space row equations for the input (eq. (4.20)).

    u : (p,) the input returned (inside the bounds if bounds were given).
    u_unbounded : (p,) the solution before clipping to the bounds.
    residual : (m,) x_d[rows] - (lambda0 + lambda1 u) with the returned u; zero (to rounding)
        for an exact solve, nonzero for an inconsistent least-squares block or a saturated u.
    method : "scalar" (eq. (4.21)), "solve" (square lambda1), "lstsq" (non-square lambda1,
        minimum-norm least squares) or "polynomial" (a polynomial SISO row).
    condition : 2-norm condition number of lambda1 (1.0 for a scalar).
    saturated : (p,) True where the input was clipped to a bound.
    """

    u: np.ndarray
    u_unbounded: np.ndarray
    residual: np.ndarray
    method: str
    condition: float
    saturated: np.ndarray

    @property
    def residual_norm(self) -> float:
        return float(np.linalg.norm(self.residual))

    @property
    def any_saturated(self) -> bool:
        return bool(np.any(self.saturated))


def _readonly(arr: np.ndarray) -> np.ndarray:
    """Freeze an array this module has just made (nobody else holds it): no copy needed."""
    arr.setflags(write=False)
    return arr


_UNBOUNDED: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _unbounded(p: int) -> tuple[np.ndarray, np.ndarray]:
    """(-inf, +inf) bounds of p inputs, read-only and shared (no bounds given)."""
    if p not in _UNBOUNDED:
        _UNBOUNDED[p] = (_readonly(np.full(p, -np.inf)), _readonly(np.full(p, np.inf)))
    return _UNBOUNDED[p]


def _bounds(u_min, u_max, p: int) -> tuple[np.ndarray, np.ndarray]:
    if u_min is None and u_max is None:
        return _unbounded(p)
    lo = np.full(p, -np.inf) if u_min is None else _bound(u_min, "u_min", p)
    hi = np.full(p, np.inf) if u_max is None else _bound(u_max, "u_max", p)
    if (lo > hi).any():
        raise InvalidInputError(f"bounds: u_min {lo} exceeds u_max {hi}; swap or widen them")
    return np.array(lo, dtype=float), np.array(hi, dtype=float)


def _bound(value, name: str, p: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: cannot be read as numbers ({exc})") from exc
    if np.any(np.isnan(arr)):
        raise InvalidInputError(f"{name}: holds NaN; use -inf/inf (or None) for no bound")
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (p,)):
        raise InvalidInputError(f"{name}: shape {arr.shape} given, a scalar or ({p},) expected")
    return np.broadcast_to(arr, (p,)).copy()


def _labels(labels, m: int) -> tuple[str, ...]:
    if labels is None:
        return tuple(f"row {i}" for i in range(m))
    out = tuple(str(s) for s in labels)
    if len(out) != m:
        raise InvalidInputError(f"labels: {len(out)} given for {m} rows")
    return out


def invert(
    x_d_rows,
    lambda0,
    lambda1,
    *,
    u_min=None,
    u_max=None,
    labels: tuple[str, ...] | None = None,
    cond_max: float = COND_MAX,
    lambda1_tol: float = LAMBDA1_TOL,
) -> Inversion:
    """Solve x_d_rows = lambda0 + lambda1 u for u (thesis eqs. (4.20), (4.21)).

    Parameters
    ----------
    x_d_rows : (m,) desired next values of the chosen state rows.
    lambda0 : (m,) the part of those rows that does not depend on u.
    lambda1 : (m, p) the input matrix of those rows (a scalar or 1-D array is accepted when
        m = 1 or p = 1).
    u_min, u_max : optional input bounds, scalars or (p,); u is clipped componentwise and the
        clipped inputs are flagged in ``saturated``. (Componentwise clipping of a MIMO solve
        changes the direction of the achieved x; vehicles with actuator allocation should
        pass no bounds here and allocate themselves.)
    labels : names of the m rows for error messages, e.g. ("x2",).
    cond_max : largest accepted condition number of lambda1 (default :data:`COND_MAX`).
    lambda1_tol : |lambda1| at or below which it counts as zero (default :data:`LAMBDA1_TOL`).

    Returns
    -------
    Inversion. m = p = 1: ``method="scalar"``, u = (x_d - lambda0) / lambda1 (eq. (4.21)).
    m = p > 1: ``"solve"`` (exact). m != p: ``"lstsq"``, the minimum-norm least-squares
    solution; its residual is nonzero when the rows cannot all be met (m > p).

    Raises
    ------
    InvalidInputError : wrong shapes or NaN/Inf in the arguments.
    InversionError : reason "lambda1_zero" when lambda1 is (numerically) zero, so the input
        does not act on the rows at this state; reason "lambda1_singular" when lambda1 has a
        condition number above ``cond_max``. The message names the rows.
    """
    x_d = finite_array(x_d_rows, "x_d_rows")
    l0 = finite_array(lambda0, "lambda0")
    if x_d.ndim == 0:  # as np.atleast_1d
        x_d = x_d.reshape(1)
    if l0.ndim == 0:
        l0 = l0.reshape(1)
    if x_d.ndim != 1:
        raise InvalidInputError(f"x_d_rows: shape {x_d.shape} given, (m,) expected")
    m = x_d.size
    if l0.shape != (m,):
        raise InvalidInputError(f"lambda0: shape {l0.shape} given, ({m},) expected")
    l1 = finite_array(lambda1, "lambda1")
    if l1.ndim < 2 and m == 1:
        l1 = l1.reshape(1, -1)  # one row, p inputs
    elif l1.ndim == 1 and l1.size == m:
        l1 = l1.reshape(m, 1)  # m rows, one input
    if l1.ndim != 2 or l1.shape[0] != m:
        raise InvalidInputError(f"lambda1: shape {l1.shape} given, ({m}, p) expected")
    names = None if labels is None else _labels(labels, m)
    lo, hi = _bounds(u_min, u_max, l1.shape[1])
    u, u_unbounded, residual, saturated, method, condition = _invert(
        x_d, l0, l1, lo, hi, names, cond_max, lambda1_tol
    )
    return Inversion(
        u=_readonly(u),
        u_unbounded=_readonly(u_unbounded),
        residual=_readonly(residual),
        method=method,
        condition=condition,
        saturated=_readonly(saturated),
    )


def _invert(x_d, l0, l1, lo, hi, names, cond_max: float, lambda1_tol: float):
    """:func:`invert` on checked arguments: x_d, l0 (m,), l1 (m, p), bounds (p,), names of
    the rows (None: "row 0", ...; only error messages use them). Returns new arrays u,
    u_unbounded, residual, saturated and the method and condition."""
    m, p = l1.shape
    if m == 1 and p == 1:
        # Python floats: the same IEEE operations as on the 1-element arrays, without them
        gain = float(l1[0, 0])
        if abs(gain) <= lambda1_tol:
            names = _labels(names, m)
            raise InversionError(
                f"lambda1 of state {names[0]} is {gain:.3g} (|lambda1| <= {lambda1_tol:g}): the "
                "input has no effect on this row at the current state, so eq. (4.21) "
                "u = (x_d - lambda0) / lambda1 cannot be solved. Hold or saturate the input, "
                "steer away from this state, or invert another row.",
                reason="lambda1_zero",
            )
        target = float(x_d[0]) - float(l0[0])
        u = target / gain if gain != 0.0 else math.inf  # (a zero gain: lambda1_tol < 0)
        if not math.isfinite(u):
            raise _not_finite(_labels(names, m))
        lo0, hi0 = float(lo[0]), float(hi[0])
        u_c = lo0 if u < lo0 else (hi0 if u > hi0 else u)  # np.clip: u kept at a bound
        # x_d - (lambda0 + lambda1 u) with l1 @ u of numpy, which sums from +0.0
        residual = target - (gain * u_c + 0.0)
        return (
            np.array([u_c]),
            np.array([u]),
            np.array([residual]),
            np.array([u_c != u]),
            "scalar",
            1.0,
        )
    target = x_d - l0
    sv = np.linalg.svd(l1, compute_uv=False)
    if sv[0] <= lambda1_tol:
        rows_txt = ", ".join(_labels(names, m))  # (names: only for the messages)
        raise InversionError(
            f"lambda1 of states ({rows_txt}) is zero (||lambda1|| = {sv[0]:.3g}): no input "
            "acts on these rows at the current state; the U-state-space equation cannot be "
            "solved. Hold the input or invert other rows.",
            reason="lambda1_zero",
        )
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf
    if not condition <= cond_max:
        names = _labels(names, m)
        rows_txt = ", ".join(names)
        raise InversionError(
            f"lambda1 of states ({rows_txt}) is singular (condition number "
            f"{condition:.3g} > {cond_max:g}): {_lost_direction(l1, names)}. The inputs "
            "cannot move the rows independently at this state; invert fewer rows or steer "
            "away from this state.",
            reason="lambda1_singular",
        )
    if m == p:
        u = np.linalg.solve(l1, target)
        method = "solve"
    else:
        u = np.linalg.lstsq(l1, target, rcond=None)[0]
        method = "lstsq"
    if not np.isfinite(u).all():
        raise _not_finite(_labels(names, m))
    unbounded = _UNBOUNDED.get(p)
    if unbounded is not None and lo is unbounded[0] and hi is unbounded[1]:
        u_clipped, saturated = u.copy(), np.zeros(p, dtype=bool)  # = the clip to +/-inf
    else:
        u_clipped = u.clip(lo, hi)
        saturated = u_clipped != u
    return u_clipped, u, target - l1 @ u_clipped, saturated, method, condition


def _not_finite(names: tuple[str, ...]) -> InversionError:
    return InversionError(
        f"the input solving rows ({', '.join(names)}) is not finite; lambda1 is too small "
        "for this desired state",
        reason="lambda1_zero",
    )


def _lost_direction(l1: np.ndarray, names: tuple[str, ...]) -> str:
    """Describe the row combination the inputs cannot reach (left null direction)."""
    left, _, _ = np.linalg.svd(l1)
    direction = left[:, -1] if l1.shape[0] >= l1.shape[1] else left[:, l1.shape[0] - 1]
    parts = [f"{c:+.3g} {n}" for c, n in zip(direction, names, strict=True) if abs(c) > 0.05]
    return "the inputs cannot move " + " ".join(parts)


@dataclass(frozen=True, eq=False)
class UStateSpaceModel:
    """Which state rows are inverted and their U-model coefficients (thesis eqs. (4.8), (4.15)).

    Affine rows (the usual case; set ``lambda0`` and ``lambda1``)::

        x(k+1)[rows] = lambda0(x) + lambda1(x) u,   lambda0(x): (m,), lambda1(x): (m, p)

    Polynomial SISO row (set ``coeffs``; one row, one input)::

        x(k+1)[row] = sum_j c_j(x) u^j,   coeffs(x) -> (c_0, ..., c_M), ascending powers,

    solved by :func:`uautopilot.methods.umodel.solve_input` (the real root nearest the previous
    input).

    Parameters
    ----------
    n_states, n_inputs : n and p.
    rows : indices (0-based) of the inverted rows, e.g. (1,) for the thesis's "x2".
    lambda0, lambda1 : callables of the state (n,) for affine rows.
    coeffs : callable of the state for a polynomial row (exclusive with lambda0/lambda1).
    state_names : names for messages, default ("x1", ..., "xn") as the thesis numbers them.
    """

    n_states: int
    n_inputs: int
    rows: tuple[int, ...]
    lambda0: Callable[[np.ndarray], object] | None = None
    lambda1: Callable[[np.ndarray], object] | None = None
    coeffs: Callable[[np.ndarray], object] | None = None
    state_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        n, p = int(self.n_states), int(self.n_inputs)
        if n < 1 or p < 1:
            raise InvalidInputError(f"n_states = {n}, n_inputs = {p}: both must be >= 1")
        rows = tuple(int(r) for r in self.rows)
        if not rows or len(set(rows)) != len(rows) or any(r < 0 or r >= n for r in rows):
            raise InvalidInputError(
                f"rows: {self.rows!r} given; need distinct indices in 0..{n - 1} (0-based)"
            )
        affine = self.lambda0 is not None or self.lambda1 is not None
        if affine and self.coeffs is not None:
            raise InvalidInputError("give either lambda0 and lambda1 (affine) or coeffs, not both")
        if affine and (self.lambda0 is None or self.lambda1 is None):
            raise InvalidInputError("affine rows need both lambda0 and lambda1")
        if not affine and self.coeffs is None:
            raise InvalidInputError("give lambda0 and lambda1 (affine rows) or coeffs")
        if self.coeffs is not None and (len(rows) != 1 or p != 1):
            raise InvalidInputError("a polynomial row (coeffs) must be one row with one input")
        names = self.state_names
        if names is None:
            names = tuple(f"x{i + 1}" for i in range(n))
        names = tuple(str(s) for s in names)
        if len(names) != n:
            raise InvalidInputError(f"state_names: {len(names)} given, {n} expected")
        object.__setattr__(self, "n_states", n)
        object.__setattr__(self, "n_inputs", p)
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "state_names", names)

    @property
    def is_polynomial(self) -> bool:
        return self.coeffs is not None

    @functools.cached_property
    def row_labels(self) -> tuple[str, ...]:
        """Names of the inverted rows, e.g. ("x2",)."""
        assert self.state_names is not None
        return tuple(self.state_names[r] for r in self.rows)

    @functools.cached_property
    def _value_names(self) -> tuple[str, str, str]:
        """Names of lambda0(x), lambda1(x), coeffs(x) in error messages (built once)."""
        where = ", ".join(self.row_labels)
        return (
            f"lambda0(x) of rows ({where})",
            f"lambda1(x) of rows ({where})",
            f"coeffs(x) of row {self.row_labels[0]}",
        )

    def affine(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate lambda0 (m,) and lambda1 (m, p) at ``state``, checked for shape and NaN."""
        if self.lambda0 is None or self.lambda1 is None:
            raise InvalidInputError("this model has a polynomial row; use coefficients()")
        m, p = len(self.rows), self.n_inputs
        name0, name1, _ = self._value_names
        l0 = finite_array(self.lambda0(state), name0)
        if l0.ndim == 0:  # as np.atleast_1d
            l0 = l0.reshape(1)
        l1 = finite_array(self.lambda1(state), name1)
        if l0.shape != (m,):
            raise InvalidInputError(f"lambda0(x): shape {l0.shape} returned, ({m},) expected")
        if l1.shape != (m, p):
            if l1.size == m * p and (m == 1 or p == 1) and l1.ndim < 2:
                l1 = l1.reshape(m, p)
            else:
                raise InvalidInputError(
                    f"lambda1(x): shape {l1.shape} returned, ({m}, {p}) expected"
                )
        return l0, l1

    def coefficients(self, state: np.ndarray) -> np.ndarray:
        """Evaluate the polynomial row's coefficients (c_0, ..., c_M) at ``state``."""
        if self.coeffs is None:
            raise InvalidInputError("this model has affine rows; use affine()")
        c = finite_array(self.coeffs(state), self._value_names[2])
        if c.ndim != 1 or c.size < 2:
            raise InvalidInputError(f"coeffs(x): shape {c.shape} returned, (M+1,), M >= 1 expected")
        return c


def desired_next_state(
    design: LinearDesign, state: np.ndarray, setpoint: np.ndarray, form: DesiredForm
) -> np.ndarray:
    """x_d(k+1) from the desired closed loop.

    ``form="thesis"``: A_d x + B_d w with setpoint = w (thesis eq. (4.14)).
    ``form="tracking"``: x_ref + A_d (x - x_ref) with setpoint = x_ref (n,).
    Arguments are assumed validated (see :meth:`UStateSpaceController.step`).
    """
    if form == "thesis":
        return design.A_d @ state + design.B_d @ setpoint
    if form == "tracking":
        return setpoint + design.A_d @ (state - setpoint)
    raise InvalidInputError(f"form: {form!r} given, 'tracking' or 'thesis' expected")


@dataclass(frozen=True, eq=False)
class StepInfo:
    """What one controller step computed, for logs and dashboards.

    x_d : (n,) desired next state; lambda0 (m,), lambda1 (m, p): the row coefficients at x
    (for a polynomial row, c_0 and c_1); u : (p,) the command; residual : (m,) x_d[rows] minus
    the rows the command achieves on the model; saturated : (p,) clipped inputs; method and
    condition as in :class:`Inversion`; coefficients : the full polynomial (or None);
    root_case : the root solver's case tag for a polynomial row (or None).
    """

    x_d: np.ndarray
    rows: tuple[int, ...]
    lambda0: np.ndarray
    lambda1: np.ndarray
    u: np.ndarray
    residual: np.ndarray
    saturated: np.ndarray
    method: str
    condition: float
    coefficients: np.ndarray | None = None
    root_case: str | None = None

    @property
    def residual_norm(self) -> float:
        return float(np.linalg.norm(self.residual))


class UStateSpaceController:
    """U-state-space controller: desired next state from a linear design, input by inversion.

    ``step(state, setpoint, dt) -> command`` (the project's :class:`Controller` signature):

    1. x_d = desired next state (``form`` "tracking" or "thesis", see the module docstring),
    2. u = inversion of the model's rows for x_d[rows] (eqs. (4.20), (4.21)),
    3. the step's numbers are kept in :attr:`last` (a :class:`StepInfo`).

    Parameters
    ----------
    model : which rows to invert and their lambda callables.
    design : the desired closed loop; its ``dt`` is the only period ``step`` accepts.
    form : "tracking" (default; setpoint = reference state x_ref, shape (n,)) or "thesis"
        (setpoint = w, shape (B_d columns,)).
    u_min, u_max : optional input bounds (scalar or (p,)), clip and report saturation.
    u_initial : previous input assumed at the first step (polynomial rows pick the root nearest
        the previous input); default zeros.
    cond_max, lambda1_tol : inversion thresholds, see :func:`invert`.
    require_exact : polynomial rows only. When no real root lies within the bounds (or none
        exists) the root solver returns the input of least residual (flagged ``saturated`` for
        out-of-bounds, residual reported); with ``require_exact=True`` it raises
        InversionError instead. lambda_1..lambda_M all zero always raises ("lambda1_zero").
    operating_points : discrete models (G, H) of the whole state where the internal dynamics
        are checked (thesis section 4.4, :mod:`uautopilot.methods.internal_dynamics`); default
        the model the design was made on (``design.G``, ``design.H``), if it has one.
    allow_unstable_internal_dynamics : accept a design whose loop on one of those models is
        unstable (the inverted rows track while the other states diverge). Without it the
        constructor raises DesignError (reason "unstable_internal_dynamics") naming the modes.

    The check's result is :attr:`internal_dynamics` (a :class:`DesignCheck`; its
    ``summary()`` prints the zero dynamics and the loop per operating point).
    """

    def __init__(
        self,
        model: UStateSpaceModel,
        design: LinearDesign,
        *,
        form: DesiredForm = "tracking",
        u_min=None,
        u_max=None,
        u_initial=None,
        cond_max: float = COND_MAX,
        lambda1_tol: float = LAMBDA1_TOL,
        require_exact: bool = False,
        operating_points: tuple[OperatingPoint, ...] | list[OperatingPoint] | None = None,
        allow_unstable_internal_dynamics: bool = False,
    ):
        if model.n_states != design.n_states:
            raise InvalidInputError(
                f"model has {model.n_states} states but design.A_d is "
                f"{design.n_states}x{design.n_states}"
            )
        if form not in ("tracking", "thesis"):
            raise InvalidInputError(f"form: {form!r} given, 'tracking' or 'thesis' expected")
        self.model = model
        self.design = design
        self.form: DesiredForm = form
        self._lo, self._hi = _bounds(u_min, u_max, model.n_inputs)
        p = model.n_inputs
        self._u_initial = (
            np.zeros(p) if u_initial is None else finite_array(u_initial, "u_initial", (p,))
        )
        self.cond_max = float(cond_max)
        self.lambda1_tol = float(lambda1_tol)
        self.require_exact = bool(require_exact)
        self._rows = list(model.rows)
        self._last: StepInfo | None = None
        self._last_parts: tuple | None = None
        self._u_prev = self._u_initial.copy()
        self.internal_dynamics: DesignCheck = require_stable(
            _check_internal_dynamics(model, design, operating_points),
            what=f"UStateSpaceController inverting rows ({', '.join(model.row_labels)})",
            allow_unstable=bool(allow_unstable_internal_dynamics),
        )

    @property
    def dt(self) -> float:
        """The sample time (s) of the design; the only dt ``step`` accepts."""
        return self.design.dt

    @property
    def last(self) -> StepInfo | None:
        """What the latest step computed (None before the first step and after reset()).

        Built on first access from the step's numbers (a loop that never looks at it does not
        pay for it); lambda0 and lambda1 are copied then, as the model returned them.
        """
        if self._last is None and self._last_parts is not None:
            x_d, l0, l1, u, residual, saturated, method, condition, coeffs, case = self._last_parts
            self._last = StepInfo(
                x_d=_readonly(x_d),
                rows=self.model.rows,
                lambda0=_frozen(l0),
                lambda1=_frozen(l1),
                u=_readonly(u),
                residual=_readonly(residual),
                saturated=_readonly(saturated),
                method=method,
                condition=condition,
                coefficients=None if coeffs is None else _frozen(coeffs),
                root_case=case,
            )
        return self._last

    def reset(self) -> None:
        """Forget the previous input and the last step info."""
        self._last = None
        self._last_parts = None
        self._u_prev = self._u_initial.copy()

    def _check_dt(self, dt: float) -> None:
        try:
            value = float(dt)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"dt: {dt!r} is not a number of seconds") from exc
        if not math.isfinite(value) or abs(value - self.design.dt) > 1e-9 * self.design.dt:
            raise InvalidInputError(
                f"dt = {dt!r} s given but the desired closed loop A_d was designed for "
                f"dt = {self.design.dt:g} s. A discrete design is only valid at its own sample "
                "time: call step at that period or redesign (discretise and lqr/place) for "
                "this one."
            )

    def step(self, state, setpoint, dt: float) -> np.ndarray:
        """Return the command u (p,) that drives the model's rows to their desired next values.

        Raises InvalidInputError (wrong shape, NaN/Inf in ``state`` or ``setpoint``, dt not
        the design's) or InversionError (lambda1 zero/singular at this state).
        """
        self._check_dt(dt)
        n = self.model.n_states
        x = finite_array(state, "state", (n,))
        name = _SETPOINT_NAMES.get(self.form)
        q = n if self.form == "tracking" else self.design.n_references
        if name is None:  # form changed after construction: desired_next_state refuses it
            what = "reference state x_ref" if self.form == "tracking" else "reference input w"
            name = f"setpoint ({what}, form={self.form!r})"
        w = finite_array(setpoint, name, (q,))
        x_d = desired_next_state(self.design, x, w, self.form)
        if self.model.is_polynomial:
            parts = self._step_polynomial(x, x_d)
        else:
            l0, l1 = self.model.affine(x)
            u, _, residual, saturated, method, condition = _invert(
                x_d[self._rows],
                l0,
                l1,
                self._lo,
                self._hi,
                self.model.row_labels,
                self.cond_max,
                self.lambda1_tol,
            )
            parts = (x_d, l0, l1, u, residual, saturated, method, condition, None, None)
        self._last, self._last_parts = None, parts
        self._u_prev = parts[3]  # never written: the command returned is a copy
        return parts[3].copy()

    def _step_polynomial(self, x: np.ndarray, x_d: np.ndarray) -> tuple:
        # Imported here: the polynomial root solver is only needed for polynomial rows.
        from uautopilot.methods.umodel import RootCase, solve_input

        row = self.model.rows[0]
        label = self.model.row_labels[0]
        c = self.model.coefficients(x)
        lo, hi = float(self._lo[0]), float(self._hi[0])
        # thesis eq. (4.20): the real root of x_d - sum_j c_j u^j = 0 nearest the previous input
        sol = solve_input(c, float(x_d[row]), float(self._u_prev[0]), u_min=lo, u_max=hi)
        case = RootCase(int(sol.case))
        if case == RootCase.DEGENERATE:
            raise InversionError(
                f"lambda1..lambda_M of state {label} are all zero: the input has no effect on "
                "this row at the current state, so eq. (4.20) cannot be solved. Hold or "
                "saturate the input, steer away from this state, or invert another row.",
                reason="lambda1_zero",
            )
        if self.require_exact:
            sol.require_exact()  # raises InversionError (out_of_bounds / no_real_root)
        return (
            x_d,
            c[:1],
            c[1:2].reshape(1, 1),
            np.array([float(sol.u)]),
            np.array([-float(sol.residual)]),
            np.array([case == RootCase.OUT_OF_BOUNDS]),
            "polynomial",
            1.0,
            c,
            case.name,
        )


def _check_internal_dynamics(model: UStateSpaceModel, design: LinearDesign, points) -> DesignCheck:
    """The section 4.4 check of a controller (see :mod:`uautopilot.methods.internal_dynamics`)."""
    names = model.state_names
    assert names is not None
    n = model.n_states
    if points is None:
        if design.G is None or design.H is None or design.G.shape != (n, n):
            note = (
                f"the design ({design.method}) carries no model of the rows that are not "
                "inverted; pass operating_points=[OperatingPoint(label, G, H)] to check them"
            )
            if len(model.rows) == n:
                note = "every state is inverted: there are no internal dynamics"
            return DesignCheck((unchecked("design", model.rows, names, note),))
        point = OperatingPoint("design model", design.G, design.H)
        try:
            return check_operating_points((point,), model.rows, design.A_d, state_names=names)
        except DesignError as exc:  # H[rows] of the design model singular: say so, go on
            if exc.reason != "relative_degree":
                raise
            return DesignCheck((unchecked("design model", model.rows, names, str(exc)),))
    return check_operating_points(tuple(points), model.rows, design.A_d, state_names=names)
