"""The desired closed loop of the U-state-space method: x_d(k+1) = A_d x(k) + B_d w(k).

In the U-state-space method (thesis ch. 4) a linear design is used only to say what the plant
should do next (thesis eq. (4.14)); the input is then found by inverting the plant's state
equation (:mod:`uautopilot.methods.ustatespace`). This module builds that desired closed loop:

- :func:`lqr` — discrete LQR on a linear(ised) model (G, H): K from the discrete algebraic
  Riccati equation (scipy ``solve_discrete_are``, the computation python-control's ``dlqr``
  makes; tests hold the two equal), A_d = G - H K (thesis eqs. (4.11)-(4.12), (5.39)).
- :func:`place` — pole placement on (G, H) (scipy ``place_poles``), A_d = G - H K.

python-control and ``scipy.signal`` are not imported here: importing them (matplotlib and
scipy.stats come with python-control) took 1.5-3 s, paid by every ``uautopilot run``, ``sim``
and ``fly`` process at start while the vehicle designs need only the Riccati solver;
``scipy.signal`` is imported by :func:`place` when it is called.
- :func:`from_gain` — a given gain K (e.g. the F-16 gain printed in thesis ch. 4 case III).
- :func:`companion` — the desired loop specified directly by its characteristic polynomial
  A_c(q), in the controllable canonical form of thesis eq. (4.17) (cases I and II of ch. 4).

All return a :class:`LinearDesign`. Its ``B_d`` is the input matrix of the external input w in
eq. (4.14): H for the state-feedback designs (the loop u = -K x + w, as in thesis (6.23) where
B_d = Ts B) and the last unit column for :func:`companion` (eq. (4.17)). ``B_d w`` is *not* a
reference pre-gain: a set point r fed as w = r gives a steady state offset (docs/thesis.md §6.3).
Use the tracking form of the controller, or w = N r with N from :func:`reference_gain`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.methods.discretise import state_input_matrices
from uautopilot.validate import finite_array, square_matrix

__all__ = [
    "LinearDesign",
    "companion",
    "from_gain",
    "lqr",
    "place",
    "reference_gain",
    "uncontrollable_modes",
]

#: Relative tolerance on singular values used in the controllability (PBH) tests.
PBH_RTOL = 1e-9


def _frozen(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, dtype=arr.dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class LinearDesign:
    """A desired discrete closed loop x_d(k+1) = A_d x(k) + B_d w(k) (thesis eq. (4.14)).

    Attributes
    ----------
    A_d : (n, n) desired closed-loop matrix (G - H K for the state-feedback designs).
    B_d : (n, q) input matrix of the external input w (H for state feedback, so that
        x(k+1) = G x + H (-K x + w); e_n for the companion form). Not a reference pre-gain.
    dt : sample time in seconds the loop is valid for. A_d means nothing at another period.
    method : "lqr", "place", "gain" or "companion": how A_d was obtained.
    K : (p, n) state-feedback gain (u = -K x), or None for :func:`companion`.
    G, H : (n, n), (n, p) the discrete model the gain was designed on, or None.
    S : (n, n) stabilising solution of the discrete Riccati equation (method "lqr"), or None.
    poles : (n,) eigenvalues of A_d (computed; complex).
    """

    A_d: np.ndarray
    B_d: np.ndarray
    dt: float
    method: str
    K: np.ndarray | None = None
    G: np.ndarray | None = None
    H: np.ndarray | None = None
    S: np.ndarray | None = None
    poles: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        a = square_matrix(self.A_d, "A_d")
        n = a.shape[0]
        b = finite_array(self.B_d, "B_d")
        if b.ndim == 1:
            b = b.reshape(-1, 1)
        if b.ndim != 2 or b.shape[0] != n:
            raise InvalidInputError(f"B_d: shape {b.shape} given, ({n}, q) expected")
        dt = float(self.dt)
        if not np.isfinite(dt) or dt <= 0.0:
            raise InvalidInputError(f"dt: {self.dt!r} given; the sample time must be > 0 s")
        object.__setattr__(self, "A_d", _frozen(a))
        object.__setattr__(self, "B_d", _frozen(b))
        object.__setattr__(self, "dt", dt)
        for name in ("K", "G", "H", "S"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _frozen(finite_array(value, name)))
        object.__setattr__(self, "poles", _frozen(np.linalg.eigvals(a)))

    @property
    def n_states(self) -> int:
        return self.A_d.shape[0]

    @property
    def n_references(self) -> int:
        """Number of columns of B_d (the length of w in eq. (4.14))."""
        return self.B_d.shape[1]

    @property
    def spectral_radius(self) -> float:
        """max |eig(A_d)|; below 1 means the desired loop is asymptotically stable."""
        return float(np.max(np.abs(self.poles)))


def _model(G, H) -> tuple[np.ndarray, np.ndarray]:
    return state_input_matrices(G, H, names=("G", "H"))


def uncontrollable_modes(G, H, *, only_unstable: bool = False) -> np.ndarray:
    """Eigenvalues of G that the input H cannot move (PBH test: rank [lambda I - G, H] < n).

    With ``only_unstable`` only modes with |lambda| >= 1 are returned: (G, H) is stabilisable
    exactly when that set is empty.
    """
    g, h = _model(G, H)
    n = g.shape[0]
    scale = max(1.0, float(np.linalg.norm(np.hstack([g, h]), 2)))
    bad = []
    for lam in np.linalg.eigvals(g):
        if only_unstable and abs(lam) < 1.0:
            continue
        pbh = np.hstack([lam * np.eye(n) - g, h.astype(complex)])
        sv = np.linalg.svd(pbh, compute_uv=False)
        if sv[-1] <= PBH_RTOL * scale:
            bad.append(lam)
    return np.array(bad, dtype=complex)


def _format_modes(modes: np.ndarray) -> str:
    return ", ".join(f"{complex(m):.4g}" for m in modes)


def _weights(Q, R, n: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    q = square_matrix(Q, "Q", n)
    r = np.atleast_2d(finite_array(R, "R"))
    if r.shape != (p, p):
        raise InvalidInputError(f"R: shape {r.shape} given, ({p}, {p}) expected (one per input)")
    for name, w in (("Q", q), ("R", r)):
        if not np.allclose(w, w.T, rtol=1e-10, atol=1e-12):
            raise InvalidInputError(f"{name}: must be symmetric")
    q = 0.5 * (q + q.T)
    r = 0.5 * (r + r.T)
    if np.min(np.linalg.eigvalsh(q)) < -1e-12 * max(1.0, float(np.abs(q).max())):
        raise InvalidInputError("Q: must be positive semidefinite (no negative eigenvalue)")
    if np.min(np.linalg.eigvalsh(r)) <= 0.0:
        raise InvalidInputError("R: must be positive definite (every input must cost something)")
    return q, r


def lqr(G, H, Q, R, *, dt: float) -> LinearDesign:
    """Discrete LQR desired loop: minimise sum x' Q x + u' R u subject to x+ = G x + H u.

    Thesis eqs. (4.11)-(4.12) and (6.15); S the stabilising solution of the discrete algebraic
    Riccati equation (scipy ``solve_discrete_are``), K = (R + H' S H)^-1 H' S G, as
    python-control's ``dlqr`` computes them without slycot (tests compare the two);
    A_d = G - H K, B_d = H.

    Parameters
    ----------
    G : (n, n) discrete state matrix; H : (n, p) discrete input matrix (1-D = one input).
    Q : (n, n) symmetric positive semidefinite state weight.
    R : (p, p) symmetric positive definite input weight (a scalar is accepted when p = 1).
    dt : the sample time (s) (G, H) were discretised at.

    Raises
    ------
    InvalidInputError : wrong shapes, NaN/Inf, non-symmetric or indefinite weights.
    DesignError : reason "not_stabilisable" ((G, H) not stabilisable) or "not_detectable"
        ((Q, G) not detectable, so that the Riccati solution does not stabilise the loop).
    """
    g, h = _model(G, H)
    n, p = h.shape
    q, r = _weights(Q, R, n, p)
    bad = uncontrollable_modes(g, h, only_unstable=True)
    if bad.size:
        raise DesignError(
            f"lqr: (G, H) is not stabilisable: the mode(s) {_format_modes(bad)} of G have "
            "|eig| >= 1 and the input cannot move them; no feedback can stabilise this model "
            "(add an actuator or check H)",
            reason="not_stabilisable",
        )
    try:
        S = scipy.linalg.solve_discrete_are(g, h, q, r)
        K = np.linalg.solve(h.T @ S @ h + r, h.T @ S @ g)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        raise DesignError(
            f"lqr: the discrete Riccati equation has no stabilising solution ({exc}); check "
            "that every unstable or marginal mode of G is seen by Q (detectability)",
            reason="not_detectable",
        ) from exc
    K = np.asarray(K, dtype=float)
    a_d = g - h @ K
    rho = float(np.max(np.abs(np.linalg.eigvals(a_d))))
    if not rho < 1.0:
        raise DesignError(
            f"lqr: the resulting closed loop is not asymptotically stable (max |eig| = {rho:.6g});"
            " a mode of G on or outside the unit circle is not penalised by Q (the pair (Q, G)"
            " is not detectable): give that state a positive weight",
            reason="not_detectable",
        )
    return LinearDesign(A_d=a_d, B_d=h, dt=dt, method="lqr", K=K, G=g, H=h, S=np.asarray(S))


def place(G, H, poles, *, dt: float) -> LinearDesign:
    """Pole-placement desired loop: K such that eig(G - H K) = ``poles``; A_d = G - H K.

    Uses scipy ``place_poles`` (Tits-Yang for MIMO, which also maximises robustness).
    Complex poles must come in conjugate pairs; a pole may be repeated at most rank(H) times.

    Raises
    ------
    InvalidInputError : wrong number of poles, NaN/Inf, or complex poles without their
        conjugates. (Poles with |pole| >= 1 are accepted: an unstable target is the caller's
        choice; check ``spectral_radius``.)
    DesignError : reason "uncontrollable" ((G, H) has a mode that cannot be moved) or
        "placement_failed" (scipy refused, e.g. a pole repeated more than rank(H) times, or
        the placement could not be achieved to 1e-6).
    """
    g, h = _model(G, H)
    n, _ = h.shape
    want = np.asarray(poles, dtype=complex).reshape(-1)
    if want.shape != (n,):
        raise InvalidInputError(f"poles: {want.size} given, {n} expected (one per state)")
    if not np.all(np.isfinite(want)):
        raise InvalidInputError("poles: hold NaN or Inf")
    if not np.allclose(np.sort_complex(want), np.sort_complex(want.conj()), atol=1e-12):
        raise InvalidInputError("poles: complex poles must come in conjugate pairs")
    bad = uncontrollable_modes(g, h)
    if bad.size:
        raise DesignError(
            f"place: the mode(s) {_format_modes(bad)} of G are not controllable from H; "
            "pole placement cannot move them (use lqr if they are stable, or add an actuator)",
            reason="uncontrollable",
        )
    import scipy.signal  # here, not at import: see the module docstring

    try:
        result = scipy.signal.place_poles(g, h, want)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignError(f"place: {exc}", reason="placement_failed") from exc
    K = np.asarray(result.gain_matrix, dtype=float)
    a_d = g - h @ K
    got = np.linalg.eigvals(a_d)
    error = _pole_distance(got, want)
    if not error <= 1e-6 * max(1.0, float(np.max(np.abs(want)))):
        raise DesignError(
            f"place: the achieved poles miss the requested ones by {error:.3g}; the problem "
            "is ill-conditioned (nearly uncontrollable mode)",
            reason="placement_failed",
        )
    return LinearDesign(A_d=a_d, B_d=h, dt=dt, method="place", K=K, G=g, H=h)


def _pole_distance(got: np.ndarray, want: np.ndarray) -> float:
    """Largest distance after greedily matching each requested pole to an achieved one."""
    remaining = list(got)
    worst = 0.0
    for w in want:
        i = int(np.argmin([abs(w - r) for r in remaining]))
        worst = max(worst, abs(w - remaining.pop(i)))
    return worst


def from_gain(G, H, K, *, dt: float) -> LinearDesign:
    """Desired loop of a given state-feedback gain: A_d = G - H K, B_d = H (thesis (4.12)).

    For gains printed in the thesis (F-16 case III) or designed elsewhere. No stability
    requirement is imposed; check ``spectral_radius``.
    """
    g, h = _model(G, H)
    n, p = h.shape
    k = finite_array(K, "K")
    if k.ndim == 1 and p == 1:
        k = k.reshape(1, -1)
    if k.shape != (p, n):
        raise InvalidInputError(f"K: shape {k.shape} given, ({p}, {n}) expected (inputs x states)")
    return LinearDesign(A_d=g - h @ k, B_d=h, dt=dt, method="gain", K=k, G=g, H=h)


def companion(coefficients, *, dt: float) -> LinearDesign:
    """Desired loop from its characteristic polynomial, controllable canonical form (4.17).

    ``coefficients`` = [1, a_1, ..., a_k] of A_c(q) = q^k + a_1 q^(k-1) + ... + a_k (thesis
    eq. (4.1)). A_d has ones on the superdiagonal and last row [-a_k, ..., -a_1]; B_d = e_k.
    Thesis (4.35)/(4.38): [1, -0.2, 0.3] gives A_d = [[0, 1], [-0.3, 0.2]], B_d = [0, 1]'.
    (:func:`uautopilot.methods.robust.companion` is the plain matrix in the first-row form used for
    the
    LMI families; it is J A_d J with J the reversal permutation.)
    """
    c = finite_array(coefficients, "coefficients", (None,))
    if c.size < 2:
        raise InvalidInputError("coefficients: need [1, a_1, ..., a_k] with k >= 1")
    if c[0] == 0.0:
        raise InvalidInputError("coefficients: the leading coefficient must be nonzero")
    c = c / c[0]
    k = c.size - 1
    a_d = np.zeros((k, k))
    a_d[:-1, 1:] = np.eye(k - 1)
    a_d[-1, :] = -c[:0:-1]
    b_d = np.zeros((k, 1))
    b_d[-1, 0] = 1.0
    return LinearDesign(A_d=a_d, B_d=b_d, dt=dt, method="companion")


def reference_gain(design: LinearDesign, C) -> np.ndarray:
    """Pre-gain N so that w = N r gives unit DC gain from r to y = C x.

    The steady state of x(k+1) = A_d x(k) + B_d N r is x_ss = (I - A_d)^-1 B_d N r, so
    N = (C (I - A_d)^-1 B_d)^-1 (square case). This is the pre-gain docs/thesis.md §4.1
    asks for when the thesis form (4.14) is used with a set point.

    Raises DesignError (reason "no_dc_gain") if A_d has an eigenvalue at 1 or the DC gain
    matrix is singular.
    """
    n = design.n_states
    c = finite_array(C, "C")
    if c.ndim == 1:
        c = c.reshape(1, -1)
    if c.ndim != 2 or c.shape[1] != n:
        raise InvalidInputError(f"C: shape {c.shape} given, (r, {n}) expected")
    if c.shape[0] != design.n_references:
        raise InvalidInputError(
            f"C: {c.shape[0]} outputs given but B_d has {design.n_references} columns; "
            "the DC gain must be square"
        )
    eye_minus = np.eye(n) - design.A_d
    if np.linalg.cond(eye_minus) > 1e12:
        raise DesignError(
            "reference_gain: A_d has an eigenvalue at 1 (integrator); no DC gain",
            reason="no_dc_gain",
        )
    dc = c @ np.linalg.solve(eye_minus, design.B_d)
    if np.linalg.cond(dc) > 1e12:
        raise DesignError(
            "reference_gain: the DC gain C (I - A_d)^-1 B_d is singular; these outputs "
            "cannot all be held at arbitrary set points",
            reason="no_dc_gain",
        )
    return np.linalg.inv(dc)
