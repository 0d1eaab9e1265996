"""Fixtures several test folders share: the two box missions and their in-process flights.

Constants and helpers that tests import live in ``tests/support`` (``common``: the
repository's paths and homes; ``wire``: frames as the wire carries them; ``sitl_processes``
and ``mavsdk_sitl``: the simulator and the autopilot as processes). The flights here are
session-scoped: each runs once per test process (once per pytest-xdist worker that needs it)
and is only read by the tests.
"""

from __future__ import annotations

import pytest

from tests.support.common import MISSIONS
from uautopilot.cli.mission_files import load_mission


@pytest.fixture(scope="session")
def box_20m():
    """``missions/box_20m.plan``: the quadrotor's 20 m box (takeoff, corners, RTL)."""
    return load_mission(MISSIONS / "box_20m.plan")


@pytest.fixture(scope="session")
def box_20m_flight(box_20m):
    """The box flown in process (``sim.flight.fly_mission``, default configuration)."""
    from sim.flight import fly_mission

    return fly_mission(box_20m)


@pytest.fixture(scope="session")
def f16_box():
    """``missions/f16_edwards_box.plan``: the F-16's box over Edwards at 10,000 ft."""
    return load_mission(MISSIONS / "f16_edwards_box.plan")


@pytest.fixture(scope="session")
def f16_box_flight(f16_box):
    """The F-16 box flown in process (``sim.f16_flight.fly_f16_mission``, defaults)."""
    from sim.f16_flight import fly_f16_mission

    return fly_f16_mission(f16_box)
