"""The cascade's disturbance estimate (measured minus modelled acceleration, filtered) on the
simulated plant: it reads a known force, it removes a mass error's tracking error, and the
batched path flies the same numbers as the single one."""

import math

import numpy as np
import pytest

from mavlink_bridge.hil.messages import measure
from sim.quadrotor import QuadrotorSim, WindModel
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.vehicles.quadrotor.disturbance import (
    AccelDisturbanceEstimator,
    DisturbanceConstants,
)
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

DT = 0.004
HOLD = np.array([0.0, 0.0, -10.0])


def _hover_flight(controller, plant: QuadrotorSim, seconds: float, x0=None):
    """Hold HOLD from rest there; returns the states (K, 12)."""
    x = np.zeros(12) if x0 is None else x0.copy()
    x[:3] = HOLD if x0 is None else x[:3]
    sp = PositionSetpointNed(HOLD, np.zeros(3), np.zeros(3), yaw_rad=0.0)
    states = []
    for _ in range(round(seconds / DT)):
        u = controller.step(measure(x), sp, DT)
        x = plant.step(x, u, DT)
        states.append(x)
    return np.array(states)


@pytest.mark.parametrize(
    ("wind_n", "mass_scale", "expected"),
    [
        # wind: the drag on the air-relative velocity, kd/m w (0.25 / 0.5 * 4 m/s north)
        (4.0, 1.0, (2.0, 0.0, 0.0)),
        # 30 % heavier: the hover thrust m_true g over the believed mass, less g (down)
        (0.0, 1.3, (0.0, 0.0, 0.3 * 9.81)),
    ],
)
def test_the_estimate_converges_to_a_known_constant_force(wind_n, mass_scale, expected):
    plant_params = THESIS_QUADROTOR.with_mismatch(mass_scale=mass_scale)
    wind = WindModel(mean_ned_mps=(wind_n, 0.0, 0.0))
    plant = QuadrotorSim(plant_params, substeps=4, wind=wind)
    cascade = QuadrotorCascade(THESIS_QUADROTOR, CascadeGains(dt=DT))
    states = _hover_flight(cascade, plant, 3.0)
    np.testing.assert_allclose(cascade.disturbance.estimate, expected, atol=0.01 * 9.81)
    # the hover point is held, and the estimate carries the force, not the integrator: its
    # share k_i |integral| is under 2 % of the force (alone it would carry all of it)
    assert np.linalg.norm(states[-1, :3] - HOLD) < 3e-3
    k = cascade.constants
    k_i = np.array([-k.row_xy[0], -k.row_xy[0], -k.row_z[0]]) / k.ts
    assert np.linalg.norm(k_i * np.array(cascade._integral)) < 0.02 * np.linalg.norm(expected)


def test_the_estimate_alone_reads_a_wind_force_under_a_fixed_command():
    """Open loop (no controller): a level vehicle under constant thrust in a 3 m/s east wind
    falls and drifts; the estimate is the wind's force, kd/m w = 1.5 m/s^2 east."""
    estimator = AccelDisturbanceEstimator(
        DisturbanceConstants.build(THESIS_QUADROTOR, DT, cutoff_hz=8.0, limit_m_s2=10.0)
    )
    plant = QuadrotorSim(THESIS_QUADROTOR, substeps=4, wind=WindModel(mean_ned_mps=(0, 3, 0)))
    u = np.full(4, 30.0)  # 0.73 of the hover command (40.9 V^2 each): it sinks
    x = np.zeros(12)
    x[2] = -10.0
    estimator.update(measure(x), u)  # the first update has nothing to difference: zeros
    for _ in range(250):
        x = plant.step(x, u, DT)
        d = estimator.update(measure(x), u)
    np.testing.assert_allclose(d, [0.0, 1.5, 0.0], atol=1e-3)


