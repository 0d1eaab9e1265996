"""Thesis ch. 3 case study: the Hammerstein plant (3.29) under U-model pole placement (3.28).

Plant (3.29), with the parameters the robust-margin study varies (thesis 3.34, 3.37, 3.40):

    y(t) = a y(t-1) + x(t-1) + b x(t-2) + offset,   x(t) = 1 + u(t) - u(t)^2 + 0.2 u(t)^3,

nominal a = 0.5, b = 0.1, offset = 0. Its U-model (3.30): y(t+1) = sum_j lambda_j u(t)^j with
lambda_0 = a y(t) + 1 + offset + b x(t-1), lambda_1 = 1, lambda_2 = -1, lambda_3 = 0.2, where
the controller computes x(t-1) from its own previous input.

Design (3.24-3.28): A_c = q^2 - 1.3205 q + 0.4966, R = q^2 - 0.9 q + 0.009, S = A_c - R,
T = A_c(1) = 0.1761. The thesis runs no listed simulation of this loop; ``simulate`` uses a
unit step in w by default. Everything starts at rest at zero (y = U = w = 0, u(-1) = 0, so
x(-1) = 1), which is also the zero initial state of the linear model 0.1761 / A_c, so the
nonlinear loop must follow it exactly (docs/thesis.md §3.3: y = U to 1e-12, y = linear to 1e-10,
step overshoot 4.70 %).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.signal import lfilter

from uautopilot.errors import InvalidInputError
from uautopilot.methods.pole_placement import (
    PolePlacementDesign,
    UModelPolePlacement,
    a_c_from_poles,
    diophantine,
    second_order_poles,
)
from uautopilot.methods.umodel import RootCase, newton_raphson
from uautopilot.thesis.report import ReportRow
from uautopilot.validate import finite_array

SECTION = "ch3 Hammerstein"
#: thesis eq. (3.24), as printed (its poles are +0.66025 +/- 0.24631j; the text's "-0.6603"
#: is a sign typo, docs/thesis.md §3.2).
THESIS_A_C = (1.0, -1.3205, 0.4966)
#: thesis (3.26) with r1 = -0.9, r2 = 0.009 (text after 3.27).
THESIS_R = (1.0, -0.9, 0.009)
#: The static nonlinearity of (3.29): x = 1 + u - u^2 + 0.2 u^3, ascending coefficients.
X_COEFFS = (1.0, 1.0, -1.0, 0.2)


def nonlinearity(u) -> np.ndarray:
    """x = 1 + u - u^2 + 0.2 u^3 of eq. (3.29), vectorised."""
    u = np.asarray(u, dtype=float)
    return X_COEFFS[0] + u * (X_COEFFS[1] + u * (X_COEFFS[2] + u * X_COEFFS[3]))


def _check_params(obj) -> None:
    for name in ("a", "b", "offset"):
        object.__setattr__(obj, name, float(finite_array(getattr(obj, name), name, ())))


@dataclass(frozen=True)
class HammersteinPlant:
    """The plant (3.29). State [y(t), x(t-1)]; ``step(state, command, dt)`` -> [y(t+1), x(t)].

    Discrete time: dt is accepted for the common vehicle-model signature and not used.
    """

    a: float = 0.5
    b: float = 0.1
    offset: float = 0.0

    def __post_init__(self) -> None:
        _check_params(self)

    def step(self, state, command, dt: float) -> np.ndarray:
        s = finite_array(state, "state", (2,))
        c = finite_array(command, "command")
        if c.size != 1:
            raise InvalidInputError(f"command: shape {c.shape} given; one input u(t) expected")
        x_t = float(nonlinearity(c.ravel()[0]))
        # thesis eq. (3.29): y(t+1) = a y(t) + x(t) + b x(t-1) (+ offset)
        y_next = self.a * s[0] + x_t + self.b * s[1] + self.offset
        return np.array([y_next, x_t])

    def umodel(self) -> HammersteinUModel:
        """The U-model (3.30) of this plant, as the controller would use it."""
        return HammersteinUModel(a=self.a, b=self.b, offset=self.offset)


@dataclass(frozen=True)
class HammersteinUModel:
    """U-model (3.30) of the plant (3.29): lambda_0 = a y(t) + 1 + offset + b x(t-1), 1, -1, 0.2.

    ``coefficients([y(t)], [u(t-1)])``; x(t-1) is computed from the previous input.
    """

    a: float = 0.5
    b: float = 0.1
    offset: float = 0.0
    n_y: ClassVar[int] = 1  # uses y(t)
    n_u: ClassVar[int] = 1  # uses u(t-1), for x(t-1)

    def __post_init__(self) -> None:
        _check_params(self)

    def coefficients(self, y_past, u_past) -> np.ndarray:
        y = finite_array(y_past, "y_past")
        u = finite_array(u_past, "u_past")
        lam0 = self.a * y[..., 0] + X_COEFFS[0] + self.offset + self.b * nonlinearity(u[..., 0])
        lam = np.broadcast_to(np.asarray(X_COEFFS[1:]), (*np.shape(lam0), 3))
        return np.concatenate([np.asarray(lam0)[..., None], lam], axis=-1)


@dataclass(frozen=True, eq=False)
class HammersteinRun:
    """One simulated run. Index t = 0 .. n (n = len(w)).

    w, u, x, case: (n,) reference w(t), command u(t), x(t) and root case at step t.
    y, U, y_linear: (n+1,) plant output y(t), desired output U(t) of the law (U(0) = 0), and
    the linear response T/A_c to the same w from rest.
    """

    w: np.ndarray
    u: np.ndarray
    x: np.ndarray
    case: np.ndarray
    y: np.ndarray
    U: np.ndarray
    y_linear: np.ndarray
    coeffs: np.ndarray  # (n, 4): the lambda vector used at each step


def thesis_design() -> PolePlacementDesign:
    """The design of (3.24)-(3.27)."""
    return diophantine(THESIS_A_C, r=THESIS_R)


def unit_step(n_steps: int = 60) -> np.ndarray:
    """w(t) = 1 for t = 0 .. n_steps-1 (the plant starts at rest at t = 0)."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
        raise InvalidInputError(f"n_steps: {n_steps!r} given; a positive integer expected")
    return np.ones(n_steps)


