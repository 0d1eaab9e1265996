"""Zero dynamics of a U-state-space design on a linear(ised) model (thesis section 4.4).

Inverting some state rows (the "output" y = C x of thesis eq. (4.22)) leaves the other states
to follow by themselves. The thesis's zero dynamics are those internal dynamics while the
output is held at zero by the input (thesis eqs. (4.26)-(4.29)): for x' = A x + B u, y = C x,

    u = -(C B)^-1 C A x   =>   x' = [I - B (C B)^-1 C] A x = A_z x          (eq. (4.29))

The project's designs are discrete (x(k+1) = G x + H u), and the discrete counterpart is the
same construction on (G, H): holding y(k+1) = 0 needs u = -(C H)^-1 C G x, so

    x(k+1) = [I - H (C H)^-1 C] G x = G_z x.

Since C A_z = 0 (C G_z = 0), A_z maps every state into the constraint set C x = 0 and has the
eigenvalue 0 once per output row; those m eigenvalues belong to the constraint, not to the
internal dynamics. The zero dynamics proper are A_z restricted to C x = 0,
Z = N' A_z N with N an orthonormal basis of ker C (for C selecting rows, N selects the other
rows, so Z = G[o, o] - H[o] (C H)^-1 G[rows, o] in the states' own coordinates). For a linear
system whose every output row has relative degree one (C B invertible), eig(Z) are the
transmission zeros of C (sI - A)^-1 B (of C (zI - G)^-1 H): "the poles of the zero dynamics
are exactly the zeroes of the system" (thesis 4.4). Stable means Re < 0 (continuous) or
|z| < 1 (discrete); ``marginal`` is on the boundary within :data:`MARGINAL_TOL`.

Where the thesis is too strong: it says that a non-minimum-phase pole makes the designed loop
unstable. That holds when the desired next value of the inverted rows depends on the output
only (then C x = 0 is invariant under the closed loop and Z is a block of it). The
U-state-space desired state x_d = A_d x feeds back every state, and a full-state design can
stabilise unstable zero dynamics (the ch. 6 pendulum does). What decides is the loop the
design really makes on the model, :func:`closed_loop_matrix` (docs/thesis.md §4.4).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg

from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.validate import finite_array

__all__ = [
    "MARGINAL_TOL",
    "Mode",
    "Stability",
    "Time",
    "ZeroDynamics",
    "classify",
    "closed_loop_matrix",
    "describe_modes",
    "modes_of",
    "selector",
    "worst",
    "zero_dynamics",
]

Time = Literal["discrete", "continuous"]
Stability = Literal["stable", "marginal", "unstable"]

#: An eigenvalue within this of the stability boundary (|z| = 1, or Re s = 0) is "marginal".
#: Eigenvalues of a repeated (Jordan) mode are computed to about sqrt(eps) ~ 1e-8.
MARGINAL_TOL = 1e-6

#: Relative tolerance on the singular values of C B below which it counts as singular.
_RANK_RTOL = 1e-10

_ORDER = {"stable": 0, "marginal": 1, "unstable": 2}


def classify(eigenvalue: complex, time: Time, tol: float = MARGINAL_TOL) -> Stability:
    """Verdict "stable", "marginal" or "unstable" of one eigenvalue (discrete or continuous)."""
    lam = complex(eigenvalue)
    if time == "discrete":
        margin = abs(lam) - 1.0
    elif time == "continuous":
        margin = lam.real
    else:
        raise InvalidInputError(f"time: {time!r} given, 'discrete' or 'continuous' expected")
    if margin > tol:
        return "unstable"
    if margin >= -tol:
        return "marginal"
    return "stable"


def worst(stabilities: Sequence[Stability]) -> Stability:
    """The worst of several verdicts ("stable" for none: nothing can diverge)."""
    return max(stabilities, key=_ORDER.__getitem__, default="stable")


@dataclass(frozen=True)
class Mode:
    """One eigenvalue with the states its eigenvector lives in.

    states: (name, share) pairs, largest first, share = |v_i|^2 / |v|^2 of the unit-free
    eigenvector in the model's own state coordinates; states below 1 % are left out.
    """

    eigenvalue: complex
    stability: Stability
    states: tuple[tuple[str, float], ...]

    def describe(self) -> str:
        lam = self.eigenvalue
        value = f"{lam.real:.6g}" if lam.imag == 0.0 else f"{lam.real:.6g}{lam.imag:+.6g}j"
        where = ", ".join(f"{name} {share:.2f}" for name, share in self.states)
        return f"{value} (|.| {abs(lam):.6g}, {self.stability}) in {where}"


def describe_modes(modes: Sequence[Mode]) -> str:
    """Modes as text; repeated eigenvalues (within 1e-9) once, with their count and states."""
    groups: list[list[Mode]] = []
    for mode in modes:
        for group in groups:
            if abs(group[0].eigenvalue - mode.eigenvalue) <= 1e-9 * max(1.0, abs(mode.eigenvalue)):
                group.append(mode)
                break
        else:
            groups.append([mode])
    parts = []
    for group in groups:
        if len(group) == 1:
            parts.append(group[0].describe())
            continue
        lam = group[0].eigenvalue
        value = f"{lam.real:.6g}" if lam.imag == 0.0 else f"{lam.real:.6g}{lam.imag:+.6g}j"
        states: list[str] = []
        for mode in group:
            states += [name for name, _ in mode.states if name not in states]
        parts.append(
            f"{value} x{len(group)} (|.| {abs(lam):.6g}, {group[0].stability}) in "
            + ", ".join(states)
        )
    return "; ".join(parts)


def _measure(lam: complex, time: Time) -> float:
    return abs(lam) if time == "discrete" else lam.real


def modes_of(
    matrix,
    time: Time,
    state_names: Sequence[str],
    basis=None,
    tol: float = MARGINAL_TOL,
) -> tuple[Mode, ...]:
    """The modes of ``matrix``, least stable first; ``basis`` (n, k) maps its k coordinates
    back to the n named states (None: the matrix is in the named states already)."""
    a = np.asarray(matrix, dtype=float)
    if a.size == 0:
        return ()
    values, vectors = np.linalg.eig(a)
    if basis is not None:
        vectors = np.asarray(basis, dtype=float) @ vectors
    names = tuple(state_names)
    if vectors.shape[0] != len(names):
        raise InvalidInputError(f"state_names: {len(names)} given, {vectors.shape[0]} expected")
    out = []
    for i in np.argsort([-_measure(v, time) for v in values], kind="stable"):
        v = np.abs(vectors[:, i]) ** 2
        share = v / v.sum()
        order = np.argsort(-share, kind="stable")
        states = tuple((names[j], float(share[j])) for j in order if share[j] >= 0.01)
        lam = complex(values[i])
        if abs(lam.imag) <= 1e-14 * max(1.0, abs(lam)):
            lam = complex(lam.real, 0.0)
        out.append(Mode(lam, classify(lam, time, tol), states))
    return tuple(out)


def selector(rows: Sequence[int], n: int) -> np.ndarray:
    """C (m, n) that picks the state rows ``rows`` (0-based): y = x[rows]."""
    rows = tuple(int(r) for r in rows)
    if not rows or len(set(rows)) != len(rows) or any(not 0 <= r < n for r in rows):
        raise InvalidInputError(f"rows: {rows} given; distinct indices in 0..{n - 1} expected")
    c = np.zeros((len(rows), n))
    c[np.arange(len(rows)), rows] = 1.0
    return c


def _selected_rows(c: np.ndarray) -> tuple[int, ...] | None:
    """The rows a selector C picks, or None if C is not a selector."""
    if not np.all((c == 0.0) | (c == 1.0)) or not np.all(c.sum(axis=1) == 1.0):
        return None
    rows = tuple(int(i) for i in np.argmax(c, axis=1))
    return rows if len(set(rows)) == len(rows) else None


def _matrices(A, B, C) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = finite_array(A, "A")
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise InvalidInputError(f"A: shape {a.shape} given, (n, n) expected")
    n = a.shape[0]
    b = finite_array(B, "B")
    if b.ndim == 1:
        b = b.reshape(n, -1)
    c = finite_array(C, "C")
    if c.ndim == 1:
        c = c.reshape(1, -1)
    if b.ndim != 2 or b.shape[0] != n:
        raise InvalidInputError(f"B: shape {b.shape} given, ({n}, p) expected")
    if c.ndim != 2 or c.shape[1] != n:
        raise InvalidInputError(f"C: shape {c.shape} given, (m, {n}) expected")
    return np.array(a, dtype=float), np.array(b, dtype=float), np.array(c, dtype=float)


def _projector(b: np.ndarray, c: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """P = I - B (C B)^+ C, checked: C B must have full row rank (relative degree one)."""
    cb = c @ b
    m, p = cb.shape
    sv = np.linalg.svd(cb, compute_uv=False)
    scale = max(float(np.linalg.norm(b, 2)) * float(np.linalg.norm(c, 2)), 1e-300)
    if m > p or sv[-1] <= _RANK_RTOL * scale:
        rows = _selected_rows(c)
        what = ", ".join(names[r] for r in rows) if rows is not None else f"{m} outputs"
        raise DesignError(
            f"zero dynamics: C B ({m}x{p}) for ({what}) has rank < {m}: the input does not "
            "move every chosen row in one step (relative degree > 1, or more rows than "
            "inputs), so the rows cannot be held and eqs. (4.26)-(4.29) do not apply. "
            "Invert rows the input acts on directly (H[rows] of full row rank).",
            reason="relative_degree",
        )
    return np.eye(b.shape[0]) - b @ np.linalg.pinv(cb) @ c


@dataclass(frozen=True, eq=False)
class ZeroDynamics:
    """The zero dynamics of output C x of (A, B) (thesis eq. (4.29) or its discrete form).

    time: "discrete" (A, B are G, H) or "continuous". A_z (n, n) = [I - B (C B)^-1 C] A.
    basis (n, n - m): orthonormal basis of the constraint set C x = 0; restricted
    (n - m, n - m) = basis' A_z basis, whose eigenvalues are the zero dynamics. modes: those
    eigenvalues, least stable first, named by state. n_constraint: m, the eigenvalues 0 of
    A_z that the constraint C A_z = 0 adds. state_names: the n states.
    """

    time: Time
    A_z: np.ndarray
    basis: np.ndarray
    restricted: np.ndarray
    modes: tuple[Mode, ...]
    n_constraint: int
    state_names: tuple[str, ...]

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.array([m.eigenvalue for m in self.modes], dtype=complex)

    @property
    def stability(self) -> Stability:
        """Worst verdict of the zero dynamics ("stable" when there are none: m = n)."""
        return worst([m.stability for m in self.modes])

    @property
    def offending(self) -> tuple[Mode, ...]:
        """The modes that are not stable (marginal or unstable), least stable first."""
        return tuple(m for m in self.modes if m.stability != "stable")

    @property
    def radius(self) -> float:
        """max |eig| (discrete) or max Re eig (continuous) of the zero dynamics (-inf: none)."""
        return max((_measure(m.eigenvalue, self.time) for m in self.modes), default=-np.inf)

    def describe(self) -> str:
        if not self.modes:
            return "none (every state is inverted: relative degree n, no internal dynamics)"
        return f"{self.stability}: " + describe_modes(self.modes)


def zero_dynamics(
    A,
    B,
    C,
    *,
    time: Time = "discrete",
    state_names: Sequence[str] | None = None,
    tol: float = MARGINAL_TOL,
) -> ZeroDynamics:
    """Zero dynamics of y = C x for x+ = A x + B u (discrete) or x' = A x + B u (continuous).

    Thesis eqs. (4.26)-(4.29): A_z = [I - B (C B)^-1 C] A, with (C B)^-1 the pseudo-inverse
    when there are more inputs than rows (the minimum-norm input, as :func:`invert` takes).
    Use :func:`selector` for C when the output is a set of state rows.

    Raises DesignError (reason "relative_degree") when C B has rank below the number of rows:
    the rows cannot be held by the input in one step.
    """
    a, b, c = _matrices(A, B, C)
    n, m = a.shape[0], c.shape[0]
    names = tuple(f"x{i + 1}" for i in range(n)) if state_names is None else tuple(state_names)
    if len(names) != n:
        raise InvalidInputError(f"state_names: {len(names)} given, {n} expected")
    if time not in ("discrete", "continuous"):
        raise InvalidInputError(f"time: {time!r} given, 'discrete' or 'continuous' expected")
    a_z = _projector(b, c, names) @ a
    rows = _selected_rows(c)
    if rows is not None:  # ker C is spanned by the other rows: keep the states' coordinates
        others = [i for i in range(n) if i not in rows]
        basis = np.eye(n)[:, others]
    else:
        basis = scipy.linalg.null_space(c)
    if basis.shape[1] != n - m:
        raise InvalidInputError(f"C: rank {n - basis.shape[1]} < {m} rows; give independent rows")
    restricted = basis.T @ a_z @ basis
    modes = modes_of(restricted, time, names, basis, tol)
    for arr in (a_z, basis, restricted):
        arr.setflags(write=False)
    return ZeroDynamics(time, a_z, basis, restricted, modes, m, names)


def closed_loop_matrix(G, H, C, A_d) -> np.ndarray:
    """The loop a U-state-space design makes on the linear model x+ = G x + H u.

    The inversion meets the chosen rows exactly, C x+ = C A_d x (eqs. (4.20), (4.21)), with
    u = (C H)^+ C (A_d - G) x, and the other rows follow the model:

        x(k+1) = [A_d + P (G - A_d)] x,   P = I - H (C H)^+ C.

    It is A_d exactly when the design was made on this model (A_d = G - H K gives P H K = 0);
    otherwise (a companion-form A_d, a design on another operating point) the un-inverted
    rows of A_d are only the designer's wish and the plant's own rows decide. The same matrix
    governs the error x - x_ref of the tracking form.
    """
    g, h, c = _matrices(G, H, C)
    a_d = finite_array(A_d, "A_d", g.shape)
    names = tuple(f"x{i + 1}" for i in range(g.shape[0]))
    return a_d + _projector(h, c, names) @ (g - a_d)
