"""Thesis ch. 4 case III: the linearised F-16 longitudinal model under U-state-space control.

Straight and level flight at 502 ft/s, x_cg = 0.3 c-bar (Stevens and Lewis, 2003; thesis
Table 4.1). State x = [delta V_T, delta alpha, delta theta, delta q] (the thesis's units: ft/s
and the printed angle units), one input, the elevator. The printed discrete model (eq. (4.44))
and the printed LQR gain K are used as given; the desired loop is A_d = G - H K (eq. (4.45)),
and row 2 (angle of attack) is inverted (eqs. (4.47), (4.48)).

Corrections to the printed text (docs/thesis.md §4.3):

- The printed lambda1 = 1 of eq. (4.47) is a typo: row 2 of x(k+1) = G x + H u has
  lambda0 = G[1] x = 0.893 x2 + 0.0799 x4 and lambda1 = H[1] = -0.045. With that lambda1
  the loop is exactly A_d and the command equals u = -K x.
- eig(G) = 0.998, 1.000, 0.8768 +/- 0.1318j (the printed "-0.8768" sign is a typo).
- The printed G is a 0.1 s discretisation, not the stated 0.01 s: G[0, 2] = -3.2137 is about
  -g T with g = 32.174 ft/s^2 and T = 0.1 s. We therefore give the design dt = 0.1 s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uautopilot.methods.design import LinearDesign, from_gain
from uautopilot.methods.ustatespace import UStateSpaceController, UStateSpaceModel
from uautopilot.thesis.report import ReportRow

__all__ = [
    "A_D_PRINTED",
    "DT",
    "X0",
    "F16Run",
    "G",
    "H",
    "K",
    "controller",
    "desired_loop",
    "model",
    "plant_step",
    "report_rows",
    "simulate",
]

#: Printed discrete state matrix, thesis eq. (4.44).
G = np.array(
    [
        [0.998, 0.7654, -3.2137, -0.1809],
        [0.0, 0.893, 0.0, 0.0799],
        [0.0, -0.0115, 1.0, 0.093],
        [0.0, -0.2207, 0.0, 0.8606],
    ]
)
#: Printed discrete input matrix, thesis eq. (4.44).
H = np.array([[-0.0422], [-0.045], [0.0155], [0.0055]])
#: Printed LQR gain (thesis text before eq. (4.45)); u = -K x.
K = np.array([[-1.0745, -4.373, 16.8521, 3.1182]])
#: Printed desired closed loop, thesis eq. (4.45) (4 decimals).
A_D_PRINTED = np.array(
    [
        [0.9527, 0.5808, -2.5027, -0.0492],
        [-0.0484, 0.6962, 0.7586, 0.2204],
        [0.0166, 0.0563, 0.7389, 0.0447],
        [0.0059, -0.1968, -0.0922, 0.8436],
    ]
)
#: Initial state of the simulation (thesis text before eq. (4.47)).
X0 = (0.0, 12.0, 0.0, 0.0)
#: Sample time of the printed G: 0.1 s (the text's 0.01 s is inconsistent with G[0, 2]).
DT = 0.1
#: Standard gravity in ft/s^2 (the model is in feet), to check G[0, 2] ~ -g T.
G_FT_S2 = 32.174
#: The inverted row: angle of attack (0-based index 1, the thesis's x2).
ALPHA_ROW = 1

STATE_NAMES = ("delta_V", "delta_alpha", "delta_theta", "delta_q")


def desired_loop() -> LinearDesign:
    """A_d = G - H K with the printed G, H, K (thesis eq. (4.45)), dt = 0.1 s."""
    return from_gain(G, H, K, dt=DT)


def plant_step(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The linear model x(k+1) = G x(k) + H u(k) (thesis eq. (4.44))."""
    return G @ x + H @ np.atleast_1d(u)


def model() -> UStateSpaceModel:
    """Row 2 (alpha) of the linear model: lambda0 = G[1] x, lambda1 = H[1] = -0.045.

    The thesis prints lambda1 = 1 in eq. (4.47): a typo (docs/thesis.md §4.3), with 1 the loop
    would not be A_d.
    """
    return UStateSpaceModel(
        n_states=4,
        n_inputs=1,
        rows=(ALPHA_ROW,),
        lambda0=lambda x: G[ALPHA_ROW : ALPHA_ROW + 1] @ x,
        lambda1=lambda x: H[ALPHA_ROW : ALPHA_ROW + 1],
        state_names=STATE_NAMES,
    )


