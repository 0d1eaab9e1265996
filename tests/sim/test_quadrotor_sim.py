"""The quadrotor plant (sim.quadrotor) against closed-form motions and its own contracts."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim.quadrotor import QuadrotorSim, WindModel
from uautopilot.errors import InvalidInputError
from uautopilot.frames import rotation_body_to_ned
from uautopilot.vehicles.quadrotor import dynamics as dyn
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

P = THESIS_QUADROTOR
G = 9.81
KDM = 0.5  # kd / m, 1/s
HOVER = P.hover_u_per_motor_v2


def run(sim: QuadrotorSim, x, u, dt: float, steps: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    for _ in range(steps):
        x = sim.step(x, u, dt)
    return x


def test_free_fall_matches_the_drag_closed_form():
    # u = 0: vz' = g - (kd/m) vz, so vz = (g m/kd)(1 - e^{-t kd/m}) and z grows (NED down)
    sim = QuadrotorSim(substeps=4)
    x = run(sim, np.zeros(12), np.zeros(4), 0.01, 100)
    t = 1.0
    vz = G / KDM * (1 - math.exp(-KDM * t))
    z = G / KDM * (t - (1 - math.exp(-KDM * t)) / KDM)
    assert x[dyn.VZ] == pytest.approx(vz, abs=1e-9)
    assert x[dyn.Z] == pytest.approx(z, abs=1e-9)
    assert x[dyn.Z] > 0 and z < 0.5 * G * t * t  # down, and slower than without drag
    np.testing.assert_array_equal(x[[dyn.X, dyn.Y, dyn.VX, dyn.VY]], 0.0)
    # first step: acceleration g
    x1 = QuadrotorSim().step(np.zeros(12), np.zeros(4), 1e-3)
    assert x1[dyn.VZ] / 1e-3 == pytest.approx(G, rel=1e-3)


def test_hover_input_holds_still_for_a_second():
    x0 = np.zeros(12)
    x0[dyn.POS] = [3.0, -4.0, -20.0]
    x0[dyn.PSI] = 0.8
    x = run(QuadrotorSim(), x0, np.full(4, HOVER), 0.004, 250)
    np.testing.assert_allclose(x, x0, atol=1e-9)


def test_drag_only_velocity_decay():
    # zero thrust: the horizontal velocity decays as v0 exp(-kd t / m) (gravity acts on z only)
    x0 = np.zeros(12)
    x0[dyn.VEL] = [3.0, -2.0, 0.0]
    x = run(QuadrotorSim(), x0, np.zeros(4), 0.02, 50)
    t = 1.0
    decay = math.exp(-KDM * t)
    np.testing.assert_allclose(x[[dyn.VX, dyn.VY]], [3.0 * decay, -2.0 * decay], rtol=1e-10)
    travelled = (1 - decay) / KDM
    np.testing.assert_allclose(x[[dyn.X, dyn.Y]], [3.0 * travelled, -2.0 * travelled], rtol=1e-9)


def test_roll_pitch_yaw_accelerations_sign_and_magnitude():
    d = 5.0
    dt = 0.01
    sim = QuadrotorSim()
    # roll: motor 1 (left) up, motor 3 (right) down -> right wing down, p_dot = L k cm 2d / Ixx
    x = sim.step(np.zeros(12), [HOVER + d, HOVER, HOVER - d, HOVER], dt)
    alpha = 0.25 * 0.03 * 2 * d / 5e-3
    assert x[dyn.P] == pytest.approx(alpha * dt, rel=1e-12) and x[dyn.P] > 0
    assert x[dyn.PHI] == pytest.approx(0.5 * alpha * dt * dt, rel=1e-12)
    assert x[dyn.Q] == 0.0 and x[dyn.R] == 0.0
    # yaw: motors 1 and 3 up, 2 and 4 down -> r > 0 (clockwise seen from above), b cm 4d / Izz
    x = sim.step(np.zeros(12), [HOVER + d, HOVER - d, HOVER + d, HOVER - d], dt)
    assert x[dyn.R] == pytest.approx(1e-7 * 1e4 * 4 * d / 1e-2 * dt, rel=1e-12)
    assert x[dyn.PSI] > 0
    np.testing.assert_allclose(x[dyn.POS], 0.0, atol=1e-15)  # collective unchanged: hovering


def _maneuver(dt: float, substeps: int) -> np.ndarray:
    params = P.with_mismatch(inertia_scale=(1.3, 0.7, 1.0))
    sim = QuadrotorSim(params, substeps=substeps)
    x0 = np.zeros(12)
    x0[dyn.ATT] = [0.3, -0.2, 0.5]
    x0[dyn.RATE] = [1.0, -0.5, 0.8]
    x0[dyn.VEL] = [1.0, 0.0, -0.5]
    return run(sim, x0, [42.0, 40.5, 41.0, 39.0], dt, round(1.0 / dt))


def test_rk4_is_fourth_order():
    ref = _maneuver(0.001, 1)
    e1 = np.max(np.abs(_maneuver(0.04, 1) - ref))
    e2 = np.max(np.abs(_maneuver(0.02, 1) - ref))
    assert 1e-9 < e2 < e1
    assert 15.0 < e1 / e2 < 17.0  # 2^4 = 16
    # substeps are physics steps: 2 substeps of 0.02 s equal 2 steps of 0.02 s
    np.testing.assert_allclose(_maneuver(0.04, 2), _maneuver(0.02, 1), rtol=0, atol=1e-13)


def test_torque_free_rotation_conserves_angular_momentum_in_ned():
    # Equal motor inputs give zero torque, so the angular momentum in the world frame,
    # R(phi, theta, psi) I w, is constant. This checks Euler's equation (5.10) together with the
    # kinematics (5.16) and the rotation matrix. With the printed gyroscopic signs of (5.13) the
    # momentum drifts by about 70 % of its size over this second (checked by hand).
    params = P.with_mismatch(inertia_scale=(1.3, 0.7, 1.0))
    inertia = np.array(params.inertia_kg_m2)
    x0 = np.zeros(12)
    x0[dyn.ATT] = [0.2, -0.3, 0.5]
    x0[dyn.RATE] = [0.3, 1.0, 1.5]
    x = run(QuadrotorSim(params), x0, np.full(4, HOVER), 0.004, 250)

    def momentum(s):
        return rotation_body_to_ned(s[dyn.ATT]) @ (inertia * s[dyn.RATE])

    assert np.max(np.abs(x[dyn.RATE] - x0[dyn.RATE])) > 0.5  # the gyroscopic terms acted
    np.testing.assert_allclose(momentum(x), momentum(x0), rtol=0, atol=1e-12)
    w0, w = x0[dyn.RATE], x[dyn.RATE]
    assert w @ (inertia * w) == pytest.approx(w0 @ (inertia * w0), rel=1e-10)  # energy


def test_commands_are_clamped_to_the_motor_range():
    x0 = np.zeros(12)
    x0[dyn.Z] = -5.0
    a = QuadrotorSim()
    b = QuadrotorSim()
    xa = a.step(x0, [-5.0, 150.0, 40.0, 40.0], 0.01)
    xb = b.step(x0, [0.0, 100.0, 40.0, 40.0], 0.01)
    np.testing.assert_array_equal(xa, xb)
    np.testing.assert_array_equal(a.applied_u, [[0.0, 100.0, 40.0, 40.0]])
    bat = QuadrotorSim(n_vehicles=2)
    xs = bat.step(np.stack([x0, x0]), [[-5.0, 150.0, 40.0, 40.0], [0.0, 100.0, 40.0, 40.0]], 0.01)
    np.testing.assert_allclose(xs[0], xs[1], rtol=0, atol=0)


def test_resting_on_the_ground_with_zero_thrust():
    sim = QuadrotorSim(ground_z_m=0.0)
    x0 = np.zeros(12)
    x0[dyn.PSI] = 1.0
    x = run(sim, x0, np.zeros(4), 0.01, 100)
    np.testing.assert_array_equal(x, x0)
    assert sim.landed.tolist() == [True]
    # thrust just below the weight: still on the ground
    x = run(sim, x0, np.full(4, HOVER - 0.5), 0.01, 50)
    assert x[dyn.Z] == 0.0 and sim.landed[0]


def test_takeoff_when_thrust_exceeds_weight():
    sim = QuadrotorSim(ground_z_m=0.0)
    u = 50.0  # a = g - 0.06 * 200 = -2.19 m/s^2 (up)
    x = run(sim, np.zeros(12), np.zeros(4), 0.01, 10)
    assert sim.landed[0]
    x = run(sim, x, np.full(4, u), 0.01, 100)
    assert not sim.landed[0]
    acc = G - 0.06 * 4 * u
    t = 1.0
    vz = acc / KDM * (1 - math.exp(-KDM * t))
    assert x[dyn.VZ] == pytest.approx(vz, abs=1e-9) and x[dyn.Z] < 0


def test_drop_lands_without_falling_through_or_bouncing():
    sim = QuadrotorSim(ground_z_m=0.0)
    x = np.zeros(12)
    x[dyn.Z] = -1.0
    x[dyn.ATT] = [0.2, -0.1, 0.4]
    zs = []
    for _ in range(100):
        x = sim.step(x, np.zeros(4), 0.01)
        zs.append(x[dyn.Z])
    assert max(zs) == 0.0  # never below the ground (z > 0 in NED)
    assert zs[-1] == 0.0 and zs[-50] == 0.0 and sim.landed[0]
    np.testing.assert_array_equal(x[dyn.VEL], 0.0)
    np.testing.assert_array_equal(x[dyn.RATE], 0.0)
    assert x[dyn.PHI] == 0.0 and x[dyn.THETA] == 0.0 and x[dyn.PSI] == 0.4
    # touchdown speed close to the free-fall speed after 1 m with drag (at substep resolution)
    t_hit = _fall_time(1.0)
    v_hit = G / KDM * (1 - math.exp(-KDM * t_hit))
    assert sim.touchdown_speed_mps[0] == pytest.approx(v_hit, abs=G * 0.0025 + 1e-9)


def _fall_time(height: float) -> float:
    lo, hi = 0.0, 2.0
    for _ in range(60):
        t = 0.5 * (lo + hi)
        z = G / KDM * (t - (1 - math.exp(-KDM * t)) / KDM)
        lo, hi = (t, hi) if z < height else (lo, t)
    return 0.5 * (lo + hi)


def test_batch_equals_single_vehicles():
    params = dataclasses.replace(P, motor_time_constant_s=0.03)
    wind = WindModel(mean_ned_mps=(2.0, -1.0, 0.3))
    rng = np.random.default_rng(11)
    n = 6
    x0 = rng.normal(scale=0.5, size=(n, 12))
    x0[:, dyn.Z] = [-0.05, -3.0, 0.0, -0.01, -10.0, -0.2]  # some start near the ground
    cmds = rng.uniform(-10.0, 110.0, size=(20, n, 4))
    cmds[:, [0, 2, 3]] *= 0.2  # these three sink and land
    batch = QuadrotorSim(params, n_vehicles=n, ground_z_m=0.0, wind=wind)
    singles = [QuadrotorSim(params, ground_z_m=0.0, wind=wind) for _ in range(n)]
    xb = x0.copy()
    xs = [x0[i].copy() for i in range(n)]
    for cmd in cmds:
        xb = batch.step(xb, cmd, 0.01)
        xs = [s.step(xi, ci, 0.01) for s, xi, ci in zip(singles, xs, cmd, strict=True)]
    np.testing.assert_allclose(xb, np.stack(xs), rtol=0, atol=1e-12)
    assert batch.landed.tolist() == [bool(s.landed[0]) for s in singles]
    assert any(batch.landed) and not all(batch.landed)
    np.testing.assert_allclose(
        batch.applied_u, np.concatenate([s.applied_u for s in singles]), atol=1e-12
    )
    np.testing.assert_allclose(
        batch.touchdown_speed_mps, [s.touchdown_speed_mps[0] for s in singles], atol=1e-12
    )


def test_mismatched_mass_sinks_under_nominal_hover():
    true = P.with_mismatch(mass_scale=1.3)
    x = run(QuadrotorSim(true), np.zeros(12), np.full(4, HOVER), 0.01, 100)
    kdm = 0.25 / 0.65
    acc = G - 0.03 * 4 * HOVER / 0.65  # = g (1 - 1/1.3)
    assert x[dyn.VZ] == pytest.approx(acc / kdm * (1 - math.exp(-kdm)), abs=1e-9)
    assert x[dyn.VZ] > 1.0


def test_motor_lag_is_first_order():
    tau = 0.05
    params = dataclasses.replace(P, motor_time_constant_s=tau)
    sim = QuadrotorSim(params)
    sim.reset(motor_u=np.full(4, HOVER))
    uc = 60.0
    x = run(sim, np.zeros(12), np.full(4, uc), 0.01, 30)
    t = 0.3
    delta = HOVER - uc
    np.testing.assert_allclose(sim.applied_u, uc + delta * math.exp(-t / tau), rtol=1e-12)
    # vz' = -a vz + g - b (uc + delta e^{-t/tau}), a = kd/m, b = 4 k cm / m
    a, b = KDM, 0.24
    k = -b * delta / (a - 1.0 / tau)
    vz = (G - b * uc) / a * (1 - math.exp(-a * t)) + k * (math.exp(-t / tau) - math.exp(-a * t))
    assert x[dyn.VZ] == pytest.approx(vz, abs=1e-6)
    # None: the motors start settled at the first command
    sim.reset()
    sim.step(np.zeros(12), np.full(4, 70.0), 0.01)
    np.testing.assert_allclose(sim.applied_u, 70.0, rtol=1e-14)


def test_gusts_are_gauss_markov_and_seeded():
    wind = WindModel(mean_ned_mps=(1.0, 0.0, 0.0), gust_std_ned_mps=(2.0, 1.0, 0.5), seed=7)
    n = 20000
    sim = QuadrotorSim(n_vehicles=n, wind=wind)
    x = np.zeros((n, 12))
    u = np.full((n, 4), HOVER)
    w0 = sim.wind_ned_mps
    sim.step(x, u, 0.1)
    w1 = sim.wind_ned_mps
    g0, g1 = w0 - [1.0, 0.0, 0.0], w1 - [1.0, 0.0, 0.0]
    np.testing.assert_allclose(g1.std(axis=0), [2.0, 1.0, 0.5], rtol=0.03)
    corr = [np.corrcoef(g0[:, i], g1[:, i])[0, 1] for i in range(3)]
    np.testing.assert_allclose(corr, math.exp(-0.1 / 2.0), atol=0.01)
    again = QuadrotorSim(n_vehicles=n, wind=wind)
    np.testing.assert_array_equal(again.wind_ned_mps, w0)  # same seed, same gusts


def test_wind_pushes_a_hovering_vehicle_downwind():
    sim = QuadrotorSim(wind=WindModel(mean_ned_mps=(4.0, 0.0, 0.0)))
    x = run(sim, np.zeros(12), np.full(4, HOVER), 0.01, 100)
    assert x[dyn.VX] == pytest.approx(4.0 * (1 - math.exp(-KDM)), abs=1e-9)


def test_shapes_single_and_batch():
    sim = QuadrotorSim()
    assert sim.step(np.zeros((1, 12)), np.zeros((1, 4)), 0.01).shape == (1, 12)
    assert sim.step([0.0] * 12, [0.0] * 4, 0.01).shape == (12,)
    bat = QuadrotorSim(n_vehicles=3)
    assert bat.step(np.zeros((3, 12)), np.zeros((3, 4)), 0.01).shape == (3, 12)
    with pytest.raises(InvalidInputError, match=r"\(3, 12\)"):
        bat.step(np.zeros((2, 12)), np.zeros((3, 4)), 0.01)
    with pytest.raises(InvalidInputError, match="command"):
        bat.step(np.zeros((3, 12)), np.zeros(4), 0.01)


@pytest.mark.parametrize("n", [1, 3])
def test_nan_commands_and_states_raise(n):
    sim = QuadrotorSim(n_vehicles=n)
    x = np.zeros((n, 12))
    u = np.full((n, 4), HOVER)
    bad_u = u.copy()
    bad_u[-1, 2] = np.nan
    with pytest.raises(InvalidInputError, match=r"command.*NaN"):
        sim.step(x, bad_u, 0.01)
    bad_u[-1, 2] = np.inf
    with pytest.raises(InvalidInputError, match="command"):
        sim.step(x, bad_u, 0.01)
    bad_x = x.copy()
    bad_x[0, 5] = np.nan
    with pytest.raises(InvalidInputError, match=r"state.*NaN"):
        sim.step(bad_x, u, 0.01)
    for dt in (0.0, -0.01, float("nan")):
        with pytest.raises(InvalidInputError, match="dt"):
            sim.step(x, u, dt)


def test_constructor_checks():
    with pytest.raises(InvalidInputError, match="substeps"):
        QuadrotorSim(substeps=0)
    with pytest.raises(InvalidInputError, match="n_vehicles"):
        QuadrotorSim(n_vehicles=0)
    with pytest.raises(InvalidInputError, match="gust_std"):
        WindModel(gust_std_ned_mps=(-1.0, 0.0, 0.0))
    with pytest.raises(InvalidInputError, match="motor_u"):
        QuadrotorSim(dataclasses.replace(P, motor_time_constant_s=0.02)).reset(np.zeros(3))
