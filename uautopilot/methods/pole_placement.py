"""U-model pole placement (thesis ch. 2.3 and the ch. 3 case study).

The design is linear and knows nothing of the plant: with the U-model the plant seen by the
linear design is the unit map y(t) = U(t), so the control law (thesis eq. 2.5)

    R U(t) = T w(t) - S y(t)

closes the loop as y = T / (R + S) w (eq. 2.6). Pole placement asks for R + S = A_c, the
chosen closed-loop polynomial, and T = A_c(1) for unit static gain (eq. 3.25). R is free (any
monic polynomial of the degree of A_c); the thesis chooses it stable so that the sequence U(t)
converges (text after eq. 3.27), and S = A_c - R follows.

Sign convention (the thesis's, eqs. 2.5, 3.26-3.28): polynomials in the forward shift q,
coefficients in descending powers, R = q^n + r_1 q^(n-1) + ... + r_n monic,
S = s_0 q^(n-1) + ... + s_(n-1), T a constant, and S enters the law with a minus sign. In
difference form, with n = deg A_c:

    U(t+1) = -sum_{i=1..n} r_i U(t+1-i) + T w(t+1-n) - sum_{i=0..n-1} s_i y(t-i).

For the thesis numbers (n = 2, r = (-0.9, 0.009), s = (-0.4205, 0.4876), T = 0.1761) this is
eq. (3.28): U(t+1) = 0.9 U(t) - 0.009 U(t-1) + 0.1761 w(t-1) + 0.4205 y(t) - 0.4876 y(t-1).

The controller (``UModelPolePlacement``) is three parts: this linear law gives the desired
next output U(t+1); a ``UModel`` gives the coefficients lambda_j of the plant's next output as a
polynomial in u(t); ``umodel.solve_input`` returns the root u(t) (eq. 2.7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.methods.umodel import RootSolution, UModel, solve_input
from uautopilot.validate import finite_array

_MONIC_TOL = 1e-12
_CONJ_TOL = 1e-9


def _readonly(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, dtype=float)
    out.setflags(write=False)
    return out


def _history(value, name: str, n: int) -> np.ndarray:
    """Validate a most-recent-first history (..., n)."""
    arr = finite_array(value, name)
    if arr.ndim < 1 or arr.shape[-1] != n:
        raise InvalidInputError(f"{name}: shape {arr.shape} given, (..., {n}) expected")
    return arr


@dataclass(frozen=True, eq=False)
class PolePlacementDesign:
    """R, S, T and A_c = R + S of the U-model pole placement, descending coefficients in q.

    R: (n+1,) monic, S: (n,), T: (1,) = [A_c(1)], A_c: (n+1,) monic; n = ``order``.
    Build it with :func:`diophantine`, which checks degrees and stability.
    """

    R: np.ndarray
    S: np.ndarray
    T: np.ndarray
    A_c: np.ndarray

    def __post_init__(self) -> None:
        for name in ("R", "S", "T", "A_c"):
            object.__setattr__(self, name, _readonly(finite_array(getattr(self, name), name)))
        n = self.A_c.size - 1
        if n < 1 or self.R.shape != (n + 1,) or self.S.shape != (n,) or self.T.shape != (1,):
            raise DesignError(
                f"inconsistent design shapes: A_c {self.A_c.shape}, R {self.R.shape}, S "
                f"{self.S.shape}, T {self.T.shape}; expected (n+1,), (n+1,), (n,), (1,) with "
                "n >= 1. Build designs with diophantine()",
                "degree",
            )

    @property
    def order(self) -> int:
        """n = deg A_c = deg R: the number of past U, y and w values the law uses."""
        return self.A_c.size - 1

    @property
    def r_roots(self) -> np.ndarray:
        """Poles of the U(t) recursion (roots of R)."""
        return np.roots(self.R)

    @property
    def a_c_roots(self) -> np.ndarray:
        """Closed-loop poles (roots of A_c)."""
        return np.roots(self.A_c)

    def next_output(self, U_past, y_past, w_delayed) -> np.ndarray:
        """Desired next output U(t+1) by the law R U = T w - S y (thesis eq. 2.5 / 3.28).

        U_past = [U(t), ..., U(t-n+1)] and y_past = [y(t), ..., y(t-n+1)], shape (..., n),
        most recent first; w_delayed = w(t+1-n), shape (...). Vectorised over leading axes.
        """
        n = self.order
        U = _history(U_past, "U_past", n)
        y = _history(y_past, "y_past", n)
        w = finite_array(w_delayed, "w_delayed")
        # thesis eq. (3.28), generated: U(t+1) = -r_1 U(t) - ... + T w(t+1-n) - s_0 y(t) - ...
        return -(U @ self.R[1:]) + self.T[0] * w - (y @ self.S)


def a_c_from_poles(poles) -> np.ndarray:
    """Monic real polynomial (descending coefficients) with the given poles.

    Complex poles must come in conjugate pairs (DesignError reason "poles_not_conjugate").
    """
    p = np.asarray(poles, dtype=complex).ravel()
    if p.size == 0:
        raise DesignError("poles: none given; give at least one pole", "degree")
    if not np.all(np.isfinite(p)):
        raise InvalidInputError("poles: hold NaN or Inf; give finite pole locations")
    coef = np.poly(p)
    if np.max(np.abs(coef.imag)) > _CONJ_TOL * max(1.0, float(np.max(np.abs(coef.real)))):
        raise DesignError(
            f"poles {p}: complex poles must come in conjugate pairs for a real polynomial",
            "poles_not_conjugate",
        )
    return coef.real.copy()


def second_order_poles(wn: float, zeta: float, dt: float) -> np.ndarray:
    """Discrete poles exp(s dt) of s^2 + 2 zeta wn s + wn^2 (rad/s, s), as a (2,) array.

    The thesis's A_c (3.24) is "natural frequency 1 rad/s, damping ratio 0.7"; it does not
    state the sample time, but dt = 0.5 s gives q^2 - 1.32048 q + 0.49659, the printed A_c to
    four decimals.
    """
    wn_ = float(finite_array(wn, "wn", ()))
    zeta_ = float(finite_array(zeta, "zeta", ()))
    dt_ = float(finite_array(dt, "dt", ()))
    if wn_ <= 0 or zeta_ < 0 or dt_ <= 0:
        raise InvalidInputError(
            f"wn = {wn_}, zeta = {zeta_}, dt = {dt_}: need wn > 0 rad/s, zeta >= 0, dt > 0 s"
        )
    s = np.roots([1.0, 2.0 * zeta_ * wn_, wn_**2])
    return np.sort_complex(np.exp(s * dt_))


def _check_monic_stable(coef: np.ndarray, name: str) -> None:
    if abs(coef[0] - 1.0) > _MONIC_TOL:
        raise DesignError(
            f"{name}: leading coefficient {coef[0]:.6g} given; the polynomial must be monic "
            "(leading coefficient 1, descending powers); divide by the leading coefficient",
            "not_monic",
        )
    roots = np.roots(coef)
    if roots.size and np.max(np.abs(roots)) >= 1.0:
        worst = roots[np.argmax(np.abs(roots))]
        raise DesignError(
            f"{name}: root {worst:.6g} (|z| = {abs(worst):.6g}) is on or outside the unit "
            f"circle; {name} must be stable (all roots strictly inside |z| = 1)",
            f"unstable_{name.lower()}",
        )


def diophantine(a_c, *, r=None, r_roots=None) -> PolePlacementDesign:
    """Solve A_c = R + S (thesis eq. 2.6 with the U-model's unit plant, eq. 3.27), T = A_c(1).

    a_c: monic stable closed-loop polynomial, descending coefficients (degree n >= 1).
    Give R either as ``r`` (monic descending coefficients, degree n) or as ``r_roots`` (n
    roots, complex ones in conjugate pairs); R must be stable (thesis: so that the U(t)
    recursion converges). S = A_c - R without its (cancelled) leading term, degree < n.
    Raises DesignError with ``reason`` in "degree", "not_monic", "unstable_a_c",
    "unstable_r", "poles_not_conjugate", "r_missing".

    Thesis: diophantine([1, -1.3205, 0.4966], r=[1, -0.9, 0.009]) gives
    S = [-0.4205, 0.4876], T = [0.1761] (eqs. 3.24-3.27).
    """
    ac = finite_array(a_c, "a_c")
    if ac.ndim != 1 or ac.size < 2:
        raise DesignError(
            f"a_c: shape {ac.shape} given; descending coefficients of a polynomial of degree "
            ">= 1 expected, e.g. [1, -1.3205, 0.4966]",
            "degree",
        )
    # The printed (3.24) A_c = q^2 - 1.3205 q + 0.4966 is used as is; its poles are
    # +0.66025 +/- 0.24631j (the text's "-0.6603" is a sign typo, docs/thesis.md §3.2).
    _check_monic_stable(ac, "A_c")
    n = ac.size - 1
    if (r is None) == (r_roots is None):
        raise DesignError(
            "give exactly one of r (coefficients of R) or r_roots (roots of R)", "r_missing"
        )
    if r is not None:
        rc = finite_array(r, "r")
        if rc.ndim != 1 or rc.size != n + 1:
            raise DesignError(
                f"r: {rc.size if rc.ndim == 1 else rc.shape} coefficients given; R must have "
                f"the degree of A_c ({n}), so {n + 1} descending coefficients",
                "degree",
            )
    else:
        roots = np.asarray(r_roots, dtype=complex).ravel()
        if roots.size != n:
            raise DesignError(
                f"r_roots: {roots.size} roots given; R must have the degree of A_c ({n})",
                "degree",
            )
        rc = a_c_from_poles(roots)
    _check_monic_stable(rc, "R")
    s = ac[1:] - rc[1:]  # thesis eq. (3.27): r_i + s_(i-1) = a_i
    t = np.array([np.polyval(ac, 1.0)])  # thesis eq. (3.25): T = A_c(1)
    return PolePlacementDesign(R=rc, S=s, T=t, A_c=ac)


# --------------------------------------------------------------------------- the controller


@dataclass(frozen=True, eq=False)
class PolePlacementStep:
    """What one controller step computed, for dashboards and tests.

    U_desired: U(t+1) from the linear law; coeffs: the U-model's lambda_0..lambda_M;
    solution: the root solver's answer (``solution.case`` says whether it was exact);
    U_achieved: sum_j lambda_j u^j, the output the U-model predicts for the chosen u;
    u: the command u(t).
    """

    U_desired: float
    U_achieved: float
    coeffs: np.ndarray
    solution: RootSolution
    u: float


class UModelPolePlacement:
    """U-model pole placement controller (thesis fig. 2.2, eqs. 2.5-2.8, 3.28).

    ``step(state, setpoint, dt)``: state = the measured output y(t) (one number),
    setpoint = the reference w(t); returns the command u(t) as a (1,) array. The law gives
    U(t+1); ``umodel.coefficients(y_past, u_past)`` gives lambda_j of y(t+1) as a polynomial
    in u(t); the root nearest u(t-1) within [u_min, u_max] is the command.

    Memory: U(t), ..., y(t-1), ..., w(t-1), ... and the past inputs, initialised by
    ``reset()`` to a steady state y = U = w = y_init with all past inputs u_init. (For the
    loop to match T/A_c exactly from the first step, the plant must start in the state these
    describe.)

    When the root is not exact (out of bounds, no real root, degenerate) the best input is
    still applied and ``last.solution.case`` says so; with ``require_exact=True`` an
    InversionError is raised instead and the memory is left unchanged. In those cases the U
    memory takes the output the U-model predicts for the applied input (``U_achieved``)
    rather than the unreachable U(t+1): a departure from the thesis (which does not treat
    saturation) so that the law, like an anti-windup scheme, remembers what the plant will
    do. With exact roots the two are equal to rounding.
    """

    def __init__(
        self,
        design: PolePlacementDesign,
        umodel: UModel,
        *,
        u_min: float = -np.inf,
        u_max: float = np.inf,
        u_init: float = 0.0,
        y_init: float = 0.0,
        method: str = "auto",
        require_exact: bool = False,
        sample_time: float | None = None,
    ):
        if not isinstance(design, PolePlacementDesign):
            raise InvalidInputError("design: a PolePlacementDesign expected (see diophantine())")
        for attr in ("n_y", "n_u", "coefficients"):
            if not hasattr(umodel, attr):
                raise InvalidInputError(f"umodel: has no {attr!r}; a umodel.UModel expected")
        self.design = design
        self.umodel = umodel
        self.u_min = float(u_min)
        self.u_max = float(u_max)
        if np.isnan(self.u_min) or np.isnan(self.u_max) or self.u_min > self.u_max:
            raise InvalidInputError(f"u_min = {u_min}, u_max = {u_max}: need u_min <= u_max")
        self.u_init = float(finite_array(u_init, "u_init", ()))
        self.y_init = float(finite_array(y_init, "y_init", ()))
        self.method = method
        self.require_exact = bool(require_exact)
        if sample_time is not None and not (np.isfinite(sample_time) and sample_time > 0):
            raise InvalidInputError(f"sample_time: {sample_time} given; a period > 0 s expected")
        self.sample_time = sample_time
        self._n_y = max(design.order, int(umodel.n_y))
        self._n_u = max(int(umodel.n_u), 1)
        self.reset()

    def reset(self) -> None:
        """Back to the steady state y = U = w = y_init, past inputs u_init."""
        n = self.design.order
        self._U = np.full(n, self.y_init)  # U(t), ..., U(t-n+1)
        self._y = np.full(self._n_y, self.y_init)  # y(t-1), ... once shifted in step()
        self._w = np.full(n, self.y_init)  # w(t-1), ...
        self._u = np.full(self._n_u, self.u_init)  # u(t-1), u(t-2), ...
        self._last: PolePlacementStep | None = None

    @property
    def last(self) -> PolePlacementStep | None:
        """What the latest step computed (None before the first step or after reset())."""
        return self._last

    def step(self, state, setpoint, dt: float) -> np.ndarray:
        """Command u(t) from y(t) = state and w(t) = setpoint; dt is the sample period, s."""
        y_t = finite_array(state, "state")
        w_t = finite_array(setpoint, "setpoint")
        if y_t.size != 1 or w_t.size != 1:
            raise InvalidInputError(
                f"state {y_t.shape}, setpoint {w_t.shape}: one measured output y(t) and one "
                "reference w(t) expected"
            )
        dt_ = float(finite_array(dt, "dt", ()))
        if dt_ <= 0:
            raise InvalidInputError(f"dt: {dt_} s given; a sample period > 0 expected")
        if self.sample_time is not None and abs(dt_ - self.sample_time) > 1e-9 * self.sample_time:
            raise InvalidInputError(
                f"dt: {dt_} s given but the design is for a sample time of {self.sample_time} s"
                "; call the controller once per design sample period"
            )
        n = self.design.order
        y_hist = np.concatenate([[float(y_t.ravel()[0])], self._y[:-1]])  # y(t), y(t-1), ...
        w_hist = np.concatenate([[float(w_t.ravel()[0])], self._w[:-1]])  # w(t), ..., w(t-n+1)
        U_next = float(self.design.next_output(self._U, y_hist[:n], w_hist[n - 1]))

        n_y, n_u = int(self.umodel.n_y), int(self.umodel.n_u)
        coeffs = np.asarray(
            self.umodel.coefficients(y_hist[:n_y], self._u[:n_u]), dtype=float
        ).ravel()
        sol = solve_input(coeffs, U_next, self._u[0], self.u_min, self.u_max, method=self.method)
        if self.require_exact:
            sol.require_exact()
        u_t = float(sol.u)
        U_achieved = U_next + float(sol.residual)
        # Commit only after a successful solve.
        self._U = np.concatenate([[U_achieved], self._U[:-1]])
        self._y = y_hist
        self._w = w_hist
        self._u = np.concatenate([[u_t], self._u[:-1]])
        self._last = PolePlacementStep(
            U_desired=U_next, U_achieved=U_achieved, coeffs=coeffs, solution=sol, u=u_t
        )
        return np.array([u_t])