def controller() -> UStateSpaceController:
    """U-state-space controller of case III (thesis form, setpoint w = [0])."""
    return UStateSpaceController(model(), desired_loop(), form="thesis")


@dataclass(frozen=True, eq=False)
class F16Run:
    """x (N+1, 4) states; u (N,) U-state-space commands; u_state_feedback (N,) -K x(k)."""

    x: np.ndarray
    u: np.ndarray
    u_state_feedback: np.ndarray


def simulate(n_steps: int = 100, x0=X0) -> F16Run:
    """Regulate the linear F-16 from ``x0`` with the U-state-space controller (eq. (4.48))."""
    ctrl = controller()
    x = np.array(x0, dtype=float)
    xs, us, ufb = [x.copy()], [], []
    for _ in range(n_steps):
        u = ctrl.step(x, np.zeros(1), DT)
        ufb.append(float(-(K @ x)[0]))
        us.append(float(u[0]))
        x = plant_step(x, u)
        xs.append(x.copy())
    return F16Run(x=np.array(xs), u=np.array(us), u_state_feedback=np.array(ufb))


def _eig_pairs(values: np.ndarray) -> tuple[float, float]:
    """|eig| of the two conjugate pairs of A_d, ascending."""
    mags = np.sort(np.abs(values))
    return float(mags[0]), float(mags[-1])


def report_rows() -> list[ReportRow]:
    """Reproduced numbers of ch. 4 case III (docs/thesis.md §4.3)."""
    s = "ch4 F-16 case III"
    design = desired_loop()
    small, large = _eig_pairs(design.poles)
    eig_g = np.linalg.eigvals(G)
    real = np.sort(eig_g[np.abs(eig_g.imag) < 1e-12].real)
    pair = eig_g[eig_g.imag > 1e-12][0]
    run = simulate()
    loop_error = float(np.max(np.abs(run.x[1:] - run.x[:-1] @ design.A_d.T)))
    return [
        ReportRow(
            s,
            "max |G - H K - printed A_d|",
            "A_d (4.45)",
            0.0,
            float(np.max(np.abs(design.A_d - A_D_PRINTED))),
            1e-3,
            "printed G, H, K of (4.44)-(4.45)",
        ),
        ReportRow(s, "|eig(A_d)|, fast pair", "-", 0.7455, small, 1e-4),
        ReportRow(s, "|eig(A_d)|, slow pair", "-", 0.9116, large, 1e-4),
        ReportRow(s, "eig(G) real 1", "-", 0.998, float(real[0]), 1e-4),
        ReportRow(s, "eig(G) real 2", "-", 1.0, float(real[1]), 1e-4),
        ReportRow(
            s,
            "eig(G) pair, real part",
            "-0.8768",
            0.8768,
            float(pair.real),
            1e-4,
            "the printed minus sign is a typo",
        ),
        ReportRow(s, "eig(G) pair, imaginary part", "0.1318", 0.1318, float(pair.imag), 1e-4),
        ReportRow(
            s,
            "lambda1 of the alpha row",
            "1",
            -0.045,
            float(H[ALPHA_ROW, 0]),
            1e-12,
            "lambda1 = H[1]; the printed 1 is a typo",
        ),
        ReportRow(
            s,
            "sample time implied by G[0,2] = -g T",
            "0.01",
            0.1,
            float(-G[0, 2] / G_FT_S2),
            1e-3,
            "g = 32.174 ft/s^2; the printed G is a 0.1 s discretisation",
        ),
        ReportRow(
            s,
            "max |u_U-state-space - (-K x)|",
            "(4.48)",
            0.0,
            float(np.max(np.abs(run.u - run.u_state_feedback))),
            1e-12,
            "100 steps from x0 = [0, 12, 0, 0]",
        ),
        ReportRow(
            s,
            "max |x(k+1) - A_d x(k)|",
            "(4.46)",
            0.0,
            loop_error,
            1e-12,
            "inverting the alpha row makes the whole loop A_d",
        ),
    ]
