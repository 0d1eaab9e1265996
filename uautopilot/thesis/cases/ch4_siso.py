"""Thesis ch. 4 case studies I and II: nonlinear SISO plants under U-state-space control.

Both plants are discrete-time with two states and one input; row 2 (x2) is affine in u and is
inverted so that x2(k+1) equals the desired x_d2(k+1) of the closed loop
A_c(q) = q^2 - 0.2 q + 0.3 (thesis eq. (4.35)), realised in the controllable canonical form
A_d = [[0, 1], [-0.3, 0.2]], B_d = [0, 1]' (eq. (4.38)). Start x(0) = [-0.5, -0.5], w = 0.

We follow the text, not the Appendix B listing (docs/thesis.md §4.2): the listing uses another
A_d (the ch. 3 polynomial 1.3205 / 0.4966), x1+ = 0.1 x1^2 + x2 in case I and x(0) = [1, 0.5]
in case II.

- Case I (eq. (4.37)):  x1+ = x1^2 + x2,  x2+ = x2 cos x1 + u;
  lambda0 = x2 cos x1, lambda1 = 1 (eq. (4.40)).
- Case II (eq. (4.42)): x1+ = -x1 + x2 + sin x1,  x2+ = x2 - x2 cos x1 + cos(2 x1) u;
  lambda0 = x2 - x2 cos x1, lambda1 = cos(2 x1) (eq. (4.43)), which is zero at
  x1 = +/- pi/4: there the input does not act on x2 and the inversion refuses
  (InversionError, reason "lambda1_zero").

What "overshoot" means in the thesis text ("x1 reaches the peak value ... with overshoot
0.12 / 0.16"): x1 starts at -0.5 and settles at its set point 0; the overshoot is the peak of
x1 past 0 on the other side, max_k x1(k) - 0, in the units of x1 (not a percentage). Samples
are numbered from 1 with x(0) as sample 1, as in the listing (``x1(1) = -0.5``). This gives
0.1125 (case I, sample 3) and 0.1538 (case II, sample 4), the values of docs/thesis.md §4.2. The
printed 0.12 and 0.16 look read off the figures; of the printed peak times (5 s, 4 s) only
case II's reproduces, and the settling times (13 s, 15 s) are not reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.methods.design import LinearDesign, companion
from uautopilot.methods.internal_dynamics import OperatingPoint
from uautopilot.methods.ustatespace import UStateSpaceController, UStateSpaceModel
from uautopilot.thesis.report import ReportRow

__all__ = [
    "CHARACTERISTIC_POLYNOMIAL",
    "X0",
    "CaseRun",
    "case_jacobians",
    "case_one_model",
    "case_one_step",
    "case_two_model",
    "case_two_step",
    "controller",
    "desired_loop",
    "overshoot",
    "report_rows",
    "simulate",
]

#: A_c(q) = q^2 - 0.2 q + 0.3, thesis eq. (4.35): poles 0.1 +/- 0.5385j.
CHARACTERISTIC_POLYNOMIAL = (1.0, -0.2, 0.3)
#: Initial state x(0) (thesis text after eq. (4.41)).
X0 = (-0.5, -0.5)
#: The plants are discrete-time maps; one sample is one time unit (the thesis's "s").
DT = 1.0

Case = Literal["I", "II"]


def desired_loop() -> LinearDesign:
    """A_d = [[0, 1], [-0.3, 0.2]], B_d = [0, 1]' (thesis eq. (4.38)), one sample per unit."""
    return companion(CHARACTERISTIC_POLYNOMIAL, dt=DT)


def case_one_step(x: np.ndarray, u: float) -> np.ndarray:
    """Case I plant, thesis eq. (4.37): x1+ = x1^2 + x2, x2+ = x2 cos x1 + u."""
    x1, x2 = x
    return np.array([x1**2 + x2, x2 * np.cos(x1) + u])


def case_two_step(x: np.ndarray, u: float) -> np.ndarray:
    """Case II plant, eq. (4.42): x1+ = -x1 + x2 + sin x1, x2+ = x2 - x2 cos x1 + cos(2 x1) u."""
    x1, x2 = x
    return np.array([-x1 + x2 + np.sin(x1), x2 - x2 * np.cos(x1) + np.cos(2.0 * x1) * u])


def case_one_model() -> UStateSpaceModel:
    """Row 2 of case I: lambda0 = x2 cos x1, lambda1 = 1 (thesis eq. (4.40))."""
    return UStateSpaceModel(
        n_states=2,
        n_inputs=1,
        rows=(1,),
        lambda0=lambda x: np.array([x[1] * np.cos(x[0])]),
        lambda1=lambda x: np.array([[1.0]]),
    )


