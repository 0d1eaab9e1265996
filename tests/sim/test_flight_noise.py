"""FlightConfig's sensor noise (the campaigns' noise dispersion): seeded, and it changes the
flight only when asked for."""

from __future__ import annotations

import numpy as np
import pytest

from sim.flight import FlightConfig, fly_mission
from uautopilot.errors import InvalidInputError
from uautopilot.mission.formats import parse_wpl

SHORT_WPL = (
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0.0\t0.0\t0.0\t0.0\t47.397742\t8.545594\t488.0\t1\n"
    "1\t0\t3\t22\t0.0\t0.0\t0.0\tnan\t47.397742\t8.545594\t2.0\t1\n"
    "2\t0\t3\t21\t0.0\t0.0\t0.0\tnan\t47.397742\t8.545594\t0.0\t1\n"
)


def test_noise_is_seeded_and_off_by_default():
    mission = parse_wpl(SHORT_WPL)
    std = (0.02,) * 3 + (0.02,) * 3 + (0.0035,) * 3 + (0.0087,) * 3
    clean = fly_mission(mission, FlightConfig())
    zero = fly_mission(mission, FlightConfig(sensor_noise_std=(0.0,) * 12))
    a = fly_mission(mission, FlightConfig(sensor_noise_std=std, sensor_noise_seed=1))
    b = fly_mission(mission, FlightConfig(sensor_noise_std=std, sensor_noise_seed=1))
    c = fly_mission(mission, FlightConfig(sensor_noise_std=std, sensor_noise_seed=2))
    assert np.array_equal(clean.states, zero.states)  # zero noise is no noise
    assert np.array_equal(a.states, b.states)  # the same seed, the same flight
    n = min(len(a.t), len(c.t), len(clean.t))
    assert not np.array_equal(a.states[:n], c.states[:n])
    # the noisy loop jitters the motors: the commands differ from the clean flight's
    assert np.abs(a.commands[:n] - clean.commands[:n]).max() > 0.1
    assert a.summary.completed and clean.summary.completed


@pytest.mark.parametrize("bad", [(0.1,) * 11, (-0.1,) + (0.0,) * 11, (float("nan"),) * 12])
def test_bad_noise_is_refused(bad):
    with pytest.raises(InvalidInputError, match="sensor_noise_std"):
        FlightConfig(sensor_noise_std=bad)
