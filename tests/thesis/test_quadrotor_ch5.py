"""Thesis 5.4.2 / 5.4.3: the single-loop 12-state quadrotor design and its case study."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sim.quadrotor import QuadrotorSim
from uautopilot.errors import InvalidInputError
from uautopilot.thesis.cases import quadrotor_ch5 as ch5
from uautopilot.vehicles.quadrotor.dynamics import (
    PHI,
    POS,
    PSI,
    THETA,
    VX,
    VY,
    VZ,
    P,
    Q,
    R,
    Z,
    derivative,
    wrench_from_inputs,
)
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.quadrotor.thesis_single_loop import (
    THESIS_TS,
    ThesisSingleLoopController,
    thesis_single_loop_design,
)

TS = THESIS_TS
DESIGN = thesis_single_loop_design()
U_MIN, U_MAX = THESIS_QUADROTOR.u_min_v2, THESIS_QUADROTOR.u_max_v2


def _x0_signs(sp: int, st: int, sy: int) -> np.ndarray:
    x0 = np.array(ch5.X0_NED)
    x0[[PHI, THETA, PSI]] *= (sp, st, sy)
    return x0


def _fly_quadrotor_sim(saturation: str, x0=ch5.X0_NED, n_steps: int = ch5.N_STEPS):
    """The nonlinear controller on the project's plant, QuadrotorSim; stops on a tumble."""
    sim = QuadrotorSim(THESIS_QUADROTOR, substeps=4)
    ctrl = ThesisSingleLoopController(DESIGN, model="nonlinear", saturation=saturation)
    x = np.array(x0, dtype=float)
    xs, us = [x], []
    for _ in range(n_steps):
        if abs(x[THETA]) >= ch5.TUMBLE_PITCH_RAD:
            break
        u = ctrl.step(x, np.zeros(12), TS)
        us.append(u)
        x = sim.step(x, u, TS)
        xs.append(x)
    return np.array(xs), np.array(us)


def _settle(xs: np.ndarray, tol: float = ch5.POSITION_TOL_M) -> float:
    err = np.linalg.norm(xs[:, POS], axis=1)
    if not err[-1] < tol:
        return math.inf
    outside = np.flatnonzero(err >= tol)
    return TS * (0 if outside.size == 0 else outside[-1] + 1)


# ------------------------------------------------------------------------------ the design


def test_hover_input_is_mg_over_4kcm():
    np.testing.assert_allclose(DESIGN.u_hover, 0.5 * 9.81 / (4 * 3e-6 * 1e4), rtol=0, atol=1e-12)
    assert DESIGN.u_hover[0] == pytest.approx(40.875, abs=1e-12)


def test_design_matrices_in_closed_form():
    assert DESIGN.rows == (VZ, P, Q, R)
    g, ts = 9.81, TS
    # Euler, hover linearisation at yaw 0 in NED: +g phi -> vy, -g theta -> vx
    assert DESIGN.G[VY, PHI] == pytest.approx(g * ts, abs=1e-15)
    assert DESIGN.G[VX, THETA] == pytest.approx(-g * ts, abs=1e-15)
    assert DESIGN.G[VX, VX] == pytest.approx(1.0 - ts * 0.25 / 0.5, abs=1e-15)
    h = DESIGN.H[list(DESIGN.rows)]
    lkc = ts * 0.25 * 0.03 / 5e-3  # 0.075
    bc = ts * 1e-3 / 1e-2  # 0.005
    expected = np.array(
        [
            [-0.003, -0.003, -0.003, -0.003],  # thrust is up, -z in NED
            [lkc, 0.0, -lkc, 0.0],
            [0.0, lkc, 0.0, -lkc],
            [bc, -bc, bc, -bc],
        ]
    )
    np.testing.assert_allclose(h, expected, rtol=0, atol=1e-15)
    others = np.delete(DESIGN.H, list(DESIGN.rows), axis=0)
    assert np.all(others == 0.0)
    np.testing.assert_allclose(DESIGN.Q, np.diag([4, 4, 25, 0.1, 0.1, 0.1] + [0.04] * 6))
    np.testing.assert_allclose(DESIGN.R, 0.01 * np.eye(4))
    np.testing.assert_allclose(DESIGN.A_d, DESIGN.G - DESIGN.H @ DESIGN.K, atol=1e-15)
    assert DESIGN.loop.spectral_radius < 1.0


# ---------------------------------------------------------------------- 5.4.2 linear model


def test_linear_inversion_equals_state_feedback_at_random_states():
    rng = np.random.default_rng(5)
    ctrl = ThesisSingleLoopController(DESIGN, model="linear")
    for _ in range(20):
        x = rng.normal(scale=0.5, size=12)
        u = ctrl.step(x, np.zeros(12), TS)
        np.testing.assert_allclose(u, DESIGN.u_hover - DESIGN.K @ x, rtol=0, atol=1e-12)
        # the plant then does exactly what the desired loop says, x(k+1) = A_d x(k)
        x_next = ch5.linear_plant_step(DESIGN, x, u)
        np.testing.assert_allclose(x_next, DESIGN.A_d @ x, rtol=0, atol=1e-13)