def simulate(
    w=None,
    *,
    plant: HammersteinPlant | None = None,
    umodel: HammersteinUModel | None = None,
    design: PolePlacementDesign | None = None,
    method: str = "auto",
    u_min: float = -np.inf,
    u_max: float = np.inf,
) -> HammersteinRun:
    """Run the loop: law (3.28) -> U-model (3.30) -> root (2.7) -> plant (3.29).

    w: reference, (n,) (default: a 60-sample unit step). plant: the true plant (default
    nominal); umodel: what the controller believes (default: the plant's own U-model);
    design: default ``thesis_design()``. Starts at rest at zero: y(0) = 0, u(-1) = 0,
    x(-1) = x(u(-1)) = 1.
    """
    w_arr = unit_step() if w is None else finite_array(w, "w", (None,))
    if w_arr.size < 1:
        raise InvalidInputError("w: empty; give at least one reference sample")
    plant = HammersteinPlant() if plant is None else plant
    umodel = plant.umodel() if umodel is None else umodel
    design = thesis_design() if design is None else design
    ctrl = UModelPolePlacement(design, umodel, u_min=u_min, u_max=u_max, method=method)

    n = w_arr.size
    y, U = np.zeros(n + 1), np.zeros(n + 1)
    u, x, case = np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int8)
    coeffs = np.zeros((n, 4))
    state = np.array([0.0, float(nonlinearity(0.0))])  # y(0) = 0, x(-1) = x(u(-1) = 0)
    for t in range(n):
        u[t] = ctrl.step(state[:1], w_arr[t], 1.0)[0]
        info = ctrl.last
        U[t + 1], case[t], coeffs[t] = info.U_desired, int(info.solution.case), info.coeffs
        state = plant.step(state, u[t], 1.0)
        y[t + 1], x[t] = state[0], state[1]
    # The linear model y = T / A_c w (thesis eq. 2.6), from rest, independent of the loop:
    # T q^-n / (q^-n A_c) in lfilter's delay form.
    b = np.zeros(design.order + 1)
    b[-1] = design.T[0]
    y_linear = lfilter(b, design.A_c, np.concatenate([w_arr, [0.0]]))
    return HammersteinRun(w=w_arr, u=u, x=x, case=case, y=y, U=U, y_linear=y_linear, coeffs=coeffs)


