"""Discretisation of a continuous linear model x' = A x + B u into x(k+1) = G x(k) + H u(k).

Two rules are offered:

- :func:`euler` — forward Euler, G = I + dt A, H = dt B. This is what the thesis does
  (thesis eq. (6.22) ``x(k+1) = x(k) + Ts f(x)``, ch. 5 (5.39) with Ts = 0.05 s), so the
  reproduced numbers of chs. 5 and 6 need it.
- :func:`zoh` — the exact zero-order-hold discretisation, G = e^{A dt},
  H = (int_0^dt e^{A s} ds) B, computed from one matrix exponential of the augmented matrix
  [[A, B], [0, 0]] dt (Van Loan). Use it for new designs: it is exact for piecewise-constant
  inputs at any dt, whereas Euler is only first-order accurate.

Both take a (n, n) A and a (n, p) B (a 1-D B of length n is read as one input column) and a
positive, finite dt in seconds, and return float arrays G (n, n) and H (n, p).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from uautopilot.errors import InvalidInputError
from uautopilot.validate import finite_array, square_matrix

__all__ = ["euler", "state_input_matrices", "zoh"]


def state_input_matrices(
    A, B, names: tuple[str, str] = ("A", "B")
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a linear model's state and input matrices; return A (n, n) and B (n, p).

    A 1-D B of length n is read as one input column. ``names`` are used in the messages:
    ("A", "B") for a continuous model, ("G", "H") for a discrete one
    (:mod:`uautopilot.methods.design`).
    """
    a_name, b_name = names
    a = square_matrix(A, a_name)
    n = a.shape[0]
    b = finite_array(B, b_name)
    if b.ndim == 1:
        b = b.reshape(-1, 1)
    if b.ndim != 2 or b.shape[0] != n:
        raise InvalidInputError(
            f"{b_name}: shape {b.shape} given, ({n}, p) expected to match {a_name} of shape "
            f"({n}, {n})"
        )
    return a, b


def _check(A, B, dt) -> tuple[np.ndarray, np.ndarray, float]:
    """Validate (A, B, dt); return A (n, n), B (n, p) and dt as float."""
    a, b = state_input_matrices(A, B)
    try:
        step = float(dt)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"dt: {dt!r} is not a number of seconds") from exc
    if not math.isfinite(step) or step <= 0.0:
        raise InvalidInputError(f"dt: {dt!r} given; the sample time must be finite and > 0 s")
    return a, b, step


def euler(A, B, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward-Euler discretisation: G = I + dt A, H = dt B (thesis eq. (6.22)).

    First-order accurate; stable continuous poles can map outside the unit circle if dt is
    too large (|1 + dt s| > 1). Kept because the thesis's printed discrete models use it.
    """
    a, b, step = _check(A, B, dt)
    return np.eye(a.shape[0]) + step * a, step * b


def zoh(A, B, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: G = e^{A dt}, H = int_0^dt e^{A s} ds B.

    Computed as expm([[A, B], [0, 0]] dt) = [[G, H], [0, I]] (Van Loan, 1978), which is
    valid for singular A (integrators) too. A double integrator gives G = [[1, dt], [0, 1]],
    H = [dt^2 / 2, dt].
    """
    a, b, step = _check(A, B, dt)
    n, p = b.shape
    augmented = np.zeros((n + p, n + p))
    augmented[:n, :n] = a
    augmented[:n, n:] = b
    phi = scipy.linalg.expm(augmented * step)
    G = phi[:n, :n]
    H = phi[:n, n:]
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(H))):
        raise InvalidInputError(
            f"zoh: e^(A dt) overflowed for dt = {step} s; the model is too fast or unstable "
            "for this sample time, use a smaller dt"
        )
    return G, H