def test_linear_tracking_a_position_reference():
    ctrl = ThesisSingleLoopController(DESIGN, model="linear")
    ref = np.zeros(12)
    ref[:3] = (1.0, -2.0, -3.0)
    x = np.zeros(12)
    u = ctrl.step(x, ref, TS)
    np.testing.assert_allclose(u, DESIGN.u_hover - DESIGN.K @ (x - ref), rtol=0, atol=1e-12)


def test_linear_case_reproduces_the_thesis_figures():
    run = ch5.simulate_linear(design=DESIGN)
    assert np.max(np.abs(run.u_inverted - run.u_lqr)) <= 1e-12
    np.testing.assert_array_equal(run.u, run.u_inverted)  # no saturation requested
    # docs/thesis.md §5.4: within 2 cm by about 3 s; motors in 35.5-82.3 V^2
    t = ch5.settle_time(run)
    assert t == pytest.approx(3.0, abs=0.5)
    assert np.all(run.position_error_m[run.t >= t] < 0.02)
    assert run.position_error_m[round(t / TS) - 1] >= 0.02
    assert run.u.min() == pytest.approx(35.5, abs=0.1)
    assert run.u.max() == pytest.approx(82.3, abs=0.1)
    assert run.position_error_m[-1] < 1e-6


def test_ned_conversion_sign_is_the_one_the_motor_range_confirms():
    # Thesis z = -1 (z up) is 1 m below: NED z = +1. The other sign (1 m above) needs less
    # collective than hover and its motor range leaves the documented 35.5-82.3 V^2.
    assert ch5.X0_NED[Z] == -ch5.X0_THESIS_ZUP[Z] == 1.0
    above = ch5.simulate_linear(
        design=DESIGN, x0=np.array(ch5.X0_NED) * np.r_[1, 1, -1, np.ones(9)]
    )
    assert above.u.min() < 35.5 - 5.0 and above.u.max() < 82.3 - 5.0


def test_linear_figures_do_not_depend_on_the_angle_signs():
    base = ch5.simulate_linear(design=DESIGN)
    for signs in itertools.product((1, -1), repeat=3):
        run = ch5.simulate_linear(design=DESIGN, x0=_x0_signs(*signs))
        assert ch5.settle_time(run) == ch5.settle_time(base)
        assert run.u.min() == pytest.approx(base.u.min(), abs=1e-9)
        assert run.u.max() == pytest.approx(base.u.max(), abs=1e-9)


def test_linear_loop_on_the_nonlinear_plant_has_another_motor_range():
    # Where the 5.4.2 figures hold: u = u_hover - K x also converges on the nonlinear plant,
    # but its lowest motor input is ~39 V^2, not the linear model's 35.5.
    run = ch5.simulate_nonlinear("none", model="linear", design=DESIGN)
    assert not ch5.diverged(run) and run.position_error_m[-1] < 0.02
    assert run.u.min() > 35.5 + 2.0


# ------------------------------------------------------------------- 5.4.3 nonlinear plant


def test_case_plant_matches_quadrotor_sim():
    sim = QuadrotorSim(THESIS_QUADROTOR, substeps=4)
    rng = np.random.default_rng(2)
    x_case = x_sim = np.array(ch5.X0_NED)
    for _ in range(10):
        u = rng.uniform(-20.0, 120.0, size=4)  # both clamp at [0, 100]
        x_case = ch5.nonlinear_plant_step(x_case, u, TS)
        x_sim = sim.step(x_sim, u, TS)
        np.testing.assert_allclose(x_case, x_sim, rtol=0, atol=1e-12)


def test_nonlinear_inversion_at_hover_gives_the_hover_input():
    ctrl = ThesisSingleLoopController(DESIGN, model="nonlinear")
    np.testing.assert_allclose(ctrl.step(np.zeros(12), np.zeros(12), TS), DESIGN.u_hover)
    # hovering at the reference position: still the hover input (drift cancels gravity)
    ref = np.zeros(12)
    ref[:3] = (2.0, -1.0, -5.0)
    np.testing.assert_allclose(ctrl.step(ref, ref, TS), DESIGN.u_hover, rtol=0, atol=1e-12)


def test_nonlinear_inversion_meets_the_desired_rows_on_the_euler_model():
    ctrl = ThesisSingleLoopController(DESIGN, model="nonlinear")
    x = np.array(ch5.X0_NED)
    x[[3, 4, 5, 9, 10, 11]] = (0.3, -0.2, 0.1, 0.5, -0.4, 0.2)
    u = ctrl.step(x, np.zeros(12), TS)
    euler_next = x + TS * derivative(x, u, THESIS_QUADROTOR)
    rows = list(DESIGN.rows)
    np.testing.assert_allclose(euler_next[rows], (DESIGN.A_d @ x)[rows], rtol=0, atol=1e-12)


