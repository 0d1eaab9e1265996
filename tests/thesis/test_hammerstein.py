"""Thesis ch. 3 Hammerstein case: plant (3.29) under U-model pole placement (3.28)."""

import numpy as np
import pytest
from scipy.signal import lfilter

from uautopilot.methods.umodel import RootCase, newton_raphson
from uautopilot.thesis.cases.hammerstein import (
    HammersteinPlant,
    HammersteinUModel,
    nonlinearity,
    overshoot_percent,
    report_rows,
    simulate,
    unit_step,
)
from uautopilot.thesis.report import ReportRow


@pytest.fixture(scope="module")
def step_run():
    return simulate(unit_step(60))


def test_output_equals_desired_output(step_run):
    assert np.all(step_run.case == RootCase.CLOSED_FORM)
    assert np.max(np.abs(step_run.y - step_run.U)) <= 1e-12


def test_output_equals_linear_response(step_run):
    # computed here independently of the module: 0.1761 / (q^2 - 1.3205 q + 0.4966)
    w = np.concatenate([step_run.w, [0.0]])
    linear = lfilter([0.0, 0.0, 0.1761], [1.0, -1.3205, 0.4966], w)
    assert np.max(np.abs(step_run.y - linear)) <= 1e-10
    assert np.max(np.abs(step_run.y_linear - linear)) <= 1e-14


def test_step_overshoot(step_run):
    assert overshoot_percent(step_run.y, 1.0) == pytest.approx(4.70, abs=0.01)
    assert step_run.y[-1] == pytest.approx(1.0, abs=1e-6)  # T = A_c(1): unit static gain


def test_loop_is_what_the_plant_equations_say(step_run):
    # replay the recorded inputs through (3.29) written out here
    y, x_prev = 0.0, 1.0  # y(0) = 0, x(-1) = x(u = 0) = 1
    for t, u in enumerate(step_run.u):
        x = 1 + u - u**2 + 0.2 * u**3
        y, x_prev = 0.5 * y + x + 0.1 * x_prev, x
        assert y == pytest.approx(step_run.y[t + 1], abs=1e-14)


def test_newton_from_previous_input_picks_the_same_root(step_run):
    u_prev = np.concatenate([[0.0], step_run.u[:-1]])
    u_newton, converged = newton_raphson(step_run.coeffs, step_run.U[1:], u_prev)
    assert np.all(converged)
    np.testing.assert_allclose(u_newton, step_run.u, atol=1e-12)
    via_newton = simulate(unit_step(60), method="newton")
    assert np.all(via_newton.case == RootCase.NEWTON)
    np.testing.assert_allclose(via_newton.u, step_run.u, atol=1e-12)


def test_inputs_solve_the_cubic_to_high_relative_accuracy(step_run):
    # the chosen u makes x(u) the x the output needs: x(t) = y(t+1) - 0.5 y(t) - 0.1 x(t-1)
    x_prev = np.concatenate([[1.0], step_run.x[:-1]])
    x_needed = step_run.U[1:] - 0.5 * step_run.y[:-1] - 0.1 * x_prev
    np.testing.assert_allclose(nonlinearity(step_run.u), x_needed, rtol=1e-12, atol=1e-15)


def test_square_wave_reference_is_tracked_exactly():
    w = np.repeat([1.0, -0.5, 2.0, 0.0], 25)
    run = simulate(w)
    assert np.all(run.case == RootCase.CLOSED_FORM)
    assert np.max(np.abs(run.y - run.y_linear)) <= 1e-10


def test_model_mismatch_breaks_exact_tracking():
    # a wrong plant (a = 0.8, the upper end of the thesis case I range) no longer follows T/A_c
    run = simulate(unit_step(40), plant=HammersteinPlant(a=0.8), umodel=HammersteinUModel())
    assert np.max(np.abs(run.y - run.y_linear)) > 1e-3


def test_report_rows_all_reproduce():
    rows = report_rows()
    assert all(isinstance(r, ReportRow) for r in rows)
    assert {r.section for r in rows} == {"ch3 Hammerstein"}
    failing = [r.quantity for r in rows if not r.ok]
    assert failing == []
    quantities = " ".join(r.quantity for r in rows)
    for key in ("T = A_c(1)", "s0", "s1", "R root", "max |y - U|", "overshoot"):
        assert key in quantities