def case_two_model() -> UStateSpaceModel:
    """Row 2 of case II: lambda0 = x2 - x2 cos x1, lambda1 = cos(2 x1) (thesis eq. (4.43))."""
    return UStateSpaceModel(
        n_states=2,
        n_inputs=1,
        rows=(1,),
        lambda0=lambda x: np.array([x[1] - x[1] * np.cos(x[0])]),
        lambda1=lambda x: np.array([[np.cos(2.0 * x[0])]]),
    )


def controller(case: Case) -> UStateSpaceController:
    """The U-state-space controller of case I or II in the thesis form (setpoint w = [0]).

    Its internal dynamics are checked on the plant linearised at the set point x = 0 (the
    companion design carries no model of row x1; docs/thesis.md §4.4)."""
    model = _pick(case)[0]
    return UStateSpaceController(
        model, desired_loop(), form="thesis", operating_points=(_origin(case),)
    )


def _origin(case: Case) -> OperatingPoint:
    return OperatingPoint("x = 0", *case_jacobians(case, 0.0, 0.0))


def case_jacobians(case: Case, x1: float, x2: float) -> tuple[np.ndarray, np.ndarray]:
    """(G, H) of case I (4.37) or II (4.42) at x = [x1, x2], u = 0, in closed form."""
    _pick(case)  # refuses anything but "I" and "II"
    if case == "I":  # x1+ = x1^2 + x2, x2+ = x2 cos x1 + u
        G = np.array([[2.0 * x1, 1.0], [-x2 * math.sin(x1), math.cos(x1)]])
        return G, np.array([[0.0], [1.0]])
    # x1+ = -x1 + x2 + sin x1, x2+ = x2 - x2 cos x1 + cos(2 x1) u
    G = np.array([[math.cos(x1) - 1.0, 1.0], [x2 * math.sin(x1), 1.0 - math.cos(x1)]])
    return G, np.array([[0.0], [math.cos(2.0 * x1)]])


def _pick(case: Case):
    if case == "I":
        return case_one_model(), case_one_step
    if case == "II":
        return case_two_model(), case_two_step
    raise InvalidInputError(f"case: {case!r} given, 'I' or 'II' expected")


@dataclass(frozen=True, eq=False)
class CaseRun:
    """A closed-loop run: x (N+1, 2) states x(0..N); x_d (N, 2) desired states x_d(1..N);
    u (N,) inputs u(0..N-1); lambda1 (N,) the inverted row's lambda1 at each step."""

    x: np.ndarray
    x_d: np.ndarray
    u: np.ndarray
    lambda1: np.ndarray


def simulate(case: Case, n_steps: int = 30, x0=X0) -> CaseRun:
    """Run case I or II for ``n_steps`` samples from ``x0`` (thesis form, w = 0)."""
    plant = _pick(case)[1]
    ctrl = controller(case)
    x = np.array(x0, dtype=float)
    xs, xds, us, l1s = [x.copy()], [], [], []
    for _ in range(n_steps):
        u = ctrl.step(x, np.zeros(1), DT)
        assert ctrl.last is not None
        xds.append(np.array(ctrl.last.x_d))
        l1s.append(float(ctrl.last.lambda1[0, 0]))
        x = plant(x, float(u[0]))
        us.append(float(u[0]))
        xs.append(x.copy())
    return CaseRun(x=np.array(xs), x_d=np.array(xds), u=np.array(us), lambda1=np.array(l1s))


def overshoot(run: CaseRun) -> tuple[float, int]:
    """(peak of x1 past its set point 0, 1-based sample number of the peak), see module doc."""
    k = int(np.argmax(run.x[:, 0]))
    return float(run.x[k, 0]), k + 1


def report_rows() -> list[ReportRow]:
    """Reproduced numbers of ch. 4 cases I and II (docs/thesis.md §4.2)."""
    rows: list[ReportRow] = []
    for case, section, printed, expected in (
        ("I", "ch4 case I", "0.12", 0.1125),
        ("II", "ch4 case II", "0.16", 0.154),
    ):
        run = simulate(case)
        peak, sample = overshoot(run)
        tracking = float(np.max(np.abs(run.x[1:, 1] - run.x_d[:, 1])))
        rows.append(
            ReportRow(
                section,
                "x1 overshoot (peak past set point 0)",
                printed,
                expected,
                peak,
                5e-4,
                f"max x1(k) from x(0) = [-0.5, -0.5], at sample {sample} (1-based); "
                "state units, not %",
            )
        )
        if case == "II":
            rows.append(
                ReportRow(section, "sample of x1 peak (1-based)", "4", 4.0, float(sample), 0.0)
            )
        rows.append(
            ReportRow(
                section,
                "max |x2(k+1) - x_d2(k+1)| (row-2 inversion)",
                "exact",
                0.0,
                tracking,
                1e-12,
                "eq. (4.41): the inverted row follows the desired state to machine precision",
            )
        )
    return rows