def test_naive_clamp_diverges_on_quadrotor_sim():
    xs, us = _fly_quadrotor_sim("clamp")
    assert np.all((us >= U_MIN) & (us <= U_MAX))
    np.testing.assert_array_equal(us[0], U_MAX)  # all four saturate: no torque left
    err = np.linalg.norm(xs[:, POS], axis=1)
    tumbled = abs(xs[-1, THETA]) >= ch5.TUMBLE_PITCH_RAD
    assert tumbled or err[-1] > err[0]
    assert err.max() > 10.0


def test_torque_priority_converges_on_quadrotor_sim():
    xs, us = _fly_quadrotor_sim("torque_priority")
    assert len(us) == ch5.N_STEPS
    assert np.all((us >= U_MIN) & (us <= U_MAX))
    assert us.max() == U_MAX  # it did have to saturate
    assert np.linalg.norm(xs[-1, POS]) < 0.02
    assert _settle(xs) == pytest.approx(3.0, abs=0.5)  # "same performance as the linear case"


@pytest.mark.parametrize("signs", [(1, -1, 1), (-1, -1, -1)])
def test_torque_priority_converges_for_other_angle_signs(signs):
    xs, us = _fly_quadrotor_sim("torque_priority", x0=_x0_signs(*signs))
    assert np.linalg.norm(xs[-1, POS]) < 0.02
    assert np.all((us >= U_MIN) & (us <= U_MAX))


def test_case_runs_agree_with_quadrotor_sim_runs():
    run = ch5.simulate_nonlinear("torque_priority", n_steps=40, design=DESIGN)
    xs, _ = _fly_quadrotor_sim("torque_priority", n_steps=40)
    np.testing.assert_allclose(run.x, xs, rtol=0, atol=1e-9)


def test_clamp_and_torque_priority_flags():
    ctrl = ThesisSingleLoopController(DESIGN, model="nonlinear", saturation="torque_priority")
    u = ctrl.step(np.array(ch5.X0_NED), np.zeros(12), TS)
    assert ctrl.last is not None and ctrl.last.saturated and ctrl.last.allocation is not None
    assert np.any(ctrl.last.u_inverted > U_MAX)
    np.testing.assert_array_equal(u, ctrl.last.allocation.u)
    # the torque differentials survive whole; only the collective is cut (15.4 N -> 9.8 N)
    w_inv = wrench_from_inputs(ctrl.last.u_inverted, THESIS_QUADROTOR)
    w_out = wrench_from_inputs(u, THESIS_QUADROTOR)
    np.testing.assert_allclose(w_out[1:], w_inv[1:], rtol=1e-9, atol=1e-12)
    assert w_out[0] < w_inv[0] - 1.0
    clamped = ThesisSingleLoopController(DESIGN, model="nonlinear", saturation="clamp")
    u_clamped = clamped.step(np.array(ch5.X0_NED), np.zeros(12), TS)
    np.testing.assert_array_equal(u_clamped, U_MAX)  # the naive clamp keeps no torque
    assert np.all(wrench_from_inputs(u_clamped, THESIS_QUADROTOR)[1:] == 0.0)
    ctrl.reset()
    assert ctrl.last is None


def test_listing_sample_time_diverges_on_the_nonlinear_plant():
    # docs/thesis.md §5.4: the listing's Ts = 0.5 s converges on the linear model only.
    slow = thesis_single_loop_design(dt=0.5)
    assert slow.loop.spectral_radius < 1.0
    assert ch5.simulate_linear(design=slow, n_steps=40).position_error_m[-1] < 0.02
    for saturation in ("clamp", "torque_priority"):
        run = ch5.simulate_nonlinear(saturation, design=slow, n_steps=40, substeps=20)
        assert ch5.diverged(run), saturation


# ------------------------------------------------------------------------- bad input, report


def test_bad_input_raises_invalid_input_error():
    ctrl = ThesisSingleLoopController(DESIGN, model="nonlinear", saturation="clamp")
    x = np.array(ch5.X0_NED)
    bad = x.copy()
    bad[3] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        ctrl.step(bad, np.zeros(12), TS)
    with pytest.raises(InvalidInputError, match="dt"):
        ctrl.step(x, np.zeros(12), 0.01)
    with pytest.raises(InvalidInputError, match="shape"):
        ctrl.step(x[:6], np.zeros(12), TS)
    ref = np.zeros(12)
    ref[PHI] = 0.1
    with pytest.raises(InvalidInputError, match="phi"):
        ctrl.step(x, ref, TS)
    with pytest.raises(InvalidInputError, match="saturation"):
        ThesisSingleLoopController(DESIGN, saturation="clip")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="model"):
        ThesisSingleLoopController(DESIGN, model="euler")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="dt"):
        thesis_single_loop_design(dt=0.0)


def test_report_rows_all_reproduced():
    rows = ch5.report_rows()
    assert len(rows) >= 8
    assert all(r.section == "ch5 quadrotor" for r in rows)
    failed = [r.quantity for r in rows if not r.ok]
    assert not failed, failed
