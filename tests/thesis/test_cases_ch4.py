"""Thesis ch. 4 case studies I, II (nonlinear SISO) and III (linearised F-16)."""

from __future__ import annotations

import numpy as np
import pytest

from uautopilot.errors import InversionError
from uautopilot.methods.ustatespace import UStateSpaceController, UStateSpaceModel
from uautopilot.thesis.cases import ch4_siso, f16_case3

# ----------------------------------------------------------------------------- cases I, II


@pytest.mark.parametrize("case", ["I", "II"])
def test_row_two_follows_the_desired_state_exactly(case):
    run = ch4_siso.simulate(case, n_steps=40)
    np.testing.assert_allclose(run.x[1:, 1], run.x_d[:, 1], atol=1e-15)
    # x_d = A_d x(k) with A_d = [[0, 1], [-0.3, 0.2]] (thesis eq. (4.38), w = 0)
    np.testing.assert_allclose(run.x_d, run.x[:-1] @ np.array([[0.0, 1.0], [-0.3, 0.2]]).T)
    assert np.max(np.abs(run.x[-1])) < 1e-6  # regulated to the origin


def test_case_one_overshoot():
    run = ch4_siso.simulate("I")
    peak, sample = ch4_siso.overshoot(run)
    assert peak == pytest.approx(0.1125, abs=5e-4)  # docs/thesis.md §4.2: 0.1125
    assert sample == 3
    # case I in closed form for the first samples: x(1) = [-0.25, 0.05], x(2) = [0.1125, 0.085]
    np.testing.assert_allclose(run.x[1], [-0.25, 0.05], atol=1e-15)
    np.testing.assert_allclose(run.x[2], [0.1125, 0.085], atol=1e-15)


def test_case_two_overshoot_at_sample_four():
    run = ch4_siso.simulate("II")
    peak, sample = ch4_siso.overshoot(run)
    assert peak == pytest.approx(0.154, abs=5e-4)  # docs/thesis.md §4.2: 0.154 at sample 4
    assert sample == 4


@pytest.mark.parametrize("x1", [np.pi / 4.0, -np.pi / 4.0])
def test_case_two_refuses_where_lambda1_vanishes(x1):
    ctrl = ch4_siso.controller("II")
    with pytest.raises(InversionError, match="x2") as err:
        ctrl.step(np.array([x1, 0.3]), np.zeros(1), 1.0)
    assert err.value.reason == "lambda1_zero"


def test_case_reports_are_all_reproduced():
    rows = ch4_siso.report_rows()
    assert {r.section for r in rows} == {"ch4 case I", "ch4 case II"}
    assert all(r.ok for r in rows), [r for r in rows if not r.ok]


# ----------------------------------------------------------------------------- case III


def test_f16_desired_loop_matches_printed_a_d_and_eigenvalues():
    d = f16_case3.desired_loop()
    assert np.max(np.abs(d.A_d - f16_case3.A_D_PRINTED)) < 1e-3
    mags = np.sort(np.abs(d.poles))
    np.testing.assert_allclose(mags, [0.7455, 0.7455, 0.9116, 0.9116], atol=1e-4)
    eig_g = np.sort_complex(np.linalg.eigvals(f16_case3.G))
    np.testing.assert_allclose(
        eig_g, np.sort_complex([0.998, 1.0, 0.8768 + 0.1318j, 0.8768 - 0.1318j]), atol=1e-4
    )
    assert -f16_case3.G[0, 2] / f16_case3.G_FT_S2 == pytest.approx(0.1, abs=1e-3)
    assert d.dt == 0.1


def test_f16_u_state_space_equals_state_feedback():
    run = f16_case3.simulate(n_steps=100)
    np.testing.assert_allclose(run.u, run.u_state_feedback, atol=1e-12)
    A_d = f16_case3.desired_loop().A_d
    np.testing.assert_allclose(run.x[1:], run.x[:-1] @ A_d.T, atol=1e-12)
    assert np.max(np.abs(run.x[-1])) < 1e-2 * 12.0


def test_f16_printed_lambda1_of_one_is_not_the_designed_loop():
    # with the printed lambda1 = 1 (a typo) the first command is wrong by a factor -1/0.045
    typo = UStateSpaceModel(4, 1, (1,), lambda x: f16_case3.G[1:2] @ x, lambda x: np.array([[1.0]]))
    ctrl = UStateSpaceController(typo, f16_case3.desired_loop(), form="thesis")
    x0 = np.array(f16_case3.X0)
    u = ctrl.step(x0, np.zeros(1), f16_case3.DT)
    u_fb = -(f16_case3.K @ x0)
    assert u[0] == pytest.approx(-0.045 * u_fb[0], rel=1e-12)
    assert abs(u[0] - u_fb[0]) > 1.0


def test_f16_report_rows_are_all_reproduced():
    rows = f16_case3.report_rows()
    assert {r.section for r in rows} == {"ch4 F-16 case III"}
    assert all(r.ok for r in rows), [r for r in rows if not r.ok]
