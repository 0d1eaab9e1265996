"""The section 4.4 check of a U-state-space design: a non-minimum-phase choice of rows that
the design does not stabilise is refused, and the divergence it would cause is real."""

import numpy as np
import pytest

from uautopilot.errors import DesignError
from uautopilot.methods.design import companion, lqr
from uautopilot.methods.internal_dynamics import (
    OperatingPoint,
    check_design,
    check_operating_points,
)
from uautopilot.methods.ustatespace import UStateSpaceController, UStateSpaceModel

# x1+ = 1.5 x1 + x2, x2+ = 0.2 x1 + 0.5 x2 + u; only x2 is inverted. With x2 held, x1+ = 1.5 x1:
# the zero of x2/u is at z = 1.5 (non-minimum phase).
G = np.array([[1.5, 1.0], [0.2, 0.5]])
H = np.array([[0.0], [1.0]])
NAMES = ("x1", "x2")
# the thesis ch. 4 desired loop, q^2 - 0.2 q + 0.3: it only says how x2 should move
DESIGN = companion([1.0, -0.2, 0.3], dt=1.0)


def plant(x, u):
    return G @ x + H[:, 0] * u


def model():
    return UStateSpaceModel(2, 1, (1,), lambda x: G[1:2] @ x, lambda x: H[1:2], state_names=NAMES)


def point():
    return OperatingPoint("linear plant", G, H)


def test_closed_form_of_the_loop_and_the_zero_dynamics():
    report = check_design(point(), (1,), DESIGN.A_d, state_names=NAMES)
    # loop: row 1 the plant's [1.5, 1], row 2 the design's [-0.3, 0.2]: eig 1.2 and 0.5
    eig = sorted(abs(m.eigenvalue) for m in report.closed_loop)
    assert eig == pytest.approx([0.5, 1.2], abs=1e-12)
    assert report.stability == "unstable" and report.closed_loop_radius == pytest.approx(1.2)
    assert report.zero_dynamics is not None
    assert report.zero_dynamics.eigenvalues == pytest.approx([1.5])
    assert report.design_mismatch == pytest.approx(1.5)  # |G[0, 0] - A_d[0, 0]|


def test_non_minimum_phase_choice_is_refused_naming_the_modes():
    with pytest.raises(DesignError) as info:
        UStateSpaceController(model(), DESIGN, form="thesis", operating_points=[point()])
    err = info.value
    assert err.reason == "unstable_internal_dynamics"
    text = str(err)
    assert "x1" in text and "1.2" in text and "1.5" in text
    assert "allow_unstable_internal_dynamics=True" in text


def test_the_divergence_the_check_prevents():
    ctrl = UStateSpaceController(
        model(),
        DESIGN,
        form="thesis",
        operating_points=[point()],
        allow_unstable_internal_dynamics=True,
    )
    assert ctrl.internal_dynamics.stability == "unstable"
    x = np.array([0.01, 0.0])
    worst_tracking = 0.0
    xs = [x]
    for _ in range(60):
        u = ctrl.step(x, np.zeros(1), 1.0)
        x_d2 = float(ctrl.last.x_d[1])
        x = plant(x, float(u[0]))
        worst_tracking = max(worst_tracking, abs(x[1] - x_d2) / max(1.0, abs(x_d2)))
        xs.append(x)
    xs = np.array(xs)
    # the inverted row does exactly what the design asks, every step ...
    assert worst_tracking < 1e-12
    # ... while x1 grows as 1.2^k, the unstable mode of the loop
    assert abs(xs[-1, 0]) > 1e3 * abs(xs[0, 0])
    assert abs(xs[-1, 0] / xs[-2, 0]) == pytest.approx(1.2, rel=1e-6)


def test_a_full_state_design_on_the_same_rows_is_accepted_and_converges():
    # lqr on (G, H): A_d = G - H K, its desired x2 row feeds back x1: the loop is A_d
    design = lqr(G, H, np.eye(2), np.array([[1.0]]), dt=1.0)
    ctrl = UStateSpaceController(model(), design, form="tracking", operating_points=[point()])
    report = ctrl.internal_dynamics.worst
    assert report.stability == "stable"
    assert report.zero_dynamics is not None and report.zero_dynamics.stability == "unstable"
    assert "stabilise them" in report.summary()
    x = np.array([0.5, -0.2])
    for _ in range(200):
        x = plant(x, float(ctrl.step(x, np.zeros(2), 1.0)[0]))
    assert np.max(np.abs(x)) < 1e-9


def test_default_check_uses_the_design_model_and_says_when_it_cannot():
    design = lqr(G, H, np.eye(2), np.array([[1.0]]), dt=1.0)
    ctrl = UStateSpaceController(model(), design)
    assert ctrl.internal_dynamics.checked
    assert ctrl.internal_dynamics.reports[0].label == "design model"
    assert ctrl.internal_dynamics.reports[0].design_mismatch < 1e-14
    blind = UStateSpaceController(model(), DESIGN, form="thesis")  # companion: no model
    assert not blind.internal_dynamics.checked and blind.internal_dynamics.stability is None
    assert "operating_points" in blind.internal_dynamics.summary()


def test_worst_of_several_operating_points():
    points = [OperatingPoint(f"a = {a}", [[a, 1.0], [0.2, 0.5]], H) for a in (0.2, 0.9, 0.5)]
    check = check_operating_points(points, (1,), DESIGN.A_d, state_names=NAMES)
    assert check.worst.label == "a = 0.9"
    assert check.worst_zero_dynamics.label == "a = 0.9"
    assert check.worst_zero_dynamics.zero_dynamics.eigenvalues == pytest.approx([0.9])
    # row 1 [0.9, 1], row 2 [-0.3, 0.2]: trace 1.1, det 0.48 -> |eig| sqrt(0.48)
    assert check.worst.closed_loop_radius == pytest.approx(np.sqrt(0.48), abs=1e-12)
    assert check.stability == "stable"


def test_operating_points_whose_rows_the_input_misses_are_refused():
    # at this point H[x2] = 0: the row cannot be held, the check says why
    blind = OperatingPoint("input lost", G, np.array([[1.0], [0.0]]))
    with pytest.raises(DesignError) as info:
        UStateSpaceController(model(), DESIGN, form="thesis", operating_points=[blind])
    assert info.value.reason == "relative_degree" and "x2" in str(info.value)