def test_a_30_percent_mass_error_is_tracked_better_with_the_estimate():
    """Released at rest at the hold point in a vehicle 30 % heavier than the controller
    believes: the integrator alone lets it sink; with the estimate the sag is far smaller."""
    plant_params = THESIS_QUADROTOR.with_mismatch(mass_scale=1.3, inertia_scale=(1.3,) * 3)
    errors = {}
    for cutoff in (None, 8.0):
        gains = CascadeGains(dt=DT, disturbance_cutoff_hz=cutoff)
        plant = QuadrotorSim(plant_params, substeps=4)
        states = _hover_flight(QuadrotorCascade(THESIS_QUADROTOR, gains), plant, 3.0)
        errors[cutoff] = np.linalg.norm(states[:, :3] - HOLD, axis=1)
    rms = {c: math.sqrt(float(np.mean(e**2))) for c, e in errors.items()}
    assert errors[8.0].max() < 0.25 * errors[None].max()
    assert rms[8.0] < 0.25 * rms[None]


def test_the_batched_path_flies_the_single_paths_numbers_with_the_estimate():
    """Three vehicles (wind, heavier, calm) flown together by step_batch and each by step."""
    plants = [
        (THESIS_QUADROTOR, WindModel(mean_ned_mps=(3.0, -2.0, 0.0))),
        (THESIS_QUADROTOR.with_mismatch(mass_scale=1.2), None),
        (THESIS_QUADROTOR, None),
    ]
    n = len(plants)
    batch = QuadrotorCascade(THESIS_QUADROTOR, CascadeGains(dt=DT), n_vehicles=n)
    singles = [QuadrotorCascade(THESIS_QUADROTOR, CascadeGains(dt=DT)) for _ in range(n)]
    sims_b = [QuadrotorSim(p, substeps=4, wind=w) for p, w in plants]
    sims_s = [QuadrotorSim(p, substeps=4, wind=w) for p, w in plants]
    x_b = np.zeros((n, 12))
    x_b[:, 2] = -10.0
    x_b[:, 0] = [0.5, -0.3, 0.0]  # a step to the hold point
    x_s = x_b.copy()
    p_ref = np.tile(HOLD, (n, 1))
    zeros = np.zeros((n, 3))
    for _ in range(300):
        u_b = batch.step_batch(np.array([measure(x) for x in x_b]), p_ref, zeros, zeros, None, DT)
        for i in range(n):
            sp = PositionSetpointNed(HOLD, np.zeros(3), np.zeros(3))
            u_i = singles[i].step(measure(x_s[i]), sp, DT)
            np.testing.assert_allclose(u_i, u_b[i], rtol=1e-9, atol=1e-9)
            x_s[i] = sims_s[i].step(x_s[i], u_i, DT)
            x_b[i] = sims_b[i].step(x_b[i], u_b[i], DT)
    d_b = np.stack(batch.disturbance.estimate, axis=1)
    d_s = np.array([s.disturbance.estimate for s in singles])
    np.testing.assert_allclose(d_b, d_s, rtol=1e-9, atol=1e-9)
    # and the estimate is on: the windy vehicle reads its wind's force
    np.testing.assert_allclose(d_b[0], [1.5, -1.0, 0.0], atol=0.05)


def test_a_cutoff_beyond_nyquist_is_refused_with_the_range():
    with pytest.raises(InvalidInputError, match="Nyquist frequency 125 Hz"):
        QuadrotorCascade(THESIS_QUADROTOR, CascadeGains(dt=DT, disturbance_cutoff_hz=200.0))
    with pytest.raises(InvalidInputError, match="disturbance_limit_m_s2"):
        CascadeGains(dt=DT, disturbance_limit_m_s2=-1.0)


def test_off_leaves_the_force_to_the_integrator():
    """With the estimate off (None) the integrator alone carries the wind's force."""
    gains = CascadeGains(dt=DT, disturbance_cutoff_hz=None)
    cascade = QuadrotorCascade(THESIS_QUADROTOR, gains)
    assert cascade.disturbance is None
    plant = QuadrotorSim(THESIS_QUADROTOR, substeps=4, wind=WindModel(mean_ned_mps=(4, 0, 0)))
    _hover_flight(cascade, plant, 3.0)
    k_i = -cascade.constants.row_xy[0] / cascade.constants.ts
    assert k_i * cascade._integral[0] == pytest.approx(2.0, rel=0.1)  # -k_i I cancels it