def overshoot_percent(y: np.ndarray, final: float) -> float:
    """Step overshoot (max y - final) / |final| in percent (0 if y never exceeds final)."""
    return float(max(np.max(y) - final, 0.0) / abs(final) * 100.0)


def newton_agreement(run: HammersteinRun) -> float:
    """max |u_Newton - u| over the run, u_Newton = eq. (2.8) alone started at u(t-1).

    docs/thesis.md §2.1: Newton from the previous input picks the same root as the nearest-root
    rule on this plant.
    """
    u_prev = np.concatenate([[0.0], run.u[:-1]])
    u_newton, converged = newton_raphson(run.coeffs, run.U[1:], u_prev)
    if not np.all(converged):
        return float("inf")
    return float(np.max(np.abs(u_newton - run.u)))


def report_rows() -> list[ReportRow]:
    """The reproduced numbers of thesis ch. 3 (3.24-3.30) against docs/thesis.md §3.3."""
    design = thesis_design()
    run = simulate(unit_step(60))
    r_roots = np.sort(design.r_roots.real)[::-1]
    poles = design.a_c_roots
    p_upper = poles[np.argmax(poles.imag)]
    a_c_spec = a_c_from_poles(second_order_poles(1.0, 0.7, 0.5))
    exact = bool(np.all(run.case == RootCase.CLOSED_FORM))
    return [
        ReportRow(SECTION, "T = A_c(1) (3.25)", "0.1761", 0.1761, float(design.T[0]), 1e-12),
        ReportRow(SECTION, "s0 (3.27)", "-0.4205", -0.4205, float(design.S[0]), 1e-12),
        ReportRow(SECTION, "s1 (3.27)", "0.4876", 0.4876, float(design.S[1]), 1e-12),
        ReportRow(
            SECTION,
            "R root 1 (r1 = -0.9, r2 = 0.009)",
            "0.89 (rounded)",
            0.8899,
            float(r_roots[0]),
            1e-4,
            "text rounds R to (q - 0.89)(q - 0.01)",
        ),
        ReportRow(
            SECTION,
            "R root 2 (r1 = -0.9, r2 = 0.009)",
            "0.01 (rounded)",
            0.0101,
            float(r_roots[1]),
            1e-4,
            "text rounds R to (q - 0.89)(q - 0.01)",
        ),
        ReportRow(
            SECTION,
            "A_c pole, real part (3.24)",
            "-0.6603",
            0.66025,
            float(p_upper.real),
            5e-5,
            "printed minus sign is a typo: A_c = q^2 - 1.3205 q + 0.4966 has poles +0.66025 "
            "+/- 0.24631j",
        ),
        ReportRow(
            SECTION,
            "A_c pole, imaginary part (3.24)",
            "0.2463",
            0.24631,
            float(p_upper.imag),
            5e-5,
        ),
        ReportRow(
            SECTION,
            "A_c a1 from wn = 1 rad/s, zeta = 0.7",
            "-1.3205",
            -1.3205,
            float(a_c_spec[1]),
            1e-4,
            "sample time not stated in the thesis; Ts = 0.5 s reproduces the printed A_c",
        ),
        ReportRow(
            SECTION,
            "A_c a2 from wn = 1 rad/s, zeta = 0.7",
            "0.4966",
            0.4966,
            float(a_c_spec[2]),
            1e-4,
        ),
        ReportRow(
            SECTION,
            "max |y - U|, unit step, 60 samples",
            "0 (claimed)",
            0.0,
            float(np.max(np.abs(run.y - run.U))),
            1e-12,
            "closed-form cubic root nearest u(t-1) every step"
            if exact
            else "some steps were not exact roots",
        ),
        ReportRow(
            SECTION,
            "max |y - 0.1761/A_c w|, unit step",
            "0 (claimed)",
            0.0,
            float(np.max(np.abs(run.y - run.y_linear))),
            1e-10,
        ),
        ReportRow(
            SECTION,
            "step overshoot of y, %",
            "not printed",
            4.70,
            overshoot_percent(run.y, float(run.w[-1])),
            0.01,
            f"nonlinear loop peaks at sample {int(np.argmax(run.y))}, the linear model at "
            f"sample {int(np.argmax(run.y_linear))}",
        ),
        ReportRow(
            SECTION,
            "max |u Newton (2.8) from u(t-1) - u nearest root|",
            "not printed",
            0.0,
            newton_agreement(run),
            1e-12,
        ),
    ]
