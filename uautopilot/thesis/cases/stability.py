"""Thesis section 4.4 applied: zero dynamics, relative degree and linearisability of the
thesis's examples (ch. 4 cases I-III, the ch. 6 pendulum, the ch. 5 quadrotor single loop)
and of the project's quadrotor cascade (docs/thesis.md §4.4).

The thesis states the method and applies it to none of its examples; the rows of
:func:`report_rows` check the statements it makes, on its own examples:

- "the poles of the zero dynamics are exactly the zeroes of the system" (linear plants):
  case III's alpha row against python-control's transmission zeros;
- the lemma (U-state-space form iff some z1(x) has relative degree n): y = x1 of cases I, II;
- Theorem 4.1 on a linear plant reduces to controllability: the linearised pendulum (6.21);
- Theorem 4.1 as printed (condition (i) only) would call the nonlinear pendulum (6.8)
  linearisable; with the involutivity condition it is not (a correction);
- "if some of these poles are non-minimum phase, the designed closed loop will be unstable":
  true for desired rows that depend on the output only, not for the U-state-space full-state
  designs: the pendulum's inverted cart-velocity row has unstable zero dynamics (with the
  cart held still the pendulum is one on a fixed pivot: 1 + Ts sqrt(m g l / (I + m l^2)))
  and the loop is stable.

The reports (:func:`reports`) hold the rest, named by operating point; nothing here changes
a controller.
"""

from __future__ import annotations

import itertools
import math

import control
import numpy as np

from uautopilot.methods.design import LinearDesign
from uautopilot.methods.internal_dynamics import (
    DesignCheck,
    OperatingPoint,
    check_design,
    check_operating_points,
)
from uautopilot.methods.jacobian import discrete_jacobians
from uautopilot.methods.linearisability import (
    LinearisabilityReport,
    discrete_relative_degree,
    input_state_linearisability,
)
from uautopilot.methods.zero_dynamics import selector, zero_dynamics
from uautopilot.thesis.cases import ch4_siso, f16_case3, pendulum
from uautopilot.thesis.report import ReportRow

__all__ = [
    "CH4_REGION",
    "PENDULUM_REGION",
    "cascade_check",
    "case_check",
    "case_three_check",
    "case_three_zero_error",
    "pendulum_check",
    "pendulum_fixed_pivot_eigenvalue",
    "pendulum_linearisability",
    "pendulum_thesis_form_rest",
    "quadrotor_single_loop_check",
    "relative_degree_x1",
    "report_rows",
    "reports",
]

#: Operating points of cases I and II: a 5 x 5 grid over the box of the thesis's start
#: x(0) = [-0.5, -0.5], input 0.
CH4_REGION = tuple(itertools.product(np.linspace(-0.5, 0.5, 5), repeat=2))
#: Points near upright for the pendulum's Theorem 4.1 check: [x, v, phi, omega].
PENDULUM_REGION = tuple(
    (0.0, v, phi, omega) for v in (-0.5, 0.5) for phi in (-0.3, 0.0, 0.3) for omega in (-1.0, 1.0)
)
_CASE_NAMES = ("x1", "x2")


def _case_plant(case: ch4_siso.Case):
    plant = ch4_siso.case_one_step if case == "I" else ch4_siso.case_two_step
    return lambda x, u: plant(np.asarray(x, dtype=float), float(np.asarray(u).reshape(-1)[0]))


def case_check(case: ch4_siso.Case) -> DesignCheck:
    """Case I or II: row x2 inverted under the companion loop of (4.38), linearised over
    :data:`CH4_REGION` (the loop there is the plant's own x1 row with the design's x2 row).
    The zero dynamics are x1+ = x1^2 (case I: |2 x1| = 1 at the box's edge x1 = -0.5) and
    x1+ = sin x1 - x1 (case II)."""
    points = []
    for x1, x2 in CH4_REGION:
        G, H = ch4_siso.case_jacobians(case, float(x1), float(x2))
        points.append(OperatingPoint(f"x = [{x1:+.2f}, {x2:+.2f}]", G, H))
    return check_operating_points(
        points, (1,), ch4_siso.desired_loop().A_d, state_names=_CASE_NAMES
    )


def relative_degree_x1(case: ch4_siso.Case, x=(0.1, 0.2)) -> int | None:
    """Discrete relative degree of y = x1 at ``x`` (the lemma: 2 = n gives the U-state-space
    form); None where the input does not reach x1 within n steps (case II at x1 = +/- pi/4)."""
    return discrete_relative_degree(_case_plant(case), lambda z: z[0], x, [0.0])


