"""Central-difference Jacobians of the plants' own functions (no symbolic model is needed).

Used by the section 4.4 checks to linearise a nonlinear plant at an operating point
(:func:`discrete_jacobians`) and to build Lie derivatives and brackets
(:mod:`uautopilot.methods.linearisability`). The step is relative, h_i = step (1 + |x_i|);
the error is O(h^2) from truncation plus O(eps / h) from rounding, about 1e-10 at the default
step for functions of order one.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from uautopilot.validate import finite_array

__all__ = ["DEFAULT_STEP", "discrete_jacobians", "jacobian"]

#: Relative finite-difference step (cube root of eps: balances truncation and rounding).
DEFAULT_STEP = 6e-6


def jacobian(fun: Callable[[np.ndarray], object], x, *, step: float = DEFAULT_STEP) -> np.ndarray:
    """d fun / d x (k, n) at ``x`` (n,) by central differences; fun returns (k,) or a scalar."""
    x0 = np.array(finite_array(x, "x"), dtype=float).reshape(-1)
    columns = []
    for i in range(x0.size):
        h = step * (1.0 + abs(x0[i]))
        up, down = x0.copy(), x0.copy()
        up[i] += h
        down[i] -= h
        diff = np.atleast_1d(np.asarray(fun(up), dtype=float) - np.asarray(fun(down), dtype=float))
        columns.append(diff / (up[i] - down[i]))
    return np.column_stack(columns)


def discrete_jacobians(
    step_fn: Callable[[np.ndarray, np.ndarray], object], x, u, *, step: float = DEFAULT_STEP
) -> tuple[np.ndarray, np.ndarray]:
    """(G, H) = (d x+ / d x, d x+ / d u) of x+ = step_fn(x, u) at (x, u), central differences."""
    x0 = np.array(finite_array(x, "x"), dtype=float).reshape(-1)
    u0 = np.array(finite_array(u, "u"), dtype=float).reshape(-1)
    G = jacobian(lambda z: step_fn(z, u0), x0, step=step)
    H = jacobian(lambda v: step_fn(x0, v), u0, step=step)
    return G, H
