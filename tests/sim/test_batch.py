"""sim.batch: a batch of dispersed flights is the single flights, run by run; the compiled
kernels (sim.compiled) equal the numpy rows they were compiled from."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim import compiled
from sim.batch import BatchCascade, BatchPlant, fly_batch
from sim.flight import FlightConfig, fly_mission
from sim.quadrotor import WindModel
from tests.cli.test_campaign import SHORT_WPL  # take off to 2 m, 3 m north, land: ~8 s
from uautopilot.errors import InvalidInputError, UAutopilotError
from uautopilot.mission.formats import parse_wpl
from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

NOISE = (0.02,) * 3 + (0.02,) * 3 + (0.0035,) * 3 + (0.0087,) * 3


def _configs() -> list[FlightConfig]:
    """Three dispersed vehicles: heavy with gusts and lag, light with noise, nominal."""
    p = THESIS_QUADROTOR
    heavy = dataclasses.replace(
        p.with_mismatch(mass_scale=1.15, inertia_scale=(0.9, 0.9, 0.9)),
        motor_const=p.motor_const * 0.95,
        motor_time_constant_s=0.015,
    )
    gusts = WindModel(mean_ned_mps=(1.5, -1.0, 0.0), gust_std_ned_mps=(0.4, 0.4, 0.2), seed=7)
    light = p.with_mismatch(mass_scale=0.85, inertia_scale=(1.1, 1.1, 1.1))
    return [
        FlightConfig(plant_params=heavy, wind=gusts),
        FlightConfig(plant_params=light, sensor_noise_std=NOISE, sensor_noise_seed=3),
        FlightConfig(),
    ]


def _assert_same_flight(batched, single) -> None:
    # the guarantee is the campaign's (1e-9); the float operations are the single flight's,
    # in its order, so the flights agree to the last bit in practice
    assert len(batched.t) == len(single.t)
    for name in ("states", "commands", "setpoints", "limits"):
        np.testing.assert_allclose(getattr(batched, name), getattr(single, name), rtol=0, atol=1e-9)
    for name in ("saturated", "cruising", "item_index"):
        assert np.array_equal(getattr(batched, name), getattr(single, name)), name
    a, b = batched.summary.as_dict(), single.summary.as_dict()
    assert a.keys() == b.keys()
    for key, value in b.items():
        if isinstance(value, float):
            assert a[key] == pytest.approx(value, abs=1e-9, rel=0), key
        else:
            assert a[key] == value, key


@pytest.mark.parametrize("use_numba", [True, False], ids=["compiled", "numpy"])
def test_a_batch_of_dispersed_flights_is_the_single_flights_run_by_run(use_numba):
    mission = parse_wpl(SHORT_WPL)
    configs = _configs()
    if not use_numba:  # the numpy rows cost ~1 ms a step for a few vehicles: one, all in it
        configs = [dataclasses.replace(configs[0], sensor_noise_std=NOISE, sensor_noise_seed=4)]
    flown = fly_batch(mission, configs, compiled=use_numba)
    for cfg, batched in zip(configs, flown, strict=True):
        single = fly_mission(mission, cfg)
        assert single.summary.completed
        _assert_same_flight(batched, single)
    if use_numba:  # and the dispersion did something: the vehicles flew differently
        assert np.abs(flown[0].states[:500] - flown[1].states[:500]).max() > 1e-3


def test_a_flight_that_cannot_start_is_each_vehicles_error():
    mission = parse_wpl(SHORT_WPL.replace("\t22\t", "\t21\t", 1))  # a LAND first: refused
    with pytest.raises(UAutopilotError) as single:
        fly_mission(mission, FlightConfig())
    flown = fly_batch(mission, _configs()[1:], compiled=True)
    assert [str(e) for e in flown] == [str(single.value)] * 2


def test_the_configs_of_a_batch_must_share_the_rates():
    mission = parse_wpl(SHORT_WPL)
    with pytest.raises(InvalidInputError, match="control_hz"):
        fly_batch(mission, [FlightConfig(), FlightConfig(control_hz=200.0)])


def _random_rows(n: int, seed: int):
    rng = np.random.default_rng(seed)
    states = rng.normal(0.0, 1.0, (n, 12)) * [5, 5, 5, 2, 2, 2, 0.4, 0.4, 3, 1, 1, 1]
    refs = states + rng.normal(0.0, 0.5, (n, 12))
    return rng, states, refs


def test_the_compiled_cascade_equals_the_numpy_rows():
    n = 400
    rng, states, refs = _random_rows(n, 1)
    yaw = np.where(rng.random(n) < 0.3, np.nan, rng.uniform(-3.0, 3.0, n))  # some held
    ctl = QuadrotorCascade()
    rows = np.arange(n)
    outs = []
    for use_numba in (True, False):
        c = BatchCascade(ctl, n, compiled=use_numba)
        c.integral[:] = np.random.default_rng(2).normal(0.0, 0.5, (n, 3))
        outs.append((*c.step(rows, states, refs, yaw), c.integral.copy(), c.yaw_hold.copy()))
    (u1, f1, ok1, i1, y1), (u0, f0, ok0, i0, y0) = outs
    assert ok0.all() and ok1.all()
    # 1e-12 relative: the same arithmetic; only sin, cos, asin, atan2 are the C library's in
    # the compiled build and numpy's loops on rows (within an ulp or two of each other)
    np.testing.assert_allclose(u1, u0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(i1, i0, rtol=1e-12, atol=1e-12)
    assert np.array_equal(y1, y0)
    assert np.array_equal(f1, f0)
    assert 0 < f0[:, 0].sum() < n and 0 < f0[:, 1].sum() < n  # both sides of the limits met


def test_the_compiled_plant_equals_the_numpy_rows():
    n = 300
    rng, states, _ = _random_rows(n, 3)
    low = rng.random(n) < 0.5  # these start on or just above the ground, motors near idle
    states[:, 2] = np.where(low, rng.uniform(-0.01, 0.02, n), rng.uniform(-3.0, -1.0, n))
    states[:, 5] = np.where(low, rng.uniform(0.0, 1.0, n), states[:, 5])
    p = THESIS_QUADROTOR
    params = [
        dataclasses.replace(
            p.with_mismatch(mass_scale=float(m), inertia_scale=(1.0, 1.1, 0.9)),
            motor_time_constant_s=float(t) if t > 0.005 else None,
        )
        for m, t in zip(rng.uniform(0.8, 1.2, n), rng.uniform(0.0, 0.02, n), strict=True)
    ]
    winds = [
        None if k % 3 == 0 else WindModel(mean_ned_mps=(1.0, 0.5, 0.0),
                                          gust_std_ned_mps=(0.3 * (k % 2),) * 3, seed=k)
        for k in range(n)
    ]  # fmt: skip
    rows = np.arange(n)
    commands = [rng.uniform(0.0, 100.0, (n, 4)) * np.where(low, 0.1, 1.0)[:, None]
                for _ in range(3)]  # fmt: skip
    out = []
    for use_numba in (True, False):
        plant = BatchPlant(params, winds, substeps=4, ground_z_m=0.0, compiled=use_numba)
        x = states.copy()
        for u in commands:  # the motor lag and the gusts carry over between steps
            x, bad = plant.step(rows, x, u, 0.004)
            assert not bad.any()
        out.append((x, plant.motor.copy(), plant.landed.copy(), plant.touchdown.copy()))
    (x1, m1, l1, t1), (x0, m0, l0, t0) = out
    np.testing.assert_allclose(x1, x0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m1, m0, rtol=1e-12, atol=1e-12)
    assert np.array_equal(l1, l0) and 0 < l0.sum() < n  # some landed, some not
    np.testing.assert_allclose(t1, t0, rtol=1e-12, atol=1e-12)


def test_the_generated_module_is_the_kernels_source():
    src = compiled.module_source()
    for name in ("cascade_kernel", "allocate_kernel", "state_rates", "_rk4", "plant_rows"):
        assert f"def {name}(" in src
    assert "ops." not in src.replace("_ops_", "") and "trig." not in src