def case_three_check() -> DesignCheck:
    """Case III: the alpha row of the printed G, H under A_d = G - H K (eq. (4.45))."""
    point = OperatingPoint("printed G, H (4.44)", f16_case3.G, f16_case3.H)
    return DesignCheck(
        (
            check_design(
                point,
                (f16_case3.ALPHA_ROW,),
                f16_case3.desired_loop().A_d,
                state_names=f16_case3.STATE_NAMES,
            ),
        )
    )


def case_three_zero_error() -> float:
    """max distance between the alpha row's zero dynamics and the transmission zeros of
    delta_alpha / elevator computed by python-control (each matched to its nearest)."""
    c = selector((f16_case3.ALPHA_ROW,), 4)
    zd = zero_dynamics(f16_case3.G, f16_case3.H, c, state_names=f16_case3.STATE_NAMES)
    zeros = control.ss(f16_case3.G, f16_case3.H, c, np.zeros((1, 1)), f16_case3.DT).zeros()
    if len(zeros) != len(zd.modes):
        return math.inf
    return max(float(np.min(np.abs(zeros - lam))) for lam in zd.eigenvalues)


def pendulum_check(row: pendulum.Row = 1, variant: pendulum.Variant = "corrected") -> DesignCheck:
    """The pendulum's inverted row (1 = v, the thesis's; 3 = omega) under the LQR design,
    on the model the design was made on (Euler (6.22))."""
    design = pendulum.lqr_design(variant)
    assert design.G is not None and design.H is not None
    point = OperatingPoint(f"(6.22), {variant} design", design.G, design.H)
    return DesignCheck((check_design(point, (row,), design.A_d, state_names=pendulum.STATE_NAMES),))


def pendulum_fixed_pivot_eigenvalue(params: pendulum.PendulumParams = pendulum.TABLE_6_2) -> float:
    """Closed form of the v row's unstable zero-dynamics eigenvalue: with the cart velocity
    held at zero the Euler rows of (6.22) are phi+ = phi + Ts omega, omega+ = omega + Ts c phi
    with c = a4 - a2 b2 / b1 = m g l / (I + m l^2) (the pendulum on a fixed pivot), so
    z = 1 + Ts sqrt(c)."""
    m, l, inertia = params.pendulum_mass_kg, params.com_length_m, params.inertia_kg_m2
    return 1.0 + pendulum.TS * math.sqrt(m * params.gravity_m_s2 * l / (inertia + m * l**2))


def pendulum_thesis_form_rest(design: LinearDesign, reference: float) -> float:
    """Where the thesis form (w = r) leaves the cart: the cart position is a marginal mode of
    the zero dynamics (eigenvalue 1: it integrates v and nothing pulls it back), so it stops
    where the inverted row asks for no more motion. At rest (v = phi = omega = 0) the v row
    of A_d x + B_d r is G[1, 0] x - H[1] K[0] x + H[1] r with G[1, 0] = 0: x = r / K[0]."""
    assert design.K is not None
    return reference / float(design.K[0, 0])


def _pendulum_fields(params: pendulum.PendulumParams = pendulum.TABLE_6_2):
    def f(x):
        return pendulum.nonlinear_derivative(x, 0.0, params)

    def g(x):  # (6.8) is affine in the force
        return pendulum.nonlinear_derivative(x, 1.0, params) - f(x)

    return f, g


def pendulum_linearisability(kind: str = "nonlinear") -> LinearisabilityReport:
    """Theorem 4.1 on the pendulum over :data:`PENDULUM_REGION`: "nonlinear" (6.8) or
    "linear" (6.21, corrected A3)."""
    if kind == "linear":
        A, B = pendulum.linear_model()
        return input_state_linearisability(lambda x: A @ x, lambda x: B[:, 0], PENDULUM_REGION)
    f, g = _pendulum_fields()
    return input_state_linearisability(f, g, PENDULUM_REGION)


#: Quadrotor operating points [phi, theta, psi] (deg) for the single loop: hover, tilted, and
#: the thesis's 45/45/45 start of 5.4.3.
QUADROTOR_ATTITUDES_DEG = ((0, 0, 0), (20, 0, 0), (0, 20, 0), (20, 20, 45), (45, 45, 45))


def quadrotor_single_loop_check() -> DesignCheck:
    """Thesis 5.4.2-5.4.3: rows (vz, p, q, r) under the hover LQR design, on the Euler
    (5.17) linearised at hover and at tilted attitudes (motors at the hover input)."""
    from uautopilot.vehicles.quadrotor.dynamics import STATE_NAMES, derivative
    from uautopilot.vehicles.quadrotor.thesis_single_loop import thesis_single_loop_design

    design = thesis_single_loop_design()
    params, ts = design.params, design.dt

    def step(x, u):
        return x + ts * derivative(x, u, params)

    points = []
    for phi, theta, psi in QUADROTOR_ATTITUDES_DEG:
        x = np.zeros(12)
        x[6:9] = np.radians([phi, theta, psi])
        G, H = discrete_jacobians(step, x, design.u_hover)
        points.append(OperatingPoint(f"attitude ({phi}, {theta}, {psi}) deg", G, H))
    return check_operating_points(points, design.rows, design.A_d, state_names=STATE_NAMES)


