"""Thesis 4.4 on the thesis's examples: zero dynamics in closed form, the pendulum's
non-minimum-phase row (stabilised by the full-state design, refused with an output-only one,
whose fall is simulated), the quadrotor single loop over attitudes and the cascade."""

import math

import numpy as np
import pytest

from uautopilot.errors import DesignError
from uautopilot.methods.design import LinearDesign
from uautopilot.methods.internal_dynamics import OperatingPoint
from uautopilot.methods.ustatespace import UStateSpaceController
from uautopilot.thesis.cases import ch4_siso, pendulum, stability
from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade
from uautopilot.vehicles.quadrotor.thesis_single_loop import (
    ThesisSingleLoopController,
    thesis_single_loop_design,
)


def test_report_rows_all_reproduce():
    rows = stability.report_rows()
    assert len(rows) == 8
    assert all(r.ok for r in rows), [r.quantity for r in rows if not r.ok]


@pytest.mark.parametrize("case", ["I", "II"])
def test_case_zero_dynamics_over_the_region_in_closed_form(case):
    check = stability.case_check(case)
    assert len(check.reports) == 25
    for (x1, _), report in zip(stability.CH4_REGION, check.reports, strict=True):
        # with x2 held at 0: x1+ = x1^2 (case I) or sin x1 - x1 (case II); their slopes
        slope = 2.0 * x1 if case == "I" else math.cos(x1) - 1.0
        assert report.zero_dynamics.eigenvalues == pytest.approx([slope], abs=1e-12)
    assert check.stability == "stable"
    if case == "I":  # |2 x1| reaches 1 at the box's edge: marginal there
        assert check.worst_zero_dynamics.zero_dynamics.stability == "marginal"
        # loop [[2 x1, 1], [-0.3, 0.2]] at x1 = 0.5: trace 1.2, det 0.5 -> |eig| sqrt(0.5)
        assert check.worst.closed_loop_radius == pytest.approx(math.sqrt(0.5), abs=1e-12)
    else:
        assert check.worst_zero_dynamics.zero_dynamics.stability == "stable"


def test_case_controllers_check_themselves_at_the_set_point():
    for case in ("I", "II"):
        check = ch4_siso.controller(case).internal_dynamics
        assert check.checked and check.stability == "stable"
        assert check.reports[0].zero_dynamics.eigenvalues == pytest.approx([0.0], abs=1e-15)


def test_case_two_loses_its_relative_degree_where_lambda1_vanishes():
    assert stability.relative_degree_x1("II", (0.3, 0.2)) == 2
    assert stability.relative_degree_x1("II", (math.pi / 4, 0.2)) is None  # cos(2 x1) = 0


def test_pendulum_v_row_zero_dynamics_closed_form():
    report = stability.pendulum_check(1).worst
    p = pendulum.TABLE_6_2
    omega0 = math.sqrt(
        p.pendulum_mass_kg
        * p.gravity_m_s2
        * p.com_length_m
        / (p.inertia_kg_m2 + p.pendulum_mass_kg * p.com_length_m**2)
    )
    expected = sorted([1.0 - pendulum.TS * omega0, 1.0, 1.0 + pendulum.TS * omega0])
    assert sorted(report.zero_dynamics.eigenvalues.real) == pytest.approx(expected, abs=1e-12)
    unstable = report.zero_dynamics.modes[0]
    assert unstable.stability == "unstable"
    assert {name for name, _ in unstable.states} == {"phi", "omega"}
    cart = next(m for m in report.zero_dynamics.modes if m.stability == "marginal")
    assert cart.states == (("x", 1.0),)
    assert report.stability == "stable" and report.design_mismatch < 1e-14


def _output_only_design() -> LinearDesign:
    """Desired v+ = 0.9 v, nothing said about phi: the row's target ignores the pendulum."""
    design = pendulum.lqr_design("corrected")
    a_d = np.array(design.G)
    a_d[1] = [0.0, 0.9, 0.0, 0.0]
    return LinearDesign(A_d=a_d, B_d=design.H, dt=pendulum.TS, method="gain")


def _upright() -> OperatingPoint:
    design = pendulum.lqr_design("corrected")
    return OperatingPoint("upright", design.G, design.H)


def test_pendulum_output_only_row_is_refused():
    with pytest.raises(DesignError) as info:
        UStateSpaceController(
            pendulum.nonlinear_model(1), _output_only_design(), operating_points=[_upright()]
        )
    assert info.value.reason == "unstable_internal_dynamics"
    assert "phi" in str(info.value) and "omega" in str(info.value)


def test_the_fall_the_check_prevents():
    ctrl = UStateSpaceController(
        pendulum.nonlinear_model(1),
        _output_only_design(),
        operating_points=[_upright()],
        allow_unstable_internal_dynamics=True,
    )
    x = np.array([0.0, 0.0, 0.02, 0.0])  # 1.1 deg off upright
    x_ref = np.zeros(4)
    worst_tracking, phis = 0.0, []
    for _ in range(150):  # 1.5 s
        u = float(ctrl.step(x, x_ref, pendulum.TS)[0])
        v_d = float(ctrl.last.x_d[1])
        x = pendulum.nonlinear_step(x, u)
        worst_tracking = max(worst_tracking, abs(x[1] - v_d))
        phis.append(x[2])
    assert worst_tracking < 1e-12  # the cart velocity does exactly what was asked ...
    assert abs(phis[-1]) > 1.0  # ... and the pendulum has fallen past 57 deg
    # with the cart held still it is a pendulum on a fixed pivot: while the angle is small,
    # phi(k) = 0.01 (z1^k + z2^k) with z = 1 +/- Ts sqrt(m g l / J), the zero dynamics
    z1 = stability.pendulum_fixed_pivot_eigenvalue()
    z2 = 2.0 - z1
    for k in (5, 10, 20):
        assert phis[k - 1] == pytest.approx(0.01 * (z1**k + z2**k), rel=1e-3)


def test_quadrotor_single_loop_over_attitudes():
    own = ThesisSingleLoopController(thesis_single_loop_design()).inner.internal_dynamics
    assert own.stability == "stable" and own.reports[0].label == "design model"
    check = stability.quadrotor_single_loop_check()
    hover = check.reports[0]
    assert hover.label == "attitude (0, 0, 0) deg"
    assert hover.design_mismatch < 1e-9 and hover.stability == "stable"
    assert all(r.zero_dynamics.stability == "marginal" for r in check.reports)
    # the hover gains on the model frozen at the thesis's 45/45/45 start: unstable there
    assert check.worst.label == "attitude (45, 45, 45) deg"
    assert check.worst.closed_loop_radius == pytest.approx(1.0374, abs=1e-3)
    assert {"p", "q"} <= {name for name, _ in check.worst.offending[0].states}


def test_cascade_axis_loops():
    cascade = QuadrotorCascade()
    check = cascade.internal_dynamics
    assert check.stability == "stable"
    assert [r.label for r in check.reports] == [
        "x/y velocity",
        "z velocity",
        "roll/pitch rate",
        "yaw rate",
    ]
    for report, design in zip(
        check.reports,
        (cascade.design_xy, cascade.design_z, cascade.design_att, cascade.design_yaw),
        strict=True,
    ):
        assert report.design_mismatch == 0.0
        assert report.closed_loop_radius == pytest.approx(design.spectral_radius, abs=1e-12)
        # position and integral (or angle) integrate the held row: eigenvalue 1
        assert report.zero_dynamics.eigenvalues == pytest.approx(
            [1.0] * len(report.zero_dynamics.modes), abs=1e-7
        )
