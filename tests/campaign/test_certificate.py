"""The robustness certificate: its loop against the controller's own code, its LMI bisection
against closed forms, and the certified box against the frozen loops."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uautopilot.campaign.certificate import (
    Box,
    LoopConstants,
    axis_loops,
    box_corners,
    box_vertices,
    certify,
    derived_ranges,
    empirical_scale,
    frozen_scale,
    largest_certified_box,
    largest_scale,
    spectral_radius,
    yaw_loop,
)
from uautopilot.methods.robust import lyapunov_residual
from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade, cascade_kernel
from uautopilot.vehicles.quadrotor.dynamics import derivative
from uautopilot.vehicles.quadrotor.kernel_ops import FLOAT_OPS
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

CASCADE = QuadrotorCascade()
LC = LoopConstants.of(CASCADE.constants)
# state order of each axis loop within [x (12), integral (3)]
AXES = {"x": [12, 0, 3, 7, 10], "y": [13, 1, 4, 6, 9], "z": [14, 2, 5], "yaw": [8, 11]}


@pytest.mark.parametrize("s_m, s_i, s_c", [(1.3, 0.7, 1.1), (0.75, 1.6, 0.92)])
def test_the_axis_loops_are_the_jacobian_of_the_real_controller_and_euler_plant(s_m, s_i, s_c):
    k = CASCADE.constants
    true = dataclasses.replace(
        THESIS_QUADROTOR.with_mismatch(mass_scale=s_m, inertia_scale=(s_i,) * 3),
        motor_const=THESIS_QUADROTOR.motor_const * s_c,
    )

    def step(z):  # cascade_kernel (the flying code) + the true vehicle's Euler U-model
        res = cascade_kernel(list(z[:12]), [0.0] * 12, tuple(z[12:]), 0.0, k, FLOAT_OPS)
        x = np.asarray(z[:12])
        return np.concatenate([x + k.ts * derivative(x, np.array(res[6][1]), true), res[8]])

    z0 = np.zeros(15)  # hover, the z integral holding the thrust deficit
    z0[14] = k.ts * k.gravity * (1.0 - s_m / s_c) / k.row_z[0]
    assert np.abs(step(z0) - z0).max() < 1e-12
    h, jac = 1e-6, np.zeros((15, 15))
    for i in range(15):
        e = np.zeros(15)
        e[i] = h
        jac[:, i] = (step(z0 + e) - step(z0 - e)) / (2 * h)
    loops = axis_loops(LC, s_m, s_i, s_c)
    model = np.zeros((15, 15))
    for axis, idx in AXES.items():
        model[np.ix_(idx, idx)] = loops[axis]
    assert np.abs(jac - model).max() < 1e-8


def test_bisection_of_a_scalar_loop_gives_its_closed_form():
    # x+ = (1 - d) x, d in 1 +/- theta: stable for all d iff theta < 1
    def cert(theta):
        return certify({"a": (np.array([[theta]]), np.array([[-theta]]))})

    theta, p, _ = largest_scale(cert, 3.0, 1e-4)
    assert theta == pytest.approx(1.0, abs=2e-4) and p is not None


def test_bisection_of_a_symmetric_family_gives_one_over_its_spectral_radius():
    # d S with S symmetric: quadratically stable over |d| <= theta iff theta r(S) < 1
    s = np.array([[0.3, 0.4], [0.4, -0.5]])
    r = max(abs(np.linalg.eigvalsh(s)))

    def cert(theta):
        return certify({"a": (theta * s, -theta * s)})

    theta, _, _ = largest_scale(cert, 5.0, 1e-4)
    assert theta == pytest.approx(1.0 / r, abs=3e-4)


def test_the_frozen_yaw_loop_range_is_jurys_closed_form():
    # [[1, Ts], [s ya, 1 + s (yr - 1)]]: z^2 + a1 z + a0 with a0 = 1 + s (yr - 1 - Ts ya),
    # a1 = -(2 + s (yr - 1)); Jury: 1 - a1 + a0 > 0 and a0 > -1 bound s from above
    ya, yr = LC.row_yaw
    ts = LC.ts
    s_max = min(4.0 / (2.0 * (1.0 - yr) + ts * ya), 2.0 / (1.0 - yr + ts * ya))

    def radius(s):
        return max(abs(np.linalg.eigvals(yaw_loop(LC, s))))

    assert radius(0.999 * s_max) < 1.0 < radius(1.001 * s_max)
    # the frozen scale of an inertia-only box ends where sigma = 1 / s_i reaches s_max
    box = Box((1.0, 1.0), (1.0, 1.0), (0.5, 1.5))  # motor constant: sigma = s_c
    theta = frozen_scale(LC, box, 1.99, tol=1e-4, grid=3)
    assert 1.0 + 0.5 * theta <= s_max + 1e-3


def test_derived_ranges_closed_form():
    r = derived_ranges(Box((0.8, 1.25), (0.5, 2.0), (0.9, 1.1)))
    assert r["rho"] == pytest.approx((0.9 / 1.25, 1.1 / 0.8))
    assert r["mu"] == pytest.approx((0.8, 1.25))
    assert r["sigma"] == pytest.approx((0.45, 2.2))
    assert r["pi"] == pytest.approx((0.81 / 2.5, 1.21 / 0.4))


def test_the_certified_box_is_stable_frozen_and_its_p_checks_out():
    campaign = Box((0.8, 1.2), (0.8, 1.2), (0.9, 1.1))
    cert = largest_certified_box(LC, campaign, tol=5e-3)
    assert 0.5 < cert.theta and cert.lyapunov is not None
    assert cert.residual < 0.0  # numpy, independent of the solver
    verts = box_vertices(LC, cert.box)
    for axis, p in cert.lyapunov.items():
        assert np.min(np.linalg.eigvalsh(p)) > 0.0
        assert lyapunov_residual(p, verts[axis], "discrete") < 0.0
    for corner in box_corners(cert.box):  # every frozen corner vehicle is stable
        assert spectral_radius(LC, *corner) < 1.0
    # never above the frozen-parameter scale (quadratic stability also covers time variation)
    assert cert.theta <= frozen_scale(LC, campaign, 4.9, tol=5e-3) + 5e-3
    # and a box well beyond it is refused
    assert certify(box_vertices(LC, campaign.scaled(campaign, 3.0 * cert.theta))) is None
    assert "mass in [" in cert.statement() and "motor constant in [" in cert.statement()


def test_empirical_scale_bisects_to_the_boundary_of_a_known_rule():
    campaign = Box((0.8, 1.2), (1.0, 1.0), (1.0, 1.0))

    def converge(corners):  # "flies" while the mass is below 1.5
        return [m < 1.5 for m, _, _ in corners]

    theta = empirical_scale(converge, campaign, 4.9, tol=1e-3)
    assert theta == pytest.approx(2.5, abs=2e-3)  # 1 + 0.2 theta = 1.5
    assert math.isfinite(theta)