def cascade_check() -> DesignCheck:
    """The flight controller's own check: its four axis loops (QuadrotorCascade)."""
    from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade

    return QuadrotorCascade().internal_dynamics


def reports() -> dict[str, DesignCheck]:
    """Every section 4.4 report of this module, by name."""
    return {
        "ch4 case I": case_check("I"),
        "ch4 case II": case_check("II"),
        "ch4 case III": case_three_check(),
        "ch6 pendulum, v row": pendulum_check(1),
        "ch6 pendulum, omega row": pendulum_check(3),
        "ch5 quadrotor single loop": quadrotor_single_loop_check(),
        "quadrotor cascade": cascade_check(),
    }


def report_rows() -> list[ReportRow]:
    """The statements of thesis 4.4 checked on the thesis's examples (docs/thesis.md §4.4)."""
    s = "ch4 4.4 stability"
    rows = [
        ReportRow(
            s,
            "case III: max |zero-dynamics eig - zeros|, alpha row",
            "equal",
            0.0,
            case_three_zero_error(),
            1e-9,
            "eq. (4.29) on (4.44) against the zeros of alpha / elevator (python-control)",
        )
    ]
    for case in ("I", "II"):
        rows.append(
            ReportRow(
                s,
                f"case {case}: relative degree of y = x1 (lemma: n = 2)",
                "-",
                2.0,
                float(relative_degree_x1(case) or math.nan),
                0.0,
                "discrete: x1(k+2) is the first to depend on u(k)",
            )
        )
    lin = pendulum_linearisability("linear")
    A, B = pendulum.linear_model()
    ctrb = np.column_stack([np.linalg.matrix_power(A, k) @ B[:, 0] for k in range(4)])
    rows.append(
        ReportRow(
            s,
            "pendulum (6.21): rank {g..ad_f^3 g} - rank ctrb",
            "equal",
            0.0,
            float(int(lin.rank.min()) - np.linalg.matrix_rank(ctrb)),
            0.0,
            "Theorem 4.1 on a linear plant: {g, ad_f g, ...} = {b, -A b, A^2 b, -A^3 b}",
        )
    )
    nonlin = pendulum_linearisability("nonlinear")
    rows.append(
        ReportRow(
            s,
            "pendulum (6.8): input-state linearisable (1 yes)",
            "1",
            0.0,
            float(nonlin.linearisable),
            0.0,
            "near upright; the printed Theorem 4.1 lacks the involutivity condition; (i) holds "
            f"(rank 4), (ii) fails (residual up to {nonlin.involutivity_residual.max():.2f})",
        )
    )
    printed = pendulum.lqr_design("printed")
    rest = pendulum.simulate_linear("thesis", n_steps=6000).x[-1, 0]
    rest_closed_form = pendulum_thesis_form_rest(printed, pendulum.CART_REFERENCE_M)
    rows.append(
        ReportRow(
            s,
            "pendulum, thesis form on (6.22): cart at 60 s - r / K[0]",
            "not near 0.2",
            0.0,
            float(rest - rest_closed_form),
            1e-9,
            f"r / K[0] = {rest_closed_form:.6f} m: the cart is a marginal mode (eigenvalue 1) "
            "of the v row's zero dynamics, so it stops where the inverted row asks for no "
            "more motion",
        )
    )
    v_row = pendulum_check(1).worst
    assert v_row.zero_dynamics is not None
    rows += [
        ReportRow(
            s,
            "pendulum v row: unstable zero-dynamics eigenvalue",
            "-",
            pendulum_fixed_pivot_eigenvalue(),
            v_row.zero_dynamics.radius,
            1e-9,
            "cart held still: a pendulum on a fixed pivot, 1 + Ts sqrt(m g l / (I + m l^2))",
        ),
        ReportRow(
            s,
            "pendulum v row: max |eig| of the loop (non-minimum phase)",
            "unstable",
            pendulum.lqr_design("corrected").spectral_radius,
            v_row.closed_loop_radius,
            1e-12,
            "the thesis says a non-minimum-phase zero makes the loop unstable; the full-state "
            "desired row stabilises it (the loop is A_d)",
        ),
    ]
    return rows
