"""Thesis ch. 6: the inverted pendulum on a cart under U-state-space control.

State x = [x, v, phi, omega]: cart position (m), cart velocity (m/s), pendulum angle from
upright (rad; the thesis's Phi, theta = pi + Phi as in eq. (6.9)) and its rate (rad/s). One
input, the force on the cart u (N). Parameters: thesis Table 6.2.

Linear design (section 6.3): the linearised model (6.11)/(6.21) is Euler-discretised at
Ts = 0.01 s (eq. (6.22)) and an LQR gain with Q = diag(1, 0, 1, 0), R = 1 gives A_d (6.23).
Corrections (docs/thesis.md §6.1):

- The printed A3 = -0.9091 in (6.21) is a typo for -m l b / p = -0.4545 (p = I(M+m) + M m l^2).
  The printed A_d of (6.23) was computed *with* the typo, from the 4-decimal matrix (6.21) as
  printed, so :func:`lqr_design` has a ``"printed"`` variant that reproduces it
  (K = [-0.9398, -1.9014, 18.8303, 3.4940], A_d to 5e-5); the ``"corrected"`` variant (Table
  6.2, correct A3) gives K = [-0.9398, -1.5812, 18.1993, 3.3660].
- The printed discrete B of (6.22) is the continuous B; the discrete one is
  Ts B = [0, 0.0182, 0, 0.0455] (which is the printed B_d of (6.23)).

Nonlinear design (section 6.4): the printed (6.30)-(6.36) invert two rows with "two inputs
u1, u2"; the pendulum has one force, so that cannot be built. We derive the discrete model
from the equations of motion (6.8) (the printed (6.27) has theta^2 where theta-dot^2 belongs)
and invert ONE row. Row 2 (cart velocity) is the default because its lambda1 =
Ts (I + m l^2) / D(phi), with D = (M+m)(I+m l^2) - (m l cos phi)^2 > 0, never vanishes: the
inversion is defined at every angle, and it is the row the thesis inverts in the linear case
(eq. (6.24), lambda12 = 0.0182). Row 4 (pendulum rate) also works near upright, but its
lambda1 = Ts m l cos(phi) / D is zero at phi = +/- 90 deg and the force grows as 1/cos(phi).

Set point: the cart should go to 0.2 m. The thesis form x_d = A_d x + B_d r leaves the cart
at r / K[0] = -0.2128 m (B_d r is not a reference pre-gain; docs/thesis.md §6.3 has -0.2137, which
is the trough of the row-4 run with the printed design, at t = 5.56 s; the thesis says the
final position "is not near the desired location (0.2)"). The
tracking form x_d = x_ref + A_d (x - x_ref), x_ref = [0.2, 0, 0, 0], ends at 0.2 m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.methods.design import LinearDesign, lqr
from uautopilot.methods.discretise import euler
from uautopilot.methods.ustatespace import DesiredForm, UStateSpaceController, UStateSpaceModel
from uautopilot.thesis.report import ReportRow

__all__ = [
    "A3_PRINTED",
    "A_PRINTED",
    "B_PRINTED",
    "TABLE_6_2",
    "TS",
    "PendulumParams",
    "PendulumRun",
    "Q",
    "R",
    "linear_model",
    "lqr_design",
    "nonlinear_derivative",
    "nonlinear_model",
    "nonlinear_step",
    "report_rows",
    "simulate_linear",
    "simulate_nonlinear",
]


@dataclass(frozen=True)
class PendulumParams:
    """Inverted pendulum on a cart, SI units (thesis Table 6.2)."""

    pendulum_mass_kg: float = 0.2  # m
    cart_mass_kg: float = 0.5  # M
    com_length_m: float = 0.3  # l, pivot to pendulum centre of mass
    inertia_kg_m2: float = 0.006  # I, about the centre of mass
    friction_n_s_per_m: float = 0.1  # b, cart friction
    gravity_m_s2: float = 9.81  # g

    @property
    def p(self) -> float:
        """p = I (M + m) + M m l^2, the denominator of (6.11)."""
        m, M, l, I = (
            self.pendulum_mass_kg,
            self.cart_mass_kg,
            self.com_length_m,
            self.inertia_kg_m2,
        )
        return I * (M + m) + M * m * l**2


#: Thesis Table 6.2.
TABLE_6_2 = PendulumParams()
#: Sample time of (6.22), s.
TS = 0.01
#: LQR weights that reproduce (6.23) (docs/thesis.md §6.1).
Q = np.diag([1.0, 0.0, 1.0, 0.0])
R = np.array([[1.0]])
#: The printed (typo) value of A3 in (6.21); the correct one is -m l b / p = -0.4545.
A3_PRINTED = -0.9091
#: The continuous model (6.21) as printed (4 decimals, with the A3 typo).
A_PRINTED = np.array(
    [[0, 1, 0, 0], [0, -0.1818, 2.6755, 0], [0, 0, 0, 1], [0, A3_PRINTED, 31.2136, 0]],
    dtype=float,
)
B_PRINTED = np.array([[0.0], [1.8182], [0.0], [4.5455]])
#: The printed A_d of (6.23).
A_D_PRINTED = np.array(
    [
        [1.0, 0.01, 0.0, 0.0],
        [0.0171, 1.0328, -0.3156, -0.0635],
        [0.0, 0.0, 1.0, 0.01],
        [0.0427, 0.0773, -0.5438, 0.8412],
    ]
)
#: Cart reference of section 6.4 (m).
CART_REFERENCE_M = 0.2

STATE_NAMES = ("x", "v", "phi", "omega")
Row = Literal[1, 3]
Variant = Literal["printed", "corrected"]


def linear_model(params: PendulumParams = TABLE_6_2) -> tuple[np.ndarray, np.ndarray]:
    """Continuous linearised model (A, B) of thesis eqs. (6.11), (6.20) from ``params``.

    A3 = -m l b / p (the printed -0.9091 of (6.21) is a typo); see :data:`A_PRINTED` for the
    matrix as printed.
    """
    m, M = params.pendulum_mass_kg, params.cart_mass_kg
    l, I = params.com_length_m, params.inertia_kg_m2
    b, g, p = params.friction_n_s_per_m, params.gravity_m_s2, params.p
    a1 = -(I + m * l**2) * b / p
    a2 = m**2 * g * l**2 / p
    a3 = -m * l * b / p
    a4 = m * g * l * (M + m) / p
    b1 = (I + m * l**2) / p
    b2 = m * l / p
    A = np.array([[0, 1, 0, 0], [0, a1, a2, 0], [0, 0, 0, 1], [0, a3, a4, 0]], dtype=float)
    B = np.array([[0.0], [b1], [0.0], [b2]])
    return A, B


def lqr_design(variant: Variant = "corrected") -> LinearDesign:
    """dlqr on (I + Ts A, Ts B) with Q = diag(1, 0, 1, 0), R = 1 (thesis (6.22)-(6.23)).

    ``"printed"``: A, B as printed in (6.21) (with the A3 typo), which reproduces the printed
    A_d (6.23) to 5e-5. ``"corrected"``: A, B from Table 6.2 (:func:`linear_model`).
    """
    if variant == "printed":
        A, B = A_PRINTED, B_PRINTED
    elif variant == "corrected":
        A, B = linear_model(TABLE_6_2)
    else:
        raise InvalidInputError(f"variant: {variant!r} given, 'printed' or 'corrected' expected")
    G, H = euler(A, B, TS)  # thesis eq. (6.22); the printed discrete B must be Ts B
    return lqr(G, H, Q, R, dt=TS)


def _accelerations(x: np.ndarray, u: float, params: PendulumParams) -> tuple[float, float, float]:
    """Return (x_ddot at u, phi_ddot at u, D) from eq. (6.8) with theta = pi + phi (6.9).

    (6.8) in phi: (I + m l^2) phi'' - m g l sin phi = m l x'' cos phi,
                  (M + m) x'' + b x' - m l phi'' cos phi + m l phi'^2 sin phi = u,
    solved for (x'', phi'') with D = (M + m)(I + m l^2) - (m l cos phi)^2 > 0.
    """
    m, M = params.pendulum_mass_kg, params.cart_mass_kg
    l, I = params.com_length_m, params.inertia_kg_m2
    b, g = params.friction_n_s_per_m, params.gravity_m_s2
    _, v, phi, omega = x
    s, c = np.sin(phi), np.cos(phi)
    j = I + m * l**2
    d = (M + m) * j - (m * l * c) ** 2
    force = u - b * v - m * l * omega**2 * s
    x_dd = (j * force + m * l * c * m * g * l * s) / d
    phi_dd = (m * l * c * force + (M + m) * m * g * l * s) / d
    return float(x_dd), float(phi_dd), float(d)


def nonlinear_derivative(x, u: float, params: PendulumParams = TABLE_6_2) -> np.ndarray:
    """dx/dt of the nonlinear pendulum (6.8): [v, x'', omega, phi'']."""
    state = np.asarray(x, dtype=float)
    x_dd, phi_dd, _ = _accelerations(state, u, params)
    return np.array([state[1], x_dd, state[3], phi_dd])


def nonlinear_step(
    x,
    u: float,
    params: PendulumParams = TABLE_6_2,
    dt: float = TS,
    method: Literal["euler", "rk4"] = "euler",
) -> np.ndarray:
    """One sample of the nonlinear pendulum with the force u held.

    "euler" is the thesis's discretisation (6.29), x(k+1) = x(k) + Ts f(x, u), and is the very
    model :func:`nonlinear_model` inverts; "rk4" integrates the continuous plant more
    accurately (the inversion is then exact only to O(Ts^2)).
    """
    state = np.asarray(x, dtype=float)
    if method == "euler":
        return state + dt * nonlinear_derivative(state, u, params)
    if method == "rk4":
        k1 = nonlinear_derivative(state, u, params)
        k2 = nonlinear_derivative(state + 0.5 * dt * k1, u, params)
        k3 = nonlinear_derivative(state + 0.5 * dt * k2, u, params)
        k4 = nonlinear_derivative(state + dt * k3, u, params)
        return state + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    raise InvalidInputError(f"method: {method!r} given, 'euler' or 'rk4' expected")


def nonlinear_model(row: Row = 1, params: PendulumParams = TABLE_6_2) -> UStateSpaceModel:
    """U-state-space row of the Euler-discretised nonlinear pendulum, affine in the force.

    row 1 (v):     v(k+1)     = v + Ts x''(x, 0)     + Ts (I + m l^2) / D  u
    row 3 (omega): omega(k+1) = omega + Ts phi''(x, 0) + Ts m l cos(phi) / D u
    (0-based indices; the thesis's x2 and x4). See the module docstring for the choice.
    """
    if row not in (1, 3):
        raise InvalidInputError(f"row: {row!r} given; the force acts on rows 1 (v) or 3 (omega)")
    m, l, I = params.pendulum_mass_kg, params.com_length_m, params.inertia_kg_m2

    def lambda0(x: np.ndarray) -> np.ndarray:
        x_dd, phi_dd, _ = _accelerations(x, 0.0, params)
        return np.array([x[row] + TS * (x_dd if row == 1 else phi_dd)])

    def lambda1(x: np.ndarray) -> np.ndarray:
        _, _, d = _accelerations(x, 0.0, params)
        gain = (I + m * l**2) / d if row == 1 else m * l * np.cos(x[2]) / d
        return np.array([[TS * gain]])

    return UStateSpaceModel(
        n_states=4,
        n_inputs=1,
        rows=(row,),
        lambda0=lambda0,
        lambda1=lambda1,
        state_names=STATE_NAMES,
    )


def linear_u_model(design: LinearDesign, row: Row = 1) -> UStateSpaceModel:
    """Row ``row`` of the discrete linear model x(k+1) = G x + H u (thesis eq. (6.24))."""
    assert design.G is not None and design.H is not None
    g_row, h_row = design.G[row : row + 1].copy(), design.H[row : row + 1].copy()
    return UStateSpaceModel(
        n_states=4,
        n_inputs=1,
        rows=(row,),
        lambda0=lambda x: g_row @ x,
        lambda1=lambda x: h_row,
        state_names=STATE_NAMES,
    )


@dataclass(frozen=True, eq=False)
class PendulumRun:
    """t (N+1,) s; x (N+1, 4) states; u (N,) force, N; x_d (N, 4) desired next states;
    u_state_feedback (N,) -K (x - x_ref) (tracking) or -K x + r (thesis form), for comparison."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    x_d: np.ndarray
    u_state_feedback: np.ndarray


def _setpoint(form: DesiredForm, reference: float) -> np.ndarray:
    if form == "tracking":
        return np.array([reference, 0.0, 0.0, 0.0])
    return np.array([reference])


def _run(ctrl: UStateSpaceController, plant, x0, form: DesiredForm, reference: float, n: int):
    design = ctrl.design
    assert design.K is not None
    w = _setpoint(form, reference)
    x = np.array(x0, dtype=float)
    xs, us, xds, ufb = [x.copy()], [], [], []
    for _ in range(n):
        u = float(ctrl.step(x, w, TS)[0])
        assert ctrl.last is not None
        xds.append(np.array(ctrl.last.x_d))
        if form == "tracking":
            ufb.append(float(-(design.K @ (x - w))[0]))
        else:
            ufb.append(float(-(design.K @ x)[0] + reference))
        us.append(u)
        x = plant(x, u)
        xs.append(x.copy())
    t = TS * np.arange(n + 1)
    return PendulumRun(t, np.array(xs), np.array(us), np.array(xds), np.array(ufb))


def simulate_linear(
    form: DesiredForm = "tracking",
    *,
    reference: float = CART_REFERENCE_M,
    n_steps: int = 1500,
    x0=(0.0, 0.0, 0.0, 0.0),
    variant: Variant = "printed",
    row: Row = 1,
) -> PendulumRun:
    """Section 6.3: the discrete linear model (6.22) with its design (6.23), one row inverted.

    By default the thesis's own model and design (``variant="printed"``). On a linear model
    the inversion equals state feedback: ``u`` equals ``u_state_feedback`` to rounding.
    """
    design = lqr_design(variant)
    assert design.G is not None and design.H is not None
    G, H = design.G, design.H
    ctrl = UStateSpaceController(linear_u_model(design, row), design, form=form)
    return _run(ctrl, lambda x, u: G @ x + H[:, 0] * u, x0, form, reference, n_steps)


def simulate_nonlinear(
    form: DesiredForm = "tracking",
    *,
    reference: float = CART_REFERENCE_M,
    n_steps: int = 3000,
    x0=(0.0, 0.0, 0.0, 0.0),
    variant: Variant = "corrected",
    row: Row = 1,
    integrator: Literal["euler", "rk4"] = "euler",
) -> PendulumRun:
    """Section 6.4: the nonlinear pendulum, one force, one row inverted, cart to ``reference``.

    ``variant="printed"`` uses the thesis's design (6.34) (= (6.23)); the default uses the
    design on the corrected linear model. ``integrator`` selects the plant simulation (see
    :func:`nonlinear_step`).
    """
    design = lqr_design(variant)
    ctrl = UStateSpaceController(nonlinear_model(row), design, form=form)
    return _run(
        ctrl,
        lambda x, u: nonlinear_step(x, u, TABLE_6_2, TS, integrator),
        x0,
        form,
        reference,
        n_steps,
    )


K_PRINTED_DESIGN = (-0.9398, -1.9014, 18.8303, 3.4940)
K_CORRECTED_DESIGN = (-0.9398, -1.5812, 18.1993, 3.3660)


def report_rows() -> list[ReportRow]:
    """Reproduced numbers of ch. 6 (docs/thesis.md §6)."""
    s = "ch6 pendulum"
    A, _ = linear_model()
    printed = lqr_design("printed")
    corrected = lqr_design("corrected")
    assert printed.K is not None and corrected.K is not None and printed.H is not None
    assert printed.G is not None
    rows = [
        ReportRow(s, "A3 = -m l b / p", "-0.9091", -0.4545, float(A[3, 1]), 1e-4, "printed typo"),
        ReportRow(
            s,
            "discrete B[1] = Ts B1",
            "1.8182",
            0.0182,
            float(corrected.H[1, 0]),
            5e-5,
            "(6.22) prints the continuous B",
        ),
        ReportRow(
            s,
            "discrete B[3] = Ts B2",
            "4.5455",
            0.0455,
            float(corrected.H[3, 0]),
            5e-5,
            "(6.22) prints the continuous B",
        ),
    ]
    eig_g = np.sort(np.abs(np.linalg.eigvals(printed.G)))
    for printed_value, value in zip(("0.9437", "0.9990", "1.0555"), eig_g[[0, 1, 3]], strict=True):
        rows.append(
            ReportRow(
                s,
                f"|eig(G)| of (6.22), {printed_value}",
                printed_value,
                float(printed_value),
                float(value),
                1e-4,
                "G = I + Ts A with A as printed in (6.21)",
            )
        )
    for i in range(4):
        rows.append(
            ReportRow(
                s,
                f"K[{i}] of (6.23), from (6.21) as printed",
                "not printed",
                K_PRINTED_DESIGN[i],
                float(printed.K[0, i]),
                1e-4,
                "dlqr, Q = diag(1, 0, 1, 0), R = 1",
            )
        )
    for i in range(4):
        rows.append(
            ReportRow(
                s,
                f"K[{i}], corrected A3",
                "-",
                K_CORRECTED_DESIGN[i],
                float(corrected.K[0, i]),
                1e-4,
            )
        )
    rows.append(
        ReportRow(
            s,
            "max |A_d - printed A_d (6.23)|",
            "A_d (6.23)",
            0.0,
            float(np.max(np.abs(printed.A_d - A_D_PRINTED))),
            5e-5,
        )
    )
    lin = simulate_linear("tracking")
    rows.append(
        ReportRow(
            s,
            "linear: max |u - (-K (x - x_ref))|",
            "(6.25)",
            0.0,
            float(np.max(np.abs(lin.u - lin.u_state_feedback))),
            1e-12,
            "row 2 inverted on (6.22): U-state-space = state feedback",
        )
    )
    track = simulate_nonlinear("tracking")
    rows.append(
        ReportRow(
            s,
            "nonlinear: cart at 30 s, tracking form",
            "not near 0.2",
            CART_REFERENCE_M,
            float(track.x[-1, 0]),
            1e-6,
            "one force, row 2 (v) inverted, x_d = x_ref + A_d (x - x_ref)",
        )
    )
    thesis = simulate_nonlinear("thesis", variant="printed")
    rows.append(
        ReportRow(
            s,
            "nonlinear: cart at 30 s, thesis form B_d r",
            "not near 0.2",
            -0.2137,
            float(thesis.x[-1, 0]),
            1e-3,
            "design (6.34); settles at r / K[0] = -0.2128: B_d r is no pre-gain",
        )
    )
    return rows
